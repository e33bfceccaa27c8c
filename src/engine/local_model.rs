//! The local part of the model near a target (paper section III-D, as teachless does it): the
//! difference between where the robot reports the LED and where the current camera models
//! triangulate it, from the samples near the target, as a rigid shift of the rig or a shift
//! with a gradient across the neighbourhood ([`super::LocalModel`]).

use nalgebra::{Matrix3, Matrix4, Matrix4x3, Vector3, Vector4};

/// One sample near the target, for the local model.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NearSample {
    /// Its weight `exp(−(d/r)²)`, `d` its distance to the target's LED place.
    pub weight: f64,
    /// The LED as the robot reported it (BF, m).
    pub reported_bf_m: Vector3<f64>,
    /// The LED as the current models triangulate it (BF, m).
    pub seen_bf_m: Vector3<f64>,
}

/// The rigid shift: the weighted mean of `reported − seen` (BF, m); zero with no weight.
pub fn mean_shift(near: &[NearSample]) -> Vector3<f64> {
    let (mut sum, mut wsum) = (Vector3::zeros(), 0.0);
    for n in near {
        sum += n.weight * (n.reported_bf_m - n.seen_bf_m);
        wsum += n.weight;
    }
    if wsum > 0.0 {
        sum / wsum
    } else {
        Vector3::zeros()
    }
}

/// The local-affine model: the shift `s` (BF, m) at `focus_bf` and its gradient `G` (m per m)
/// minimising
///
/// `Σ_i w_i |reported_i − seen_i − s − G (seen_i − focus)|² + λ |G|²_F`,  `λ = ridge_m² Σ_i w_i`,
///
/// so that the shift at a point `x` is `s + G (x − focus)`. Each BF axis is its own weighted
/// linear regression on `[1, seen − focus]` (a 4 × 4 normal system shared by the three); the
/// ridge holds the gradient toward zero where the samples do not span a direction (an approach
/// is a line). None with no weight or a singular system. Written here: a 4 × 4 solve needs no
/// least-squares crate.
pub fn fit_local_affine(
    near: &[NearSample],
    focus_bf: &Vector3<f64>,
    ridge_m: f64,
) -> Option<(Vector3<f64>, Matrix3<f64>)> {
    let wsum: f64 = near.iter().map(|n| n.weight).sum();
    if wsum.is_nan() || wsum <= 0.0 {
        return None;
    }
    let mut normal = Matrix4::zeros();
    let mut rhs = Matrix4x3::zeros();
    for n in near {
        let d = n.seen_bf_m - focus_bf;
        let x = Vector4::new(1.0, d.x, d.y, d.z);
        normal += n.weight * x * x.transpose();
        rhs += n.weight * x * (n.reported_bf_m - n.seen_bf_m).transpose();
    }
    let ridge = wsum * ridge_m * ridge_m;
    for k in 1..4 {
        normal[(k, k)] += ridge;
    }
    let beta = normal.try_inverse()? * rhs;
    // beta[(0, j)] = s_j; beta[(1 + k, j)] = ∂(shift_j)/∂x_k = G[(j, k)].
    let shift = beta.row(0).transpose();
    let gradient = beta.fixed_rows::<3>(1).transpose();
    Some((shift, gradient))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Samples of an exact affine field `s + G (x − f)` at points `xs`.
    fn field(
        s: Vector3<f64>,
        g: Matrix3<f64>,
        f: Vector3<f64>,
        xs: &[Vector3<f64>],
    ) -> Vec<NearSample> {
        xs.iter()
            .map(|x| NearSample {
                weight: 1.0,
                reported_bf_m: x + s + g * (x - f),
                seen_bf_m: *x,
            })
            .collect()
    }

    #[test]
    fn an_exact_affine_field_is_recovered_where_the_samples_span_space() {
        let s = Vector3::new(0.4e-3, -0.2e-3, 0.7e-3);
        let g = Matrix3::new(2e-3, -1e-3, 0.5e-3, 0.0, 3e-3, -2e-3, 1e-3, 0.0, -4e-3);
        let f = Vector3::new(0.5, 0.05, 0.2);
        let mut xs = Vec::new();
        for i in -2..=2 {
            for j in -2..=2 {
                for k in -2..=2 {
                    xs.push(f + 0.01 * Vector3::new(i as f64, j as f64, k as f64));
                }
            }
        }
        let (s_fit, g_fit) = fit_local_affine(&field(s, g, f, &xs), &f, 1e-6).unwrap();
        // Measured: 2e-17 m and 3e-11 (the 1 µm ridge's pull).
        assert!((s_fit - s).norm() < 1e-15, "{s_fit} {s}");
        assert!((g_fit - g).norm() < 1e-10, "{g_fit} {g}");
    }

    #[test]
    fn samples_on_one_side_bias_the_mean_but_not_the_intercept() {
        // An approach: samples from 40 mm above the target down to it, along z only.
        let s = Vector3::new(0.3e-3, 0.0, -0.2e-3);
        let mut g = Matrix3::zeros();
        g[(2, 2)] = 0.01; // the shift grows 10 µm per mm of height
        let f = Vector3::new(0.5, 0.0, 0.2);
        let xs: Vec<Vector3<f64>> = (0..=8)
            .map(|k| f + Vector3::new(0.0, 0.0, 0.005 * k as f64))
            .collect();
        let near = field(s, g, f, &xs);
        // The mean is off by the gradient times the samples' mean height (20 mm): 0.2 mm.
        let mean = mean_shift(&near);
        assert!(((mean - s).z - 0.2e-3).abs() < 1e-12, "{mean}");
        // The intercept is not, with a ridge small against the samples' spread (it only holds
        // the unspanned x and y at zero) ...
        let (s_fit, g_fit) = fit_local_affine(&near, &f, 0.001).unwrap();
        // Measured: 1.2 µm off, the gradient 6e-5 off (the 1 mm ridge's pull).
        assert!((s_fit - s).norm() < 2e-6, "{s_fit}");
        assert!((g_fit[(2, 2)] - 0.01).abs() < 1e-4, "{g_fit}");
        assert!(g_fit[(0, 0)].abs() < 1e-12 && g_fit[(1, 1)].abs() < 1e-12);
        // ... and a ridge as wide as the spread (20 mm against 0-40 mm) shrinks the gradient
        // and leaves part of the mean's bias: 0.141 of its 0.2 mm (measured).
        let (s_fit, _) = fit_local_affine(&near, &f, 0.02).unwrap();
        let bias = (s_fit - s).z;
        assert!((bias - 0.141e-3).abs() < 0.005e-3, "{s_fit}");
    }

    #[test]
    fn no_weight_is_no_fit() {
        assert_eq!(fit_local_affine(&[], &Vector3::zeros(), 0.02), None);
        assert_eq!(mean_shift(&[]), Vector3::zeros());
    }
}
