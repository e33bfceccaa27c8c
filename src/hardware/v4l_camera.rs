//! V4L2 capture (feature `v4l`): the cell's cameras with exposure and gain fixed (no auto
//! exposure, so the LED's brightness means the same in every burst), both cameras streaming
//! at once, and each burst's frames paired by their driver timestamps, so that frame k of
//! one camera and frame k of the other were exposed together.
//!
//! The `v4l` crate does the ioctls and buffer mapping; what it lacks — the fixed-exposure
//! setup, the pairing and the conversion of the camera's pixel format to RGB — is here.

use std::io;

use image::RgbImage;
use v4l::buffer::Type;
use v4l::control::{Control, Value};
use v4l::io::mmap::Stream;
use v4l::io::traits::CaptureStream;
use v4l::video::Capture;
use v4l::{Device, FourCC};

use super::cameras::CameraSource;
use super::cell_file::CameraConfig;
use super::frame_pairing::pair_by_timestamp;
use crate::error::{Error, Result};

/// V4L2 control ids (linux/v4l2-controls.h).
const CID_EXPOSURE_AUTO: u32 = 0x009a_0901;
const CID_EXPOSURE_ABSOLUTE: u32 = 0x009a_0902;
const CID_GAIN: u32 = 0x0098_0913;
/// `V4L2_EXPOSURE_MANUAL`.
const EXPOSURE_MANUAL: i64 = 1;

/// One opened camera.
struct Camera {
    path: String,
    device: Device,
    width: u32,
    height: u32,
    fourcc: FourCC,
}

/// The cell's cameras over V4L2.
pub struct V4lCameras {
    cameras: Vec<Camera>,
    burst_frames: usize,
    pair_within_s: f64,
    /// Paired bursts of the last capture not yet handed out, per camera.
    pending: Vec<Option<Vec<RgbImage>>>,
}

fn v4l_err(path: &str, what: &str, e: io::Error) -> Error {
    Error::InvalidArgument {
        name: format!("camera {path}"),
        message: format!("{what}: {e}"),
    }
}

impl V4lCameras {
    /// Opens the `[cameras] devices` (one per camera of the scene), fixing exposure and gain.
    pub fn open(config: &CameraConfig, cameras: usize) -> Result<Self> {
        if config.devices.len() != cameras {
            return Err(Error::InvalidArgument {
                name: "cameras.devices".into(),
                message: format!(
                    "{} devices for the scene's {cameras} cameras",
                    config.devices.len()
                ),
            });
        }
        let mut out = Vec::new();
        for path in &config.devices {
            let device = Device::with_path(path).map_err(|e| v4l_err(path, "cannot open", e))?;
            let fmt = device
                .format()
                .map_err(|e| v4l_err(path, "cannot read the format", e))?;
            // Exposure in the driver's 100 µs units.
            let controls = [
                (CID_EXPOSURE_AUTO, EXPOSURE_MANUAL, "manual exposure"),
                (
                    CID_EXPOSURE_ABSOLUTE,
                    (config.exposure_us as i64 / 100).max(1),
                    "exposure",
                ),
                (CID_GAIN, config.gain, "gain"),
            ];
            for (id, value, what) in controls {
                device
                    .set_control(Control {
                        id,
                        value: Value::Integer(value),
                    })
                    .map_err(|e| v4l_err(path, &format!("cannot fix the {what}"), e))?;
            }
            out.push(Camera {
                path: path.clone(),
                width: fmt.width,
                height: fmt.height,
                fourcc: fmt.fourcc,
                device,
            });
        }
        Ok(V4lCameras {
            pending: vec![None; out.len()],
            cameras: out,
            burst_frames: config.burst_frames,
            pair_within_s: config.pair_within_ms * 1e-3,
        })
    }

    /// Streams every camera at once (a thread each) and pairs the frames by timestamp.
    fn capture_all(&mut self) -> Result<Vec<Vec<RgbImage>>> {
        let n = self.burst_frames;
        // Enough frames to find n pairs when one camera starts a frame late.
        let grab = n + 2;
        let results: Vec<Result<Vec<(f64, RgbImage)>>> = std::thread::scope(|s| {
            let handles: Vec<_> = self
                .cameras
                .iter()
                .map(|c| s.spawn(move || grab_frames(c, grab)))
                .collect();
            handles
                .into_iter()
                .map(|h| {
                    h.join().unwrap_or_else(|_| {
                        Err(Error::InvalidArgument {
                            name: "camera".into(),
                            message: "a capture thread panicked".into(),
                        })
                    })
                })
                .collect()
        });
        let streams = results.into_iter().collect::<Result<Vec<_>>>()?;
        pair_by_timestamp(&streams, n, self.pair_within_s).map_err(|m| Error::InvalidArgument {
            name: "cameras".into(),
            message: m,
        })
    }
}

