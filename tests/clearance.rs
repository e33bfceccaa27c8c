//! The engine's collision model and swept-path checks (src/engine/clearance.rs,
//! src/engine/checked_moves.rs), against physical truth in the twin: the twin's arm (rapier
//! multibody on the TRUE kinematics, its own contact watch) touches what the engine's check
//! refuses, and the obstacle cell is taught without a touch.

use std::path::Path;

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use rapier3d::parry::math::Isometry;
use rapier3d::parry::shape::Cuboid;
use teachless::engine::{CellClearance, Engine, MOVE_CLEARANCE_M, SWEEP_TOLERANCE_M};
use teachless::robot::shape_distance;
use teachless::sim::{Scene, SensorMode, TwinWorld};
use teachless::study::{rehearse, RehearsalOptions};
use teachless::Error;

fn obstacle_twin(seed: u64) -> TwinWorld {
    let scene = Scene::load(Path::new("scenes/obstacle_cell.toml")).unwrap();
    TwinWorld::new(scene, seed, SensorMode::Analytic).unwrap()
}

/// The tool pointing straight down with its tip at `(x, y, z)` (BF, m).
fn tip_down(x: f64, y: f64, z: f64) -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::new(x, y, z),
        UnitQuaternion::from_axis_angle(&Vector3::y_axis(), std::f64::consts::PI),
    )
}

#[test]
fn two_boxes_with_parallel_faces_are_as_far_apart_as_their_faces() {
    // Reference: two axis-aligned boxes whose faces are parallel, 0.4 mm apart along x and
    // overlapping in y and z: their distance is the gap between the faces, by inspection.
    // parry 0.25's own cuboid–cuboid distance gave 30 mm for the led box 0.4 mm from the
    // keep-out zone (dimforge/parry#431); `shape_distance` uses the general convex query.
    let a = Cuboid::new(Vector3::new(0.025, 0.02, 0.02));
    let b = Cuboid::new(Vector3::new(0.06, 0.06, 0.07));
    for (dy, dz) in [(0.0, 0.0), (0.03, -0.05), (-0.07, 0.08)] {
        let pa = Isometry::translation(0.0, 0.0, 0.0);
        let pb = Isometry::translation(0.025 + 0.0004 + 0.06, dy, dz);
        let d = shape_distance(&pa, &a, &pb, &b);
        assert!((d - 0.0004).abs() < 2e-6, "{dy} {dz}: {d}");
        let d = shape_distance(&pb, &b, &pa, &a);
        assert!((d - 0.0004).abs() < 2e-6, "{dy} {dz} (swapped): {d}");
    }
}

#[test]
fn a_joint_move_past_the_post_is_refused_though_both_ends_are_clear() {
    let mut twin = obstacle_twin(2012);
    let arm = twin.arm().clone();
    let model = CellClearance::new(twin.setup(), &arm).unwrap();
    // The post stands at (0.70, 0.175) m, 0.05 m square, from the table to 0.7 m. The tool
    // on either side of it at the same height and radius: a turn of joint 1 between them
    // sweeps the tool through it.
    let r = (0.70f64.powi(2) + 0.175f64.powi(2)).sqrt();
    let at = |deg: f64| {
        let a = deg.to_radians();
        arm.inverse_nearest(
            &tip_down(r * a.cos(), r * a.sin(), 0.45),
            "tool_tip",
            &twin.setup().clear_joints,
        )
        .unwrap()
    };
    let (q_a, q_b) = (at(-2.0), at(30.0));
    for q in [&q_a, &q_b] {
        let c = model.at(&arm, q);
        assert!(c.slack_m() > 0.0, "an end is not clear: {c:?}");
    }
    let err = model
        .along(&arm, &[q_a, q_b], "the test's turn")
        .unwrap_err();
    match &err {
        Error::MoveNotClear {
            what,
            obstacle,
            link,
            ..
        } => {
            assert_eq!(what, "the test's turn");
            assert_eq!(obstacle, "camera post");
            assert!(!link.is_empty());
        }
        other => panic!("{other}"),
    }
    // Physical truth: the twin's arm, sent the same move unchecked, runs into the post.
    twin.move_joints(&q_a, 0.5).unwrap();
    assert_eq!(twin.collisions(), 0);
    let touched = twin.move_joints(&q_b, 0.5).unwrap_err();
    assert!(
        matches!(&touched, Error::Collision { obstacle, .. } if obstacle == "camera post"),
        "{touched}"
    );
    assert_eq!(twin.collisions(), 1);
    // The same turn 0.15 m nearer the arm's axis passes inside the post, and is clear.
    let inside = |deg: f64| {
        let a = deg.to_radians();
        let r_in = r - 0.15;
        arm.inverse_nearest(
            &tip_down(r_in * a.cos(), r_in * a.sin(), 0.45),
            "tool_tip",
            &q_a,
        )
        .unwrap()
    };
    let clear = model
        .along(&arm, &[inside(-2.0), inside(30.0)], "inside the post")
        .unwrap();
    assert!(clear.slack_m() >= 0.0, "{clear:?}");
}

