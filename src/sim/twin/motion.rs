//! The twin's controller in motion: joint, linear and circular moves and buffered paths at
//! the protocol's resolution, each simulated by the arm's dynamics until it settles; the
//! drawn path's trace and ink.

use nalgebra::{Isometry3, Vector3};
use rand_chacha::ChaCha8Rng;

use super::super::arm_dynamics::{JointMove, JointTrajectory, MoveOutcome, SampledPath};
use super::super::physics::InkDot;
use super::TwinWorld;
use crate::engine::PathMove;
use crate::error::{Error, Result};
use crate::robot::{
    circular_path, controller_resolution, linear_path, Arc3, Joints, LinearPathOptions,
};

/// A TCP speed at the controller's resolution (0.1 mm/s).
pub(super) fn quantized_speed(v_m_s: f64) -> f64 {
    controller_resolution::speed_from_counts(controller_resolution::speed_counts(v_m_s))
}

/// A joint speed fraction at the controller's resolution (0.1 %).
pub(super) fn quantized_fraction(f: f64) -> f64 {
    controller_resolution::fraction_from_counts(controller_resolution::fraction_counts(f))
}

/// A tool speed (m/s) must be positive and finite.
pub(super) fn check_speed(speed_m_s: f64) -> Result<()> {
    if speed_m_s > 0.0 && speed_m_s.is_finite() {
        Ok(())
    } else {
        Err(Error::InvalidArgument {
            name: "speed_m_s".into(),
            message: format!("{speed_m_s} must be positive"),
        })
    }
}

impl TwinWorld {
    /// A joint move to `q` (rad) at `speed_fraction` (0..1] of the joints' speed limits,
    /// simulated until the arm settles.
    pub fn move_joints(&mut self, q: &Joints, speed_fraction: f64) -> Result<()> {
        // The controller takes the target and the speed at its resolution.
        let q = &controller_resolution::quantize_joints(q);
        let speed_fraction = quantized_fraction(speed_fraction);
        if !(speed_fraction > 0.0 && speed_fraction <= 1.0) {
            return Err(Error::InvalidArgument {
                name: "speed_fraction".into(),
                message: format!("{speed_fraction} is outside (0, 1]"),
            });
        }
        self.arm.chain.check_limits(q)?;
        let speeds: [f64; 6] = std::array::from_fn(|i| self.arm.chain.joints[i].max_speed);
        let trajectory = JointMove::new(
            &self.q,
            q,
            &speeds,
            speed_fraction,
            &self.cell.scene.robot.servo,
        );
        self.simulate(&trajectory, *q, None)
    }

    /// A linear move of `frame` to `goal` (BF) at `speed_m_s`, checked for reach, limits and
    /// joint jumps; returns the true tip positions along it (BF, one per physics step).
    /// A pure reorientation is timed as a tool point 0.1 m from the axis would be.
    pub fn move_linear(
        &mut self,
        goal: &Isometry3<f64>,
        frame: &str,
        speed_m_s: f64,
    ) -> Result<Vec<Vector3<f64>>> {
        self.linear(goal, frame, speed_m_s, true)
    }

    /// [`TwinWorld::move_linear`] without the tip's trace: the move as the engine commands
    /// it (the trace, the tool's forward kinematics at every physics step, is for the ink
    /// and the studies).
    pub fn move_linear_untraced(
        &mut self,
        goal: &Isometry3<f64>,
        frame: &str,
        speed_m_s: f64,
    ) -> Result<()> {
        self.linear(goal, frame, speed_m_s, false).map(|_| ())
    }

    /// A linear move; the true tip after every physics step when `trace`, else none.
    fn linear(
        &mut self,
        goal: &Isometry3<f64>,
        frame: &str,
        speed_m_s: f64,
        trace: bool,
    ) -> Result<Vec<Vector3<f64>>> {
        let goal = &controller_resolution::quantize_pose(goal);
        let speed_m_s = quantized_speed(speed_m_s);
        check_speed(speed_m_s)?;
        let from = self.reported_pose(frame)?;
        let path = linear_path(
            &self.arm,
            &self.q,
            goal,
            frame,
            &LinearPathOptions::default(),
        )?;
        let length_m = (goal.translation.vector - from.translation.vector).norm();
        self.run_cartesian(path, length_m, &from, goal, speed_m_s, trace)
    }

    /// Runs the joint samples `path` of a Cartesian move from `from` to `goal` (`length_m`
    /// long; a reorientation counts as a tool point 0.1 m from the axis) at `speed_m_s`
    /// through the arm's dynamics; returns the true tip after every physics step (BF) when
    /// `trace`, else nothing.
    pub(super) fn run_cartesian(
        &mut self,
        path: Vec<Joints>,
        length_m: f64,
        from: &Isometry3<f64>,
        goal: &Isometry3<f64>,
        speed_m_s: f64,
        trace: bool,
    ) -> Result<Vec<Vector3<f64>>> {
        let end = *path.last().expect("at least one sample");
        let length_m = length_m.max(0.1 * from.rotation.angle_to(&goal.rotation));
        let mut samples = Vec::with_capacity(path.len() + 1);
        samples.push(self.q);
        samples.extend(path);
        let trajectory =
            SampledPath::new(samples, length_m, speed_m_s, &self.cell.scene.robot.servo);
        let mut tips = Vec::new();
        self.simulate(&trajectory, end, trace.then_some(&mut tips))?;
        Ok(tips)
    }

