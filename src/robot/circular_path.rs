//! Circular motion (ABB's MoveC): the tool point on the circle through its start, a via
//! point and the goal, from start to goal through the via; the orientation slerped from the
//! start's to the goal's by the fraction of the arc covered (the via's orientation is not
//! used, as on the controller). Sampled and checked as linear moves are
//! ([`super::linear_path`]).

use nalgebra::{Isometry3, Rotation3, Translation3, Unit, Vector3};

use super::linear_path::{follow_poses, LinearPathOptions};
use super::opw_arm::{Joints, OpwArm};
use crate::error::{Error, Result};

/// A circle through three points, oriented from the first through the second to the third.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Arc3 {
    /// Centre (m).
    pub centre: Vector3<f64>,
    /// Radius (m).
    pub radius: f64,
    /// The plane's normal, turning from start to goal by the right hand.
    pub axis: Unit<Vector3<f64>>,
    /// The start's direction from the centre.
    pub start_dir: Vector3<f64>,
    /// The angle from start to goal through the via (rad, in (0, 2π)).
    pub sweep_rad: f64,
}

impl Arc3 {
    /// The arc from `a` through `b` to `c`; None when the points are (nearly) collinear or
    /// coincide (no circle).
    pub fn through(a: &Vector3<f64>, b: &Vector3<f64>, c: &Vector3<f64>) -> Option<Self> {
        let ab = b - a;
        let ac = c - a;
        let n = ab.cross(&ac);
        let n2 = n.norm_squared();
        let scale = ab.norm_squared().max(ac.norm_squared());
        if n2.is_nan() || n2 <= 1e-12 * scale * scale {
            return None;
        }
        let centre =
            a + (n.cross(&ab) * ac.norm_squared() + ac.cross(&n) * ab.norm_squared()) / (2.0 * n2);
        let axis = Unit::new_normalize(n);
        let start_dir = (a - centre).normalize();
        let e2 = axis.cross(&start_dir);
        let angle = |p: &Vector3<f64>| {
            let r = p - centre;
            let t = r.dot(&e2).atan2(r.dot(&start_dir));
            if t < 0.0 {
                t + 2.0 * std::f64::consts::PI
            } else {
                t
            }
        };
        Some(Arc3 {
            centre,
            radius: (a - centre).norm(),
            axis,
            start_dir,
            sweep_rad: angle(c),
        })
    }

    /// The point at fraction `s` (0..1) of the sweep.
    pub fn point(&self, s: f64) -> Vector3<f64> {
        let rot = Rotation3::from_axis_angle(&self.axis, self.sweep_rad * s);
        self.centre + rot * self.start_dir * self.radius
    }

    /// The arc's length (m).
    pub fn length_m(&self) -> f64 {
        self.radius * self.sweep_rad
    }
}

/// The joint samples of a circular move of `frame` from its pose at `start` through `via`'s
/// position to `goal` (BF), start excluded, goal included.
pub fn circular_path(
    arm: &OpwArm,
    start: &Joints,
    via: &Isometry3<f64>,
    goal: &Isometry3<f64>,
    frame: &str,
    options: &LinearPathOptions,
) -> Result<Vec<Joints>> {
    arm.chain.check_limits(start)?;
    let from = arm.forward(start, frame)?;
    let arc = Arc3::through(
        &from.translation.vector,
        &via.translation.vector,
        &goal.translation.vector,
    )
    .ok_or_else(|| {
        Error::Unreachable(format!(
            "circular move of `{frame}`: its start, via and end points are on one line (no circle)"
        ))
    })?;
    let angle = from.rotation.angle_to(&goal.rotation);
    let n = ((arc.length_m() / options.max_step_m)
        .max(angle / options.max_step_rad)
        .ceil() as usize)
        .max(2);
    follow_poses(
        arm,
        start,
        frame,
        n,
        |s| {
            Isometry3::from_parts(
                Translation3::from(arc.point(s)),
                from.rotation.slerp(&goal.rotation, s),
            )
        },
        "circular",
        options,
    )
}
