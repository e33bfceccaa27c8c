//! The engine's parameters (the scene's or cell file's `[teach]` table), with the defaults
//! documented on each field and checked by `validate`, which names the key at fault.

use serde::{Deserialize, Serialize};

use super::local_model::TOOL_ROTATION_RIDGE_M2;
use crate::error::{Error, Result};

/// The ridge of [`LocalModel::LocalAffine`] (m): the gradient costs as much as a misfit at
/// samples of the neighbourhood's whole weight this far from the target. Of 0.005, 0.02 and
/// 0.06 m the widest was best (40 analytic trials; docs/findings.md, "A local affine
/// correction"): the gradient is extrapolated from the LED to the tip, 11 cm away on the
/// default tool, where a weakly held one multiplies the stereo noise.
pub const AFFINE_RIDGE_M: f64 = 0.06;

/// How the teach stage makes the camera models precise near the target (paper section III-D).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum LocalModel {
    /// Keep every camera's CAHVOR model as the preplan fitted it (equal weights, one arm
    /// configuration, one tool orientation: consistent data) and refit, at every step, the
    /// local part of the model: one translation of the whole stereo rig, from the samples
    /// weighted by `W_k = exp(−(d/r)²)` around the target (d the sample's distance to the
    /// LED's place at the target, r = `near_radius_m`). The rigid local part moves the LED
    /// and the cues alike, so the robot's error near the target, in the target's
    /// orientation, is absorbed where it is without bending the model between the LED and
    /// the cues. The default. (Refitting the full models to the approach samples, which the
    /// arm takes in other orientations, bent them by up to 1.5 mm between LED and cues in the
    /// twin; see README.)
    RigidShift,
    /// The rigid shift made local-linear: from the same weighted samples, the shift and its
    /// gradient across the neighbourhood (reported minus triangulated LED ≈ `s + G (x − f)`,
    /// `f` the LED's place at the target), the gradient held toward zero by a ridge worth
    /// the samples' weight at [`AFFINE_RIDGE_M`] from `f`; the goal is corrected by the fit at
    /// the goal's tip. The approach samples all lie on one side of the target (from the
    /// standoff in), where the plain weighted mean is biased by the gradient times their mean
    /// offset; the intercept is not. The models stay as the preplan fitted them. Measured no
    /// better than the rigid shift (40 analytic trials: p95 2.15 against 2.25 mm on the
    /// paper's cell, 0.61 against 0.59 mm on three cameras), so not the default.
    LocalAffine,
    /// The paper's literal form: refit every CAHVOR model with weights
    /// `W_k = 1 + near_weight·exp(−(d/r)²)`. Not for a real cell: in the twin (analytic, 100
    /// placements) 76 of 100 trials stopped on the paper's cell and 35 on three cameras, most
    /// with the tool run into the part, because the refit models move the fixture estimate, and
    /// the part the collision check keeps clear of with it (docs/findings.md, "The local model
    /// near the target").
    WeightedRefit,
    /// No refinement during the approach: the preplan's models and the detected fixture as
    /// they are (the approach still steps and samples). An ablation, to measure what the
    /// refinement brings.
    None,
}

