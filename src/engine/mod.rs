//! The teach/repeat engine (paper section III, Algorithm 1) on one [`Cell`] trait: preplan,
//! detection, teach and repeat, and the taught program they produce. The engine sees only the
//! trait, never a world's ground truth.

mod cell;
mod config;
mod detection;
mod program;
mod samples;
mod state;
mod target;

pub use cell::{
    cues_in_burst, led_in_burst, mean_of_tracks, CameraSetup, Cell, CellSetup, PathMove,
};
pub use config::{LocalModel, TeachConfig};
pub use detection::{estimate_fixture, level_fit, match_cues, rigid_fit, FixtureEstimate};
pub use program::{ProgramCamera, SkippedTarget, TaughtProgram, TaughtTarget, PROGRAM_VERSION};
pub use samples::{refit_camera, sample_weight, RefitReport, Sample, SampleStage, MIN_FIT_SAMPLES};
pub use state::{path_moves, Engine, PreplanReport, Progress, RepeatOutcome};
pub use target::{Motion, Target};
