//! `teachless virtual-controller` (the protocol's server over the twin, on a pty) and
//! `teachless run --hardware` (a live cell: the ABB controller over its serial line and real
//! cameras; `--dry-run` plans and prints every move on the twin of the cell's scene, sending
//! none).

use std::io::{BufRead, Write};
use std::path::PathBuf;
use std::sync::{Arc, Mutex};

use anyhow::Context;

use crate::design::CellDesign;
use crate::engine::{Cell, Engine};
use crate::export::{write_program_exports, RapidOptions};
use crate::hardware::{
    CameraKind, CameraSource, CellFile, ControllerClient, FaultSpec, GuardedCell, ReplayCameras,
    SerialCell,
};
use crate::robot::OpwArm;
use crate::sim::{twin_controller, Scene, SensorMode, SharedTwinCell, TwinWorld};

/// Arguments of `teachless virtual-controller`.
#[derive(Debug, clap::Args)]
pub struct VirtualControllerArgs {
    /// The scene whose twin the controller moves.
    #[arg(long, default_value = "scenes/glue_cell.toml")]
    pub scene: PathBuf,
    /// Where to create the serial device (a link to a new pseudo-terminal). The path must be
    /// free or hold a link an earlier controller made; anything else there is refused and left
    /// as it is. The link is removed when the controller stops.
    #[arg(long)]
    pub link: PathBuf,
    /// Answer as the controller of a recorded run did (its folder from `run --record`, with
    /// `controller.jsonl`) instead of moving the twin: the run then repeats offline.
    #[arg(long)]
    pub replay: Option<PathBuf>,
    /// Line faults, e.g. `corrupt=0.05,drop=0.02,delay_ms=200,disconnect_after=40`.
    #[arg(long, default_value = "")]
    pub faults: String,
    /// Seed of the twin's draws (default: the scene's).
    #[arg(long)]
    pub seed: Option<u64>,
    /// A live cell's file whose `[safety]` the controller enforces as the RAPID server does
    /// (`ER 2` outside the work zone, a joint move's end pose included; `ER 3` above the speed
    /// caps). Without it only the arm's own limits hold, and the controller says so.
    #[arg(long)]
    pub cell: Option<PathBuf>,
}

/// Arguments of `teachless run`.
#[derive(Debug, clap::Args)]
pub struct RunArgs {
    /// Drive the real cell described by `--cell` (required: there is no other `run`).
    #[arg(long)]
    pub hardware: bool,
    /// The cell file (`[serial]`, `[safety]`, `[cameras]`, and the scene of its design).
    #[arg(long)]
    pub cell: PathBuf,
    /// Plan and print every move on the twin of the cell's scene; send nothing.
    #[arg(long)]
    pub dry_run: bool,
    /// Do not ask for confirmation before the first motion.
    #[arg(long)]
    pub yes: bool,
    /// Also record every camera burst here (replayable with `[cameras] source = "replay"`).
    #[arg(long)]
    pub record: Option<PathBuf>,
    /// Output folder: program/ (program.json, the models, program.mod, poses).
    #[arg(long, default_value = "out/run")]
    pub out: PathBuf,
    /// Every speed of the job — joint moves, approach, process — and the PC's speed caps
    /// scaled by this factor in [0.01, 1] (a first run at 0.1). The controller keeps the caps
    /// of its module: generate it from a cell file with lower caps to cap it there too
    /// (docs/commissioning.md).
    #[arg(long, default_value_t = 1.0)]
    pub speed_scale: f64,
}

/// `design`'s teach speeds and `safety`'s caps scaled by `scale` (checked: [0.01, 1]).
fn scaled_speeds(
    design: &mut CellDesign,
    safety: &mut crate::hardware::Safety,
    scale: f64,
) -> anyhow::Result<()> {
    anyhow::ensure!(
        scale.is_finite() && (0.01..=1.0).contains(&scale),
        "--speed-scale {scale} is outside [0.01, 1]"
    );
    let t = &mut design.teach;
    t.joint_speed_fraction *= scale;
    t.approach_speed_m_s *= scale;
    t.process_speed_m_s *= scale;
    safety.max_tcp_speed_mm_s *= scale;
    safety.max_joint_speed_fraction *= scale;
    safety.validate()?;
    Ok(())
}