/// Parameters of preplan, detection, teach and repeat. Every key may be left out of the file;
/// `Default` gives the values documented here.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TeachConfig {
    /// Algorithm 1's α: each step moves this fraction of the remaining distance (0, 1].
    /// Default 0.5.
    pub alpha: f64,
    /// Algorithm 1's ε: the target is reached when the reported tip is within this of the
    /// current target estimate (m). When the next α-step would leave less than ε, the step
    /// goes the whole way. Default 0.0001 (0.1 mm).
    pub epsilon_m: f64,
    /// Most approach steps per target before it is given up with a named error. Default 25.
    pub max_steps: usize,
    /// The approach starts this far back from the target along the tool axis (m). Default 0.04.
    pub approach_standoff_m: f64,
    /// Extra weight `W_k` of a sample at the target: `W_k = 1 + near_weight·exp(−(d/r)²)`,
    /// `d` the sample's distance to the current target estimate, `r = near_radius_m`.
    /// Default 20.
    pub near_weight: f64,
    /// The radius of the weighting above, and of the local shift's average (m). Default 0.06.
    /// (Over 40 analytic study trials the p95 tip error was 1.15 mm at 0.02, 1.08 at 0.04,
    /// 1.07 at 0.08, 1.11 at 0.12: a wider neighbourhood averages more samples' stereo noise
    /// until the models' error varies across it.)
    pub near_radius_m: f64,
    /// Repeat re-teaches when a cue moved by more than this in any camera (px). Default 1.0.
    pub reteach_threshold_px: f64,
    /// A camera whose model reprojects the LED worse than this (px) at the check before a
    /// re-teach has moved: the preplan is redone. Default 3.0.
    pub camera_moved_px: f64,
    /// Preplan grid: number of LED positions along BF x, y, z. Default [5, 4, 3].
    pub preplan_grid: [usize; 3],
    /// Preplan volume: the box's size along BF x, y, z (m), centred over the cues as first
    /// seen. Default [0.40, 0.34, 0.20].
    pub preplan_size_m: [f64; 3],
    /// Preplan volume: the box's bottom is this far above the cue plane (m). Default 0.03.
    pub preplan_clearance_m: f64,
    /// The preplan's tool tilt from pointing straight down (deg), toward lifting the tip to the
    /// LED's height: lets the LED sample low over the plate (see `cue_visit_height_m`).
    /// Default 0. (At 45°, with low visits, an analytic twin without occlusion improved its
    /// worst seed from 1.74 to 1.34 mm p95; but the tool then hides the LED from a camera at a
    /// third of the poses, and in the rendered twin p95 rose to 1.2–4.9 mm.)
    pub preplan_tilt_deg: f64,
    /// Height of the preplan's low LED visits above each cue (m; 0: no visits). They need a
    /// `preplan_tilt_deg` that lifts the tip to the LED's height. Default 0.
    pub cue_visit_height_m: f64,
    /// Planned LED positions keep this far inside every image's border (px). Default 25.
    pub image_margin_px: f64,
    /// Joint moves run at this fraction of the speed limits. Default 0.5.
    pub joint_speed_fraction: f64,
    /// Approach (teach) moves run at this speed (m/s). Default 0.05.
    pub approach_speed_m_s: f64,
    /// Repeat runs the taught path at this process speed (m/s). Default 0.1.
    pub process_speed_m_s: f64,
    /// Two distances between cues closer than this cannot label the cues (m): a fixture design
    /// must keep every relabelling of its cues this far from the design (for three cues, the
    /// triangle's sides differ pairwise by this much). Default 0.005.
    pub min_side_difference_m: f64,
    /// Stereo matches of the cues whose reprojection is worse than this are rejected (px).
    /// Default 3.0.
    pub max_cue_residual_px: f64,
    /// Missed LED observations tolerated per target before it is skipped. Default 3.
    pub max_led_misses: usize,
    /// How the models are made precise near the target. Default `rigid_shift`.
    pub local_model: LocalModel,
    /// A tool with several LEDs: the ridge on the tool's small rotation when the tip's shift
    /// is taken from every LED's (m², `rigid_shift_at`): the local shifts' noise squared over
    /// the arm's orientation error squared. Default [`TOOL_ROTATION_RIDGE_M2`] (the paper's
    /// pair, LEDs placed to 0.5 mm). Smaller lets the LEDs' difference measure the rotation;
    /// that pays only where the cameras see depth well and the LEDs' placement relative to
    /// each other is known far better than the rotation times their spacing (0.2 mm for 79
    /// mm): docs/findings.md, "Two LEDs along the nozzle".
    pub tool_rotation_ridge_m2: f64,
    /// The prior weight of a zero local shift (in sample weights `exp(−(d/r)²)`): each LED's
    /// local shift is `Σ w (reported − seen) / (Σ w + local_shift_prior_weight)`, so that a
    /// neighbourhood of few samples is held toward the preplan's models instead of trusted
    /// whole. Default 5, the best of 0–16 on 200 analytic placements of two seeds: the
    /// first target's spread 1.72 → 1.42 mm (docs/findings.md, "The local shift held toward
    /// zero where few samples are").
    pub local_shift_prior_weight: f64,
    /// Fit the camera models with their image axes held orthogonal (no skew; see `camera fit
    /// --no-skew`), so that the models the engine writes are read exactly by mrcal, OpenCV and
    /// ROS. Default false: the paper's full 18-parameter model, whose free skew takes in part
    /// of the arm's kinematic error (200 analytic placements: p95 1.44 mm free, 1.81 mm
    /// skew-free; docs/findings.md, "Skew-free camera models").
    pub camera_no_skew: bool,
    /// Cue observations (bursts per camera) averaged at each detection. Default 48: on the
    /// default cell's pair the cues' detection noise is the largest single source left (200
    /// analytic placements with the two-LED tool: p95 0.77 mm with 12, 0.70 with 24, 0.64
    /// with 48, 0.63 with no cue noise at all), for 25 s more of the cell's time a rehearsal
    /// (docs/findings.md, "What remains on the pair, by source"). (With the paper's tool and
    /// the LED's noise overstated, 40 trials: 1.28 mm with 3, 1.15 with 12, 1.13 with 24,
    /// 1.25 with 36.)
    pub cue_observations: usize,
    /// The fixture rests on a level table: its pose is a turn about BF's z and a shift (see
    /// `estimate_fixture`). Default true.
    pub level_fixture: bool,
    /// LED observations added at the reached pose before the target is accepted (their mean
    /// beats the noise of one stereo sample, ~1 mm in depth at this baseline). Default 4.
    pub dwell_observations: usize,
    /// LED observations (bursts) at each preplan pose; each LED's sample there is their mean
    /// image position, so the preplan's fit sees 1/√n of one detection's noise with the same
    /// poses and weights. Default 1: 4 lowers the analytic p95 by ~9 % (200 placements, seeds
    /// 1–3) but leaves the spread and the ratio to the baseline as they were, and adds 13 % to
    /// a rendered rehearsal (docs/findings.md, "The preplan's LED noise").
    pub preplan_observations: usize,
    /// Detect the cues again before each target, so slow drift of the camera support
    /// between detection and the LED samples near the target does not bias it. Each new
    /// detection brings its own noise, which in the twin costs more than the drift saves.
    /// Default false.
    pub redetect_each_target: bool,
    /// Repeat runs arcs of the path (targets marked `arc_via` / `arc_end`) as circular moves
    /// (MoveC); false runs the same number of straight moves instead, to the arcs' end
    /// points (their via points unused). Default true.
    pub circular_moves: bool,
    /// The zone (blend radius) of the exported RAPID program's moves through the bead's
    /// points (m); where the bead starts and stops the moves are `fine`. Default 0.001.
    pub process_zone_m: f64,
}

