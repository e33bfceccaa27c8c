//! `teachless targets`: teach targets extracted from the part's CAD mesh and its glue path.
//!
//! Writes `--out` (JSON): the targets (the scene's `[[targets]]` keys: id, tip position and
//! tool axis in PF, metres, and each one's motion: `line`, or `arc_via` / `arc_end` of a
//! MoveC), the lines and arcs found, and every bead point with its surface point and normal.
//! With a scene (the default one unless `--scene none`), every target is also checked for
//! reach at the fixture's nominal place, in some spin of the tool about its axis.

use std::path::{Path, PathBuf};

use nalgebra::{Point3, UnitQuaternion, Vector3};
use serde_json::json;

use crate::atomic_file::write_atomic;
use crate::cad::{extract_targets, BeadPiece, ExtractedPath, GluePath, PartMesh};
use crate::robot::{OpwArm, SerialChain};
use crate::sim::Scene;

/// Arguments of `teachless targets`.
#[derive(Debug, clap::Args)]
pub struct TargetsArgs {
    /// The part's mesh (`.obj` or `.stl`); default: the path file's `part`.
    #[arg(long)]
    pub cad: Option<PathBuf>,
    /// The glue-path file (TOML; its `unit` is the mesh's).
    #[arg(long)]
    pub path: PathBuf,
    /// Where to write the targets (JSON).
    #[arg(long)]
    pub out: PathBuf,
    /// A scene whose robot and nominal fixture pose the targets are checked against
    /// (`none`: no check).
    #[arg(long, default_value = "scenes/glue_cell.toml")]
    pub scene: String,
}

/// Loads the mesh and path and extracts the targets (the mesh from `cad`, else the path's).
pub fn load_and_extract(cad: Option<&Path>, path: &Path) -> anyhow::Result<ExtractedPath> {
    let glue = GluePath::load(path)?;
    let mesh_path = cad
        .map(Path::to_path_buf)
        .unwrap_or_else(|| glue.part_path());
    let mesh = PartMesh::load(&mesh_path, glue.unit)?;
    Ok(extract_targets(&mesh, &glue)?)
}

/// Checks that every target can be reached at the scene's nominal fixture pose, with the tool
/// turned about its axis in 15° steps; the error names the first that cannot.
pub fn check_reach(scene: &Scene, extracted: &ExtractedPath) -> anyhow::Result<()> {
    let chain = SerialChain::from_urdf_file(&scene.resolve(&scene.robot.urdf))?;
    let arm = OpwArm::new(chain)?;
    let setup = scene.design().cell_setup()?;
    let near = setup.clear_joints;
    for t in &extracted.targets {
        let pf_from_tool = t.pf_from_tool(&Vector3::x());
        let reachable = (0..24).any(|k| {
            let spin =
                UnitQuaternion::from_axis_angle(&Vector3::z_axis(), (15.0 * k as f64).to_radians());
            let mut pose = setup.nominal_bf_from_pf * pf_from_tool;
            pose.rotation *= spin;
            arm.inverse(&pose, &setup.tip_frame, Some(&near)).is_ok()
        });
        if !reachable {
            let p = setup.nominal_bf_from_pf * Point3::from(t.position_pf());
            anyhow::bail!(
                "target `{}` at ({:.4}, {:.4}, {:.4}) m BF with tool axis {:?} (PF) is out of the robot's reach in every spin of the tool",
                t.id,
                p.x,
                p.y,
                p.z,
                t.tool_z_pf
            );
        }
    }
    Ok(())
}

/// The extraction as JSON.
pub fn extracted_json(e: &ExtractedPath) -> serde_json::Value {
    let pieces: Vec<serde_json::Value> = e
        .pieces
        .iter()
        .map(|p| match *p {
            BeadPiece::Line { start, end } => json!({
                "kind": "line", "first": e.targets[start].id, "last": e.targets[end].id,
            }),
            BeadPiece::Arc {
                start,
                end,
                centre,
                radius,
                axis,
            } => json!({
                "kind": "arc", "first": e.targets[start].id, "last": e.targets[end].id,
                "centre_pf_m": [centre.x, centre.y, centre.z], "radius_m": radius,
                "axis_pf": [axis.x, axis.y, axis.z],
            }),
        })
        .collect();
    let points: Vec<serde_json::Value> = e
        .points
        .iter()
        .zip(&e.targets)
        .map(|(p, t)| {
            json!({
                "id": t.id, "segment": p.segment,
                "surface_pf_m": [p.surface_pf.x, p.surface_pf.y, p.surface_pf.z],
                "normal_pf": [p.normal_pf.x, p.normal_pf.y, p.normal_pf.z],
                "travel_pf": [p.travel_pf.x, p.travel_pf.y, p.travel_pf.z],
            })
        })
        .collect();
    json!({ "targets": e.targets, "pieces": pieces, "points": points })
}

/// Runs `teachless targets`.
pub fn run(args: TargetsArgs) -> anyhow::Result<()> {
    let extracted = load_and_extract(args.cad.as_deref(), &args.path)?;
    if args.scene != "none" {
        let scene = Scene::load(Path::new(&args.scene))?;
        check_reach(&scene, &extracted)?;
    }
    let text = serde_json::to_string_pretty(&extracted_json(&extracted))?;
    write_atomic(&args.out, text.as_bytes())?;
    let arcs = extracted
        .pieces
        .iter()
        .filter(|p| matches!(p, BeadPiece::Arc { .. }))
        .count();
    println!(
        "{} targets, {} lines and {} arcs: wrote {}",
        extracted.targets.len(),
        extracted.pieces.len() - arcs,
        arcs,
        args.out.display()
    );
    for p in &extracted.pieces {
        let (a, b) = p.range();
        match p {
            BeadPiece::Line { .. } => println!(
                "  line {} … {}",
                extracted.targets[a].id, extracted.targets[b].id
            ),
            BeadPiece::Arc { radius, .. } => println!(
                "  arc  {} … {} (radius {:.2} mm)",
                extracted.targets[a].id,
                extracted.targets[b].id,
                radius * 1e3
            ),
        }
    }
    Ok(())
}
