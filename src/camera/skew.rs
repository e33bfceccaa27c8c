//! The skew of a CAHV model's image axes: a chart of the skew-free models for the fit, and what
//! the skew costs a reader that ignores it.
//!
//! A CAHV model's image axes `H'`, `V'` (unit, normal to `A`) meet at the internal angle `θ`
//! (see [`super::Internal`]); a skew-free sensor has `θ = −π/2`. The paper's 18-parameter fit
//! leaves `θ` free, and fitted models come out a few 1e-5 rad off. Readers whose model has no
//! skew term (mrcal's CAHVOR, OpenCV's `projectPoints`, ROS `camera_info`) drop it and project
//! differently by up to a fraction of a pixel at the image corners.
//!
//! The skew-free models are `A = M e_z`, `H = hs M e_x + hc A`, `V = vs M e_y + vc A` for a
//! rotation `M` (camera to world: its columns are `H'`, `V'`, `A`). The fit's chart writes
//! `M = exp([ω]×) M0` around a base `M0`, so the CAHV part has 10 free numbers `(ω, hs, hc, vs,
//! vc)` instead of 11.

use nalgebra::{Matrix3, Rotation3, SMatrix, Vector2, Vector3};

use super::cahvor::Cahvor;
use super::pinhole::Pinhole;
use crate::error::{Error, Result};

/// The skew-free CAHV models around a base rotation, for the no-skew fit.
#[derive(Debug, Clone, Copy)]
pub(crate) struct SkewFreeChart {
    /// Base rotation, camera to world (columns `H'`, `V'`, `A` of the start model).
    m0: Matrix3<f64>,
}

/// The 7 numbers of the chart: rotation increment `ω` (rad) and `hs, hc, vs, vc` (px).
pub(crate) type SkewFreeParams = SMatrix<f64, 7, 1>;

impl SkewFreeChart {
    /// The chart around the skew-free model nearest `m` (its image axes orthogonalised
    /// symmetrically, as [`Pinhole::from_cahv`] does), and that model's parameters
    /// (`ω = 0`). Fails for a model that is not a camera (see [`Pinhole::from_cahv`]).
    pub(crate) fn around(m: &Cahvor) -> Result<(Self, SkewFreeParams)> {
        let p = Pinhole::from_cahv(&m.cahv())?;
        let m0 = p
            .camera_from_world
            .rotation
            .to_rotation_matrix()
            .matrix()
            .transpose();
        let mut x = SkewFreeParams::zeros();
        x[3] = p.k.fx;
        x[4] = p.k.cx;
        x[5] = p.k.fy;
        x[6] = p.k.cy;
        Ok((SkewFreeChart { m0 }, x))
    }

    /// `(A, H, V)` at chart parameters `x`.
    pub(crate) fn ahv(&self, x: &SkewFreeParams) -> (Vector3<f64>, Vector3<f64>, Vector3<f64>) {
        let m = self.rotation(x);
        let (hp, vp, a) = (m.column(0), m.column(1), m.column(2));
        (a.into_owned(), x[3] * hp + x[4] * a, x[5] * vp + x[6] * a)
    }

    fn rotation(&self, x: &SkewFreeParams) -> Matrix3<f64> {
        let w = Vector3::new(x[0], x[1], x[2]);
        Rotation3::from_scaled_axis(w).matrix() * self.m0
    }

    /// `∂(A, H, V)/∂(ω, hs, hc, vs, vc)` (9×7) at `x`.
    ///
    /// A column `e` of `M` moves as `d(exp([ω]×) e0) = −[M e]× J_l(ω) dω`, with the left
    /// Jacobian of SO(3) `J_l(ω) = I + (1 − cos φ)/φ² [ω]× + (φ − sin φ)/φ³ [ω]×²`, `φ = |ω|`.
    pub(crate) fn jacobian(&self, x: &SkewFreeParams) -> SMatrix<f64, 9, 7> {
        let w = Vector3::new(x[0], x[1], x[2]);
        let m = self.rotation(x);
        let jl = left_jacobian(&w);
        let d = |e: Vector3<f64>| -e.cross_matrix() * jl;
        let (hp, vp, a) = (
            m.column(0).into_owned(),
            m.column(1).into_owned(),
            m.column(2).into_owned(),
        );
        let (dhp, dvp, da) = (d(hp), d(vp), d(a));
        let mut j = SMatrix::<f64, 9, 7>::zeros();
        j.fixed_view_mut::<3, 3>(0, 0).copy_from(&da);
        j.fixed_view_mut::<3, 3>(3, 0)
            .copy_from(&(x[3] * dhp + x[4] * da));
        j.fixed_view_mut::<3, 3>(6, 0)
            .copy_from(&(x[5] * dvp + x[6] * da));
        j.fixed_view_mut::<3, 1>(3, 3).copy_from(&hp);
        j.fixed_view_mut::<3, 1>(3, 4).copy_from(&a);
        j.fixed_view_mut::<3, 1>(6, 5).copy_from(&vp);
        j.fixed_view_mut::<3, 1>(6, 6).copy_from(&a);
        j
    }
}

