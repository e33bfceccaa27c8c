//! A [`Cell`] with the cell file's limits in front of it: every move is checked against the
//! work zone and the speed caps (and the arm's joint limits) before the inner cell sees it, so
//! a refused move sends nothing; every move can be logged (the dry run prints them); and
//! Ctrl-C stops the robot at the next move.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

use image::RgbImage;
use nalgebra::{Isometry3, Vector2};

use super::safety::Safety;
use crate::engine::{Cell, CellSetup, PathMove, PixelWindow};
use crate::error::{Error, Result};
use crate::robot::{Joints, OpwArm};
use crate::vision::BlinkCode;

/// Receives a line per move (what, where).
pub type MoveLog = Box<dyn FnMut(&str)>;

/// The inner cell behind the limits.
pub struct GuardedCell<C: Cell> {
    inner: C,
    safety: Safety,
    log: Option<MoveLog>,
    interrupt: Option<Arc<AtomicBool>>,
    moves: usize,
}

impl<C: Cell> std::fmt::Debug for GuardedCell<C> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("GuardedCell")
            .field("safety", &self.safety)
            .field("moves", &self.moves)
            .finish()
    }
}

impl<C: Cell> GuardedCell<C> {
    /// `inner` behind `safety` (checked here).
    pub fn new(inner: C, safety: Safety) -> Result<Self> {
        safety.validate()?;
        Ok(GuardedCell {
            inner,
            safety,
            log: None,
            interrupt: None,
            moves: 0,
        })
    }

    /// Logs every move to `log`.
    pub fn with_log(mut self, log: MoveLog) -> Self {
        self.log = Some(log);
        self
    }

    /// Stops the robot and fails the next move once `flag` is set (Ctrl-C).
    pub fn with_interrupt(mut self, flag: Arc<AtomicBool>) -> Self {
        self.interrupt = Some(flag);
        self
    }

    /// The inner cell.
    pub fn inner(&self) -> &C {
        &self.inner
    }

    /// The inner cell, mutably.
    pub fn inner_mut(&mut self) -> &mut C {
        &mut self.inner
    }

    /// Moves passed on so far.
    pub fn moves(&self) -> usize {
        self.moves
    }

    fn before_move(&mut self, line: impl FnOnce() -> String) -> Result<()> {
        if self
            .interrupt
            .as_ref()
            .is_some_and(|f| f.load(Ordering::SeqCst))
        {
            let stopped = self.inner.stop();
            return Err(Error::Interrupted {
                what: "cell run".into(),
                message: format!(
                    "the robot was told to stop after {} moves{}",
                    self.moves,
                    match stopped {
                        Ok(()) => String::new(),
                        Err(e) => format!(" (the stop failed: {e})"),
                    }
                ),
            });
        }
        self.moves += 1;
        if let Some(log) = &mut self.log {
            log(&format!("move {:>4}: {}", self.moves, line()));
        }
        Ok(())
    }
}

fn mm(p: &Isometry3<f64>) -> String {
    let t = p.translation.vector * 1e3;
    format!("({:.2}, {:.2}, {:.2}) mm", t.x, t.y, t.z)
}

impl<C: Cell> Cell for GuardedCell<C> {
    fn setup(&self) -> &CellSetup {
        self.inner.setup()
    }
    fn arm(&self) -> &OpwArm {
        self.inner.arm()
    }
    fn joints(&mut self) -> Result<Joints> {
        self.inner.joints()
    }
    fn reported_pose(&mut self, frame: &str) -> Result<Isometry3<f64>> {
        self.inner.reported_pose(frame)
    }

    fn move_joints(&mut self, q: &Joints, speed_fraction: f64) -> Result<()> {
        self.inner.arm().chain.check_limits(q)?;
        let from = self.inner.joints()?;
        let tip = self.inner.setup().tip_frame.clone();
        self.safety
            .check_joint_move(self.inner.arm(), &tip, &from, q, speed_fraction)?;
        self.before_move(|| {
            format!(
                "MoveJ to [{}] deg at {:.0} % speed",
                q.iter()
                    .map(|v| format!("{:.3}", v.to_degrees()))
                    .collect::<Vec<_>>()
                    .join(", "),
                speed_fraction * 100.0
            )
        })?;
        self.inner.move_joints(q, speed_fraction)
    }

    fn move_linear(&mut self, goal: &Isometry3<f64>, frame: &str, speed_m_s: f64) -> Result<()> {
        let tip = self.inner.setup().tip_frame.clone();
        // The zone bounds the TCP: for another frame, check where the TCP will be.
        let tcp_goal = if frame == tip {
            *goal
        } else {
            let q = self.inner.joints()?;
            let arm = self.inner.arm();
            *goal * arm.forward(&q, frame)?.inverse() * arm.forward(&q, &tip)?
        };
        self.safety.check_linear(&tcp_goal, speed_m_s)?;
        self.before_move(|| {
            format!(
                "MoveL {frame} to {} at {:.1} mm/s",
                mm(goal),
                speed_m_s * 1e3
            )
        })?;
        self.inner.move_linear(goal, frame, speed_m_s)
    }

    fn run_path(&mut self, moves: &[PathMove], frame: &str, speed_m_s: f64) -> Result<()> {
        if frame != self.inner.setup().tip_frame {
            return Err(Error::Unsafe(format!(
                "a path of frame `{frame}`: the work zone bounds the TCP ({}), paths must use it",
                self.inner.setup().tip_frame
            )));
        }
        let start = self.inner.reported_pose(frame)?;
        self.safety.check_path(&start, moves, speed_m_s)?;
        let circ = moves
            .iter()
            .filter(|m| matches!(m, PathMove::Circular { .. }))
            .count();
        self.before_move(|| {
            format!(
                "path of {} moves ({circ} MoveC) to {} at {:.1} mm/s",
                moves.len(),
                moves.last().map_or("-".into(), |m| mm(m.end())),
                speed_m_s * 1e3
            )
        })?;
        self.inner.run_path(moves, frame, speed_m_s)
    }

    fn capture_burst(&mut self, cam: usize) -> Result<Vec<RgbImage>> {
        self.inner.capture_burst(cam)
    }
    fn observe_leds(&mut self, cam: usize) -> Result<Vec<Vector2<f64>>> {
        self.inner.observe_leds(cam)
    }
    fn observe_leds_in(&mut self, cam: usize, window: &PixelWindow) -> Result<Vec<Vector2<f64>>> {
        self.inner.observe_leds_in(cam, window)
    }
    fn observe_coded_leds_in(
        &mut self,
        cam: usize,
        window: Option<&PixelWindow>,
        codes: &[BlinkCode],
    ) -> Result<Vec<Vec<Vector2<f64>>>> {
        self.inner.observe_coded_leds_in(cam, window, codes)
    }
    fn observe_cues(&mut self, cam: usize, max_cues: usize) -> Result<Vec<Vector2<f64>>> {
        self.inner.observe_cues(cam, max_cues)
    }
    fn stop(&mut self) -> Result<()> {
        self.inner.stop()
    }
    fn stage_started(&mut self, stage: &crate::engine::SampleStage) {
        self.inner.stage_started(stage);
    }
}
