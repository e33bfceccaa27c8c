//! `teachless export`: a taught program (program.json) as an ABB RAPID module, or its poses as
//! JSON or CSV. The scene gives the controller's robot model (for the tool frame and the
//! configuration data) and the `[teach]` speeds, standoff and arcs. `export rapid-server`
//! writes the controller's server module with a cell file's limits.

use std::path::PathBuf;

use crate::atomic_file::write_atomic;
use crate::engine::TaughtProgram;
use crate::export::{
    pose_rows, poses_csv, poses_json, rapid_module, rapid_server_module, tool_load, RapidOptions,
};
use crate::hardware::CellFile;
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
    /// The controller's RAPID server module (`TeachlessServer.mod`) with the `[safety]` of
    /// `--cell`: its work zone and speed caps are the PC's.
    RapidServer,
}

/// Arguments of `teachless export`.
#[derive(Debug, clap::Args)]
pub struct ExportArgs {
    /// The format.
    #[arg(value_enum)]
    pub format: ExportFormat,
    /// The taught program (program.json, as `rehearse` writes it); not for `rapid-server`.
    #[arg(long)]
    pub program: Option<PathBuf>,
    /// The live cell's file, whose `[safety]` the server module enforces (`rapid-server`).
    #[arg(long, conflicts_with = "program")]
    pub cell: Option<PathBuf>,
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
    if args.format == ExportFormat::RapidServer {
        let cell_path = args
            .cell
            .as_ref()
            .ok_or_else(|| anyhow::anyhow!("rapid-server needs --cell CELL.toml (its [safety])"))?;
        let cell = CellFile::load(cell_path)?;
        let safety = cell
            .require_safety()
            .map_err(|e| anyhow::anyhow!("{}: {e}", cell_path.display()))?;
        // The tool's load from the cell's robot (its design's URDF).
        let design = crate::design::CellDesign::load(&cell.design)?;
        let arm = OpwArm::new(SerialChain::from_urdf_file(
            &design.resolve(&design.robot.urdf),
        )?)?;
        let load = tool_load(&arm)?;
        let text = rapid_server_module(safety, &cell_path.display().to_string(), &load)?;
        write_atomic(&args.out, text.as_bytes())?;
        println!(
            "wrote {} (work zone {:?}..{:?} mm, TCP at most {} mm/s, joints at most {} of their speed)",
            args.out.display(),
            safety.work_zone_min_mm,
            safety.work_zone_max_mm,
            safety.max_tcp_speed_mm_s,
            safety.max_joint_speed_fraction
        );
        return Ok(());
    }
    let Some(program_path) = args.program.as_ref() else {
        anyhow::bail!("this export needs --program program.json (the taught program)");
    };
    let same = |a: &std::path::Path, b: &std::path::Path| {
        a == b
            || matches!((std::fs::canonicalize(a), std::fs::canonicalize(b)), (Ok(x), Ok(y)) if x == y)
    };
    anyhow::ensure!(
        !same(&args.out, program_path),
        "--out {} is the program itself: the export would overwrite the taught program",
        args.out.display()
    );
    let program = TaughtProgram::load(program_path)?;
    let scene = Scene::load(&args.scene)?;
    let arm = OpwArm::new(SerialChain::from_urdf_file(
        &scene.resolve(&scene.robot.urdf),
    )?)?;
    // The controller would refuse joints outside the arm's limits; say which target first.
    for t in &program.targets {
        arm.chain
            .check_limits(&t.joints_rad)
            .map_err(|e| anyhow::anyhow!("{}: target {:?}: {e}", program_path.display(), t.id))?;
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
        // Written above, from --cell.
        ExportFormat::RapidServer => anyhow::bail!("rapid-server needs --cell CELL.toml"),
    };
    write_atomic(&args.out, text.as_bytes())?;
    println!(
        "wrote {} ({} taught poses)",
        args.out.display(),
        program.targets.len()
    );
    Ok(())
}
