//! The digital twin: scene files, the rendered stereo rig with the true lens and sensor
//! noise, the arm's dynamics and the cell's physics, the twin's `Cell`, and ground truth.

mod analytic;
mod arm_dynamics;
mod bystander;
mod cell_render;
mod cue_cover;
mod distortion;
mod gpu;
mod led_reflection;
mod mesh;
mod occlusion;
mod optics;
mod passer_by;
mod physics;
mod render_cache;
mod scene;
mod scene_document;
mod sensor;
mod twin;
#[cfg(unix)]
mod twin_cameras;
mod twin_cell;
#[cfg(unix)]
mod twin_executor;
mod view;

pub use analytic::{analytic_blinking_led, analytic_cues, analytic_led};
pub use arm_dynamics::{
    ArmDynamics, ContactChecks, Hold, JointMove, JointTrajectory, MoveOutcome, Obstacle,
    SampledPath, ServoSpec, CLEARANCE_MARGIN_M, FELT_TIP_M,
};
pub use bystander::Bystander;
pub use cell_render::{CellRenderer, CellTruth, TwinCamera, RENDER_SCALE};
pub use cue_cover::{CueCover, CueCoverSpec};
pub use distortion::DistortionMap;
pub use gpu::{ClipVertex, OffscreenRenderer};
pub use led_reflection::{
    glossy_facets, mirror_images, Gloss, GlossyFacet, MirrorImage, DIELECTRIC_F0, MATTE_ROUGHNESS,
};
pub use mesh::{load_mesh, triangles, Triangle};
pub use occlusion::line_of_sight_blocked;
pub use optics::OpticsSpec;
pub use passer_by::{Crossing, PasserBySpec};
pub use physics::{settle_fixture, InkDot, PartSurface, SettledFixture};
pub use scene::{
    CameraPose, CameraSpec, FixtureSpec, LedSpec, LightingSpec, RobotSpec, Scene, SensorSpec,
    TableSpec, VibrationSpec,
};
pub use sensor::{compose_burst, compose_burst_in, on_fraction, BurstDraw, LinearImage};
pub use twin::{SensorMode, TwinWorld};
#[cfg(unix)]
pub use twin_cameras::TwinCameras;
pub use twin_cell::{lock_twin, SharedTwin, SharedTwinCell, INK_CONTACT_M};
#[cfg(unix)]
pub use twin_executor::{twin_controller, TwinExecutor};
pub use view::{Drawable, Lamp, PinholeView, FAR_M, NEAR_M};
