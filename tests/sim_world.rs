//! The twin as a world: commanded moves, what the controller reports against where the arm
//! really is, the clock, observations in both sensor modes, a buffered path that leaves ink on
//! the part, the operator moving the fixture, and errors.

use std::path::Path;

use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};
use teachless::engine::PathMove;
use teachless::sim::{Scene, SensorMode, TwinWorld};

/// The paper's cell (scenes/paper_cell.toml: the default's, with the paper's one-LED tool): the
/// observations here are of one LED (`observe_leds`).
fn scene() -> Scene {
    Scene::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/paper_cell.toml")).unwrap()
}

#[test]
fn analytic_world_moves_reports_and_observes() {
    let mut w = TwinWorld::new(scene(), 7, SensorMode::Analytic).unwrap();
    // The controller reports its nominal model; the real tip is about a millimetre away.
    let reported = w.reported_pose("tool_tip").unwrap().translation.vector;
    let gap = (reported - w.truth().tip_bf).norm();
    assert!(
        (0.0002..0.004).contains(&gap),
        "reported vs true tip: {gap} m"
    );
    // A joint move takes the slowest joint's time on a min-jerk profile (peak rate 15/8 of
    // the mean) at half its speed limit, then settles (a fine point, well under 0.5 s).
    let q0 = w.joints();
    let mut q1 = q0;
    q1[0] += 20f64.to_radians();
    let t0 = w.clock_s();
    w.move_joints(&q1, 0.5).unwrap();
    let dt = w.clock_s() - t0;
    let profile = 15.0 / 8.0 * 2.0 * 20.0 / 200.0;
    assert!(dt >= profile && dt < profile + 0.5, "{dt} s");
    let settled = w.last_move().unwrap();
    assert!(settled.settle_s > 0.0 && (settled.duration_s - dt).abs() < 1e-9);
    // Observations land on the true projections (analytic noise is ~0.05–0.1 px).
    let models = w.true_camera_models();
    for (cam, model) in models.iter().enumerate() {
        let want = model.project(&w.truth().led_bf).unwrap();
        let led = led_among_candidates(&mut w, cam, &want);
        assert!(
            (led - want).norm() < 0.5,
            "camera {cam}: {led:?} vs {want:?}"
        );
        assert_eq!(w.observe_cues(cam, 3).unwrap().len(), 3);
    }
    // Same seed, same world.
    let a = TwinWorld::new(scene(), 7, SensorMode::Analytic).unwrap();
    let b = TwinWorld::new(scene(), 7, SensorMode::Analytic).unwrap();
    assert_eq!(a.truth(), b.truth());
    // Errors: beyond the limits, a camera that does not exist, frames from an analytic twin.
    let mut bad = q0;
    bad[1] = 3.0;
    assert!(w.move_joints(&bad, 1.0).is_err());
    assert!(w.move_joints(&q0, 0.0).is_err());
    assert!(w.observe_leds(5).is_err());
    assert!(w
        .capture_burst(0)
        .unwrap_err()
        .to_string()
        .contains("analytic"));
}

#[test]
fn a_buffered_path_over_the_flat_region_leaves_ink_on_it() {
    let mut w = TwinWorld::new(scene(), 8, SensorMode::Analytic).unwrap();
    let bf_from_pf = w.truth().bf_from_pf;
    // The tip pointing down (into PF's -y), along the bead line on the flat, on the surface.
    let down = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI);
    let poses: Vec<Isometry3<f64>> = [0.135, 0.160, 0.185]
        .iter()
        .map(|&x| {
            let p = bf_from_pf * Point3::new(x, 0.002, 0.09);
            Isometry3::from_parts(Translation3::from(p.coords), down)
        })
        .collect();
    // Approach from above the first point.
    let above = Isometry3::from_parts(
        Translation3::from(poses[0].translation.vector + Vector3::new(0.0, 0.0, 0.03)),
        down,
    );
    w.move_linear(&above, "tool_tip", 0.1).unwrap();
    let moves: Vec<PathMove> = poses.iter().map(|&to| PathMove::Linear { to }).collect();
    let ink = w.run_path(&moves, "tool_tip", 0.05, 0.003).unwrap();
    assert!(ink.len() > 20, "{} ink dots", ink.len());
    assert!(
        ink.iter().all(|d| (d.point_pf.y - 0.002).abs() < 1e-5
            && d.point_pf.x > 0.12
            && d.point_pf.x < 0.20),
        "ink off the flat region"
    );
    // The operator moves the fixture by 15 mm and 3°: it settles there, on the table.
    let before = w.truth().bf_from_pf;
    w.move_fixture(0.015, -0.005, 3.0).unwrap();
    let after = w.truth().bf_from_pf;
    let shift = (after.translation.vector - before.translation.vector).xy();
    assert!(
        (shift - nalgebra::Vector2::new(0.015, -0.005)).norm() < 0.003,
        "{shift:?}"
    );
    assert!((after.translation.vector.z - before.translation.vector.z).abs() < 0.001);
}