impl Default for TeachConfig {
    fn default() -> Self {
        TeachConfig {
            alpha: 0.5,
            epsilon_m: 0.0001,
            max_steps: 25,
            approach_standoff_m: 0.04,
            near_weight: 20.0,
            near_radius_m: 0.06,
            reteach_threshold_px: 1.0,
            camera_moved_px: 3.0,
            preplan_grid: [5, 4, 3],
            preplan_size_m: [0.40, 0.34, 0.20],
            preplan_clearance_m: 0.03,
            image_margin_px: 25.0,
            cue_visit_height_m: 0.0,
            preplan_tilt_deg: 0.0,
            joint_speed_fraction: 0.5,
            approach_speed_m_s: 0.05,
            process_speed_m_s: 0.1,
            min_side_difference_m: 0.005,
            max_cue_residual_px: 3.0,
            max_led_misses: 3,
            local_model: LocalModel::RigidShift,
            tool_rotation_ridge_m2: TOOL_ROTATION_RIDGE_M2,
            local_shift_prior_weight: 5.0,
            camera_no_skew: false,
            cue_observations: 48,
            dwell_observations: 4,
            preplan_observations: 1,
            level_fixture: true,
            redetect_each_target: false,
            circular_moves: true,
            process_zone_m: 0.001,
        }
    }
}

