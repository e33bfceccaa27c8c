//! The 18-parameter CAHVOR camera model (Gennery 2001; JPL `cmod_cahvor`).
//!
//! CAHVOR adds radial distortion about an optical axis `O` (unit, may differ from the sensor
//! axis `A`) to the linear [`Cahv`] model. Projection of a world point `P` (BF, m) to CS_i
//! (px), exactly as JPL's `cmod_cahvor_3d_to_2d`:
//!
//! ```text
//! p = P − C;   ω = p·O;   λ = p − ω O;   τ = (λ·λ)/ω²;   μ = r0 + r1 τ + r2 τ²
//! p' = p + μ λ                          (the distortion moves the 3-D point off-axis)
//! α = p'·A;   u = (p'·H)/α;   v = (p'·V)/α
//! ```
//!
//! The paper's equations 2–3 write these dot products as "×". Parameters are ordered as JPL
//! orders its covariance: `C A H V O R` (18 numbers). With `O = A` and `r0 = 0`, CAHVOR equals
//! OpenCV's radial model with `k1 = r1`, `k2 = r2`.

use nalgebra::{Matrix2x3, Matrix3, SMatrix, SVector, Vector2, Vector3};

use super::cahv::Cahv;
use super::ray::Ray;
use crate::error::{Error, Result};

/// Number of CAHVOR parameters.
pub const CAHVOR_PARAMS: usize = 18;

/// A CAHVOR camera model. `C` in m (world frame, BF in teachless); `A` and `O` unit vectors;
/// `H`, `V` in px; `R = (r0, r1, r2)` dimensionless.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Cahvor {
    /// Entrance pupil (m).
    pub c: Vector3<f64>,
    /// Unit sensor axis.
    pub a: Vector3<f64>,
    /// Horizontal vector (px).
    pub h: Vector3<f64>,
    /// Vertical vector (px).
    pub v: Vector3<f64>,
    /// Unit optical axis of the radial distortion.
    pub o: Vector3<f64>,
    /// Radial distortion terms `(r0, r1, r2)`.
    pub r: Vector3<f64>,
}

/// A projection with its partial derivatives (see [`Cahvor::project_with_partials`]).
#[derive(Debug, Clone, Copy)]
pub struct Projection {
    /// Image position (px).
    pub uv: Vector2<f64>,
    /// `∂(u, v)/∂P`, px per metre.
    pub d_point: Matrix2x3<f64>,
    /// `∂(u, v)/∂(C A H V O R)`, in the order of [`Cahvor::to_params`].
    pub d_params: SMatrix<f64, 2, 18>,
}

impl From<Cahv> for Cahvor {
    /// The CAHVOR model equal to a CAHV model: `O = A`, `R = 0`.
    fn from(m: Cahv) -> Self {
        Cahvor {
            c: m.c,
            a: m.a,
            h: m.h,
            v: m.v,
            o: m.a,
            r: Vector3::zeros(),
        }
    }
}

impl Cahvor {
    /// The linear part `C A H V` of the model (drops `O` and `R`).
    pub fn cahv(&self) -> Cahv {
        Cahv {
            c: self.c,
            a: self.a,
            h: self.h,
            v: self.v,
        }
    }

    /// The 18 parameters in JPL order `C A H V O R`.
    pub fn to_params(&self) -> SVector<f64, 18> {
        let mut p = SVector::<f64, 18>::zeros();
        for (k, x) in [self.c, self.a, self.h, self.v, self.o, self.r]
            .iter()
            .enumerate()
        {
            p.fixed_rows_mut::<3>(3 * k).copy_from(x);
        }
        p
    }

    /// A model from 18 parameters in JPL order `C A H V O R` (not normalised; see
    /// [`Cahvor::validate`]).
    pub fn from_params(p: &SVector<f64, 18>) -> Self {
        let g = |k: usize| Vector3::new(p[3 * k], p[3 * k + 1], p[3 * k + 2]);
        Cahvor {
            c: g(0),
            a: g(1),
            h: g(2),
            v: g(3),
            o: g(4),
            r: g(5),
        }
    }

