//! The rehearsal's animation: the twin driven through a recording [`Cell`] that draws a
//! bystander's frame after every move, captioned with the engine's latest progress line, and
//! the frames written as an animated GIF.

use std::cell::RefCell;
use std::path::Path;
use std::rc::Rc;
use std::sync::MutexGuard;

use image::codecs::gif::{GifEncoder, Repeat};
use image::{Delay, Frame, Rgb, RgbImage, RgbaImage};
use nalgebra::{Isometry3, Vector2, Vector3};

use super::detection_log::DetectionLog;
use crate::atomic_file::write_atomic;
use crate::engine::{Cell, CellSetup, PathMove, PixelWindow, SampleStage};
use crate::error::{Error, Result};
use crate::robot::{Joints, OpwArm};
use crate::sim::{lock_twin, Bystander, SharedTwin, TwinWorld};
use crate::vision::draw_label;
use crate::vision::BlinkCode;

/// Most frames kept in an animation (evenly chosen), so that the GIF stays a few MB.
pub const MAX_FRAMES: usize = 160;

/// The engine's `Cell` for a rehearsal: the cell it drives (the twin in-process, or the
/// hardware cell talking to a virtual controller that moves the same twin), recording the
/// twin's ground truth after every linear move and drawing a bystander frame after each move
/// when asked.
pub struct Recorder {
    inner: Box<dyn Cell>,
    twin: SharedTwin,
    bystander: Option<Bystander>,
    caption: Rc<RefCell<String>>,
    frames: Vec<RgbImage>,
    moves: usize,
    /// The stage the engine last said it started.
    stage: Option<SampleStage>,
    /// GROUND TRUTH after every linear move: the engine's stage then, and the true tip (BF).
    linear_moves: Vec<(Option<SampleStage>, Vector3<f64>)>,
    /// GROUND TRUTH: every detection beside its exact place, when asked for.
    detections: Option<DetectionLog>,
}

impl std::fmt::Debug for Recorder {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Recorder")
            .field("frames", &self.frames.len())
            .finish()
    }
}

impl Recorder {
    /// Wraps `inner`, whose world is `twin`; with a bystander, every move adds a frame
    /// captioned with `caption`'s current text.
    pub fn new(
        inner: Box<dyn Cell>,
        twin: SharedTwin,
        bystander: Option<Bystander>,
        caption: Rc<RefCell<String>>,
    ) -> Self {
        Recorder {
            inner,
            twin,
            bystander,
            caption,
            frames: Vec::new(),
            moves: 0,
            stage: None,
            linear_moves: Vec::new(),
            detections: None,
        }
    }

    /// Logs every detection from now on beside its exact place (see [`DetectionLog`]).
    pub fn log_detections(&mut self) {
        let log = DetectionLog::new(self.twin().scene());
        self.detections = Some(log);
    }

    /// The detection log (None unless [`Recorder::log_detections`] was called).
    pub fn detections(&self) -> Option<&DetectionLog> {
        self.detections.as_ref()
    }

    /// Logs camera `cam`'s LED candidates (one list per LED), if logging.
    fn log_leds(&mut self, cam: usize, per_led: &[Vec<Vector2<f64>>]) {
        if let Some(log) = &mut self.detections {
            log.leds(&lock_twin(&self.twin), self.stage.as_ref(), cam, per_led);
        }
    }

    /// GROUND TRUTH: after every linear move so far, the stage the engine was in (see
    /// [`Cell::stage_started`]) and the true tip (BF): a study keys them by target (a
    /// target's teach: its approach steps, then the retreat).
    pub fn linear_moves(&self) -> &[(Option<SampleStage>, Vector3<f64>)] {
        &self.linear_moves
    }

