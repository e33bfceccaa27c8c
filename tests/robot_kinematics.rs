//! IRB 140 kinematics: forward kinematics against an independent DH model, FK → IK → FK
//! round trips over thousands of random poses, limits, configuration data, singularities,
//! linear moves, and URDF loading errors.
//!
//! The independent model is Peter Corke's IRB 140 DH table (Robotics Toolbox `mdl_irb140`, as
//! source: tests/reference/README.md): d = [0.352 0 0 0.380 0 0.065], a = [0.070 0.360 0 0 0 0],
//! α = [−90° 0 −90° 90° −90° 0], θ offsets [0 −90° 0 0 0 180°], standard DH
//! `T_i = Rz(θ_i) Tz(d_i) Tx(a_i) Rx(α_i)`, written here without any project code.

use std::path::Path;

use nalgebra::{Isometry3, Matrix4, Translation3, UnitQuaternion, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use teachless::robot::{
    configuration, linear_path, singularities, LinearPathOptions, OpwArm, SerialChain, Singularity,
    SingularityTolerance, IRB140_URDF,
};
use teachless::Error;

fn arm() -> OpwArm {
    OpwArm::from_urdf_file(&Path::new(env!("CARGO_MANIFEST_DIR")).join(IRB140_URDF)).unwrap()
}

/// Corke's DH model: the flange frame for DH joint angles.
fn dh_flange(q: &[f64; 6]) -> Matrix4<f64> {
    let d = [0.352, 0.0, 0.0, 0.380, 0.0, 0.065];
    let a = [0.070, 0.360, 0.0, 0.0, 0.0, 0.0];
    let alpha = [-90f64, 0.0, -90.0, 90.0, -90.0, 0.0].map(f64::to_radians);
    let offset = [0f64, -90.0, 0.0, 0.0, 0.0, 180.0].map(f64::to_radians);
    let mut t = Matrix4::identity();
    for i in 0..6 {
        let th = q[i] + offset[i];
        let (ct, st, ca, sa) = (th.cos(), th.sin(), alpha[i].cos(), alpha[i].sin());
        #[rustfmt::skip]
        let ti = Matrix4::new(
            ct, -st * ca,  st * sa, a[i] * ct,
            st,  ct * ca, -ct * sa, a[i] * st,
            0.0,      sa,       ca,      d[i],
            0.0,     0.0,      0.0,       1.0,
        );
        t *= ti;
    }
    t
}

fn random_joints(arm: &OpwArm, rng: &mut ChaCha8Rng) -> [f64; 6] {
    let mut q = [0.0; 6];
    for (i, j) in arm.chain.joints.iter().enumerate() {
        q[i] = rng.random_range(j.lower..j.upper);
    }
    q
}

/// DH joint angles for URDF joint angles. Corke's frames turn the same way as the URDF's
/// (worked out from the table: z1 = +y, z3 = the forearm, z4 = +y, z5 = the flange normal, all
/// as in the URDF at zero), so the angles are the same; the offsets are in `dh_flange`.
fn to_dh(q: &[f64; 6]) -> [f64; 6] {
    *q
}

#[test]
fn forward_kinematics_matches_the_independent_dh_model() {
    let arm = arm();
    let zero = arm.forward(&[0.0; 6], "tool0").unwrap();
    // tool0 at zero joints: 0.070 + 0.380 + 0.065 forward, 0.352 + 0.360 up.
    assert!((zero.translation.vector - Vector3::new(0.515, 0.0, 0.712)).norm() < 1e-12);
    let dh0 = dh_flange(&to_dh(&[0.0; 6]));
    let dh0_rot = dh0.fixed_view::<3, 3>(0, 0).into_owned();
    // The DH flange frame and tool0 differ by a constant rotation, fixed at q = 0.
    let tool0_from_dh = zero.rotation.to_rotation_matrix().matrix().transpose() * dh0_rot;
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    for _ in 0..500 {
        let q = random_joints(&arm, &mut rng);
        let ours = arm.forward(&q, "tool0").unwrap();
        let dh = dh_flange(&to_dh(&q));
        let dp = (ours.translation.vector - dh.fixed_view::<3, 1>(0, 3).into_owned()).norm();
        assert!(dp < 1e-9, "position differs by {dp} m at {q:?}");
        let rot = ours.rotation.to_rotation_matrix().matrix() * tool0_from_dh;
        let dr = (rot - dh.fixed_view::<3, 3>(0, 0)).amax();
        assert!(dr < 1e-9, "orientation differs by {dr} at {q:?}");
    }
}

#[test]
fn opw_parameters_are_the_published_ones() {
    let p = arm().parameters;
    for (got, want) in [
        (p.a1, 0.070),
        (p.a2, 0.0),
        (p.b, 0.0),
        (p.c1, 0.352),
        (p.c2, 0.360),
        (p.c3, 0.380),
        (p.c4, 0.065),
    ] {
        assert!((got - want).abs() < 1e-12, "{got} vs {want}");
    }
}

#[test]
fn fk_ik_fk_round_trip_over_random_poses() {
    let arm = arm();
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    let (mut eligible, mut found_original) = (0, 0);
    let trials = 3000;
    for _ in 0..trials {
        let q = random_joints(&arm, &mut rng);
        for frame in ["tool0", "tool_tip"] {
            let pose = arm.forward(&q, frame).unwrap();
            let sols = arm.inverse(&pose, frame, Some(&q)).unwrap();
            for s in &sols {
                assert!(arm.chain.within_limits(s), "{s:?} outside the limits");
                let back = arm.forward(s, frame).unwrap();
                let d = back.inverse() * pose;
                assert!(
                    d.translation.vector.norm() < 1e-7 && d.rotation.angle() < 1e-7,
                    "{s:?}"
                );
            }
            // Nearest first: away from the wrist singularity the original is the first.
            if q[4].sin().abs() > 1e-3 {
                eligible += 1;
                let first = sols[0];
                if first.iter().zip(&q).all(|(a, b)| (a - b).abs() < 1e-6) {
                    found_original += 1;
                }
            }
        }
    }
    assert!(eligible > 5900);
    assert_eq!(
        found_original, eligible,
        "the commanded joints were not the nearest solution every time"
    );
}

#[test]
fn unreachable_and_out_of_limit_requests_are_errors() {
    let arm = arm();
    let far = Isometry3::from_parts(Translation3::new(1.5, 0.0, 0.5), UnitQuaternion::identity());
    match arm.inverse(&far, "tool0", None) {
        Err(Error::Unreachable(m)) => assert!(m.contains("out of the arm's reach"), "{m}"),
        other => panic!("{other:?}"),
    }
    // Poses the arm reaches only past its limits (joint 5 beyond ±115°, joint 3 beyond its
    // range): drawn from joint values outside the limits, some have no solution inside them,
    // and say so.
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let mut limit_errors = 0;
    for _ in 0..500 {
        let mut q = random_joints(&arm, &mut rng);
        q[4] = rng.random_range(2.1..3.1);
        q[2] = rng.random_range(0.9..1.5);
        let pose = arm.forward(&q, "tool0").unwrap();
        match arm.inverse(&pose, "tool0", None) {
            Ok(sols) => assert!(sols.iter().all(|s| arm.chain.within_limits(s))),
            Err(Error::Unreachable(m)) => {
                assert!(m.contains("none inside the joint limits"), "{m}");
                limit_errors += 1;
            }
            Err(e) => panic!("{e}"),
        }
    }
    assert!(
        limit_errors > 10,
        "only {limit_errors} poses reachable only outside the limits"
    );
    let e = arm
        .chain
        .check_limits(&[0.0, 2.5, 0.0, 0.0, 0.0, 0.0])
        .unwrap_err();
    assert!(
        matches!(e, Error::OutOfLimits { .. }) && e.to_string().contains("joint_2"),
        "{e}"
    );
    assert!(arm
        .chain
        .check_limits(&[0.0, f64::NAN, 0.0, 0.0, 0.0, 0.0])
        .is_err());
    assert!(arm
        .forward(&[0.0; 6], "no_such_frame")
        .unwrap_err()
        .to_string()
        .contains("no frame `no_such_frame`"));
    assert!(arm.chain.forward(&[0.0; 5], "tool0").is_err());
    let nan_pose = Isometry3::from_parts(
        Translation3::new(f64::NAN, 0.0, 0.5),
        UnitQuaternion::identity(),
    );
    assert!(arm.inverse(&nan_pose, "tool0", None).is_err());
    assert!(
        arm.inverse(&far, "link_3", None).is_err(),
        "a frame before the wrist is no IK target"
    );
}

#[test]
fn every_solution_inside_the_limits_is_returned_including_extra_turns() {
    let arm = arm();
    // Joint 6 spans ±400°: a pose with q6 = 10° is also reached at 370° and −350°.
    let q = [0.2, 0.1, -0.3, 0.4, 0.8, 10f64.to_radians()];
    let sols = arm
        .inverse(&arm.forward(&q, "tool0").unwrap(), "tool0", Some(&q))
        .unwrap();
    for want in [10.0, 370.0, -350.0] {
        assert!(
            sols.iter()
                .any(|s| (s[5].to_degrees() - want).abs() < 1e-6 && (s[0] - q[0]).abs() < 1e-9),
            "missing q6 = {want}° in {sols:?}"
        );
    }
}

#[test]
fn abb_configuration_data() {
    let arm = arm();
    let c = |q: [f64; 6]| configuration(&arm.chain, &q.map(f64::to_radians));
    let z = c([0.0; 6]);
    assert_eq!((z.cf1, z.cf4, z.cf6, z.cfx), (0, 0, 0, 0));
    let a = c([100.0, 0.0, 0.0, -10.0, 30.0, 185.0]);
    assert_eq!((a.cf1, a.cf4, a.cf6, a.cfx), (1, -1, 2, 0));
    assert_eq!(
        c([0.0, 0.0, 0.0, 0.0, -30.0, 0.0]).cfx,
        1,
        "axis 5 negative"
    );
    // Reaching back over the top: wrist centre behind axis 1.
    assert!(c([0.0, -80.0, -150.0, 0.0, 30.0, 0.0]).cfx >= 4);
    // Forearm folded back past the lower arm: wrist centre behind the lower arm.
    assert_eq!(c([0.0, 30.0, -200.0, 0.0, 30.0, 0.0]).cfx & 2, 2);
}

#[test]
fn singularities_are_detected() {
    let arm = arm();
    let tol = SingularityTolerance::default();
    let has = |q: [f64; 6], f: fn(&Singularity) -> bool| {
        singularities(&arm.chain, &q, &tol).iter().any(f)
    };
    assert!(has([0.1, 0.2, -0.3, 0.5, 0.0, 0.3], |s| matches!(
        s,
        Singularity::Wrist(_)
    )));
    assert!(!has([0.1, 0.2, -0.3, 0.5, 0.4, 0.3], |s| matches!(
        s,
        Singularity::Wrist(_)
    )));
    // Joint 3 at −90°: the forearm continues the lower arm (stretched).
    assert!(has(
        [0.0, 0.3, -std::f64::consts::FRAC_PI_2, 0.0, 0.5, 0.0],
        |s| matches!(s, Singularity::Elbow(_))
    ));
    // Arm straight up, leaning back so the wrist centre meets axis 1.
    let q2 = (-0.070f64 / 0.740).asin();
    assert!(has(
        [0.0, q2, -std::f64::consts::FRAC_PI_2, 0.0, 0.5, 0.0],
        |s| matches!(s, Singularity::Shoulder(_))
    ));
    assert!(singularities(&arm.chain, &[0.3, 0.2, -0.4, 0.3, 0.6, 0.1], &tol).is_empty());
}

#[test]
fn linear_moves_follow_the_line_and_refuse_what_the_arm_cannot_do() {
    let arm = arm();
    let start = [0.1, 0.3, -0.2, 0.2, 0.9, 0.1];
    let from = arm.forward(&start, "tool_tip").unwrap();
    let goal = Isometry3::from_parts(
        Translation3::from(from.translation.vector + Vector3::new(-0.08, 0.10, -0.05)),
        UnitQuaternion::from_euler_angles(0.0, 0.1, 0.05) * from.rotation,
    );
    let path = linear_path(
        &arm,
        &start,
        &goal,
        "tool_tip",
        &LinearPathOptions::default(),
    )
    .unwrap();
    assert!(
        path.len() >= 69,
        "{} samples for 137 mm at 2 mm",
        path.len()
    );
    let dir = (goal.translation.vector - from.translation.vector).normalize();
    for q in &path {
        let p = arm.forward(q, "tool_tip").unwrap().translation.vector - from.translation.vector;
        assert!((p - p.dot(&dir) * dir).norm() < 1e-9, "off the line");
    }
    let end = arm.forward(path.last().unwrap(), "tool_tip").unwrap();
    assert!((end.translation.vector - goal.translation.vector).norm() < 1e-9);

    // Out of reach half way: an error naming the step.
    let far = Isometry3::from_parts(Translation3::new(1.4, 0.0, 0.4), from.rotation);
    let e = linear_path(
        &arm,
        &start,
        &far,
        "tool_tip",
        &LinearPathOptions::default(),
    )
    .unwrap_err();
    assert!(e.to_string().contains("step"), "{e}");

    // Straight over the top through axis 1 (the shoulder singularity): joint 1 must flip.
    let up = [0.0, -0.05, -1.45, 0.0, 0.5, 0.0];
    let top = arm.forward(&up, "tool0").unwrap();
    let across = Isometry3::from_parts(
        Translation3::new(-top.translation.vector.x, 0.0, top.translation.vector.z),
        top.rotation,
    );
    let e = linear_path(&arm, &up, &across, "tool0", &LinearPathOptions::default()).unwrap_err();
    assert!(matches!(e, Error::Unreachable(_)), "{e}");
}

#[test]
fn move_time_follows_the_slowest_joint() {
    let arm = arm();
    // 90° on joint 1 at 200°/s: 0.45 s; 90° on joint 6 at 450°/s: 0.2 s.
    let t = arm.chain.min_move_time(
        &[0.0; 6],
        &[90f64.to_radians(), 0.0, 0.0, 0.0, 0.0, 90f64.to_radians()],
    );
    assert!((t - 0.45).abs() < 1e-9, "{t}");
}

/// The error loading URDF text `s` gives (it must fail).
fn urdf_error(s: &str) -> String {
    SerialChain::from_urdf_str(s, Path::new("test.urdf"))
        .map(|_| ())
        .unwrap_err()
        .to_string()
}

fn urdf(joints: &str, extra_links: &str) -> String {
    format!(
        r#"<robot name="r"><link name="a"/><link name="b"/><link name="c"/>{extra_links}{joints}</robot>"#
    )
}

const J_AB: &str = r#"<joint name="j1" type="revolute"><parent link="a"/><child link="b"/><axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint>"#;

#[test]
fn malformed_or_non_serial_urdfs_are_clear_errors() {
    let load = urdf_error;
    assert!(load("<robot name=").contains("not a valid URDF"));
    // Two actuated branches from the same link.
    let branch = urdf(
        &format!(
            r#"{J_AB}<joint name="j2" type="revolute"><parent link="a"/><child link="c"/><axis xyz="0 1 0"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint>"#
        ),
        "",
    );
    let m = load(&branch);
    assert!(
        m.contains("not a serial chain") && m.contains("branches"),
        "{m}"
    );
    // A floating joint.
    let floating = urdf(
        r#"<joint name="f" type="floating"><parent link="a"/><child link="b"/></joint><joint name="g" type="fixed"><parent link="b"/><child link="c"/></joint>"#,
        "",
    );
    assert!(
        load(&floating).contains("unsupported type"),
        "{}",
        load(&floating)
    );
    // A joint to a missing link.
    let missing = urdf(
        r#"<joint name="m" type="fixed"><parent link="a"/><child link="zz"/></joint>"#,
        "",
    );
    assert!(load(&missing).contains("missing link `zz`"));
    // Two roots.
    assert!(load(&urdf(J_AB, "")).contains("more than one root"));
    // A fixed branch is fine (end-effector frames).
    let ok = urdf(
        &format!(
            r#"{J_AB}<joint name="f" type="fixed"><parent link="a"/><child link="c"/></joint>"#
        ),
        "",
    );
    let chain = SerialChain::from_urdf_str(&ok, Path::new("test.urdf")).unwrap();
    assert_eq!(chain.dof(), 1);
    // A chain that is not an OPW arm is refused by the analytic IK.
    assert!(OpwArm::new(chain)
        .unwrap_err()
        .to_string()
        .contains("6 revolute joints"));
}

#[test]
fn package_paths_resolve_without_ros() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let urdf_dir = root.join("robots/abb_irb140");
    let p =
        teachless::robot::resolve_package_path("package://abb_irb140/meshes/base.stl", &urdf_dir)
            .unwrap();
    assert_eq!(p, urdf_dir.join("meshes/base.stl"));
    let p = teachless::robot::resolve_package_path("package://robots/abb_irb140/x.stl", &urdf_dir)
        .unwrap();
    assert_eq!(p, root.join("robots/abb_irb140/x.stl"));
    assert_eq!(
        teachless::robot::resolve_package_path("meshes/a.stl", &urdf_dir).unwrap(),
        urdf_dir.join("meshes/a.stl")
    );
    let e = teachless::robot::resolve_package_path("package://nowhere_pkg/a.stl", &urdf_dir)
        .unwrap_err();
    assert!(e.contains("nowhere_pkg"));
}

