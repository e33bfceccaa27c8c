//! A study's summary (`summary.json`, `summary.csv`): the errors of every target of every
//! plain trial pooled, the baseline's, the spread of each target between trials, the ablation;
//! and its pictures.

use std::collections::BTreeMap;
use std::path::Path;

use serde::Serialize;

use super::super::stats::percentile;
use super::sweep::{sweep_points, SweepPoint};
use super::trial::{TrialRecord, TrialTarget};
use crate::atomic_file::write_atomic;
use crate::error::Result;

/// A study's summary (`summary.json`).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct StudySummary {
    /// Trials summarised (those that stopped included).
    pub trials: usize,
    /// Trials that stopped before they taught (the engine's error); the error figures are
    /// over the others.
    pub trials_failed: usize,
    /// Each stopped trial: `trial N (seed S): why`.
    pub failures: Vec<String>,
    /// Median tool-tip error over all targets of all trials (mm).
    pub p50_error_mm: f64,
    /// 95th percentile (mm).
    pub p95_error_mm: f64,
    /// Largest (mm).
    pub max_error_mm: f64,
    /// The calibrated-once baseline's 95th percentile (mm).
    pub baseline_p95_error_mm: f64,
    /// The paper's figure: the largest distance between two realisations (trials) of the
    /// same target, the true tips in the true PF (mm).
    pub max_spread_mm: f64,
    /// Wall time of the run that wrote this summary (s); for a merge, the trials' own wall
    /// times added up.
    pub wall_s: f64,
    /// The ablation: the 95th percentile with no refinement during the approach (mm), if run.
    pub no_refit_p95_error_mm: Option<f64>,
    /// What the cameras saw over every trial, summed (bursts, misses, LED candidates refused).
    pub vision: crate::engine::VisionCounts,
    /// GROUND TRUTH: touches of the arm or tool with the cell over every trial (0 expected).
    pub collisions: usize,
    /// The least slack of any commanded move over every trial (mm; None: not recorded).
    pub least_slack_mm: Option<f64>,
    /// Per target: id, trials, p50, p95, max error, baseline p95, spread (mm).
    pub per_target: Vec<TargetSummary>,
}

/// One target across the trials (mm).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TargetSummary {
    /// The target's id.
    pub id: String,
    /// Trials that taught it.
    pub trials: usize,
    /// Median error (mm).
    pub p50_error_mm: f64,
    /// 95th percentile (mm).
    pub p95_error_mm: f64,
    /// Largest (mm).
    pub max_error_mm: f64,
    /// Baseline 95th percentile (mm).
    pub baseline_p95_error_mm: f64,
    /// Largest distance between two trials' true tips (mm).
    pub spread_mm: f64,
}

/// One value of every target of every record, pooled.
pub(crate) fn pooled<'a>(
    records: impl IntoIterator<Item = &'a TrialRecord>,
    value: impl Fn(&TrialTarget) -> f64,
) -> Vec<f64> {
    records
        .into_iter()
        .flat_map(|r| r.targets.iter().map(&value))
        .collect()
}

/// The trials on the scene as it is (no sweep, no ablation).
pub(crate) fn plain_trials(records: &[TrialRecord]) -> Vec<TrialRecord> {
    records
        .iter()
        .filter(|r| r.vary.is_none() && r.variant.is_none())
        .cloned()
        .collect()
}

/// Summarises trial records: every target of every record given is pooled once, as given (no
/// sorting, no de-duplication: callers pass each trial once, the plain trials for a study's
/// headline figures).
pub fn summarise(records: &[TrialRecord], wall_s: f64) -> StudySummary {
    let mut by_target: BTreeMap<&str, Vec<&TrialTarget>> = BTreeMap::new();
    for r in records {
        for t in &r.targets {
            by_target.entry(&t.id).or_default().push(t);
        }
    }
    let all = pooled(records, |t| t.error_mm);
    let base = pooled(records, |t| t.baseline_error_mm);
    let per_target: Vec<TargetSummary> = by_target
        .iter()
        .map(|(id, ts)| {
            let e: Vec<f64> = ts.iter().map(|t| t.error_mm).collect();
            let b: Vec<f64> = ts.iter().map(|t| t.baseline_error_mm).collect();
            let mut spread: f64 = 0.0;
            for (i, a) in ts.iter().enumerate() {
                for b in &ts[i + 1..] {
                    let d = (0..3)
                        .map(|k| (a.true_tip_pf_mm[k] - b.true_tip_pf_mm[k]).powi(2))
                        .sum::<f64>()
                        .sqrt();
                    spread = spread.max(d);
                }
            }
            TargetSummary {
                id: id.to_string(),
                trials: ts.len(),
                p50_error_mm: percentile(&e, 50.0),
                p95_error_mm: percentile(&e, 95.0),
                max_error_mm: e.iter().copied().fold(f64::NAN, f64::max),
                baseline_p95_error_mm: percentile(&b, 95.0),
                spread_mm: spread,
            }
        })
        .collect();
    StudySummary {
        trials: records.len(),
        trials_failed: records.iter().filter(|r| r.failed.is_some()).count(),
        failures: records
            .iter()
            .filter_map(|r| {
                r.failed
                    .as_ref()
                    .map(|f| format!("trial {} (seed {}): {f}", r.trial, r.seed))
            })
            .collect(),
        p50_error_mm: percentile(&all, 50.0),
        p95_error_mm: percentile(&all, 95.0),
        max_error_mm: all.iter().copied().fold(f64::NAN, f64::max),
        baseline_p95_error_mm: percentile(&base, 95.0),
        max_spread_mm: per_target.iter().map(|t| t.spread_mm).fold(0.0, f64::max),
        wall_s,
        no_refit_p95_error_mm: None,
        vision: records
            .iter()
            .fold(crate::engine::VisionCounts::default(), |mut v, r| {
                v.add(&r.vision);
                v
            }),
        collisions: records.iter().map(|r| r.collisions).sum(),
        least_slack_mm: records
            .iter()
            .filter_map(|r| r.least_slack_mm)
            .reduce(f64::min),
        per_target,
    }
}

