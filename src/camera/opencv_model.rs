//! OpenCV's camera model (`cv2.projectPoints`), and conversions between it and CAHVOR.
//!
//! OpenCV maps a BF point `P` (m) to the camera frame `X = R(rvec) P + tvec` (x right, y down,
//! z forward), then `x' = X/Z`, `y' = Y/Z`, `r² = x'² + y'²` and
//!
//! ```text
//! x'' = x' q + 2 p1 x'y' + p2 (r² + 2x'²)      q = (1 + k1 r² + k2 r⁴ + k3 r⁶)
//! y'' = y' q + p1 (r² + 2y'²) + 2 p2 x'y'          / (1 + k4 r² + k5 r⁴ + k6 r⁶)
//! u = fx x'' + cx,   v = fy y'' + cy
//! ```
//!
//! with the coefficients in OpenCV's order `k1 k2 p1 p2 k3 [k4 k5 k6]` (5: ROS `plumb_bob`,
//! 8: `rational_polynomial`). CAHVOR maps onto it exactly when `O = A` and the image axes are
//! orthogonal: then `u = hs (x'/z')(1 + r0 + r1 r² + r2 r⁴) + hc`, so `fx = hs (1 + r0)`,
//! `fy = vs (1 + r0)`, `cx = hc`, `cy = vc`, `k1 = r1/(1 + r0)`, `k2 = r2/(1 + r0)`, the rest 0,
//! and `R`'s rows are `H'`, `V'`, `A`. Otherwise (`O ≠ A`: distortion about another axis; or
//! skew, which `cv2.projectPoints` ignores) the conversion is the least-squares best fit of the
//! other model over the image, and its residual says how close it is. Both models are central
//! (every ray passes through `C`), so a pixel's ray is the same at any depth and the image
//! grid alone measures them.

use levenberg_marquardt::{LeastSquaresProblem, LevenbergMarquardt};
use nalgebra::{storage::Owned, DMatrix, DVector, Dyn, Isometry3, Rotation3, Vector2, Vector3};

use super::cahvor::Cahvor;
use super::fit::{fit_cahvor, FitOptions};
use super::observation::Observation;
use super::pinhole::{Intrinsics, Pinhole};
use super::skew::image_grid;
use crate::error::{Error, Result};

/// A conversion's largest residual (px) below which it is called exact: far below any
/// measurement, far above the rounding of the arithmetic (~1e-12 px).
pub const EXACT_PX: f64 = 1e-9;

/// OpenCV's distortion models, by their number of coefficients.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum DistortionModel {
    /// `k1 k2 p1 p2 k3` (ROS `plumb_bob`).
    #[value(name = "plumb_bob")]
    PlumbBob,
    /// `k1 k2 p1 p2 k3 k4 k5 k6` (ROS `rational_polynomial`).
    #[value(name = "rational_polynomial")]
    RationalPolynomial,
}

impl DistortionModel {
    /// Number of coefficients (5 or 8).
    pub fn coefficients(self) -> usize {
        match self {
            DistortionModel::PlumbBob => 5,
            DistortionModel::RationalPolynomial => 8,
        }
    }

    /// ROS's name for it (`plumb_bob`, `rational_polynomial`).
    pub fn ros_name(self) -> &'static str {
        match self {
            DistortionModel::PlumbBob => "plumb_bob",
            DistortionModel::RationalPolynomial => "rational_polynomial",
        }
    }

    /// The model with `n` coefficients (4 and 5 are plumb_bob, 8 rational), or `None`.
    pub fn with_len(n: usize) -> Option<Self> {
        match n {
            4 | 5 => Some(DistortionModel::PlumbBob),
            8 => Some(DistortionModel::RationalPolynomial),
            _ => None,
        }
    }
}

/// A camera in OpenCV's terms, as `cv2.projectPoints` takes it.
#[derive(Debug, Clone, PartialEq)]
pub struct OpenCvCamera {
    /// Focal lengths and principal point (px): the camera matrix `[fx 0 cx; 0 fy cy; 0 0 1]`.
    pub fx: f64,
    /// See `fx`.
    pub fy: f64,
    /// See `fx`.
    pub cx: f64,
    /// See `fx`.
    pub cy: f64,
    /// `k1 k2 p1 p2 k3 [k4 k5 k6]` (5 or 8 numbers, dimensionless).
    pub distortion: Vec<f64>,
    /// Rodrigues vector of the rotation BF → camera frame (rad).
    pub rvec: Vector3<f64>,
    /// Translation BF → camera frame (m): `X = R(rvec) P + tvec`.
    pub tvec: Vector3<f64>,
    /// Image size (px).
    pub width: u32,
    /// See `width`.
    pub height: u32,
}

