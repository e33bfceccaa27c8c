//! The teach/repeat engine (paper section III, Algorithm 1) on one [`Cell`] trait: preplan,
//! detection, teach and repeat, and the taught program they produce. The engine sees only the
//! trait, never a world's ground truth.
//!
//! One file per stage of the paper: [`preplan`](Engine::preplan) (III-B) in `preplan.rs`,
//! [`detect`](Engine::detect) (III-C) in `detection.rs` over the fixture estimate of
//! `fixture_estimate.rs`, [`teach`](Engine::teach) (III-D, Algorithm 1) in `teach.rs`,
//! [`repeat`](Engine::repeat) (III-E) in `repeat.rs`; the viewing geometry they share (where
//! the LED is seen from, which arm configuration) in `aim.rs`.

mod aim;
mod cell;
mod checked_moves;
mod clearance;
mod config;
mod detection;
mod fixture_estimate;
mod led_choice;
mod local_model;
mod path_moves;
mod pixel_window;
mod preplan;
mod program;
mod repeat;
mod samples;
mod stop_guard;
mod target;
mod teach;
mod triangulated_samples;
mod vision_counts;

use nalgebra::{Isometry3, Vector2, Vector3};

pub use cell::{
    coded_leds_in_burst, confident_detections, cues_in_burst, leds_in_burst, mean_of_tracks,
    CameraSetup, Cell, CellSetup, PathMove, SetupBox, ToolLed, CUE_CONFIDENCE_SHARE,
    TRACK_OUTLIER_FLOOR_PX, TRACK_OUTLIER_SPREADS,
};
pub use checked_moves::{MotionChecks, VIA_LIFTS_M};
pub use clearance::{
    CellClearance, Clearance, MOVE_CLEARANCE_M, PROCESS_CLEARANCE_M, ROUGH_FIXTURE_GROWTH_M,
    SWEEP_TOLERANCE_M,
};
pub use config::{LocalModel, TeachConfig, AFFINE_RIDGE_M};
pub use fixture_estimate::{
    check_cue_design, estimate_fixture, level_fit, match_cues, rigid_fit, CueImages,
    FixtureEstimate, MatchedCues, MAX_CUES, MIN_CUES,
};
pub use led_choice::{
    choose_led, LedChoice, Surface, AMBIGUITY_RATIO, BELOW_SURFACE_MARGIN_M, GATE_RMS_FACTOR,
    MIN_GATE_PX, NOMINAL_GATE_PX,
};
pub use local_model::TOOL_ROTATION_RIDGE_M2;
pub use path_moves::path_moves;
pub use pixel_window::{PixelWindow, LED_WINDOW_MARGIN_PX, LED_WINDOW_MIN_SIDE_PX};
pub use preplan::{PreplanReport, KEEP_OUT_MARGIN_M};
pub use program::{ProgramCamera, SkippedTarget, TaughtProgram, TaughtTarget, PROGRAM_VERSION};
pub use repeat::RepeatOutcome;
pub use samples::{refit_camera, sample_weight, RefitReport, Sample, SampleStage, MIN_FIT_SAMPLES};
pub use target::{Motion, Target};
pub use vision_counts::VisionCounts;

use crate::camera::Cahvor;
use crate::error::{Error, Result};

/// A line of progress for the user (the CLI prints them; tests drop them).
pub type Progress = Box<dyn FnMut(&str)>;

