//! OpenCV FileStorage YAML and ROS `camera_info` YAML files of an [`OpenCvCamera`].
//!
//! The OpenCV file is what `cv2.FileStorage` reads: `%YAML:1.0`, then `image_width`,
//! `image_height`, and `camera_matrix`, `distortion_coefficients`, `rvec`, `tvec` as
//! `!!opencv-matrix` (rows, cols, `dt: d`, data), `rvec`/`tvec` the way `cv2.projectPoints`
//! takes them (BF points into the camera frame, rad and m). The ROS file is
//! `camera_calibration_parsers`' layout (`camera_matrix`, `distortion_model`,
//! `distortion_coefficients`, `rectification_matrix`, `projection_matrix`); it has no pose, so
//! the pose is written as a comment.
//!
//! The reader takes this subset of YAML (top-level `key: value` lines and indented blocks of
//! `rows`, `cols`, `dt`, `data: [...]`, `#` comments), which is what OpenCV and ROS write;
//! no YAML crate reads OpenCV's `%YAML:1.0` directive and `!!opencv-matrix` tags as they are.

use std::collections::HashMap;
use std::fmt::Write as _;
use std::path::Path;

use nalgebra::Vector3;

use super::opencv_model::{DistortionModel, OpenCvCamera};
use crate::error::{read_text, Error, Result};

/// Writes `cam` as OpenCV FileStorage YAML, each line of `comment` as a `#` comment.
pub fn opencv_yaml(cam: &OpenCvCamera, comment: &str) -> String {
    let mut s = String::from("%YAML:1.0\n---\n");
    push_comment(&mut s, comment);
    let _ = writeln!(s, "image_width: {}", cam.width);
    let _ = writeln!(s, "image_height: {}", cam.height);
    let k = camera_matrix(cam);
    for (name, rows, cols, data) in [
        ("camera_matrix", 3, 3, k.to_vec()),
        (
            "distortion_coefficients",
            1,
            cam.distortion.len(),
            cam.distortion.clone(),
        ),
        ("rvec", 3, 1, cam.rvec.as_slice().to_vec()),
        ("tvec", 3, 1, cam.tvec.as_slice().to_vec()),
    ] {
        let _ = writeln!(
            s,
            "{name}: !!opencv-matrix\n   rows: {rows}\n   cols: {cols}\n   dt: d\n   data: [ {} ]",
            numbers(&data)
        );
    }
    s
}

/// Writes `cam` as a ROS `camera_info` YAML named `camera_name`; the pose (which
/// `camera_info` does not hold) and `comment` go into `#` comments.
pub fn ros_camera_info_yaml(cam: &OpenCvCamera, camera_name: &str, comment: &str) -> String {
    let mut s = String::new();
    push_comment(&mut s, comment);
    let _ = writeln!(
        s,
        "# pose (not part of camera_info), BF points into the camera frame as \
         cv2.projectPoints takes them:\n# rvec (rad): [ {} ]\n# tvec (m): [ {} ]",
        numbers(cam.rvec.as_slice()),
        numbers(cam.tvec.as_slice())
    );
    let model =
        DistortionModel::with_len(cam.distortion.len()).unwrap_or(DistortionModel::PlumbBob);
    let k = camera_matrix(cam);
    let p = [
        cam.fx, 0.0, cam.cx, 0.0, 0.0, cam.fy, cam.cy, 0.0, 0.0, 0.0, 1.0, 0.0,
    ];
    let _ = writeln!(s, "image_width: {}", cam.width);
    let _ = writeln!(s, "image_height: {}", cam.height);
    let _ = writeln!(s, "camera_name: {camera_name}");
    let block = |s: &mut String, name: &str, rows: usize, cols: usize, data: &[f64]| {
        let _ = writeln!(
            s,
            "{name}:\n  rows: {rows}\n  cols: {cols}\n  data: [ {} ]",
            numbers(data)
        );
    };
    block(&mut s, "camera_matrix", 3, 3, &k);
    let _ = writeln!(s, "distortion_model: {}", model.ros_name());
    block(
        &mut s,
        "distortion_coefficients",
        1,
        cam.distortion.len(),
        &cam.distortion,
    );
    block(
        &mut s,
        "rectification_matrix",
        3,
        3,
        &[1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0],
    );
    block(&mut s, "projection_matrix", 3, 4, &p);
    s
}

fn camera_matrix(cam: &OpenCvCamera) -> [f64; 9] {
    [cam.fx, 0.0, cam.cx, 0.0, cam.fy, cam.cy, 0.0, 0.0, 1.0]
}

