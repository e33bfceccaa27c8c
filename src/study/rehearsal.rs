//! The rehearsal: the whole job on the twin — preplan, detection, teach, repeat; then the
//! operator moves the fixture, repeat notices and re-teaches — measured against ground truth,
//! beside the "fully calibrated" baseline the paper argues against (calibrate once in preplan,
//! map the targets through the estimated fixture pose, no local refinement).

use std::cell::RefCell;
use std::path::{Path, PathBuf};
use std::rc::Rc;
use std::sync::{Arc, Mutex};
use std::time::Instant;

use image::{Rgb, RgbImage};
use nalgebra::{Isometry3, Point3, Vector3};
use serde::Serialize;

use super::animation::Recorder;
use super::path_deviation::{deviation_on_curved, ideal_tip_path, Deviation};
use super::stats::percentile;
use crate::atomic_file::write_atomic;
use crate::engine::{
    path_moves, Engine, PreplanReport, Progress, SampleStage, Target, TaughtProgram,
};
use crate::error::{Error, Result};
use crate::export::{write_program_exports, RapidOptions};
use crate::sim::{
    twin_controller, Bystander, Scene, SensorMode, SharedTwin, SharedTwinCell, TwinCameras,
    TwinWorld,
};
use crate::vision::{draw_label, write_png};

/// What to rehearse and where to write it.
#[derive(Debug, Clone)]
pub struct RehearsalOptions {
    /// The scene file.
    pub scene: PathBuf,
    /// Seed of every random draw (None: the scene's).
    pub seed: Option<u64>,
    /// Rendered frames with the detectors, or the analytic sensor.
    pub sensor: SensorMode,
    /// Output folder (None: write nothing).
    pub out: Option<PathBuf>,
    /// How the operator moves the fixture before the second repeat: (dx, dy) in BF (m) and a
    /// turn about its origin (deg). Default (12 mm, 9 mm, 3°): 15 mm and 3°.
    pub fixture_move: (f64, f64, f64),
    /// Also write `animation.gif` (needs `out` and a graphics adapter): the arm teaching, seen
    /// by a bystander camera. Default false.
    pub animate: bool,
    /// Move the fixture after the first repeat and repeat again (the re-teach). Default true.
    pub reteach: bool,
    /// Scene values replaced for this run (see [`Scene::load_with`]). Default none.
    pub overrides: Vec<(String, f64)>,
    /// The engine's local model instead of the scene's (`[teach] local_model`). Default none.
    pub local_model: Option<crate::engine::LocalModel>,
    /// How the engine reaches the twin's arm: in-process, or over the serial protocol to a
    /// virtual controller (with these line faults). Default in-process.
    pub link: RehearsalLink,
}

/// How a rehearsal's engine reaches the twin's arm.
#[derive(Debug, Clone, PartialEq, Default)]
pub enum RehearsalLink {
    /// Calls on the twin in-process.
    #[default]
    InProcess,
    /// The hardware cell's serial client, talking to a virtual controller (in a thread of
    /// this process, over a pseudo-terminal) that moves the twin; the cameras are the twin's.
    #[cfg(unix)]
    Serial {
        /// Faults on the line.
        faults: crate::hardware::FaultSpec,
        /// The client's reply timeout (ms).
        reply_timeout_ms: u64,
        /// The client's controller timeout (s).
        controller_timeout_s: f64,
    },
}

/// What crossed the serial link of a rehearsal (`--link serial`).
#[cfg(unix)]
#[derive(Debug, Clone, Serialize)]
pub struct LinkReport {
    /// The client's side.
    pub client: crate::hardware::LinkStats,
    /// The virtual controller's side.
    pub controller: crate::hardware::ControllerStats,
    /// Moves the engine commanded (joint, linear, and paths).
    pub moves_commanded: usize,
}

