//! The `Cell` trait: the one boundary between the teach/repeat engine and a world (the twin,
//! or a real controller with cameras). The engine sees nothing else, so no result can be
//! flattered by ground truth leaking in.

use image::RgbImage;
use nalgebra::{Isometry3, Vector2, Vector3};

use super::pixel_window::PixelWindow;
use super::samples::SampleStage;
use crate::camera::Pinhole;
use crate::error::Result;
use crate::robot::{Joints, OpwArm};
use crate::vision::{
    detect_coded_leds, detect_fiducials, detect_leds, BlinkCode, FiducialOptions, LedOptions,
};

/// One move of a buffered path (BF poses of the path's frame).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum PathMove {
    /// A straight move (MoveL) to `to`.
    Linear {
        /// The end pose.
        to: Isometry3<f64>,
    },
    /// A circular move (MoveC) through `via`'s position to `to`.
    Circular {
        /// A point on the arc (its orientation is not used).
        via: Isometry3<f64>,
        /// The end pose.
        to: Isometry3<f64>,
    },
}

impl PathMove {
    /// The pose the move ends at.
    pub fn end(&self) -> &Isometry3<f64> {
        match self {
            PathMove::Linear { to } | PathMove::Circular { to, .. } => to,
        }
    }
}

/// Detections in two frames of one burst closer than this (px) are the same cue.
const CUE_MATCH_PX: f64 = 2.0;

/// A detection farther than this (px) from its track's median, and than
/// [`TRACK_OUTLIER_SPREADS`] times the track's robust spread, is left out of the track's mean:
/// a cue partly covered in one frame (someone's edge passing over it) moves that frame's
/// ellipse by a pixel or two. Sensor noise moves a cue about 0.13 px per coordinate per frame
/// on the default scene (0.067 px for the mean of four frames), which puts the limit near 0.9 px
/// (four spreads): noise alone is left alone.
pub const TRACK_OUTLIER_FLOOR_PX: f64 = 0.5;

/// See [`TRACK_OUTLIER_FLOOR_PX`]: the spread is 1.4826 times the median distance from the
/// median (the MAD's scale for normal noise).
pub const TRACK_OUTLIER_SPREADS: f64 = 4.0;

/// Groups the detections of several frames into tracks (each detection joins the nearest
/// track within `match_px`, else starts one) and returns each track's mean position, tracks
/// seen in at least half the frames only, most often seen first (ties: the order they
/// started). A track of three or more detections leaves out those far from its median
/// ([`TRACK_OUTLIER_FLOOR_PX`]) before the mean, and counts only the ones kept.
pub fn mean_of_tracks(per_frame: &[Vec<Vector2<f64>>], match_px: f64) -> Vec<Vector2<f64>> {
    // Each track: its running sum (for the nearest-track test) and its detections.
    let mut tracks: Vec<(Vector2<f64>, Vec<Vector2<f64>>)> = Vec::new();
    for frame in per_frame {
        for uv in frame {
            let nearest = tracks
                .iter_mut()
                .map(|t| ((t.0 / t.1.len() as f64 - uv).norm(), t))
                .filter(|(d, _)| *d < match_px)
                .min_by(|a, b| a.0.total_cmp(&b.0));
            match nearest {
                Some((_, t)) => {
                    t.0 += uv;
                    t.1.push(*uv);
                }
                None => tracks.push((*uv, vec![*uv])),
            }
        }
    }
    let needed = per_frame.len().div_ceil(2);
    let mut kept: Vec<Vec<Vector2<f64>>> =
        tracks.into_iter().map(|t| without_outliers(t.1)).collect();
    kept.sort_by_key(|t| std::cmp::Reverse(t.len()));
    kept.into_iter()
        .filter(|t| t.len() >= needed)
        .map(|t| t.iter().sum::<Vector2<f64>>() / t.len() as f64)
        .collect()
}

