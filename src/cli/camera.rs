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
    cahvor_from_opencv, cameramodel_text, fit_cahvor, fit_cahvor_from_dlt, opencv_from_cahvor,
    opencv_yaml, point_spread_ratio, read_cameramodel, read_opencv_yaml, ros_camera_info_yaml,
    skew_rad, skew_reader_error_px, triangulate, CameraModelFile, CameraModelRead, Conversion,
    DistortionModel, FitOptions, FitStatus, Observation, SkewReport,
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
        /// Hold the image axes orthogonal (no skew, θ = −π/2), so that mrcal, OpenCV and ROS
        /// read the model exactly; the default fits the paper's full 18-parameter model.
        #[arg(long)]
        no_skew: bool,
    },
    /// Convert a model: `--model M.cahvor --to cameramodel|opencv|ros`, or `--from
    /// opencv|cameramodel --model F` into a .cahvor. Prints the conversion's residual over the
    /// image (`residual_rms_px=… residual_max_px=…`, 0 where it is exact).
    Convert {
        /// The model to convert: a .cahvor with `--to`, an OpenCV YAML or mrcal .cameramodel
        /// with `--from`.
        #[arg(long)]
        model: PathBuf,
        /// Write this format from a .cahvor.
        #[arg(
            long,
            value_enum,
            conflicts_with = "from",
            required_unless_present = "from"
        )]
        to: Option<ModelFormat>,
        /// Read this format into a .cahvor.
        #[arg(long, value_enum)]
        from: Option<ForeignFormat>,
        /// Output file, written atomically.
        #[arg(long)]
        out: PathBuf,
        /// Image width and height (px), for a .cahvor without `Dimensions`.
        #[arg(long, num_args = 2, value_names = ["W", "H"])]
        dimensions: Option<Vec<u32>>,
        /// OpenCV's distortion model for `--to opencv|ros`.
        #[arg(long, value_enum, default_value = "plumb_bob")]
        distortion: DistortionModel,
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

/// What `camera convert --to` writes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum ModelFormat {
    /// mrcal's `.cameramodel` (LENSMODEL_CAHVOR and the pose).
    Cameramodel,
    /// OpenCV FileStorage YAML (camera matrix, distortion, `rvec`/`tvec`, image size).
    Opencv,
    /// ROS `camera_info` YAML (the pose in a comment).
    Ros,
}

