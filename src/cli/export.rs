//! `teachless export`: a taught program (program.json) as an ABB RAPID module, or its poses as
//! JSON or CSV. The scene gives the controller's robot model (for the tool frame and the
//! configuration data) and the `[teach]` speeds, standoff and arcs.

use std::path::PathBuf;

use crate::atomic_file::write_atomic;
use crate::engine::TaughtProgram;
use crate::export::{pose_rows, poses_csv, poses_json, rapid_module, RapidOptions};
use crate::robot::{OpwArm, SerialChain};
use crate::sim::Scene;

/// What to write.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum ExportFormat {
    /// An ABB RAPID module (`.mod`).
    Rapid,
    /// The poses as JSON.
    Json,
    /// The poses as CSV.
    Csv,
}

/// Arguments of `teachless export`.
#[derive(Debug, clap::Args)]
pub struct ExportArgs {
    /// The format.
    #[arg(value_enum)]
    pub format: ExportFormat,
    /// The taught program (program.json, as `rehearse` writes it).
    #[arg(long)]
    pub program: PathBuf,
    /// Where to write.
    #[arg(long)]
    pub out: PathBuf,
    /// The scene: the robot's URDF and the `[teach]` parameters.
    #[arg(long, default_value = "scenes/glue_cell.toml")]
    pub scene: PathBuf,
    /// The RAPID module's name: a RAPID identifier, not a reserved word nor one of the names the
    /// module declares (tGlue, wFixture, vBead, vApproach, zBead, pApproach, pRetreat, main), in
    /// any case.
    #[arg(long, default_value = "TeachlessGlue")]
    pub module: String,
}

/// Runs `teachless export`.
pub fn run(args: ExportArgs) -> anyhow::Result<()> {
    let same = |a: &std::path::Path, b: &std::path::Path| {
        a == b
            || matches!((std::fs::canonicalize(a), std::fs::canonicalize(b)), (Ok(x), Ok(y)) if x == y)
    };
    anyhow::ensure!(
        !same(&args.out, &args.program),
        "--out {} is the program itself: the export would overwrite the taught program",
        args.out.display()
    );
    let program = TaughtProgram::load(&args.program)?;
    let scene = Scene::load(&args.scene)?;
    let arm = OpwArm::new(SerialChain::from_urdf_file(
        &scene.resolve(&scene.robot.urdf),
    )?)?;
    // The controller would refuse joints outside the arm's limits; say which target first.
    for t in &program.targets {
        arm.chain
            .check_limits(&t.joints_rad)
            .map_err(|e| anyhow::anyhow!("{}: target {:?}: {e}", args.program.display(), t.id))?;
    }
    let text = match args.format {
        ExportFormat::Rapid => {
            let options = RapidOptions {
                module_name: args.module.clone(),
                ..RapidOptions::from_config(&scene.teach)
            };
            rapid_module(&program, &arm, &options)?
        }
        ExportFormat::Json => poses_json(&pose_rows(&program, &arm)),
        ExportFormat::Csv => poses_csv(&pose_rows(&program, &arm)),
    };
    write_atomic(&args.out, text.as_bytes())?;
    println!(
        "wrote {} ({} taught poses)",
        args.out.display(),
        program.targets.len()
    );
    Ok(())
}