/// The left Jacobian of SO(3) at the rotation vector `w` (series below 1e-6 rad).
fn left_jacobian(w: &Vector3<f64>) -> Matrix3<f64> {
    let phi = w.norm();
    let k = w.cross_matrix();
    if phi < 1e-6 {
        return Matrix3::identity() + 0.5 * k + k * k / 6.0;
    }
    let (s, c) = phi.sin_cos();
    Matrix3::identity() + (1.0 - c) / (phi * phi) * k + (phi - s) / (phi * phi * phi) * (k * k)
}

/// The model a reader without a skew term makes of `m`: the same `Hs, Hc, Vs, Vc`, `O` and
/// `R`, with the image axes `H'`, `V'` orthogonalised symmetrically (as
/// [`Pinhole::from_cahv`] does). Equal to `m` when `m` has no skew.
pub fn skew_dropped(m: &Cahvor) -> Result<Cahvor> {
    let cahv = Pinhole::from_cahv(&m.cahv())?.to_cahv();
    Ok(Cahvor {
        c: cahv.c,
        a: cahv.a,
        h: cahv.h,
        v: cahv.v,
        ..*m
    })
}

/// Pixels of a regular grid over a `width × height` image, corners included, about every 10
/// px (at least 2 per side): where conversions and the skew's effect are measured.
pub fn image_grid(width: u32, height: u32) -> Vec<Vector2<f64>> {
    let steps = |n: u32| ((n as f64 / 10.0).ceil() as usize).max(1);
    let (nu, nv) = (steps(width), steps(height));
    let (umax, vmax) = (f64::from(width) - 1.0, f64::from(height) - 1.0);
    let mut grid = Vec::with_capacity((nu + 1) * (nv + 1));
    for j in 0..=nv {
        for i in 0..=nu {
            grid.push(Vector2::new(
                umax * i as f64 / nu as f64,
                vmax * j as f64 / nv as f64,
            ));
        }
    }
    grid
}

/// The image size to measure a model over: `dims` when given, otherwise twice the principal
/// point `(2 Hc, 2 Vc)` rounded (the image the model is centred in). Fails when neither is a
/// positive size.
pub fn measured_image(m: &Cahvor, dims: Option<(u32, u32)>) -> Result<(u32, u32)> {
    if let Some((w, h)) = dims {
        if w > 0 && h > 0 {
            return Ok((w, h));
        }
    }
    let int = m.cahv().internal();
    let (w, h) = ((2.0 * int.hc).round(), (2.0 * int.vc).round());
    if w >= 2.0 && h >= 2.0 && w.is_finite() && h.is_finite() {
        Ok((w as u32, h as u32))
    } else {
        Err(Error::InvalidModel(format!(
            "no image size is given and the principal point ({:.1}, {:.1}) px does not imply one",
            int.hc, int.vc
        )))
    }
}

/// Depths along each pixel's ray (m from the camera) at which a reading of a model is
/// compared with it: a cell's working range. (A reading that moves the camera's centre, as
/// mrcal's `.cahvor` reader does for a skewed model, is off by a depth-dependent amount.)
pub const READING_DEPTHS_M: [f64; 3] = [0.5, 1.0, 2.0];

/// The largest distance (px) between each pixel of a `width × height` grid and `reading`'s
/// projection of the points on that pixel's ray through `m` at [`READING_DEPTHS_M`]. A point
/// `reading` cannot image counts as off by the image diagonal.
pub fn reading_error_px(m: &Cahvor, reading: &Cahvor, width: u32, height: u32) -> f64 {
    let diagonal = f64::from(width).hypot(f64::from(height));
    let mut worst: f64 = 0.0;
    for uv in image_grid(width, height) {
        let ray = m.unproject(&uv);
        for s in READING_DEPTHS_M {
            let e = reading
                .project(&ray.at(s))
                .map(|q| (q - uv).norm())
                .unwrap_or(diagonal);
            worst = worst.max(e);
        }
    }
    worst
}