/// The summary as CSV: one row per target, then one for all.
pub fn summary_csv(s: &StudySummary) -> String {
    let mut out = String::from(
        "target,trials,p50_error_mm,p95_error_mm,max_error_mm,baseline_p95_error_mm,spread_mm\n",
    );
    for t in &s.per_target {
        out += &format!(
            "{},{},{:.6},{:.6},{:.6},{:.6},{:.6}\n",
            t.id,
            t.trials,
            t.p50_error_mm,
            t.p95_error_mm,
            t.max_error_mm,
            t.baseline_p95_error_mm,
            t.spread_mm
        );
    }
    out += &format!(
        "all,{},{:.6},{:.6},{:.6},{:.6},{:.6}\n",
        s.trials,
        s.p50_error_mm,
        s.p95_error_mm,
        s.max_error_mm,
        s.baseline_p95_error_mm,
        s.max_spread_mm
    );
    out
}

/// Writes `summary.json` and `summary.csv` for `records` into `dir` (atomically).
pub fn write_summary(dir: &Path, records: &[TrialRecord], wall_s: f64) -> Result<StudySummary> {
    let plain = plain_trials(records);
    let mut s = summarise(&plain, wall_s);
    let no_refit = pooled(
        records
            .iter()
            .filter(|r| r.variant.as_deref() == Some("no_refit")),
        |t| t.error_mm,
    );
    if !no_refit.is_empty() {
        s.no_refit_p95_error_mm = Some(percentile(&no_refit, 95.0));
    }
    let points = sweep_points(records);
    if !points.is_empty() {
        let mut csv = String::from(
            "key,value,trials,trials_failed,p50_error_mm,p95_error_mm,baseline_p95_error_mm\n",
        );
        for p in &points {
            csv += &format!(
                "{},{},{},{},{:.6},{:.6},{:.6}\n",
                p.key,
                p.value,
                p.trials,
                p.trials_failed,
                p.p50_error_mm,
                p.p95_error_mm,
                p.baseline_p95_error_mm
            );
        }
        write_atomic(&dir.join("sweeps.csv"), csv.as_bytes())?;
    }
    let json = serde_json::to_string_pretty(&s).expect("summary serialises");
    write_atomic(&dir.join("summary.json"), json.as_bytes())?;
    write_atomic(&dir.join("summary.csv"), summary_csv(&s).as_bytes())?;
    Ok(s)
}

/// Writes `error_histogram.png`, `error_vs_step.png` and `fig5_top_view.png` of `trials`
/// into `dir` (see [`super::super::plots`]), against the expected path and targets; a
/// study's plain trials, or a rehearsal's one run.
pub(crate) fn write_trial_plots(
    dir: &Path,
    trials: &[TrialRecord],
    ideal: &super::super::path_deviation::IdealPath,
    targets: &[crate::engine::Target],
) -> Result<()> {
    let targets_pf_mm: Vec<(String, [f64; 3])> = targets
        .iter()
        .map(|t| (t.id.clone(), t.position_pf_m.map(|x| x * 1e3)))
        .collect();
    super::super::plots::error_histograms(trials, &dir.join("error_histogram.png"))?;
    super::super::plots::error_vs_step(trials, &dir.join("error_vs_step.png"))?;
    super::super::plots::fig5_top_view(
        trials,
        ideal,
        &targets_pf_mm,
        20.0,
        &dir.join("fig5_top_view.png"),
    )
}

/// Writes the study's pictures into `dir`: `error_histogram.png` and `fig5_top_view.png`
/// (see [`super::plots`]), the expected path and targets from `scene`.
pub fn write_plots(dir: &Path, records: &[TrialRecord], scene: &Path) -> Result<()> {
    let scene = crate::sim::Scene::load(scene)?;
    let ideal = super::super::path_deviation::ideal_tip_path(&scene)?;
    write_trial_plots(dir, &plain_trials(records), &ideal, &scene.teach_targets()?)?;
    let points = sweep_points(records);
    let mut keys: Vec<&str> = points.iter().map(|p| p.key.as_str()).collect();
    keys.dedup();
    for key in keys {
        let pts: Vec<&SweepPoint> = points.iter().filter(|p| p.key == key).collect();
        let file = format!("vary_{}.png", key.replace('.', "_"));
        super::super::plots::sweep_plot(key, &pts, &dir.join(file))?;
    }
    Ok(())
}
