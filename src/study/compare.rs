//! Comparing cell designs (`teachless study compare`): the same study — the same trial seeds,
//! so the same fixture placements and noise draws wherever a scene draws them alike — run on
//! each of several scenes, and one table and one picture of what each design achieves.
//!
//! Each scene's study goes into its own folder of the output, named for the scene's file stem
//! (`DIR/glue_cell/trials.jsonl`, …), with everything `study` writes there; `--resume` and
//! `--shard` act on each of them as they do on a study. The output's own files:
//! `compare.csv` (one row per scene), `compare.json` (the same rows, with each scene's path
//! and its stopped trials; it also names the scenes, so that `study merge` can combine the
//! shards of a comparison) and `compare.png` (the error distributions side by side).

use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;
use std::sync::Arc;

use serde::{Deserialize, Serialize};

use super::monte_carlo::{
    merge_studies, plain_trials, pooled, read_trials, run_study, StudyOptions, StudySummary,
};
use crate::atomic_file::write_atomic;
use crate::error::{Error, Result};
use crate::sim::SensorMode;

/// What a comparison runs: one study per scene, all with the same trials and seed.
#[derive(Debug, Clone)]
pub struct CompareOptions {
    /// The scenes, in the order of the table (at least two, with different file stems).
    pub scenes: Vec<PathBuf>,
    /// Trials per scene.
    pub trials: usize,
    /// Worker threads (0: one per core).
    pub jobs: usize,
    /// The seed of every scene's study.
    pub seed: u64,
    /// Rendered or analytic.
    pub sensor: SensorMode,
    /// This run's shard `(k, n)` of every scene's study (1-based k).
    pub shard: (usize, usize),
    /// Add to the trials already in the output, skipping them.
    pub resume: bool,
    /// The output folder.
    pub out: PathBuf,
    /// Set by Ctrl-C: the running trials finish and are kept, and the comparison ends.
    pub interrupt: Option<Arc<AtomicBool>>,
}

/// One scene of a comparison: a row of `compare.csv` (errors in mm, over the trials that
/// taught; pooled over every target of every trial, as a study's summary).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CompareRow {
    /// The scene's label: its file stem, and its study's folder in the output.
    pub scene: String,
    /// The scene file, as given.
    pub path: PathBuf,
    /// Trials run (the stopped ones included).
    pub trials: usize,
    /// Trials that stopped before they taught.
    pub trials_failed: usize,
    /// Median tool-tip error (mm).
    pub p50_error_mm: f64,
    /// 95th percentile of the tool-tip error (mm).
    pub p95_error_mm: f64,
    /// Largest tool-tip error (mm).
    pub max_error_mm: f64,
    /// The calibrated-once baseline's 95th percentile (mm).
    pub baseline_p95_error_mm: f64,
    /// The largest distance between two trials' true tips of one target (mm).
    pub max_spread_mm: f64,
    /// Each stopped trial: `trial N (seed S): why`.
    pub failures: Vec<String>,
}

/// `compare.json`: the rows, and what was compared.
#[derive(Debug, Clone, Serialize)]
struct CompareFile {
    seed: u64,
    trials: usize,
    sensor: String,
    rows: Vec<CompareRow>,
}

/// What `study merge` reads of a shard's `compare.json`: what was compared (the figures are
/// recomputed from the trials, and may be NaN, written as null, where no trial taught).
#[derive(Debug, Clone, Deserialize)]
struct CompareHeader {
    seed: u64,
    trials: usize,
    sensor: String,
    rows: Vec<SceneRef>,
}

/// A scene of a comparison: its label and file.
#[derive(Debug, Clone, PartialEq, Deserialize)]
struct SceneRef {
    scene: String,
    path: PathBuf,
}

impl CompareRow {
    fn new(label: &str, path: &Path, s: &StudySummary) -> CompareRow {
        CompareRow {
            scene: label.to_string(),
            path: path.to_path_buf(),
            trials: s.trials,
            trials_failed: s.trials_failed,
            p50_error_mm: s.p50_error_mm,
            p95_error_mm: s.p95_error_mm,
            max_error_mm: s.max_error_mm,
            baseline_p95_error_mm: s.baseline_p95_error_mm,
            max_spread_mm: s.max_spread_mm,
            failures: s.failures.clone(),
        }
    }
}