#[test]
fn rendered_world_observes_like_the_truth() {
    let mut w = match TwinWorld::new(scene(), 9, SensorMode::Rendered) {
        Ok(w) => w,
        Err(e @ teachless::Error::NoGraphicsAdapter(_)) => {
            assert!(std::env::var_os("CI").is_none(), "{e}");
            eprintln!("note: {e}; skipping");
            return;
        }
        Err(e) => panic!("{e}"),
    };
    let models = w.true_camera_models();
    for (cam, model) in models.iter().enumerate() {
        let want = model.project(&w.truth().led_bf).unwrap();
        let led = led_among_candidates(&mut w, cam, &want);
        assert!(
            (led - want).norm() < 0.3,
            "camera {cam}: {:.3} px",
            (led - want).norm()
        );
        assert_eq!(w.observe_cues(cam, 3).unwrap().len(), 3);
    }
    assert!(w.clock_s() > 0.0);
}

/// A circular move (MoveC) draws the arc through its three points: the true tip's trace keeps
/// to the circle within 0.05 mm (the servo's lag at 50 mm/s and the true arm's smooth
/// kinematic error), and ends at the goal.
#[test]
fn a_circular_move_draws_its_arc() {
    let mut w = TwinWorld::new(scene(), 9, SensorMode::Analytic).unwrap();
    let bf_from_pf = w.truth().bf_from_pf;
    let down = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI);
    // A quarter circle of 40 mm radius, 30 mm above the plate.
    let c = bf_from_pf * Point3::new(0.16, 0.03, 0.09);
    let at = |a: f64| {
        let p = c.coords + Vector3::new(0.04 * a.cos(), 0.04 * a.sin(), 0.0);
        Isometry3::from_parts(Translation3::from(p), down)
    };
    w.move_linear(&at(0.0), "tool_tip", 0.1).unwrap();
    let via = at(std::f64::consts::FRAC_PI_4);
    let goal = at(std::f64::consts::FRAC_PI_2);
    let tips = w.move_circular(&via, &goal, "tool_tip", 0.05).unwrap();
    // The true tip's circle: where the true arm puts the commanded circle (the true arm's
    // error shifts it by about a millimetre, nearly rigidly); fit it from the trace's ends
    // and middle and measure every sample against it.
    let (a, m, b) = (tips[0], tips[tips.len() / 2], *tips.last().unwrap());
    let (centre, radius, axis) = teachless::cad::fit_circle(&a, &m, &b).unwrap();
    let worst = tips
        .iter()
        .map(|p| {
            let r = p - centre;
            let inplane = r - axis.into_inner() * r.dot(&axis);
            ((inplane.norm() - radius).powi(2) + r.dot(&axis).powi(2)).sqrt()
        })
        .fold(0.0, f64::max);
    assert!((radius - 0.04).abs() < 5e-4, "radius {radius}");
    assert!(worst < 5e-5, "off the arc by {} µm", worst * 1e6);
    // The controller reports where it is to its resolution (targets to 1 µm, joints to 1e-5°).
    let reported = w.reported_pose("tool_tip").unwrap();
    assert!((reported.translation.vector - goal.translation.vector).norm() < 2e-6);
    // Three points on a line make no circle: a named error before anything moves.
    let here = w.joints();
    let line_via = Isometry3::from_parts(
        Translation3::from(
            (at(std::f64::consts::FRAC_PI_2).translation.vector + at(0.0).translation.vector) / 2.0,
        ),
        down,
    );
    let err = w
        .move_circular(&line_via, &at(0.0), "tool_tip", 0.05)
        .unwrap_err()
        .to_string();
    assert!(err.contains("one line"), "{err}");
    assert_eq!(w.joints(), here);
}

/// The candidate of camera `cam` nearest the LED's true projection `want`; every other one
/// must be a mirror image of the LED where the truth puts it.
fn led_among_candidates(
    w: &mut TwinWorld,
    cam: usize,
    want: &nalgebra::Vector2<f64>,
) -> nalgebra::Vector2<f64> {
    let cands = w.observe_leds(cam).unwrap();
    let led = *cands
        .iter()
        .min_by(|a, b| (*a - want).norm().total_cmp(&(*b - want).norm()))
        .expect("LED in view");
    let mirrors = w.led_mirror_images(cam).unwrap();
    for c in cands.iter().filter(|c| **c != led) {
        assert!(
            mirrors.iter().any(|m| (c - m.uv_px).norm() < 0.5),
            "camera {cam}: {c:?} is neither the LED nor a mirror image {mirrors:?}"
        );
    }
    led
}

