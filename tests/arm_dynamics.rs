//! The twin's arm dynamics (rapier3d multibody with joint servos): moves take time and settle
//! at their goal, joint 6 goes past ±180°, the servos' integral action holds the weight, lines are
//! drawn straight at process speed, and an arm driven into the part is stopped with a
//! collision naming what touched what.
//!
//! The references are physical: the min-jerk profile's duration (15/8 of distance over peak
//! rate, and √(10/√3 · distance / peak acceleration)); the chain's forward kinematics and the
//! URDF's masses for rapier's links; the part's surface position from the scene.

use std::path::Path;

use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};
use rapier3d::prelude::SharedShape;
use teachless::error::Error;
use teachless::robot::{RobotErrorModel, SerialChain, TrueRobot};
use teachless::sim::{
    ArmDynamics, ContactChecks, Hold, JointMove, JointTrajectory, Obstacle, Scene, SensorMode,
    ServoSpec, TwinWorld,
};

fn scene() -> Scene {
    Scene::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/glue_cell.toml")).unwrap()
}

fn true_robot() -> TrueRobot {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let chain = SerialChain::from_urdf_file(&root.join("robots/abb_irb140/irb140.urdf")).unwrap();
    let model =
        RobotErrorModel::from_toml_file(&root.join("robots/abb_irb140/error_model.toml")).unwrap();
    TrueRobot::new(&chain, model).unwrap()
}

const HOME: [f64; 6] = [0.0, 0.349, 0.175, 0.0, 1.047, 0.0];

fn speeds(chain: &SerialChain) -> [f64; 6] {
    std::array::from_fn(|i| chain.joints[i].max_speed)
}

#[test]
fn a_joint_move_takes_its_profile_time_and_settles_at_the_goal() {
    let robot = true_robot();
    let spec = ServoSpec::default();
    let tip = Vector3::new(0.0, 0.0, 0.15);
    let mut arm = ArmDynamics::new(&robot.chain, &HOME, &tip, &[], &spec).unwrap();
    let goal = [0.6, 0.5, -0.2, 0.8, 0.7, -1.0];
    let mv = JointMove::new(&HOME, &goal, &speeds(&robot.chain), 1.0, &spec);
    // The slowest joint sets the time: joint 6 moves 1 rad at 7.85 rad/s peak; joint 1
    // 0.6 rad at 3.49 rad/s; the acceleration limit (12 rad/s²) needs √(5.77·1/12) = 0.69 s.
    let by_speed: f64 = 15.0 / 8.0 * 0.6 / 3.490_658_503_988_66;
    let by_accel = (10.0 / 3f64.sqrt() * 1.0 / 12.0f64).sqrt();
    assert!(
        (mv.duration_s() - by_speed.max(by_accel)).abs() < 1e-9,
        "{}",
        mv.duration_s()
    );
    let mut max_rate: f64 = 0.0;
    let mut last = HOME;
    let o = arm
        .run(&mv, |_, q| {
            max_rate = max_rate.max(((q[0] - last[0]) / spec.step_s).abs());
            last = *q;
        })
        .unwrap();
    assert!(o.duration_s >= mv.duration_s(), "{o:?}");
    assert!(
        o.settle_s > 0.0 && o.settle_s < 0.5,
        "settling took {} s",
        o.settle_s
    );
    for (i, (q, g)) in arm.joints().iter().zip(goal).enumerate() {
        let e = (q - g).abs();
        assert!(
            e <= spec.in_position_urad * 1e-6,
            "joint {}: {e} rad off",
            i + 1
        );
    }
    // The servos follow with a lag but never run away: joint 1's rate stays near the profile's
    // peak (0.6 rad × 15/8 / duration).
    let peak = 15.0 / 8.0 * 0.6 / mv.duration_s();
    assert!(
        max_rate < 1.3 * peak,
        "joint 1 peaked at {max_rate} rad/s (profile {peak})"
    );
    assert!(o.max_following_error_rad > 1e-5, "{o:?}");
}