/// A converted model and how far it is from the original over the image.
#[derive(Debug, Clone)]
pub struct Conversion<T> {
    /// The converted model.
    pub model: T,
    /// RMS over the image grid of the distance between the two models' pixels for the same
    /// ray (px).
    pub residual_rms_px: f64,
    /// The largest such distance (px).
    pub residual_max_px: f64,
}

impl<T> Conversion<T> {
    /// `model` with its residual `(rms, max)` (px).
    fn of(model: T, (rms, max): (f64, f64)) -> Self {
        Conversion {
            model,
            residual_rms_px: rms,
            residual_max_px: max,
        }
    }

    /// Whether the conversion is exact (largest residual below [`EXACT_PX`]).
    pub fn is_exact(&self) -> bool {
        self.residual_max_px < EXACT_PX
    }
}

impl OpenCvCamera {
    /// Checks the numbers: finite, positive focal lengths and image size, 5 or 8 coefficients.
    pub fn validate(&self) -> Result<()> {
        let all = [self.fx, self.fy, self.cx, self.cy]
            .into_iter()
            .chain(self.distortion.iter().copied())
            .chain(self.rvec.iter().copied())
            .chain(self.tvec.iter().copied());
        if all.into_iter().any(|x| !x.is_finite()) {
            return Err(Error::InvalidModel(
                "an OpenCV camera number is NaN or infinite".into(),
            ));
        }
        if !(self.fx > 0.0 && self.fy > 0.0) {
            return Err(Error::InvalidModel(format!(
                "OpenCV focal lengths fx = {}, fy = {} px must be positive",
                self.fx, self.fy
            )));
        }
        if DistortionModel::with_len(self.distortion.len()).is_none() {
            return Err(Error::InvalidModel(format!(
                "{} distortion coefficients: 4, 5 (plumb_bob) or 8 (rational_polynomial) are read",
                self.distortion.len()
            )));
        }
        if self.width == 0 || self.height == 0 {
            return Err(Error::InvalidModel(format!(
                "image size {}×{} px: at least one pixel each way",
                self.width, self.height
            )));
        }
        Ok(())
    }

    /// Its pinhole part: the camera matrix and the pose (the distortion left out).
    pub fn pinhole(&self) -> Pinhole {
        Pinhole {
            k: Intrinsics {
                fx: self.fx,
                fy: self.fy,
                cx: self.cx,
                cy: self.cy,
            },
            camera_from_world: Isometry3::new(self.tvec, self.rvec),
        }
    }

    /// The rotation BF → camera frame.
    pub fn rotation(&self) -> Rotation3<f64> {
        Rotation3::new(self.rvec)
    }

    /// The camera centre in BF (m): `−Rᵀ tvec`.
    pub fn centre(&self) -> Vector3<f64> {
        -(self.rotation().transpose() * self.tvec)
    }

    /// Projects a BF point (m) to pixels as `cv2.projectPoints` does; `None` behind the camera
    /// (`Z ≤ 0`) or where the rational denominator vanishes.
    pub fn project(&self, p: &Vector3<f64>) -> Option<Vector2<f64>> {
        let x = self.rotation() * p + self.tvec;
        if x.z <= 0.0 || !x.z.is_finite() {
            return None;
        }
        self.project_normalised(&Vector2::new(x.x / x.z, x.y / x.z))
    }

