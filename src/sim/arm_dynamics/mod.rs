//! The twin's arm in motion: the TRUE arm as a rapier3d multibody (one revolute joint per axis,
//! the URDF's masses and inertias), driven by joint servos that track the controller's
//! trajectory, so that moves take time, lag, overshoot a little and settle; and the arm's and
//! tool's collision shapes checked against the table, fixture and part at every step (the
//! controller's collision detection: the arm stops at first touch, the move fails).
//!
//! The servo of each joint is rapier's joint motor (acceleration-based spring-damper: natural
//! frequency `bandwidth_hz`, damping ratio `damping_ratio`) whose set-point is the trajectory
//! plus an integral term (`integral_hz`), the integral action that takes out gravity's steady
//! error, as a real drive's position loop does. A move is done when every joint is within
//! `in_position_urad` of its goal and nearly still (a `fine` point), or fails after
//! `settle_timeout_s`.
//!
//! Joint angles are the motor (encoder) side: the gearbox compliance and zero offsets of
//! [`crate::robot::TrueRobot`] act on top, as they do on a real arm. Rapier's multibody keeps a
//! revolute coordinate unwrapped, so joint 6's ±400° range needs no special care; the angle is
//! read back from the link's rotation and unwrapped against the previous step's.
//!
//! The collision shapes exert no force: they are tested against the cell after every step
//! (`collision.rs`) and the arm is stopped on the first touch, as a real controller's collision
//! detection would. The tool's last few millimetres (the felt tip that must touch the part to
//! draw) are not a collision shape; their touching is the ink
//! ([`super::physics::PartSurface::ink`]).
//!
//! Rapier works in f32: angles of a few radians resolve to ~0.5 µrad, poses to micrometres.

mod collision;
mod servo;
mod trajectory;

use nalgebra::{Isometry3, Point3, UnitQuaternion, Vector3};
use rapier3d::prelude::*;

pub use crate::robot::FELT_TIP_M;
use collision::{ArmShape, CollisionWatch};
pub use collision::{ContactChecks, Obstacle, CLEARANCE_MARGIN_M};
pub use servo::ServoSpec;
pub use trajectory::{Hold, JointMove, JointTrajectory, MoveOutcome, SampledPath};

use crate::error::{Error, Result};
use crate::robot::{arm_collision_shapes, SerialChain};

/// The arm's physics world.
pub struct ArmDynamics {
    spec: ServoSpec,
    bodies: RigidBodySet,
    colliders: ColliderSet,
    multibodies: MultibodyJointSet,
    impulse: ImpulseJointSet,
    pipeline: PhysicsPipeline,
    islands: IslandManager,
    broad: BroadPhaseBvh,
    narrow: NarrowPhase,
    ccd: CCDSolver,
    params: IntegrationParameters,
    joints: Vec<MultibodyJointHandle>,
    /// The arm's collision shapes and the cell's obstacles.
    watch: CollisionWatch,
    /// Touches of the arm or tool with the cell so far (each stopped its move).
    collisions: usize,
    q: [f64; 6],
    integral: [f64; 6],
    clock_s: f64,
}

impl std::fmt::Debug for ArmDynamics {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ArmDynamics")
            .field("q", &self.q)
            .field("clock_s", &self.clock_s)
            .finish()
    }
}

