//! Precision studies: the same seed gives the same trials whatever the number of threads, a
//! study resumed after an interruption equals one run straight through, shards merge into the
//! whole, and a trial can be re-run alone with `rehearse --seed`.

use crate::common;

use std::path::{Path, PathBuf};

use teachless::sim::SensorMode;
use teachless::study::{
    merge_comparisons, merge_studies, read_trials, rehearse, run_compare, run_study, trial_seed,
    CompareOptions, CompareRow, RehearsalOptions, StudyOptions, TrialRecord,
};

fn scene() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/glue_cell.toml")
}

fn out(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("teachless-study-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

fn options(out: PathBuf, trials: usize, jobs: usize) -> StudyOptions {
    StudyOptions {
        scene: scene(),
        trials,
        jobs,
        seed: 77,
        sensor: SensorMode::Analytic,
        shard: (1, 1),
        resume: false,
        vary: Vec::new(),
        vary_steps: 3,
        ablation: false,
        interrupt: None,
        out,
    }
}

/// The records without their wall times (which differ from run to run).
fn results(dir: &Path) -> Vec<TrialRecord> {
    let mut r = read_trials(&dir.join("trials.jsonl")).unwrap();
    r.sort_by_key(|t| t.trial);
    for t in &mut r {
        t.wall_s = 0.0;
    }
    r
}

#[test]
fn same_seed_same_trials_whatever_the_jobs() {
    let (a, b) = (out("jobs1"), out("jobs2"));
    let sa = run_study(&options(a.clone(), 6, 1), &|_, _| {}).unwrap();
    let sb = run_study(&options(b.clone(), 6, 2), &|_, _| {}).unwrap();
    assert_eq!(results(&a), results(&b));
    assert_eq!(sa.trials, 6);
    assert_eq!(
        (sa.p95_error_mm, sa.max_spread_mm, sa.baseline_p95_error_mm),
        (sb.p95_error_mm, sb.max_spread_mm, sb.baseline_p95_error_mm)
    );
    // The summary's keys.
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(a.join("summary.json")).unwrap()).unwrap();
    for k in [
        "trials",
        "p50_error_mm",
        "p95_error_mm",
        "max_error_mm",
        "baseline_p95_error_mm",
        "max_spread_mm",
        "wall_s",
    ] {
        assert!(v[k].is_number(), "{k}");
    }
    let csv = std::fs::read_to_string(a.join("summary.csv")).unwrap();
    assert!(csv.starts_with("target,trials,") && csv.lines().last().unwrap().starts_with("all,6,"));
    // A trial re-run alone, as a rehearsal with its seed, gives the same errors.
    let t = &results(&a)[3];
    let mut o = RehearsalOptions::new(scene());
    o.sensor = SensorMode::Analytic;
    o.seed = Some(trial_seed(77, 3));
    o.reteach = false;
    let r = rehearse(&o, Box::new(|_: &str| {})).unwrap();
    let alone: Vec<f64> = r.targets.iter().map(|x| x.error_mm).collect();
    let in_study: Vec<f64> = t.targets.iter().map(|x| x.error_mm).collect();
    assert_eq!(alone, in_study);
    for d in [a, b] {
        let _ = std::fs::remove_dir_all(d);
    }
}

#[test]
fn an_interrupted_study_resumes_to_the_same_result() {
    let (whole, part) = (out("whole"), out("part"));
    run_study(&options(whole.clone(), 5, 2), &|_, _| {}).unwrap();
    run_study(&options(part.clone(), 3, 2), &|_, _| {}).unwrap();
    // An interruption mid-write: the last line cut short.
    let path = part.join("trials.jsonl");
    let mut text = std::fs::read_to_string(&path).unwrap();
    text.push_str("{\"trial\": 4, \"seed\": 12");
    std::fs::write(&path, text).unwrap();
    assert_eq!(read_trials(&path).unwrap().len(), 3);
    // Without --resume the folder is not overwritten.
    let err = run_study(&options(part.clone(), 5, 2), &|_, _| {})
        .unwrap_err()
        .to_string();
    assert!(err.contains("--resume"), "{err}");
    let mut o = options(part.clone(), 5, 2);
    o.resume = true;
    let ran = std::sync::atomic::AtomicUsize::new(0);
    let s = run_study(&o, &|_, total| {
        ran.store(total, std::sync::atomic::Ordering::SeqCst)
    })
    .unwrap();
    // Only the two missing trials ran; the summary covers all five.
    assert_eq!(ran.into_inner(), 2);
    assert_eq!(s.trials, 5);
    assert_eq!(results(&whole), results(&part));
    // Resuming with another seed is refused.
    let mut o = options(part.clone(), 6, 1);
    o.resume = true;
    o.seed = 78;
    assert!(run_study(&o, &|_, _| {})
        .unwrap_err()
        .to_string()
        .contains("seed"));
    for d in [whole, part] {
        let _ = std::fs::remove_dir_all(d);
    }
}

/// Ctrl-C on the real command: the running trial finishes, every finished trial stays in
/// `trials.jsonl` (whole lines), the message says how to go on, and `--resume` runs only the
/// rest.
#[cfg(unix)]
#[test]
fn ctrl_c_keeps_the_finished_trials_and_resume_runs_the_rest() {
    let dir = out("sigint");
    let trials = 12;
    let mut child = std::process::Command::new(env!("CARGO_BIN_EXE_teachless"))
        .args([
            "study", "--sensor", "analytic", "--jobs", "1", "--seed", "77",
        ])
        .args(["--trials", &trials.to_string(), "--out"])
        .arg(&dir)
        .arg("--scene")
        .arg(scene())
        .stderr(std::process::Stdio::piped())
        .stdout(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let path = dir.join("trials.jsonl");
    let started = std::time::Instant::now();
    while std::fs::read_to_string(&path).map_or(0, |t| t.lines().count()) < 2 {
        assert!(started.elapsed().as_secs() < 120, "no trials written");
        assert!(child.try_wait().unwrap().is_none(), "study ended early");
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    let kill = std::process::Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(kill.success());
    let output = child.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(
        !output.status.success(),
        "an interrupted study must not claim success"
    );
    assert!(
        stderr.contains("study interrupted") && stderr.contains("--resume"),
        "{stderr}"
    );
    // Every line is whole; no summary was written for a part of the study.
    let text = std::fs::read_to_string(&path).unwrap();
    assert!(text.ends_with('\n'));
    let kept = read_trials(&path).unwrap().len();
    assert_eq!(kept, text.lines().count());
    assert!((2..trials).contains(&kept), "kept {kept}");
    assert!(!dir.join("summary.json").exists());
    let mut o = options(dir.clone(), trials, 2);
    o.resume = true;
    let ran = std::sync::atomic::AtomicUsize::new(0);
    let s = run_study(&o, &|_, total| {
        ran.store(total, std::sync::atomic::Ordering::SeqCst)
    })
    .unwrap();
    assert_eq!(ran.into_inner(), trials - kept);
    assert_eq!(s.trials, trials);
    let _ = std::fs::remove_dir_all(dir);
}

/// The interrupt flag, set from outside (as the Ctrl-C handler does): no trial starts after
/// it, and the error names what was kept.
#[test]
fn a_set_interrupt_flag_starts_no_trial() {
    let dir = out("flag");
    let mut o = options(dir.clone(), 4, 1);
    let flag = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    o.interrupt = Some(flag.clone());
    let err = run_study(&o, &|done, _| {
        if done == 1 {
            flag.store(true, std::sync::atomic::Ordering::SeqCst)
        }
    })
    .unwrap_err();
    assert!(matches!(err, teachless::Error::Interrupted { .. }), "{err}");
    assert!(err.to_string().contains("1 trials of 4"), "{err}");
    assert_eq!(read_trials(&dir.join("trials.jsonl")).unwrap().len(), 1);
    let _ = std::fs::remove_dir_all(dir);
}

#[test]
fn shards_merge_into_the_whole_study() {
    let (whole, s1, s2, merged) = (out("w"), out("s1"), out("s2"), out("merged"));
    run_study(&options(whole.clone(), 4, 2), &|_, _| {}).unwrap();
    for (k, d) in [(1, &s1), (2, &s2)] {
        let mut o = options(d.clone(), 4, 1);
        o.shard = (k, 2);
        let s = run_study(&o, &|_, _| {}).unwrap();
        assert_eq!(s.trials, 2);
    }
    let m = merge_studies(&[s1.clone(), s2.clone()], &merged, &scene()).unwrap();
    assert_eq!(m.trials, 4);
    assert_eq!(results(&whole), results(&merged));
    // A bad shard is named.
    let mut o = options(out("bad"), 4, 1);
    o.shard = (3, 2);
    assert!(run_study(&o, &|_, _| {})
        .unwrap_err()
        .to_string()
        .contains("shard"));
    for d in [whole, s1, s2, merged] {
        let _ = std::fs::remove_dir_all(d);
    }
}

#[test]
fn a_sweep_runs_every_value_on_the_same_placements() {
    let d = out("sweep");
    let mut o = options(d.clone(), 2, 2);
    o.vary = vec![teachless::study::Sweep::parse("vibration.amplitude_px=0..0.4").unwrap()];
    o.vary_steps = 3;
    let s = run_study(&o, &|_, _| {}).unwrap();
    // The summary is the plain trials'; the sweep has its own table and picture.
    assert_eq!(s.trials, 2);
    let records = results(&d);
    assert_eq!(records.len(), 2 + 3 * 2);
    for r in &records[2..] {
        let v = r.vary.as_ref().unwrap();
        assert_eq!(v.key, "vibration.amplitude_px");
        assert_eq!(r.seed, trial_seed(77, r.trial % 2));
    }
    let csv = std::fs::read_to_string(d.join("sweeps.csv")).unwrap();
    let values: Vec<&str> = csv
        .lines()
        .skip(1)
        .map(|l| l.split(',').nth(1).unwrap())
        .collect();
    assert_eq!(values, ["0", "0.2", "0.4"]);
    assert!(d.join("vary_vibration_amplitude_px.png").exists());
    for png in [
        "error_histogram.png",
        "fig5_top_view.png",
        "error_vs_step.png",
    ] {
        assert!(image::open(d.join(png)).is_ok(), "{png}");
    }
    // The approach steps of every target were recorded: the error falls step by step to the
    // taught error.
    for t in &records[0].targets {
        assert_eq!(t.step_errors_mm.len(), t.steps, "{}", t.id);
        // The first step covers α = 0.5 of the 40 mm standoff: ~20 mm are left.
        assert!((15.0..25.0).contains(&t.step_errors_mm[0]), "{}", t.id);
        assert!(
            (t.step_errors_mm.last().unwrap() - t.error_mm).abs() < 0.2,
            "{}",
            t.id
        );
    }
    // A key the scene does not have, or one that is not a number, is named.
    let mut bad = options(out("badkey"), 2, 1);
    bad.vary = vec![teachless::study::Sweep::parse("robot.urdf=1..2").unwrap()];
    let err = run_study(&bad, &|_, _| {}).unwrap_err().to_string();
    assert!(
        err.contains("robot.urdf") && err.contains("not a number"),
        "{err}"
    );
    bad.vary = vec![teachless::study::Sweep::parse("cameras.7.fps=1..2").unwrap()];
    let err = run_study(&bad, &|_, _| {}).unwrap_err().to_string();
    assert!(err.contains("cameras.7.fps"), "{err}");
    assert!(teachless::study::Sweep::parse("teach.alpha=0.3").is_err());
    let _ = std::fs::remove_dir_all(d);
}

#[test]
fn the_ablation_runs_each_trial_without_refinement_too() {
    let d = out("ablation");
    let mut o = options(d.clone(), 2, 2);
    o.ablation = true;
    let s = run_study(&o, &|_, _| {}).unwrap();
    let records = results(&d);
    assert_eq!(records.len(), 4);
    assert_eq!(s.trials, 2);
    let no_refit = s.no_refit_p95_error_mm.expect("ablation ran");
    // Same placements and noise; only the refinement differs.
    assert_eq!(records[2].variant.as_deref(), Some("no_refit"));
    assert_eq!(records[2].seed, records[0].seed);
    assert_ne!(
        records[2].targets[5].error_mm,
        records[0].targets[5].error_mm
    );
    assert!(no_refit.is_finite() && no_refit > 0.0);
    let _ = std::fs::remove_dir_all(d);
}

/// A small seeded study proves what the README says of studies: the method's pooled p95
/// against the calibrated-once baseline's and the ablation's (no refinement during the
/// approach: the method's gain is the local refinement), and the spread of a target between
/// placements. 20 analytic trials, seed 1, bounds at about 1.5× what they measure
/// (`MEASURED` below, from this very test; docs/results.md has the 200- and 40-trial figures).
#[test]
fn a_small_study_shows_the_gain_over_the_baseline_and_the_ablation() {
    const MEASURED: [f64; 4] = [P95_MM, BASELINE_P95_MM, NO_REFIT_P95_MM, SPREAD_MM];
    let d = out("small");
    let mut o = options(d.clone(), 20, 2);
    o.seed = 1;
    o.ablation = true;
    let s = run_study(&o, &|_, _| {}).unwrap();
    let no_refit = s.no_refit_p95_error_mm.expect("ablation ran");
    eprintln!(
        "20 trials: p95 {:.3} mm, baseline {:.3} mm, without refinement {:.3} mm, spread {:.3} mm (expected {MEASURED:?})",
        s.p95_error_mm, s.baseline_p95_error_mm, no_refit, s.max_spread_mm
    );
    assert_eq!(s.trials, 20);
    assert!(s.p95_error_mm <= 1.5 * P95_MM, "p95 {}", s.p95_error_mm);
    assert!(
        s.max_spread_mm <= 1.5 * SPREAD_MM,
        "spread {}",
        s.max_spread_mm
    );
    // The gain: the baseline and the ablation are worse by most of what they measure.
    let gain = BASELINE_P95_MM / P95_MM;
    assert!(
        s.baseline_p95_error_mm / s.p95_error_mm >= 1.0 + (gain - 1.0) / 1.5,
        "baseline {} against {}",
        s.baseline_p95_error_mm,
        s.p95_error_mm
    );
    let ablation_gain = NO_REFIT_P95_MM / P95_MM;
    assert!(
        no_refit / s.p95_error_mm >= 1.0 + (ablation_gain - 1.0) / 1.5,
        "without refinement {no_refit} against {}",
        s.p95_error_mm
    );
    // A trial runs the bend once, with the scene's circular moves: the drawn path is kept,
    // the rehearsal's second run with straight moves is not made.
    let records = results(&d);
    assert_eq!(records.len(), 40, "20 trials and their 20 ablations");
    assert!(records
        .iter()
        .all(|t| t.path_rms_mm.is_some() && t.path_rms_lines_mm.is_none()));
    let _ = std::fs::remove_dir_all(d);
}

// Measured by `a_small_study_shows_the_gain_over_the_baseline_and_the_ablation` (20 analytic
// trials, seed 1), mm; the default cell with its two-LED tool, 48 cue observations a
// detection and the local shift's prior weight 5 (2026-12-24). With no prior: 0.576, 1.335,
// 1.335, 0.871. With the paper's tool, 12 cue observations and the LED's noise at
// 0.058 px (the LED's centre from its blink amplitude): 1.245, 1.838, 1.838, 2.786. Before,
// at 0.088 px: 1.984, 2.133, 2.133, 3.954, with the analytic
// covered cue of the fiducial detector's arcs scored against points outside the fit
// (0.106 px, missed in 2.5 % of bursts: every trial's draws changed with it). Before: 1.541,
// 2.383, 2.382, 3.946 (covered cue 0.121 px, missed in 10 %); 200 trials moved less (p95 1.71 → 1.84 mm, baseline 2.61 → 2.70: docs/results.md).
// Then 1.822, 2.097, 2.097, 4.330, until the design's table moved 3 cm away from the arm's
// base (the fixture settles on it in rapier, so every placement moved by float rounding) and
// the engine's moves were checked for clearance (docs/findings.md, 2026-12-18).
const P95_MM: f64 = 0.532;
const BASELINE_P95_MM: f64 = 1.335;
const NO_REFIT_P95_MM: f64 = 1.335;
const SPREAD_MM: f64 = 0.924;

/// With every source of error the twin has taken out (the arm as its URDF says, the tool's
/// LEDs and tip where its URDF puts them, the cues and the LEDs found without noise, the cues
/// printed exactly and never glued over, the cameras still), the method and the
/// calibrated-once baseline reach every target exactly, to the servo's in-position window (5
/// µrad a joint: a few µm at the tip): nothing in the engine's geometry (the arm's kinematics,
/// CAHVOR, triangulation, the fixture's frame, the approach) is biased. The reference is the
/// twin's physical truth. Two analytic trials, seed 77; measured p95 0.0017 mm, baseline
/// 0.0013 mm, largest error 0.0018 mm (`EXACT_P95_MM`), each bounded at 2×. The same scene is
/// scripts/results.sh's `8_every_source_out` (docs/results.md, "What remains, by source").
#[test]
fn with_every_error_source_out_the_method_and_the_baseline_are_exact() {
    let d = out("exact");
    let scenes = out("exact-scene");
    std::fs::create_dir_all(&scenes).unwrap();
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let errors = std::fs::read_to_string(root.join("robots/abb_irb140/error_model.toml")).unwrap();
    assert!(
        errors.contains("\nenabled = true\n"),
        "the error model's switch moved"
    );
    let errors = errors.replace("\nenabled = true\n", "\nenabled = false\n");
    std::fs::write(scenes.join("error_model_off.toml"), errors).unwrap();
    // The tool's true offsets set to the nominal ones of robots/abb_irb140/irb140_axis_leds.urdf.
    let scene = scenes.join("every_source_out.toml");
    std::fs::write(
        &scene,
        format!(
            r#"extends = "{}"
[robot]
errors = "error_model_off.toml"
led_true_m = [-0.019, 0.0, 0.128]
more_leds_true_m = [[-0.030, 0.0, 0.050]]
tip_true_m = [0.0, 0.0, 0.150]
[analytic]
cue_sigma_px = 0.0
covered_cue_sigma_px = 0.0
led_sigma_px = 0.0
[fixture]
cue_print_sigma_m = 0.0
[cue_cover]
probability = 0.0
[vibration]
amplitude_px = 0.0
drift_px = 0.0
"#,
            root.join("scenes/glue_cell.toml").display()
        ),
    )
    .unwrap();
    let mut o = options(d.clone(), 2, 2);
    o.scene = scene;
    let s = run_study(&o, &|_, _| {}).unwrap();
    eprintln!(
        "every source out: p95 {:.4} mm, baseline {:.4} mm, max {:.4} mm (expected {EXACT_P95_MM:?})",
        s.p95_error_mm, s.baseline_p95_error_mm, s.max_error_mm
    );
    assert_eq!((s.trials, s.trials_failed), (2, 0));
    assert!(
        s.p95_error_mm <= 2.0 * EXACT_P95_MM[0],
        "p95 {}",
        s.p95_error_mm
    );
    assert!(
        s.baseline_p95_error_mm <= 2.0 * EXACT_P95_MM[1],
        "baseline {}",
        s.baseline_p95_error_mm
    );
    assert!(
        s.max_error_mm <= 2.0 * EXACT_P95_MM[2],
        "max {}",
        s.max_error_mm
    );
    for dir in [d, scenes] {
        let _ = std::fs::remove_dir_all(dir);
    }
}

// Measured by `with_every_error_source_out_the_method_and_the_baseline_are_exact`: the
// method's p95, the baseline's and the method's largest error, mm.
const EXACT_P95_MM: [f64; 3] = [0.0017, 0.0013, 0.0018];

/// Bad study input, each a reproduction from the hostile-input review: a clear error naming
/// what is wrong, and nothing left behind.
#[test]
fn bad_study_input_is_refused_before_anything_is_written() {
    use teachless::study::{effective_jobs, Sweep};
    // --jobs beyond the machine is capped at its parallelism (100 000 threads once exhausted
    // it), 0 is one per core.
    let cores = std::thread::available_parallelism().unwrap().get();
    assert_eq!(effective_jobs(100_000), cores);
    assert_eq!(effective_jobs(0), cores);
    assert_eq!(effective_jobs(1), 1);
    let sweep = Sweep::parse("teach.alpha=0.3..0.6").unwrap();
    type Change = Box<dyn Fn(&mut StudyOptions)>;
    let cases: Vec<(&str, Change, &str)> = vec![
        (
            "steps0",
            Box::new(|o| {
                o.vary = vec![Sweep::parse("teach.alpha=0.3..0.6").unwrap()];
                o.vary_steps = 0;
            }),
            "vary-steps",
        ),
        (
            "twice",
            Box::new(move |o| o.vary = vec![sweep.clone(), sweep.clone()]),
            "swept twice",
        ),
        (
            "shard",
            Box::new(|o| {
                o.trials = 2;
                o.shard = (5, 5);
            }),
            "holds no trial",
        ),
        (
            "scene",
            Box::new(|o| o.scene = PathBuf::from("/nonexistent/scene.toml")),
            "scene.toml",
        ),
        (
            "bogus",
            Box::new(|o| o.vary = vec![Sweep::parse("cameras.0.bogus=1..2").unwrap()]),
            "bogus",
        ),
    ];
    for (name, change, want) in cases {
        let d = out(&format!("bad-{name}"));
        let mut o = options(d.clone(), 2, 1);
        change(&mut o);
        let e = run_study(&o, &|_, _| {}).unwrap_err().to_string();
        assert!(e.contains(want), "{name}: expected `{want}` in: {e}");
        assert!(
            !d.join("trials.jsonl").exists(),
            "{name}: a failed study left trials.jsonl"
        );
    }
    // A swept key the scene leaves to its default: its default's shape (an array) is kept.
    let s = teachless::sim::Scene::load_with(&scene(), &[("teach.preplan_grid.0".into(), 3.0)])
        .unwrap();
    assert_eq!(s.teach.preplan_grid[0], 3);
    // Merging a folder that holds no study is an error naming it.
    let d = out("merge-missing");
    let e = merge_studies(&[d.join("nothing")], &d.join("all"), &scene())
        .unwrap_err()
        .to_string();
    assert!(e.contains("no trials.jsonl"), "{e}");
}

/// A trial line duplicated in `trials.jsonl` counts once on resume; two different records of
/// one trial are an error naming it.
#[test]
fn a_duplicated_trial_line_counts_once() {
    let d = out("dup");
    let o = options(d.clone(), 2, 2);
    run_study(&o, &|_, _| {}).unwrap();
    let path = d.join("trials.jsonl");
    let text = std::fs::read_to_string(&path).unwrap();
    let first = text.lines().next().unwrap().to_string();
    std::fs::write(&path, format!("{text}{first}\n")).unwrap();
    let mut resume = options(d.clone(), 2, 2);
    resume.resume = true;
    let s = run_study(&resume, &|_, _| {}).unwrap();
    assert_eq!(s.trials, 2);
    assert_eq!(
        read_trials(&path).unwrap().len(),
        2,
        "the file is rewritten once each"
    );
    // The same trial with another result.
    let changed = first.replacen("\"error_mm\":", "\"error_mm\":9", 1);
    std::fs::write(&path, format!("{text}{changed}\n")).unwrap();
    let e = run_study(&resume, &|_, _| {}).unwrap_err().to_string();
    assert!(e.contains("appears twice"), "{e}");
    let _ = std::fs::remove_dir_all(d);
}

/// `--resume` into a folder of another study is refused, saying what differs: another scene
/// (its digest covers the design and the files they name), another sensor, fewer trials.
#[test]
fn resume_refuses_the_trials_of_another_study_naming_what_differs() {
    let d = out("other-scene");
    run_study(&options(d.clone(), 2, 2), &|_, _| {}).unwrap();
    // The same cell with the LED 0.1 mm elsewhere, as a scene beside the test's folder.
    let text = common::default_scene_text_anywhere()
        .replace("led_true_m = [-0.0763", "led_true_m = [-0.0764");
    let other = std::env::temp_dir().join(format!("teachless-other-{}.toml", std::process::id()));
    std::fs::write(&other, text).unwrap();
    let mut o = options(d.clone(), 3, 2);
    o.resume = true;
    o.scene = other.clone();
    let e = run_study(&o, &|_, _| {}).unwrap_err().to_string();
    assert!(e.contains("another scene") && e.contains("digest"), "{e}");
    // Before the digest the two scenes' trials were mixed: the rest ran on the other scene.
    assert_eq!(read_trials(&d.join("trials.jsonl")).unwrap().len(), 2);
    let mut o = options(d.clone(), 3, 2);
    o.resume = true;
    o.sensor = SensorMode::Rendered;
    let e = run_study(&o, &|_, _| {}).unwrap_err().to_string();
    assert!(e.contains("--sensor analytic"), "{e}");
    // Fewer trials than recorded: said so (it read "another study seed or sweep").
    let mut o = options(d.clone(), 1, 2);
    o.resume = true;
    let e = run_study(&o, &|_, _| {}).unwrap_err().to_string();
    assert!(e.contains("beyond this study's 1 runs"), "{e}");
    // Shards of two scenes do not merge.
    let d2 = out("other-scene-2");
    let mut o = options(d2.clone(), 2, 2);
    o.scene = other.clone();
    run_study(&o, &|_, _| {}).unwrap();
    let mut a = read_trials(&d.join("trials.jsonl")).unwrap();
    a.retain(|r| r.trial == 0);
    let mut b = read_trials(&d2.join("trials.jsonl")).unwrap();
    b.retain(|r| r.trial == 1);
    for (dir, keep) in [(&d, &a), (&d2, &b)] {
        let lines: String = keep
            .iter()
            .map(|r| serde_json::to_string(r).unwrap() + "\n")
            .collect();
        std::fs::write(dir.join("trials.jsonl"), lines).unwrap();
    }
    let merged = out("other-scene-merged");
    let e = merge_studies(&[d.clone(), d2.clone()], &merged, &scene())
        .unwrap_err()
        .to_string();
    assert!(e.contains("another scene"), "{e}");
    for p in [d, d2, merged] {
        let _ = std::fs::remove_dir_all(p);
    }
    let _ = std::fs::remove_file(other);
}

#[test]
fn a_trial_the_engine_stops_is_kept_with_its_reason_and_the_study_goes_on() {
    // The rendered study's trial 6 stopped at detection (a glue-covered cue at the detector's
    // limit), and the whole study ended there, so scripts/results.sh could not finish. Here
    // the right camera is turned to look 3 m away for the sweep's trials: preplan finds none
    // of the cues in it, and those trials stop with that reason; the plain trials are whole.
    let d = out("stopped");
    let mut o = options(d.clone(), 2, 2);
    o.vary = vec![teachless::study::Sweep::parse("cameras.1.true.look_at_m.0=3..3").unwrap()];
    o.vary_steps = 1;
    let s = run_study(&o, &|_, _| {}).unwrap();
    assert_eq!((s.trials, s.trials_failed), (2, 0));
    assert!(s.p95_error_mm.is_finite());
    let records = results(&d);
    assert_eq!(records.len(), 4);
    for r in &records[..2] {
        assert!(r.failed.is_none() && r.targets.len() == 15, "{r:?}");
    }
    for r in &records[2..] {
        let why = r.failed.as_deref().unwrap();
        assert!(
            why.contains("camera 1 (right) sees 0 of the 3 cues"),
            "{why}"
        );
        assert!(r.targets.is_empty());
    }
    let csv = std::fs::read_to_string(d.join("sweeps.csv")).unwrap();
    assert!(csv.starts_with("key,value,trials,trials_failed,"), "{csv}");
    assert!(
        csv.contains("cameras.1.true.look_at_m.0,3,2,2,NaN"),
        "{csv}"
    );
    // Resumed, the stopped trials are not run again.
    o.resume = true;
    run_study(&o, &|_, _| {}).unwrap();
    assert_eq!(results(&d), records);
    // A summary of stopped trials counts them and names why (as `study` prints it).
    let all = teachless::study::summarise(&records, 0.0);
    assert_eq!(all.trials_failed, 2);
    assert!(
        all.failures[0].starts_with("trial 2 (seed "),
        "{:?}",
        all.failures
    );
    assert!(all.p95_error_mm.is_finite());
    let _ = std::fs::remove_dir_all(d);
}

fn compare_options(out: PathBuf, trials: usize) -> CompareOptions {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    CompareOptions {
        scenes: vec![
            root.join("scenes/glue_cell.toml"),
            root.join("scenes/tip_led_cell.toml"),
        ],
        trials,
        jobs: 2,
        seed: 77,
        sensor: SensorMode::Analytic,
        shard: (1, 1),
        resume: false,
        out,
        interrupt: None,
    }
}

#[test]
fn a_comparison_runs_the_same_trials_on_each_scene_and_tabulates_them() {
    let dir = out("compare");
    let rows = run_compare(&compare_options(dir.clone(), 3), &|_, _, _| {}).unwrap();
    let names: Vec<&str> = rows.iter().map(|r| r.scene.as_str()).collect();
    assert_eq!(names, ["glue_cell", "tip_led_cell"]);
    // Each scene's study is the study `study` runs: the same records as a plain study of the
    // scene with the same seed and trials.
    let alone = out("compare-alone");
    let s = run_study(&options(alone.clone(), 3, 2), &|_, _| {}).unwrap();
    assert_eq!(results(&dir.join("glue_cell")), results(&alone));
    assert_eq!(rows[0].p95_error_mm, s.p95_error_mm);
    assert_eq!(rows[0].max_spread_mm, s.max_spread_mm);
    // The same trial seeds in every scene.
    let seeds = |d: &str| -> Vec<u64> { results(&dir.join(d)).iter().map(|r| r.seed).collect() };
    assert_eq!(seeds("glue_cell"), seeds("tip_led_cell"));
    assert_eq!(
        seeds("glue_cell"),
        (0..3).map(|i| trial_seed(77, i)).collect::<Vec<_>>()
    );
    // compare.csv: the header the issue names and a row per scene, as in each study's summary.
    let csv = std::fs::read_to_string(dir.join("compare.csv")).unwrap();
    let lines: Vec<&str> = csv.lines().collect();
    assert_eq!(
        lines[0],
        "scene,trials,p50_error_mm,p95_error_mm,max_error_mm,baseline_p95_error_mm,max_spread_mm"
    );
    assert_eq!(lines.len(), 3);
    for (line, row) in lines[1..].iter().zip(&rows) {
        let summary: serde_json::Value = serde_json::from_str(
            &std::fs::read_to_string(dir.join(&row.scene).join("summary.json")).unwrap(),
        )
        .unwrap();
        let cells: Vec<&str> = line.split(',').collect();
        assert_eq!(cells[0], row.scene);
        assert_eq!(cells[1], "3");
        for (cell, key) in cells[2..].iter().zip([
            "p50_error_mm",
            "p95_error_mm",
            "max_error_mm",
            "baseline_p95_error_mm",
            "max_spread_mm",
        ]) {
            let v: f64 = cell.parse().unwrap();
            assert!(
                // Written to 6 decimals (mm): within half a millionth of the summary's.
                (v - summary[key].as_f64().unwrap()).abs() <= 5e-7 + 1e-12,
                "{key}: {line}"
            );
        }
    }
    let png = image::open(dir.join("compare.png")).unwrap().to_rgb8();
    assert!(png.width() >= 480 && png.pixels().any(|p| p.0 != [255, 255, 255]));
    // Again without --resume: refused; with it, nothing runs and the table is the same.
    let again = run_compare(&compare_options(dir.clone(), 3), &|_, _, _| {}).unwrap_err();
    assert!(again.to_string().contains("--resume"), "{again}");
    let mut o = compare_options(dir.clone(), 3);
    o.resume = true;
    let runs = std::sync::atomic::AtomicUsize::new(0);
    let resumed = run_compare(&o, &|_, _, _| {
        runs.fetch_add(1, std::sync::atomic::Ordering::SeqCst);
    })
    .unwrap();
    assert_eq!(runs.into_inner(), 0);
    assert_eq!(resumed, rows);
    // Two shards merge into the whole comparison.
    let (s1, s2, merged) = (out("cmp-s1"), out("cmp-s2"), out("cmp-merged"));
    for (k, d) in [(1, &s1), (2, &s2)] {
        let mut o = compare_options(d.clone(), 3);
        o.shard = (k, 2);
        run_compare(&o, &|_, _, _| {}).unwrap();
    }
    let m = merge_comparisons(&[s1.clone(), s2.clone()], &merged).unwrap();
    let m: Vec<CompareRow> = m;
    assert_eq!(m, rows);
    assert_eq!(
        results(&merged.join("tip_led_cell")),
        results(&dir.join("tip_led_cell"))
    );
    for d in [dir, alone, s1, s2, merged] {
        let _ = std::fs::remove_dir_all(d);
    }
}

#[test]
fn a_bad_comparison_is_refused_before_anything_is_written() {
    let dir = out("compare-bad");
    let mut o = compare_options(dir.clone(), 2);
    o.scenes.truncate(1);
    let e = run_compare(&o, &|_, _, _| {}).unwrap_err().to_string();
    assert!(e.contains("at least two scenes"), "{e}");
    let mut o = compare_options(dir.clone(), 2);
    o.scenes.push(PathBuf::from("scenes/no_such_cell.toml"));
    let e = run_compare(&o, &|_, _, _| {}).unwrap_err().to_string();
    assert!(e.contains("no_such_cell.toml"), "{e}");
    let mut o = compare_options(dir.clone(), 2);
    o.scenes[1] = PathBuf::from("elsewhere/glue_cell.toml");
    let e = run_compare(&o, &|_, _, _| {}).unwrap_err().to_string();
    assert!(e.contains("two scenes are named `glue_cell`"), "{e}");
    assert!(!dir.exists(), "nothing is written for a bad comparison");
}

/// What the README claims of the third camera and of the near-tip LED with it, on six
/// placements (seed 5): the p95 and the spread of one target between trials come down from the
/// pair's, and the near-tip LED brings the p95 down further. Measured: p95 0.580 mm against
/// 1.932 mm (3.3×), largest spread 0.354 mm against 3.363 mm; with the near-tip LED p95
/// 0.460 mm (1.26× better than three cameras alone), spread 0.327 mm.
#[test]
fn a_third_camera_brings_the_error_and_the_spread_down() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let dir = out("compare-three");
    let mut o = compare_options(dir.clone(), 6);
    o.seed = 5;
    o.scenes = vec![
        root.join("scenes/paper_cell.toml"),
        root.join("scenes/three_camera_cell.toml"),
        root.join("scenes/three_camera_tip_led_cell.toml"),
    ];
    let rows = run_compare(&o, &|_, _, _| {}).unwrap();
    let (pair, three, three_tip) = (&rows[0], &rows[1], &rows[2]);
    assert_eq!(three.trials_failed, 0);
    assert!(three.p95_error_mm < 0.9, "{three:?}");
    assert!(
        pair.p95_error_mm / three.p95_error_mm > 2.2,
        "{pair:?} {three:?}"
    );
    assert!(three.max_spread_mm < 0.6, "{three:?}");
    assert_eq!(three_tip.trials_failed, 0);
    assert!(three_tip.p95_error_mm < 0.7, "{three_tip:?}");
    assert!(
        three.p95_error_mm / three_tip.p95_error_mm > 1.1,
        "{three:?} {three_tip:?}"
    );
    assert!(three_tip.max_spread_mm < 0.6, "{three_tip:?}");
    let _ = std::fs::remove_dir_all(dir);
}