/// A track's detections without those far from its coordinate-wise median (see
/// [`TRACK_OUTLIER_FLOOR_PX`]); fewer than three are kept as they are.
fn without_outliers(track: Vec<Vector2<f64>>) -> Vec<Vector2<f64>> {
    if track.len() < 3 {
        return track;
    }
    let median = |mut x: Vec<f64>| {
        x.sort_by(f64::total_cmp);
        let n = x.len();
        if n % 2 == 1 {
            x[n / 2]
        } else {
            0.5 * (x[n / 2 - 1] + x[n / 2])
        }
    };
    let m = Vector2::new(
        median(track.iter().map(|p| p.x).collect()),
        median(track.iter().map(|p| p.y).collect()),
    );
    let spread = 1.4826 * median(track.iter().map(|p| (p - m).norm()).collect());
    let limit = TRACK_OUTLIER_FLOOR_PX.max(TRACK_OUTLIER_SPREADS * spread);
    track
        .into_iter()
        .filter(|p| (p - m).norm() <= limit)
        .collect()
}

/// Every blinking light in a burst (px), most confident first: the tool's LED, and whatever
/// else blinks with it — its mirror images on glossy metal. The engine picks the LED
/// (`Engine`'s LED choice: the reported position, a reflection check). `bayer`: the frames are
/// a one-chip colour camera's, demosaiced from RGGB ([`LedOptions::bayer`]).
pub fn leds_in_burst(frames: &[RgbImage], bayer: bool) -> Result<Vec<Vector2<f64>>> {
    let refs: Vec<&RgbImage> = frames.iter().collect();
    let options = LedOptions {
        bayer,
        ..LedOptions::default()
    };
    Ok(detect_leds(&refs, &options)?.iter().map(|d| d.uv).collect())
}

/// Every blinking light in a burst (px), most confident first, sorted by the one of the tool's
/// LEDs' `codes` it blinks with: one list per code, in the codes' order. A light whose code is
/// unknown (none fits, or two fit alike) is nobody's candidate. A mirror image blinks with its
/// LED and is among that LED's candidates. `bayer` as in [`leds_in_burst`].
pub fn coded_leds_in_burst(
    frames: &[RgbImage],
    bayer: bool,
    codes: &[BlinkCode],
) -> Result<Vec<Vec<Vector2<f64>>>> {
    let refs: Vec<&RgbImage> = frames.iter().collect();
    let options = LedOptions {
        bayer,
        ..LedOptions::default()
    };
    let mut out = vec![Vec::new(); codes.len()];
    for (d, code) in detect_coded_leds(&refs, &options, codes)? {
        if let Some(k) = code {
            out[k].push(d.uv);
        }
    }
    Ok(out)
}

/// A frame's detection of a cue less confident than this share of the same cue's most confident
/// detection in the burst is left out of its mean: the cue looked worse in that frame than in
/// another — an edge passing over part of it (a passer-by) bites its outline, costing dip
/// directions and rim points, and moves the fitted ellipse by tenths of a pixel, too little for
/// [`TRACK_OUTLIER_FLOOR_PX`] to catch. A cue covered alike in every frame (glue on it) keeps
/// them all. Measured on the default scene: a cue half hidden by a passer-by's edge in one frame
/// 0.36 (0.87 px off), in the others 0.85.
pub const CUE_CONFIDENCE_SHARE: f64 = 0.5;

/// The cues in a burst (px): the fiducial detector on every third frame (the cues are
/// still; the LED's blink does not matter), each cue the mean of its detections, which
/// averages sensor noise and vibration; detections much less confident than the same cue's
/// best are left out ([`CUE_CONFIDENCE_SHARE`]). The detector keeps the `max_cues` most
/// confident round blobs of each frame (the fixture's cue count). Most often detected first.
pub fn cues_in_burst(frames: &[RgbImage], max_cues: usize) -> Vec<Vector2<f64>> {
    let options = FiducialOptions {
        max_cues,
        ..FiducialOptions::default()
    };
    let per_frame: Vec<Vec<(Vector2<f64>, f64)>> = frames
        .iter()
        .step_by(3)
        .map(|f| {
            detect_fiducials(f, &options)
                .iter()
                .map(|d| (d.uv, d.confidence))
                .collect()
        })
        .collect();
    mean_of_tracks(
        &confident_detections(&per_frame, CUE_MATCH_PX),
        CUE_MATCH_PX,
    )
}

