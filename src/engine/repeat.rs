//! Repeat (paper section III-E): the fixture checked in camera space against the program's
//! signature, re-teach when it moved (a new preplan when the cameras moved too), and the
//! program run as one buffered path at process speed.

use nalgebra::Translation3;

use super::cell::{Cell, PathMove};
use super::path_moves::path_moves;
use super::program::TaughtProgram;
use super::target::Target;
use super::Engine;
use crate::error::{Error, Result};
use crate::robot::{circular_path, linear_path, LinearPathOptions};

/// The outcome of repeat.
#[derive(Debug, Clone, PartialEq)]
pub struct RepeatOutcome {
    /// Whether the fixture (or a camera) had moved and the path was taught again.
    pub reteach: bool,
    /// Largest cue displacement against the program's signature, over cameras and cues (px);
    /// infinite when a cue was not found near its old place.
    pub cue_shift_px: f64,
    /// Whether the cameras were found moved (then the preplan was redone).
    pub cameras_moved: bool,
    /// The program that was run (the new one after a re-teach).
    pub program: TaughtProgram,
}

impl Engine {
    /// Takes a program's models, samples and fixture as the engine's state (to repeat or
    /// re-teach without a new preplan).
    pub fn adopt(&mut self, program: &TaughtProgram) -> Result<()> {
        if program.cameras.len() != self.setup.cameras.len() {
            return Err(Error::InvalidArgument {
                name: "program".into(),
                message: format!(
                    "{} cameras in the program, {} in the cell",
                    program.cameras.len(),
                    self.setup.cameras.len()
                ),
            });
        }
        self.models = program.models();
        self.samples = program.samples.clone();
        self.set_fixture(program.fixture.clone());
        Ok(())
    }

    /// The largest displacement (px) of the program's cues in the cameras now: each signature
    /// cue against the nearest detection (infinite if a camera sees no cue near it in
    /// [`super::CUE_TRIES`] bursts).
    pub fn cue_shift_px(&mut self, cell: &mut dyn Cell, program: &TaughtProgram) -> Result<f64> {
        self.guarded(cell, |e, cell| e.cue_shift_px_unguarded(cell, program))
    }

    /// [`Engine::cue_shift_px`] without the stop guard, for the stages that call it.
    pub(super) fn cue_shift_px_unguarded(
        &mut self,
        cell: &mut dyn Cell,
        program: &TaughtProgram,
    ) -> Result<f64> {
        self.clear_view(cell)?;
        let mut worst: f64 = 0.0;
        // A camera that did not see every cue at the teach has no signature to compare.
        for (cam, sig) in program.signature().iter().enumerate() {
            let Some(sig) = sig else {
                continue;
            };
            let d = self.observe_every_cue(cell, cam)?;
            for c in sig {
                let near = d
                    .iter()
                    .map(|uv| (uv - c).norm())
                    .fold(f64::INFINITY, f64::min);
                worst = worst.max(near);
            }
        }
        Ok(worst)
    }

    /// Repeat (paper section III-E): detects the cues; if they moved in camera space by more
    /// than the threshold, checks the cameras (an LED observation against the models; moved
    /// cameras mean a new preplan), detects the fixture and teaches `targets` again; then runs
    /// the (new) program as one buffered path at process speed.
    pub fn repeat(
        &mut self,
        cell: &mut dyn Cell,
        program: &TaughtProgram,
        targets: &[Target],
    ) -> Result<RepeatOutcome> {
        self.guarded(cell, |e, cell| e.repeat_unguarded(cell, program, targets))
    }

    /// [`Engine::repeat`] without the stop guard, for the stages that call it.
    pub(super) fn repeat_unguarded(
        &mut self,
        cell: &mut dyn Cell,
        program: &TaughtProgram,
        targets: &[Target],
    ) -> Result<RepeatOutcome> {
        self.adopt(program)?;
        let shift = self.cue_shift_px_unguarded(cell, program)?;
        let mut cameras_moved = false;
        let program = if shift > self.config.reteach_threshold_px {
            self.say(&format!(
                "repeat: the cues moved by {shift:.2} px (threshold {:.2} px): teaching again",
                self.config.reteach_threshold_px
            ));
            cameras_moved = self.cameras_moved(cell)?;
            if cameras_moved {
                self.say("repeat: the cameras moved too: preplan again");
                self.samples.clear();
                self.preplan_unguarded(cell)?;
            }
            self.detect_unguarded(cell)?;
            self.teach_unguarded(cell, targets)?
        } else {
            self.say(&format!(
                "repeat: the cues are where they were ({shift:.2} px ≤ {:.2} px)",
                self.config.reteach_threshold_px
            ));
            program.clone()
        };
        self.run_program_unguarded(cell, &program)?;
        Ok(RepeatOutcome {
            reteach: shift > self.config.reteach_threshold_px,
            cue_shift_px: shift,
            cameras_moved,
            program,
        })
    }