/// Runs `teachless virtual-controller` until Ctrl-C.
pub fn run_virtual_controller(args: VirtualControllerArgs) -> anyhow::Result<()> {
    let scene = Scene::load(&args.scene)?;
    let seed = args.seed.unwrap_or(scene.seed);
    let faults = FaultSpec::parse(&args.faults)?;
    let twin = Arc::new(Mutex::new(TwinWorld::new(
        scene,
        seed,
        SensorMode::Analytic,
    )?));
    // The line is paced at the cell file's baud (115200 8N1 without one).
    let mut line = crate::hardware::LinkConfig::new(&args.link);
    let safety = match &args.cell {
        Some(path) => {
            let cell = CellFile::load(path)?;
            line = cell.serial.clone();
            Some(
                cell.require_safety()
                    .map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?
                    .clone(),
            )
        }
        None => {
            eprintln!(
                "note: no --cell: no work zone and no speed cap, only the arm's limits (the RAPID \
                 server always has them; give the cell file to behave as it does)"
            );
            None
        }
    };
    let vc = twin_controller(twin, &args.link, safety, faults)?.paced(line.byte_time());
    let stop = crate::interrupt::install("the virtual controller");
    eprintln!(
        "virtual controller serving at {} (Ctrl-C to stop)",
        args.link.display()
    );
    let stats = vc.serve(&stop)?;
    println!("{}", serde_json::to_string_pretty(&stats)?);
    Ok(())
}

/// The cameras of a live cell.
fn cameras(cell: &CellFile, names: Vec<String>) -> anyhow::Result<Box<dyn CameraSource>> {
    match cell.cameras.source {
        CameraKind::Replay => {
            let dir = cell.cameras.replay_dir.clone().context("[cameras] replay_dir")?;
            Ok(Box::new(ReplayCameras::new(dir, names)?))
        }
        #[cfg(feature = "v4l")]
        CameraKind::V4l => Ok(Box::new(crate::hardware::v4l_camera::V4lCameras::open(
            &cell.cameras,
            names.len(),
        )?)),
        #[cfg(not(feature = "v4l"))]
        CameraKind::V4l => anyhow::bail!(
            "[cameras] source = \"v4l\" needs a build with `--features v4l` (it needs libclang to build)"
        ),
    }
}

/// Asks on the terminal; true only for "yes".
fn confirm(question: &str) -> anyhow::Result<bool> {
    eprint!("{question} Type `yes` to go on: ");
    std::io::stderr().flush()?;
    let mut answer = String::new();
    std::io::stdin().lock().read_line(&mut answer)?;
    Ok(answer.trim() == "yes")
}

/// Preplan, detection, teach and one repeat on `cell`; writes the program into `out`.
fn teach_and_repeat(
    cell: &mut dyn Cell,
    design: &CellDesign,
    out: &std::path::Path,
) -> anyhow::Result<()> {
    let targets = design.teach_targets()?;
    let config = design.teach.clone();
    let rapid = RapidOptions::from_config(&config);
    let mut engine = Engine::new(cell, config)?.with_progress(Box::new(|l| eprintln!("{l}")));
    let result = (|| -> anyhow::Result<()> {
        engine.preplan(cell)?;
        engine.detect(cell)?;
        let program = engine.teach(cell, &targets)?;
        let dir = out.join("program");
        program.save(&dir)?;
        write_program_exports(&program, cell.arm(), &rapid, &dir)?;
        println!(
            "taught {} of {} targets; wrote {}",
            program.targets.len(),
            targets.len(),
            dir.display()
        );
        let rep = engine.repeat(cell, &program, &targets)?;
        println!(
            "repeat: cue shift {:.2} px{}",
            rep.cue_shift_px,
            if rep.reteach { ", re-taught" } else { "" }
        );
        Ok(())
    })();
    // Whatever happened, the robot is told to stop (a no-op in the dry run's twin).
    let stopped = cell.stop();
    result?;
    stopped?;
    Ok(())
}