/// Each frame's detections (px, with their confidence) without those less confident than
/// [`CUE_CONFIDENCE_SHARE`] of the most confident detection within `match_px` in any frame of
/// the burst.
pub fn confident_detections(
    per_frame: &[Vec<(Vector2<f64>, f64)>],
    match_px: f64,
) -> Vec<Vec<Vector2<f64>>> {
    let best_near = |uv: &Vector2<f64>| {
        per_frame
            .iter()
            .flatten()
            .filter(|(p, _)| (p - uv).norm() < match_px)
            .map(|(_, c)| *c)
            .fold(0.0, f64::max)
    };
    per_frame
        .iter()
        .map(|f| {
            f.iter()
                .filter(|(uv, c)| *c >= CUE_CONFIDENCE_SHARE * best_near(uv))
                .map(|(uv, _)| *uv)
                .collect()
        })
        .collect()
}

/// What the user measured about one camera: its name, image size and NOMINAL pinhole (pose in
/// BF, intrinsics in px) — the engine's starting point, off by centimetres and degrees.
#[derive(Debug, Clone, PartialEq)]
pub struct CameraSetup {
    /// The camera's name (used in file names and reports).
    pub name: String,
    /// Image width (px).
    pub width: u32,
    /// Image height (px).
    pub height: u32,
    /// The nominal pinhole model (BF, metres; px).
    pub nominal: Pinhole,
}

/// What the engine knows of the cell before it looks: the cameras' nominal models, the
/// fixture's cue geometry as designed, and the names of the tool's frames in the controller's
/// kinematic model.
#[derive(Debug, Clone, PartialEq)]
pub struct CellSetup {
    /// The cameras, in the order `Cell` methods index them.
    pub cameras: Vec<CameraSetup>,
    /// The cue centres in PF as designed (m): three to six, on the plane y = 0 of PF.
    pub cues_pf_m: Vec<Vector3<f64>>,
    /// The cues' radius (m).
    pub cue_radius_m: f64,
    /// The cue plane's normal in PF (unit; the side the cameras see).
    pub cue_normal_pf: Vector3<f64>,
    /// The tool's LEDs (one or more): the frames of the controller's model at their centres
    /// (nominal offsets from the flange) and their blink codes. The first is the one the
    /// preplan aims and the repeat checks.
    pub leds: Vec<ToolLed>,
    /// The frame of the controller's model at the tool tip (the TCP that reaches targets).
    pub tip_frame: String,
    /// The height in BF of the surface the fixture stands on (m): no tool point goes below it.
    pub floor_z_bf_m: f64,
    /// Where the fixture was meant to be put (PF → BF), good to a few centimetres and degrees.
    pub nominal_bf_from_pf: Isometry3<f64>,
    /// A pose of the arm from which it hides nothing of the fixture from any camera (rad):
    /// the engine goes there before it looks at the cues.
    pub clear_joints: Joints,
    /// The part's bounding box in PF, (min, max) corners (m), from its CAD: the preplan keeps
    /// the tool out of it. None: no part to avoid.
    pub part_bounds_pf_m: Option<[[f64; 3]; 2]>,
    /// The part's triangles in PF (m), from its CAD: what the tool must not touch on the
    /// approach and the path. Empty: no part.
    pub part_triangles_pf_m: Vec<[[f64; 3]; 3]>,
    /// The cell's fixed boxes the arm keeps clear of: the table, the fixture plate, the
    /// design's obstacles.
    pub boxes: Vec<SetupBox>,
}

impl CellSetup {
    /// The first LED's frame (the one the preplan aims and the repeat checks).
    pub fn led_frame(&self) -> &str {
        &self.leds[0].frame
    }

    /// The tool's LEDs' blink codes, one per LED in their order; empty for a one-LED tool
    /// (then any blinking light may be it) and when an LED has none (the design refuses a
    /// second LED without one), so that a code's index is always its LED's.
    pub fn led_codes(&self) -> Vec<BlinkCode> {
        if self.leds.len() < 2 {
            return Vec::new();
        }
        self.leds
            .iter()
            .map(|l| l.blink)
            .collect::<Option<Vec<_>>>()
            .unwrap_or_default()
    }
}

