//! Precision studies: many trials of the whole method on the twin, each with its own fixture
//! placement and noise realisation drawn from its own seed, run in parallel and written as
//! they finish, so that a study can be interrupted, resumed, split into shards on a cluster
//! and merged.
//!
//! A trial is a rehearsal without the operator's fixture move: preplan → detection → teach →
//! repeat (and the same path with straight moves for the drawn-path comparison). Its seed is
//! `trial_seed(study_seed, index)`, so any trial can be re-run alone (`teachless rehearse
//! --seed`) and the result does not depend on which shard or thread ran it.

mod merge;
mod summary;
mod sweep;
mod trial;

use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Instant;

use rayon::prelude::*;

use crate::atomic_file::write_atomic;
use crate::error::{Error, Result};
use crate::sim::SensorMode;
pub use merge::merge_studies;
pub(crate) use summary::{plain_trials, pooled, write_trial_plots};
pub use summary::{
    summarise, summary_csv, write_plots, write_summary, StudySummary, TargetSummary,
};
pub use sweep::{sweep_points, Sweep, SweepPoint};
use trial::jsonl;
pub use trial::{read_trials, run_trial, trial_seed, TrialRecord, TrialTarget, VaryValue};

/// What a study runs.
#[derive(Debug, Clone)]
pub struct StudyOptions {
    /// The scene.
    pub scene: PathBuf,
    /// Trials in the whole study.
    pub trials: usize,
    /// Worker threads (0: one per core).
    pub jobs: usize,
    /// The study's seed.
    pub seed: u64,
    /// Rendered or analytic.
    pub sensor: SensorMode,
    /// This run's shard `(k, n)`: trials with `index % n == k - 1` (1-based k).
    pub shard: (usize, usize),
    /// Skip trials already in the output's `trials.jsonl`.
    pub resume: bool,
    /// Scene values to sweep, one at a time, each over `vary_steps` values.
    pub vary: Vec<Sweep>,
    /// Values per sweep.
    pub vary_steps: usize,
    /// Also run every trial without refinement during the approach (the ablation; the
    /// calibrated-once baseline is in every trial already).
    pub ablation: bool,
    /// The output folder.
    pub out: PathBuf,
    /// When set (by Ctrl-C, see [`crate::interrupt`]), no further trial starts; the running
    /// ones finish and are kept, and the study ends with [`Error::Interrupted`]. None: never.
    pub interrupt: Option<Arc<AtomicBool>>,
}

