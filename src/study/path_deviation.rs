//! The drawn path against the bead: how far the tool tip's true trace during the repeat runs
//! from where the bead wants it (the glue path's surface points raised by the standoff), over
//! the part's curved region (the path's arcs and curves) — the figure that tells circular
//! moves from straight ones.

use nalgebra::{Isometry3, Point3, Vector3};
use serde::Serialize;

use crate::cad::{extract_targets, GluePath, PartMesh, PathSegmentSpec};
use crate::error::Result;
use crate::sim::Scene;

/// Spacing of the ideal tip curve's samples (m).
const IDEAL_SPACING_M: f64 = 0.0005;

/// Trace samples farther than this from the ideal curve (m) are approach or retreat moves,
/// not the bead.
const ON_PATH_M: f64 = 0.005;

/// The tip curve the bead wants, densely sampled (PF, m), each sample marked when it lies on
/// a curved segment (an arc or a curve) of the glue path.
#[derive(Debug, Clone)]
pub struct IdealPath {
    /// Samples in travel order (PF, m).
    pub points_pf: Vec<Vector3<f64>>,
    /// Whether each lies on a curved segment.
    pub curved: Vec<bool>,
}

/// How far a trace ran from the ideal curve.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Deviation {
    /// Trace samples measured (on the curved region).
    pub samples: usize,
    /// Largest distance (mm).
    pub max_mm: f64,
    /// Root mean square distance (mm).
    pub rms_mm: f64,
}

/// The scene's ideal tip curve, from its part's glue path on its mesh.
pub fn ideal_tip_path(scene: &Scene) -> Result<IdealPath> {
    let mut glue = GluePath::load(&scene.resolve(&scene.part.glue_path))?;
    glue.bead_spacing_m = IDEAL_SPACING_M;
    let mesh = PartMesh::load(&scene.resolve(&scene.part.mesh), glue.unit)?;
    let e = extract_targets(&mesh, &glue)?;
    let curved = e
        .points
        .iter()
        .map(|p| {
            !matches!(
                glue.segments.get(p.segment - 1),
                Some(PathSegmentSpec::Line { .. })
            )
        })
        .collect();
    Ok(IdealPath {
        points_pf: e.points.iter().map(|p| p.tip_pf).collect(),
        curved,
    })
}

/// Distance from `p` to the polyline `pts` and the index of the nearest vertex.
fn to_polyline(p: &Vector3<f64>, pts: &[Vector3<f64>]) -> (f64, usize) {
    let mut best = (f64::MAX, 0);
    for (i, w) in pts.windows(2).enumerate() {
        let d = w[1] - w[0];
        let t = ((p - w[0]).dot(&d) / d.norm_squared()).clamp(0.0, 1.0);
        let dist = (w[0] + d * t - p).norm();
        if dist < best.0 {
            best = (dist, if t < 0.5 { i } else { i + 1 });
        }
    }
    best
}

/// The deviation of `trace_bf` (the true tip, BF) from `ideal` placed by the TRUE fixture
/// pose `bf_from_pf`, over the trace samples nearest a curved part of the ideal curve.
pub fn deviation_on_curved(
    trace_bf: &[Vector3<f64>],
    bf_from_pf: &Isometry3<f64>,
    ideal: &IdealPath,
) -> Deviation {
    let pf_from_bf = bf_from_pf.inverse();
    let mut sq = 0.0;
    let mut max: f64 = 0.0;
    let mut n = 0;
    for p in trace_bf {
        let p_pf = (pf_from_bf * Point3::from(*p)).coords;
        let (d, i) = to_polyline(&p_pf, &ideal.points_pf);
        if d > ON_PATH_M || !ideal.curved[i] {
            continue;
        }
        sq += d * d;
        max = max.max(d);
        n += 1;
    }
    Deviation {
        samples: n,
        max_mm: max * 1e3,
        rms_mm: if n > 0 {
            (sq / n as f64).sqrt() * 1e3
        } else {
            f64::NAN
        },
    }
}
