//! A rehearsal's detection log (GROUND TRUTH: the twin only, never a live cell): every LED and
//! cue detection the engine was given, beside the place the analytic sensor puts it with its
//! noise set to zero — the true projection moved by the burst's vibration and drift (an LED's
//! weighted by its on-fractions over the burst), from the twin's own draws for that burst.
//! On rendered frames the difference is the detectors' own error, burst by burst: a bias that
//! a whole run's figures hide shows here, stage by stage (`teachless rehearse --detections`
//! writes it as `detections.csv`).

use nalgebra::Vector2;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::Serialize;

use crate::engine::SampleStage;
use crate::sim::{analytic_blinking_led, analytic_cues, Scene, TwinWorld};

/// A detection farther than this from the exact place (px) is not counted as its detection
/// (a mirror image, another light): the row says none was found.
pub const DETECTION_MATCH_PX: f64 = 2.0;

/// What a row is of.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Detected {
    /// The tool's LED of this index (the design's order).
    Led(usize),
    /// The fixture's cue of this index (the design's order).
    Cue(usize),
}

/// One expected detection in one burst of one camera.
#[derive(Debug, Clone, PartialEq)]
pub struct DetectionRow {
    /// The engine's stage when the burst was taken (the latest it announced:
    /// `preplan`, `teach <target>`, `check`; the fixture's detection follows the preplan).
    pub stage: String,
    /// The twin's clock at the end of the burst (s).
    pub clock_s: f64,
    /// The camera's index.
    pub camera: usize,
    /// The LED or cue.
    pub what: Detected,
    /// Where the analytic sensor without noise puts it (px, CS_i).
    pub exact_px: Vector2<f64>,
    /// The camera's detection nearest the exact place, if within [`DETECTION_MATCH_PX`] (px).
    pub detected_px: Option<Vector2<f64>>,
    /// How many candidates the camera reported for it (an LED's: its own code's).
    pub candidates: usize,
    /// How far from the exact place the nearest other candidate is (px; None without one):
    /// an LED's mirror image, another cue.
    pub other_px: Option<f64>,
}

/// The error statistics of one LED's or of the cues' detections over a log (px).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct DetectionSummary {
    /// `led 0`, `led 1`, …, or `cues`.
    pub what: String,
    /// Rows (expected detections).
    pub expected: usize,
    /// Rows with a detection within [`DETECTION_MATCH_PX`].
    pub found: usize,
    /// Mean of detected − exact (px, u and v): the detector's bias.
    pub mean_error_px: [f64; 2],
    /// RMS of detected − exact per coordinate (px, u and v).
    pub rms_error_px: [f64; 2],
    /// The largest |detected − exact| (px).
    pub max_error_px: f64,
}

/// The log: the scene without detection noise (the exact places) and the rows so far.
#[derive(Debug, Clone)]
pub struct DetectionLog {
    exact: Scene,
    rows: Vec<DetectionRow>,
}

/// The label of a stage in the log.
fn stage_label(stage: Option<&SampleStage>) -> String {
    match stage {
        None => "start".into(),
        Some(SampleStage::Preplan) => "preplan".into(),
        Some(SampleStage::Teach { target }) => format!("teach {target}"),
        Some(SampleStage::Check) => "check".into(),
    }
}

/// The candidate nearest `exact` within [`DETECTION_MATCH_PX`].
fn nearest(candidates: &[Vector2<f64>], exact: &Vector2<f64>) -> Option<Vector2<f64>> {
    candidates
        .iter()
        .copied()
        .min_by(|a, b| (a - exact).norm().total_cmp(&(b - exact).norm()))
        .filter(|c| (c - exact).norm() <= DETECTION_MATCH_PX)
}

/// How far from `exact` the candidates other than `detected` are, at the nearest (px).
fn nearest_other(
    candidates: &[Vector2<f64>],
    exact: &Vector2<f64>,
    detected: Option<Vector2<f64>>,
) -> Option<f64> {
    candidates
        .iter()
        .filter(|c| Some(**c) != detected)
        .map(|c| (c - exact).norm())
        .min_by(f64::total_cmp)
}

impl DetectionLog {
    /// An empty log of the twin of `scene`.
    pub fn new(scene: &Scene) -> Self {
        let mut exact = scene.clone();
        exact.analytic.led_sigma_px = 0.0;
        exact.analytic.cue_sigma_px = 0.0;
        exact.analytic.covered_cue_sigma_px = Some(0.0);
        exact.analytic.covered_cue_miss_rate = 0.0;
        DetectionLog {
            exact,
            rows: Vec::new(),
        }
    }

    /// The rows so far, in the order the bursts were taken.
    pub fn rows(&self) -> &[DetectionRow] {
        &self.rows
    }

    /// Logs camera `cam`'s LED candidates of its latest burst, one list per LED of the tool
    /// (design order), in `stage`. Nothing is logged where the twin has no draw for the
    /// camera's burst, or where an LED's exact place is off the image.
    pub fn leds(
        &mut self,
        twin: &TwinWorld,
        stage: Option<&SampleStage>,
        cam: usize,
        per_led: &[Vec<Vector2<f64>>],
    ) {
        let Some(draw) = twin.last_burst_draw(cam) else {
            return;
        };
        let Some(model) = twin.true_camera_models().get(cam).copied() else {
            return;
        };
        let blinks = self.exact.led_blinks();
        // The noise is zero: the stream is never read for a value, and is not the twin's.
        let mut unused = ChaCha8Rng::seed_from_u64(0);
        for (k, (led_bf, found)) in twin.truth().leds_bf().zip(per_led).enumerate() {
            let Some(blink) = blinks.get(k) else { break };
            let Some(exact) =
                analytic_blinking_led(&self.exact, cam, &model, led_bf, blink, &draw, &mut unused)
            else {
                continue;
            };
            self.push(twin, stage, cam, Detected::Led(k), exact, found);
        }
    }