impl ArmDynamics {
    /// The TRUE arm `chain` at servo angles `q0` (rad), its tool tip `tip_tool0_m` (m, in
    /// tool0) for the felt tip's cut, among `obstacles`.
    pub fn new(
        chain: &SerialChain,
        q0: &[f64; 6],
        tip_tool0_m: &Vector3<f64>,
        obstacles: &[Obstacle],
        spec: &ServoSpec,
    ) -> Result<Self> {
        spec.validate()?;
        if chain.dof() != 6 {
            return Err(Error::InvalidModel(format!(
                "the twin's arm needs 6 joints, the chain has {}",
                chain.dof()
            )));
        }
        let mut bodies = RigidBodySet::new();
        let colliders = ColliderSet::new();
        let mut multibodies = MultibodyJointSet::new();
        let base = bodies.insert(RigidBodyBuilder::fixed().build());
        // The collision shapes in the URDF's order, with the moving body (1..=6) each rides on.
        let shapes = arm_collision_shapes(chain, tip_tool0_m.norm());
        let mut link_bodies = vec![base];
        let mut joints = Vec::with_capacity(6);
        let w = 2.0 * std::f64::consts::PI * spec.bandwidth_hz;
        let stiffness = (w * w) as f32;
        let damping = (2.0 * spec.damping_ratio * w) as f32;
        for (i, j) in chain.joints.iter().enumerate() {
            // Mass properties of every URDF link riding on this joint's body.
            let mut mprops = MassProperties::default();
            for l in chain.links.iter().filter(|l| l.after_joints == i + 1) {
                if l.mass <= 0.0 {
                    continue;
                }
                let com = l.fixed_from * Point3::from(l.centre_of_mass);
                let rot = l.fixed_from.rotation.to_rotation_matrix();
                let inertia = rot.matrix() * l.inertia * rot.matrix().transpose();
                mprops += MassProperties::with_inertia_matrix(
                    com.cast::<f32>(),
                    l.mass as f32,
                    inertia.cast::<f32>(),
                );
            }
            if mprops.mass() <= 0.0 {
                mprops = MassProperties::new(Point3::origin(), 0.01, Vector3::repeat(1e-5));
            }
            // The body's mass properties summed as rapier sums them over massless attached
            // colliders and then the additional ones (an earlier version attached the
            // collision shapes as colliders: this keeps its dynamics to the last bit).
            let mut summed = MassProperties::default();
            for s in shapes.iter().filter(|s| s.after_joints == i + 1) {
                summed += MassProperties::default().transform_by(&s.joint_from_shape.cast::<f32>());
            }
            summed += mprops;
            let body = bodies.insert(
                RigidBodyBuilder::dynamic()
                    .additional_mass_properties(summed)
                    // The feedforward cancels all but this fraction of the weight.
                    .gravity_scale(spec.gravity_model_error as Real)
                    .can_sleep(false)
                    .build(),
            );
            let to_axis = UnitQuaternion::rotation_between(&Vector3::x(), &j.axis)
                .unwrap_or_else(|| {
                    UnitQuaternion::from_axis_angle(&Vector3::z_axis(), std::f64::consts::PI)
                })
                .cast::<f32>();
            let frame1 =
                j.origin.cast::<f32>() * Isometry3::from_parts(Default::default(), to_axis);
            let frame2 = Isometry3::from_parts(Default::default(), to_axis);
            let joint = GenericJointBuilder::new(JointAxesMask::LOCKED_REVOLUTE_AXES)
                .local_frame1(frame1)
                .local_frame2(frame2)
                .motor_model(JointAxis::AngX, MotorModel::AccelerationBased)
                .set_motor(JointAxis::AngX, q0[i] as f32, 0.0, stiffness, damping)
                .motor_max_force(JointAxis::AngX, Real::MAX)
                .build();
            let handle = multibodies
                .insert(link_bodies[i], body, joint, true)
                .ok_or_else(|| {
                    Error::InvalidModel(format!("joint `{}` would close a loop", j.name))
                })?;
            joints.push(handle);
            link_bodies.push(body);
        }
        let arm_shapes = shapes
            .into_iter()
            .map(|s| {
                ArmShape::new(
                    s.link,
                    link_bodies[s.after_joints],
                    s.joint_from_shape.cast::<f32>(),
                    s.shape,
                )
            })
            .collect();
        let mut world = ArmDynamics {
            spec: spec.clone(),
            bodies,
            colliders,
            multibodies,
            impulse: ImpulseJointSet::new(),
            pipeline: PhysicsPipeline::new(),
            islands: IslandManager::new(),
            broad: BroadPhaseBvh::new(),
            narrow: NarrowPhase::new(),
            ccd: CCDSolver::new(),
            params: IntegrationParameters {
                dt: spec.step_s as f32,
                // The chain is exact in reduced coordinates; one iteration of the six motor
                // constraints suffices, as the integral action brings every move to the same
                // in-position tolerance (tests/arm_dynamics.rs), at a third of four's cost.
                num_solver_iterations: 1,
                ..Default::default()
            },
            joints,
            watch: CollisionWatch::new(arm_shapes),
            collisions: 0,
            q: *q0,
            integral: [0.0; 6],
            clock_s: 0.0,
        };
        world.set_obstacles(obstacles);
        world.place(q0);
        // The arm must start clear.
        world.step_once(q0, &[0.0; 6]);
        world.check_contacts_except(&[])?;
        Ok(world)
    }