/// The teach/repeat engine: the camera models Γ_C (BF, m; px), the LED samples they are
/// fitted to, the fixture estimate `bf_from_pf`, and the stages that change them.
///
/// On the default cell's twin with the analytic sensor (no rendering), two targets taught:
/// ```
/// use std::path::Path;
/// use teachless::engine::Engine;
/// use teachless::sim::{Scene, SensorMode, TwinWorld};
/// let scene = Scene::load(Path::new("scenes/glue_cell.toml"))?;
/// let targets = scene.teach_targets()?;
/// let mut twin = TwinWorld::new(scene.clone(), 7, SensorMode::Analytic)?;
/// let mut engine = Engine::new(&mut twin, scene.teach.clone())?;
/// let preplan = engine.preplan(&mut twin)?;
/// assert!(preplan.rms_px.iter().all(|&rms| rms < 0.5));
/// engine.detect(&mut twin)?;
/// let program = engine.teach(&mut twin, &targets[..2])?;
/// assert_eq!(program.targets.len(), 2);
/// // Each taught pose is within ε of the engine's own estimate of its target.
/// assert!(program.targets.iter().all(|t| t.final_distance_m <= engine.config().epsilon_m));
/// # Ok::<(), teachless::Error>(())
/// ```
pub struct Engine {
    config: TeachConfig,
    setup: CellSetup,
    models: Vec<Cahvor>,
    samples: Vec<Sample>,
    /// The samples as the current models triangulate them, kept between looks.
    triangulated: triangulated_samples::TriangulatedSamples,
    fixture: Option<FixtureEstimate>,
    /// Each of the tool's LEDs in the tip's frame (m), in the setup's order.
    tip_from_leds: Vec<Isometry3<f64>>,
    local_shift_bf: Vector3<f64>,
    /// The local model's gradient (`LocalModel::LocalAffine`; zero otherwise): the shift at
    /// `x` is `local_shift_bf + local_gradient (x − local_focus_bf)` (BF, m per m).
    local_gradient: nalgebra::Matrix3<f64>,
    /// Where the local model was fitted (BF, m): the LED's place at the target.
    local_focus_bf: Vector3<f64>,
    /// The LED gate (px): [`NOMINAL_GATE_PX`] until the models are fitted.
    led_gate_px: f64,
    vision: VisionCounts,
    /// The cell's collision model every commanded move is checked against.
    clearance: CellClearance,
    motion: MotionChecks,
    notes: Vec<String>,
    progress: Progress,
}

impl std::fmt::Debug for Engine {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Engine")
            .field("samples", &self.samples.len())
            .field("fixture", &self.fixture.is_some())
            .finish()
    }
}

/// Bursts of a camera the engine takes, at most, where it needs every cue in one look (the
/// preplan's first sight of the fixture, repeat's check whether it moved) and one is missing: a
/// cue lost in one burst — someone passing, a glue drop that leaves the detector's confidence
/// at its threshold — is seldom lost in the next.
pub const CUE_TRIES: usize = 3;

impl Engine {
    /// An engine for `cell`: models start as the nominal pinholes (no distortion).
    pub fn new(cell: &mut dyn Cell, config: TeachConfig) -> Result<Self> {
        config.validate()?;
        let setup = cell.setup().clone();
        // The tool's LED-to-tip offset is rigid: taken at the setup's clear pose, so it does
        // not carry the last digits of whatever joints the controller reports now (the
        // preplan's keep-out test flipped on a 6e-17 m difference).
        let q = setup.clear_joints;
        let tip = cell.arm().forward(&q, &setup.tip_frame)?;
        if setup.leds.is_empty() {
            return Err(Error::InvalidArgument {
                name: "setup.leds".into(),
                message: "the tool has no LED: the engine sees the arm only by its LEDs".into(),
            });
        }
        let tip_from_leds = setup
            .leds
            .iter()
            .enumerate()
            .map(|(k, l)| {
                let led = cell
                    .arm()
                    .forward(&q, &l.frame)
                    .map_err(|e| Error::InvalidArgument {
                        name: format!("robot.leds[{k}].frame"),
                        message: format!(
                            "the tool's LED {:?} is not a frame of the URDF: {e}",
                            l.frame
                        ),
                    })?;
                Ok(tip.inverse() * led)
            })
            .collect::<Result<Vec<_>>>()?;
        let models = setup
            .cameras
            .iter()
            .map(|c| Cahvor::from(c.nominal.to_cahv()))
            .collect();
        let clearance = CellClearance::new(&setup, cell.arm())?;
        Ok(Engine {
            config,
            setup,
            models,
            samples: Vec::new(),
            triangulated: Default::default(),
            fixture: None,
            tip_from_leds,
            local_shift_bf: Vector3::zeros(),
            local_gradient: nalgebra::Matrix3::zeros(),
            local_focus_bf: Vector3::zeros(),
            led_gate_px: NOMINAL_GATE_PX,
            vision: VisionCounts::default(),
            clearance,
            motion: MotionChecks::default(),
            notes: Vec::new(),
            progress: Box::new(|_| {}),
        })
    }

