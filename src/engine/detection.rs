//! Detection (paper section III-C) as the engine runs it: the arm out of the view, the cues
//! observed a few times in every camera and averaged, matched and labelled, and the fixture
//! pose estimated with the current models (the estimate itself is in `fixture_estimate.rs`).

use nalgebra::Vector2;

use super::cell::{mean_of_tracks, Cell};
use super::fixture_estimate::{estimate_fixture, match_cues, FixtureEstimate};
use super::Engine;
use crate::error::{Error, Result};

/// The arm counts as at its clear pose within this of each joint (rad).
const CLEAR_JOINTS_TOLERANCE_RAD: f64 = 1e-6;

impl Engine {
    /// Detection (paper section III-C): finds, matches and labels the cues in every camera and
    /// estimates the fixture pose with the current models.
    pub fn detect(&mut self, cell: &mut dyn Cell) -> Result<FixtureEstimate> {
        self.guarded(cell, |e, cell| e.detect_unguarded(cell))
    }

    /// [`Engine::detect`] without the stop guard, for the stages that call it.
    pub(super) fn detect_unguarded(&mut self, cell: &mut dyn Cell) -> Result<FixtureEstimate> {
        let f = self.detect_quietly(cell)?;
        let t = f.bf_from_pf.translation.vector;
        self.say(&format!(
            "detection: fixture at ({:.4}, {:.4}, {:.4}) m, cue triangle within {:.2} mm of the design",
            t.x,
            t.y,
            t.z,
            f.shape_residual_m * 1e3
        ));
        Ok(f)
    }

    /// [`Engine::detect`] without the progress line. Each camera's cues are the mean of
    /// `cue_observations` observations (stereo pairs at different instants: averages noise
    /// and vibration).
    pub(super) fn detect_quietly(&mut self, cell: &mut dyn Cell) -> Result<FixtureEstimate> {
        self.clear_view(cell)?;
        let n = self.config.cue_observations;
        let mut per_cam: Vec<Vec<Vec<Vector2<f64>>>> = vec![Vec::new(); self.models.len()];
        for _ in 0..n {
            for (cam, obs) in per_cam.iter_mut().enumerate() {
                obs.push(self.observe_cues_counted(cell, cam)?);
            }
        }
        let detections: Vec<Vec<Vector2<f64>>> =
            per_cam.iter().map(|o| mean_of_tracks(o, 2.0)).collect();
        let labelled = match_cues(
            &self.models,
            &self.setup,
            &detections,
            self.config.max_cue_residual_px,
            self.config.min_side_difference_m,
        )?;
        for why in &labelled.left_out {
            let note = format!("detection: {why}; left out of the fixture estimate");
            self.say(&note);
            self.notes.push(note);
        }
        let f = estimate_fixture(
            &self.models,
            &self.setup,
            &labelled.per_camera,
            self.config.level_fixture,
        )?;
        self.set_fixture(f.clone());
        Ok(f)
    }

    /// Moves the arm to the setup's `clear_joints` (it then hides no cue), unless it is there.
    pub(super) fn clear_view(&mut self, cell: &mut dyn Cell) -> Result<()> {
        let q = cell.joints()?;
        let clear = self.setup.clear_joints;
        // A controller reports joints to its own resolution (the serial protocol's 1e-5°):
        // within 1 µrad the arm is there.
        if (0..6).any(|k| (q[k] - clear[k]).abs() > CLEAR_JOINTS_TOLERANCE_RAD) {
            self.move_joints_checked(cell, &clear, "the move to the clear view")?;
        }
        Ok(())
    }

    /// Adopts `f` as the fixture estimate; the collision model places the plate and the
    /// part there.
    pub(super) fn set_fixture(&mut self, f: FixtureEstimate) {
        self.clearance.place_fixture(&f.bf_from_pf, false);
        self.fixture = Some(f);
    }

    pub(super) fn fixture_or_err(&self) -> Result<&FixtureEstimate> {
        self.fixture
            .as_ref()
            .ok_or_else(|| Error::OutOfOrder("detection must run before teach".into()))
    }
}
