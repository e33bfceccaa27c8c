//! The twin as a [`Cell`]: the engine's view of [`TwinWorld`] — commanded moves, the
//! controller's NOMINAL reports, captured bursts (or the analytic sensor). Ground truth stays
//! on `TwinWorld`'s own methods, which the trait does not expose.

use image::RgbImage;
use nalgebra::{Isometry3, Vector2};

use super::twin::TwinWorld;
use crate::engine::{Cell, CellSetup, PathMove};
use crate::error::Result;
use crate::robot::{Joints, OpwArm};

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
        TwinWorld::move_linear(self, goal, frame, speed_m_s).map(|_| ())
    }

    fn run_path(&mut self, moves: &[PathMove], frame: &str, speed_m_s: f64) -> Result<()> {
        let ink = TwinWorld::run_path(self, moves, frame, speed_m_s, INK_CONTACT_M)?;
        self.set_ink(ink);
        Ok(())
    }

    fn capture_burst(&mut self, cam: usize) -> Result<Vec<RgbImage>> {
        TwinWorld::capture_burst(self, cam)
    }

    fn observe_led(&mut self, cam: usize) -> Result<Option<Vector2<f64>>> {
        TwinWorld::observe_led(self, cam)
    }

    fn observe_cues(&mut self, cam: usize) -> Result<Vec<Vector2<f64>>> {
        TwinWorld::observe_cues(self, cam)
    }

    fn stop(&mut self) -> Result<()> {
        Ok(())
    }
}