    /// Whether a camera has moved since its model was fitted: the LED, where the robot is now,
    /// reprojects more than `camera_moved_px` from where the camera sees it.
    pub(super) fn cameras_moved(&mut self, cell: &mut dyn Cell) -> Result<bool> {
        let led = cell
            .reported_pose(self.setup.led_frame())?
            .translation
            .vector;
        // The wide gate: a camera that moved sees the LED far from where its model says.
        let uvs = self
            .observe_leds_gated(cell, &[led], super::NOMINAL_GATE_PX)?
            .swap_remove(0);
        let mut moved = false;
        for (cam, uv) in uvs.iter().enumerate() {
            if let (Some(uv), Some(p)) = (uv, self.models[cam].project(&led)) {
                moved |= (uv - p).norm() > self.config.camera_moved_px;
            }
        }
        Ok(moved)
    }

    /// Runs a program: a joint move above its first pose, then every taught pose as one
    /// buffered linear path at process speed, then back out along the tool axis.
    pub fn run_program(&mut self, cell: &mut dyn Cell, program: &TaughtProgram) -> Result<()> {
        self.guarded(cell, |e, cell| e.run_program_unguarded(cell, program))
    }

    /// [`Engine::run_program`] without the stop guard, for the stages that call it.
    pub(super) fn run_program_unguarded(
        &mut self,
        cell: &mut dyn Cell,
        program: &TaughtProgram,
    ) -> Result<()> {
        self.run_program_as_unguarded(cell, program, self.config.circular_moves)
    }

    /// As [`Engine::run_program`], with arcs as circular moves or not (`circular_moves`).
    pub fn run_program_as(
        &mut self,
        cell: &mut dyn Cell,
        program: &TaughtProgram,
        circular_moves: bool,
    ) -> Result<()> {
        self.guarded(cell, |e, cell| {
            e.run_program_as_unguarded(cell, program, circular_moves)
        })
    }

    /// [`Engine::run_program_as`] without the stop guard, for the stages that call it.
    pub(super) fn run_program_as_unguarded(
        &mut self,
        cell: &mut dyn Cell,
        program: &TaughtProgram,
        circular_moves: bool,
    ) -> Result<()> {
        let Some(first) = program.targets.first() else {
            return Err(Error::InvalidArgument {
                name: "program".into(),
                message: "has no taught targets to run".into(),
            });
        };
        let standoff = Translation3::new(0.0, 0.0, -self.config.approach_standoff_m);
        let above = first.bf_from_tool * standoff;
        let q_above = cell
            .arm()
            .inverse_nearest(&above, &program.tip_frame, &first.joints_rad)?;
        self.move_joints_checked(cell, &q_above, "the move above the path's first pose")?;
        let (mut path, names) = path_moves(program, circular_moves);
        let last = *path.last().expect("non-empty").end();
        path.push(PathMove::Linear {
            to: last * standoff,
        });
        // Check every segment before the robot moves, naming the one that fails.
        let mut q = q_above;
        let options = LinearPathOptions::default();
        for (k, m) in path.iter().enumerate() {
            let name = names.get(k).map_or("the retreat", |n| n.as_str());
            let samples = match m {
                PathMove::Linear { to } => {
                    linear_path(cell.arm(), &q, to, &program.tip_frame, &options)
                }
                PathMove::Circular { via, to } => {
                    circular_path(cell.arm(), &q, via, to, &program.tip_frame, &options)
                }
            }
            .map_err(|e| Error::TargetFailed {
                target: name.to_string(),
                reason: format!("the move to it cannot be run: {e}"),
            })?;
            let mut swept = vec![q];
            swept.extend(&samples);
            self.check_path(cell.arm(), &swept, &format!("the path's move to {name}"))?;
            q = *samples.last().expect("at least one sample");
        }
        let arcs = path
            .iter()
            .filter(|m| matches!(m, PathMove::Circular { .. }))
            .count();
        self.say(&format!(
            "repeat: running {} taught poses ({} moves, {arcs} of them circular) at {:.0} mm/s",
            program.targets.len(),
            path.len() - 1,
            self.config.process_speed_m_s * 1e3
        ));
        cell.run_path(&path, &program.tip_frame, self.config.process_speed_m_s)
    }
}