/// Runs `teachless run --hardware`.
pub fn run(args: RunArgs) -> anyhow::Result<()> {
    anyhow::ensure!(
        args.hardware,
        "`run` drives a real cell: pass --hardware (and --dry-run to send nothing); `rehearse` runs the twin"
    );
    let cell_file = CellFile::load(&args.cell)?;
    let mut safety = cell_file.require_safety()?.clone();
    // The design only: a live cell never reads a TRUE value.
    let mut design = CellDesign::load(&cell_file.design)
        .with_context(|| format!("the cell's design {}", cell_file.design.display()))?;
    scaled_speeds(&mut design, &mut safety, args.speed_scale)?;
    if design.cameras.len() < 2 {
        anyhow::bail!(
            "the cell's design {} has {} camera(s): stereo needs at least two",
            cell_file.design.display(),
            design.cameras.len()
        );
    }
    if args.dry_run {
        // The design's nominal twin stands in for the robot (the cell exactly as designed,
        // no noise): every move is checked against the cell file's limits and printed, and
        // none is sent.
        let twin_scene = Scene::nominal_twin(&design)?;
        let twin = Arc::new(Mutex::new(TwinWorld::new(
            twin_scene,
            0,
            SensorMode::Analytic,
        )?));
        let inner = SharedTwinCell::new(twin);
        let mut cell = GuardedCell::new(inner, safety)?.with_log(Box::new(|l| println!("{l}")));
        teach_and_repeat(&mut cell, &design, &args.out)?;
        println!(
            "dry run: {} moves planned on the nominal twin of {} within the cell's limits; nothing was sent to {}",
            cell.moves(),
            cell_file.design.display(),
            cell_file.serial.port.display()
        );
        return Ok(());
    }
    let setup = design.cell_setup()?;
    let arm = OpwArm::from_urdf_file(&design.resolve(&design.robot.urdf))?;
    let names: Vec<String> = setup.cameras.iter().map(|c| c.name.clone()).collect();
    let cams = cameras(&cell_file, names)?;
    let client = ControllerClient::connect(cell_file.serial.clone())?;
    eprintln!("controller at {} answers", client.port_name());
    if !args.yes
        && !confirm(&format!(
            "The robot at {} is about to move (work zone {:?}..{:?} mm, at most {} mm/s).",
            cell_file.serial.port.display(),
            safety.work_zone_min_mm,
            safety.work_zone_max_mm,
            safety.max_tcp_speed_mm_s
        ))?
    {
        anyhow::bail!("not confirmed: nothing moved");
    }
    let mut serial = SerialCell::new(client, cams, setup, arm);
    if let Some(dir) = &args.record {
        serial = serial.record_to(dir.clone())?;
    }
    let interrupt =
        crate::interrupt::install("the cell run (the robot stops after its current move)");
    let mut cell = GuardedCell::new(serial, safety)?
        .with_log(Box::new(|l| eprintln!("{l}")))
        .with_interrupt(interrupt);
    let r = teach_and_repeat(&mut cell, &design, &args.out);
    let stats = cell.inner().link_stats();
    eprintln!(
        "serial link: {} requests, {} lines sent, {} NAKs, {} timeouts, {} reconnects; {:.1} s on the line, {:.1} s in motions",
        stats.requests,
        stats.lines_sent,
        stats.naks,
        stats.timeouts,
        stats.reconnects,
        stats.line_time_us as f64 * 1e-6,
        stats.motion_time_us as f64 * 1e-6
    );
    r
}
