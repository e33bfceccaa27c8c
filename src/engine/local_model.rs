//! The local part of the model near a target (paper section III-D, as teachless does it): the
//! difference between where the robot reports the LED and where the current camera models
//! triangulate it, from the samples near the target, as a rigid shift of the rig or a shift
//! with a gradient across the neighbourhood ([`super::LocalModel`]); for a tool with several
//! LEDs, their shifts as a small rigid motion of the tool, evaluated at the tip.

use nalgebra::{Matrix3, Matrix4, Matrix4x3, Matrix6, Vector3, Vector4, Vector6};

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

/// The rigid shift: the weighted mean of `reported − seen` (BF, m), with `prior_weight` more
/// weight on a zero shift (`Σ w (reported − seen) / (Σ w + prior_weight)`); zero with no
/// weight.
pub fn mean_shift(near: &[NearSample], prior_weight: f64) -> Vector3<f64> {
    let (mut sum, mut wsum) = (Vector3::zeros(), 0.0);
    for n in near {
        sum += n.weight * (n.reported_bf_m - n.seen_bf_m);
        wsum += n.weight;
    }
    if wsum > 0.0 {
        sum / (wsum + prior_weight)
    } else {
        Vector3::zeros()
    }
}

/// The default ridge on the tool's small rotation in `rigid_shift_at` (m², `[teach]
/// tool_rotation_ridge_m2`): `σ_s² / σ_ω²`, the prior that the arm's orientation error is
/// about σ_ω = 0.15° (2.6 mrad, as robots/abb_irb140/error_model.toml makes it) and each LED's
/// local shift is good to σ_s ≈ 0.18 mm (the pair's depth noise). Two LEDs 79 mm apart
/// measure the rotation to about 2σ_s / 79 mm = 4.6 mrad, worse than the prior, so the
/// rotation is held toward zero and the two LEDs' shifts are mostly averaged. Swept over 40
/// placements (seed 1, the two-LED tool, then `scenes/axis_leds_cell.toml`): p95 1.12 mm at
/// 1e-10 (no prior), 1.00 at 5e-4, 0.94 at 1.5e-3, 0.87 at 5e-3, 0.90 at 5e-2, 0.89 with no
/// rotation at all (docs/findings.md, "Two LEDs along the nozzle").
pub const TOOL_ROTATION_RIDGE_M2: f64 = 5e-3;