/// Grabs `n` frames from one camera: (timestamp s, RGB frame).
fn grab_frames(c: &Camera, n: usize) -> Result<Vec<(f64, RgbImage)>> {
    let mut stream = Stream::with_buffers(&c.device, Type::VideoCapture, 4)
        .map_err(|e| v4l_err(&c.path, "cannot start streaming", e))?;
    let mut out = Vec::with_capacity(n);
    while out.len() < n {
        let (buf, meta) = stream
            .next()
            .map_err(|e| v4l_err(&c.path, "cannot read a frame", e))?;
        let t = meta.timestamp.sec as f64 + meta.timestamp.usec as f64 * 1e-6;
        let used = (meta.bytesused as usize).min(buf.len());
        out.push((t, to_rgb(c, &buf[..used])?));
    }
    Ok(out)
}

/// Converts one frame to RGB: YUYV (BT.601, full range), RGB3, GREY, or RGGB (8-bit raw
/// Bayer, demosaiced bilinearly: the LED detector then refines on the mosaic).
fn to_rgb(c: &Camera, data: &[u8]) -> Result<RgbImage> {
    let (w, h) = (c.width as usize, c.height as usize);
    let short = |need: usize| Error::InvalidArgument {
        name: format!("camera {}", c.path),
        message: format!("a frame of {} bytes, {need} expected", data.len()),
    };
    let code = c.fourcc.repr;
    let mut img = RgbImage::new(c.width, c.height);
    match &code {
        b"YUYV" => {
            if data.len() < w * h * 2 {
                return Err(short(w * h * 2));
            }
            for (i, px) in img.pixels_mut().enumerate() {
                let pair = (i / 2) * 4;
                let y = data[pair + if i % 2 == 0 { 0 } else { 2 }] as f64;
                let u = data[pair + 1] as f64 - 128.0;
                let v = data[pair + 3] as f64 - 128.0;
                let clamp = |x: f64| x.round().clamp(0.0, 255.0) as u8;
                px.0 = [
                    clamp(y + 1.402 * v),
                    clamp(y - 0.344_136 * u - 0.714_136 * v),
                    clamp(y + 1.772 * u),
                ];
            }
        }
        b"RGB3" => {
            if data.len() < w * h * 3 {
                return Err(short(w * h * 3));
            }
            img.copy_from_slice(&data[..w * h * 3]);
        }
        b"RGGB" => {
            if data.len() < w * h {
                return Err(short(w * h));
            }
            img = crate::vision::demosaic_bilinear(&data[..w * h], c.width, c.height);
        }
        b"GREY" => {
            if data.len() < w * h {
                return Err(short(w * h));
            }
            for (px, &g) in img.pixels_mut().zip(data) {
                px.0 = [g, g, g];
            }
        }
        other => {
            return Err(Error::InvalidArgument {
                name: format!("camera {}", c.path),
                message: format!(
                    "pixel format {} is not supported (YUYV, RGB3, GREY, RGGB)",
                    String::from_utf8_lossy(other)
                ),
            })
        }
    }
    Ok(img)
}

impl CameraSource for V4lCameras {
    fn bayer(&self, cam: usize) -> bool {
        self.cameras
            .get(cam)
            .is_some_and(|c| &c.fourcc.repr == b"RGGB")
    }

    fn capture_burst(&mut self, cam: usize) -> Result<Vec<RgbImage>> {
        if cam >= self.cameras.len() {
            return Err(Error::InvalidArgument {
                name: "camera".into(),
                message: format!("no camera {cam} ({} opened)", self.cameras.len()),
            });
        }
        // Camera 0 starts a new stereo burst; the others take their paired part of it.
        if cam == 0 || self.pending[cam].is_none() {
            let mut all = self.capture_all()?;
            for (k, b) in all.drain(..).enumerate() {
                self.pending[k] = Some(b);
            }
        }
        Ok(self.pending[cam].take().expect("captured"))
    }
}