/// One of the tool's LEDs as designed (`[[robot.leds]]`).
#[derive(Debug, Clone, PartialEq, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ToolLed {
    /// Its frame in the URDF (the LED's emitting centre, nominal, fixed to the flange).
    pub frame: String,
    /// How it blinks (period in camera frames, duty); needed when the tool has more than
    /// one LED, to tell them apart. None: any blink.
    #[serde(default)]
    pub blink: Option<BlinkCode>,
}

/// A box of the cell's nominal collision model.
#[derive(Debug, Clone, PartialEq)]
pub struct SetupBox {
    /// Its name, for errors ("table", "fixture plate", "camera post").
    pub name: String,
    /// Its half-extents along its own axes (m).
    pub half_size_m: Vector3<f64>,
    /// Its centre's pose: in PF when `on_fixture`, else in BF (m).
    pub pose: Isometry3<f64>,
    /// Whether it rides on the fixture (placed by the fixture's estimate).
    pub on_fixture: bool,
}

/// A world the engine can drive. Poses are in BF (m), joints in rad, speeds in m/s or a
/// fraction of the joints' speed limits; image positions in px (CS_i).
pub trait Cell {
    /// What the engine may know before it looks (nominal values only).
    fn setup(&self) -> &CellSetup;

    /// The controller's (NOMINAL) kinematic model, for planning, IK and limits.
    fn arm(&self) -> &OpwArm;

    /// The joints the controller reports (rad).
    fn joints(&mut self) -> Result<Joints>;

    /// The pose of `frame` the controller reports (its nominal kinematics, BF).
    fn reported_pose(&mut self, frame: &str) -> Result<Isometry3<f64>> {
        let q = self.joints()?;
        self.arm().forward(&q, frame)
    }

    /// A joint move to `q` (rad) at `speed_fraction` (0, 1] of the joints' speed limits;
    /// returns when the robot has arrived.
    fn move_joints(&mut self, q: &Joints, speed_fraction: f64) -> Result<()>;

    /// A linear move of `frame` to `goal` (BF) at `speed_m_s`; returns on arrival.
    fn move_linear(&mut self, goal: &Isometry3<f64>, frame: &str, speed_m_s: f64) -> Result<()>;

    /// Loads a whole path of `frame` moves (BF) and runs it as one buffered program, linear
    /// and circular moves at `speed_m_s`.
    fn run_path(&mut self, moves: &[PathMove], frame: &str, speed_m_s: f64) -> Result<()>;

    /// Captures a burst of frames from camera `cam`.
    fn capture_burst(&mut self, cam: usize) -> Result<Vec<RgbImage>>;

    /// Every LED candidate camera `cam` sees (px, CS_i): the tool's LED and anything that
    /// blinks with it (its mirror images); empty when nothing blinks. The engine picks the
    /// LED among them. Default: [`leds_in_burst`] on a captured burst (full-colour frames).
    fn observe_leds(&mut self, cam: usize) -> Result<Vec<Vector2<f64>>> {
        leds_in_burst(&self.capture_burst(cam)?, false)
    }

    /// As [`Cell::observe_leds`], for an engine that will look only within `window` (px, CS_i
    /// of the full image; [`PixelWindow::around`] the LED's predicted image and its gate). A
    /// camera that can read out an area of interest exposes only the window, and so sees only
    /// what is in it; one that reads whole frames may report candidates anywhere (the engine
    /// gates them). Positions are in the full image's CS_i either way. Default: the whole
    /// frame's candidates ([`Cell::observe_leds`]).
    fn observe_leds_in(&mut self, cam: usize, _window: &PixelWindow) -> Result<Vec<Vector2<f64>>> {
        self.observe_leds(cam)
    }

    /// Every candidate of each of the tool's LEDs camera `cam` sees (px, CS_i), told apart by
    /// their blink `codes` (one list per code, in their order; see [`coded_leds_in_burst`]),
    /// read in `window` as in [`Cell::observe_leds_in`] (None: the whole frame). Default:
    /// [`coded_leds_in_burst`] on a whole captured burst (full-colour frames).
    fn observe_coded_leds_in(
        &mut self,
        cam: usize,
        _window: Option<&PixelWindow>,
        codes: &[BlinkCode],
    ) -> Result<Vec<Vec<Vector2<f64>>>> {
        coded_leds_in_burst(&self.capture_burst(cam)?, false, codes)
    }