impl RehearsalOptions {
    /// The default scene's rehearsal options for `scene`.
    pub fn new(scene: impl Into<PathBuf>) -> Self {
        RehearsalOptions {
            scene: scene.into(),
            seed: None,
            sensor: SensorMode::Rendered,
            out: None,
            fixture_move: (0.012, 0.009, 3.0),
            animate: false,
            reteach: true,
            overrides: Vec::new(),
            local_model: None,
            link: RehearsalLink::InProcess,
        }
    }
}

/// One target's outcome, measured against ground truth.
#[derive(Debug, Clone, Serialize)]
pub struct TargetReport {
    /// The target's id.
    pub id: String,
    /// Approach steps of the teach.
    pub steps: usize,
    /// Distance of the TRUE tip at the taught joints from the TRUE target (mm).
    pub error_mm: f64,
    /// Angle between the TRUE tool orientation there and the target's (deg).
    pub error_deg: f64,
    /// The same distance for the baseline's pose (mm).
    pub baseline_error_mm: f64,
    /// Distance of the TRUE tip from the target when repeat ran the path (mm), if it ran.
    pub repeat_error_mm: Option<f64>,
    /// The taught tip as the controller reports it (BF, mm): the program's point.
    pub taught_bf_mm: [f64; 3],
    /// The TRUE tip at the taught joints in the TRUE PF (mm): where the tool really went on
    /// the part.
    pub true_tip_pf_mm: [f64; 3],
    /// Its height above the part's surface (mm; the standoff is wanted).
    pub height_mm: f64,
    /// The TRUE tip's distance from the TRUE target after each approach step of the teach
    /// (mm; empty when the moves could not be told apart).
    #[serde(default)]
    pub step_errors_mm: Vec<f64>,
    /// Final distance between the reported tip and the engine's estimate (mm).
    pub final_distance_mm: f64,
    /// LED observations missed on the approach.
    pub led_misses: usize,
}

/// Summary figures.
#[derive(Debug, Clone, Serialize)]
pub struct Summary {
    /// Median tool-tip error of the taught targets (mm).
    pub p50_error_mm: f64,
    /// 95th percentile (mm).
    pub p95_error_mm: f64,
    /// Largest (mm).
    pub max_error_mm: f64,
    /// Largest orientation error (deg).
    pub max_error_deg: f64,
    /// The baseline's median (mm).
    pub baseline_p50_error_mm: f64,
    /// The baseline's 95th percentile (mm).
    pub baseline_p95_error_mm: f64,
    /// The baseline's largest (mm).
    pub baseline_max_error_mm: f64,
    /// `baseline_p95_error_mm / p95_error_mm`.
    pub gain_p95: f64,
    /// 95th percentile of the repeat run's tip error (mm).
    pub repeat_p95_error_mm: f64,
    /// Targets taught / given.
    pub targets_taught: usize,
    /// Targets given.
    pub targets_total: usize,
    /// Wall time of preplan, detection and teach (s).
    pub teach_wall_s: f64,
    /// The twin's clock over the same (robot moves and image capture), s.
    pub teach_cell_s: f64,
    /// Wall time of the whole rehearsal (s).
    pub total_wall_s: f64,
}

/// The re-teach after the operator moved the fixture.
#[derive(Debug, Clone, Serialize)]
pub struct ReteachReport {
    /// Whether repeat re-taught after the move.
    pub triggered: bool,
    /// The largest cue shift it saw (px).
    pub cue_shift_px: f64,
    /// Whether the first repeat (nothing moved) re-taught (it should not).
    pub triggered_without_move: bool,
    /// The cue shift the first repeat saw (px).
    pub cue_shift_without_move_px: f64,
    /// How the fixture was moved: dx, dy (mm), turn (deg).
    pub fixture_move: [f64; 3],
    /// The new program's targets against the moved fixture's truth.
    pub targets: Vec<TargetReport>,
    /// 95th percentile tool-tip error after the re-teach (mm).
    pub p95_error_mm: f64,
    /// Largest (mm).
    pub max_error_mm: f64,
}

