//! `teachless detect ...`: the LED and fiducial detectors on image files.
//!
//! Prints one CSV row per detection, most confident first (no header): `u,v,confidence` for
//! LEDs (`u,v,confidence,code` with `--codes`: the index of the code it blinks with, empty
//! when none fits), `u,v,radius_px,confidence` for cues (px, CS_i: (0, 0) the centre of the
//! top-left pixel). `--overlay OUT.png` also writes the frame with the detections drawn on it.

use std::io::Write;
use std::path::PathBuf;

use clap::Subcommand;

use crate::vision::{
    detect_coded_leds, detect_fiducials, draw_fiducials, draw_leds, read_frame, write_png,
    BlinkCode, FiducialOptions, LedOptions,
};

/// `teachless detect` subcommands.
#[derive(Debug, Subcommand)]
pub enum DetectCommand {
    /// Blinking LEDs in a burst of colour frames (about 10, one size).
    Led {
        /// The burst's frames (PNG), in order.
        #[arg(long, required = true, num_args = 1..)]
        frames: Vec<PathBuf>,
        /// The tool's LEDs' blink codes, `PERIOD_FRAMES:DUTY` each (e.g. `3:0.5 5:0.5`): each
        /// detection is told which it blinks with (a fourth column, the code's index from 0).
        #[arg(long, num_args = 1.., value_parser = parse_code)]
        codes: Vec<BlinkCode>,
        /// Write a frame (the one where the LED is brightest) with the detections drawn (PNG).
        #[arg(long)]
        overlay: Option<PathBuf>,
    },
    /// The fixture's circular cues in one frame (the most confident `--cues`).
    Fiducials {
        /// The frame (PNG; colour or grey).
        #[arg(long)]
        image: PathBuf,
        /// How many cues the fixture has: the detector keeps this many, most confident first.
        #[arg(long, default_value_t = 3, value_parser = clap::value_parser!(u16).range(1..=6))]
        cues: u16,
        /// Write the frame with the detections drawn on it (PNG).
        #[arg(long)]
        overlay: Option<PathBuf>,
    },
}

/// A blink code from `PERIOD_FRAMES:DUTY` (period > 1 frame, duty strictly between 0 and 1).
fn parse_code(s: &str) -> Result<BlinkCode, String> {
    let (p, d) = s
        .split_once(':')
        .ok_or_else(|| format!("`{s}`: a code is PERIOD_FRAMES:DUTY, e.g. 3:0.5"))?;
    let number = |x: &str, what: &str| {
        x.trim()
            .parse::<f64>()
            .map_err(|_| format!("`{s}`: the {what} `{x}` is not a number"))
    };
    let (period_frames, duty) = (number(p, "period")?, number(d, "duty")?);
    if !(period_frames > 1.0 && period_frames <= 1000.0) {
        return Err(format!(
            "`{s}`: the period must be over 1 frame (and at most 1000)"
        ));
    }
    if !(duty > 0.0 && duty < 1.0) {
        return Err(format!("`{s}`: the duty must be between 0 and 1"));
    }
    Ok(BlinkCode {
        period_frames,
        duty,
    })
}

/// Runs a `detect` subcommand.
pub fn run(cmd: DetectCommand) -> anyhow::Result<()> {
    let stdout = std::io::stdout();
    let mut out = stdout.lock();
    match cmd {
        DetectCommand::Led {
            frames,
            codes,
            overlay,
        } => {
            let imgs = frames
                .iter()
                .map(|p| read_frame(p, true))
                .collect::<Result<Vec<_>, _>>()?;
            let refs: Vec<_> = imgs.iter().collect();
            let coded = detect_coded_leds(&refs, &LedOptions::default(), &codes)?;
            for (d, code) in &coded {
                if codes.is_empty() {
                    writeln!(out, "{},{},{}", d.uv.x, d.uv.y, d.confidence)?;
                } else {
                    let code = code.map(|c| c.to_string()).unwrap_or_default();
                    writeln!(out, "{},{},{},{code}", d.uv.x, d.uv.y, d.confidence)?;
                }
            }
            let leds: Vec<_> = coded.into_iter().map(|(d, _)| d).collect();
            if let Some(path) = overlay {
                // Draw on the frame where the most confident LED is brightest.
                let brightest = leds
                    .first()
                    .map(|d| {
                        let (u, v) = (d.uv.x.round() as u32, d.uv.y.round() as u32);
                        let cyan = |f: &image::RgbImage| {
                            f.get_pixel(u, v)[1] as u32 + f.get_pixel(u, v)[2] as u32
                        };
                        (0..imgs.len()).max_by_key(|&k| cyan(&imgs[k])).unwrap_or(0)
                    })
                    .unwrap_or(0);
                let mut img = imgs[brightest].clone();
                draw_leds(&mut img, &leds);
                write_png(&path, &img)?;
            }
        }
        DetectCommand::Fiducials {
            image,
            cues,
            overlay,
        } => {
            let img = read_frame(&image, false)?;
            let options = FiducialOptions {
                max_cues: cues.into(),
                ..FiducialOptions::default()
            };
            let cues = detect_fiducials(&img, &options);
            for d in &cues {
                writeln!(
                    out,
                    "{},{},{},{}",
                    d.uv.x, d.uv.y, d.radius_px, d.confidence
                )?;
            }
            if let Some(path) = overlay {
                let mut img = img;
                draw_fiducials(&mut img, &cues);
                write_png(&path, &img)?;
            }
        }
    }
    Ok(())
}