/// Runs a study (or this run's shard of it): the trials not yet in `trials.jsonl` (with
/// `resume`) in parallel, each appended to it as it finishes; then the summary of every trial
/// in the file. `progress(done, total)` is called after each trial.
pub fn run_study(
    options: &StudyOptions,
    progress: &(dyn Fn(usize, usize) + Sync),
) -> Result<StudySummary> {
    let (k, n) = options.shard;
    if n == 0 || k == 0 || k > n {
        return Err(Error::InvalidArgument {
            name: "shard".into(),
            message: format!("{k}/{n}: needs 1 ≤ K ≤ N"),
        });
    }
    if options.trials == 0 {
        return Err(Error::InvalidArgument {
            name: "trials".into(),
            message: "must be at least 1".into(),
        });
    }
    if !options.vary.is_empty() && options.vary_steps == 0 {
        return Err(Error::InvalidArgument {
            name: "vary-steps".into(),
            message: "is 0: a sweep needs at least one value".into(),
        });
    }
    for (i, sweep) in options.vary.iter().enumerate() {
        if options.vary[..i].iter().any(|o| o.key == sweep.key) {
            return Err(Error::InvalidArgument {
                name: "vary".into(),
                message: format!("`{}` is swept twice: give each key once", sweep.key),
            });
        }
    }
    let in_shard = (0..options.trials).filter(|i| i % n == k - 1).count();
    if in_shard == 0 {
        return Err(Error::InvalidArgument {
            name: "shard".into(),
            message: format!(
                "{k}/{n} holds no trial of {}: use at most {} shards",
                options.trials, options.trials
            ),
        });
    }
    // The scene and every swept value must make a valid scene before anything is written.
    crate::sim::Scene::load(&options.scene)?;
    for sweep in &options.vary {
        for j in 0..options.vary_steps {
            crate::sim::Scene::load_with(
                &options.scene,
                &[(sweep.key.clone(), sweep.value(j, options.vary_steps))],
            )?;
        }
    }
    let io = |source, path: &Path| Error::Io {
        path: path.to_path_buf(),
        source,
    };
    std::fs::create_dir_all(&options.out).map_err(|e| io(e, &options.out))?;
    let path = options.out.join("trials.jsonl");
    let existing = unique_records(read_trials(&path)?, &path)?;
    if !existing.is_empty() && !options.resume {
        return Err(Error::InvalidArgument {
            name: "out".into(),
            message: format!(
                "{} already holds {} trials: pass --resume to add to them, or another --out",
                path.display(),
                existing.len()
            ),
        });
    }
    let seed_of = |g: usize| trial_seed(options.seed, g % options.trials);
    let vary_of = |g: usize| -> Option<VaryValue> {
        let j = g.checked_sub(options.trials)? / options.trials;
        let sweep = options.vary.get(j / options.vary_steps.max(1))?;
        Some(VaryValue {
            key: sweep.key.clone(),
            value: sweep.value(j % options.vary_steps.max(1), options.vary_steps),
        })
    };
    let swept = options.trials * (1 + options.vary.len() * options.vary_steps);
    let total = swept + if options.ablation { options.trials } else { 0 };
    let variant_of = |g: usize| (g >= swept).then(|| "no_refit".to_string());
    check_same_study(
        &existing,
        &path,
        options,
        total,
        &seed_of,
        &vary_of,
        &variant_of,
    )?;
    // Rewrite the file without a cut-short last line before appending.
    write_atomic(&path, jsonl(&existing).as_bytes())?;
    let done: std::collections::HashSet<usize> = existing.iter().map(|r| r.trial).collect();
    let todo: Vec<usize> = (0..total)
        .filter(|i| i % n == k - 1 && !done.contains(i))
        .collect();
    let file = std::sync::Mutex::new(
        std::fs::OpenOptions::new()
            .append(true)
            .open(&path)
            .map_err(|e| io(e, &path))?,
    );
    let count = std::sync::atomic::AtomicUsize::new(0);
    // Trials are CPU-bound: more threads than cores add only memory and contention (100 000
    // threads once exhausted the machine before the first trial ran), so --jobs is capped at
    // the machine's parallelism.
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(effective_jobs(options.jobs))
        .build()
        .map_err(|e| Error::Output {
            what: format!("starting {} worker threads", effective_jobs(options.jobs)),
            message: e.to_string(),
        })?;
    let started = Instant::now();
    let stopped = || {
        options
            .interrupt
            .as_ref()
            .is_some_and(|f| f.load(Ordering::SeqCst))
    };
    let results: Vec<Result<Option<TrialRecord>>> = pool.install(|| {
        todo.par_iter()
            .map(|&i| {
                if stopped() {
                    return Ok(None);
                }
                let r = run_trial(
                    &options.scene,
                    options.sensor,
                    i,
                    seed_of(i),
                    vary_of(i),
                    variant_of(i),
                )?;
                let mut line = serde_json::to_string(&r).expect("record serialises");
                line.push('\n');
                {
                    // A worker that panicked holding the file leaves it whole line by line.
                    let mut f = file.lock().unwrap_or_else(|e| e.into_inner());
                    f.write_all(line.as_bytes())
                        .and_then(|_| f.flush())
                        .map_err(|e| io(e, &path))?;
                }
                let c = count.fetch_add(1, std::sync::atomic::Ordering::SeqCst) + 1;
                progress(c, todo.len());
                Ok(Some(r))
            })
            .collect()
    });
    let ran = results.into_iter().collect::<Result<Vec<_>>>()?;
    let mut all = read_trials(&path)?;
    all.sort_by_key(|r| r.trial);
    let wall = started.elapsed().as_secs_f64();
    if ran.iter().any(Option::is_none) {
        return Err(Error::Interrupted {
            what: "study".into(),
            message: format!(
                "{} trials of {} are in {} (this run finished {}); run again with --resume for the rest",
                all.len(),
                (0..total).filter(|i| i % n == k - 1).count(),
                path.display(),
                ran.iter().flatten().count()
            ),
        });
    }
    let summary = write_summary(&options.out, &all, wall)?;
    write_plots(&options.out, &all, &options.scene)?;
    crate::study::html_report::write_study_page(
        &options.out,
        &summary,
        &options.scene,
        Some(options.seed),
        options.sensor.name(),
    )?;
    Ok(summary)
}