    /// Logs camera `cam`'s cue detections `found` of its latest burst (any order), in
    /// `stage`: a row per cue of the fixture whose exact place is on the image.
    pub fn cues(
        &mut self,
        twin: &TwinWorld,
        stage: Option<&SampleStage>,
        cam: usize,
        found: &[Vector2<f64>],
    ) {
        let Some(draw) = twin.last_burst_draw(cam) else {
            return;
        };
        let Some(model) = twin.true_camera_models().get(cam).copied() else {
            return;
        };
        let truth = twin.truth();
        let mut unused = ChaCha8Rng::seed_from_u64(0);
        let exact = analytic_cues(
            &self.exact,
            cam,
            &model,
            &truth.bf_from_pf,
            &truth.cues_bf,
            None,
            &draw,
            &mut unused,
        );
        for (k, exact) in exact.into_iter().enumerate() {
            let Some(exact) = exact else { continue };
            self.push(twin, stage, cam, Detected::Cue(k), exact, found);
        }
    }

    /// Adds the row of `what`, at `exact` in camera `cam`, among the camera's candidates
    /// `found`.
    fn push(
        &mut self,
        twin: &TwinWorld,
        stage: Option<&SampleStage>,
        cam: usize,
        what: Detected,
        exact: Vector2<f64>,
        found: &[Vector2<f64>],
    ) {
        let detected = nearest(found, &exact);
        self.rows.push(DetectionRow {
            stage: stage_label(stage),
            clock_s: twin.clock_s(),
            camera: cam,
            what,
            exact_px: exact,
            detected_px: detected,
            candidates: found.len(),
            other_px: nearest_other(found, &exact, detected),
        });
    }

    /// The log as CSV: a header and a row per expected detection (px; the detected and error
    /// columns empty where none was found).
    pub fn csv(&self) -> String {
        let mut out = String::from(
            "stage,clock_s,camera,what,index,exact_u_px,exact_v_px,detected_u_px,detected_v_px,\
             error_u_px,error_v_px,candidates,other_px\n",
        );
        for r in &self.rows {
            let (what, index) = match r.what {
                Detected::Led(k) => ("led", k),
                Detected::Cue(k) => ("cue", k),
            };
            let found = match r.detected_px {
                Some(d) => {
                    let e = d - r.exact_px;
                    format!("{:.4},{:.4},{:.4},{:.4}", d.x, d.y, e.x, e.y)
                }
                None => ",,,".into(),
            };
            let other = r.other_px.map_or(String::new(), |d| format!("{d:.3}"));
            // A stage is a target's id at most: quoted, in case it holds a comma.
            out.push_str(&format!(
                "\"{}\",{:.3},{},{what},{index},{:.4},{:.4},{found},{},{other}\n",
                r.stage.replace('"', "\"\""),
                r.clock_s,
                r.camera,
                r.exact_px.x,
                r.exact_px.y,
                r.candidates
            ));
        }
        out
    }

    /// Each LED's and the cues' error statistics over the log (in that order; an LED or the
    /// cues with no row are left out).
    pub fn summary(&self) -> Vec<DetectionSummary> {
        let leds = self
            .rows
            .iter()
            .filter_map(|r| match r.what {
                Detected::Led(k) => Some(k + 1),
                Detected::Cue(_) => None,
            })
            .max()
            .unwrap_or(0);
        let mut out = Vec::new();
        let groups = (0..leds)
            .map(|k| (format!("led {k}"), Some(k)))
            .chain(std::iter::once(("cues".to_string(), None)));
        for (name, led) in groups {
            let rows: Vec<&DetectionRow> = self
                .rows
                .iter()
                .filter(|r| match (r.what, led) {
                    (Detected::Led(k), Some(l)) => k == l,
                    (Detected::Cue(_), None) => true,
                    _ => false,
                })
                .collect();
            if rows.is_empty() {
                continue;
            }
            let errors: Vec<Vector2<f64>> = rows
                .iter()
                .filter_map(|r| r.detected_px.map(|d| d - r.exact_px))
                .collect();
            let n = errors.len().max(1) as f64;
            let mean = errors.iter().sum::<Vector2<f64>>() / n;
            let sq = errors
                .iter()
                .fold(Vector2::zeros(), |a, e| a + e.component_mul(e))
                / n;
            out.push(DetectionSummary {
                what: name,
                expected: rows.len(),
                found: errors.len(),
                mean_error_px: [mean.x, mean.y],
                rms_error_px: [sq.x.sqrt(), sq.y.sqrt()],
                max_error_px: errors.iter().map(|e| e.norm()).fold(0.0, f64::max),
            });
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_nearest_candidate_within_the_match_distance_is_the_detection() {
        let exact = Vector2::new(100.0, 50.0);
        let c = [Vector2::new(130.0, 50.0), Vector2::new(100.5, 49.0)];
        assert_eq!(nearest(&c, &exact), Some(c[1]));
        assert_eq!(nearest(&c[..1], &exact), None);
        assert_eq!(nearest(&[], &exact), None);
        assert_eq!(nearest_other(&c, &exact, Some(c[1])), Some(30.0));
        assert_eq!(nearest_other(&c[1..], &exact, Some(c[1])), None);
    }
}