/// The drawn path on the part's curved region, run with circular moves and with the same
/// number of straight moves (to the arcs' end points) instead.
#[derive(Debug, Clone, Serialize)]
pub struct ArcReport {
    /// Circular moves in the path.
    pub circular_moves: usize,
    /// The true tip's trace against the bead, with circular moves.
    pub arcs: Deviation,
    /// The same with straight moves.
    pub lines: Deviation,
}

/// Everything the rehearsal measured (written as `report.json`).
#[derive(Debug, Clone, Serialize)]
pub struct RehearsalReport {
    /// The scene file.
    pub scene: String,
    /// The seed.
    pub seed: u64,
    /// `rendered` or `analytic`.
    pub sensor: String,
    /// The preplan.
    pub preplan: PreplanReport,
    /// The taught targets.
    pub targets: Vec<TargetReport>,
    /// Targets skipped, with reasons.
    pub skipped: Vec<crate::engine::SkippedTarget>,
    /// Summary figures.
    pub summary: Summary,
    /// The re-teach (None when the rehearsal was asked not to move the fixture).
    pub reteach: Option<ReteachReport>,
    /// Circular against straight moves on the curved region (None: the path has no arcs).
    pub arcs: Option<ArcReport>,
    /// What the engine worked around.
    pub notes: Vec<String>,
    /// What crossed the serial link (None in-process).
    #[cfg(unix)]
    pub link: Option<LinkReport>,
}

/// Measures a program against the twin's truth: per target the true tip at the taught joints
/// vs the true target, and the baseline's pose (`baseline_bf_from_pf`, if given) likewise.
fn measure(
    twin: &TwinWorld,
    targets: &[Target],
    program: &TaughtProgram,
    baseline_bf_from_pf: Option<&Isometry3<f64>>,
) -> Result<Vec<TargetReport>> {
    let truth_pf = twin.truth().bf_from_pf;
    let tip = &program.tip_frame;
    let mut out = Vec::new();
    for t in &program.targets {
        let spec = targets
            .iter()
            .find(|s| s.id == t.id)
            .ok_or_else(|| Error::InvalidArgument {
                name: "program".into(),
                message: format!("target {:?} is not in the scene", t.id),
            })?;
        let target_bf = truth_pf * Point3::from(spec.position_pf());
        let at = twin.truth_at(&t.joints_rad)?;
        let error_mm = (at.tip_bf - target_bf.coords).norm() * 1e3;
        let tool0_from_tip = twin.arm().forward(&t.joints_rad, "tool0")?.inverse()
            * twin.arm().forward(&t.joints_rad, tip)?;
        let true_rot = at.bf_from_tool0.rotation * tool0_from_tip.rotation;
        let want_rot = truth_pf.rotation * t.pf_from_tool.rotation;
        let error_deg = true_rot.angle_to(&want_rot).to_degrees();
        let baseline_error_mm = match baseline_bf_from_pf {
            Some(b) => {
                let goal = b * t.pf_from_tool;
                let q = twin.arm().inverse_nearest(&goal, tip, &t.joints_rad)?;
                (twin.truth_at(&q)?.tip_bf - target_bf.coords).norm() * 1e3
            }
            None => f64::NAN,
        };
        let tip_pf = truth_pf.inverse() * Point3::from(at.tip_bf);
        out.push(TargetReport {
            id: t.id.clone(),
            steps: t.steps,
            error_mm,
            error_deg,
            baseline_error_mm,
            repeat_error_mm: None,
            taught_bf_mm: (t.bf_from_tool.translation.vector * 1e3).into(),
            true_tip_pf_mm: (tip_pf.coords * 1e3).into(),
            height_mm: twin.height_above_part(&at.tip_bf) * 1e3,
            step_errors_mm: Vec::new(),
            final_distance_mm: t.final_distance_m * 1e3,
            led_misses: t.led_misses,
        });
    }
    Ok(out)
}

