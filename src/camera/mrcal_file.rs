//! mrcal's `.cameramodel` files of a CAHVOR model (`LENSMODEL_CAHVOR`).
//!
//! mrcal writes a Python dict: `lensmodel`, `intrinsics`, `extrinsics` (`rt_fromref`: the
//! Rodrigues vector and translation that map reference points, BF here, into the camera frame),
//! `imagersize`. Its CAHVOR intrinsics are `fx fy cx cy α β r0 r1 r2`: `fx = Hs`, `fy = Vs`,
//! `cx = Hc`, `cy = Vc`, and the distortion axis in the camera frame is
//! `O_cam = (sin α cos β, sin β, cos α cos β)` (mrcal `cahvor.py`). mrcal's CAHVOR has no skew:
//! a model with skew is written with its axes orthogonalised ([`super::skew_dropped`]), and the
//! writer's caller reports what that costs ([`super::skew_reader_error_px`]).
//!
//! The reader takes what mrcal writes (comments, single-quoted keys, trailing commas) for the
//! lens models `LENSMODEL_CAHVOR`, `LENSMODEL_PINHOLE` and `LENSMODEL_OPENCV4/5/8`; the last
//! are returned as an [`OpenCvCamera`] for [`super::cahvor_from_opencv`].

use std::fmt::Write as _;
use std::path::Path;

use nalgebra::{Isometry3, Vector3};

use super::cahvor::Cahvor;
use super::opencv_file::numbers;
use super::opencv_model::OpenCvCamera;
use super::pinhole::{Intrinsics, Pinhole};
use crate::error::{read_text, Error, Result};

/// Writes `m` as an mrcal `.cameramodel` text for a `width × height` image, each line of
/// `comment` as a `#` comment. Numbers in Rust's shortest round-trip form.
pub fn cameramodel_text(m: &Cahvor, width: u32, height: u32, comment: &str) -> Result<String> {
    m.validate()?;
    // The pinhole part with the axes orthogonalised: the skew-free reading of the model.
    let pin = Pinhole::from_cahv(&m.cahv())?;
    let (k, pose) = (pin.k, pin.camera_from_world);
    let o = pose.rotation * m.o;
    let alpha = o.x.atan2(o.z);
    let beta = o.y.clamp(-1.0, 1.0).asin();
    let r = pose.rotation.scaled_axis();
    let t = pose.translation.vector;
    let list = numbers;
    let mut s = String::new();
    for line in comment.lines() {
        let _ = writeln!(s, "# {line}");
    }
    let _ = writeln!(s, "{{\n    'lensmodel':  'LENSMODEL_CAHVOR',\n");
    let _ = writeln!(
        s,
        "    # intrinsics are fx,fy,cx,cy,alpha,beta,r0,r1,r2\n    'intrinsics': [ {} ],\n",
        list(&[k.fx, k.fy, k.cx, k.cy, alpha, beta, m.r[0], m.r[1], m.r[2]])
    );
    let _ = writeln!(
        s,
        "    # extrinsics are rt_fromref (BF into the camera frame: rad, m)\n    'extrinsics': [ {} ],\n",
        list(&[r.x, r.y, r.z, t.x, t.y, t.z])
    );
    let _ = writeln!(s, "    'imagersize': [ {width}, {height} ],\n}}");
    Ok(s)
}

/// A model read from a `.cameramodel` file.
#[derive(Debug, Clone)]
pub enum CameraModelRead {
    /// A CAHVOR or pinhole model (exact), and the image size.
    Cahvor(Cahvor, (u32, u32)),
    /// An OpenCV model (`LENSMODEL_OPENCV4/5/8`), to be converted.
    OpenCv(OpenCvCamera),
}

/// Reads an mrcal `.cameramodel` file.
pub fn read_cameramodel(path: &Path) -> Result<CameraModelRead> {
    let text = read_text(path)?;
    parse_cameramodel(&text, path)
}