    /// Checks that the model can be used: finite parameters, unit `A` and `O` (to 1e-6),
    /// `H` and `V` not parallel to `A`, `O` within 90° of `A`, and a right-handed image frame
    /// (u right, v down, `(V × H)·A < 0`).
    pub fn validate(&self) -> Result<()> {
        if self.to_params().iter().any(|x| !x.is_finite()) {
            return Err(Error::InvalidModel("a parameter is NaN or infinite".into()));
        }
        for (name, x) in [("A", self.a), ("O", self.o)] {
            if (x.norm() - 1.0).abs() > 1e-6 {
                return Err(Error::InvalidModel(format!(
                    "|{name}| = {} is not 1",
                    x.norm()
                )));
            }
        }
        let int = self.cahv().internal();
        if int.hs < 1e-9 || int.vs < 1e-9 {
            return Err(Error::InvalidModel("H or V is parallel to A".into()));
        }
        if self.o.dot(&self.a) <= 0.0 {
            return Err(Error::InvalidModel(
                "O points away from A (more than 90° apart)".into(),
            ));
        }
        if self.v.cross(&self.h).dot(&self.a) >= 0.0 {
            return Err(Error::InvalidModel(
                "left-handed image frame ((V × H)·A ≥ 0)".into(),
            ));
        }
        Ok(())
    }

    /// Projects a world point (m) to pixels, or an error saying why it has no image: behind
    /// the camera (`(P − C)·A ≤ 0`), or in front but outside what the distortion maps.
    /// `index` names the point in the error.
    pub fn project_checked(&self, p: &Vector3<f64>, index: usize) -> Result<Vector2<f64>> {
        if let Some(uv) = self.project(p) {
            return Ok(uv);
        }
        let d = p - self.c;
        if d.dot(&self.a) <= 0.0 {
            return Err(Error::BehindCamera {
                index,
                x: p.x,
                y: p.y,
                z: p.z,
            });
        }
        let reason = if d.dot(&self.o) <= 0.0 {
            format!(
                "it is behind the distortion's axis O, {:.1}° from A ((P − C)·O ≤ 0)",
                self.o.angle(&self.a).to_degrees()
            )
        } else {
            format!(
                "the radial distortion R = [{}, {}, {}] turns its ray behind the camera",
                self.r[0], self.r[1], self.r[2]
            )
        };
        Err(Error::OutsideModel {
            index,
            x: p.x,
            y: p.y,
            z: p.z,
            reason,
        })
    }

    /// Projects a world point (m) to pixels; `None` if it is behind the camera
    /// (`(P − C)·O ≤ 0` or `p'·A ≤ 0`) or the result is not finite.
    ///
    /// ```
    /// use nalgebra::Vector3;
    /// use teachless::camera::Cahvor;
    /// // A camera at the origin looking along +z: f = 800 px, principal point (320, 240),
    /// // no distortion (O = A, R = 0). Then u = (P·H)/(P·A), v = (P·V)/(P·A).
    /// let cam = Cahvor {
    ///     c: Vector3::zeros(),
    ///     a: Vector3::z(),
    ///     h: Vector3::new(800.0, 0.0, 320.0),
    ///     v: Vector3::new(0.0, 800.0, 240.0),
    ///     o: Vector3::z(),
    ///     r: Vector3::zeros(),
    /// };
    /// let uv = cam.project(&Vector3::new(0.1, 0.05, 2.0)).unwrap();
    /// assert!((uv.x - 360.0).abs() < 1e-12 && (uv.y - 260.0).abs() < 1e-12);
    /// // A point behind the camera has no image.
    /// assert!(cam.project(&Vector3::new(0.0, 0.0, -1.0)).is_none());
    /// ```
    #[inline]
    pub fn project(&self, p: &Vector3<f64>) -> Option<Vector2<f64>> {
        let d = p - self.c;
        let omega = d.dot(&self.o);
        if omega <= 0.0 {
            return None;
        }
        let lambda = d - omega * self.o;
        let tau = lambda.norm_squared() / (omega * omega);
        let mu = self.r[0] + tau * (self.r[1] + tau * self.r[2]);
        let dp = d + mu * lambda;
        let alpha = dp.dot(&self.a);
        if alpha <= 0.0 || !alpha.is_finite() {
            return None;
        }
        Some(Vector2::new(
            dp.dot(&self.h) / alpha,
            dp.dot(&self.v) / alpha,
        ))
    }

