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

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Translation3;

    fn drawable(shape: Shape, at: [f64; 3], emissive: bool) -> Drawable {
        Drawable {
            shape,
            bf_from_shape: Isometry3::from_parts(
                Translation3::new(at[0], at[1], at[2]),
                nalgebra::UnitQuaternion::identity(),
            ),
            rgb: [1.0; 3],
            emissive,
            gloss: None,
        }
    }

    /// Hand-checked geometry: a segment along x from the origin to (1, 0, 0).
    #[test]
    fn blocked_only_by_what_stands_on_the_segment() {
        let (a, b) = (Vector3::zeros(), Vector3::new(1.0, 0.0, 0.0));
        let cube = |y: f64| {
            drawable(
                Shape::Box {
                    size: Vector3::repeat(0.1),
                },
                [0.5, y, 0.0],
                false,
            )
        };
        assert!(line_of_sight_blocked(&[cube(0.0)], &a, &b, 0.0));
        assert!(!line_of_sight_blocked(&[cube(0.2)], &a, &b, 0.0));
        // A cylinder along z at x = 0.5 crosses the segment; one 0.2 m aside does not.
        let cyl = |y: f64| {
            drawable(
                Shape::Cylinder {
                    radius: 0.05,
                    length: 0.4,
                },
                [0.5, y, 0.0],
                false,
            )
        };
        assert!(line_of_sight_blocked(&[cyl(0.0)], &a, &b, 0.0));
        assert!(!line_of_sight_blocked(&[cyl(0.2)], &a, &b, 0.0));
        // A cylinder along z standing above the segment's plane (z from 0.1 to 0.5) does not.
        let high = drawable(
            Shape::Cylinder {
                radius: 0.05,
                length: 0.4,
            },
            [0.5, 0.0, 0.3],
            false,
        );
        assert!(!line_of_sight_blocked(&[high], &a, &b, 0.0));
        // The emissive LED at the end never hides itself; an obstacle at the end is ignored
        // when the segment stops short of it.
        let led = drawable(Shape::Sphere { radius: 0.01 }, [1.0, 0.0, 0.0], true);
        assert!(!line_of_sight_blocked(&[led], &a, &b, 0.0));
        let at_end = drawable(Shape::Sphere { radius: 0.01 }, [1.0, 0.0, 0.0], false);
        assert!(line_of_sight_blocked(
            std::slice::from_ref(&at_end),
            &a,
            &b,
            0.0
        ));
        assert!(!line_of_sight_blocked(&[at_end], &a, &b, 0.02));
    }
}
