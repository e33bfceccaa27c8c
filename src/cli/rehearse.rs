//! `teachless rehearse`: the main job — preplan, detection, teach and repeat on the twin, the
//! operator moving the fixture, the re-teach — with a table per target against ground truth
//! and the fully calibrated baseline beside it.

use std::path::PathBuf;

use crate::sim::SensorMode;
use crate::study::{rehearse, RehearsalOptions, RehearsalReport};

/// How the twin's cameras observe.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Sensor {
    /// Rendered frames (wgpu) and the vision detectors.
    Rendered,
    /// Projected truth plus matched noise: no rendering, no graphics adapter needed.
    Analytic,
}

/// Arguments of `teachless rehearse`.
#[derive(Debug, clap::Args)]
pub struct RehearseArgs {
    /// Scene file (with `[[targets]]` and optionally `[teach]`).
    #[arg(long, default_value = "scenes/glue_cell.toml")]
    pub scene: PathBuf,
    /// Seed of every random draw (default: the scene's).
    #[arg(long)]
    pub seed: Option<u64>,
    /// Sensor of the twin.
    #[arg(long, value_enum, default_value_t = Sensor::Rendered)]
    pub sensor: Sensor,
    /// Output folder: report.json, program/, program_reteach/, overlay images.
    #[arg(long, default_value = "out/rehearse")]
    pub out: PathBuf,
    /// Also write animation.gif: the arm teaching, seen by a bystander camera (needs a
    /// graphics adapter, also with the analytic sensor).
    #[arg(long)]
    pub animate: bool,
}

/// Prints the per-target table and the summary.
pub fn print_report(r: &RehearsalReport) {
    println!(
        "\n{:<10} {:>5} {:>10} {:>10} {:>13} {:>11}",
        "target", "steps", "error_mm", "error_deg", "baseline_mm", "repeat_mm"
    );
    for t in &r.targets {
        println!(
            "{:<10} {:>5} {:>10.3} {:>10.3} {:>13.3} {:>11}",
            t.id,
            t.steps,
            t.error_mm,
            t.error_deg,
            t.baseline_error_mm,
            t.repeat_error_mm
                .map_or("-".to_string(), |e| format!("{e:.3}"))
        );
    }
    for s in &r.skipped {
        println!("{:<10} skipped: {}", s.id, s.reason);
    }
    let s = &r.summary;
    println!(
        "\nteach ({} sensor, seed {}): {}/{} targets, tip error p50 {:.3} mm, p95 {:.3} mm, max {:.3} mm (max {:.3}°)",
        r.sensor, r.seed, s.targets_taught, s.targets_total, s.p50_error_mm, s.p95_error_mm, s.max_error_mm, s.max_error_deg
    );
    println!(
        "baseline (calibrated once, no refinement): p50 {:.3} mm, p95 {:.3} mm, max {:.3} mm — the method is {:.1}× better at p95",
        s.baseline_p50_error_mm, s.baseline_p95_error_mm, s.baseline_max_error_mm, s.gain_p95
    );
    println!("repeat: p95 {:.3} mm", s.repeat_p95_error_mm);
    if let Some(m) = &r.reteach {
        println!(
        "nothing moved: cue shift {:.2} px, re-teach {}; fixture moved by ({:.0}, {:.0}) mm and {:.1}°: cue shift {:.1} px, re-teach {}, p95 {:.3} mm, max {:.3} mm",
        m.cue_shift_without_move_px,
        if m.triggered_without_move { "TRIGGERED" } else { "not triggered" },
        m.fixture_move[0],
        m.fixture_move[1],
        m.fixture_move[2],
        m.cue_shift_px,
        if m.triggered { "triggered" } else { "NOT triggered" },
        m.p95_error_mm,
        m.max_error_mm
    );
    }
    println!(
        "time: teach {:.1} s wall ({:.0} s of cell time), whole rehearsal {:.1} s wall",
        s.teach_wall_s, s.teach_cell_s, s.total_wall_s
    );
}

/// Runs `teachless rehearse`.
pub fn run(args: RehearseArgs) -> anyhow::Result<()> {
    let mut options = RehearsalOptions::new(&args.scene);
    options.seed = args.seed;
    options.sensor = match args.sensor {
        Sensor::Rendered => SensorMode::Rendered,
        Sensor::Analytic => SensorMode::Analytic,
    };
    options.out = Some(args.out.clone());
    options.animate = args.animate;
    let report = rehearse(&options, Box::new(|line| eprintln!("{line}")))?;
    print_report(&report);
    println!("wrote {}", args.out.join("report.json").display());
    if args.animate {
        println!("wrote {}", args.out.join("animation.gif").display());
    }
    Ok(())
}