#[test]
fn joint_six_turns_past_half_a_turn_without_wrapping() {
    let robot = true_robot();
    let spec = ServoSpec::default();
    let tip = Vector3::new(0.0, 0.0, 0.15);
    let mut arm = ArmDynamics::new(&robot.chain, &HOME, &tip, &[], &spec).unwrap();
    let mut goal = HOME;
    goal[5] = 390f64.to_radians();
    let mv = JointMove::new(&HOME, &goal, &speeds(&robot.chain), 1.0, &spec);
    arm.run(&mv, |_, _| {}).unwrap();
    assert!(
        (arm.joints()[5] - goal[5]).abs() < 1e-5,
        "{}",
        arm.joints()[5]
    );
    goal[5] = -390f64.to_radians();
    let mv = JointMove::new(&arm.joints(), &goal, &speeds(&robot.chain), 1.0, &spec);
    arm.run(&mv, |_, _| {}).unwrap();
    assert!(
        (arm.joints()[5] - goal[5]).abs() < 1e-5,
        "{}",
        arm.joints()[5]
    );
}

#[test]
fn the_multibody_matches_the_chain_and_integral_action_takes_out_the_sag() {
    let robot = true_robot();
    let tip = Vector3::new(0.0, 0.0, 0.15);
    // No feedforward, no integral: the servos' springs alone hold the weight.
    let spec = ServoSpec {
        integral_hz: 0.0,
        gravity_model_error: 1.0,
        in_position_urad: 1e4,
        ..ServoSpec::default()
    };
    for q in [HOME, [0.0, -0.6, -0.3, 0.0, 0.5, 0.0]] {
        let mut arm = ArmDynamics::new(&robot.chain, &q, &tip, &[], &spec).unwrap();
        // Rapier's links are where the chain's forward kinematics puts them, and as heavy as
        // the URDF says (the moving links, tool and LED box).
        let frames = robot.chain.joint_frames(&q);
        for (i, (pose, _, _)) in arm.link_bodies().iter().enumerate() {
            let d = (pose.translation.vector - frames[i + 1].translation.vector).norm();
            assert!(d < 1e-4, "link {} is {d} m off the chain", i + 1);
        }
        let mass: f64 = arm.link_bodies().iter().map(|l| l.2).sum();
        assert!(
            (mass - (28.0 + 14.0 + 16.0 + 9.0 + 3.0 + 0.5 + 0.4 + 0.3)).abs() < 1e-3,
            "{mass} kg"
        );
        // Held still, the servos' springs alone give way under the weight. (Rapier's soft
        // motors do not balance it joint by joint the way a stiffness matrix would: at the
        // second pose joint 1 turns by 0.5 mrad with no gravity torque about it, so only the
        // size of the sag is checked; the integral action below takes all of it out.)
        arm.run(&Hold { q, duration_s: 2.0 }, |_, _| {}).unwrap();
        let sag = arm.joints()[1] - q[1];
        assert!(sag.abs() > 1e-4, "joint 2 sagged {sag} rad");
    }
    // With the default servo (feedforward and integral action) the sag is gone.
    let spec = ServoSpec::default();
    let mut arm = ArmDynamics::new(&robot.chain, &HOME, &tip, &[], &spec).unwrap();
    arm.run(
        &Hold {
            q: HOME,
            duration_s: 1.0,
        },
        |_, _| {},
    )
    .unwrap();
    for (i, (q, h)) in arm.joints().iter().zip(HOME).enumerate() {
        assert!((q - h).abs() <= 5e-6, "joint {}", i + 1);
    }
}

/// A tool pose over the flat region of the part (the tip pointing down, into PF's −y) at
/// height `y_pf_m` in PF.
fn over_flat(w: &TwinWorld, x_pf_m: f64, y_pf_m: f64) -> Isometry3<f64> {
    let bf_from_pf = w.truth().bf_from_pf;
    let down = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI);
    let p = bf_from_pf * Point3::new(x_pf_m, y_pf_m, 0.09);
    Isometry3::from_parts(Translation3::from(p.coords), down)
}