/// What `camera convert --from` reads.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum ForeignFormat {
    /// OpenCV FileStorage YAML (or ROS `camera_info` YAML, with no pose).
    Opencv,
    /// mrcal's `.cameramodel` (CAHVOR, pinhole or OpenCV 4/5/8 lens models).
    Cameramodel,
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
            no_skew,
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
                no_skew,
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
            let skew = SkewReport::of(&report.model, dims)?;
            let mut file = CameraModelFile::new(report.model, dims);
            file.covariance = Some(report.covariance);
            file.write(
                &out_path,
                &format!(
                    "teachless camera fit{} of {} ({} points): RMS {:.6} px, {} iterations, \
                     {:?}\n{}",
                    if no_skew { " --no-skew" } else { "" },
                    points.display(),
                    obs.len(),
                    report.rms_px,
                    report.iterations,
                    report.status,
                    skew.comment()
                ),
            )?;
            writeln!(
                out,
                "rms_px={:.6} iterations={} evaluations={} status={:?} points={} \
                 skew_rad={:.3e} skew_reader_max_px={:.6} mrcal_cahvor_max_px={:.6} out={}",
                report.rms_px,
                report.iterations,
                report.evaluations,
                report.status,
                obs.len(),
                skew.skew_rad,
                skew.reader_max_px,
                skew.mrcal_cahvor_max_px,
                out_path.display()
            )?;
            if skew.reader_max_px.max(skew.mrcal_cahvor_max_px) > SKEW_WARN_PX {
                eprintln!("warning: {}", skew.comment());
            }
        }
        CameraCommand::Convert {
            model,
            to,
            from,
            out: out_path,
            dimensions,
            distortion,
        } => {
            let dims = match dimensions.as_deref() {
                Some([w, h]) => {
                    anyhow::ensure!(
                        *w > 0 && *h > 0,
                        "--dimensions {w} {h}: an image is at least one pixel wide and high"
                    );
                    Some((*w, *h))
                }
                _ => None,
            };
            let line = match (to, from) {
                (Some(to), _) => convert_to(&model, to, &out_path, dims, distortion)?,
                (None, Some(from)) => convert_from(&model, from, &out_path)?,
                (None, None) => anyhow::bail!("give --to FORMAT or --from FORMAT"),
            };
            writeln!(out, "{line}")?;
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

/// The skew a fitted model may carry that `camera fit` warns about: above this, a reader that
/// ignores skew is off by more than a hundredth of a pixel somewhere in the image.
pub const SKEW_WARN_PX: f64 = 0.01;

/// The image size of a .cahvor for a conversion: `--dimensions`, else the file's.
fn conversion_image(
    path: &std::path::Path,
    file: Option<(u32, u32)>,
    given: Option<(u32, u32)>,
) -> anyhow::Result<(u32, u32)> {
    given.or(file).with_context(|| {
        format!(
            "{}: the model has no `Dimensions`; give the image size with --dimensions W H",
            path.display()
        )
    })
}

fn residual_fields<T>(c: &Conversion<T>) -> String {
    format!(
        "residual_rms_px={:.3e} residual_max_px={:.3e} exact={}",
        c.residual_rms_px,
        c.residual_max_px,
        c.is_exact()
    )
}

/// `camera convert --to`: writes the converted file and returns the line to print.
fn convert_to(
    path: &std::path::Path,
    to: ModelFormat,
    out_path: &std::path::Path,
    dims: Option<(u32, u32)>,
    distortion: DistortionModel,
) -> anyhow::Result<String> {
    let file = CameraModelFile::read(path)?;
    let (w, h) = conversion_image(path, file.dimensions, dims)?;
    let m = file.model;
    let source = format!("teachless camera convert of {}", path.display());
    let (text, fields) = match to {
        ModelFormat::Cameramodel => {
            // mrcal's CAHVOR is ours without the skew: what dropping it costs is the residual.
            let max = skew_reader_error_px(&m, w, h)?;
            let fields = format!(
                "residual_max_px={max:.3e} exact={} skew_rad={:.3e}",
                max < crate::camera::EXACT_PX,
                skew_rad(&m)
            );
            let text = cameramodel_text(&m, w, h, &format!("{source}\n{fields}"))?;
            (text, fields)
        }
        ModelFormat::Opencv | ModelFormat::Ros => {
            let conv = opencv_from_cahvor(&m, w, h, distortion)
                .with_context(|| format!("converting {}", path.display()))?;
            let fields = residual_fields(&conv);
            let how = if conv.is_exact() {
                "exact (O = A, no skew)".to_string()
            } else {
                format!(
                    "the best fit of OpenCV's {} model over the {w}x{h} image (O differs from A \
                     or the axes are skewed)",
                    distortion.ros_name()
                )
            };
            let comment = format!("{source}: {how}\n{fields}");
            let text = if to == ModelFormat::Opencv {
                opencv_yaml(&conv.model, &comment)
            } else {
                let name = path
                    .file_stem()
                    .map(|s| s.to_string_lossy().into_owned())
                    .unwrap_or_else(|| "camera".into());
                ros_camera_info_yaml(&conv.model, &name, &comment)
            };
            (text, fields)
        }
    };
    crate::atomic_file::write_atomic(out_path, text.as_bytes())?;
    Ok(format!("{fields} out={}", out_path.display()))
}

/// `camera convert --from`: writes the .cahvor and returns the line to print.
fn convert_from(
    path: &std::path::Path,
    from: ForeignFormat,
    out_path: &std::path::Path,
) -> anyhow::Result<String> {
    let (conv, dims, note) = match from {
        ForeignFormat::Opencv => {
            let (cam, notes) = read_opencv_yaml(path)?;
            let dims = (cam.width, cam.height);
            let conv = cahvor_from_opencv(&cam)
                .with_context(|| format!("converting {}", path.display()))?;
            let note = if notes.pose_missing {
                " (no rvec/tvec in the file: the camera is at the BF origin looking along +z; \
                 the preplan fits the pose)"
            } else {
                ""
            };
            (conv, dims, note)
        }
        ForeignFormat::Cameramodel => match read_cameramodel(path)? {
            CameraModelRead::Cahvor(m, dims) => (
                Conversion {
                    model: m,
                    residual_rms_px: 0.0,
                    residual_max_px: 0.0,
                },
                dims,
                "",
            ),
            CameraModelRead::OpenCv(cam) => {
                let dims = (cam.width, cam.height);
                let conv = cahvor_from_opencv(&cam)
                    .with_context(|| format!("converting {}", path.display()))?;
                (conv, dims, "")
            }
        },
    };
    let fields = residual_fields(&conv);
    CameraModelFile::new(conv.model, Some(dims)).write(
        out_path,
        &format!(
            "teachless camera convert --from of {}{note}\n{fields}",
            path.display()
        ),
    )?;
    Ok(format!("{fields} out={}{note}", out_path.display()))
}
