//! `teachless camera ...`: project, fit and triangulate with CAHVOR models.
//!
//! CSV in and out (see [`crate::table`]); output has no header, one row per input row, numbers
//! in Rust's shortest round-trip form, so no precision is lost (≥ 17 significant digits where
//! needed).

use std::io::Write;
use std::path::PathBuf;

use anyhow::Context;
use clap::Subcommand;
use nalgebra::{Vector2, Vector3};

use crate::camera::{
    fit_cahvor, fit_cahvor_from_dlt, point_spread_ratio, triangulate, CameraModelFile, FitOptions,
    FitStatus, Observation,
};
use crate::table::read_table;

/// The thinnest spread of a fit's 3-D points over their widest that `camera fit` accepts
/// (see [`point_spread_ratio`]): 5 %.
pub const MIN_SPREAD_RATIO: f64 = 0.05;

/// `teachless camera` subcommands.
#[derive(Debug, Subcommand)]
pub enum CameraCommand {
    /// Project 3-D points (CSV rows `x,y,z`, metres) through a model; prints `u,v` (px).
    Project {
        /// The camera model (.cahvor).
        #[arg(long)]
        model: PathBuf,
        /// CSV of `x,y,z` rows (an optional header line is skipped).
        #[arg(long)]
        points: PathBuf,
    },
    /// Fit a CAHVOR model to CSV rows `x,y,z,u,v[,w]` (m, px, weight); writes a .cahvor file.
    Fit {
        /// CSV of `x,y,z,u,v[,w]` rows.
        #[arg(long)]
        points: PathBuf,
        /// Output model file (.cahvor), written atomically.
        #[arg(long)]
        out: PathBuf,
        /// Start from this model instead of the DLT.
        #[arg(long)]
        initial: Option<PathBuf>,
        /// Image width and height (px) to record in the file.
        #[arg(long, num_args = 2, value_names = ["W", "H"])]
        dimensions: Option<Vec<u32>>,
        /// Also fit r0 (normally held: it is nearly degenerate with the focal lengths).
        #[arg(long)]
        fit_r0: bool,
        /// Report the fit as diverged above this RMS (px).
        #[arg(long, default_value_t = FitOptions::default().max_rms_px)]
        max_rms_px: f64,
    },
    /// Triangulate CSV rows `u1,v1,u2,v2,...` (px, one pair per `--model`, in order); prints
    /// `x,y,z` (m).
    Triangulate {
        /// Camera models (.cahvor), at least two, in the order of the CSV's column pairs.
        #[arg(long = "model", required = true, num_args = 1)]
        models: Vec<PathBuf>,
        /// CSV of pixel rows.
        #[arg(long)]
        points: PathBuf,
    },
}