/// The true error after each approach step, per target: the linear moves the recorder saw
/// while the engine taught that target (keyed by the stage the engine announced, so a note or
/// a skipped target cannot shift them), which are its `steps` approach moves and the retreat.
/// A run of another length (a redetection's moves, say) is left out, not guessed.
fn add_step_errors(cell: &Recorder, targets: &[Target], reports: &mut [TargetReport]) {
    let truth_pf = cell.twin().truth().bf_from_pf;
    for r in reports.iter_mut() {
        let Some(spec) = targets.iter().find(|s| s.id == r.id) else {
            continue;
        };
        let run: Vec<Vector3<f64>> = cell
            .linear_moves()
            .iter()
            .filter(|(stage, _)| {
                matches!(stage, Some(SampleStage::Teach { target }) if *target == r.id)
            })
            .map(|(_, tip)| *tip)
            .collect();
        if run.len() != r.steps + 1 {
            continue;
        }
        let target_bf = (truth_pf * Point3::from(spec.position_pf())).coords;
        r.step_errors_mm = run[..r.steps]
            .iter()
            .map(|p| (p - target_bf).norm() * 1e3)
            .collect();
    }
}

/// The repeat's tip error per target: where a move ended at the target, the true tip there;
/// a via point of a circular move (or one a straight move skipped), the closest the true
/// tip's trace came to it.
fn add_repeat_errors(
    twin: &TwinWorld,
    targets: &[Target],
    program: &TaughtProgram,
    circular: bool,
    reports: &mut [TargetReport],
) {
    let truth_pf = twin.truth().bf_from_pf;
    let (_, ends) = path_moves(program, circular);
    for r in reports.iter_mut() {
        let Some(spec) = targets.iter().find(|s| s.id == r.id) else {
            continue;
        };
        let target_bf = (truth_pf * Point3::from(spec.position_pf())).coords;
        r.repeat_error_mm = match ends.iter().position(|e| *e == r.id) {
            Some(k) => twin
                .path_tips()
                .get(k)
                .map(|tip| (tip - target_bf).norm() * 1e3),
            None => twin
                .path_trace()
                .iter()
                .map(|p| (p - target_bf).norm() * 1e3)
                .reduce(f64::min),
        };
    }
}

/// Draws the cues' detections (green rings), the fixture cues reprojected through the
/// program's models (red crosses) and the taught tips reprojected (yellow crosses, labelled).
fn overlay(
    img: &mut RgbImage,
    program: &TaughtProgram,
    cam: usize,
    setup: &crate::engine::CellSetup,
) {
    use imageproc::drawing::{draw_cross_mut, draw_hollow_circle_mut};
    let model = program.cameras[cam].model;
    for uv in &program.fixture.cues_uv_px[cam] {
        draw_hollow_circle_mut(
            img,
            (uv.x.round() as i32, uv.y.round() as i32),
            9,
            Rgb([40, 220, 40]),
        );
    }
    for c in &setup.cues_pf_m {
        let p = program.fixture.bf_from_pf * Point3::from(*c);
        if let Some(uv) = model.project(&p.coords) {
            draw_cross_mut(
                img,
                Rgb([255, 40, 40]),
                uv.x.round() as i32,
                uv.y.round() as i32,
            );
        }
    }
    for t in &program.targets {
        if let Some(uv) = model.project(&t.bf_from_tool.translation.vector) {
            let (x, y) = (uv.x.round() as i32, uv.y.round() as i32);
            draw_cross_mut(img, Rgb([255, 230, 0]), x, y);
        }
    }
    draw_label(img, 4, 18, "taught tips (yellow)", Rgb([255, 230, 0]));
    if let (Some(first), Some(last)) = (program.targets.first(), program.targets.last()) {
        for t in [first, last] {
            if let Some(uv) = model.project(&t.bf_from_tool.translation.vector) {
                draw_label(
                    img,
                    uv.x as i32 + 4,
                    uv.y as i32 + 4,
                    &t.id,
                    Rgb([255, 230, 0]),
                );
            }
        }
    }
    draw_label(
        img,
        4,
        4,
        &format!(
            "{}: cues found (green), reprojected (red), taught tips (yellow)",
            program.cameras[cam].name
        ),
        Rgb([255, 255, 255]),
    );
}