fn push_comment(s: &mut String, comment: &str) {
    for line in comment.lines() {
        let _ = writeln!(s, "# {line}");
    }
}

/// Numbers in Rust's shortest round-trip form (so no precision is lost), comma separated.
pub(super) fn numbers(x: &[f64]) -> String {
    x.iter()
        .map(|v| format!("{v:?}"))
        .collect::<Vec<_>>()
        .join(", ")
}

/// What [`read_opencv_yaml`] found besides the camera.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct OpenCvFileNotes {
    /// The file had no `rvec`/`tvec`: the camera is at the BF origin looking along +z.
    pub pose_missing: bool,
}

/// Reads an OpenCV FileStorage YAML (or a ROS `camera_info` YAML, whose keys are the same but
/// for the pose) into a camera. Needs `image_width`, `image_height`, `camera_matrix` (3×3, no
/// skew: `cv2.projectPoints` ignores it) and `distortion_coefficients` (4, 5 or 8 numbers);
/// `rvec` and `tvec` (3 numbers each) are optional together.
pub fn read_opencv_yaml(path: &Path) -> Result<(OpenCvCamera, OpenCvFileNotes)> {
    let text = read_text(path)?;
    parse_opencv_yaml(&text, path)
}

/// [`read_opencv_yaml`] of a text; `path` names it in errors.
pub fn parse_opencv_yaml(text: &str, path: &Path) -> Result<(OpenCvCamera, OpenCvFileNotes)> {
    let entries = parse_entries(text, path)?;
    let err = |line: usize, message: String| Error::Parse {
        path: path.to_path_buf(),
        line,
        message,
    };
    let get = |key: &str| entries.get(key);
    let scalar_u32 =
        |key: &str| -> Result<u32> {
            match get(key) {
                Some(Entry {
                    line,
                    value: Value::Scalar(v),
                }) => v.parse::<u32>().ok().filter(|&n| n > 0).ok_or_else(|| {
                    err(*line, format!("`{key}: {v}` is not a positive pixel count"))
                }),
                Some(Entry { line, .. }) => Err(err(*line, format!("`{key}` is not a number"))),
                None => Err(err(0, format!("`{key}` is missing"))),
            }
        };
    let matrix = |key: &str, shapes: &[(usize, usize)]| -> Result<Option<(usize, Vec<f64>)>> {
        match get(key) {
            None => Ok(None),
            Some(Entry {
                line,
                value: Value::Matrix { rows, cols, data },
            }) => {
                if !shapes.contains(&(*rows, *cols)) {
                    return Err(err(
                        *line,
                        format!("`{key}` is {rows}×{cols}; expected one of {shapes:?}"),
                    ));
                }
                Ok(Some((*line, data.clone())))
            }
            Some(Entry { line, .. }) => Err(err(
                *line,
                format!("`{key}` is not a matrix (rows, cols, data)"),
            )),
        }
    };
    let width = scalar_u32("image_width")?;
    let height = scalar_u32("image_height")?;
    let (kline, k) = matrix("camera_matrix", &[(3, 3)])?
        .ok_or_else(|| err(0, "`camera_matrix` is missing".into()))?;
    if k[1] != 0.0 {
        return Err(err(
            kline,
            format!(
                "`camera_matrix` has a skew K[0][1] = {}: cv2.projectPoints ignores it, and \
                 teachless reads skew-free camera matrices only",
                k[1]
            ),
        ));
    }
    if k[3] != 0.0 || k[6] != 0.0 || k[7] != 0.0 || k[8] != 1.0 {
        return Err(err(
            kline,
            format!(
                "`camera_matrix` is not [fx 0 cx; 0 fy cy; 0 0 1]: its rows are {:?}",
                k.chunks(3).collect::<Vec<_>>()
            ),
        ));
    }
    let dist_shapes = [(1, 4), (4, 1), (1, 5), (5, 1), (1, 8), (8, 1)];
    let (_, distortion) = match matrix("distortion_coefficients", &dist_shapes)? {
        Some(d) => d,
        None => matrix("dist_coeffs", &dist_shapes)?
            .ok_or_else(|| err(0, "`distortion_coefficients` is missing".into()))?,
    };
    let vec3 = [(3, 1), (1, 3)];
    let (rvec, tvec, pose_missing) = match (matrix("rvec", &vec3)?, matrix("tvec", &vec3)?) {
        (Some((_, r)), Some((_, t))) => (
            Vector3::new(r[0], r[1], r[2]),
            Vector3::new(t[0], t[1], t[2]),
            false,
        ),
        (None, None) => (Vector3::zeros(), Vector3::zeros(), true),
        (Some((line, _)), None) | (None, Some((line, _))) => {
            return Err(err(
                line,
                "only one of `rvec` and `tvec` is given: the pose needs both".into(),
            ))
        }
    };
    let cam = OpenCvCamera {
        fx: k[0],
        fy: k[4],
        cx: k[2],
        cy: k[5],
        distortion,
        rvec,
        tvec,
        width,
        height,
    };
    cam.validate().map_err(|e| err(kline, e.to_string()))?;
    Ok((cam, OpenCvFileNotes { pose_missing }))
}