    /// Projects a world point and returns `∂(u, v)/∂P` (px/m); `None` behind the camera.
    ///
    /// Chain rule through `p' = p + μ λ`:
    /// `∂p'/∂p = I + μ (I − O Oᵀ) + λ ∂μ/∂p`, `∂μ/∂p = (r1 + 2 r2 τ) ∂τ/∂p`,
    /// `∂τ/∂p = 2 λᵀ/ω² − 2 τ Oᵀ/ω` (using `λ ⊥ O`), and
    /// `∂u/∂p' = (H − u A)ᵀ/α`, `∂v/∂p' = (V − v A)ᵀ/α`.
    #[inline]
    pub fn project_with_jacobian(
        &self,
        p: &Vector3<f64>,
    ) -> Option<(Vector2<f64>, Matrix2x3<f64>)> {
        let k = self.kernel(p)?;
        Some((k.uv, k.duv_ddp * k.ddp_dp))
    }

    /// Projects a world point and returns the partial derivatives of `(u, v)` with respect to
    /// the point and to all 18 parameters (the analytic Jacobian used by the fit, cf. JPL
    /// `cmod_cahvor_3d_to_2d` partials). `None` behind the camera.
    ///
    /// Beyond [`Cahvor::project_with_jacobian`]: `∂/∂C = −∂/∂P`; `∂u/∂A = −u p'ᵀ/α`,
    /// `∂u/∂H = p'ᵀ/α` (and likewise for v with `V`); through `O`: `∂ω/∂O = pᵀ`,
    /// `∂λ/∂O = −(O pᵀ + ω I)`, `∂τ/∂O = −2 λᵀ/ω − 2 τ pᵀ/ω`,
    /// `∂p'/∂O = μ ∂λ/∂O + λ (r1 + 2 r2 τ) ∂τ/∂O`; through `R`: `∂p'/∂R = λ [1, τ, τ²]`.
    pub fn project_with_partials(&self, p: &Vector3<f64>) -> Option<Projection> {
        let k = self.kernel(p)?;
        let d_point = k.duv_ddp * k.ddp_dp;
        let mut d_params = SMatrix::<f64, 2, 18>::zeros();
        // C
        d_params.fixed_view_mut::<2, 3>(0, 0).copy_from(&(-d_point));
        // A, H, V (direct dependence of u = p'·H / p'·A)
        let dpt = k.dp.transpose() / k.alpha;
        d_params
            .fixed_view_mut::<1, 3>(0, 3)
            .copy_from(&(-k.uv.x * dpt));
        d_params
            .fixed_view_mut::<1, 3>(1, 3)
            .copy_from(&(-k.uv.y * dpt));
        d_params.fixed_view_mut::<1, 3>(0, 6).copy_from(&dpt);
        d_params.fixed_view_mut::<1, 3>(1, 9).copy_from(&dpt);
        // O
        let dlambda_do = -(self.o * k.d.transpose() + k.omega * Matrix3::identity());
        let dtau_do =
            -2.0 * k.lambda.transpose() / k.omega - 2.0 * k.tau * k.d.transpose() / k.omega;
        let ddp_do = k.mu * dlambda_do + k.lambda * (k.dmu_dtau * dtau_do);
        d_params
            .fixed_view_mut::<2, 3>(0, 12)
            .copy_from(&(k.duv_ddp * ddp_do));
        // R
        let ddp_dr = Matrix3::from_columns(&[k.lambda, k.tau * k.lambda, k.tau * k.tau * k.lambda]);
        d_params
            .fixed_view_mut::<2, 3>(0, 15)
            .copy_from(&(k.duv_ddp * ddp_dr));
        Some(Projection {
            uv: k.uv,
            d_point,
            d_params,
        })
    }