/// Refuses to resume into `path` if any of its records is of another study: another scene (its
/// digest), sensor, seed, trial count, sweep or ablation, saying which.
fn check_same_study(
    existing: &[TrialRecord],
    path: &Path,
    options: &StudyOptions,
    total: usize,
    seed_of: &dyn Fn(usize) -> u64,
    vary_of: &dyn Fn(usize) -> Option<VaryValue>,
    variant_of: &dyn Fn(usize) -> Option<String>,
) -> Result<()> {
    let digest = crate::sim::Scene::digest(&options.scene)?;
    let refuse = |r: &TrialRecord, why: String| Error::InvalidArgument {
        name: "resume".into(),
        message: format!(
            "trial {} in {} {why}: it is of another study; use another --out",
            r.trial,
            path.display()
        ),
    };
    for r in existing {
        if let Some(d) = r.scene_digest.as_ref().filter(|d| **d != digest) {
            return Err(refuse(
                r,
                format!(
                    "was run on another scene (digest {d}; {} is {digest}, counting its design and the files they name)",
                    options.scene.display()
                ),
            ));
        }
        if let Some(s) = r.sensor.as_ref().filter(|s| *s != options.sensor.name()) {
            return Err(refuse(
                r,
                format!("was run with --sensor {s}, not {}", options.sensor.name()),
            ));
        }
        if r.trial >= total {
            return Err(refuse(
                r,
                format!(
                    "is beyond this study's {total} runs (--trials {} with its sweeps and ablation): it was run with more --trials or another sweep",
                    options.trials
                ),
            ));
        }
        if r.seed != seed_of(r.trial) {
            return Err(refuse(
                r,
                format!(
                    "has seed {}, not {} (another --seed or --trials)",
                    r.seed,
                    seed_of(r.trial)
                ),
            ));
        }
        if r.vary != vary_of(r.trial) || r.variant != variant_of(r.trial) {
            let show = |v: &Option<VaryValue>, a: &Option<String>| match (v, a) {
                (Some(v), _) => format!("{} = {}", v.key, v.value),
                (None, Some(a)) => format!("the {a} ablation"),
                (None, None) => "the scene as it is".to_string(),
            };
            return Err(refuse(
                r,
                format!(
                    "ran {}, where this study runs {} (another --vary, --vary-steps, --trials or --ablation)",
                    show(&r.vary, &r.variant),
                    show(&vary_of(r.trial), &variant_of(r.trial))
                ),
            ));
        }
    }
    Ok(())
}

/// The worker threads a study uses for `jobs` (0: one per core): never more than the machine
/// runs at once (`std::thread::available_parallelism`).
pub fn effective_jobs(jobs: usize) -> usize {
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    if jobs == 0 {
        cores
    } else {
        jobs.min(cores)
    }
}

/// The records of `trials.jsonl` with a record repeated word for word kept once (a line
/// duplicated by hand or by a tool); two different records of one trial, sweep value and
/// variant are an error naming the trial.
fn unique_records(records: Vec<TrialRecord>, path: &Path) -> Result<Vec<TrialRecord>> {
    let mut out: Vec<TrialRecord> = Vec::with_capacity(records.len());
    for r in records {
        let same =
            |o: &TrialRecord| o.trial == r.trial && o.vary == r.vary && o.variant == r.variant;
        match out.iter().find(|o| same(o)) {
            None => out.push(r),
            Some(o) if o.seed == r.seed && o.targets == r.targets => {}
            Some(_) => {
                return Err(Error::Parse {
                    path: path.to_path_buf(),
                    line: 0,
                    message: format!("trial {} appears twice with different results", r.trial),
                })
            }
        }
    }
    Ok(out)
}