/// Runs a `camera` subcommand.
pub fn run(cmd: CameraCommand) -> anyhow::Result<()> {
    let stdout = std::io::stdout();
    let mut out = std::io::BufWriter::new(stdout.lock());
    match cmd {
        CameraCommand::Project { model, points } => {
            let m = CameraModelFile::read(&model)?.model;
            let rows = read_table(&points, 3, 3, &["x", "y", "z"])?;
            // Every point first: a bad row prints nothing (not the rows before it).
            let uvs = rows
                .iter()
                .enumerate()
                .map(|(i, r)| {
                    m.project_checked(&Vector3::new(r[0], r[1], r[2]), i)
                        .with_context(|| format!("{}: data row {}", points.display(), i + 1))
                })
                .collect::<anyhow::Result<Vec<_>>>()?;
            for uv in uvs {
                writeln!(out, "{},{}", uv.x, uv.y)?;
            }
        }
        CameraCommand::Fit {
            points,
            out: out_path,
            initial,
            dimensions,
            fit_r0,
            max_rms_px,
        } => {
            let rows = read_table(&points, 5, 6, &["x", "y", "z", "u", "v", "w"])?;
            let obs: Vec<Observation> = rows
                .iter()
                .map(|r| Observation {
                    point: Vector3::new(r[0], r[1], r[2]),
                    uv: Vector2::new(r[3], r[4]),
                    weight: r.get(5).copied().unwrap_or(1.0),
                })
                .collect();
            let options = FitOptions {
                hold_r0: !fit_r0,
                max_rms_px,
                ..FitOptions::default()
            };
            let (report, dims_in) = match &initial {
                Some(path) => {
                    let f = CameraModelFile::read(path)?;
                    (fit_cahvor(&obs, &f.model, &options), f.dimensions)
                }
                None => (fit_cahvor_from_dlt(&obs, &options), None),
            };
            // Points that do not span a volume do not determine the model off their plane: said
            // so whether the fit failed on them (the DLT start would blame something else) or
            // converged (to a model right only on their plane); too few points first.
            if !matches!(report, Err(crate::Error::TooFewPoints { .. })) {
                let spread = point_spread_ratio(&obs.iter().map(|o| o.point).collect::<Vec<_>>());
                anyhow::ensure!(
                    spread >= MIN_SPREAD_RATIO,
                    "{}: the 3-D points are nearly coplanar or collinear: their thinnest spread \
                     is {:.1} % of their widest (at least {:.0} % needed), so the model is not \
                     determined off their plane; add points at other depths",
                    points.display(),
                    spread * 100.0,
                    MIN_SPREAD_RATIO * 100.0
                );
            }
            let report = report.with_context(|| format!("fitting {}", points.display()))?;
            // A model written from a fit that did not converge looks like any other file and
            // misleads whoever reads it.
            anyhow::ensure!(
                report.status == FitStatus::Converged,
                "{}: the fit did not converge ({:?} after {} evaluations, RMS {:.3} px): the \
                 points may not determine the model",
                points.display(),
                report.status,
                report.evaluations,
                report.rms_px
            );
            let dims = match dimensions.as_deref() {
                Some([w, h]) => Some((*w, *h)),
                _ => dims_in,
            };
            if let Some((w, h)) = dims {
                anyhow::ensure!(
                    w > 0 && h > 0,
                    "--dimensions {w} {h}: an image is at least one pixel wide and high"
                );
            }
            let mut file = CameraModelFile::new(report.model, dims);
            file.covariance = Some(report.covariance);
            file.write(
                &out_path,
                &format!(
                    "teachless camera fit of {} ({} points): RMS {:.6} px, {} iterations, {:?}",
                    points.display(),
                    obs.len(),
                    report.rms_px,
                    report.iterations,
                    report.status
                ),
            )?;
            writeln!(
                out,
                "rms_px={:.6} iterations={} evaluations={} status={:?} points={} out={}",
                report.rms_px,
                report.iterations,
                report.evaluations,
                report.status,
                obs.len(),
                out_path.display()
            )?;
        }
        CameraCommand::Triangulate { models, points } => {
            if models.len() < 2 {
                anyhow::bail!("triangulation needs at least two --model files");
            }
            let ms = models
                .iter()
                .map(|p| CameraModelFile::read(p).map(|f| f.model))
                .collect::<Result<Vec<_>, _>>()?;
            let n = 2 * ms.len();
            let names: Vec<String> = (1..=ms.len())
                .flat_map(|k| [format!("u{k}"), format!("v{k}")])
                .collect();
            let names: Vec<&str> = names.iter().map(String::as_str).collect();
            let rows = read_table(&points, n, n, &names)?;
            // Every row first: a bad row prints nothing (not the rows before it).
            let xyz = rows
                .iter()
                .enumerate()
                .map(|(i, r)| {
                    let uvs: Vec<Vector2<f64>> = (0..ms.len())
                        .map(|k| Vector2::new(r[2 * k], r[2 * k + 1]))
                        .collect();
                    triangulate(&ms, &uvs)
                        .with_context(|| format!("{}: data row {}", points.display(), i + 1))
                })
                .collect::<anyhow::Result<Vec<_>>>()?;
            for t in xyz {
                writeln!(out, "{},{},{}", t.point.x, t.point.y, t.point.z)?;
            }
        }
    }
    out.flush()?;
    Ok(())
}
