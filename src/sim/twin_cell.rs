//! The twin as a [`Cell`]: the engine's view of [`TwinWorld`] — commanded moves, the
//! controller's NOMINAL reports, captured bursts (or the analytic sensor). Ground truth stays
//! on `TwinWorld`'s own methods, which the trait does not expose.

use std::sync::{Arc, Mutex, MutexGuard};

use image::RgbImage;
use nalgebra::{Isometry3, Vector2};

use super::twin::TwinWorld;
use crate::engine::{Cell, CellSetup, PathMove, PixelWindow};
use crate::error::Result;
use crate::robot::{Joints, OpwArm};
use crate::vision::BlinkCode;

/// The tip counts as touching the part (leaving ink) within this distance of it (m).
pub const INK_CONTACT_M: f64 = 0.0005;

impl Cell for TwinWorld {
    fn setup(&self) -> &CellSetup {
        TwinWorld::setup(self)
    }

    fn arm(&self) -> &OpwArm {
        TwinWorld::arm(self)
    }

    fn joints(&mut self) -> Result<Joints> {
        Ok(TwinWorld::joints(self))
    }

    fn reported_pose(&mut self, frame: &str) -> Result<Isometry3<f64>> {
        TwinWorld::reported_pose(self, frame)
    }

    fn move_joints(&mut self, q: &Joints, speed_fraction: f64) -> Result<()> {
        TwinWorld::move_joints(self, q, speed_fraction)
    }

    fn move_linear(&mut self, goal: &Isometry3<f64>, frame: &str, speed_m_s: f64) -> Result<()> {
        TwinWorld::move_linear_untraced(self, goal, frame, speed_m_s)
    }

    fn run_path(&mut self, moves: &[PathMove], frame: &str, speed_m_s: f64) -> Result<()> {
        let ink = TwinWorld::run_path(self, moves, frame, speed_m_s, INK_CONTACT_M)?;
        self.set_ink(ink);
        Ok(())
    }

    fn capture_burst(&mut self, cam: usize) -> Result<Vec<RgbImage>> {
        TwinWorld::capture_burst(self, cam)
    }

    fn observe_leds(&mut self, cam: usize) -> Result<Vec<Vector2<f64>>> {
        TwinWorld::observe_leds(self, cam)
    }

    fn observe_leds_in(&mut self, cam: usize, window: &PixelWindow) -> Result<Vec<Vector2<f64>>> {
        TwinWorld::observe_leds_in(self, cam, window)
    }

    fn observe_coded_leds_in(
        &mut self,
        cam: usize,
        window: Option<&PixelWindow>,
        codes: &[BlinkCode],
    ) -> Result<Vec<Vec<Vector2<f64>>>> {
        TwinWorld::observe_coded_leds_in(self, cam, window, codes)
    }

    fn observe_cues(&mut self, cam: usize, max_cues: usize) -> Result<Vec<Vector2<f64>>> {
        TwinWorld::observe_cues(self, cam, max_cues)
    }

    fn stop(&mut self) -> Result<()> {
        Ok(())
    }
}

/// The twin shared between threads: the engine's side (cameras, ground truth for the study)
/// and a virtual controller's (the arm's moves), see `crate::hardware`.
pub type SharedTwin = Arc<Mutex<TwinWorld>>;

/// Locks a shared twin; a thread that panicked while holding it leaves the twin as it was
/// (every twin method leaves it consistent on error), so the poison is ignored.
pub fn lock_twin(twin: &SharedTwin) -> MutexGuard<'_, TwinWorld> {
    twin.lock().unwrap_or_else(|e| e.into_inner())
}

/// A shared twin as the engine's [`Cell`] (in-process: every call locks the twin).
#[derive(Debug)]
pub struct SharedTwinCell {
    twin: SharedTwin,
    setup: CellSetup,
    arm: OpwArm,
}

impl SharedTwinCell {
    /// The cell of `twin` (its nominal setup and arm are copied once).
    pub fn new(twin: SharedTwin) -> Self {
        let (setup, arm) = {
            let t = lock_twin(&twin);
            (t.setup().clone(), t.arm().clone())
        };
        SharedTwinCell { twin, setup, arm }
    }
}

impl Cell for SharedTwinCell {
    fn setup(&self) -> &CellSetup {
        &self.setup
    }
    fn arm(&self) -> &OpwArm {
        &self.arm
    }
    fn joints(&mut self) -> Result<Joints> {
        Cell::joints(&mut *lock_twin(&self.twin))
    }
    fn reported_pose(&mut self, frame: &str) -> Result<Isometry3<f64>> {
        Cell::reported_pose(&mut *lock_twin(&self.twin), frame)
    }
    fn move_joints(&mut self, q: &Joints, speed_fraction: f64) -> Result<()> {
        Cell::move_joints(&mut *lock_twin(&self.twin), q, speed_fraction)
    }
    fn move_linear(&mut self, goal: &Isometry3<f64>, frame: &str, speed_m_s: f64) -> Result<()> {
        Cell::move_linear(&mut *lock_twin(&self.twin), goal, frame, speed_m_s)
    }
    fn run_path(&mut self, moves: &[PathMove], frame: &str, speed_m_s: f64) -> Result<()> {
        Cell::run_path(&mut *lock_twin(&self.twin), moves, frame, speed_m_s)
    }
    fn capture_burst(&mut self, cam: usize) -> Result<Vec<RgbImage>> {
        Cell::capture_burst(&mut *lock_twin(&self.twin), cam)
    }
    fn observe_leds(&mut self, cam: usize) -> Result<Vec<Vector2<f64>>> {
        Cell::observe_leds(&mut *lock_twin(&self.twin), cam)
    }
    fn observe_leds_in(&mut self, cam: usize, window: &PixelWindow) -> Result<Vec<Vector2<f64>>> {
        Cell::observe_leds_in(&mut *lock_twin(&self.twin), cam, window)
    }
    fn observe_coded_leds_in(
        &mut self,
        cam: usize,
        window: Option<&PixelWindow>,
        codes: &[BlinkCode],
    ) -> Result<Vec<Vec<Vector2<f64>>>> {
        Cell::observe_coded_leds_in(&mut *lock_twin(&self.twin), cam, window, codes)
    }
    fn observe_cues(&mut self, cam: usize, max_cues: usize) -> Result<Vec<Vector2<f64>>> {
        Cell::observe_cues(&mut *lock_twin(&self.twin), cam, max_cues)
    }
    fn stop(&mut self) -> Result<()> {
        Cell::stop(&mut *lock_twin(&self.twin))
    }
}
