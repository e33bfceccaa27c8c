//! Direct Linear Transform: a CAHV model from ≥ 6 non-coplanar 3-D/2-D correspondences.
//!
//! Solves `x ≃ P X` for the 3×4 projection matrix `P` by the normalised DLT (Hartley &
//! Zisserman, *Multiple View Geometry*, 2nd ed., algorithm 7.1): both point sets are centred and
//! scaled (3-D to RMS distance √3, 2-D to √2), the 2n×12 system is solved by SVD, and `P` is
//! denormalised. `P = [M | p4]` (any scale and sign) then gives CAHV directly: with `m1, m2,
//! m3` the rows of `M` and `s = ±1/|m3|`, `A = s m3`, `H = s m1`, `V = s m2`, `C = −M⁻¹ p4`;
//! the sign is the one that puts the points in front of the camera. The paper (section V-A)
//! initialised its CAHVOR estimation the same way, through OpenCV's DLT.

use nalgebra::{DMatrix, Matrix3, Matrix3x4, SymmetricEigen, Vector2, Vector3};

use super::cahv::Cahv;
use crate::error::{Error, Result};

/// Estimates a CAHV model (world = the points' frame, m; pixels as given) from 3-D points
/// and their images. Needs ≥ 6 points that are not coplanar; all points must end in front of
/// the estimated camera.
pub fn dlt(points: &[Vector3<f64>], pixels: &[Vector2<f64>]) -> Result<Cahv> {
    if points.len() != pixels.len() {
        return Err(Error::InvalidArgument {
            name: "DLT input".into(),
            message: format!("{} points but {} pixels", points.len(), pixels.len()),
        });
    }
    let n = points.len();
    if n < 6 {
        return Err(Error::TooFewPoints {
            what: "DLT",
            needed: 6,
            got: n,
        });
    }
    for (i, (p, q)) in points.iter().zip(pixels).enumerate() {
        for (k, x) in p.iter().chain(q.iter()).enumerate() {
            if !x.is_finite() {
                return Err(Error::NotFinite {
                    what: format!("DLT point {i} coordinate {k}"),
                    value: *x,
                });
            }
        }
    }

    // Normalisation of the 3-D points, with a coplanarity test on their scatter matrix.
    let mean3 = points.iter().sum::<Vector3<f64>>() / n as f64;
    let mut scatter = Matrix3::zeros();
    for p in points {
        let d = p - mean3;
        scatter += d * d.transpose();
    }
    let rms3 = (scatter.trace() / n as f64).sqrt();
    let eig = SymmetricEigen::new(scatter / n as f64);
    let (lo, hi) = (eig.eigenvalues.min(), eig.eigenvalues.max());
    if hi <= 0.0 || lo / hi < 1e-8 {
        return Err(Error::DegeneratePoints {
            what: "DLT",
            detail: format!(
                "coplanar or collinear: smallest/largest spread = {:.3e} (need > 1e-8)",
                if hi > 0.0 { lo / hi } else { 0.0 }
            ),
        });
    }
    let s3 = 3f64.sqrt() / rms3;
    let mean2 = pixels.iter().sum::<Vector2<f64>>() / n as f64;
    let rms2 = (pixels
        .iter()
        .map(|q| (q - mean2).norm_squared())
        .sum::<f64>()
        / n as f64)
        .sqrt();
    if rms2 <= 0.0 {
        return Err(Error::DegeneratePoints {
            what: "DLT",
            detail: "all pixels are equal".into(),
        });
    }
    let s2 = 2f64.sqrt() / rms2;

    let mut a = DMatrix::<f64>::zeros(2 * n, 12);
    for (i, (p, q)) in points.iter().zip(pixels).enumerate() {
        let x = (p - mean3) * s3;
        let u = (q - mean2) * s2;
        let xh = [x.x, x.y, x.z, 1.0];
        for k in 0..4 {
            a[(2 * i, k)] = xh[k];
            a[(2 * i, 8 + k)] = -u.x * xh[k];
            a[(2 * i + 1, 4 + k)] = xh[k];
            a[(2 * i + 1, 8 + k)] = -u.y * xh[k];
        }
    }
    let svd = a.svd(false, true);
    let vt = svd.v_t.ok_or_else(|| Error::DegeneratePoints {
        what: "DLT",
        detail: "SVD failed".into(),
    })?;
    let (imin, _) = svd
        .singular_values
        .iter()
        .enumerate()
        .min_by(|x, y| x.1.total_cmp(y.1))
        .expect("12 singular values");
    let pn = Matrix3x4::from_fn(|r, c| vt[(imin, 4 * r + c)]);

    // Denormalise: P = T2⁻¹ Pn T3.
    let t3 = nalgebra::Matrix4::new(
        s3,
        0.0,
        0.0,
        -s3 * mean3.x, //
        0.0,
        s3,
        0.0,
        -s3 * mean3.y, //
        0.0,
        0.0,
        s3,
        -s3 * mean3.z, //
        0.0,
        0.0,
        0.0,
        1.0,
    );
    let t2inv = Matrix3::new(
        1.0 / s2,
        0.0,
        mean2.x, //
        0.0,
        1.0 / s2,
        mean2.y, //
        0.0,
        0.0,
        1.0,
    );
    let p = t2inv * pn * t3;
    cahv_from_projection_matrix(&p, points)
}

/// Converts a 3×4 projection matrix (any scale and sign) to CAHV, choosing the sign that puts
/// `points` in front of the camera.
pub fn cahv_from_projection_matrix(p: &Matrix3x4<f64>, points: &[Vector3<f64>]) -> Result<Cahv> {
    let m = p.fixed_view::<3, 3>(0, 0).into_owned();
    let p4 = p.column(3).into_owned();
    let m3 = m.row(2).transpose();
    let norm = m3.norm();
    let minv = m.try_inverse().ok_or_else(|| Error::DegeneratePoints {
        what: "DLT",
        detail: "singular projection matrix".into(),
    })?;
    let c = -(minv * p4);
    let mut s = 1.0 / norm;
    let in_front = points
        .iter()
        .filter(|x| (s * m3).dot(&(*x - c)) > 0.0)
        .count();
    if 2 * in_front < points.len() {
        s = -s;
    }
    let cahv = Cahv {
        c,
        a: s * m3,
        h: s * m.row(0).transpose(),
        v: s * m.row(1).transpose(),
    };
    // The sign that puts the points in front fixes the image frame's handedness too: if
    // that frame is mirrored, the pixels were taken of the points from behind (or u or v
    // runs the other way), and no camera sees them in front with u right and v down.
    if cahv.v.cross(&cahv.h).dot(&cahv.a) >= 0.0 {
        return Err(Error::InvalidArgument {
            name: "calibration points".into(),
            message: "the pixels fit only a camera with every point behind the camera, or a \
                      mirrored image (u left or v up): check that the points and pixels belong \
                      together and that v grows downwards"
                .into(),
        });
    }
    if let Some(i) = points.iter().position(|x| cahv.a.dot(&(x - c)) <= 0.0) {
        let x = points[i];
        return Err(Error::BehindCamera {
            index: i,
            x: x.x,
            y: x.y,
            z: x.z,
        });
    }
    Ok(cahv)
}