#[test]
fn a_line_at_process_speed_is_drawn_straight_and_moves_take_cell_time() {
    let mut w = TwinWorld::new(scene(), 3, SensorMode::Analytic).unwrap();
    w.move_linear(&over_flat(&w, 0.13, 0.03), "tool_tip", 0.1)
        .unwrap();
    let t0 = w.clock_s();
    let tips = w
        .move_linear(&over_flat(&w, 0.19, 0.03), "tool_tip", 0.02)
        .unwrap();
    // 60 mm at 20 mm/s peak on a min-jerk profile: 15/8 × 3 s, plus settling.
    let dt = w.clock_s() - t0;
    assert!((5.625..6.2).contains(&dt), "{dt} s");
    // The true tip's path is a straight line to within 20 µm (the true arm's kinematic error
    // is smooth; the servo lag at 20 mm/s is a few µm).
    let (a, b) = (tips[0], *tips.last().unwrap());
    let dir = (b - a).normalize();
    let worst = tips
        .iter()
        .map(|p| ((p - a) - dir * (p - a).dot(&dir)).norm())
        .fold(0.0, f64::max);
    assert!(worst < 20e-6, "off the line by {} µm", worst * 1e6);
    assert!(tips.len() as f64 >= 5.6 / w.scene().robot.servo.step_s);
}

#[test]
fn driving_the_tool_into_the_part_is_a_collision_that_stops_the_arm() {
    let mut w = TwinWorld::new(scene(), 4, SensorMode::Analytic).unwrap();
    w.move_linear(&over_flat(&w, 0.15, 0.03), "tool_tip", 0.1)
        .unwrap();
    // The felt tip may touch the surface (y = 0.002 in PF) ...
    w.move_linear(&over_flat(&w, 0.15, 0.0025), "tool_tip", 0.02)
        .unwrap();
    // ... but 10 mm further down the nozzle meets the sheet.
    let goal = over_flat(&w, 0.15, -0.008);
    let err = w.move_linear(&goal, "tool_tip", 0.02).unwrap_err();
    match &err {
        Error::Collision { link, obstacle, .. } => {
            assert_eq!(link, "tool", "{err}");
            assert!(obstacle == "part" || obstacle == "fixture plate", "{err}");
        }
        other => panic!("expected a collision, got {other}"),
    }
    // It stopped short of the goal, with the controller reporting where it is.
    let at = w.reported_pose("tool_tip").unwrap();
    let bf_from_pf = w.truth().bf_from_pf;
    let y_pf = (bf_from_pf.inverse() * Point3::from(at.translation.vector)).y;
    assert!(
        y_pf > -0.004 && y_pf < 0.0025,
        "stopped at y = {y_pf} m in PF"
    );
    // Backing out works.
    w.move_linear(&over_flat(&w, 0.15, 0.03), "tool_tip", 0.05)
        .unwrap();
}

#[test]
fn servo_keys_are_checked_by_name() {
    // In a scene file: a misspelt key, a value out of range.
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/glue_cell.toml");
    let text = std::fs::read_to_string(&path).unwrap();
    for (name, from, to, want) in [
        (
            "misspelt",
            "bandwidth_hz = 12.0",
            "bandwith_hz = 12.0",
            "bandwith_hz",
        ),
        (
            "range",
            "integral_hz = 2.0",
            "integral_hz = 20.0",
            "robot.servo.integral_hz",
        ),
    ] {
        assert!(text.contains(from));
        // The scene's relative paths resolve against its folder: keep the copy beside it.
        let p = path.with_file_name(format!(".test-servo-{name}-{}.toml", std::process::id()));
        std::fs::write(&p, text.replace(from, to)).unwrap();
        let err = Scene::load(&p).unwrap_err().to_string();
        let _ = std::fs::remove_file(&p);
        assert!(err.contains(want), "{err}");
    }
    let bad = ServoSpec {
        bandwidth_hz: -1.0,
        ..ServoSpec::default()
    };
    assert!(bad
        .validate()
        .unwrap_err()
        .to_string()
        .contains("robot.servo.bandwidth_hz"));
    let coarse = ServoSpec {
        step_s: 0.01,
        ..ServoSpec::default()
    };
    assert!(coarse
        .validate()
        .unwrap_err()
        .to_string()
        .contains("robot.servo.step_s"));
}

