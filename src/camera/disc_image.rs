//! Where the image of a circular disc is centred: the centre of the ellipse its rim projects
//! to, which is not the projection of the disc's centre (perspective moves it by up to a
//! tenth of a pixel for the default cell's cues; distortion adds more). The fiducial detector
//! measures the former; triangulation needs the latter, so the engine corrects by the
//! difference this predicts.

use nalgebra::{Vector2, Vector3};

use super::Cahvor;
use crate::vision::fit_ellipse;

/// The centre (px) of the image of a disc of radius `r` (m) centred at `centre_bf` with unit
/// normal `normal_bf`, through `model`: the ellipse fitted to 64 projected rim points. None
/// when part of the rim is behind the camera or the fit fails.
pub fn disc_image_centre(
    model: &Cahvor,
    centre_bf: &Vector3<f64>,
    normal_bf: &Vector3<f64>,
    r: f64,
) -> Option<Vector2<f64>> {
    let n = normal_bf.normalize();
    let e1 = n
        .cross(&if n.x.abs() < 0.9 {
            Vector3::x()
        } else {
            Vector3::y()
        })
        .normalize();
    let e2 = n.cross(&e1);
    let rim: Option<Vec<Vector2<f64>>> = (0..64)
        .map(|k| {
            let t = std::f64::consts::TAU * k as f64 / 64.0;
            model.project(&(centre_bf + r * (t.cos() * e1 + t.sin() * e2)))
        })
        .collect();
    Some(fit_ellipse(&rim?)?.centre)
}
