//! Every move the engine commands, checked along its swept path against the cell's collision
//! model ([`CellClearance`]) before it is sent. A joint move that is not clear is planned
//! around what is in the way: through the start and end poses lifted straight up (by each of
//! [`VIA_LIFTS_M`] in turn), else through the clear pose. A move that cannot be made clear is
//! never sent; its error ([`crate::Error::MoveNotClear`]) names the link and the obstacle.

use nalgebra::Isometry3;
use serde::Serialize;

use super::cell::Cell;
use super::clearance::Clearance;
use super::Engine;
use crate::error::Result;
use crate::robot::{linear_path, Joints, LinearPathOptions, OpwArm};

/// How far the tool is lifted (BF z, m) for the via points of a joint move that is not clear,
/// tried in this order.
pub const VIA_LIFTS_M: [f64; 3] = [0.05, 0.10, 0.20];

/// What the engine's move checks found over a run.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct MotionChecks {
    /// Moves checked along their swept path before they were sent.
    pub moves_checked: usize,
    /// Joint moves that were not clear and went around through via points.
    pub moves_rerouted: usize,
    /// The least slack on any checked move: the clearance of the closest pair less the
    /// clearance it had to keep (mm); None before any move.
    pub least_slack_mm: Option<f64>,
    /// That pair's clearance (mm).
    pub least_clearance_mm: Option<f64>,
    /// The clearance that pair had to keep (mm).
    pub least_required_mm: Option<f64>,
    /// The link and obstacle of that least clearance.
    pub least_pair: Option<(String, String)>,
}

impl MotionChecks {
    fn record(&mut self, c: &Clearance) {
        self.moves_checked += 1;
        if !c.distance_m.is_finite() {
            return;
        }
        let slack = c.slack_m() * 1e3;
        if self.least_slack_mm.is_none_or(|s| slack < s) {
            self.least_slack_mm = Some(slack);
            self.least_clearance_mm = Some(c.distance_m * 1e3);
            self.least_required_mm = Some(c.required_m * 1e3);
            self.least_pair = Some((c.link.clone(), c.obstacle.clone()));
        }
    }
}

impl Engine {
    /// A joint move to `q` (rad) at the configured joint speed, checked, and planned around
    /// an obstacle if the direct move is not clear. `what` names the move in errors.
    pub(super) fn move_joints_checked(
        &mut self,
        cell: &mut dyn Cell,
        q: &Joints,
        what: &str,
    ) -> Result<()> {
        let q0 = cell.joints()?;
        let (legs, least) = self.joint_plan(cell.arm(), &q0, q, what)?;
        self.motion.record(&least);
        if legs.len() > 1 {
            self.motion.moves_rerouted += 1;
            let note = format!(
                "{what}: not clear directly; went around through {} via point(s)",
                legs.len() - 1
            );
            self.say(&note);
            self.notes.push(note);
        }
        for leg in &legs {
            cell.move_joints(leg, self.config.joint_speed_fraction)?;
        }
        Ok(())
    }

    /// A linear move of the tip frame to `goal` (BF) at the approach speed, checked along
    /// its path. `what` names the move in errors.
    pub(super) fn move_linear_checked(
        &mut self,
        cell: &mut dyn Cell,
        goal: &Isometry3<f64>,
        what: &str,
    ) -> Result<()> {
        let q0 = cell.joints()?;
        let tip = self.setup.tip_frame.clone();
        let mut path = vec![q0];
        path.extend(linear_path(
            cell.arm(),
            &q0,
            goal,
            &tip,
            &LinearPathOptions::default(),
        )?);
        self.check_path(cell.arm(), &path, what)?;
        cell.move_linear(goal, &tip, self.config.approach_speed_m_s)
    }

    /// Checks the swept path through the joint samples `path` (the first where the arm is)
    /// and counts it.
    pub(super) fn check_path(&mut self, arm: &OpwArm, path: &[Joints], what: &str) -> Result<()> {
        let least = self.clearance.along(arm, path, what)?;
        self.motion.record(&least);
        Ok(())
    }

    /// Whether the arm at `q` keeps its clearance from everything in the cell.
    pub(super) fn is_clear(&self, arm: &OpwArm, q: &Joints) -> bool {
        self.clearance.at(arm, q).slack_m() >= 0.0
    }

    /// The legs of a clear joint move from `q0` to `q1` and the least clearance on them: the
    /// direct move, else through via points (see the module's documentation). The error is
    /// the direct move's.
    fn joint_plan(
        &self,
        arm: &OpwArm,
        q0: &Joints,
        q1: &Joints,
        what: &str,
    ) -> Result<(Vec<Joints>, Clearance)> {
        let direct = match self.clearance.along(arm, &[*q0, *q1], what) {
            Ok(c) => return Ok((vec![*q1], c)),
            Err(e) => e,
        };
        let tip = &self.setup.tip_frame;
        let lifted = |q: &Joints, h: f64| -> Option<Joints> {
            let mut p = arm.forward(q, tip).ok()?;
            p.translation.vector.z += h;
            arm.inverse_nearest(&p, tip, q).ok()
        };
        let mut candidates: Vec<Vec<Joints>> = VIA_LIFTS_M
            .iter()
            .filter_map(|&h| Some(vec![lifted(q0, h)?, lifted(q1, h)?, *q1]))
            .collect();
        candidates.push(vec![self.setup.clear_joints, *q1]);
        for legs in candidates {
            let mut path = vec![*q0];
            path.extend(&legs);
            if let Ok(c) = self.clearance.along(arm, &path, what) {
                return Ok((legs, c));
            }
        }
        Err(direct)
    }

    /// What the move checks found so far.
    pub fn motion_checks(&self) -> &MotionChecks {
        &self.motion
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_least_clearance_is_the_least_slack() {
        let c = |d: f64, r: f64, o: &str| Clearance {
            distance_m: d,
            required_m: r,
            link: "tool".into(),
            obstacle: o.into(),
            allowance_m: 0.0,
        };
        let mut m = MotionChecks::default();
        m.record(&c(0.050, 0.010, "table"));
        m.record(&c(0.004, 0.001, "part"));
        m.record(&c(0.012, 0.010, "post"));
        assert_eq!(m.moves_checked, 3);
        assert_eq!(m.least_clearance_mm, Some(12.0));
        assert_eq!(m.least_pair.as_ref().unwrap().1, "post");
    }
}
