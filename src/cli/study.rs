//! `teachless study`: a precision study on the twin (Monte Carlo over fixture placements and
//! noise), and `teachless study merge` for the shards of one.
//!
//! Writes into `--out`: `trials.jsonl` (one line per trial, appended as each finishes, so an
//! interrupted study keeps its finished trials; `--resume` skips them), `summary.json` and
//! `summary.csv`, the pictures `error_histogram.png`, `fig5_top_view.png` and
//! `error_vs_step.png`, and `report.html`, a page of it all. A study can run as a batch array
//! on a cluster: job K of N runs
//! `teachless study --trials T --seed S --shard K/N --out shards/K`, and afterwards
//! `teachless study merge shards/* --out all` combines them (every trial's seed depends only on
//! the study's seed and its index, so the shards are independent).
//!
//! `teachless study compare --scenes A.toml B.toml …` runs the same study on each scene (the
//! same trial seeds) and writes `compare.csv`, `compare.json`, `compare.png` and `report.html` beside each
//! scene's study folder; `study merge` combines the shards of a comparison as of a study.

use std::path::PathBuf;

use anyhow::Context;

use crate::sim::SensorMode;
use crate::study::{
    is_comparison, merge_comparisons, merge_studies, run_compare, run_study, CompareOptions,
    CompareRow, StudyOptions, StudySummary, Sweep,
};

/// The twin's sensor for a study.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum StudySensor {
    /// Rendered frames and the detectors.
    Rendered,
    /// Projected truth plus matched noise.
    Analytic,
}

/// What a study runs with, in `study` and `study compare` alike.
#[derive(Debug, clap::Args)]
pub struct TrialArgs {
    /// Trials in the whole study (of each scene, in a comparison).
    #[arg(long, default_value_t = 20)]
    pub trials: usize,
    /// Worker threads (0: one per core; capped at the cores, as trials are CPU-bound).
    #[arg(long, default_value_t = 0)]
    pub jobs: usize,
    /// The study's seed (each trial's seed follows from it and the trial's index).
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// The twin's sensor.
    #[arg(long, value_enum, default_value_t = StudySensor::Analytic)]
    pub sensor: StudySensor,
    /// Run only shard K of N (`K/N`, 1-based): trials with index % N = K − 1.
    #[arg(long, default_value = "1/1")]
    pub shard: String,
    /// Add to the trials already in the output folder, skipping them.
    #[arg(long)]
    pub resume: bool,
}

/// Arguments of `teachless study`.
#[derive(Debug, clap::Args)]
#[command(args_conflicts_with_subcommands = true)]
pub struct StudyArgs {
    /// `merge`: combine shard folders; `compare`: compare scenes.
    #[command(subcommand)]
    pub command: Option<StudySubcommand>,
    /// Scene file.
    #[arg(long, default_value = "scenes/glue_cell.toml")]
    pub scene: PathBuf,
    /// The trials, seed, sensor, threads, shard and resume.
    #[command(flatten)]
    pub run: TrialArgs,
    /// Sweep a scene value, `KEY=LO..HI` (its dotted path, e.g. `teach.alpha=0.3..0.8`,
    /// `vibration.amplitude_px=0..0.3`, `teach.preplan_grid.0=3..6`); repeatable: each is
    /// swept alone over `--vary-steps` values, `--trials` trials each.
    #[arg(long)]
    pub vary: Vec<String>,
    /// Values per sweep.
    #[arg(long, default_value_t = 5)]
    pub vary_steps: usize,
    /// Also run every trial without refinement during the approach (the ablation).
    #[arg(long)]
    pub ablation: bool,
    /// Output folder.
    #[arg(long)]
    pub out: Option<PathBuf>,
}

/// `teachless study merge` and `teachless study compare`.
#[derive(Debug, clap::Subcommand)]
pub enum StudySubcommand {
    /// Combine the trials of shard folders into one study (or the shards of a comparison into
    /// one comparison).
    Merge {
        /// The shard folders (each with a trials.jsonl, or each a comparison's folder).
        #[arg(required = true)]
        dirs: Vec<PathBuf>,
        /// Where to write the merged trials and summary.
        #[arg(long)]
        out: PathBuf,
    },
    /// Run the same study (the same trial seeds: the same fixture placements and noise draws)
    /// on several scenes, and compare them: `compare.csv`, `compare.json`, `compare.png`, and
    /// each scene's study in a folder named for its file.
    Compare(CompareArgs),
}

/// Arguments of `teachless study compare`.
#[derive(Debug, clap::Args)]
pub struct CompareArgs {
    /// The scene files to compare (at least two, with different file names).
    #[arg(long, num_args = 2.., required = true)]
    pub scenes: Vec<PathBuf>,
    /// The trials, seed, sensor, threads, shard and resume of every scene's study.
    #[command(flatten)]
    pub run: TrialArgs,
    /// Output folder.
    #[arg(long)]
    pub out: PathBuf,
}

fn sensor_mode(s: StudySensor) -> SensorMode {
    match s {
        StudySensor::Rendered => SensorMode::Rendered,
        StudySensor::Analytic => SensorMode::Analytic,
    }
}

fn print_comparison(rows: &[CompareRow]) {
    // The scene column as wide as the longest label.
    let w = rows
        .iter()
        .map(|r| r.scene.chars().count())
        .fold(5, usize::max);
    println!(
        "{:<w$} {:>16} {:>8} {:>8} {:>8} {:>12} {:>10}",
        "scene", "trials", "p50 mm", "p95 mm", "max mm", "baseline p95", "spread mm"
    );
    for r in rows {
        let trials = if r.trials_failed > 0 {
            format!("{} ({} stopped)", r.trials, r.trials_failed)
        } else {
            r.trials.to_string()
        };
        println!(
            "{:<w$} {:>16} {:>8.3} {:>8.3} {:>8.3} {:>12.3} {:>10.3}",
            r.scene,
            trials,
            r.p50_error_mm,
            r.p95_error_mm,
            r.max_error_mm,
            r.baseline_p95_error_mm,
            r.max_spread_mm
        );
    }
    for r in rows.iter().filter(|r| !r.failures.is_empty()) {
        println!(
            "{}: stopped before they taught (the figures are over the others):",
            r.scene
        );
        for f in &r.failures {
            println!("  {f}");
        }
    }
}

