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
    /// How the engine reaches the twin's arm: `in-process`, or `serial` — the hardware cell's
    /// serial client talking to a virtual controller over a pseudo-terminal (the twin's
    /// cameras either way).
    #[arg(long, value_enum, default_value_t = LinkKind::InProcess)]
    pub link: LinkKind,
    /// Faults on the serial link, e.g. `corrupt=0.05,drop=0.02,delay_ms=200,disconnect_after=40`
    /// (fraction of bytes corrupted and of messages dropped, each way; added latency per reply;
    /// one disconnect after N received messages; `seed=N`). Needs `--link serial`.
    #[arg(long)]
    pub faults: Option<String>,
    /// The serial client's first reply timeout (ms): a request is sent again after it until
    /// the line's reply time is measured; then the wait follows the measured reply time
    /// (at least the two longest lines' time on the wire plus 10 ms). The cell file's default.
    #[arg(long, default_value_t = 300)]
    pub reply_timeout_ms: u64,
    /// The serial client gives up when the controller has not answered for this long (s).
    #[arg(long, default_value_t = 10.0)]
    pub controller_timeout_s: f64,
    /// The serial line's baud rate (8N1), which the virtual controller paces its bytes at
    /// both ways, so that the link takes a real cell's time; 0: the pseudo-terminal's own
    /// speed, far faster than any serial line.
    #[arg(long, default_value_t = 115_200)]
    pub baud: u32,
    /// Also write detections.csv: every LED and cue detection beside the place the analytic
    /// sensor without noise puts it (the twin's ground truth: the detectors' own error, burst
    /// by burst, px), and print each LED's and the cues' mean and RMS error.
    #[arg(long)]
    pub detections: bool,
}

/// How the rehearsal's engine reaches the twin.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum LinkKind {
    /// Direct calls.
    InProcess,
    /// The serial protocol to a virtual controller.
    Serial,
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
    let near: Vec<String> = r
        .targets
        .iter()
        .filter(|t| t.wrist_margin_deg < crate::study::WRIST_MARGIN_WARN_DEG)
        .map(|t| format!("{} ({:.1}°)", t.id, t.wrist_margin_deg))
        .collect();
    if near.is_empty() {
        println!(
            "wrist: joint 5 at least {:.1}° from its singularity at every taught pose",
            s.min_wrist_margin_deg
        );
    } else {
        println!(
            "warning: near the wrist singularity (joint 5 within {}° of 0 or 180°): {}",
            crate::study::WRIST_MARGIN_WARN_DEG,
            near.join(", ")
        );
    }
    let mc = &r.motion;
    println!(
        "motion: {} moves checked clear of the cell before they were sent, {} routed around an obstacle; closest: {}; collisions in the twin: {}",
        mc.moves_checked,
        mc.moves_rerouted,
        match (&mc.least_pair, mc.least_clearance_mm, mc.least_required_mm) {
            (Some((link, obstacle)), Some(d), Some(req)) =>
                format!("`{link}` {d:.1} mm from the {obstacle} (keeps {req:.1} mm)"),
            _ => "nothing near".into(),
        },
        r.collisions
    );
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
    println!("vision: {}", r.vision);
    println!(
        "time: teach {:.1} s wall ({:.0} s of cell time), whole rehearsal {:.1} s wall",
        s.teach_wall_s, s.teach_cell_s, s.total_wall_s
    );
    #[cfg(unix)]
    if let Some(l) = &r.link {
        println!(
            "serial link: {} moves commanded, {} motions executed by the controller; {} requests in {} lines sent ({} NAKs, {} bad replies, {} timeouts, {} reconnects; replies up to {} ms, the wait for one up to {} ms); the line corrupted {} bytes, dropped {} messages, {} disconnects",
            l.moves_commanded,
            l.controller.motions.len(),
            l.client.requests,
            l.client.lines_sent,
            l.client.naks,
            l.client.bad_replies,
            l.client.timeouts,
            l.client.reconnects,
            l.client.slowest_reply_ms,
            l.client.longest_wait_ms,
            l.controller.corrupted_bytes,
            l.controller.dropped_messages,
            l.controller.disconnects
        );
        println!(
            "serial link: {:.1} s of the teach's {:.1} s on the line ({:.0} %; the wait for a reply adapted down to {} ms)",
            l.teach_line_s,
            s.teach_wall_s,
            100.0 * l.teach_line_share,
            l.client.shortest_wait_ms
        );
    }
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
    options.detections = args.detections;
    options.link = match args.link {
        LinkKind::InProcess => {
            anyhow::ensure!(args.faults.is_none(), "--faults needs --link serial");
            crate::study::RehearsalLink::InProcess
        }
        #[cfg(unix)]
        LinkKind::Serial => crate::study::RehearsalLink::Serial {
            faults: crate::hardware::FaultSpec::parse(args.faults.as_deref().unwrap_or(""))?,
            reply_timeout_ms: args.reply_timeout_ms,
            controller_timeout_s: args.controller_timeout_s,
            baud: (args.baud > 0).then_some(args.baud),
        },
        #[cfg(not(unix))]
        LinkKind::Serial => anyhow::bail!("--link serial needs a Unix pseudo-terminal"),
    };
    let report = rehearse(&options, Box::new(|line| eprintln!("{line}")))?;
    print_report(&report);
    println!("wrote {}", args.out.join("report.json").display());
    println!(
        "wrote {} (open it in a browser)",
        args.out.join("report.html").display()
    );
    if args.animate {
        println!("wrote {}", args.out.join("animation.gif").display());
    }
    if let Some(d) = &report.detections {
        println!("detections against their exact places (the twin's truth; px, u / v):");
        for s in d {
            println!(
                "  {:<6} {:>5} of {:>5} found, mean {:+.3} / {:+.3}, RMS {:.3} / {:.3}, max {:.3}",
                s.what,
                s.found,
                s.expected,
                s.mean_error_px[0],
                s.mean_error_px[1],
                s.rms_error_px[0],
                s.rms_error_px[1],
                s.max_error_px
            );
        }
        println!("wrote {}", args.out.join("detections.csv").display());
    }
    Ok(())
}
