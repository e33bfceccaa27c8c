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

use image::RgbImage;
use nalgebra::{Isometry3, Point3, UnitQuaternion, Vector2, Vector3};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use super::analytic::{analytic_cues, analytic_led};
use super::arm_dynamics::{
    ArmDynamics, Hold, JointMove, JointTrajectory, MoveOutcome, SampledPath,
};
use super::cell_render::{CellRenderer, CellTruth};
use super::occlusion::line_of_sight_blocked;
use super::physics::{cell_obstacles, settle_fixture, InkDot, PartSurface};
use super::scene::Scene;
use super::sensor::BurstDraw;
use crate::engine::{cues_in_burst, led_in_burst, CellSetup, PathMove};
use crate::error::{Error, Result};
use crate::robot::{
    circular_path, controller_resolution, linear_path, Arc3, Joints, LinearPathOptions, OpwArm,
    SerialChain,
};

/// The analytic sensor's line of sight to the LED ends this far (m) short of the LED's surface,
/// so that the LED's own mount does not count as hiding it.
const LED_SIGHT_MARGIN_M: f64 = 0.002;

/// How the twin's cameras observe.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SensorMode {
    /// Rendered frames and the vision detectors.
    Rendered,
    /// Projected truth plus matched noise (no rendering; no graphics adapter needed).
    Analytic,
}

