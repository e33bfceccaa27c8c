//! Where the engine puts the tool so the cameras see the LED: the viewing geometry the
//! preplan and the teach share (LED toward the cameras, inside every image), and the one arm
//! configuration every sample and target is reached in.

use nalgebra::{UnitQuaternion, Vector3};

use super::Engine;
use crate::robot::{configuration, Joints, OpwArm};

/// Of IK solutions sorted nearest first, the nearest in the arm configuration of
/// `reference` (ABB's `cfx`: the same side of axis 1, of the lower arm, and of the wrist) with
/// joint 6 within ±270°, if any. One configuration for all samples and targets matters: the
/// real arm's errors differ between configurations that reach the same pose (a flipped wrist
/// or shoulder turns its joint offsets the other way), and data from two configurations
/// cannot be fitted by one camera model (mixing them tripled the preplan's residual in the
/// twin); following the nearest solution from pose to pose would also wind joint 6 toward
/// its limit.
pub(super) fn in_configuration(
    arm: &OpwArm,
    sols: &[Joints],
    reference: &Joints,
) -> Option<Joints> {
    let limit = 1.5 * std::f64::consts::PI;
    let cfx = configuration(&arm.chain, reference).cfx;
    sols.iter()
        .find(|q| q[5].abs() <= limit && configuration(&arm.chain, q).cfx == cfx)
        .copied()
}

impl Engine {
    pub(super) fn camera_centres(&self) -> Vector3<f64> {
        let n = self.setup.cameras.len() as f64;
        self.setup
            .cameras
            .iter()
            .map(|c| c.nominal.camera_from_world.inverse().translation.vector)
            .sum::<Vector3<f64>>()
            / n
    }

    /// Whether `p_bf` projects into every camera with the configured margin (current models).
    pub(super) fn in_view(&self, p_bf: &Vector3<f64>) -> bool {
        let m = self.config.image_margin_px;
        self.models
            .iter()
            .zip(&self.setup.cameras)
            .all(|(model, c)| {
                model.project(p_bf).is_some_and(|uv| {
                    uv.x >= m
                        && uv.y >= m
                        && uv.x <= c.width as f64 - 1.0 - m
                        && uv.y <= c.height as f64 - 1.0 - m
                })
            })
    }

    /// A tool rotation (BF) with z along `z_bf` and the LED on the cameras' side of the tool.
    pub(super) fn facing_rotation(
        &self,
        at_bf: &Vector3<f64>,
        z_bf: &Vector3<f64>,
        spin_rad: f64,
    ) -> UnitQuaternion<f64> {
        let z = z_bf.normalize();
        let to_cams = self.camera_centres() - at_bf;
        // The LED sits at −x of the tool (its lateral offset); point that toward the cameras.
        let led_dir = self.tip_from_led().translation.vector;
        let lateral = led_dir - led_dir.dot(&Vector3::z()) * Vector3::z();
        let led_angle = lateral.y.atan2(lateral.x);
        let mut t = to_cams - to_cams.dot(&z) * z;
        if t.norm() < 1e-9 {
            t = z.cross(&Vector3::x());
        }
        let t = t.normalize();
        // Tool x such that rotating by led_angle about z gives t.
        let x = UnitQuaternion::from_axis_angle(
            &nalgebra::Unit::new_normalize(z),
            -led_angle - spin_rad,
        ) * t;
        let y = z.cross(&x);
        UnitQuaternion::from_rotation_matrix(&nalgebra::Rotation3::from_matrix_unchecked(
            nalgebra::Matrix3::from_columns(&[x, y, z]),
        ))
    }

    /// The preplan's tool rotation for an LED at `led_bf`: pointing down with the LED toward
    /// the cameras, then tipped by `preplan_tilt_deg` about the horizontal axis across the
    /// LED's side, the way that lifts the tip toward the LED's height (so the LED can go low
    /// without the tip touching the plate).
    pub(super) fn preplan_rotation(&self, led_bf: &Vector3<f64>) -> UnitQuaternion<f64> {
        let base = self.facing_rotation(led_bf, &-Vector3::z(), 0.0);
        let l = self.tip_from_led().translation.vector;
        let lat_w = base * Vector3::new(l.x, l.y, 0.0).normalize();
        let axis = nalgebra::Unit::new_normalize(Vector3::z().cross(&lat_w));
        let t = self.config.preplan_tilt_deg.to_radians();
        [t, -t]
            .iter()
            .map(|a| UnitQuaternion::from_axis_angle(&axis, *a) * base)
            .max_by(|a, b| {
                let lift = |r: &UnitQuaternion<f64>| -(r * l).z;
                lift(a).total_cmp(&lift(b))
            })
            .expect("two candidates")
    }
}