    /// The cues' image positions in camera `cam` (px), any order, the ones not seen left out:
    /// at most `max_cues`, the fixture's cue count (a detector keeps its most confident).
    /// Default: [`cues_in_burst`] on a captured burst.
    fn observe_cues(&mut self, cam: usize, max_cues: usize) -> Result<Vec<Vector2<f64>>> {
        Ok(cues_in_burst(&self.capture_burst(cam)?, max_cues))
    }

    /// Stops the robot (end of a job, or on an error).
    fn stop(&mut self) -> Result<()>;

    /// The engine starts `stage` (the preplan's sweep, a target's teach, the LED check before
    /// a re-teach): a cell may log it or key what it records by it. Default: nothing.
    fn stage_started(&mut self, _stage: &SampleStage) {}
}

#[cfg(test)]
mod tests {
    use super::*;

    fn v(x: f64, y: f64) -> Vector2<f64> {
        Vector2::new(x, y)
    }

    #[test]
    fn a_frame_moved_by_a_partly_covered_cue_is_left_out_of_the_mean() {
        // Four frames of one cue, the third 2 px off (its edge covered); a second cue clean.
        let frames = vec![
            vec![v(100.0, 50.0), v(300.0, 80.1)],
            vec![v(100.1, 50.1), v(300.1, 80.0)],
            vec![v(101.8, 50.9), v(299.9, 80.0)],
            vec![v(99.9, 49.9), v(300.0, 79.9)],
        ];
        let means = mean_of_tracks(&frames, 2.5);
        assert_eq!(means.len(), 2);
        let first = means.iter().find(|m| m.x < 200.0).unwrap();
        assert!((first - v(100.0, 50.0)).norm() < 1e-9, "{first:?}");
        let second = means.iter().find(|m| m.x > 200.0).unwrap();
        assert!((second - v(300.0, 80.0)).norm() < 1e-9, "{second:?}");
        // Two detections cannot tell which is off: both kept.
        let two = mean_of_tracks(&[vec![v(10.0, 10.0)], vec![v(11.0, 10.0)]], 2.0);
        assert!((two[0] - v(10.5, 10.0)).norm() < 1e-9);
        // A track that spreads widely (a vibrating camera) keeps every frame.
        let wide: Vec<Vec<Vector2<f64>>> = [0.0, 0.8, -0.7, 0.9, -0.8]
            .iter()
            .map(|&d| vec![v(50.0 + d, 60.0)])
            .collect();
        let m = mean_of_tracks(&wide, 2.0);
        assert!((m[0].x - 50.04).abs() < 1e-9, "{m:?}");
    }

    #[test]
    fn a_frame_where_a_cue_looked_much_worse_is_left_out() {
        // The passer-by case measured on the default scene: one frame's cue at confidence
        // 0.36, 0.87 px off, the others at 0.85; a second cue glued over, alike in every frame
        // (0.21, 0.20, 0.22, 0.19): all of it kept.
        let frames = vec![
            vec![(v(100.8, 50.3), 0.36), (v(300.0, 80.0), 0.21)],
            vec![(v(100.0, 50.0), 0.85), (v(300.1, 80.0), 0.20)],
            vec![(v(100.1, 50.0), 0.86), (v(300.0, 80.1), 0.22)],
            vec![(v(99.9, 50.0), 0.85), (v(299.9, 80.0), 0.19)],
        ];
        let kept = confident_detections(&frames, CUE_MATCH_PX);
        assert_eq!(kept[0], vec![v(300.0, 80.0)]);
        assert!(kept[1..].iter().all(|f| f.len() == 2));
        let means = mean_of_tracks(&kept, CUE_MATCH_PX);
        let first = means.iter().find(|m| m.x < 200.0).unwrap();
        assert!((first - v(100.0, 50.0)).norm() < 1e-9, "{first:?}");
    }
}