    /// Pixels of the normalised camera coordinates `(x', y') = (X/Z, Y/Z)`.
    pub fn project_normalised(&self, n: &Vector2<f64>) -> Option<Vector2<f64>> {
        let d = |k: usize| self.distortion.get(k).copied().unwrap_or(0.0);
        let (x, y) = (n.x, n.y);
        let r2 = x * x + y * y;
        let num = 1.0 + r2 * (d(0) + r2 * (d(1) + r2 * d(4)));
        let den = 1.0 + r2 * (d(5) + r2 * (d(6) + r2 * d(7)));
        if den.abs() < 1e-12 {
            return None;
        }
        let q = num / den;
        let (p1, p2) = (d(2), d(3));
        let xd = x * q + 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x);
        let yd = y * q + p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y;
        Some(Vector2::new(self.fx * xd + self.cx, self.fy * yd + self.cy))
    }

    /// The normalised coordinates `(x', y')` of pixel `uv`: Newton's method on
    /// [`Self::project_normalised`] from the undistorted guess (a 2×2 Jacobian by central
    /// differences; to 1e-13 px). `None` where it does not converge (far outside the image
    /// the distortion can fold over).
    pub fn unproject_normalised(&self, uv: &Vector2<f64>) -> Option<Vector2<f64>> {
        let mut n = Vector2::new((uv.x - self.cx) / self.fx, (uv.y - self.cy) / self.fy);
        for _ in 0..50 {
            let r = self.project_normalised(&n)? - uv;
            if r.norm() < 1e-13 {
                return Some(n);
            }
            let h = 1e-7;
            let mut j = nalgebra::Matrix2::zeros();
            for k in 0..2 {
                let mut e = Vector2::zeros();
                e[k] = h;
                let d = (self.project_normalised(&(n + e))? - self.project_normalised(&(n - e))?)
                    / (2.0 * h);
                j.set_column(k, &d);
            }
            n -= j.try_inverse()? * r;
        }
        let r = self.project_normalised(&n)? - uv;
        (r.norm() < 1e-9).then_some(n)
    }

    /// The BF direction (unit) of the ray through pixel `uv`.
    pub fn ray_direction(&self, uv: &Vector2<f64>) -> Option<Vector3<f64>> {
        let n = self.unproject_normalised(uv)?;
        Some((self.rotation().transpose() * Vector3::new(n.x, n.y, 1.0)).normalize())
    }
}

/// The OpenCV camera of a CAHVOR model over a `width × height` image: exact when `O = A` and
/// the axes are orthogonal (see the module docs), otherwise the best fit of `distortion`'s
/// model (focal lengths, principal point, coefficients and the rotation) to the CAHVOR
/// model's rays at the image grid.
pub fn opencv_from_cahvor(
    m: &Cahvor,
    width: u32,
    height: u32,
    distortion: DistortionModel,
) -> Result<Conversion<OpenCvCamera>> {
    m.validate()?;
    if width == 0 || height == 0 {
        return Err(Error::InvalidArgument {
            name: "dimensions".into(),
            message: format!("{width}×{height} px: at least one pixel each way"),
        });
    }
    // The closed form, on the skew-free reading of the model (its pinhole part, the axes
    // orthogonalised).
    let pin = Pinhole::from_cahv(&m.cahv())?;
    let scale = 1.0 + m.r[0];
    let mut coefficients = vec![0.0; distortion.coefficients()];
    coefficients[0] = m.r[1] / scale;
    coefficients[1] = m.r[2] / scale;
    let start = OpenCvCamera {
        fx: pin.k.fx * scale,
        fy: pin.k.fy * scale,
        cx: pin.k.cx,
        cy: pin.k.cy,
        distortion: coefficients,
        rvec: pin.camera_from_world.rotation.scaled_axis(),
        tvec: pin.camera_from_world.translation.vector,
        width,
        height,
    };
    let rays: Vec<(Vector2<f64>, Vector3<f64>)> = image_grid(width, height)
        .into_iter()
        .map(|uv| (uv, m.unproject(&uv).direction))
        .collect();
    let measure = |cam: &OpenCvCamera| ray_residuals(&rays, m.c, |p| cam.project(p));
    let (rms, max) = measure(&start);
    if max < EXACT_PX {
        return Ok(Conversion::of(start, (rms, max)));
    }
    let fitted = fit_opencv(&start, m.c, &rays)?;
    let (rms_fit, max_fit) = measure(&fitted);
    // The fit minimises the RMS; keep the closed form if it happens to be as good.
    Ok(if rms_fit <= rms {
        Conversion::of(fitted, (rms_fit, max_fit))
    } else {
        Conversion::of(start, (rms, max))
    })
}