    /// The twin (GROUND TRUTH: for the study's measurements, never for the engine).
    pub fn twin(&self) -> MutexGuard<'_, TwinWorld> {
        lock_twin(&self.twin)
    }

    fn snap(&mut self) -> Result<()> {
        if let Some(b) = &self.bystander {
            let mut img = self.twin().bystander_frame(b, true)?;
            let text = self.caption.borrow().clone();
            let y = img.height() as i32 - 16;
            draw_label(&mut img, 6, y, &text, Rgb([255, 255, 255]));
            self.frames.push(img);
        }
        Ok(())
    }

    /// Moves the engine commanded so far (joint, linear, and paths, each one).
    pub fn moves(&self) -> usize {
        self.moves
    }

    /// Frames recorded so far.
    pub fn frame_count(&self) -> usize {
        self.frames.len()
    }

    /// Writes the frames as an animated GIF (looping, `delay_ms` per frame, at most
    /// [`MAX_FRAMES`] evenly chosen), atomically.
    pub fn write_gif(&self, path: &Path, delay_ms: u32) -> Result<()> {
        if self.frames.is_empty() {
            return Err(Error::InvalidArgument {
                name: "animation".into(),
                message: "no frames were recorded".into(),
            });
        }
        let n = self.frames.len();
        let keep = n.min(MAX_FRAMES);
        let mut bytes = Vec::new();
        {
            let mut enc = GifEncoder::new_with_speed(&mut bytes, 20);
            let gif_err = |e: image::ImageError| Error::Output {
                what: "the animation's GIF encoding".into(),
                message: e.to_string(),
            };
            enc.set_repeat(Repeat::Infinite).map_err(gif_err)?;
            for k in 0..keep {
                let img = &self.frames[k * n / keep];
                let rgba = RgbaImage::from_fn(img.width(), img.height(), |x, y| {
                    let p = img.get_pixel(x, y);
                    image::Rgba([p[0], p[1], p[2], 255])
                });
                let delay = Delay::from_numer_denom_ms(delay_ms, 1);
                enc.encode_frame(Frame::from_parts(rgba, 0, 0, delay))
                    .map_err(gif_err)?;
            }
        }
        write_atomic(path, &bytes)
    }
}

impl Cell for Recorder {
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
        self.moves += 1;
        self.inner.move_joints(q, speed_fraction)?;
        self.snap()
    }
    fn move_linear(&mut self, goal: &Isometry3<f64>, frame: &str, speed_m_s: f64) -> Result<()> {
        self.moves += 1;
        self.inner.move_linear(goal, frame, speed_m_s)?;
        let tip = self.twin().truth().tip_bf;
        self.linear_moves.push((self.stage.clone(), tip));
        self.snap()
    }
    fn run_path(&mut self, moves: &[PathMove], frame: &str, speed_m_s: f64) -> Result<()> {
        self.moves += 1;
        self.inner.run_path(moves, frame, speed_m_s)?;
        self.snap()
    }
    fn capture_burst(&mut self, cam: usize) -> Result<Vec<RgbImage>> {
        self.inner.capture_burst(cam)
    }
    fn observe_leds(&mut self, cam: usize) -> Result<Vec<Vector2<f64>>> {
        let found = self.inner.observe_leds(cam)?;
        self.log_leds(cam, std::slice::from_ref(&found));
        Ok(found)
    }
    fn observe_leds_in(&mut self, cam: usize, window: &PixelWindow) -> Result<Vec<Vector2<f64>>> {
        let found = self.inner.observe_leds_in(cam, window)?;
        self.log_leds(cam, std::slice::from_ref(&found));
        Ok(found)
    }
    fn observe_coded_leds_in(
        &mut self,
        cam: usize,
        window: Option<&PixelWindow>,
        codes: &[BlinkCode],
    ) -> Result<Vec<Vec<Vector2<f64>>>> {
        let found = self.inner.observe_coded_leds_in(cam, window, codes)?;
        self.log_leds(cam, &found);
        Ok(found)
    }
    fn observe_cues(&mut self, cam: usize, max_cues: usize) -> Result<Vec<Vector2<f64>>> {
        let found = self.inner.observe_cues(cam, max_cues)?;
        if let Some(log) = &mut self.detections {
            log.cues(&lock_twin(&self.twin), self.stage.as_ref(), cam, &found);
        }
        Ok(found)
    }
    fn stop(&mut self) -> Result<()> {
        self.inner.stop()
    }
    fn stage_started(&mut self, stage: &SampleStage) {
        self.stage = Some(stage.clone());
        self.inner.stage_started(stage);
    }
}