#[test]
fn the_engine_refuses_a_move_into_the_keep_out_zone_before_sending_it() {
    // A program whose path runs through the keep-out zone (invisible: only the design knows
    // it): repeat must refuse it with an error naming the link and the zone, and the arm must
    // not move.
    let mut twin = obstacle_twin(2012);
    let scene = twin.scene().clone();
    let targets = scene.teach_targets().unwrap();
    let mut engine = Engine::new(&mut twin, scene.teach.clone()).unwrap();
    engine.preplan(&mut twin).unwrap();
    engine.detect(&mut twin).unwrap();
    let mut program = engine.teach(&mut twin, &targets[..2]).unwrap();
    // The keep-out zone's centre is (0.69, -0.14, 0.40) m.
    program.targets[1].bf_from_tool = tip_down(0.69, -0.14, 0.40);
    let err = engine.run_program(&mut twin, &program).unwrap_err();
    let text = err.to_string();
    assert!(
        text.contains("move not clear") && text.contains("keep-out zone"),
        "{text}"
    );
    assert!(matches!(err, Error::MoveNotClear { .. }), "{err:?}");
    // Nothing moved after the move above the path's first pose (the check of the path's
    // moves comes before the path is sent): the arm is where that move left it, and the
    // twin saw no touch.
    assert_eq!(twin.collisions(), 0);
    let above = program.targets[0].bf_from_tool * Translation3::new(0.0, 0.0, -0.04);
    let tip = twin.arm().forward(&twin.joints(), "tool_tip").unwrap();
    let off = (tip.translation.vector - above.translation.vector).norm();
    assert!(
        off < 1e-4,
        "the arm is {off} m from the path's first pose's standoff"
    );
}

#[test]
fn the_obstacle_cell_is_taught_whole_without_a_touch() {
    // Measured (analytic sensor): seed 2012 15/15 targets, 10 preplan poses left out, 2
    // moves routed around, p95 0.48 mm; seed 3 15/15, p95 1.63 mm; no collision on seeds
    // 2012 and 1–8, nor on the default cell.
    for seed in [2012, 3] {
        let mut o = RehearsalOptions::new(Path::new("scenes/obstacle_cell.toml"));
        o.seed = Some(seed);
        o.sensor = SensorMode::Analytic;
        o.out = None;
        let r = rehearse(&o, Box::new(|_: &str| {})).unwrap();
        let s = &r.summary;
        assert_eq!(
            s.targets_taught, s.targets_total,
            "seed {seed}: {:?}",
            r.skipped
        );
        assert_eq!(r.collisions, 0, "seed {seed}");
        assert!(
            r.preplan.poses_not_clear >= 5,
            "seed {seed}: {:?}",
            r.preplan
        );
        assert!(r.motion.moves_checked > 300, "seed {seed}: {:?}", r.motion);
        // What the check guarantees of every configuration it looked at.
        let slack = r.motion.least_slack_mm.unwrap();
        assert!(
            slack >= -SWEEP_TOLERANCE_M / 2.0 * 1e3,
            "seed {seed}: {:?}",
            r.motion
        );
        if seed == 2012 {
            assert!(r.motion.moves_rerouted >= 1, "{:?}", r.motion);
            assert!(s.p95_error_mm < 0.72, "{}", s.p95_error_mm);
        }
    }
}

#[test]
fn every_obstacle_of_the_design_is_in_the_engines_model() {
    let twin = obstacle_twin(1);
    let model = CellClearance::new(twin.setup(), twin.arm()).unwrap();
    let names = model.obstacle_names();
    for want in [
        "table",
        "fixture plate",
        "part",
        "camera post",
        "keep-out zone",
    ] {
        assert!(names.contains(&want), "{names:?}");
    }
    // At the clear pose the arm keeps its clearance from all of them.
    let c = model.at(twin.arm(), &twin.setup().clear_joints);
    assert!(c.distance_m > MOVE_CLEARANCE_M, "{c:?}");
}

/// The least slack (m) over `path` looked at densely: every segment cut so that no joint
/// turns more than 100 µrad between two looks (a point of the arm moves about 0.1 mm, half
/// the tolerance; the check looks every 1.5–20 mm here), each look the exact least slack of [`CellClearance::at`].
fn dense_least_slack(
    model: &CellClearance,
    arm: &teachless::robot::OpwArm,
    path: &[[f64; 6]],
) -> f64 {
    let mut least = f64::INFINITY;
    for w in path.windows(2) {
        let turn = (0..6)
            .map(|j| (w[1][j] - w[0][j]).abs())
            .fold(0.0, f64::max);
        let n = ((turn / 1e-4).ceil() as usize).max(1);
        for k in 0..=n {
            let t = k as f64 / n as f64;
            let q: [f64; 6] = std::array::from_fn(|j| w[0][j] + t * (w[1][j] - w[0][j]));
            least = least.min(model.at(arm, &q).slack_m());
        }
    }
    least
}