/// One joint-1 swing of the arm from HOME past a ball of radius 5 cm whose centre lies
/// `out_m` radially outward of where the wrist passes, with contacts checked as `checks` says:
/// the outcome (the move's duration, or the collision's link and joints) and the end joints.
fn swing_past_ball(out_m: f64, checks: ContactChecks) -> (String, [f64; 6]) {
    let robot = true_robot();
    let spec = ServoSpec::default();
    let tip = Vector3::new(0.0, 0.0, 0.15);
    let probe = ArmDynamics::new(&robot.chain, &HOME, &tip, &[], &spec).unwrap();
    // The wrist (joint 6's body) at HOME, turned half-way through the swing about BF z
    // (joint 1's axis), pushed out radially.
    let wrist = probe.link_bodies()[5].0.translation.vector;
    let half = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), 0.25) * wrist;
    let radial = Vector3::new(half.x, half.y, 0.0).normalize();
    let ball = Obstacle {
        name: "ball".into(),
        shape: SharedShape::ball(0.05),
        bf_from_obstacle: Isometry3::translation(
            half.x + out_m * radial.x,
            half.y + out_m * radial.y,
            half.z,
        ),
    };
    let mut arm = ArmDynamics::new(&robot.chain, &HOME, &tip, &[ball], &spec).unwrap();
    arm.set_contact_checks(checks);
    let mut goal = HOME;
    goal[0] += 0.5;
    let mv = JointMove::new(&HOME, &goal, &speeds(&robot.chain), 1.0, &spec);
    let outcome = match arm.run(&mv, |_, _| {}) {
        Ok(o) => format!("moved in {} s", o.duration_s),
        Err(Error::Collision {
            link, joints_deg, ..
        }) => format!("{link} hit at {joints_deg:?}"),
        Err(e) => panic!("{e}"),
    };
    (outcome, arm.joints())
}

#[test]
fn contacts_checked_only_where_they_may_touch_are_those_found_by_checking_every_step() {
    // The reference is the plain method: every arm shape against every obstacle at every
    // physics step (parry's exact intersection test, what rapier's sensors did). The default
    // skips a pair while its last clearance exceeds how far the shape can have moved; it must
    // find the same first touch at the same step, and miss none, over offsets from a ball the
    // wrist runs through to one it passes by.
    let mut touched = 0;
    let mut cleared = 0;
    let mut last_touch = None;
    let mut first_clear = None;
    for k in 0..24 {
        let out_m = 0.01 * k as f64;
        let lazy = swing_past_ball(out_m, ContactChecks::WhereTheyMayTouch);
        let every = swing_past_ball(out_m, ContactChecks::EveryStep);
        assert_eq!(lazy, every, "{out_m} m out");
        if lazy.0.starts_with("moved") {
            cleared += 1;
            first_clear.get_or_insert(out_m);
        } else {
            touched += 1;
            last_touch = Some(out_m);
        }
    }
    assert!(
        touched >= 3 && cleared >= 3,
        "{touched} touched, {cleared} cleared"
    );
    // At the edge: bisect to 20 µm between the last offset that touches and the first that
    // clears; both methods agree on each side of it.
    let (mut lo, mut hi) = (last_touch.unwrap(), first_clear.unwrap());
    assert!(lo < hi);
    while hi - lo > 20e-6 {
        let mid = 0.5 * (lo + hi);
        let lazy = swing_past_ball(mid, ContactChecks::WhereTheyMayTouch);
        assert_eq!(
            lazy,
            swing_past_ball(mid, ContactChecks::EveryStep),
            "{mid} m out"
        );
        if lazy.0.starts_with("moved") {
            hi = mid;
        } else {
            lo = mid;
        }
    }
}