fn summary_of(reports: &[TargetReport], total: usize) -> Summary {
    let e: Vec<f64> = reports.iter().map(|r| r.error_mm).collect();
    let b: Vec<f64> = reports.iter().map(|r| r.baseline_error_mm).collect();
    let rep: Vec<f64> = reports.iter().filter_map(|r| r.repeat_error_mm).collect();
    let p95 = percentile(&e, 95.0);
    let bp95 = percentile(&b, 95.0);
    Summary {
        p50_error_mm: percentile(&e, 50.0),
        p95_error_mm: p95,
        max_error_mm: e.iter().copied().fold(f64::NAN, f64::max),
        max_error_deg: reports.iter().map(|r| r.error_deg).fold(f64::NAN, f64::max),
        baseline_p50_error_mm: percentile(&b, 50.0),
        baseline_p95_error_mm: bp95,
        baseline_max_error_mm: b.iter().copied().fold(f64::NAN, f64::max),
        gain_p95: bp95 / p95,
        repeat_p95_error_mm: percentile(&rep, 95.0),
        targets_taught: reports.len(),
        targets_total: total,
        teach_wall_s: 0.0,
        teach_cell_s: 0.0,
        total_wall_s: 0.0,
    }
}

/// Runs the rehearsal; `progress` receives a line per step of note.
pub fn rehearse(options: &RehearsalOptions, progress: Progress) -> Result<RehearsalReport> {
    let started = Instant::now();
    let scene = Scene::load_with(&options.scene, &options.overrides)?;
    let targets = scene.teach_targets()?;
    if targets.is_empty() {
        return Err(Error::InvalidArgument {
            name: "scene targets".into(),
            message: format!("{} gives no targets to teach", options.scene.display()),
        });
    }
    let ideal = ideal_tip_path(&scene)?;
    let seed = options.seed.unwrap_or(scene.seed);
    let mut config = scene.teach.clone();
    if let Some(m) = options.local_model {
        config.local_model = m;
    }
    let bystander = match (options.animate, &options.out) {
        (false, _) => None,
        (true, None) => {
            return Err(Error::InvalidArgument {
                name: "animate".into(),
                message: "an animation needs an output folder".into(),
            })
        }
        (true, Some(_)) => Some(Bystander::new(&scene, 480, 360)?),
    };
    let twin: SharedTwin = Arc::new(Mutex::new(TwinWorld::new(scene, seed, options.sensor)?));
    // The engine's progress lines go to the caller and caption the animation's frames.
    let caption = Rc::new(RefCell::new(String::from("start")));
    let progress = {
        let caption = caption.clone();
        let mut outer = progress;
        Box::new(move |line: &str| {
            *caption.borrow_mut() = line.to_string();
            outer(line);
        })
    };
    #[cfg(unix)]
    let mut controller: Option<(
        crate::hardware::ControllerThread,
        crate::hardware::SharedLinkStats,
    )> = None;
    let inner: Box<dyn crate::engine::Cell> = match &options.link {
        RehearsalLink::InProcess => Box::new(SharedTwinCell::new(twin.clone())),
        #[cfg(unix)]
        RehearsalLink::Serial {
            faults,
            reply_timeout_ms,
            controller_timeout_s,
        } => {
            let rig =
                serial_rehearsal_cell(&twin, faults, *reply_timeout_ms, *controller_timeout_s)?;
            controller = Some((rig.thread, rig.stats));
            rig.cell
        }
    };
    let mut cell = Recorder::new(inner, twin, bystander, caption);
    let rapid = RapidOptions::from_config(&config);
    let mut engine = Engine::new(&mut cell, config)?.with_progress(progress);

    let preplan = engine.preplan(&mut cell)?;
    engine.detect(&mut cell)?;
    let baseline_pf = engine.fixture().expect("detected").bf_from_pf;
    let program = engine.teach(&mut cell, &targets)?;
    let teach_wall_s = started.elapsed().as_secs_f64();
    let teach_cell_s = cell.twin().clock_s();
    let mut reports = measure(&cell.twin(), &targets, &program, Some(&baseline_pf))?;
    add_step_errors(&cell, &targets, &mut reports);

    if let Some(dir) = &options.out {
        program.save(&dir.join("program"))?;
        write_program_exports(&program, cell.twin().arm(), &rapid, &dir.join("program"))?;
        if options.sensor == SensorMode::Rendered {
            let setup = cell.twin().setup().clone();
            for cam in 0..program.cameras.len() {
                let mut frame = cell.twin().capture_burst(cam)?.swap_remove(0);
                overlay(&mut frame, &program, cam, &setup);
                write_png(
                    &dir.join(format!("overlay_{}.png", program.cameras[cam].name)),
                    &frame,
                )?;
            }
        }
    }

    // Repeat with nothing moved: no re-teach expected.
    let first = engine.repeat(&mut cell, &program, &targets)?;
    let circular = engine.config().circular_moves;
    add_repeat_errors(
        &cell.twin(),
        &targets,
        &first.program,
        circular,
        &mut reports,
    );
    // The drawn path on the curved region: with arcs as circular moves, then the same number
    // of straight moves.
    let arcs = {
        let truth_pf = cell.twin().truth().bf_from_pf;
        let (moves, _) = path_moves(&first.program, true);
        let circular_count = moves
            .iter()
            .filter(|m| matches!(m, crate::engine::PathMove::Circular { .. }))
            .count();
        if circular_count == 0 {
            None
        } else {
            let with = deviation_on_curved(cell.twin().path_trace(), &truth_pf, &ideal);
            engine.run_program_as(&mut cell, &first.program, !circular)?;
            let without = deviation_on_curved(cell.twin().path_trace(), &truth_pf, &ideal);
            let (arcs, lines) = if circular {
                (with, without)
            } else {
                (without, with)
            };
            engine.say(&format!(
                "repeat: on the curved region the drawn path is {:.3} mm RMS ({:.3} mm max) from the bead with {circular_count} circular moves, {:.3} mm RMS ({:.3} mm max) with as many straight ones",
                arcs.rms_mm, arcs.max_mm, lines.rms_mm, lines.max_mm
            ));
            Some(ArcReport {
                circular_moves: circular_count,
                arcs,
                lines,
            })
        }
    };

    // The operator moves the fixture; repeat must notice and re-teach.
    let reteach = if options.reteach {
        let (dx, dy, dyaw) = options.fixture_move;
        cell.twin().move_fixture(dx, dy, dyaw)?;
        let second = engine.repeat(&mut cell, &first.program, &targets)?;
        let mut moved = measure(&cell.twin(), &targets, &second.program, None)?;
        add_repeat_errors(
            &cell.twin(),
            &targets,
            &second.program,
            circular,
            &mut moved,
        );
        if let Some(dir) = &options.out {
            if second.reteach {
                second.program.save(&dir.join("program_reteach"))?;
                write_program_exports(
                    &second.program,
                    cell.twin().arm(),
                    &rapid,
                    &dir.join("program_reteach"),
                )?;
            }
        }
        let moved_e: Vec<f64> = moved.iter().map(|r| r.error_mm).collect();
        Some(ReteachReport {
            triggered: second.reteach,
            cue_shift_px: second.cue_shift_px,
            triggered_without_move: first.reteach,
            cue_shift_without_move_px: first.cue_shift_px,
            fixture_move: [dx * 1e3, dy * 1e3, dyaw],
            p95_error_mm: percentile(&moved_e, 95.0),
            max_error_mm: moved_e.iter().copied().fold(f64::NAN, f64::max),
            targets: moved,
        })
    } else {
        None
    };
    if let (Some(dir), true) = (&options.out, options.animate) {
        cell.write_gif(&dir.join("animation.gif"), 120)?;
    }
    let mut summary = summary_of(&reports, targets.len());
    summary.teach_wall_s = teach_wall_s;
    summary.teach_cell_s = teach_cell_s;
    summary.total_wall_s = started.elapsed().as_secs_f64();
    let report = RehearsalReport {
        scene: options.scene.display().to_string(),
        seed,
        sensor: match options.sensor {
            SensorMode::Rendered => "rendered".into(),
            SensorMode::Analytic => "analytic".into(),
        },
        preplan,
        targets: reports,
        skipped: program.skipped.clone(),
        summary,
        reteach,
        arcs,
        notes: engine.notes().to_vec(),
        #[cfg(unix)]
        link: None,
    };
    #[cfg(unix)]
    let report = {
        let mut report = report;
        if let Some((mut thread, stats)) = controller.take() {
            let client = *stats.lock().unwrap_or_else(|e| e.into_inner());
            report.link = Some(LinkReport {
                client,
                controller: thread.finish()?,
                moves_commanded: cell.moves(),
            });
        }
        report
    };
    if let Some(dir) = &options.out {
        write_report(dir, &report)?;
    }
    Ok(report)
}

