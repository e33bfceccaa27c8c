//! The twin as a world the engine can drive: a controller that takes joint and linear moves
//! and reports what it believes, cameras that capture bursts (or the analytic sensor), a clock,
//! and ground truth kept on this type for studies and tests.
//!
//! What the controller reports — joints and the tool pose — is the NOMINAL model's (the URDF)
//! at the commanded joints, as a real controller's. Where things really are comes from the
//! TRUE arm ([`crate::robot::TrueRobot`]: offsets, link errors, compliance, and a fresh draw of
//! repeatability noise at every move) and the TRUE fixture pose (placed at random within the
//! scene's range, then settled by physics). Every move is simulated ([`ArmDynamics`]): the
//! controller's trajectory (min-jerk, at the joints' speed and acceleration limits, or the
//! tool's speed along a line), tracked by the joint servos until the arm settles; the clock
//! advances by the simulated time, the true tip is where the settled servos put it, the ink
//! comes from the tip's simulated motion, and an arm that touches the table, fixture or part
//! stops there with [`Error::Collision`]. A burst takes its frames' time.
//! The engine's `Cell` is implemented over this type (`twin_cell.rs`).

mod motion;
mod sensing;
mod truth;

use nalgebra::{Isometry3, Vector3};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use super::arm_dynamics::{ArmDynamics, Hold, MoveOutcome};
use super::cell_render::{CellRenderer, CellTruth};
use super::physics::{cell_obstacles, settle_fixture, InkDot, PartSurface};
use super::scene::Scene;
use super::sensor::{BurstDraw, LinearImage};
use crate::engine::CellSetup;
use crate::error::Result;
use crate::robot::{controller_resolution, Joints, OpwArm, SerialChain};

/// How the twin's cameras observe.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SensorMode {
    /// Rendered frames and the vision detectors.
    Rendered,
    /// Projected truth plus matched noise (no rendering; no graphics adapter needed).
    Analytic,
}

impl SensorMode {
    /// Its name on the command line and in reports: `rendered` or `analytic`.
    pub fn name(self) -> &'static str {
        match self {
            SensorMode::Rendered => "rendered",
            SensorMode::Analytic => "analytic",
        }
    }
}

/// The twin world.
pub struct TwinWorld {
    cell: CellRenderer,
    arm: OpwArm,
    part: PartSurface,
    mode: SensorMode,
    rng: ChaCha8Rng,
    /// Orders the analytic sensor's cues at random (its own stream, so the noise draws are
    /// the same with or without it): a real detector reports cues in no particular order.
    cue_order_rng: ChaCha8Rng,
    q: Joints,
    bf_from_pf: Isometry3<f64>,
    truth: CellTruth,
    clock_s: f64,
    setup: CellSetup,
    path_tips: Vec<Vector3<f64>>,
    path_trace: Vec<Vector3<f64>>,
    ink: Vec<InkDot>,
    epoch: Option<Epoch>,
    dynamics: ArmDynamics,
    last_move: Option<MoveOutcome>,
}

/// Mixed into the twin's seed for the stream that orders the analytic cues.
const CUE_ORDER_STREAM: u64 = 0xC0E5_0DE4_5EED_0001;

/// One synchronised exposure of the cameras (they are triggered together, as a stereo rig's
/// are): one blink phase, vibration and drift for all; each camera's first capture in the
/// epoch shares it, a second capture (or a move) starts a new one.
pub(super) struct Epoch {
    draw: BurstDraw,
    used: Vec<bool>,
    /// The lens images made for the cameras that have not captured yet (rendered mode).
    lens: Vec<Option<Lens>>,
}

/// A camera's lens images (LED off, LED on), made alongside another camera's capture.
pub(super) struct Lens {
    off: LinearImage,
    /// Each LED lit alone (design order).
    on: Vec<LinearImage>,
    /// The window they are right in (None: everywhere).
    covers: Option<crate::engine::PixelWindow>,
}

impl std::fmt::Debug for TwinWorld {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("TwinWorld")
            .field("mode", &self.mode)
            .field("joints", &self.q)
            .field("clock_s", &self.clock_s)
            .finish()
    }
}

impl TwinWorld {
    /// A twin of `scene` from `seed`: the fixture placed and settled, the arm at its home joints.
    pub fn new(scene: Scene, seed: u64, mode: SensorMode) -> Result<Self> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let chain = SerialChain::from_urdf_file(&scene.resolve(&scene.robot.urdf))?;
        let arm = OpwArm::new(chain)?;
        let part = PartSurface::from_scene(&scene)?;
        let cell = match mode {
            SensorMode::Rendered => CellRenderer::new(scene, &mut rng)?,
            SensorMode::Analytic => CellRenderer::new_analytic(scene, &mut rng)?,
        };
        let placed = cell.random_bf_from_pf(&mut rng);
        let bf_from_pf = settle_fixture(&cell.scene, &placed, 0.01)?.bf_from_pf;
        let q = cell.scene.robot.home_joints_deg.map(f64::to_radians);
        arm.chain.check_limits(&q)?;
        let mut dynamics = ArmDynamics::new(
            &cell.robot.chain,
            &q,
            &Vector3::from(cell.scene.robot.tip_true_m),
            &cell_obstacles(&cell.scene, &part, &bf_from_pf),
            &cell.scene.robot.servo,
        )?;
        // Servos on: the arm settles against gravity before anything starts.
        dynamics.run(&Hold { q, duration_s: 0.5 }, |_, _| {})?;
        let truth = cell.truth_servo(&q, &dynamics.joints(), &bf_from_pf, Some(&mut rng))?;
        let setup = cell.scene.design().cell_setup()?;
        Ok(TwinWorld {
            setup,
            path_tips: Vec::new(),
            path_trace: Vec::new(),
            ink: Vec::new(),
            epoch: None,
            dynamics,
            last_move: None,
            cell,
            arm,
            part,
            mode,
            rng,
            cue_order_rng: ChaCha8Rng::seed_from_u64(seed ^ CUE_ORDER_STREAM),
            q,
            bf_from_pf,
            truth,
            clock_s: 0.0,
        })
    }

    /// The scene.
    pub fn scene(&self) -> &Scene {
        &self.cell.scene
    }

    /// The controller's arm model (NOMINAL: what the controller believes).
    pub fn arm(&self) -> &OpwArm {
        &self.arm
    }

    /// The sensor mode.
    pub fn mode(&self) -> SensorMode {
        self.mode
    }

    /// Simulated time since the start (s).
    pub fn clock_s(&self) -> f64 {
        self.clock_s
    }

    /// The joints the controller reports (rad).
    pub fn joints(&self) -> Joints {
        controller_resolution::quantize_joints(&self.q)
    }

    /// The pose of `frame` the controller reports (NOMINAL forward kinematics of the reported
    /// joints, BF).
    pub fn reported_pose(&self, frame: &str) -> Result<Isometry3<f64>> {
        self.arm.forward(&self.joints(), frame)
    }

    /// What the engine may know of this cell: the scene's NOMINAL values (see
    /// [`crate::design::CellDesign::cell_setup`]).
    pub fn setup(&self) -> &CellSetup {
        &self.setup
    }
}