/// The label of each scene (its file stem), refusing two scenes with one stem or fewer than
/// two scenes.
fn labels(scenes: &[PathBuf]) -> Result<Vec<String>> {
    let bad = |message: String| Error::InvalidArgument {
        name: "scenes".into(),
        message,
    };
    if scenes.len() < 2 {
        return Err(bad(format!(
            "{} given: a comparison needs at least two scenes",
            scenes.len()
        )));
    }
    let mut out: Vec<String> = Vec::new();
    for s in scenes {
        let label = s
            .file_stem()
            .and_then(|f| f.to_str())
            .filter(|f| !f.is_empty())
            .ok_or_else(|| bad(format!("`{}` has no file name", s.display())))?
            .to_string();
        if out.contains(&label) {
            return Err(bad(format!(
                "two scenes are named `{label}`: each scene's study goes into a folder named for its file, so give the files different names"
            )));
        }
        out.push(label);
    }
    Ok(out)
}

/// Runs a comparison (or this run's shard of it): each scene's study in turn, into
/// `out/<scene stem>`, then `compare.csv`, `compare.json` and `compare.png` over what the
/// output holds. Every scene is loaded before any trial runs, so a bad one is found at once.
/// `progress(scene index, done, total)` is called after each trial.
pub fn run_compare(
    options: &CompareOptions,
    progress: &(dyn Fn(usize, usize, usize) + Sync),
) -> Result<Vec<CompareRow>> {
    let labels = labels(&options.scenes)?;
    for s in &options.scenes {
        crate::sim::Scene::load(s)?;
    }
    let mut rows = Vec::with_capacity(labels.len());
    for (i, (scene, label)) in options.scenes.iter().zip(&labels).enumerate() {
        let study = StudyOptions {
            scene: scene.clone(),
            trials: options.trials,
            jobs: options.jobs,
            seed: options.seed,
            sensor: options.sensor,
            shard: options.shard,
            resume: options.resume,
            vary: Vec::new(),
            vary_steps: 0,
            ablation: false,
            out: options.out.join(label),
            interrupt: options.interrupt.clone(),
        };
        let s = run_study(&study, &|done, total| progress(i, done, total))?;
        rows.push(CompareRow::new(label, scene, &s));
    }
    let file = CompareFile {
        seed: options.seed,
        trials: options.trials,
        sensor: options.sensor.name().to_string(),
        rows,
    };
    write_compare(&options.out, &file)?;
    Ok(file.rows)
}

/// Whether `dir` holds a comparison (its `compare.json`), not a single study.
pub fn is_comparison(dir: &Path) -> bool {
    dir.join("compare.json").is_file()
}

/// Merges the shards of a comparison (each a folder a `study compare --shard` wrote) into
/// `out`: each scene's studies merged as `study merge` does, then the comparison's files.
pub fn merge_comparisons(dirs: &[PathBuf], out: &Path) -> Result<Vec<CompareRow>> {
    let mut first: Option<CompareHeader> = None;
    for d in dirs {
        let file = read_compare(d)?;
        if let Some(f) = &first {
            let names =
                |c: &CompareHeader| c.rows.iter().map(|r| r.scene.clone()).collect::<Vec<_>>();
            if names(f) != names(&file)
                || f.seed != file.seed
                || f.trials != file.trials
                || f.sensor != file.sensor
            {
                return Err(Error::InvalidArgument {
                    name: "merge".into(),
                    message: format!(
                        "{} compares {:?} ({} sensor, seed {}, {} trials) and {} {:?} ({} sensor, seed {}, {} trials): shards of different comparisons",
                        dirs[0].display(),
                        names(f),
                        f.sensor,
                        f.seed,
                        f.trials,
                        d.display(),
                        names(&file),
                        file.sensor,
                        file.seed,
                        file.trials
                    ),
                });
            }
        } else {
            first = Some(file);
        }
    }
    let header = first.ok_or_else(|| Error::InvalidArgument {
        name: "merge".into(),
        message: "no folders given".into(),
    })?;
    let mut rows = Vec::with_capacity(header.rows.len());
    for r in &header.rows {
        let shards: Vec<PathBuf> = dirs.iter().map(|d| d.join(&r.scene)).collect();
        let s = merge_studies(&shards, &out.join(&r.scene), &r.path)?;
        rows.push(CompareRow::new(&r.scene, &r.path, &s));
    }
    let file = CompareFile {
        seed: header.seed,
        trials: header.trials,
        sensor: header.sensor,
        rows,
    };
    write_compare(out, &file)?;
    Ok(file.rows)
}