/// The limits of a rehearsal over the link: a box of ±1 m around the robot's base (from
/// 0.1 m below it to 1.4 m above) and the caps of the scene's own speeds.
#[cfg(unix)]
pub fn rehearsal_safety() -> crate::hardware::Safety {
    crate::hardware::Safety {
        work_zone_min_mm: [-1000.0, -1000.0, -100.0],
        work_zone_max_mm: [1000.0, 1000.0, 1400.0],
        max_tcp_speed_mm_s: 250.0,
        max_joint_speed_fraction: 1.0,
    }
}

/// A rehearsal's serial rig: the virtual controller's thread, the engine's cell, and the
/// client's statistics.
#[cfg(unix)]
struct SerialRig {
    thread: crate::hardware::ControllerThread,
    cell: Box<dyn crate::engine::Cell>,
    stats: crate::hardware::SharedLinkStats,
}

/// A virtual controller over `twin` in a thread, and the engine's cell talking to it: the
/// hardware cell (serial client, the twin's cameras) behind the rehearsal's limits.
#[cfg(unix)]
fn serial_rehearsal_cell(
    twin: &SharedTwin,
    faults: &crate::hardware::FaultSpec,
    reply_timeout_ms: u64,
    controller_timeout_s: f64,
) -> Result<SerialRig> {
    use crate::hardware::*;
    static COUNT: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);
    let link = std::env::temp_dir().join(format!(
        "teachless-vc-{}-{}",
        std::process::id(),
        COUNT.fetch_add(1, std::sync::atomic::Ordering::SeqCst)
    ));
    let vc = twin_controller(
        twin.clone(),
        &link,
        Some(rehearsal_safety()),
        faults.clone(),
    )?;
    let thread = ControllerThread::spawn(vc)?;
    let mut config = LinkConfig::new(&link);
    config.reply_timeout_ms = reply_timeout_ms;
    // The virtual controller answers as soon as the twin has simulated the move.
    config.motion_poll_ms = reply_timeout_ms;
    config.controller_timeout_s = controller_timeout_s;
    let client = ControllerClient::connect(config)?;
    let stats = client.stats_handle();
    let (setup, arm) = {
        let t = crate::sim::lock_twin(twin);
        (t.setup().clone(), t.arm().clone())
    };
    let serial = SerialCell::new(client, Box::new(TwinCameras(twin.clone())), setup, arm);
    let cell = GuardedCell::new(serial, rehearsal_safety())?;
    Ok(SerialRig {
        thread,
        cell: Box::new(cell),
        stats,
    })
}

fn write_report(dir: &Path, report: &RehearsalReport) -> Result<()> {
    let text = serde_json::to_string_pretty(report).map_err(|e| Error::InvalidArgument {
        name: "report".into(),
        message: e.to_string(),
    })?;
    write_atomic(&dir.join("report.json"), text.as_bytes())
}