    /// Each moving link's body as rapier holds it: pose (BF), centre of mass (BF, m) and
    /// mass (kg), joint 1's first.
    pub fn link_bodies(&self) -> Vec<(Isometry3<f64>, Point3<f64>, f64)> {
        self.joints
            .iter()
            .map(|h| {
                let (mb, id) = self.multibodies.get(*h).unwrap();
                let b = &self.bodies[mb.link(id).unwrap().rigid_body_handle()];
                (
                    b.position().cast::<f64>(),
                    b.center_of_mass().cast::<f64>(),
                    b.mass() as f64,
                )
            })
            .collect()
    }

    /// The servo (encoder-side) joint angles now (rad).
    pub fn joints(&self) -> [f64; 6] {
        self.q
    }

    /// How many times the arm or its tool touched the cell (each touch stopped its move).
    pub fn collisions(&self) -> usize {
        self.collisions
    }

    /// Simulated time of this world (s).
    pub fn clock_s(&self) -> f64 {
        self.clock_s
    }

    /// Puts the arm at `q` (rad) at rest (no dynamics): the start pose.
    fn place(&mut self, q: &[f64; 6]) {
        let (mb, _) = self
            .multibodies
            .get_mut(self.joints[0])
            .expect("the arm's multibody");
        // Generalised coordinates in link order: the root's (none when fixed), then one per
        // revolute joint.
        let mut disp: Vec<Real> = Vec::with_capacity(mb.ndofs());
        let mut k = 0;
        for link in mb.links() {
            let n = link.joint().ndofs();
            if link.is_root() {
                disp.extend(std::iter::repeat_n(0.0, n));
            } else {
                disp.push(q[k] as Real);
                k += 1;
            }
        }
        mb.apply_displacements(&disp);
        mb.forward_kinematics(&self.bodies, false);
        mb.update_rigid_bodies(&mut self.bodies, false);
        self.q = *q;
        self.watch.forget();
        self.watch.update(&self.bodies);
    }

    /// Reads every joint angle (rad) from its link's rotation, unwrapped against the last
    /// reading.
    fn read_joints(&self) -> [f64; 6] {
        let mut q = [0.0; 6];
        for (i, (h, qi)) in self.joints.iter().zip(q.iter_mut()).enumerate() {
            let (mb, link_id) = self.multibodies.get(*h).expect("joint");
            let link = mb.link(link_id).expect("link");
            let data = &link.joint().data;
            let rel = data.local_frame1.rotation.inverse()
                * link.local_to_parent().rotation
                * data.local_frame2.rotation;
            // A rotation about x: q = 2 atan2(i, w).
            let a = 2.0 * (rel.i as f64).atan2(rel.w as f64);
            let two_pi = 2.0 * std::f64::consts::PI;
            let k = ((self.q[i] - a) / two_pi).round();
            *qi = a + k * two_pi;
        }
        q
    }