    /// Sends progress lines to `f`.
    pub fn with_progress(mut self, f: Progress) -> Self {
        self.progress = f;
        self
    }

    /// The current camera models Γ_C (BF, m; px).
    pub fn models(&self) -> &[Cahvor] {
        &self.models
    }

    /// The LED samples so far.
    pub fn samples(&self) -> &[Sample] {
        &self.samples
    }

    /// The current fixture estimate, once detection ran.
    pub fn fixture(&self) -> Option<&FixtureEstimate> {
        self.fixture.as_ref()
    }

    /// The parameters.
    pub fn config(&self) -> &TeachConfig {
        &self.config
    }

    /// Things the engine worked around (a refit that failed, a retried observation).
    pub fn notes(&self) -> &[String] {
        &self.notes
    }

    /// The (first) LED's position given the tool tip's pose (BF, m).
    pub fn led_from_tip(&self, bf_from_tip: &Isometry3<f64>) -> Vector3<f64> {
        (bf_from_tip * self.tip_from_leds[0]).translation.vector
    }

    /// Every LED's position given the tool tip's pose (BF, m), in the setup's order.
    pub fn leds_from_tip(&self, bf_from_tip: &Isometry3<f64>) -> Vec<Vector3<f64>> {
        self.tip_from_leds
            .iter()
            .map(|t| (bf_from_tip * t).translation.vector)
            .collect()
    }

    /// The first LED in the tip's frame (m): the offset the preplan aims with.
    fn tip_from_led(&self) -> &Isometry3<f64> {
        &self.tip_from_leds[0]
    }

    /// Passes a progress line to the engine's progress callback (for a study driving it).
    pub fn say(&mut self, line: &str) {
        (self.progress)(line);
    }

    /// What the cameras saw so far: bursts, misses, LED candidates refused.
    pub fn vision(&self) -> &VisionCounts {
        &self.vision
    }

    /// The current LED gate (px): how far from the reported LED's projection a candidate may be.
    pub fn led_gate_px(&self) -> f64 {
        self.led_gate_px
    }

    /// Narrows the LED gate after a fit of RMS residual `rms_px` (worst camera).
    pub(super) fn fitted_gate(&mut self, rms_px: f64) {
        self.led_gate_px = (GATE_RMS_FACTOR * rms_px).max(MIN_GATE_PX);
    }

    /// The cue plane the LED stays above (BF): the current fixture estimate's, else the
    /// nominal placement's.
    fn cue_surface(&self) -> Surface {
        let bf_from_pf = self
            .fixture
            .as_ref()
            .map(|f| f.bf_from_pf)
            .unwrap_or(self.setup.nominal_bf_from_pf);
        Surface {
            point_bf_m: bf_from_pf.translation.vector,
            normal_bf: bf_from_pf.rotation * self.setup.cue_normal_pf,
        }
    }

    /// The cues camera `cam` sees (px) when every cue is needed in one look: up to
    /// [`CUE_TRIES`] bursts until one shows them all, else the one that showed most. Each burst
    /// is counted in [`Engine::vision`].
    pub(super) fn observe_every_cue(
        &mut self,
        cell: &mut dyn Cell,
        cam: usize,
    ) -> Result<Vec<Vector2<f64>>> {
        let want = self.setup.cues_pf_m.len();
        let mut best = Vec::new();
        for _ in 0..CUE_TRIES {
            let d = self.observe_cues_counted(cell, cam)?;
            if d.len() >= want {
                return Ok(d);
            }
            if d.len() > best.len() {
                best = d;
            }
        }
        Ok(best)
    }

    /// The cues camera `cam` sees (px), counted in [`Engine::vision`].
    pub(super) fn observe_cues_counted(
        &mut self,
        cell: &mut dyn Cell,
        cam: usize,
    ) -> Result<Vec<Vector2<f64>>> {
        let d = cell.observe_cues(cam, self.setup.cues_pf_m.len())?;
        self.vision.count_cues(d.len(), self.setup.cues_pf_m.len());
        Ok(d)
    }