#[test]
fn the_swept_check_agrees_with_a_dense_look_along_moves_over_the_part() {
    // Reference: the exact least slack at configurations 20 µrad apart (about 20 µm of
    // motion), parry's distances with no bound in between. The check looks far less often
    // (it steps by the slack it measured and remembers each pair's distance); its promise
    // is that a move it passes comes no closer than SWEEP_TOLERANCE_M past the required
    // clearance anywhere, and that a move it refuses is too close at the configuration
    // the error names.
    let scene = Scene::load(Path::new("scenes/glue_cell.toml")).unwrap();
    let targets = scene.teach_targets().unwrap();
    let twin = TwinWorld::new(scene, 7, SensorMode::Analytic).unwrap();
    let setup = twin.setup().clone();
    let arm = twin.arm().clone();
    let mut model = CellClearance::new(&setup, &arm).unwrap();
    model.place_fixture(&setup.nominal_bf_from_pf, false);
    let hover = |k: usize, above_m: f64| {
        setup.nominal_bf_from_pf
            * targets[k].pf_from_tool(&Vector3::x())
            * Translation3::new(0.0, 0.0, -above_m)
    };
    let (mut passed_near, mut refused) = (0, 0);
    let mut least_passed = f64::INFINITY;
    let n = targets.len();
    for k in (0..n).step_by(2) {
        for (above_m, to) in [
            (0.0, (k + 1) % n),
            (0.001, (k + 4) % n),
            (0.02, (k + 7) % n),
        ] {
            let Ok(q0) =
                arm.inverse_nearest(&hover(k, above_m), &setup.tip_frame, &setup.clear_joints)
            else {
                continue;
            };
            let Ok(rest) = teachless::robot::linear_path(
                &arm,
                &q0,
                &hover(to, above_m),
                &setup.tip_frame,
                &teachless::robot::LinearPathOptions::default(),
            ) else {
                continue;
            };
            // A joint move from the clear pose to the hover, then the linear move.
            let path: Vec<[f64; 6]> = if k == 6 && above_m > 0.01 {
                vec![setup.clear_joints, q0]
            } else {
                std::iter::once(q0).chain(rest).collect()
            };
            if model.at(&arm, &q0).slack_m() < 0.0 {
                continue;
            }
            let dense = dense_least_slack(&model, &arm, &path);
            match model.along(&arm, &path, "the test's move") {
                Ok(least) => {
                    assert!(
                        dense >= -SWEEP_TOLERANCE_M,
                        "targets {k}→{to}, {above_m} m above: passed, but the dense look \
                         finds {dense} m of slack (check: {least:?})"
                    );
                    // What the check reports is a configuration it looked at: no closer
                    // than the dense look's least, to within its 0.1 mm resolution.
                    assert!(least.slack_m() >= dense - 1e-4, "{least:?} below {dense}");
                    if dense < 0.005 {
                        passed_near += 1;
                    }
                    least_passed = least_passed.min(dense);
                }
                Err(Error::MoveNotClear { joints_deg, .. }) => {
                    let q = joints_deg.map(f64::to_radians);
                    assert!(
                        model.at(&arm, &q).slack_m() < 0.0,
                        "targets {k}→{to}: refused where it is clear"
                    );
                    refused += 1;
                }
                Err(e) => panic!("{e}"),
            }
        }
    }
    // Measured: 16 of 24 moves passed within 5 mm of the required clearance (the closest
    // 1.7 mm), none refused.
    assert!(
        passed_near >= 12,
        "{passed_near} moves passed near the part"
    );
    assert!(
        least_passed < 0.0025,
        "the closest passed move kept {least_passed} m"
    );
    assert_eq!(refused, 0, "hovers over the part are clear");

    // A dip between two clear hovers, 1 cm above, to 4 mm below the taught standoff: its
    // ends are clear and its middle too close, which only a look in the middle sees (the
    // pair's remembered distance, from 1 cm away, must not excuse it).
    let linear = |from: &[f64; 6], to: &Isometry3<f64>| {
        teachless::robot::linear_path(
            &arm,
            from,
            to,
            &setup.tip_frame,
            &teachless::robot::LinearPathOptions::default(),
        )
        .unwrap()
    };
    for (k, to) in [(1, 2), (7, 8), (10, 11)] {
        let q0 = arm
            .inverse_nearest(&hover(k, 0.01), &setup.tip_frame, &setup.clear_joints)
            .unwrap();
        let down = linear(&q0, &hover(k, -0.004));
        let up = linear(down.last().unwrap(), &hover(to, 0.01));
        let path: Vec<[f64; 6]> = std::iter::once(q0).chain(down).chain(up).collect();
        let dense = dense_least_slack(&model, &arm, &path);
        assert!(
            dense < -SWEEP_TOLERANCE_M,
            "target {k}: the dip keeps {dense} m"
        );
        match model.along(&arm, &path, "the dip") {
            Err(Error::MoveNotClear { joints_deg, .. }) => {
                let q = joints_deg.map(f64::to_radians);
                assert!(model.at(&arm, &q).slack_m() < -SWEEP_TOLERANCE_M / 2.0);
            }
            other => panic!("target {k}: the dip was not refused: {other:?}"),
        }
    }
}