    fn step_once(&mut self, set_q: &[f64; 6], set_qd: &[f64; 6]) {
        for i in 0..6 {
            let (mb, link_id) = self.multibodies.get_mut(self.joints[i]).expect("joint");
            let link = mb.link_mut(link_id).expect("link");
            let (stiffness, damping) = {
                let m = link.joint.data.motor(JointAxis::AngX).expect("motor");
                (m.stiffness, m.damping)
            };
            link.joint.data.set_motor(
                JointAxis::AngX,
                (set_q[i] + self.integral[i]) as Real,
                set_qd[i] as Real,
                stiffness,
                damping,
            );
        }
        let gravity = vector![0.0, 0.0, -9.81];
        self.pipeline.step(
            &gravity,
            &self.params,
            &mut self.islands,
            &mut self.broad,
            &mut self.narrow,
            &mut self.bodies,
            &mut self.colliders,
            &mut self.impulse,
            &mut self.multibodies,
            &mut self.ccd,
            &(),
            &(),
        );
        self.clock_s += self.spec.step_s;
        self.watch.update(&self.bodies);
        let q = self.read_joints();
        // PI position loop: the set-point offset b grows as ω_i ∫ e dt.
        let ki = 2.0 * std::f64::consts::PI * self.spec.integral_hz;
        for i in 0..6 {
            self.integral[i] += ki * (set_q[i] - q[i]) * self.spec.step_s;
        }
        self.q = q;
    }

    /// Runs `trajectory` from the arm's present state until it has settled at its end;
    /// `on_step` sees the clock (s, from the move's start) and the servo angles after every
    /// physics step. A collision stops the arm where it is and fails the move; a move that
    /// starts touching (after a collision) may back out: the pairs touching at its start
    /// are passed over until they part.
    pub fn run(
        &mut self,
        trajectory: &dyn JointTrajectory,
        mut on_step: impl FnMut(f64, &[f64; 6]),
    ) -> Result<MoveOutcome> {
        let dt = self.spec.step_s;
        let end = trajectory.duration_s();
        let (goal, _) = trajectory.at(end);
        let tol = self.spec.in_position_urad * 1e-6;
        let tol_speed = self.spec.in_position_speed_urad_s * 1e-6;
        let mut t = 0.0;
        let mut max_err: f64 = 0.0;
        let mut excused = self.touching();
        loop {
            t += dt;
            let (sq, sqd) = trajectory.at(t);
            let before = self.q;
            self.step_once(&sq, &sqd);
            // Rates by difference: rapier's joint velocities carry the solver's bias.
            let qd: [f64; 6] = std::array::from_fn(|i| (self.q[i] - before[i]) / dt);
            on_step(t, &self.q);
            if !excused.is_empty() {
                let now = self.touching();
                excused.retain(|p| now.contains(p));
            }
            if let Err(e) = self.check_contacts_except(&excused) {
                self.collisions += 1;
                self.hold();
                return Err(e);
            }
            let err = (0..6)
                .map(|i| (sq[i] - self.q[i]).abs())
                .fold(0.0, f64::max);
            max_err = max_err.max(err);
            if t >= end {
                let settled =
                    (0..6).all(|i| (goal[i] - self.q[i]).abs() <= tol && qd[i].abs() <= tol_speed);
                if settled {
                    return Ok(MoveOutcome {
                        duration_s: t,
                        settle_s: t - end,
                        max_following_error_rad: max_err,
                    });
                }
                if t - end > self.spec.settle_timeout_s {
                    let worst = (0..6)
                        .max_by(|&a, &b| {
                            (goal[a] - self.q[a])
                                .abs()
                                .total_cmp(&(goal[b] - self.q[b]).abs())
                        })
                        .unwrap_or(0);
                    return Err(Error::MoveFailed(format!(
                        "joint {} did not settle within {} s: {:.1} µrad from its goal",
                        worst + 1,
                        self.spec.settle_timeout_s,
                        (goal[worst] - self.q[worst]).abs() * 1e6
                    )));
                }
            }
        }
    }

    /// Stops the arm where it is (after a collision): the servos hold the present angles.
    /// (The integral terms are kept: they hold the arm against gravity.)
    fn hold(&mut self) {
        let (mb, _) = self.multibodies.get_mut(self.joints[0]).expect("joint");
        mb.generalized_velocity_mut().fill(0.0);
    }
}
