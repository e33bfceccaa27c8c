//! A cell that passes everything on to another but fails the `n`th motion (a joint move, a
//! linear move or a path), or panics at it, and counts the stops it is told and that the cell
//! it wraps accepted.
#![allow(dead_code)]

use image::RgbImage;
use nalgebra::{Isometry3, Vector2};
use teachless::engine::{Cell, CellSetup, PathMove, PixelWindow};
use teachless::robot::{Joints, OpwArm};
use teachless::vision::BlinkCode;
use teachless::Error;

/// What the `n`th motion does instead of moving.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Failure {
    /// Returns [`Error::MoveFailed`] (a collision, say).
    Error,
    /// Panics (a bug).
    Panic,
}

/// The wrapper.
pub struct FailingCell<'a> {
    pub inner: &'a mut dyn Cell,
    /// The motion (counted from 0) that fails.
    pub fail_at: usize,
    pub failure: Failure,
    pub motions: usize,
    /// Stops the engine asked for, and how many of them the wrapped cell accepted.
    pub stops: usize,
    pub stops_accepted: usize,
}

impl<'a> FailingCell<'a> {
    pub fn new(inner: &'a mut dyn Cell, fail_at: usize, failure: Failure) -> Self {
        FailingCell {
            inner,
            fail_at,
            failure,
            motions: 0,
            stops: 0,
            stops_accepted: 0,
        }
    }

    fn motion(&mut self) -> teachless::Result<()> {
        let k = self.motions;
        self.motions += 1;
        if k == self.fail_at {
            match self.failure {
                Failure::Error => {
                    return Err(Error::MoveFailed(format!("motion {k} failed (injected)")))
                }
                Failure::Panic => panic!("motion {k} panicked (injected)"),
            }
        }
        Ok(())
    }
}

impl Cell for FailingCell<'_> {
    fn setup(&self) -> &CellSetup {
        self.inner.setup()
    }
    fn arm(&self) -> &OpwArm {
        self.inner.arm()
    }
    fn joints(&mut self) -> teachless::Result<Joints> {
        self.inner.joints()
    }
    fn move_joints(&mut self, q: &Joints, f: f64) -> teachless::Result<()> {
        self.motion()?;
        self.inner.move_joints(q, f)
    }
    fn move_linear(&mut self, g: &Isometry3<f64>, fr: &str, v: f64) -> teachless::Result<()> {
        self.motion()?;
        self.inner.move_linear(g, fr, v)
    }
    fn run_path(&mut self, p: &[PathMove], fr: &str, v: f64) -> teachless::Result<()> {
        self.motion()?;
        self.inner.run_path(p, fr, v)
    }
    fn capture_burst(&mut self, cam: usize) -> teachless::Result<Vec<RgbImage>> {
        self.inner.capture_burst(cam)
    }
    fn observe_leds(&mut self, cam: usize) -> teachless::Result<Vec<Vector2<f64>>> {
        self.inner.observe_leds(cam)
    }
    fn observe_leds_in(
        &mut self,
        cam: usize,
        window: &PixelWindow,
    ) -> teachless::Result<Vec<Vector2<f64>>> {
        self.inner.observe_leds_in(cam, window)
    }
    fn observe_coded_leds_in(
        &mut self,
        cam: usize,
        window: Option<&PixelWindow>,
        codes: &[BlinkCode],
    ) -> teachless::Result<Vec<Vec<Vector2<f64>>>> {
        self.inner.observe_coded_leds_in(cam, window, codes)
    }
    fn observe_cues(
        &mut self,
        cam: usize,
        max_cues: usize,
    ) -> teachless::Result<Vec<Vector2<f64>>> {
        self.inner.observe_cues(cam, max_cues)
    }
    fn stop(&mut self) -> teachless::Result<()> {
        self.stops += 1;
        let r = self.inner.stop();
        self.stops_accepted += usize::from(r.is_ok());
        r
    }
}