fn bad(key: &str, message: String) -> Error {
    Error::InvalidArgument {
        name: format!("teach.{key}"),
        message,
    }
}

impl TeachConfig {
    /// Checks every value's range; the error names the key.
    pub fn validate(&self) -> Result<()> {
        let positive = [
            ("epsilon_m", self.epsilon_m),
            ("approach_standoff_m", self.approach_standoff_m),
            ("near_radius_m", self.near_radius_m),
            ("reteach_threshold_px", self.reteach_threshold_px),
            ("camera_moved_px", self.camera_moved_px),
            ("approach_speed_m_s", self.approach_speed_m_s),
            ("process_speed_m_s", self.process_speed_m_s),
            ("min_side_difference_m", self.min_side_difference_m),
            ("max_cue_residual_px", self.max_cue_residual_px),
            ("tool_rotation_ridge_m2", self.tool_rotation_ridge_m2),
        ];
        for (k, v) in positive {
            if !(v.is_finite() && v > 0.0) {
                return Err(bad(k, format!("{v} must be a positive number")));
            }
        }
        let non_negative = [
            ("near_weight", self.near_weight),
            ("local_shift_prior_weight", self.local_shift_prior_weight),
            ("preplan_clearance_m", self.preplan_clearance_m),
            ("cue_visit_height_m", self.cue_visit_height_m),
            ("image_margin_px", self.image_margin_px),
        ];
        for (k, v) in non_negative {
            if !(v.is_finite() && v >= 0.0) {
                return Err(bad(k, format!("{v} must be zero or positive")));
            }
        }
        if !(self.alpha > 0.0 && self.alpha <= 1.0) {
            return Err(bad("alpha", format!("{} is outside (0, 1]", self.alpha)));
        }
        if !(self.joint_speed_fraction > 0.0 && self.joint_speed_fraction <= 1.0) {
            return Err(bad(
                "joint_speed_fraction",
                format!("{} is outside (0, 1]", self.joint_speed_fraction),
            ));
        }
        if self.cue_observations == 0 {
            return Err(bad("cue_observations", "must be at least 1".into()));
        }
        if self.preplan_observations == 0 {
            return Err(bad("preplan_observations", "must be at least 1".into()));
        }
        if !(self.preplan_tilt_deg.is_finite() && self.preplan_tilt_deg.abs() <= 80.0) {
            return Err(bad(
                "preplan_tilt_deg",
                format!("{} is outside -80..80", self.preplan_tilt_deg),
            ));
        }
        if !(self.process_zone_m.is_finite() && (0.0..=0.2).contains(&self.process_zone_m)) {
            return Err(bad(
                "process_zone_m",
                format!("{} is outside 0..0.2", self.process_zone_m),
            ));
        }
        if self.max_steps == 0 {
            return Err(bad("max_steps", "must be at least 1".into()));
        }
        if self.preplan_grid.iter().any(|&n| n < 2) {
            return Err(bad(
                "preplan_grid",
                format!("{:?}: at least 2 positions per axis", self.preplan_grid),
            ));
        }
        if self
            .preplan_size_m
            .iter()
            .any(|v| !(v.is_finite() && *v > 0.0))
        {
            return Err(bad(
                "preplan_size_m",
                format!("{:?} must be positive", self.preplan_size_m),
            ));
        }
        Ok(())
    }
}
