//! Multi-camera triangulation (the paper's eq 5).
//!
//! Finds the point `x` (BF, m) minimising `κ_U = Σ_i |u_i − f(x, Γ_i)|²` over N ≥ 2 cameras.
//! Start: the point closest, in the least-squares sense, to all the cameras' rays (the "ray
//! midpoint" for two cameras): `x0 = (Σ (I − d_i d_iᵀ))⁻¹ Σ (I − d_i d_iᵀ) c_i`. Then
//! Gauss–Newton on the 3×3 normal equations with the analytic point Jacobian, halving a step
//! that does not lower the cost. Written here rather than with the `levenberg-marquardt`
//! crate because a 3-parameter problem on stack matrices is ~50× faster than the crate's heap
//! matrices, and triangulation runs for every cue and LED sample.

use nalgebra::{Matrix3, Vector2, Vector3};

use super::cahvor::Cahvor;
use crate::error::{Error, Result};

/// Cameras whose centres are all closer than this (m) share their centre: triangulation
/// refuses them (a design's cameras must be much further apart: `design::MIN_BASELINE_M`).
pub const SHARED_CENTRE_M: f64 = 1e-6;

/// A triangulated point.
#[derive(Debug, Clone)]
pub struct Triangulation {
    /// The point in BF (m).
    pub point: Vector3<f64>,
    /// Per-camera residual `f(x, Γ_i) − u_i` (px), in input order.
    pub residuals_px: Vec<Vector2<f64>>,
    /// Covariance of the point (m²) for an isotropic image noise of 1 px² per coordinate;
    /// multiply by σ² (px²) for other noise levels.
    pub covariance_m2_per_px2: Matrix3<f64>,
    /// Number of Gauss–Newton iterations.
    pub iterations: usize,
}

/// Triangulates one point seen by every camera in `models` at the matching `uvs` (px).
pub fn triangulate(models: &[Cahvor], uvs: &[Vector2<f64>]) -> Result<Triangulation> {
    if models.len() != uvs.len() {
        return Err(Error::InvalidArgument {
            name: "triangulation input".into(),
            message: format!("{} models but {} image points", models.len(), uvs.len()),
        });
    }
    if models.len() < 2 {
        return Err(Error::Triangulation(format!(
            "needs at least 2 cameras, got {}",
            models.len()
        )));
    }
    for (i, uv) in uvs.iter().enumerate() {
        if !uv.iter().all(|x| x.is_finite()) {
            return Err(Error::NotFinite {
                what: format!("image point of camera {i}"),
                value: if uv.x.is_finite() { uv.y } else { uv.x },
            });
        }
    }

    // Rays from one centre meet only there: no depth (a stereo pair needs its baseline).
    let baseline = models
        .iter()
        .flat_map(|a| models.iter().map(move |b| (a.c - b.c).norm()))
        .fold(0.0, f64::max);
    if baseline < SHARED_CENTRE_M {
        return Err(Error::Triangulation(format!(
            "the cameras share their centre (at most {:.3} mm apart): rays from one centre \
             meet only there, so the depth is unknown; triangulation needs cameras apart",
            baseline * 1e3
        )));
    }
    // Start: least-squares intersection of the rays.
    let mut lhs = Matrix3::zeros();
    let mut rhs = Vector3::zeros();
    for (m, uv) in models.iter().zip(uvs) {
        let ray = m.unproject(uv);
        let proj = Matrix3::identity() - ray.direction * ray.direction.transpose();
        lhs += proj;
        rhs += proj * ray.origin;
    }
    let eig = lhs.symmetric_eigen();
    if eig.eigenvalues.min() < 1e-10 * eig.eigenvalues.max() {
        return Err(Error::Triangulation("the rays are parallel".into()));
    }
    let mut x = lhs
        .try_inverse()
        .ok_or_else(|| Error::Triangulation("the rays are parallel".into()))?
        * rhs;

    let cost = |x: &Vector3<f64>| -> Option<f64> {
        let mut c = 0.0;
        for (m, uv) in models.iter().zip(uvs) {
            c += (m.project(x)? - uv).norm_squared();
        }
        Some(c)
    };
    let mut current =
        cost(&x).ok_or_else(|| Error::Triangulation("the rays meet behind a camera".into()))?;
    let mut iterations = 0;
    for _ in 0..50 {
        iterations += 1;
        let mut jtj = Matrix3::zeros();
        let mut jtr = Vector3::zeros();
        for (m, uv) in models.iter().zip(uvs) {
            let (f, j) = m
                .project_with_jacobian(&x)
                .ok_or_else(|| Error::Triangulation("the point left a camera's view".into()))?;
            jtj += j.transpose() * j;
            jtr += j.transpose() * (f - uv);
        }
        let Some(step) = jtj.cholesky().map(|c| c.solve(&(-jtr))) else {
            return Err(Error::Triangulation("singular normal equations".into()));
        };
        let mut scale = 1.0;
        let mut accepted = false;
        for _ in 0..30 {
            let trial = x + scale * step;
            if let Some(c) = cost(&trial) {
                if c <= current {
                    x = trial;
                    current = c;
                    accepted = true;
                    break;
                }
            }
            scale *= 0.5;
        }
        if !accepted || (scale * step).norm() < 1e-13 * (1.0 + x.norm()) {
            break;
        }
    }
    let residuals_px = models
        .iter()
        .zip(uvs)
        .map(|(m, uv)| m.project(&x).map(|f| f - uv))
        .collect::<Option<Vec<_>>>()
        .ok_or_else(|| Error::Triangulation("the point is behind a camera".into()))?;
    let mut jtj = Matrix3::zeros();
    for m in models {
        if let Some((_, j)) = m.project_with_jacobian(&x) {
            jtj += j.transpose() * j;
        }
    }
    let covariance_m2_per_px2 = jtj
        .try_inverse()
        .ok_or_else(|| Error::Triangulation("singular normal equations".into()))?;
    Ok(Triangulation {
        point: x,
        residuals_px,
        covariance_m2_per_px2,
        iterations,
    })
}