    /// The intermediate quantities of one projection, shared by the Jacobians.
    #[inline]
    fn kernel(&self, p: &Vector3<f64>) -> Option<Kernel> {
        let d = p - self.c;
        let omega = d.dot(&self.o);
        if omega <= 0.0 {
            return None;
        }
        let lambda = d - omega * self.o;
        let tau = lambda.norm_squared() / (omega * omega);
        let mu = self.r[0] + tau * (self.r[1] + tau * self.r[2]);
        let dmu_dtau = self.r[1] + 2.0 * self.r[2] * tau;
        let dp = d + mu * lambda;
        let alpha = dp.dot(&self.a);
        if alpha <= 0.0 || !alpha.is_finite() {
            return None;
        }
        let uv = Vector2::new(dp.dot(&self.h) / alpha, dp.dot(&self.v) / alpha);
        let duv_ddp = Matrix2x3::from_rows(&[
            ((self.h - uv.x * self.a) / alpha).transpose(),
            ((self.v - uv.y * self.a) / alpha).transpose(),
        ]);
        let oo = self.o * self.o.transpose();
        let dtau_dp =
            2.0 * lambda.transpose() / (omega * omega) - 2.0 * tau * self.o.transpose() / omega;
        let ddp_dp =
            Matrix3::identity() + mu * (Matrix3::identity() - oo) + lambda * (dmu_dtau * dtau_dp);
        Some(Kernel {
            d,
            omega,
            lambda,
            tau,
            mu,
            dmu_dtau,
            dp,
            alpha,
            uv,
            duv_ddp,
            ddp_dp,
        })
    }

    /// The ray through pixel `uv` (JPL `cmod_cahvor_2d_to_3d`, exact variant).
    ///
    /// First the undistorted ray `rr` of the linear model ([`Cahv::unproject`]); then, writing
    /// `rr = ω O + λ` and `τ = λ·λ/ω²`, the true direction is `ω O + x λ` where `x` solves
    /// `k5 x⁵ + k3 x³ + k1 x = 1` with `k1 = 1 + r0`, `k3 = r1 τ`, `k5 = r2 τ²` (Newton's
    /// method from `x = 1 − μ`, to machine precision): this inverts `p' = p + μ(τ) λ`, which
    /// scales the off-axis part by `1 + μ`.
    pub fn unproject(&self, uv: &Vector2<f64>) -> Ray {
        let rr = self.cahv().unproject(uv).direction;
        let omega = rr.dot(&self.o);
        let lambda = rr - omega * self.o;
        let tau = lambda.norm_squared() / (omega * omega);
        let k1 = 1.0 + self.r[0];
        let k3 = self.r[1] * tau;
        let k5 = self.r[2] * tau * tau;
        let mut x = 1.0 - (self.r[0] + k3 + k5);
        for _ in 0..100 {
            let x2 = x * x;
            let poly = ((k5 * x2 + k3) * x2 + k1) * x - 1.0;
            let deriv = (5.0 * k5 * x2 + 3.0 * k3) * x2 + k1;
            if deriv == 0.0 {
                break;
            }
            let dx = poly / deriv;
            x -= dx;
            if dx.abs() < 1e-15 {
                break;
            }
        }
        Ray {
            origin: self.c,
            direction: (rr - (1.0 - x) * lambda).normalize(),
        }
    }
}

/// Intermediate values of the CAHVOR projection of one point.
struct Kernel {
    d: Vector3<f64>,
    omega: f64,
    lambda: Vector3<f64>,
    tau: f64,
    mu: f64,
    dmu_dtau: f64,
    dp: Vector3<f64>,
    alpha: f64,
    uv: Vector2<f64>,
    duv_ddp: Matrix2x3<f64>,
    ddp_dp: Matrix3<f64>,
}