/// The shift at `at_bf` (BF, m) of a small rigid motion of the tool fitted to the shifts
/// `(p_k, s_k)` measured at its LEDs (BF, m): a small rigid motion moves every point `p` of
/// the tool by `a + ω × (p − p̄)` (a translation and a rotation ω about the LEDs' centroid
/// p̄), so `a` and `ω` minimise
///
/// `Σ_k |a + ω × (p_k − p̄) − s_k|² + ε |ω|²`   (ε = `rotation_ridge_m2`, m²; the engine's
/// is [`TOOL_ROTATION_RIDGE_M2`]),
///
/// a 6 × 6 linear least-squares problem, and the shift at `at_bf` is `a + ω × (at − p̄)`.
/// Two LEDs observe ω across the line through them, not along it (that roll moves the tip
/// only by its distance from the line; a small ridge picks the least rotation); the part of
/// `s_1 − s_0` along the line, which no rotation makes, is left as a residual — it is noise in
/// the LEDs' depth, not the arm's error. A larger ridge is a prior on ω (see
/// [`TOOL_ROTATION_RIDGE_M2`]). One LED: its shift, as for a one-LED tool; none: zero.
pub fn rigid_shift_at(
    shifts: &[(Vector3<f64>, Vector3<f64>)],
    at_bf: &Vector3<f64>,
    rotation_ridge_m2: f64,
) -> Vector3<f64> {
    match shifts {
        [] => Vector3::zeros(),
        [(_, s)] => *s,
        _ => {
            let centroid =
                shifts.iter().map(|(p, _)| p).sum::<Vector3<f64>>() / shifts.len() as f64;
            // Each LED's three rows: [I, −[r]×] (a, ω) = s, with r = p − p̄ (ω × r = −[r]× ω).
            let (mut normal, mut rhs) = (Matrix6::<f64>::zeros(), Vector6::<f64>::zeros());
            for (p, s) in shifts {
                let r = p - centroid;
                let mut rows = nalgebra::Matrix3x6::<f64>::zeros();
                rows.fixed_view_mut::<3, 3>(0, 0)
                    .copy_from(&Matrix3::identity());
                rows.fixed_view_mut::<3, 3>(0, 3)
                    .copy_from(&-r.cross_matrix());
                normal += rows.transpose() * rows;
                rhs += rows.transpose() * s;
            }
            for i in 3..6 {
                normal[(i, i)] += rotation_ridge_m2;
            }
            match normal.cholesky() {
                Some(ch) => {
                    let x = ch.solve(&rhs);
                    let (a, w) = (
                        x.fixed_rows::<3>(0).into_owned(),
                        x.fixed_rows::<3>(3).into_owned(),
                    );
                    a + w.cross(&(at_bf - centroid))
                }
                // The LEDs at one point: their mean shift.
                None => shifts.iter().map(|(_, s)| s).sum::<Vector3<f64>>() / shifts.len() as f64,
            }
        }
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

    /// Two LEDs on a line, the tool moved by a known small rigid motion (a translation and a
    /// rotation across the line): the tip's shift is the motion's at the tip, but for the
    /// roll about the line, which two LEDs cannot see (its share at the tip is its rotation
    /// times the tip's distance from the line, left out here by putting the tip on it).
    #[test]
    fn two_leds_give_the_tip_shift_of_a_small_rigid_motion() {
        let (a, w) = (
            Vector3::new(2e-4, -1e-4, 3e-4),
            Vector3::new(3e-3, -2e-3, 0.0),
        );
        let moved = |p: Vector3<f64>| a + w.cross(&p);
        let leds = [Vector3::new(0.0, 0.0, 0.08), Vector3::new(0.0, 0.0, 0.02)];
        let shifts: Vec<_> = leds.iter().map(|p| (*p, moved(*p))).collect();
        let tip = Vector3::zeros();
        let exact = 1e-14;
        let got = rigid_shift_at(&shifts, &tip, exact);
        assert!((got - moved(tip)).norm() < 1e-12, "{got} vs {}", moved(tip));
        // An along-line difference (depth noise) is not taken for a rotation.
        let mut noisy = shifts.clone();
        noisy[0].1.z += 1e-4;
        let got = rigid_shift_at(&noisy, &tip, exact);
        assert!((got - moved(tip) - Vector3::new(0.0, 0.0, 0.5e-4)).norm() < 1e-12);
        // The engine's prior holds the rotation toward zero: the tip's shift lies between the
        // exact one and the LEDs' mean shift, nearer the mean (the rotation is shrunk by
        // λ / (λ + Σ|r|²) kept: 0.0018 / 0.0068 here).
        let mean = (shifts[0].1 + shifts[1].1) / 2.0;
        let held = rigid_shift_at(&shifts, &tip, TOOL_ROTATION_RIDGE_M2);
        let keep = 0.0018 / (0.0018 + TOOL_ROTATION_RIDGE_M2);
        assert!(
            (held - (mean + keep * (moved(tip) - mean))).norm() < 1e-12,
            "{held}"
        );
        // One LED: its own shift, as a one-LED tool's.
        assert_eq!(rigid_shift_at(&shifts[..1], &tip, exact), shifts[0].1);
    }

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
        let mean = mean_shift(&near, 0.0);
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
    fn the_prior_weight_holds_a_thin_neighbourhood_toward_zero() {
        // Two samples of weight 0.5 each, both 1 mm off in x: their mean is 1 mm; with one
        // sample-weight of prior on zero it is half that, and with many samples (50 of
        // weight 1) nearly all of it.
        let one = |w: f64| NearSample {
            weight: w,
            reported_bf_m: Vector3::new(0.501, 0.0, 0.2),
            seen_bf_m: Vector3::new(0.5, 0.0, 0.2),
        };
        let thin = [one(0.5), one(0.5)];
        assert!((mean_shift(&thin, 0.0).x - 1e-3).abs() < 1e-15);
        assert!((mean_shift(&thin, 1.0).x - 0.5e-3).abs() < 1e-15);
        let dense = vec![one(1.0); 50];
        assert!((mean_shift(&dense, 5.0).x - 1e-3 * 50.0 / 55.0).abs() < 1e-15);
        assert_eq!(mean_shift(&thin, 5.0).y, 0.0);
    }

    #[test]
    fn no_weight_is_no_fit() {
        assert_eq!(fit_local_affine(&[], &Vector3::zeros(), 0.02), None);
        assert_eq!(mean_shift(&[], 0.0), Vector3::zeros());
    }
}
