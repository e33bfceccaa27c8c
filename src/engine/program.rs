//! The taught program: what teach hands back and repeat plays — the tool poses in BF with
//! their joint solutions, the camera models, the samples they were fitted to, and the
//! fixture's camera-space signature. Saved atomically as JSON plus one `.cahvor` per camera;
//! loads back to repeat without teaching.

use std::path::{Path, PathBuf};

use nalgebra::Isometry3;
use serde::{Deserialize, Serialize};

use super::fixture_estimate::{CueImages, FixtureEstimate};
use super::samples::Sample;
use super::target::Motion;
use crate::atomic_file::write_atomic;
use crate::camera::{Cahvor, CameraModelFile, SkewReport};
use crate::error::{read_text, Error, Result};

/// The program file's format version.
pub const PROGRAM_VERSION: u32 = 1;

/// One taught target.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TaughtTarget {
    /// The target's id.
    pub id: String,
    /// The taught tool-tip pose in BF (m): the program's point.
    pub bf_from_tool: Isometry3<f64>,
    /// The tool pose in PF the engine aimed for (tip at the target, chosen spin).
    pub pf_from_tool: Isometry3<f64>,
    /// The joint solution the robot reached it with (rad).
    pub joints_rad: [f64; 6],
    /// Approach steps taken (moves of Algorithm 1's loop).
    pub steps: usize,
    /// Final distance between the reported tip and the target estimate (m).
    pub final_distance_m: f64,
    /// LED observations missed on the approach (occlusion, glare).
    pub led_misses: usize,
    /// How the repeat reaches it from the target before (as the target said).
    #[serde(default)]
    pub motion: Motion,
}

/// A target that could not be taught, and why.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SkippedTarget {
    /// The target's id.
    pub id: String,
    /// Why (an error message naming the cause).
    pub reason: String,
}

/// One camera's model in the program.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ProgramCamera {
    /// The camera's name.
    pub name: String,
    /// Image size (px).
    pub width: u32,
    /// Image size (px).
    pub height: u32,
    /// The CAHVOR model at the end of teach (BF, m; px).
    pub model: Cahvor,
}

/// The taught program.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TaughtProgram {
    /// Format version ([`PROGRAM_VERSION`]).
    pub version: u32,
    /// The frame of the controller's model the poses are for (the TCP).
    pub tip_frame: String,
    /// The taught targets, in teach order (the path's order).
    pub targets: Vec<TaughtTarget>,
    /// The targets that could not be taught.
    pub skipped: Vec<SkippedTarget>,
    /// The cameras' models.
    pub cameras: Vec<ProgramCamera>,
    /// The fixture as detected for this program; its `cues_uv_px` is the signature repeat
    /// compares new detections against.
    pub fixture: FixtureEstimate,
    /// The LED samples the models were fitted to.
    pub samples: Vec<Sample>,
}

impl TaughtProgram {
    /// The fixture's camera-space signature: each camera's cues (px, design order; None for
    /// a camera left out of the fixture estimate).
    pub fn signature(&self) -> &[Option<CueImages>] {
        &self.fixture.cues_uv_px
    }

    /// The camera models, in camera order.
    pub fn models(&self) -> Vec<Cahvor> {
        self.cameras.iter().map(|c| c.model).collect()
    }

    /// Checks what a hand-edited or damaged file could get wrong; `path` names it.
    pub fn validate(&self, path: &Path) -> Result<()> {
        let bad = |what: String| Error::Parse {
            path: path.to_path_buf(),
            line: 0,
            message: what,
        };
        if self.version != PROGRAM_VERSION {
            return Err(bad(format!(
                "program version {} (this build reads {PROGRAM_VERSION})",
                self.version
            )));
        }
        if self.cameras.len() < 2 || self.fixture.cues_uv_px.len() != self.cameras.len() {
            return Err(bad(format!(
                "{} cameras and {} fixture signatures: need two or more, one each",
                self.cameras.len(),
                self.fixture.cues_uv_px.len()
            )));
        }
        let seen = self.fixture.cues_uv_px.iter().flatten().count();
        if seen < 2 {
            return Err(bad(format!(
                "the fixture's cues are given for {seen} camera(s): need two or more"
            )));
        }
        for c in &self.cameras {
            c.model
                .validate()
                .map_err(|e| bad(format!("camera {:?}: {e}", c.name)))?;
        }
        // A pose read from the file: finite, its quaternion of unit length (serde takes any).
        let pose_ok = |p: &nalgebra::Isometry3<f64>| {
            p.translation.vector.iter().all(|v| v.is_finite())
                && p.rotation.coords.iter().all(|v| v.is_finite())
                && (p.rotation.coords.norm() - 1.0).abs() <= 1e-6
        };
        if !pose_ok(&self.fixture.bf_from_pf) {
            return Err(bad(
                "fixture.bf_from_pf: not finite, or its quaternion is not of unit length".into(),
            ));
        }
        for (k, t) in self.targets.iter().enumerate() {
            if !pose_ok(&t.bf_from_tool)
                || !pose_ok(&t.pf_from_tool)
                || !t.joints_rad.iter().all(|v| v.is_finite())
            {
                return Err(bad(format!(
                    "target {:?}: pose or joints not finite, or quaternion not unit",
                    t.id
                )));
            }
            if self.targets[..k].iter().any(|o| o.id == t.id) {
                return Err(bad(format!("target {:?} appears twice", t.id)));
            }
        }
        Ok(())
    }

    /// Writes `program.json` and one `<camera>.cahvor` per camera into `dir`, each atomically.
    /// Returns the program file's path.
    pub fn save(&self, dir: &Path) -> Result<PathBuf> {
        for c in &self.cameras {
            let dims = Some((c.width, c.height));
            let skew = SkewReport::of(&c.model, dims)?;
            CameraModelFile::new(c.model, dims).write(
                &dir.join(format!("{}.cahvor", c.name)),
                &format!(
                    "teachless taught model of camera {}\n{}",
                    c.name,
                    skew.comment()
                ),
            )?;
        }
        let path = dir.join("program.json");
        let text = serde_json::to_string_pretty(self).map_err(|e| Error::InvalidArgument {
            name: "program".into(),
            message: e.to_string(),
        })?;
        write_atomic(&path, text.as_bytes())?;
        Ok(path)
    }

    /// Reads and checks a program file.
    pub fn load(path: &Path) -> Result<Self> {
        let text = read_text(path)?;
        let p: TaughtProgram = serde_json::from_str(&text).map_err(|e| Error::Parse {
            path: path.to_path_buf(),
            line: e.line(),
            message: e.to_string(),
        })?;
        p.validate(path)?;
        Ok(p)
    }
}
