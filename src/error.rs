//! The one error type of the crate.
//!
//! Every fallible operation returns [`Error`]; each variant says *what* went wrong and, for
//! input, *where* (file and line, point index, parameter name), so that a cell engineer can fix
//! the input without reading the source.

use std::path::PathBuf;

/// Errors raised by teachless.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A value that must be finite is NaN or infinite.
    #[error("{what} is not finite ({value})")]
    NotFinite {
        /// Which quantity, e.g. `point 12 x`.
        what: String,
        /// The offending value.
        value: f64,
    },
    /// Too few observations for the requested estimate.
    #[error("{what} needs at least {needed} points, got {got}")]
    TooFewPoints {
        /// Which estimate, e.g. `DLT`.
        what: &'static str,
        /// Minimum number of points.
        needed: usize,
        /// Number supplied.
        got: usize,
    },
    /// The 3-D points are (nearly) coplanar or collinear, so the estimate is degenerate.
    #[error("{what}: the 3-D points are degenerate ({detail})")]
    DegeneratePoints {
        /// Which estimate, e.g. `DLT`.
        what: &'static str,
        /// Why, with the measured figure.
        detail: String,
    },
    /// A 3-D point lies behind the camera (or on its focal plane), so it has no image.
    #[error("point {index} ({x:.6}, {y:.6}, {z:.6}) m is behind the camera")]
    BehindCamera {
        /// Index of the point in the input.
        index: usize,
        /// x of the point (m).
        x: f64,
        /// y of the point (m).
        y: f64,
        /// z of the point (m).
        z: f64,
    },
    /// A 3-D point in front of the camera that the model still gives no image of: its
    /// distortion folds the ray back (`(P − C)·O ≤ 0`, or the distorted ray points behind).
    #[error("point {index} ({x:.6}, {y:.6}, {z:.6}) m is in front of the camera but outside the model's field of view: {reason}")]
    OutsideModel {
        /// Index of the point in the input.
        index: usize,
        /// x of the point (m).
        x: f64,
        /// y of the point (m).
        y: f64,
        /// z of the point (m).
        z: f64,
        /// Why the model has no image of it.
        reason: String,
    },
    /// A camera model is not usable (e.g. a zero axis, a left-handed frame, NaN parameters).
    #[error("invalid camera model: {0}")]
    InvalidModel(String),
    /// A least-squares fit did not converge to a usable model.
    #[error("{what} diverged: {reason}")]
    FitDiverged {
        /// Which fit, e.g. `CAHVOR fit`.
        what: &'static str,
        /// What was observed (RMS, termination reason).
        reason: String,
    },
    /// A pose the robot cannot reach (no inverse-kinematics solution, or none inside the
    /// joint limits, or a path that would jump between configurations).
    #[error("unreachable: {0}")]
    Unreachable(String),
    /// The arm (or its tool) touched an obstacle of the cell during a move: the controller's
    /// collision detection stopped it there.
    #[error("collision: `{link}` touched the {obstacle} near ({:.1}, {:.1}, {:.1}) mm BF at joints {joints_deg:.2?}°", near_bf_m[0] * 1e3, near_bf_m[1] * 1e3, near_bf_m[2] * 1e3)]
    Collision {
        /// The arm's link (URDF name) that touched.
        link: String,
        /// What it touched.
        obstacle: String,
        /// Where the arm stopped: its joints (deg).
        joints_deg: [f64; 6],
        /// The touching link's origin (BF, m).
        near_bf_m: [f64; 3],
    },
    /// A commanded move whose swept path would bring the arm or its tool closer to an
    /// obstacle than its required clearance: refused before anything was sent.
    #[error("move not clear: {what}: `{link}` would come within {distance_mm:.1} mm of the {obstacle} (it must keep {required_mm:.1} mm) at joints {joints_deg:.2?}°")]
    MoveNotClear {
        /// The move ("preplan pose 12", "approach to target bead03").
        what: String,
        /// The arm's link (URDF name).
        link: String,
        /// The obstacle.
        obstacle: String,
        /// Their distance there (mm; 0 when overlapping).
        distance_mm: f64,
        /// The clearance required between them (mm).
        required_mm: f64,
        /// The joints where it happens (deg; boxed to keep the error small).
        joints_deg: Box<[f64; 6]>,
    },
    /// A move that could not be completed (e.g. a servo that did not settle).
    #[error("move failed: {0}")]
    MoveFailed(String),
    /// A teach target that could not be reached (too many steps, LED lost, no plan).
    #[error("target `{target}`: {reason}")]
    TargetFailed {
        /// The target's id.
        target: String,
        /// What went wrong.
        reason: String,
    },
    /// A joint position outside its limits.
    #[error("joint `{joint}` at {value_deg:.4}° is outside its limits [{lower_deg:.4}°, {upper_deg:.4}°]")]
    OutOfLimits {
        /// Joint name.
        joint: String,
        /// Requested position (deg; mm for a prismatic joint).
        value_deg: f64,
        /// Lower limit (deg).
        lower_deg: f64,
        /// Upper limit (deg).
        upper_deg: f64,
    },
    /// No graphics adapter (not even a software one) could be opened, or it failed; the
    /// twin's analytic sensor mode needs none.
    #[error("no usable graphics adapter ({0}); install Mesa (libegl-mesa0, or mesa-vulkan-drivers) or use the analytic sensor")]
    NoGraphicsAdapter(String),
    /// Input rays or observations do not determine a 3-D point.
    #[error("triangulation failed: {0}")]
    Triangulation(String),
    /// The fixture's cues were not seen as designed: one lost in a camera (occluded, off the
    /// image, not lit), or no three detections form the designed triangle. An observation
    /// problem, not a numerical one: clear the view, light the cues, or check the fixture.
    #[error("cues not found: {0}")]
    CuesNotFound(String),

    /// A camera did not see the tool's LED where it had to (the message says where and why).
    #[error("LED not found: {0}")]
    LedNotFound(String),
    /// A stage was asked for before the one it needs (e.g. teach before detection).
    #[error("out of order: {0}")]
    OutOfOrder(String),
    /// An output could not be made: a report's serialisation, a picture's drawing or encoding,
    /// the worker threads of a study.
    #[error("{what} failed: {message}")]
    Output {
        /// What was being made (e.g. `report.json`, `plot`, `GIF encoding`).
        what: String,
        /// The underlying error.
        message: String,
    },
    /// A malformed text file (camera model, CSV, ...), with the line where it was found.
    #[error("{}:{line}: {message}", path.display())]
    Parse {
        /// File (or `<stdin>`/`<string>`) being read.
        path: PathBuf,
        /// 1-based line number; 0 when the problem concerns the whole file.
        line: usize,
        /// What is wrong.
        message: String,
    },
    /// A burst whose frames do not all show one still view: part of the image changed between
    /// frames beyond what the room light's flicker explains (someone passed, the camera moved,
    /// or two cameras' frames were mixed). The engine captures again a few times before it
    /// gives up with this.
    #[error(
        "invalid burst: frame {frame} differs from frame 1 over {changed_percent:.0} % of the \
         image (by more than {dn} grey levels of G + B, after a gain and offset): the frames \
         are not of one still camera (two cameras' frames mixed, the camera moved, or \
         something covered the view)"
    )]
    ViewChanged {
        /// The first frame (1-based) that differs.
        frame: usize,
        /// How much of the image (%) differs.
        changed_percent: f64,
        /// The difference (grey levels) counted as a change.
        dn: f64,
    },
    /// An invalid argument or configuration value, naming it.
    #[error("invalid {name}: {message}")]
    InvalidArgument {
        /// Argument or key name.
        name: String,
        /// What is wrong with it.
        message: String,
    },
    /// The serial link to the robot controller failed: the port could not be opened, or the
    /// controller did not answer within the configured timeout.
    #[error("controller link {port}: {message}")]
    Link {
        /// The serial port (path).
        port: String,
        /// What happened.
        message: String,
    },
    /// The controller refused or failed a command (an `ER` reply).
    #[error("controller refused {command}: {message}")]
    Controller {
        /// The command (its protocol code and what it asked).
        command: String,
        /// The `ER` reply's code (docs/protocol.md).
        code: i64,
        /// The controller's reason.
        message: String,
    },
    /// A move refused before anything was sent: outside the cell file's work zone or above
    /// its speed cap.
    #[error("refused before sending: {0}")]
    Unsafe(String),
    /// A job stopped by Ctrl-C at a safe point: what it kept, and how to go on.
    #[error("{what} interrupted: {message}")]
    Interrupted {
        /// The job (e.g. "study").
        what: String,
        /// What was kept and how to go on.
        message: String,
    },
    /// An I/O error on a named file.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The underlying error.
        #[source]
        source: std::io::Error,
    },
}

/// The crate's result type.
pub type Result<T, E = Error> = std::result::Result<T, E>;

/// Checks that `value` is finite, naming it in the error otherwise.
pub(crate) fn ensure_finite(what: impl FnOnce() -> String, value: f64) -> Result<f64> {
    if value.is_finite() {
        Ok(value)
    } else {
        Err(Error::NotFinite {
            what: what(),
            value,
        })
    }
}

/// Reads a whole text file, naming it in the error.
pub(crate) fn read_text(path: &std::path::Path) -> Result<String> {
    std::fs::read_to_string(path).map_err(|source| Error::Io {
        path: path.to_path_buf(),
        source,
    })
}

/// Parses TOML into `T`, naming the file and the 1-based line of the first problem.
pub(crate) fn parse_toml<T: serde::de::DeserializeOwned>(
    text: &str,
    path: &std::path::Path,
) -> Result<T> {
    toml::from_str(text).map_err(|e| Error::Parse {
        path: path.to_path_buf(),
        line: e
            .span()
            .map(|s| text[..s.start].matches('\n').count() + 1)
            .unwrap_or(0),
        message: e.message().to_string(),
    })
}