/// How far (px, over a `width × height` image) a reader that ignores skew and orthogonalises
/// the axes ([`skew_dropped`]) is off `m`.
pub fn skew_reader_error_px(m: &Cahvor, width: u32, height: u32) -> Result<f64> {
    Ok(reading_error_px(m, &skew_dropped(m)?, width, height))
}

/// The model mrcal makes of `m`'s `.cahvor` file (mrcal 2.2 `cahvor.py` and
/// `cameramodel.py`, read for this): `fx, fy, cx, cy = Hs, Vs, Hc, Vc`; the matrix `N` whose
/// rows are `H'`, `V'` and `A` as they are, not orthogonalised, taken as the rotation into the
/// camera frame with the translation `−N C`; that pose stored as a Rodrigues vector
/// (mrcal 2.2's `r_from_R(N)`, below) and the translation; and the distortion axis from
/// `N O`. For a
/// skew-free model this is `m` itself (to rounding); for a skewed one `r_from_R` of a matrix
/// that is not a rotation gives a rotation off by about the skew, and the centre implied by
/// the kept translation moves by that times the camera's distance from the BF origin.
pub fn mrcal_cahvor_reading(m: &Cahvor) -> Result<Cahvor> {
    m.validate()?;
    let int = m.cahv().internal();
    let hp = (m.h - int.hc * m.a) / int.hs;
    let vp = (m.v - int.vc * m.a) / int.vs;
    let n = Matrix3::from_rows(&[hp.transpose(), vp.transpose(), m.a.transpose()]);
    let t = -(n * m.c);
    let r = Rotation3::new(mrcal_r_from_r_matrix(&n));
    let rt = r.matrix();
    let (hq, vq, aq) = (
        rt.row(0).transpose(),
        rt.row(1).transpose(),
        rt.row(2).transpose(),
    );
    let o = n * m.o;
    let (alpha, beta) = (o.x.atan2(o.z), o.y.clamp(-1.0, 1.0).asin());
    let o_cam = Vector3::new(
        alpha.sin() * beta.cos(),
        beta.sin(),
        alpha.cos() * beta.cos(),
    );
    Ok(Cahvor {
        c: -(r.transpose() * t),
        a: aq,
        h: int.hs * hq + int.hc * aq,
        v: int.vs * vq + int.vc * aq,
        o: r.transpose() * o_cam,
        r: m.r,
    })
}

/// mrcal's `r_from_R` (mrcal 2.2, Debian's python3-mrcal: `r_from_R_core` in
/// poseutils-uses-autodiff.cc) on a matrix `n` that may not be a rotation: the axis from the
/// antisymmetric part `u = (n21 − n12, n02 − n20, n10 − n01)`, the angle `acos((tr n − 1)/2)`,
/// `r = u/|u| θ`; `u/2` where `u` vanishes or the angle is within 1e-10 of 0 or π. (Later mrcal
/// takes the angle from `|u|` where that is better conditioned, and reads a skewed file
/// differently.)
fn mrcal_r_from_r_matrix(n: &Matrix3<f64>) -> Vector3<f64> {
    let u = Vector3::new(
        n[(2, 1)] - n[(1, 2)],
        n[(0, 2)] - n[(2, 0)],
        n[(1, 0)] - n[(0, 1)],
    );
    let costh = (n.trace() - 1.0) / 2.0;
    if u.amax() > 1e-10 && costh.abs() < 1.0 - 1e-10 {
        u / u.norm() * costh.acos()
    } else {
        u / 2.0
    }
}

/// A model's skew and what it costs a reader without a skew term, for files' comments and
/// warnings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SkewReport {
    /// [`skew_rad`] of the model (rad).
    pub skew_rad: f64,
    /// [`skew_reader_error_px`] over the image (px).
    pub reader_max_px: f64,
    /// How far mrcal's reading of the `.cahvor` file ([`mrcal_cahvor_reading`]) is off over
    /// the image ([`reading_error_px`], px).
    pub mrcal_cahvor_max_px: f64,
    /// The image it was measured over (px), see [`measured_image`].
    pub image: (u32, u32),
}

impl SkewReport {
    /// The report of `m` over its image (`dims`, or the one [`measured_image`] implies).
    pub fn of(m: &Cahvor, dims: Option<(u32, u32)>) -> Result<Self> {
        let image = measured_image(m, dims)?;
        Ok(SkewReport {
            skew_rad: skew_rad(m),
            reader_max_px: skew_reader_error_px(m, image.0, image.1)?,
            mrcal_cahvor_max_px: reading_error_px(m, &mrcal_cahvor_reading(m)?, image.0, image.1),
            image,
        })
    }

    /// Whether the model is skew-free to the arithmetic (readers without skew read it exactly).
    pub fn is_skew_free(&self) -> bool {
        self.reader_max_px <= 1e-9
    }

