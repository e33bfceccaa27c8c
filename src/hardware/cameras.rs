//! Where a hardware cell's frames come from: real cameras (V4L2, behind the `v4l` feature),
//! a recorded run replayed from a folder, or the twin's cameras (`crate::sim::TwinCameras`, a
//! rehearsal over the serial link). Bursts are recorded and replayed in one layout: `DIR/<camera>/<burst:05>/<frame:02>.png`.

use std::path::{Path, PathBuf};

use image::RgbImage;
use nalgebra::Vector2;

use crate::engine::{coded_leds_in_burst, cues_in_burst, leds_in_burst, PixelWindow};
use crate::error::{Error, Result};
use crate::vision::write_png;
use crate::vision::BlinkCode;

/// A source of stereo bursts (one burst per call, camera `cam` in the setup's order).
pub trait CameraSource: Send {
    /// Captures a burst from camera `cam`.
    fn capture_burst(&mut self, cam: usize) -> Result<Vec<RgbImage>>;

    /// Whether camera `cam` delivers Bayer frames (RGGB, demosaiced bilinearly here or by
    /// the camera); default: no.
    fn bayer(&self, _cam: usize) -> bool {
        false
    }

    /// Every LED candidate (px) camera `cam` sees; default: the detector on a burst.
    fn observe_leds(&mut self, cam: usize) -> Result<Vec<Vector2<f64>>> {
        let bayer = self.bayer(cam);
        leds_in_burst(&self.capture_burst(cam)?, bayer)
    }

    /// Camera `cam`'s LED candidates (px, the full image's CS_i) for an engine that looks only
    /// within `window` ([`Cell::observe_leds_in`](crate::engine::Cell::observe_leds_in));
    /// default: the whole frame's ([`CameraSource::observe_leds`]).
    fn observe_leds_in(&mut self, cam: usize, _window: &PixelWindow) -> Result<Vec<Vector2<f64>>> {
        self.observe_leds(cam)
    }

    /// Camera `cam`'s candidates of each of the tool's LEDs, told apart by their blink
    /// `codes` ([`Cell::observe_coded_leds_in`](crate::engine::Cell::observe_coded_leds_in));
    /// default: the coded detector on a whole burst.
    fn observe_coded_leds_in(
        &mut self,
        cam: usize,
        _window: Option<&PixelWindow>,
        codes: &[BlinkCode],
    ) -> Result<Vec<Vec<Vector2<f64>>>> {
        let bayer = self.bayer(cam);
        coded_leds_in_burst(&self.capture_burst(cam)?, bayer, codes)
    }

    /// The cues' image positions (px), at most `max_cues`; default: the detector on a burst.
    fn observe_cues(&mut self, cam: usize, max_cues: usize) -> Result<Vec<Vector2<f64>>> {
        Ok(cues_in_burst(&self.capture_burst(cam)?, max_cues))
    }
}

/// The folder of one burst.
pub fn burst_dir(root: &Path, camera: &str, index: usize) -> PathBuf {
    root.join(camera).join(format!("{index:05}"))
}

/// The file that marks a recorded camera's frames as Bayer (RGGB, demosaiced bilinearly), so
/// that a replay detects them as the run did.
pub const BAYER_MARKER: &str = "BAYER_RGGB";

/// Writes a burst in the replay layout (each frame written atomically); `bayer`: the camera's
/// frames are Bayer ([`BAYER_MARKER`] is written beside its bursts).
pub fn record_burst(
    root: &Path,
    camera: &str,
    index: usize,
    frames: &[RgbImage],
    bayer: bool,
) -> Result<()> {
    let dir = burst_dir(root, camera, index);
    std::fs::create_dir_all(&dir).map_err(|e| Error::Io {
        path: dir.clone(),
        source: e,
    })?;
    let marker = root.join(camera).join(BAYER_MARKER);
    if bayer && !marker.exists() {
        crate::atomic_file::write_atomic(&marker, b"RGGB, bilinear demosaic\n")?;
    }
    for (k, f) in frames.iter().enumerate() {
        write_png(&dir.join(format!("{k:02}.png")), f)?;
    }
    Ok(())
}

/// Bursts read back from a recorded run, in the order they were taken, per camera.
#[derive(Debug)]
pub struct ReplayCameras {
    root: PathBuf,
    names: Vec<String>,
    next: Vec<usize>,
    bayer: Vec<bool>,
}

impl ReplayCameras {
    /// Replays `root`, whose sub-folders are named after the cameras (`names`, setup order).
    pub fn new(root: impl Into<PathBuf>, names: Vec<String>) -> Result<Self> {
        let root = root.into();
        for n in &names {
            let d = root.join(n);
            if !d.is_dir() {
                return Err(Error::InvalidArgument {
                    name: "cameras.replay_dir".into(),
                    message: format!("{} has no folder for camera `{n}`", root.display()),
                });
            }
        }
        let next = vec![0; names.len()];
        let bayer = names
            .iter()
            .map(|n| root.join(n).join(BAYER_MARKER).exists())
            .collect();
        Ok(ReplayCameras {
            root,
            names,
            next,
            bayer,
        })
    }
}

impl CameraSource for ReplayCameras {
    fn bayer(&self, cam: usize) -> bool {
        self.bayer.get(cam).copied().unwrap_or(false)
    }

    fn capture_burst(&mut self, cam: usize) -> Result<Vec<RgbImage>> {
        let name = self.names.get(cam).ok_or_else(|| Error::InvalidArgument {
            name: "camera".into(),
            message: format!("no camera {cam} (the replay has {})", self.names.len()),
        })?;
        let dir = burst_dir(&self.root, name, self.next[cam]);
        if !dir.is_dir() {
            return Err(Error::InvalidArgument {
                name: "cameras.replay_dir".into(),
                message: format!(
                    "the recording ends: no burst {} for camera `{name}` ({})",
                    self.next[cam],
                    dir.display()
                ),
            });
        }
        let mut files: Vec<PathBuf> = std::fs::read_dir(&dir)
            .map_err(|e| Error::Io {
                path: dir.clone(),
                source: e,
            })?
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| p.extension().is_some_and(|x| x == "png"))
            .collect();
        files.sort();
        if files.is_empty() {
            return Err(Error::InvalidArgument {
                name: "cameras.replay_dir".into(),
                message: format!("{} holds no frames", dir.display()),
            });
        }
        let frames = files
            .iter()
            .map(|p| crate::vision::read_frame(p, false))
            .collect::<Result<Vec<_>>>()?;
        self.next[cam] += 1;
        Ok(frames)
    }
}