/// The default scene's rendered twin at `seed`; None (skipped, with a note) without a
/// graphics adapter, never on CI.
fn rendered_world(seed: u64) -> Option<TwinWorld> {
    match TwinWorld::new(scene(), seed, SensorMode::Rendered) {
        Ok(w) => Some(w),
        Err(e @ teachless::Error::NoGraphicsAdapter(_)) => {
            assert!(std::env::var_os("CI").is_none(), "CI must render: {e}");
            eprintln!("note: {e}; skipping");
            None
        }
        Err(e) => panic!("{e}"),
    }
}

#[test]
fn a_burst_made_alongside_the_other_cameras_is_the_one_made_alone() {
    // The first capture of an exposure makes the other camera's burst too (on the other
    // core) and keeps it for that camera's capture. Reference: the same twin asked in the
    // other order, where that camera's burst is made by its own capture.
    let world = || rendered_world(9);
    let (Some(mut a), Some(mut b)) = (world(), world()) else {
        return;
    };
    let a0 = a.capture_burst(0).unwrap();
    let a1 = a.capture_burst(1).unwrap();
    let b1 = b.capture_burst(1).unwrap();
    let b0 = b.capture_burst(0).unwrap();
    assert!(
        a0 == b0,
        "camera 0's burst depends on the order of the captures"
    );
    assert!(
        a1 == b1,
        "camera 1's burst depends on the order of the captures"
    );
    assert!(a0 != a1, "the two cameras see different frames");
    // A second capture of a camera is a new exposure: new frames, for both.
    let a0_next = a.capture_burst(0).unwrap();
    let a1_next = a.capture_burst(1).unwrap();
    assert!(a0_next != a0 && a1_next != a1);
    let s = scene();
    let burst_s = s.led.burst_frames as f64 / s.cameras[0].fps;
    assert!((a.clock_s() - b.clock_s() - burst_s).abs() < 1e-12);
}

#[test]
fn a_window_made_alongside_the_other_cameras_is_the_one_made_alone() {
    // The first windowed capture of an exposure makes the other camera's lens images around
    // where it sees the LED, wider than the window (src/sim/twin/sensing.rs). Its own window
    // there is read from them; one they do not hold is made at its capture. Either way the
    // burst is the one the camera makes when it is asked first.
    use teachless::engine::PixelWindow;
    let world = || rendered_world(9);
    let Some(probe) = world() else {
        return;
    };
    let models = probe.true_camera_models();
    let led = |cam: usize| models[cam].project(&probe.truth().led_bf).unwrap();
    let window = |uv: nalgebra::Vector2<f64>| PixelWindow::around(&uv, 60.0, 640, 480).unwrap();
    let near = [window(led(0)), window(led(1))];
    // 25 px off the LED (a nominal model's prediction): still held; across the image: not.
    let off = window(led(1) + nalgebra::Vector2::new(25.0, -20.0));
    let far = window(nalgebra::Vector2::new(80.0, 400.0));
    for second in [near[1], off, far] {
        let (Some(mut a), Some(mut b)) = (world(), world()) else {
            return;
        };
        let a0 = a.capture_burst_in(0, &near[0]).unwrap();
        let a1 = a.capture_burst_in(1, &second).unwrap();
        let b1 = b.capture_burst_in(1, &second).unwrap();
        let b0 = b.capture_burst_in(0, &near[0]).unwrap();
        assert!(
            a0 == b0,
            "camera 0's window depends on the order ({second:?})"
        );
        assert!(
            a1 == b1,
            "camera 1's window depends on the order ({second:?})"
        );
        assert_eq!(a1[0].dimensions(), (second.width, second.height));
    }
}

#[test]
fn the_led_seen_in_an_odd_window_is_where_an_even_one_sees_it() {
    // A Bayer window's frames start at its even corner (its sites are the sensor's): the LED's
    // position is given in the full image wherever the window's corner is. Reference: the
    // same exposure read in an even window; the two windows' noise draws differ.
    use teachless::engine::PixelWindow;
    let Some(probe) = rendered_world(9) else {
        return;
    };
    assert!(probe.scene().sensor.bayer);
    let models = probe.true_camera_models();
    let led = models[0].project(&probe.truth().led_bf).unwrap();
    let even = PixelWindow::around(&led, 60.0, 640, 480).unwrap();
    let odd = PixelWindow {
        u0: even.u0 + 1,
        v0: even.v0 + 1,
        width: even.width - 2,
        height: even.height - 2,
    };
    let seen = |w: &PixelWindow| {
        let mut world = rendered_world(9).unwrap();
        let found = world.observe_leds_in(0, w).unwrap();
        *found
            .iter()
            .min_by(|a, b| (*a - led).norm().total_cmp(&(*b - led).norm()))
            .expect("the LED")
    };
    let (a, b) = (seen(&even), seen(&odd));
    // Measured (seed 9): 0.088 and 0.082 px from the true image, 0.018 px apart (a window
    // placed by its odd corner was 1.4 px off). Bounds at 2×.
    assert!((a - led).norm() < 0.18, "{a:?} vs the true {led:?}");
    assert!((a - b).norm() < 0.036, "even {a:?}, odd {b:?}");
}