    /// One line saying so, for a file's comment or a warning.
    pub fn comment(&self) -> String {
        let (w, h) = self.image;
        if self.is_skew_free() {
            format!(
                "skew-free (image axes orthogonal to {:.1e} rad): mrcal, OpenCV and ROS read it \
                 exactly",
                self.skew_rad
            )
        } else {
            format!(
                "skew: the image axes are {:.2e} rad from orthogonal; a reader that ignores skew \
                 and orthogonalises the axes is off by up to {:.3} px over the {w}x{h} image, \
                 mrcal's .cahvor reader (which keeps the skewed axes) by up to {:.3} px at \
                 0.5-2 m; fit with --no-skew (the engine: [teach] camera_no_skew), or give mrcal \
                 `teachless camera convert --to cameramodel`",
                self.skew_rad, self.reader_max_px, self.mrcal_cahvor_max_px
            )
        }
    }
}

/// The internal angle's departure from orthogonal axes, `θ + π/2` (rad).
pub fn skew_rad(m: &Cahvor) -> f64 {
    m.cahv().internal().theta + std::f64::consts::FRAC_PI_2
}

#[cfg(test)]
mod tests {
    use super::*;

    fn skewed() -> Cahvor {
        let a: Vector3<f64> = Vector3::new(0.1, -0.2, 1.0).normalize();
        let hp: Vector3<f64> = a.cross(&Vector3::y()).normalize();
        let vp = a.cross(&hp);
        let hp = (hp + 1e-4 * vp).normalize(); // 1e-4 rad of skew
        Cahvor {
            c: Vector3::new(0.1, 0.2, -0.5),
            a,
            h: 800.0 * hp + 320.0 * a,
            v: 780.0 * vp + 240.0 * a,
            o: Vector3::new(0.12, -0.18, 1.0).normalize(),
            r: Vector3::new(0.0, -0.2, 0.05),
        }
    }

    #[test]
    fn the_chart_starts_skew_free_and_its_jacobian_matches_differences() {
        let m = skewed();
        assert!(skew_rad(&m).abs() > 5e-5);
        let (chart, x0) = SkewFreeChart::around(&m).unwrap();
        let (a, h, v) = chart.ahv(&x0);
        let free = Cahvor { a, h, v, ..m };
        assert!(skew_rad(&free).abs() < 1e-14, "{}", skew_rad(&free));
        // At a point away from the base (ω ≠ 0), central differences agree.
        let mut x = x0;
        x[0] = 0.02;
        x[1] = -0.03;
        x[2] = 0.01;
        let j = chart.jacobian(&x);
        for k in 0..7 {
            let step = if k < 3 { 1e-6 } else { 1e-4 };
            let (mut xp, mut xm) = (x, x);
            xp[k] += step;
            xm[k] -= step;
            let (ap, hp, vp) = chart.ahv(&xp);
            let (am, hm, vm) = chart.ahv(&xm);
            for (r, (p, q)) in [(0, (ap, am)), (3, (hp, hm)), (6, (vp, vm))] {
                let fd = (p - q) / (2.0 * step);
                for i in 0..3 {
                    let scale = 1.0 + fd[i].abs();
                    assert!(
                        (fd[i] - j[(r + i, k)]).abs() < 1e-6 * scale,
                        "row {} col {k}: {} vs {}",
                        r + i,
                        fd[i],
                        j[(r + i, k)]
                    );
                }
            }
        }
    }

    #[test]
    fn a_skew_free_model_reads_the_same_and_a_skewed_one_is_off_at_the_corners() {
        let m = skewed();
        let (chart, x0) = SkewFreeChart::around(&m).unwrap();
        let (a, h, v) = chart.ahv(&x0);
        let free = Cahvor { a, h, v, ..m };
        assert!(skew_reader_error_px(&free, 640, 480).unwrap() < 1e-9);
        let mrcal = mrcal_cahvor_reading(&free).unwrap();
        assert!(reading_error_px(&free, &mrcal, 640, 480) < 1e-9);
        // 1e-4 rad of skew, split between the axes, at ~400 px from the centre: ~0.02 px
        // (measured 0.0199).
        let e = skew_reader_error_px(&m, 640, 480).unwrap();
        assert!(e > 0.013 && e < 0.03, "{e}");
        // mrcal keeps the skewed axes as its rotation: worse than orthogonalising them.
        let mrcal = reading_error_px(&m, &mrcal_cahvor_reading(&m).unwrap(), 640, 480);
        assert!(mrcal > e, "{mrcal} vs {e}");
    }
}
