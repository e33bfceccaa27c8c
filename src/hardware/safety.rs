//! The cell's own limits, checked before anything is sent (and again by the controller, whose
//! RAPID server keeps its own copy): a box the TCP must stay in (BF, mm in the cell file) and
//! caps on the TCP speed and on the joint speed fraction.

use nalgebra::{Isometry3, Vector3};
use serde::Deserialize;

use crate::engine::PathMove;
use crate::error::{Error, Result};
use crate::robot::{Arc3, Joints, OpwArm};

/// The cell file's `[safety]`: required before a live cell moves.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Safety {
    /// The work zone's lower corner (BF, mm): every TCP position of a move stays inside.
    pub work_zone_min_mm: [f64; 3],
    /// The work zone's upper corner (BF, mm).
    pub work_zone_max_mm: [f64; 3],
    /// The fastest TCP speed allowed (mm/s).
    pub max_tcp_speed_mm_s: f64,
    /// The largest joint speed, as a fraction of each joint's limit (0, 1].
    pub max_joint_speed_fraction: f64,
}

/// A number for a message: four decimals at most, no trailing zeros (0.001 stays 0.001, not
/// the 0.0 a fixed one decimal showed).
fn shown(x: f64) -> String {
    let t = format!("{x:.4}");
    let t = t.trim_end_matches('0').trim_end_matches('.');
    if t.is_empty() || t == "-" {
        "0".into()
    } else {
        t.to_string()
    }
}

impl Safety {
    /// Checks that the zone is a box and the caps are at least the protocol's resolution
    /// (0.1 mm/s, 0.1 %), naming the key.
    pub fn validate(&self) -> Result<()> {
        let bad = |key: &str, message: String| Error::InvalidArgument {
            name: format!("safety.{key}"),
            message,
        };
        for k in 0..3 {
            let (lo, hi) = (self.work_zone_min_mm[k], self.work_zone_max_mm[k]);
            if !(lo.is_finite() && hi.is_finite() && lo < hi) {
                return Err(bad(
                    "work_zone_min_mm",
                    format!("axis {k}: min {lo} must be below max {hi} (mm)"),
                ));
            }
        }
        // The protocol's `SP` carries 0.1 mm/s and 0.1 % of the limits: a cap below that
        // would refuse every move.
        if !(self.max_tcp_speed_mm_s.is_finite() && self.max_tcp_speed_mm_s >= 0.1) {
            return Err(bad(
                "max_tcp_speed_mm_s",
                format!(
                    "{} must be at least 0.1 mm/s (the protocol's resolution)",
                    self.max_tcp_speed_mm_s
                ),
            ));
        }
        let f = self.max_joint_speed_fraction;
        if !(f.is_finite() && (0.001..=1.0).contains(&f)) {
            return Err(bad(
                "max_joint_speed_fraction",
                format!("{f} must be in [0.001, 1] (the protocol's resolution is 0.1 %)"),
            ));
        }
        Ok(())
    }

    /// Whether a TCP position (BF, m) is inside the zone.
    pub fn contains(&self, p_bf_m: &Vector3<f64>) -> bool {
        (0..3).all(|k| {
            let v = p_bf_m[k] * 1e3;
            v >= self.work_zone_min_mm[k] && v <= self.work_zone_max_mm[k]
        })
    }

    fn outside(&self, what: &str, p_bf_m: &Vector3<f64>) -> Error {
        Error::Unsafe(format!(
            "{what} at ({:.1}, {:.1}, {:.1}) mm (BF) is outside the work zone ({:?} .. {:?} mm)",
            p_bf_m.x * 1e3,
            p_bf_m.y * 1e3,
            p_bf_m.z * 1e3,
            self.work_zone_min_mm,
            self.work_zone_max_mm
        ))
    }

    /// A linear move's TCP speed (m/s) and end (BF): the zone is a box, so a straight line
    /// between two points inside stays inside; the start is where the TCP is now.
    pub fn check_linear(&self, goal: &Isometry3<f64>, speed_m_s: f64) -> Result<()> {
        self.check_speed(speed_m_s)?;
        if !self.contains(&goal.translation.vector) {
            return Err(self.outside("the linear move's target", &goal.translation.vector));
        }
        Ok(())
    }

    /// A TCP speed (m/s) against the cap.
    pub fn check_speed(&self, speed_m_s: f64) -> Result<()> {
        if !(speed_m_s.is_finite() && speed_m_s > 0.0) || speed_m_s * 1e3 > self.max_tcp_speed_mm_s
        {
            return Err(Error::Unsafe(format!(
                "TCP speed {} mm/s is above the cap of {} mm/s (or not a positive number)",
                shown(speed_m_s * 1e3),
                shown(self.max_tcp_speed_mm_s)
            )));
        }
        Ok(())
    }

    /// A joint move: the speed fraction against its cap, and the TCP (`tcp_frame`) along the
    /// joint-space line from `from` to `to`, checked at 1° steps of the largest joint.
    pub fn check_joint_move(
        &self,
        arm: &OpwArm,
        tcp_frame: &str,
        from: &Joints,
        to: &Joints,
        speed_fraction: f64,
    ) -> Result<()> {
        if !(speed_fraction.is_finite() && speed_fraction > 0.0)
            || speed_fraction > self.max_joint_speed_fraction
        {
            return Err(Error::Unsafe(format!(
                "joint speed {} % of the limits is above the cap of {} %",
                shown(speed_fraction * 100.0),
                shown(self.max_joint_speed_fraction * 100.0)
            )));
        }
        let span = (0..6).map(|k| (to[k] - from[k]).abs()).fold(0.0, f64::max);
        let n = (span.to_degrees().ceil() as usize).max(1);
        for i in 0..=n {
            let s = i as f64 / n as f64;
            let q: Joints = std::array::from_fn(|k| from[k] + s * (to[k] - from[k]));
            let p = arm.forward(&q, tcp_frame)?.translation.vector;
            if !self.contains(&p) {
                return Err(self.outside("the joint move's TCP", &p));
            }
        }
        Ok(())
    }

    /// A buffered path from `start` (BF): every end, and every circular move's arc sampled at
    /// 1 mm, inside the zone; the speed under the cap.
    pub fn check_path(
        &self,
        start: &Isometry3<f64>,
        moves: &[PathMove],
        speed_m_s: f64,
    ) -> Result<()> {
        self.check_speed(speed_m_s)?;
        let mut from = *start;
        for (k, m) in moves.iter().enumerate() {
            match m {
                PathMove::Linear { to } => {
                    if !self.contains(&to.translation.vector) {
                        return Err(self.outside(
                            &format!("path move {}'s end", k + 1),
                            &to.translation.vector,
                        ));
                    }
                }
                PathMove::Circular { via, to } => {
                    let (a, b, c) = (
                        from.translation.vector,
                        via.translation.vector,
                        to.translation.vector,
                    );
                    let arc = Arc3::through(&a, &b, &c).ok_or_else(|| {
                        Error::Unsafe(format!(
                            "path move {}: its via point is in line with its ends (no circle)",
                            k + 1
                        ))
                    })?;
                    let n = ((arc.length_m() / 0.001).ceil() as usize).max(2);
                    if let Some(p) = (0..=n)
                        .map(|i| arc.point(i as f64 / n as f64))
                        .find(|p| !self.contains(p))
                    {
                        return Err(self.outside(&format!("path move {}'s arc", k + 1), &p));
                    }
                }
            }
            from = *m.end();
        }
        Ok(())
    }
}