/// A top-level value of the YAML subset.
#[derive(Debug, Clone)]
enum Value {
    Scalar(String),
    Matrix {
        rows: usize,
        cols: usize,
        data: Vec<f64>,
    },
}

#[derive(Debug, Clone)]
struct Entry {
    /// 1-based line of the key.
    line: usize,
    value: Value,
}

/// The top-level entries of the YAML subset, by key.
fn parse_entries(text: &str, path: &Path) -> Result<HashMap<String, Entry>> {
    let err = |line: usize, message: String| Error::Parse {
        path: path.to_path_buf(),
        line,
        message,
    };
    let lines: Vec<&str> = text.lines().collect();
    let mut out: HashMap<String, Entry> = HashMap::new();
    let mut i = 0;
    while i < lines.len() {
        let lineno = i + 1;
        let raw = lines[i];
        i += 1;
        let line = raw.trim();
        if line.is_empty() || line.starts_with('#') || line.starts_with('%') || line == "---" {
            continue;
        }
        if raw.starts_with([' ', '\t']) {
            return Err(err(
                lineno,
                format!("an indented line outside a block: `{line}`"),
            ));
        }
        let Some((key, rest)) = line.split_once(':') else {
            return Err(err(
                lineno,
                format!("expected `key: value`, found `{line}`"),
            ));
        };
        let key = key.trim().to_string();
        let rest = rest.trim();
        if out.contains_key(&key) {
            return Err(err(lineno, format!("`{key}` given twice")));
        }
        let value = if rest.is_empty() || rest.starts_with("!!") {
            // A block: the indented lines that follow, `data: [...]` possibly over many lines.
            let mut fields: HashMap<String, String> = HashMap::new();
            while i < lines.len() && lines[i].starts_with([' ', '\t']) {
                let l = lines[i].trim();
                i += 1;
                if l.is_empty() || l.starts_with('#') {
                    continue;
                }
                let Some((k, v)) = l.split_once(':') else {
                    return Err(err(
                        i,
                        format!("expected `key: value` in `{key}`, found `{l}`"),
                    ));
                };
                let mut v = v.trim().to_string();
                if v.starts_with('[') {
                    while !v.contains(']') && i < lines.len() {
                        v.push(' ');
                        v.push_str(lines[i].trim());
                        i += 1;
                    }
                }
                fields.insert(k.trim().to_string(), v);
            }
            let field = |name: &str| {
                fields
                    .get(name)
                    .ok_or_else(|| err(lineno, format!("`{key}` has no `{name}`")))
            };
            let count = |name: &str| -> Result<usize> {
                field(name)?
                    .parse::<usize>()
                    .map_err(|_| err(lineno, format!("`{key}.{name}` is not a count")))
            };
            let (rows, cols) = (count("rows")?, count("cols")?);
            let data = field("data")?;
            let inner = data
                .strip_prefix('[')
                .and_then(|d| d.trim_end().strip_suffix(']'))
                .ok_or_else(|| err(lineno, format!("`{key}.data` is not a `[ ... ]` list")))?;
            let data = inner
                .split(',')
                .map(str::trim)
                .filter(|t| !t.is_empty())
                .map(|t| match t.parse::<f64>() {
                    Ok(x) if x.is_finite() => Ok(x),
                    _ => Err(err(
                        lineno,
                        format!("`{key}.data`: `{t}` is not a finite number"),
                    )),
                })
                .collect::<Result<Vec<f64>>>()?;
            if data.len() != rows * cols {
                return Err(err(
                    lineno,
                    format!(
                        "`{key}` is {rows}×{cols} but its data has {} numbers",
                        data.len()
                    ),
                ));
            }
            Value::Matrix { rows, cols, data }
        } else {
            Value::Scalar(rest.trim_matches('"').to_string())
        };
        out.insert(
            key,
            Entry {
                line: lineno,
                value,
            },
        );
    }
    Ok(out)
}
