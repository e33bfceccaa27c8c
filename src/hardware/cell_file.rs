//! The cell file (`teachless run --hardware --cell CELL.toml`): which design file describes
//! the cell (nominal cameras, fixture, part, targets, teach settings; no TRUE value, see
//! [`crate::design`]), how to reach the
//! controller (`[serial]`), the limits the robot must keep (`[safety]`, required to move), and
//! where frames come from (`[cameras]`). Relative paths are relative to the file.

use std::path::{Path, PathBuf};

use serde::Deserialize;

use super::link::LinkConfig;
use super::safety::Safety;
use crate::error::{parse_toml, read_text, Error, Result};

/// Where a live cell's frames come from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum CameraKind {
    /// V4L2 devices (needs the `v4l` cargo feature).
    V4l,
    /// Bursts recorded by an earlier run (`--record`), replayed in order.
    Replay,
}

/// The cell file's `[cameras]`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CameraConfig {
    /// `v4l` or `replay`.
    pub source: CameraKind,
    /// V4L2 devices, one per camera of the scene, in its order (e.g. `/dev/video0`).
    #[serde(default)]
    pub devices: Vec<String>,
    /// The recorded run to replay (folders named after the scene's cameras).
    pub replay_dir: Option<PathBuf>,
    /// Fixed exposure (µs), the same for every frame (no auto exposure). Default 4000.
    #[serde(default = "default_exposure_us")]
    pub exposure_us: u32,
    /// Fixed analogue gain (the driver's units). Default 0.
    #[serde(default)]
    pub gain: i64,
    /// Frames per burst. Default 10.
    #[serde(default = "default_burst_frames")]
    pub burst_frames: usize,
    /// Two cameras' frames pair when their timestamps are within this (ms). Default 10.
    #[serde(default = "default_pair_ms")]
    pub pair_within_ms: f64,
}

fn default_exposure_us() -> u32 {
    4000
}
fn default_burst_frames() -> usize {
    10
}
fn default_pair_ms() -> f64 {
    10.0
}

/// `p` as given if absolute, else relative to `base`.
fn relative_to(base: &Path, p: &Path) -> PathBuf {
    if p.is_absolute() {
        p.to_path_buf()
    } else {
        base.join(p)
    }
}

/// A live cell's description.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CellFile {
    /// The cell's design file ([`crate::design::CellDesign`]: NOMINAL values only).
    pub design: PathBuf,
    /// The controller's serial line.
    pub serial: LinkConfig,
    /// The limits; a live run refuses to move without them.
    pub safety: Option<Safety>,
    /// The cameras.
    pub cameras: CameraConfig,
}

impl CellFile {
    /// Reads and checks a cell file; errors name the file and line or the key.
    pub fn load(path: &Path) -> Result<Self> {
        let text = read_text(path)?;
        let mut c: CellFile = parse_toml(&text, path)?;
        let base = path.parent().unwrap_or(Path::new("."));
        c.design = relative_to(base, &c.design);
        c.cameras.replay_dir = c.cameras.replay_dir.as_ref().map(|p| relative_to(base, p));
        c.serial.validate()?;
        if let Some(s) = &c.safety {
            s.validate()?;
        }
        if c.cameras.burst_frames == 0 {
            return Err(Error::InvalidArgument {
                name: "cameras.burst_frames".into(),
                message: "must be at least 1".into(),
            });
        }
        if c.cameras.source == CameraKind::Replay && c.cameras.replay_dir.is_none() {
            return Err(Error::InvalidArgument {
                name: "cameras.replay_dir".into(),
                message: format!("{}: a replay needs replay_dir", path.display()),
            });
        }
        Ok(c)
    }

    /// The limits, or the error a live run gives without them.
    pub fn require_safety(&self) -> Result<&Safety> {
        self.safety.as_ref().ok_or_else(|| {
            Error::Unsafe(
                "the cell file has no [safety] (work_zone_min_mm, work_zone_max_mm, max_tcp_speed_mm_s, max_joint_speed_fraction): the robot will not move without a work zone and speed caps".into(),
            )
        })
    }
}