    /// Observes the (one) LED in every camera, the robot reporting it at `led_bf` (m), with the
    /// gate `gate_px`: each camera's candidates (a camera that sees none is asked once more),
    /// then the choice of the LED among them ([`choose_led`]). Rejections are counted and said.
    pub(super) fn observe_led_gated(
        &mut self,
        cell: &mut dyn Cell,
        led_bf: &Vector3<f64>,
        gate_px: f64,
    ) -> Result<Vec<Option<Vector2<f64>>>> {
        let mut candidates = Vec::with_capacity(self.models.len());
        for cam in 0..self.models.len() {
            // Only the gate around the LED's predicted image is looked at.
            let window = self.led_window(cam, led_bf, gate_px);
            let mut c = self.still_leds(cell, cam, window.as_ref())?;
            self.vision.led_bursts += 1;
            if c.is_empty() {
                c = self.still_leds(cell, cam, window.as_ref())?;
                self.vision.led_bursts += 1;
            }
            candidates.push(c);
        }
        let surface = self.cue_surface();
        let choice = choose_led(&self.models, &candidates, led_bf, gate_px, Some(&surface));
        self.vision.led_missed += choice.uv_px.iter().filter(|u| u.is_none()).count();
        self.vision.led_candidates_rejected += choice.rejected;
        // A mirror image beside an LED every camera saw is routine: counted, not said.
        if choice.rejected > 0 && choice.uv_px.iter().any(Option::is_none) {
            let counts: Vec<String> = candidates.iter().map(|c| c.len().to_string()).collect();
            let note = format!(
                "LED at ({:.3}, {:.3}, {:.3}) m: {} candidate(s) refused (per camera {}), \
                 not seen by every camera",
                led_bf.x,
                led_bf.y,
                led_bf.z,
                choice.rejected,
                counts.join("/")
            );
            self.say(&note);
        }
        Ok(choice.uv_px)
    }

    /// Where the controller reports each of the tool's LEDs now (BF, m), in the setup's
    /// order: one read of the joints, each LED by the controller's kinematics (as
    /// [`Cell::reported_pose`] does for one frame).
    pub(super) fn reported_leds(&self, cell: &mut dyn Cell) -> Result<Vec<Vector3<f64>>> {
        let q = cell.joints()?;
        self.setup
            .leds
            .iter()
            .map(|l| Ok(cell.arm().forward(&q, &l.frame)?.translation.vector))
            .collect()
    }

    /// Observes every LED of the tool, the robot reporting them at `leds_bf` (m,
    /// [`Engine::reported_leds`]): one sample per LED (the reported position, each camera's
    /// image of it), in the setup's order, taken by `stage`. See
    /// [`Engine::observe_leds_gated`].
    pub(super) fn observe_tool(
        &mut self,
        cell: &mut dyn Cell,
        leds_bf: &[Vector3<f64>],
        stage: &SampleStage,
    ) -> Result<Vec<Sample>> {
        let seen = self.observe_leds_gated(cell, leds_bf, self.led_gate_px)?;
        Ok(leds_bf
            .iter()
            .zip(seen)
            .enumerate()
            .map(|(k, (p, uvs))| Sample::of_led(k, *p, uvs, stage.clone()))
            .collect())
    }