    /// Runs `trajectory` (ending at the commanded joints `goal`) through the arm's dynamics:
    /// the clock advances by the move, the truth is drawn at the settled servo angles (a
    /// fresh repeatability draw); with `tips`, the true tip after every physics step. After
    /// a collision the controller holds the arm where it stopped.
    pub(super) fn simulate(
        &mut self,
        trajectory: &dyn JointTrajectory,
        goal: Joints,
        mut tips: Option<&mut Vec<Vector3<f64>>>,
    ) -> Result<()> {
        self.epoch = None;
        let start_clock = self.dynamics.clock_s();
        let cell = &self.cell;
        let mut tip_error = None;
        let outcome = self.dynamics.run(trajectory, |_, q_servo| {
            if let Some(tips) = tips.as_deref_mut() {
                match cell.true_tip_bf(q_servo) {
                    Ok(tip_bf) => tips.push(tip_bf),
                    Err(e) => tip_error = Some(e),
                }
            }
        });
        self.clock_s += self.dynamics.clock_s() - start_clock;
        if let Some(e) = tip_error {
            return Err(e);
        }
        let q_servo = self.dynamics.joints();
        match outcome {
            Ok(o) => {
                self.q = goal;
                self.last_move = Some(o);
            }
            Err(e) => {
                self.q = q_servo;
                self.truth = self.cell.truth_servo(
                    &self.q,
                    &q_servo,
                    &self.bf_from_pf,
                    None::<&mut ChaCha8Rng>,
                )?;
                return Err(e);
            }
        }
        self.truth =
            self.cell
                .truth_servo(&self.q, &q_servo, &self.bf_from_pf, Some(&mut self.rng))?;
        Ok(())
    }

    /// How the last completed move went (duration, settling, following error).
    pub fn last_move(&self) -> Option<&MoveOutcome> {
        self.last_move.as_ref()
    }

    /// A circular move (MoveC) of `frame` through `via`'s position to `goal` (BF) at
    /// `speed_m_s`, checked as a linear move is; returns the true tip positions along it (BF,
    /// one per physics step).
    pub fn move_circular(
        &mut self,
        via: &Isometry3<f64>,
        goal: &Isometry3<f64>,
        frame: &str,
        speed_m_s: f64,
    ) -> Result<Vec<Vector3<f64>>> {
        let via = &controller_resolution::quantize_pose(via);
        let goal = &controller_resolution::quantize_pose(goal);
        let speed_m_s = quantized_speed(speed_m_s);
        check_speed(speed_m_s)?;
        let from = self.reported_pose(frame)?;
        let path = circular_path(
            &self.arm,
            &self.q,
            via,
            goal,
            frame,
            &LinearPathOptions::default(),
        )?;
        let arc = Arc3::through(
            &from.translation.vector,
            &via.translation.vector,
            &goal.translation.vector,
        )
        .expect("checked by circular_path");
        self.run_cartesian(path, arc.length_m(), &from, goal, speed_m_s, true)
    }

    /// Runs a buffered path of `frame` moves (linear and circular, each to a fine point), and
    /// returns the ink the TRUE tip leaves on the part (within `contact_m` of its surface).
    /// The true tip at the end of each move (with its repeatability draw) is kept:
    /// [`TwinWorld::path_tips`].
    pub fn run_path(
        &mut self,
        moves: &[PathMove],
        frame: &str,
        speed_m_s: f64,
        contact_m: f64,
    ) -> Result<Vec<InkDot>> {
        let mut tips = Vec::new();
        self.path_tips.clear();
        for m in moves {
            match m {
                PathMove::Linear { to } => tips.extend(self.move_linear(to, frame, speed_m_s)?),
                PathMove::Circular { via, to } => {
                    tips.extend(self.move_circular(via, to, frame, speed_m_s)?)
                }
            }
            self.path_tips.push(self.truth.tip_bf);
        }
        let ink = self.part.ink(&tips, &self.bf_from_pf, contact_m);
        self.path_trace = tips;
        Ok(ink)
    }

    /// GROUND TRUTH: the true tip (BF) after every physics step of the last path run: the
    /// path the tool really drew.
    pub fn path_trace(&self) -> &[Vector3<f64>] {
        &self.path_trace
    }

    /// GROUND TRUTH: the true tip (BF) at the end of each move of the last path run, in order.
    pub fn path_tips(&self) -> &[Vector3<f64>] {
        &self.path_tips
    }

    /// GROUND TRUTH: the ink the last path run through the `Cell` trait left on the part.
    pub fn ink(&self) -> &[InkDot] {
        &self.ink
    }

    pub(crate) fn set_ink(&mut self, ink: Vec<InkDot>) {
        self.ink = ink;
    }
}