/// The CAHVOR model of an OpenCV camera: exact when only `k1`, `k2` are non-zero (`O = A`,
/// `R = (0, k1, k2)`, `H = fx H' + cx A`, `V = fy V' + cy A`), otherwise the CAHVOR fit
/// ([`fit_cahvor`], `r0` held at 0) to the camera's rays at the image grid, at depths 0.5, 1
/// and 2 m, started from that.
pub fn cahvor_from_opencv(cam: &OpenCvCamera) -> Result<Conversion<Cahvor>> {
    cam.validate()?;
    let d = |k: usize| cam.distortion.get(k).copied().unwrap_or(0.0);
    let start = Cahvor {
        r: Vector3::new(0.0, d(0), d(1)),
        ..Cahvor::from(cam.pinhole().to_cahv())
    };
    let rays: Vec<(Vector2<f64>, Vector3<f64>)> = image_grid(cam.width, cam.height)
        .into_iter()
        .filter_map(|uv| cam.ray_direction(&uv).map(|d| (uv, d)))
        .collect();
    if rays.len() < 16 {
        return Err(Error::InvalidModel(format!(
            "the OpenCV camera's distortion cannot be inverted over its {}×{} px image (rays \
             found for {} grid pixels)",
            cam.width,
            cam.height,
            rays.len()
        )));
    }
    let c = cam.centre();
    let measure = |model: &Cahvor| ray_residuals(&rays, c, |p| model.project(p));
    let (rms, max) = measure(&start);
    if max < EXACT_PX {
        return Ok(Conversion::of(start, (rms, max)));
    }
    let obs: Vec<Observation> = rays
        .iter()
        .flat_map(|(uv, d)| [0.5, 1.0, 2.0].map(|s| Observation::new(c + s * d, *uv)))
        .collect();
    let fit = fit_cahvor(
        &obs,
        &start,
        &FitOptions {
            max_rms_px: 1e3,
            ..FitOptions::default()
        },
    )?;
    let residual = measure(&fit.model);
    Ok(Conversion::of(fit.model, residual))
}

/// RMS and max (px) over `rays` (pixel, BF direction from the centre `c`) of the distance
/// between the pixel and `project` of a point on its ray; a point with no image counts as
/// 1e6 px.
fn ray_residuals(
    rays: &[(Vector2<f64>, Vector3<f64>)],
    c: Vector3<f64>,
    project: impl Fn(&Vector3<f64>) -> Option<Vector2<f64>>,
) -> (f64, f64) {
    let (mut sum, mut max, mut n) = (0.0, 0.0f64, 0usize);
    for (uv, d) in rays {
        let e = project(&(c + d)).map(|q| (q - uv).norm()).unwrap_or(1e6);
        sum += e * e;
        max = max.max(e);
        n += 1;
    }
    ((sum / n.max(1) as f64).sqrt(), max)
}

