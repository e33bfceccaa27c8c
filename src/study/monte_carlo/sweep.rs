//! Sweeps of one scene number (`--vary KEY=LO..HI`): the values a sweep takes, and the
//! study's figures per value.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use super::super::stats::percentile;
use super::summary::pooled;
use super::trial::TrialRecord;
use crate::error::{Error, Result};

/// A scene value swept by a study: `key` from `lo` to `hi` (see `Scene::load_with`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Sweep {
    /// The value's dotted path in the scene, e.g. `teach.alpha`.
    pub key: String,
    /// First value.
    pub lo: f64,
    /// Last value.
    pub hi: f64,
}

impl Sweep {
    /// Parses `KEY=LO..HI`.
    pub fn parse(text: &str) -> Result<Self> {
        let bad = || Error::InvalidArgument {
            name: "vary".into(),
            message: format!("`{text}`: write it KEY=LO..HI, e.g. teach.alpha=0.3..0.8"),
        };
        let (key, range) = text.split_once('=').ok_or_else(bad)?;
        let (lo, hi) = range.split_once("..").ok_or_else(bad)?;
        let (lo, hi): (f64, f64) = (
            lo.trim().parse().map_err(|_| bad())?,
            hi.trim().parse().map_err(|_| bad())?,
        );
        if key.trim().is_empty() || !lo.is_finite() || !hi.is_finite() {
            return Err(bad());
        }
        Ok(Sweep {
            key: key.trim().to_string(),
            lo,
            hi,
        })
    }

    /// The `k`-th of `steps` evenly spaced values.
    pub fn value(&self, k: usize, steps: usize) -> f64 {
        if steps <= 1 {
            return self.lo;
        }
        let v = self.lo + (self.hi - self.lo) * k as f64 / (steps - 1) as f64;
        // Rounded to 1e-9 so that 0.3..0.9 in 3 steps gives 0.6, not 0.6000000000000001.
        (v * 1e9).round() / 1e9
    }
}

/// One value of a sweep, summarised (mm).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SweepPoint {
    /// The swept key.
    pub key: String,
    /// Its value.
    pub value: f64,
    /// Trials at this value.
    pub trials: usize,
    /// Of those, trials that stopped before they taught (the errors are over the others;
    /// NaN when all stopped).
    pub trials_failed: usize,
    /// Median error (mm).
    pub p50_error_mm: f64,
    /// 95th percentile (mm).
    pub p95_error_mm: f64,
    /// The baseline's 95th percentile (mm).
    pub baseline_p95_error_mm: f64,
}

/// The sweeps' points, by key then value.
pub fn sweep_points(records: &[TrialRecord]) -> Vec<SweepPoint> {
    let mut groups: BTreeMap<(String, i64), (f64, Vec<&TrialRecord>)> = BTreeMap::new();
    for r in records {
        if let Some(v) = &r.vary {
            groups
                .entry((v.key.clone(), (v.value * 1e9).round() as i64))
                .or_insert((v.value, Vec::new()))
                .1
                .push(r);
        }
    }
    groups
        .into_iter()
        .map(|((key, _), (value, rs))| {
            let e = pooled(rs.iter().copied(), |t| t.error_mm);
            let b = pooled(rs.iter().copied(), |t| t.baseline_error_mm);
            SweepPoint {
                key,
                value,
                trials: rs.len(),
                trials_failed: rs.iter().filter(|r| r.failed.is_some()).count(),
                p50_error_mm: percentile(&e, 50.0),
                p95_error_mm: percentile(&e, 95.0),
                baseline_p95_error_mm: percentile(&b, 95.0),
            }
        })
        .collect()
}
