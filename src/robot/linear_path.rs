//! Straight-line (Cartesian) motion, checked joint by joint.
//!
//! A linear move of a frame from its pose at the start joints to a goal pose: the position
//! interpolated linearly and the orientation by slerp, sampled finely enough that no step is
//! longer than `max_step_m` or turns more than `max_step_rad`. Each sample is solved by the
//! inverse kinematics nearest the previous one; the move fails, naming the step, if a sample is
//! unreachable or if any joint would jump by more than `max_joint_step_rad` between samples
//! (a configuration change or a singularity on the way), as a real controller would refuse.

use nalgebra::Isometry3;

use super::opw_arm::{Joints, OpwArm};
use crate::error::{Error, Result};

/// Sampling and checking of a linear move. `Default`: 2 mm, 0.5°, at most 5° per joint per step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LinearPathOptions {
    /// Longest Cartesian step between samples (m).
    pub max_step_m: f64,
    /// Largest rotation between samples (rad).
    pub max_step_rad: f64,
    /// Largest change of any joint between samples (rad).
    pub max_joint_step_rad: f64,
}

impl Default for LinearPathOptions {
    fn default() -> Self {
        LinearPathOptions {
            max_step_m: 0.002,
            max_step_rad: 0.5f64.to_radians(),
            max_joint_step_rad: 5f64.to_radians(),
        }
    }
}

/// The joint samples of a linear move of `frame` from its pose at `start` to `goal` (BF),
/// start excluded, goal included.
pub fn linear_path(
    arm: &OpwArm,
    start: &Joints,
    goal: &Isometry3<f64>,
    frame: &str,
    options: &LinearPathOptions,
) -> Result<Vec<Joints>> {
    arm.chain.check_limits(start)?;
    let from = arm.forward(start, frame)?;
    let dist = (goal.translation.vector - from.translation.vector).norm();
    let angle = from.rotation.angle_to(&goal.rotation);
    let n = ((dist / options.max_step_m)
        .max(angle / options.max_step_rad)
        .ceil() as usize)
        .max(1);
    follow_poses(
        arm,
        start,
        frame,
        n,
        |s| from.lerp_slerp(goal, s),
        "linear",
        options,
    )
}

/// Solves `n` poses `pose_at(i / n)`, i = 1..=n, each by the inverse kinematics nearest the
/// previous solution (from `start`), failing on an unreachable pose or a joint jump larger
/// than the options allow; `what` names the move in errors.
pub(crate) fn follow_poses(
    arm: &OpwArm,
    start: &Joints,
    frame: &str,
    n: usize,
    pose_at: impl Fn(f64) -> Isometry3<f64>,
    what: &str,
    options: &LinearPathOptions,
) -> Result<Vec<Joints>> {
    let mut q = *start;
    let mut out = Vec::with_capacity(n);
    for i in 1..=n {
        let s = i as f64 / n as f64;
        let pose = pose_at(s);
        let next = arm.inverse_nearest(&pose, frame, &q).map_err(|e| {
            Error::Unreachable(format!(
                "{what} move of `{frame}`, step {i}/{n} ({:.1} % of the way): {e}",
                100.0 * s
            ))
        })?;
        if let Some((j, d)) = next
            .iter()
            .zip(&q)
            .map(|(a, b)| (a - b).abs())
            .enumerate()
            .max_by(|a, b| a.1.total_cmp(&b.1))
        {
            if d > options.max_joint_step_rad {
                return Err(Error::Unreachable(format!(
                    "{what} move of `{frame}`, step {i}/{n}: joint {} would jump by {:.2}° (a singularity or a configuration change on the way)",
                    j + 1,
                    d.to_degrees()
                )));
            }
        }
        q = next;
        out.push(q);
    }
    Ok(out)
}