/// The twin world.
pub struct TwinWorld {
    cell: CellRenderer,
    arm: OpwArm,
    part: PartSurface,
    mode: SensorMode,
    rng: ChaCha8Rng,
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

/// One synchronised exposure of the cameras (they are triggered together, as a stereo rig's
/// are): one blink phase, vibration and drift for all; each camera's first capture in the
/// epoch shares it, a second capture (or a move) starts a new one.
struct Epoch {
    draw: BurstDraw,
    used: Vec<bool>,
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

/// A TCP speed at the controller's resolution (0.1 mm/s).
fn quantized_speed(v_m_s: f64) -> f64 {
    controller_resolution::speed_from_counts(controller_resolution::speed_counts(v_m_s))
}

/// A joint speed fraction at the controller's resolution (0.1 %).
fn quantized_fraction(f: f64) -> f64 {
    controller_resolution::fraction_from_counts(controller_resolution::fraction_counts(f))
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

    /// A joint move to `q` (rad) at `speed_fraction` (0..1] of the joints' speed limits,
    /// simulated until the arm settles.
    pub fn move_joints(&mut self, q: &Joints, speed_fraction: f64) -> Result<()> {
        // The controller takes the target and the speed at its resolution.
        let q = &controller_resolution::quantize_joints(q);
        let speed_fraction = quantized_fraction(speed_fraction);
        if !(speed_fraction > 0.0 && speed_fraction <= 1.0) {
            return Err(Error::InvalidArgument {
                name: "speed_fraction".into(),
                message: format!("{speed_fraction} is outside (0, 1]"),
            });
        }
        self.arm.chain.check_limits(q)?;
        let speeds: [f64; 6] = std::array::from_fn(|i| self.arm.chain.joints[i].max_speed);
        let trajectory = JointMove::new(
            &self.q,
            q,
            &speeds,
            speed_fraction,
            &self.cell.scene.robot.servo,
        );
        self.simulate(&trajectory, *q, None)
    }

    /// A linear move of `frame` to `goal` (BF) at `speed_m_s`, checked for reach, limits and
    /// joint jumps; returns the true tip positions along it (BF, one per physics step).
    /// A pure reorientation is timed as a tool point 0.1 m from the axis would be.
    pub fn move_linear(
        &mut self,
        goal: &Isometry3<f64>,
        frame: &str,
        speed_m_s: f64,
    ) -> Result<Vec<Vector3<f64>>> {
        let goal = &controller_resolution::quantize_pose(goal);
        let speed_m_s = quantized_speed(speed_m_s);
        check_speed(speed_m_s)?;
        let from = self.reported_pose(frame)?;
        let path = linear_path(
            &self.arm,
            &self.q,
            goal,
            frame,
            &LinearPathOptions::default(),
        )?;
        let length_m = (goal.translation.vector - from.translation.vector).norm();
        self.run_cartesian(path, length_m, &from, goal, speed_m_s)
    }

    /// Runs the joint samples `path` of a Cartesian move from `from` to `goal` (`length_m`
    /// long; a reorientation counts as a tool point 0.1 m from the axis) at `speed_m_s`
    /// through the arm's dynamics; returns the true tip after every physics step (BF).
    fn run_cartesian(
        &mut self,
        path: Vec<Joints>,
        length_m: f64,
        from: &Isometry3<f64>,
        goal: &Isometry3<f64>,
        speed_m_s: f64,
    ) -> Result<Vec<Vector3<f64>>> {
        let end = *path.last().expect("at least one sample");
        let length_m = length_m.max(0.1 * from.rotation.angle_to(&goal.rotation));
        let mut samples = Vec::with_capacity(path.len() + 1);
        samples.push(self.q);
        samples.extend(path);
        let trajectory =
            SampledPath::new(samples, length_m, speed_m_s, &self.cell.scene.robot.servo);
        let mut tips = Vec::new();
        self.simulate(&trajectory, end, Some(&mut tips))?;
        Ok(tips)
    }

    /// Runs `trajectory` (ending at the commanded joints `goal`) through the arm's dynamics:
    /// the clock advances by the move, the truth is drawn at the settled servo angles (a
    /// fresh repeatability draw); with `tips`, the true tip after every physics step. After
    /// a collision the controller holds the arm where it stopped.
    fn simulate(
        &mut self,
        trajectory: &dyn JointTrajectory,
        goal: Joints,
        mut tips: Option<&mut Vec<Vector3<f64>>>,
    ) -> Result<()> {
        self.epoch = None;
        let start_clock = self.dynamics.clock_s();
        let cell = &self.cell;
        let bf_from_pf = self.bf_from_pf;
        let mut tip_error = None;
        let outcome = self.dynamics.run(trajectory, |_, q_servo| {
            if let Some(tips) = tips.as_deref_mut() {
                match cell.truth_servo(q_servo, q_servo, &bf_from_pf, None::<&mut ChaCha8Rng>) {
                    Ok(t) => tips.push(t.tip_bf),
                    Err(e) => tip_error = Some(e),
                }
            }
        });
        self.clock_s += self.dynamics.clock_s() - start_clock;
        if let Some(e) = tip_error {
            return Err(e);
        }
        let q_servo = self.dynamics.joints();
        match outcome {
            Ok(o) => {
                self.q = goal;
                self.last_move = Some(o);
            }
            Err(e) => {
                self.q = q_servo;
                self.truth = self.cell.truth_servo(
                    &self.q,
                    &q_servo,
                    &self.bf_from_pf,
                    None::<&mut ChaCha8Rng>,
                )?;
                return Err(e);
            }
        }
        self.truth =
            self.cell
                .truth_servo(&self.q, &q_servo, &self.bf_from_pf, Some(&mut self.rng))?;
        Ok(())
    }

    /// How the last completed move went (duration, settling, following error).
    pub fn last_move(&self) -> Option<&MoveOutcome> {
        self.last_move.as_ref()
    }

    /// A circular move (MoveC) of `frame` through `via`'s position to `goal` (BF) at
    /// `speed_m_s`, checked as a linear move is; returns the true tip positions along it (BF,
    /// one per physics step).
    pub fn move_circular(
        &mut self,
        via: &Isometry3<f64>,
        goal: &Isometry3<f64>,
        frame: &str,
        speed_m_s: f64,
    ) -> Result<Vec<Vector3<f64>>> {
        let via = &controller_resolution::quantize_pose(via);
        let goal = &controller_resolution::quantize_pose(goal);
        let speed_m_s = quantized_speed(speed_m_s);
        check_speed(speed_m_s)?;
        let from = self.reported_pose(frame)?;
        let path = circular_path(
            &self.arm,
            &self.q,
            via,
            goal,
            frame,
            &LinearPathOptions::default(),
        )?;
        let arc = Arc3::through(
            &from.translation.vector,
            &via.translation.vector,
            &goal.translation.vector,
        )
        .expect("checked by circular_path");
        self.run_cartesian(path, arc.length_m(), &from, goal, speed_m_s)
    }

    /// Runs a buffered path of `frame` moves (linear and circular, each to a fine point), and
    /// returns the ink the TRUE tip leaves on the part (within `contact_m` of its surface).
    /// The true tip at the end of each move (with its repeatability draw) is kept:
    /// [`TwinWorld::path_tips`].
    pub fn run_path(
        &mut self,
        moves: &[PathMove],
        frame: &str,
        speed_m_s: f64,
        contact_m: f64,
    ) -> Result<Vec<InkDot>> {
        let mut tips = Vec::new();
        self.path_tips.clear();
        for m in moves {
            match m {
                PathMove::Linear { to } => tips.extend(self.move_linear(to, frame, speed_m_s)?),
                PathMove::Circular { via, to } => {
                    tips.extend(self.move_circular(via, to, frame, speed_m_s)?)
                }
            }
            self.path_tips.push(self.truth.tip_bf);
        }
        let ink = self.part.ink(&tips, &self.bf_from_pf, contact_m);
        self.path_trace = tips;
        Ok(ink)
    }

    /// GROUND TRUTH: the true tip (BF) after every physics step of the last path run: the
    /// path the tool really drew.
    pub fn path_trace(&self) -> &[Vector3<f64>] {
        &self.path_trace
    }

    /// GROUND TRUTH: the true tip (BF) at the end of each move of the last path run, in order.
    pub fn path_tips(&self) -> &[Vector3<f64>] {
        &self.path_tips
    }

    /// GROUND TRUTH: the ink the last path run through the `Cell` trait left on the part.
    pub fn ink(&self) -> &[InkDot] {
        &self.ink
    }

    /// What a bystander sees of the cell now (the TRUE state: for pictures, not for the
    /// engine), the LED lit or not.
    pub fn bystander_frame(
        &self,
        bystander: &super::bystander::Bystander,
        led_on: bool,
    ) -> Result<RgbImage> {
        bystander.frame(&self.cell.drawables(&self.truth, led_on)?)
    }

    /// GROUND TRUTH: the true state were the arm at commanded joints `q` (no repeatability
    /// draw: the arm's systematic error only).
    pub fn truth_at(&self, q: &Joints) -> Result<CellTruth> {
        self.cell
            .truth(q, &self.bf_from_pf, None::<&mut ChaCha8Rng>)
    }

    /// What the engine may know of this cell: the scene's NOMINAL values (see
    /// [`crate::design::CellDesign::cell_setup`]).
    pub fn setup(&self) -> &CellSetup {
        &self.setup
    }

    pub(crate) fn set_ink(&mut self, ink: Vec<InkDot>) {
        self.ink = ink;
    }

    /// A burst of camera `cam` (rendered mode only), exposed with the other cameras' (one
    /// synchronised exposure: the first capture of each camera shares the blink phase,
    /// vibration and drift, a second capture or a move starts a new one); the clock advances
    /// by a burst's frames once per exposure.
    pub fn capture_burst(&mut self, cam: usize) -> Result<Vec<RgbImage>> {
        let draw = self.burst_draw(cam)?;
        self.cell.render_burst(cam, &self.truth, &draw)
    }

    /// The burst draw of camera `cam`: the current epoch's if this camera has not used it,
    /// else a new epoch's (drawn at the current clock, which then advances by the burst).
    /// Each camera gets its own sensor-noise stream.
    fn burst_draw(&mut self, cam: usize) -> Result<BurstDraw> {
        let fps = self.camera(cam)?.fps;
        let fresh = self
            .epoch
            .as_ref()
            .is_none_or(|e| e.used.get(cam).copied().unwrap_or(true));
        if fresh {
            let drift = self.drift();
            let draw = self.cell.draw_burst(&mut self.rng, self.clock_s, drift);
            self.clock_s += self.cell.scene.led.burst_frames as f64 / fps;
            self.epoch = Some(Epoch {
                draw,
                used: vec![false; self.cell.cameras.len()],
            });
        }
        let e = self.epoch.as_mut().expect("set above");
        e.used[cam] = true;
        let mut draw = e.draw;
        draw.noise_seed ^= (cam as u64 + 1).wrapping_mul(0x9E37_79B9_7F4A_7C15);
        Ok(draw)
    }

    /// The LED's position in camera `cam` (px), or None when it is not seen.
    pub fn observe_led(&mut self, cam: usize) -> Result<Option<Vector2<f64>>> {
        match self.mode {
            SensorMode::Rendered => {
                let frames = self.capture_burst(cam)?;
                led_in_burst(&frames)
            }
            SensorMode::Analytic => {
                let model = self.camera(cam)?.true_model;
                let draw = self.burst_draw(cam)?;
                let uv = analytic_led(
                    &self.cell.scene,
                    cam,
                    &model,
                    &self.truth.led_bf,
                    &draw,
                    &mut self.rng,
                );
                // Hidden by the arm or the tool: as the rendered frames would show it.
                let blocked = line_of_sight_blocked(
                    &self.cell.drawables(&self.truth, true)?,
                    &model.c,
                    &self.truth.led_bf,
                    self.cell.scene.led.radius_m + LED_SIGHT_MARGIN_M,
                );
                Ok(if blocked { None } else { uv })
            }
        }
    }

    /// The cues' positions in camera `cam` (px), most often detected first (rendered; the
    /// mean over every third frame of a burst) or in the fixture's order (analytic); the ones
    /// not seen are left out.
    pub fn observe_cues(&mut self, cam: usize) -> Result<Vec<Vector2<f64>>> {
        match self.mode {
            SensorMode::Rendered => {
                let frames = self.capture_burst(cam)?;
                Ok(cues_in_burst(&frames))
            }
            SensorMode::Analytic => {
                let model = self.camera(cam)?.true_model;
                let draw = self.burst_draw(cam)?;
                Ok(analytic_cues(
                    &self.cell.scene,
                    cam,
                    &model,
                    &self.truth.bf_from_pf,
                    &self.truth.cues_bf,
                    &draw,
                    &mut self.rng,
                )
                .into_iter()
                .flatten()
                .collect())
            }
        }
    }

    /// The operator moves the fixture by (dx, dy) m and `dyaw_deg` about its origin; it settles.
    pub fn move_fixture(&mut self, dx_m: f64, dy_m: f64, dyaw_deg: f64) -> Result<()> {
        let o = Point3::from(self.bf_from_pf.translation.vector);
        let moved = Isometry3::translation(dx_m, dy_m, 0.0)
            * Isometry3::rotation_wrt_point(
                UnitQuaternion::from_axis_angle(&Vector3::z_axis(), dyaw_deg.to_radians()),
                o,
            )
            * self.bf_from_pf;
        self.bf_from_pf = settle_fixture(&self.cell.scene, &moved, 0.005)?.bf_from_pf;
        self.dynamics.set_obstacles(&cell_obstacles(
            &self.cell.scene,
            &self.part,
            &self.bf_from_pf,
        ));
        self.epoch = None;
        let q_servo = self.dynamics.joints();
        self.truth =
            self.cell
                .truth_servo(&self.q, &q_servo, &self.bf_from_pf, Some(&mut self.rng))?;
        Ok(())
    }

    /// GROUND TRUTH (studies and tests only; never the engine): the true state now.
    pub fn truth(&self) -> &CellTruth {
        &self.truth
    }

    /// GROUND TRUTH: the height (m) of a point (BF) above the part's surface at the TRUE
    /// fixture pose (its distance to the surface).
    pub fn height_above_part(&self, p_bf: &Vector3<f64>) -> f64 {
        let p_pf = (self.bf_from_pf.inverse() * Point3::from(*p_bf)).coords;
        self.part.closest(&p_pf).0
    }

    /// GROUND TRUTH: the TRUE camera models.
    pub fn true_camera_models(&self) -> Vec<crate::camera::Cahvor> {
        self.cell.cameras.iter().map(|c| c.true_model).collect()
    }

    fn camera(&self, cam: usize) -> Result<&super::cell_render::TwinCamera> {
        self.cell
            .cameras
            .get(cam)
            .ok_or_else(|| Error::InvalidArgument {
                name: "camera".into(),
                message: format!("no camera {cam}: the scene has {}", self.cell.cameras.len()),
            })
    }

    /// The slow drift of the support so far: `drift_px` over a 5-minute teach run, along u.
    fn drift(&self) -> (f64, f64) {
        let d = self.cell.scene.vibration.drift_px * (self.clock_s / 300.0).min(1.0);
        (d, 0.5 * d)
    }
}

/// A tool speed (m/s) must be positive and finite.
fn check_speed(speed_m_s: f64) -> Result<()> {
    if speed_m_s > 0.0 && speed_m_s.is_finite() {
        Ok(())
    } else {
        Err(Error::InvalidArgument {
            name: "speed_m_s".into(),
            message: format!("{speed_m_s} must be positive"),
        })
    }
}
