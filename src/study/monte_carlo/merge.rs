//! Merging the shards of a study run on a cluster (`teachless study merge`).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use super::summary::{write_plots, write_summary, StudySummary};
use super::trial::{jsonl, read_trials, TrialRecord};
use crate::atomic_file::write_atomic;
use crate::error::{Error, Result};

/// A record's identity in a study: its trial, and the sweep value or variant it ran with.
type RecordKey = (usize, Option<(String, u64)>, Option<String>);

fn record_key(r: &TrialRecord) -> RecordKey {
    (
        r.trial,
        r.vary.as_ref().map(|v| (v.key.clone(), v.value.to_bits())),
        r.variant.clone(),
    )
}

/// Merges the `trials.jsonl` of shard folders into `out`: every record once (a trial with its
/// sweep value or variant; one found in two folders must have the same seed, else the shards
/// are of different studies), then the summary and the pictures (`scene`: the study's).
pub fn merge_studies(dirs: &[PathBuf], out: &Path, scene: &Path) -> Result<StudySummary> {
    let mut by_trial: BTreeMap<RecordKey, TrialRecord> = BTreeMap::new();
    for d in dirs {
        let file = d.join("trials.jsonl");
        if !file.is_file() {
            return Err(Error::InvalidArgument {
                name: "merge".into(),
                message: format!("{} has no trials.jsonl: not a study folder", d.display()),
            });
        }
        for r in read_trials(&file)? {
            if let Some(prev) = by_trial.get(&record_key(&r)) {
                if prev.seed != r.seed {
                    return Err(Error::InvalidArgument {
                        name: "merge".into(),
                        message: format!(
                            "trial {} appears with two seeds ({} and {}): shards of different studies?",
                            r.trial, prev.seed, r.seed
                        ),
                    });
                }
                continue;
            }
            by_trial.insert(record_key(&r), r);
        }
    }
    if by_trial.is_empty() {
        return Err(Error::InvalidArgument {
            name: "merge".into(),
            message: "no trials found in the given folders".into(),
        });
    }
    let records: Vec<TrialRecord> = by_trial.into_values().collect();
    for (what, of) in [
        (
            "scene (digest)",
            (|r: &TrialRecord| r.scene_digest.clone()) as fn(&TrialRecord) -> Option<String>,
        ),
        ("sensor", |r: &TrialRecord| r.sensor.clone()),
    ] {
        let mut seen = records.iter().filter_map(|r| of(r).map(|v| (r.trial, v)));
        if let Some((t0, first)) = seen.next() {
            if let Some((t, other)) = seen.find(|(_, v)| *v != first) {
                return Err(Error::InvalidArgument {
                    name: "merge".into(),
                    message: format!(
                        "trials {t0} and {t} were run with another {what} ({first} and {other}): shards of different studies"
                    ),
                });
            }
        }
    }
    std::fs::create_dir_all(out).map_err(|source| Error::Io {
        path: out.to_path_buf(),
        source,
    })?;
    write_atomic(&out.join("trials.jsonl"), jsonl(&records).as_bytes())?;
    let wall: f64 = records.iter().map(|r| r.wall_s).sum();
    let summary = write_summary(out, &records, wall)?;
    write_plots(out, &records, scene)?;
    let sensor = records
        .iter()
        .find_map(|r| r.sensor.clone())
        .unwrap_or_else(|| "unknown".into());
    crate::study::html_report::write_study_page(out, &summary, scene, None, &sensor)?;
    Ok(summary)
}
