//! Teach targets from the part's mesh and its glue path: every bead sample projected onto the
//! surface, the tool tip `standoff` above it along the smooth surface normal, the tool axis
//! against the normal turned by the tilt about the travel direction; then the tip path split
//! into lines and arcs, and each target told how the repeat reaches it (MoveL, or as the via
//! or end point of a MoveC).

use nalgebra::{Rotation3, Unit, Vector3};

use super::glue_path::GluePath;
use super::part_mesh::PartMesh;
use super::segmentation::{split_lines_and_arcs, BeadPiece};
use crate::engine::{Motion, Target};
use crate::error::{Error, Result};

/// One bead point on the part (PF, m).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BeadPoint {
    /// The glue-path segment it came from (1-based).
    pub segment: usize,
    /// The point on the surface.
    pub surface_pf: Vector3<f64>,
    /// The outward surface normal there.
    pub normal_pf: Unit<Vector3<f64>>,
    /// The travel direction (in the surface's tangent plane).
    pub travel_pf: Unit<Vector3<f64>>,
    /// Where the tool tip goes: `standoff` above the surface along the normal.
    pub tip_pf: Vector3<f64>,
    /// The tool axis (into the part).
    pub tool_z_pf: Unit<Vector3<f64>>,
}

/// The extracted bead: its points, the lines and arcs through their tips, and the targets.
#[derive(Debug, Clone)]
pub struct ExtractedPath {
    /// The bead points in travel order.
    pub points: Vec<BeadPoint>,
    /// Lines and arcs through the tip positions (indices into `points`).
    pub pieces: Vec<BeadPiece>,
    /// One target per point (`bead01`, `bead02`, …), each with its motion.
    pub targets: Vec<Target>,
}

/// Extracts the targets of `path` on `mesh` (both in PF). A sample farther from the surface
/// than the path's `on_surface_tolerance_m` is an error naming it.
pub fn extract_targets(mesh: &PartMesh, path: &GluePath) -> Result<ExtractedPath> {
    let samples = path.samples();
    if samples.len() < 2 {
        return Err(Error::InvalidArgument {
            name: format!("{}: segments", path.path.display()),
            message: "the bead has fewer than two points".into(),
        });
    }
    let mut surface = Vec::with_capacity(samples.len());
    for (k, (p, seg)) in samples.iter().enumerate() {
        let s = mesh.closest(p);
        if s.distance_m > path.on_surface_tolerance_m {
            return Err(Error::InvalidArgument {
                name: format!("{}: segments[{seg}]", path.path.display()),
                message: format!(
                    "bead point {} at ({:.4}, {:.4}, {:.4}) m is {:.2} mm off the part (more than {:.2} mm): is it off the part's edge?",
                    k + 1,
                    p.x,
                    p.y,
                    p.z,
                    s.distance_m * 1e3,
                    path.on_surface_tolerance_m * 1e3
                ),
            });
        }
        surface.push((s, *seg));
    }
    let n = surface.len();
    let tilt = path.tilt_deg.to_radians();
    let mut points = Vec::with_capacity(n);
    for k in 0..n {
        let (s, seg) = surface[k];
        let (a, b) = (
            surface[k.saturating_sub(1)].0,
            surface[(k + 1).min(n - 1)].0,
        );
        let d = b.point_pf - a.point_pf;
        let normal = s.normal_pf;
        let along = d - normal.into_inner() * d.dot(&normal);
        let travel = Unit::try_new(along, 1e-9).ok_or_else(|| Error::InvalidArgument {
            name: format!("{}: segments[{seg}]", path.path.display()),
            message: format!(
                "bead point {}: the travel direction is along the surface normal",
                k + 1
            ),
        })?;
        // Turned about the travel direction towards travel × normal (a right-hand turn of
        // −tilt about travel takes −normal there).
        let tool_z = Rotation3::from_axis_angle(&travel, -tilt) * (-normal.into_inner());
        points.push(BeadPoint {
            segment: seg,
            surface_pf: s.point_pf,
            normal_pf: normal,
            travel_pf: travel,
            tip_pf: s.point_pf + normal.into_inner() * path.standoff_m,
            tool_z_pf: Unit::new_normalize(tool_z),
        });
    }
    let tips: Vec<Vector3<f64>> = points.iter().map(|p| p.tip_pf).collect();
    let pieces = split_lines_and_arcs(&tips, path.arc_tolerance_m);
    let mut motion = vec![Motion::Line; n];
    for piece in &pieces {
        if let BeadPiece::Arc { start, end, .. } = *piece {
            // Whole MoveC pairs (via, end); an odd last step goes as a line.
            let mut i = start;
            while i + 2 <= end {
                motion[i + 1] = Motion::ArcVia;
                motion[i + 2] = Motion::ArcEnd;
                i += 2;
            }
        }
    }
    let width = n.to_string().len().max(2);
    let targets = points
        .iter()
        .zip(&motion)
        .enumerate()
        .map(|(k, (p, m))| Target {
            id: format!("bead{:0width$}", k + 1),
            position_pf_m: p.tip_pf.into(),
            tool_z_pf: p.tool_z_pf.into_inner().into(),
            spin_deg: None,
            motion: *m,
        })
        .collect();
    Ok(ExtractedPath {
        points,
        pieces,
        targets,
    })
}
