//! The `teachless` command line (clap). Each subcommand group lives in its own file.

pub mod camera;
pub mod detect;
pub mod export;
#[cfg(unix)]
pub mod hardware;
pub mod rehearse;
pub mod render;
pub mod robot;
pub mod study;
pub mod targets;

use clap::{Parser, Subcommand};

/// teachless: vision-based teach/repeat programming of industrial robots.
#[derive(Debug, Parser)]
#[command(name = "teachless", version, about, long_about = None)]
pub struct Cli {
    /// What to do.
    #[command(subcommand)]
    pub command: Command,
}

/// Top-level subcommands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// CAHVOR camera models: project points, fit a model, triangulate.
    #[command(subcommand)]
    Camera(camera::CameraCommand),
    /// Vision: blinking LEDs in a burst, circular fiducials in a frame (px, CS_i).
    #[command(subcommand)]
    Detect(detect::DetectCommand),
    /// A taught program as an ABB RAPID module, or its poses as JSON or CSV.
    Export(export::ExportArgs),
    /// The main job on the twin: preplan, detection, teach, repeat, a moved fixture and the
    /// re-teach, measured against ground truth (writes out/rehearse/).
    Rehearse(rehearse::RehearseArgs),
    /// The twin: render what each camera of a scene sees (PNG) and the ground truth (JSON).
    Render(render::RenderArgs),
    /// The robot: forward and inverse kinematics (degrees, metres, BF).
    #[command(subcommand)]
    Robot(robot::RobotCommand),
    /// A precision study on the twin: many trials over fixture placements and noise
    /// (`study merge` combines shards, `study compare` compares cell designs).
    Study(study::StudyArgs),
    /// A live cell: the ABB controller over its serial line and real cameras
    /// (`--hardware --cell CELL.toml`; `--dry-run` prints every move and sends none).
    #[cfg(unix)]
    Run(hardware::RunArgs),
    /// The serial protocol's server over the twin, on a pseudo-terminal at `--link`, for
    /// testing a client without a robot (Ctrl-C stops it).
    #[cfg(unix)]
    VirtualController(hardware::VirtualControllerArgs),
    /// Teach targets from the part's CAD mesh and its glue path (lines and arcs, JSON).
    Targets(targets::TargetsArgs),
}

/// Runs a parsed command line.
pub fn run(cli: Cli) -> anyhow::Result<()> {
    match cli.command {
        Command::Camera(c) => camera::run(c),
        Command::Detect(c) => detect::run(c),
        Command::Export(a) => export::run(a),
        Command::Rehearse(a) => rehearse::run(a),
        Command::Render(a) => render::run(a),
        Command::Robot(c) => robot::run(c),
        Command::Study(a) => study::run(a),
        Command::Targets(a) => targets::run(a),
        #[cfg(unix)]
        Command::Run(a) => hardware::run(a),
        #[cfg(unix)]
        Command::VirtualController(a) => hardware::run_virtual_controller(a),
    }
}