    /// Observes the first `leds_bf.len()` of the tool's LEDs, the robot reporting them at
    /// `leds_bf` (m), with the gate `gate_px`: each camera's image of each (None where not
    /// seen). One LED without a code: [`Engine::observe_led_gated`]. Several: one burst per
    /// camera, read in the window that holds every LED's gate, its lights told apart by their
    /// blink codes ([`Cell::observe_coded_leds_in`]; a camera that sees none is asked once
    /// more), then the choice of each LED among its own candidates ([`choose_led`]).
    pub(super) fn observe_leds_gated(
        &mut self,
        cell: &mut dyn Cell,
        leds_bf: &[Vector3<f64>],
        gate_px: f64,
    ) -> Result<Vec<Vec<Option<Vector2<f64>>>>> {
        let codes = self.setup.led_codes();
        if codes.is_empty() {
            return Ok(vec![self.observe_led_gated(cell, &leds_bf[0], gate_px)?]);
        }
        let n = leds_bf.len().min(codes.len());
        let mut per_led: Vec<Vec<Vec<Vector2<f64>>>> = vec![Vec::new(); n];
        for cam in 0..self.models.len() {
            let window = leds_bf[..n]
                .iter()
                .map(|p| self.led_window(cam, p, gate_px))
                .try_fold(None::<PixelWindow>, |acc, w| {
                    w.map(|w| Some(acc.map_or(w, |a| a.union(&w))))
                })
                .flatten();
            let mut c = self.still_coded_leds(cell, cam, window.as_ref(), &codes)?;
            self.vision.led_bursts += 1;
            if c.iter().all(Vec::is_empty) {
                c = self.still_coded_leds(cell, cam, window.as_ref(), &codes)?;
                self.vision.led_bursts += 1;
            }
            for (k, ck) in c.into_iter().take(n).enumerate() {
                per_led[k].push(ck);
            }
        }
        let surface = self.cue_surface();
        let mut out = Vec::with_capacity(n);
        for (candidates, led_bf) in per_led.iter().zip(leds_bf) {
            let choice = choose_led(&self.models, candidates, led_bf, gate_px, Some(&surface));
            self.vision.led_missed += choice.uv_px.iter().filter(|u| u.is_none()).count();
            self.vision.led_candidates_rejected += choice.rejected;
            out.push(choice.uv_px);
        }
        Ok(out)
    }

    /// As [`Engine::still_leds`], each LED's candidates told apart by `codes`.
    fn still_coded_leds(
        &mut self,
        cell: &mut dyn Cell,
        cam: usize,
        window: Option<&PixelWindow>,
        codes: &[crate::vision::BlinkCode],
    ) -> Result<Vec<Vec<Vector2<f64>>>> {
        let mut tries = 0;
        loop {
            match cell.observe_coded_leds_in(cam, window, codes) {
                Err(Error::ViewChanged { .. }) if tries < VIEW_CHANGE_RETRIES => {
                    tries += 1;
                    self.vision.led_bursts_view_changed += 1;
                }
                other => return other,
            }
        }
    }

    /// The window of camera `cam`'s image (px) that holds every candidate `choose_led` can
    /// keep for an LED the robot reports at `led_bf` (m): the gate `gate_px` around its
    /// predicted image, plus [`LED_WINDOW_MARGIN_PX`]. None (the whole frame) when the
    /// current model does not project it.
    fn led_window(&self, cam: usize, led_bf: &Vector3<f64>, gate_px: f64) -> Option<PixelWindow> {
        let c = &self.setup.cameras[cam];
        let uv = self.models[cam].project(led_bf)?;
        PixelWindow::around(&uv, gate_px + LED_WINDOW_MARGIN_PX, c.width, c.height)
    }

    /// Camera `cam`'s LED candidates from a burst of one still view, read in `window` (None:
    /// the whole frame): a burst whose view changed between frames ([`Error::ViewChanged`]:
    /// someone walking past) is captured again, up to [`VIEW_CHANGE_RETRIES`] times, each
    /// counted; then the error stands.
    fn still_leds(
        &mut self,
        cell: &mut dyn Cell,
        cam: usize,
        window: Option<&PixelWindow>,
    ) -> Result<Vec<Vector2<f64>>> {
        let mut tries = 0;
        loop {
            let seen = match window {
                Some(w) => cell.observe_leds_in(cam, w),
                None => cell.observe_leds(cam),
            };
            match seen {
                Err(Error::ViewChanged { .. }) if tries < VIEW_CHANGE_RETRIES => {
                    tries += 1;
                    self.vision.led_bursts_view_changed += 1;
                }
                other => return other,
            }
        }
    }
}

/// How many times a burst whose view changed is captured again before the run stops: someone
/// walking past a camera is out of its view within a second or two (a burst is 0.67 s).
pub const VIEW_CHANGE_RETRIES: usize = 4;