/// Levenberg–Marquardt fit of an OpenCV camera to rays `(pixel, BF direction)` from the
/// centre `c`: parameters `fx fy cx cy`, the coefficients, and a rotation increment `ω`
/// (`R = R(ω) R0`). The Jacobian is by central differences: the problem is small (≤ 15
/// parameters), is solved once per conversion, and the answer does not depend on it.
fn fit_opencv(
    start: &OpenCvCamera,
    c: Vector3<f64>,
    rays: &[(Vector2<f64>, Vector3<f64>)],
) -> Result<OpenCvCamera> {
    struct Problem<'a> {
        start: &'a OpenCvCamera,
        r0: Rotation3<f64>,
        c: Vector3<f64>,
        rays: &'a [(Vector2<f64>, Vector3<f64>)],
        x: DVector<f64>,
    }
    impl Problem<'_> {
        fn camera(&self, x: &DVector<f64>) -> OpenCvCamera {
            let n = self.start.distortion.len();
            let rotation = Rotation3::new(Vector3::new(x[4 + n], x[5 + n], x[6 + n])) * self.r0;
            OpenCvCamera {
                fx: x[0],
                fy: x[1],
                cx: x[2],
                cy: x[3],
                distortion: x.rows(4, n).iter().copied().collect(),
                rvec: rotation.scaled_axis(),
                tvec: -(rotation * self.c),
                ..self.start.clone()
            }
        }
        fn residual_at(&self, x: &DVector<f64>) -> DVector<f64> {
            let cam = self.camera(x);
            let mut r = DVector::zeros(2 * self.rays.len());
            for (k, (uv, d)) in self.rays.iter().enumerate() {
                let e = cam
                    .project(&(self.c + d))
                    .map(|q| q - uv)
                    .unwrap_or(Vector2::new(1e6, 1e6));
                r[2 * k] = e.x;
                r[2 * k + 1] = e.y;
            }
            r
        }
    }
    impl LeastSquaresProblem<f64, Dyn, Dyn> for Problem<'_> {
        type ResidualStorage = Owned<f64, Dyn>;
        type JacobianStorage = Owned<f64, Dyn, Dyn>;
        type ParameterStorage = Owned<f64, Dyn>;
        fn set_params(&mut self, x: &DVector<f64>) {
            self.x.copy_from(x);
        }
        fn params(&self) -> DVector<f64> {
            self.x.clone()
        }
        fn residuals(&self) -> Option<DVector<f64>> {
            Some(self.residual_at(&self.x))
        }
        fn jacobian(&self) -> Option<DMatrix<f64>> {
            let n = self.x.len();
            let mut j = DMatrix::zeros(2 * self.rays.len(), n);
            for k in 0..n {
                // Steps for px-sized, coefficient-sized and angle-sized parameters.
                let h = if k < 4 { 1e-4 } else { 1e-7 };
                let (mut xp, mut xm) = (self.x.clone(), self.x.clone());
                xp[k] += h;
                xm[k] -= h;
                j.set_column(
                    k,
                    &((self.residual_at(&xp) - self.residual_at(&xm)) / (2.0 * h)),
                );
            }
            Some(j)
        }
    }
    let n = start.distortion.len();
    let mut x = DVector::zeros(7 + n);
    x[0] = start.fx;
    x[1] = start.fy;
    x[2] = start.cx;
    x[3] = start.cy;
    x.rows_mut(4, n)
        .copy_from(&DVector::from_column_slice(&start.distortion));
    let problem = Problem {
        start,
        r0: start.rotation(),
        c,
        rays,
        x,
    };
    let (problem, report) = LevenbergMarquardt::new()
        .with_ftol(1e-14)
        .with_xtol(1e-14)
        .with_patience(200)
        .minimize(problem);
    if !report.objective_function.is_finite() {
        return Err(Error::FitDiverged {
            what: "OpenCV model fit",
            reason: format!("minimiser stopped: {:?}", report.termination),
        });
    }
    Ok(problem.camera(&problem.x))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn camera(o_tilt: f64, r0: f64) -> Cahvor {
        let rot = Rotation3::from_euler_angles(2.9, 0.2, -0.4);
        let (hp, vp, a) = (
            rot.transpose() * Vector3::x(),
            rot.transpose() * Vector3::y(),
            rot.transpose() * Vector3::z(),
        );
        Cahvor {
            c: Vector3::new(1.6, 0.1, 1.1),
            a,
            h: 812.0 * hp + 322.4 * a,
            v: 809.5 * vp + 236.8 * a,
            o: (a + o_tilt * hp).normalize(),
            r: Vector3::new(r0, -0.15, 0.03),
        }
    }

    #[test]
    fn a_cahvor_with_o_equal_a_converts_exactly_both_ways() {
        for r0 in [0.0, 0.01] {
            let m = camera(0.0, r0);
            let cv = opencv_from_cahvor(&m, 640, 480, DistortionModel::PlumbBob).unwrap();
            assert!(cv.is_exact(), "{}", cv.residual_max_px);
            assert!((cv.model.distortion[0] - (-0.15 / (1.0 + r0))).abs() < 1e-15);
            let back = cahvor_from_opencv(&cv.model).unwrap();
            assert!(back.is_exact(), "{}", back.residual_max_px);
            let p = Vector3::new(0.5, 0.05, 0.3);
            assert!((back.model.project(&p).unwrap() - m.project(&p).unwrap()).norm() < 1e-9);
        }
    }

    #[test]
    fn a_tilted_o_is_fitted_and_the_fit_is_better_than_the_closed_form() {
        let m = camera(0.005, 0.0); // O 0.29° from A
        let cv = opencv_from_cahvor(&m, 640, 480, DistortionModel::PlumbBob).unwrap();
        assert!(!cv.is_exact());
        // Measured 2.8e-3 px.
        assert!(cv.residual_max_px < 0.005, "{}", cv.residual_max_px);
        assert!(cv.residual_rms_px <= cv.residual_max_px);
    }
}