/// The worker threads for `--jobs`, saying so when it is capped.
fn jobs_capped(asked: usize) -> usize {
    let jobs = crate::study::effective_jobs(asked);
    if asked > jobs {
        eprintln!(
            "note: --jobs {asked} capped at {jobs}, the threads this machine runs at once (trials are CPU-bound)"
        );
    }
    jobs
}

fn run_compare_command(args: CompareArgs) -> anyhow::Result<()> {
    let jobs = jobs_capped(args.run.jobs);
    let options = CompareOptions {
        scenes: args.scenes,
        trials: args.run.trials,
        jobs,
        seed: args.run.seed,
        sensor: sensor_mode(args.run.sensor),
        shard: parse_shard(&args.run.shard)?,
        resume: args.run.resume,
        out: args.out.clone(),
        interrupt: Some(crate::interrupt::install(
            "the comparison (running trials finish and are kept)",
        )),
    };
    let labels: Vec<String> = options
        .scenes
        .iter()
        .map(|s| s.display().to_string())
        .collect();
    let bar = indicatif::ProgressBar::new(0);
    bar.set_style(
        indicatif::ProgressStyle::with_template(
            "{msg} {bar:30} {pos}/{len} trials, {elapsed} elapsed, ETA {eta}",
        )
        .expect("a valid template"),
    );
    let n = labels.len();
    let rows = run_compare(&options, &|i, done, total| {
        bar.set_message(format!("scene {}/{n} {}", i + 1, labels[i]));
        bar.set_length(total as u64);
        bar.set_position(done as u64);
    });
    bar.finish_and_clear();
    let rows = rows?;
    print_comparison(&rows);
    println!("wrote {}", args.out.display());
    Ok(())
}

fn print_summary(s: &StudySummary) {
    println!(
        "{} trials: tip error p50 {:.3} mm, p95 {:.3} mm, max {:.3} mm; baseline p95 {:.3} mm; largest spread of one target {:.3} mm; {:.1} s",
        s.trials, s.p50_error_mm, s.p95_error_mm, s.max_error_mm, s.baseline_p95_error_mm, s.max_spread_mm, s.wall_s
    );
    println!("vision: {}", s.vision);
    if s.trials_failed > 0 {
        println!(
            "{} of {} trials stopped before they taught (the error figures are over the others):",
            s.trials_failed, s.trials
        );
        for f in &s.failures {
            println!("  {f}");
        }
    }
    if let Some(p) = s.no_refit_p95_error_mm {
        println!("ablation: without refinement during the approach, p95 {p:.3} mm");
    }
}

fn parse_shard(s: &str) -> anyhow::Result<(usize, usize)> {
    let (k, n) = s
        .split_once('/')
        .with_context(|| format!("--shard `{s}`: write it K/N, e.g. 2/8"))?;
    let k: usize = k
        .trim()
        .parse()
        .with_context(|| format!("--shard `{s}`: K is not a number"))?;
    let n: usize = n
        .trim()
        .parse()
        .with_context(|| format!("--shard `{s}`: N is not a number"))?;
    anyhow::ensure!(
        n >= 1 && (1..=n).contains(&k),
        "--shard `{s}`: needs 1 ≤ K ≤ N"
    );
    Ok((k, n))
}

/// Runs `teachless study`.
pub fn run(args: StudyArgs) -> anyhow::Result<()> {
    if let Some(StudySubcommand::Compare(c)) = args.command {
        return run_compare_command(c);
    }
    if let Some(StudySubcommand::Merge { dirs, out }) = args.command {
        if dirs.iter().any(|d| is_comparison(d)) {
            let rows = merge_comparisons(&dirs, &out)?;
            print_comparison(&rows);
            println!("wrote {}", out.display());
            return Ok(());
        }
        let s = merge_studies(&dirs, &out, &args.scene)?;
        print_summary(&s);
        println!("wrote {}", out.display());
        return Ok(());
    }
    let out = args.out.context("--out is required")?;
    let jobs = jobs_capped(args.run.jobs);
    let options = StudyOptions {
        scene: args.scene,
        trials: args.run.trials,
        jobs,
        seed: args.run.seed,
        sensor: sensor_mode(args.run.sensor),
        shard: parse_shard(&args.run.shard)?,
        resume: args.run.resume,
        vary: args
            .vary
            .iter()
            .map(|v| Sweep::parse(v))
            .collect::<crate::Result<_>>()?,
        vary_steps: args.vary_steps,
        ablation: args.ablation,
        out: out.clone(),
        interrupt: Some(crate::interrupt::install(
            "the study (running trials finish and are kept)",
        )),
    };
    let bar = indicatif::ProgressBar::new(0);
    bar.set_style(
        indicatif::ProgressStyle::with_template(
            "{bar:40} {pos}/{len} trials, {elapsed} elapsed, ETA {eta}",
        )
        .expect("a valid template"),
    );
    let s = run_study(&options, &|done, total| {
        bar.set_length(total as u64);
        bar.set_position(done as u64);
    });
    bar.finish_and_clear();
    let s = s?;
    print_summary(&s);
    println!("wrote {}", out.display());
    Ok(())
}