/// [`read_cameramodel`] of a text; `path` names it in errors.
pub fn parse_cameramodel(text: &str, path: &Path) -> Result<CameraModelRead> {
    let err = |message: String| Error::Parse {
        path: path.to_path_buf(),
        line: 0,
        message,
    };
    let json = python_dict_to_json(text);
    let value: serde_json::Value = serde_json::from_str(&json).map_err(|e| Error::Parse {
        path: path.to_path_buf(),
        line: e.line(),
        message: format!("not an mrcal .cameramodel dict: {e}"),
    })?;
    let numbers = |key: &str| -> Result<Option<Vec<f64>>> {
        match value.get(key) {
            None => Ok(None),
            Some(serde_json::Value::Array(items)) => items
                .iter()
                .map(|v| {
                    v.as_f64()
                        .filter(|x| x.is_finite())
                        .ok_or_else(|| err(format!("`{key}` holds `{v}`, not a finite number")))
                })
                .collect::<Result<Vec<f64>>>()
                .map(Some),
            Some(other) => Err(err(format!("`{key}` is `{other}`, not a list of numbers"))),
        }
    };
    let lensmodel = value
        .get("lensmodel")
        .and_then(|v| v.as_str())
        .ok_or_else(|| err("`lensmodel` is missing or not a string".into()))?;
    let intrinsics = numbers("intrinsics")?.ok_or_else(|| err("`intrinsics` is missing".into()))?;
    let extrinsics = numbers("extrinsics")?.unwrap_or_else(|| vec![0.0; 6]);
    if extrinsics.len() != 6 {
        return Err(err(format!(
            "`extrinsics` has {} numbers; rt_fromref has 6",
            extrinsics.len()
        )));
    }
    let size = numbers("imagersize")?.ok_or_else(|| err("`imagersize` is missing".into()))?;
    let dims = match size.as_slice() {
        [w, h] if *w >= 1.0 && *h >= 1.0 && w.fract() == 0.0 && h.fract() == 0.0 => {
            (*w as u32, *h as u32)
        }
        _ => {
            return Err(err(format!(
                "`imagersize` is {size:?}; expected two positive whole pixel counts"
            )))
        }
    };
    let expected = match lensmodel {
        "LENSMODEL_CAHVOR" => 9,
        "LENSMODEL_PINHOLE" => 4,
        "LENSMODEL_OPENCV4" => 8,
        "LENSMODEL_OPENCV5" => 9,
        "LENSMODEL_OPENCV8" => 12,
        other => {
            return Err(err(format!(
                "lens model `{other}` is not read (LENSMODEL_CAHVOR, LENSMODEL_PINHOLE and \
                 LENSMODEL_OPENCV4/5/8 are)"
            )))
        }
    };
    if intrinsics.len() != expected {
        return Err(err(format!(
            "{lensmodel} has {expected} intrinsics; the file gives {}",
            intrinsics.len()
        )));
    }
    let rvec = Vector3::new(extrinsics[0], extrinsics[1], extrinsics[2]);
    let tvec = Vector3::new(extrinsics[3], extrinsics[4], extrinsics[5]);
    let (fx, fy, cx, cy) = (intrinsics[0], intrinsics[1], intrinsics[2], intrinsics[3]);
    if !(fx > 0.0 && fy > 0.0) {
        return Err(err(format!(
            "focal lengths fx = {fx}, fy = {fy} px must be positive"
        )));
    }
    if lensmodel.starts_with("LENSMODEL_OPENCV") {
        return Ok(CameraModelRead::OpenCv(OpenCvCamera {
            fx,
            fy,
            cx,
            cy,
            distortion: intrinsics[4..].to_vec(),
            rvec,
            tvec,
            width: dims.0,
            height: dims.1,
        }));
    }
    let pose = Isometry3::new(tvec, rvec);
    let linear = Cahvor::from(
        Pinhole {
            k: Intrinsics { fx, fy, cx, cy },
            camera_from_world: pose,
        }
        .to_cahv(),
    );
    let (o, r) = if lensmodel == "LENSMODEL_CAHVOR" {
        let (alpha, beta) = (intrinsics[4], intrinsics[5]);
        let o_cam = Vector3::new(
            alpha.sin() * beta.cos(),
            beta.sin(),
            alpha.cos() * beta.cos(),
        );
        (
            pose.rotation.inverse() * o_cam,
            Vector3::new(intrinsics[6], intrinsics[7], intrinsics[8]),
        )
    } else {
        (linear.a, Vector3::zeros())
    };
    let model = Cahvor { o, r, ..linear };
    model.validate().map_err(|e| err(e.to_string()))?;
    Ok(CameraModelRead::Cahvor(model, dims))
}

/// The JSON of the Python literal mrcal writes: `#` comments dropped (outside strings),
/// single quotes made double, trailing commas before `]` and `}` dropped. mrcal reads it with
/// Python's `ast.literal_eval`; this covers the literals its writer produces (strings, numbers,
/// lists, dicts), which is all this reader looks at.
fn python_dict_to_json(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    let mut quote: Option<char> = None;
    let mut chars = text.chars().peekable();
    while let Some(c) = chars.next() {
        match quote {
            Some(q) => {
                if c == '\\' {
                    out.push(c);
                    if let Some(n) = chars.next() {
                        out.push(n);
                    }
                } else if c == q {
                    out.push('"');
                    quote = None;
                } else if c == '"' {
                    out.push_str("\\\"");
                } else {
                    out.push(c);
                }
            }
            None => match c {
                '#' => {
                    for n in chars.by_ref() {
                        if n == '\n' {
                            out.push('\n');
                            break;
                        }
                    }
                }
                '\'' | '"' => {
                    quote = Some(c);
                    out.push('"');
                }
                _ => out.push(c),
            },
        }
    }
    // Trailing commas: a comma followed (after blanks) by a closing bracket.
    let mut clean = String::with_capacity(out.len());
    let bytes: Vec<char> = out.chars().collect();
    for (i, &c) in bytes.iter().enumerate() {
        if c == ',' {
            let next = bytes[i + 1..].iter().find(|c| !c.is_whitespace());
            if matches!(next, Some(']') | Some('}')) {
                continue;
            }
        }
        clean.push(c);
    }
    clean
}