fn read_compare(dir: &Path) -> Result<CompareHeader> {
    let path = dir.join("compare.json");
    let text = crate::error::read_text(&path)?;
    serde_json::from_str(&text).map_err(|e| Error::Parse {
        path: path.clone(),
        line: e.line(),
        message: format!("not a comparison's compare.json: {e}"),
    })
}

/// `compare.csv`: a header and one row per scene (mm).
pub fn compare_csv(rows: &[CompareRow]) -> String {
    let mut s = String::from(
        "scene,trials,p50_error_mm,p95_error_mm,max_error_mm,baseline_p95_error_mm,max_spread_mm\n",
    );
    for r in rows {
        s.push_str(&format!(
            "{},{},{:.6},{:.6},{:.6},{:.6},{:.6}\n",
            r.scene,
            r.trials,
            r.p50_error_mm,
            r.p95_error_mm,
            r.max_error_mm,
            r.baseline_p95_error_mm,
            r.max_spread_mm
        ));
    }
    s
}

/// Writes `compare.csv`, `compare.json` and `compare.png` into `out`, the picture from the
/// plain trials in each scene's folder (pooled as the scene's summary pools them).
fn write_compare(out: &Path, file: &CompareFile) -> Result<()> {
    let mut columns = Vec::with_capacity(file.rows.len());
    for r in &file.rows {
        let records = read_trials(&out.join(&r.scene).join("trials.jsonl"))?;
        columns.push(super::plots::Distribution {
            label: r.scene.clone(),
            errors_mm: pooled(&plain_trials(&records), |t| t.error_mm),
            baseline_p95_mm: r.baseline_p95_error_mm,
        });
    }
    super::plots::compare_plot(&columns, &out.join("compare.png"))?;
    write_atomic(&out.join("compare.csv"), compare_csv(&file.rows).as_bytes())?;
    let json = serde_json::to_string_pretty(file).expect("the comparison serialises");
    write_atomic(&out.join("compare.json"), json.as_bytes())?;
    super::html_report::write_compare_page(out, &file.rows, Some(file.seed), &file.sensor)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn scenes_are_labelled_by_their_file_stems_and_a_repeated_stem_is_refused() {
        let p = |s: &str| PathBuf::from(s);
        assert_eq!(
            labels(&[p("scenes/glue_cell.toml"), p("other/tip_led.toml")]).unwrap(),
            ["glue_cell", "tip_led"]
        );
        let e = labels(&[p("a/x.toml"), p("b/x.toml")])
            .unwrap_err()
            .to_string();
        assert!(e.contains("two scenes are named `x`"), "{e}");
        let e = labels(&[p("a/x.toml")]).unwrap_err().to_string();
        assert!(e.contains("at least two scenes"), "{e}");
    }

    #[test]
    fn the_table_has_the_columns_the_issue_names_in_their_order() {
        let row = CompareRow {
            scene: "glue_cell".into(),
            path: "scenes/glue_cell.toml".into(),
            trials: 3,
            trials_failed: 0,
            p50_error_mm: 0.5,
            p95_error_mm: 1.0,
            max_error_mm: 1.25,
            baseline_p95_error_mm: 2.0,
            max_spread_mm: 1.5,
            failures: vec![],
        };
        assert_eq!(
            compare_csv(&[row]),
            "scene,trials,p50_error_mm,p95_error_mm,max_error_mm,baseline_p95_error_mm,max_spread_mm\n\
             glue_cell,3,0.500000,1.000000,1.250000,2.000000,1.500000\n"
        );
    }
}