/// URDFs that loaded but said something wrong (reproductions from the hostile-input review):
/// a NaN joint origin (FK printed NaN, the twin "did not settle: NaN µrad"), a duplicate link,
/// a loop of links off the root (reported as "0 joints"), a joint without `<limit>` (reported
/// as "limits [0°, 0°]"), and a prismatic joint in a six-axis arm (reported as "needs 6
/// revolute joints, has 6").
#[test]
fn urdfs_that_say_something_wrong_are_errors_naming_it() {
    let load = urdf_error;
    let fixed_bc = r#"<joint name="f" type="fixed"><parent link="b"/><child link="c"/></joint>"#;
    let nan = urdf(
        &format!(
            r#"<joint name="j1" type="revolute"><origin xyz="0 NaN 0"/><parent link="a"/><child link="b"/><axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint>{fixed_bc}"#
        ),
        "",
    );
    let m = load(&nan);
    assert!(m.contains("joint `j1` has a non-finite origin"), "{m}");
    let twice = urdf(&format!("{J_AB}{fixed_bc}"), r#"<link name="b"/>"#);
    let m = load(&twice);
    assert!(m.contains("link `b` is defined twice"), "{m}");
    let looped = urdf(
        &format!(
            r#"{J_AB}{fixed_bc}<joint name="l1" type="fixed"><parent link="d"/><child link="e"/></joint><joint name="l2" type="fixed"><parent link="e"/><child link="d"/></joint>"#
        ),
        r#"<link name="d"/><link name="e"/>"#,
    );
    let m = load(&looped);
    assert!(
        m.contains("links d, e are not connected to the root link `a`")
            || m.contains("links e, d are not connected to the root link `a`"),
        "{m}"
    );
    let no_limit = urdf(
        &format!(
            r#"<joint name="j1" type="revolute"><parent link="a"/><child link="b"/><axis xyz="0 0 1"/></joint>{fixed_bc}"#
        ),
        "",
    );
    let m = load(&no_limit);
    assert!(m.contains("joint `j1` cannot move"), "{m}");
    // The shipped arm with its third joint made prismatic: the OPW check names it.
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let text = std::fs::read_to_string(root.join(IRB140_URDF)).unwrap();
    let j3 = text.find("name=\"joint_3\"").expect("joint_3 in the URDF");
    let at = j3 + text[j3..].find("type=\"revolute\"").unwrap();
    let prismatic = format!("{}type=\"prismatic\"{}", &text[..at], &text[at + 15..]);
    let chain = SerialChain::from_urdf_str(&prismatic, &root.join(IRB140_URDF)).unwrap();
    let m = OpwArm::new(chain).unwrap_err().to_string();
    assert!(m.contains("joint `joint_3` is prismatic"), "{m}");
    // The shipped arm with a NaN mass, inertia or shape size: the twin's dynamics turned the
    // mass into "joint 6 did not settle: NaN µrad"; now the URDF names the link.
    for (from, to, says) in [
        (
            "<mass value=\"28.0\"/>",
            "<mass value=\"NaN\"/>",
            "mass NaN kg",
        ),
        ("ixx=\"0.4\"", "ixx=\"nan\"", "inertia (ixx NaN"),
        (
            "<box size=\"0.40 0.36 0.09\"/>",
            "<box size=\"0.40 NaN 0.09\"/>",
            "size or scale",
        ),
    ] {
        assert!(text.contains(from), "{from}");
        let bad = text.replacen(from, to, 1);
        let m = SerialChain::from_urdf_str(&bad, &root.join(IRB140_URDF))
            .unwrap_err()
            .to_string();
        assert!(m.contains("link `") && m.contains(says), "{to}: {m}");
    }
}
