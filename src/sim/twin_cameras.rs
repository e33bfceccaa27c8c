//! The twin's cameras as a hardware [`CameraSource`]: a rehearsal over the serial link sees
//! the same rendered (or analytic) frames as one in process.

use image::RgbImage;
use nalgebra::Vector2;

use super::twin_cell::{lock_twin, SharedTwin};
use crate::engine::PixelWindow;
use crate::error::Result;
use crate::hardware::CameraSource;
use crate::vision::BlinkCode;

/// The twin's cameras (rendered, or the analytic sensor), for a rehearsal over the link.
#[derive(Debug)]
pub struct TwinCameras(pub SharedTwin);

impl CameraSource for TwinCameras {
    fn capture_burst(&mut self, cam: usize) -> Result<Vec<RgbImage>> {
        lock_twin(&self.0).capture_burst(cam)
    }
    fn bayer(&self, _cam: usize) -> bool {
        lock_twin(&self.0).scene().sensor.bayer
    }
    fn observe_leds(&mut self, cam: usize) -> Result<Vec<Vector2<f64>>> {
        lock_twin(&self.0).observe_leds(cam)
    }
    fn observe_leds_in(&mut self, cam: usize, window: &PixelWindow) -> Result<Vec<Vector2<f64>>> {
        lock_twin(&self.0).observe_leds_in(cam, window)
    }
    fn observe_coded_leds_in(
        &mut self,
        cam: usize,
        window: Option<&PixelWindow>,
        codes: &[BlinkCode],
    ) -> Result<Vec<Vec<Vector2<f64>>>> {
        lock_twin(&self.0).observe_coded_leds_in(cam, window, codes)
    }
    fn observe_cues(&mut self, cam: usize, max_cues: usize) -> Result<Vec<Vector2<f64>>> {
        lock_twin(&self.0).observe_cues(cam, max_cues)
    }
}
