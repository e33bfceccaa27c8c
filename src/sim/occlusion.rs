//! Line of sight in the twin, for the analytic sensor: whether anything drawn stands between
//! a camera and the LED (the arm, the tool, the part), as the rendered frames would show.
//! Ray casts against the drawables' shapes with parry (f32, like the rest of the physics).

use nalgebra::{Isometry3, Vector3};
use rapier3d::parry::query::{Ray, RayCast};
use rapier3d::parry::shape::{Ball, Capsule, Cuboid, Cylinder};

use super::view::Drawable;
use crate::robot::Shape;

/// Whether the segment from `from_bf` to `to_bf` (m), stopped `stop_short_m` before its end,
/// passes through any of `drawables` (emissive ones — the lit LED itself — excepted). Meshes
/// are not tested (in the default cell only the part is one, and it lies below the LED's
/// lines of sight).
pub fn line_of_sight_blocked(
    drawables: &[Drawable],
    from_bf: &Vector3<f64>,
    to_bf: &Vector3<f64>,
    stop_short_m: f64,
) -> bool {
    let d = to_bf - from_bf;
    let len = d.norm() - stop_short_m;
    if len <= 0.0 {
        return false;
    }
    let ray = Ray::new(from_bf.cast::<f32>().into(), (d / d.norm()).cast::<f32>());
    drawables.iter().filter(|dr| !dr.emissive).any(|dr| {
        let pose: Isometry3<f32> = dr.bf_from_shape.cast::<f32>();
        let max = len as f32;
        match &dr.shape {
            Shape::Box { size } => Cuboid::new((size / 2.0).cast::<f32>())
                .cast_ray(&pose, &ray, max, true)
                .is_some(),
            // parry's cylinders and capsules lie along y; ours along z.
            Shape::Cylinder { radius, length } => {
                let p = pose * z_along_y();
                Cylinder::new(*length as f32 / 2.0, *radius as f32)
                    .cast_ray(&p, &ray, max, true)
                    .is_some()
            }
            Shape::Capsule { radius, length } => {
                let p = pose * z_along_y();
                Capsule::new_y(*length as f32 / 2.0, *radius as f32)
                    .cast_ray(&p, &ray, max, true)
                    .is_some()
            }
            Shape::Sphere { radius } => Ball::new(*radius as f32)
                .cast_ray(&pose, &ray, max, true)
                .is_some(),
            Shape::Mesh { .. } => false,
        }
    })
}

/// Turns parry's y axis onto our z axis.
fn z_along_y() -> Isometry3<f32> {
    Isometry3::rotation(Vector3::x() * std::f32::consts::FRAC_PI_2)
}
