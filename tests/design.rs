//! The cell's design file: what a live cell reads, with no TRUE value in it. The twin's
//! scene names a design and adds the truth; the design alone refuses any twin key.

use crate::common;

use std::path::{Path, PathBuf};

use teachless::design::CellDesign;
use teachless::sim::Scene;

/// The default design's cue line, which the cases below replace whole.
const DEFAULT_CUES_LINE: &str =
    "cues_pf_m = [[0.0, 0.0, 0.0], [0.30, 0.0, 0.0], [0.08, 0.0, 0.17]]";

fn scenes() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes")
}

#[test]
fn the_default_scene_is_its_design_plus_the_twin() {
    let design = CellDesign::load(&scenes().join("glue_cell_design.toml")).unwrap();
    let scene = Scene::load(&scenes().join("glue_cell.toml")).unwrap();
    let from_scene = scene.design();
    // The same nominal values and targets, whichever file they were read through.
    assert_eq!(from_scene.cameras, design.cameras);
    assert_eq!(from_scene.fixture, design.fixture);
    assert_eq!(from_scene.table, design.table);
    assert_eq!(
        from_scene.robot.home_joints_deg,
        design.robot.home_joints_deg
    );
    assert_eq!(from_scene.teach, design.teach);
    assert_eq!(
        std::fs::canonicalize(scene.resolve(&scene.robot.urdf)).unwrap(),
        std::fs::canonicalize(design.resolve(&design.robot.urdf)).unwrap()
    );
    assert_eq!(
        from_scene.teach_targets().unwrap(),
        design.teach_targets().unwrap()
    );
    // The engine is told the same of the cell either way, the part's box included.
    assert_eq!(
        from_scene.cell_setup().unwrap(),
        design.cell_setup().unwrap()
    );
    let bounds = design.part_bounds_pf_m().unwrap();
    assert!((0..3).all(|a| bounds[1][a] > bounds[0][a]));
}

#[test]
fn a_design_refuses_every_true_value() {
    // The twin's scene where a design is expected: refused at its first key of the twin.
    let e = CellDesign::load(&scenes().join("glue_cell.toml"))
        .unwrap_err()
        .to_string();
    assert!(e.contains("unknown field"), "{e}");
    // A TRUE camera model slipped into a design is refused, naming it.
    let good = std::fs::read_to_string(scenes().join("glue_cell_design.toml")).unwrap();
    let dir = std::env::temp_dir().join(format!("teachless-design-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    for (from, to, want) in [
        (
            "[cameras.nominal]",
            "true_r = [0.0, -0.15, 0.03]\n[cameras.nominal]",
            "unknown field `true_r`",
        ),
        (
            "[robot]\n",
            "[robot]\nled_true_m = [0.0, 0.0, 0.07]\n",
            "unknown field `led_true_m`",
        ),
        (
            "cue_radius_m = 0.010",
            "cue_radius_m = 0.010\ncue_print_sigma_m = 0.0001",
            "unknown field `cue_print_sigma_m`",
        ),
        (
            "cue_radius_m = 0.010",
            "cue_radius_m = -1.0",
            "fixture.cue_radius_m",
        ),
        (
            "focal_px = [828.0, 828.0]",
            "focal_px = [828.0, nan]",
            "cameras[0].nominal.focal_px",
        ),
        ("name = \"right\"", "name = \"left\"", "names two cameras"),
        // An isosceles cue triangle: detection could not tell its cues apart.
        (
            "[0.08, 0.0, 0.17]]",
            "[0.15, 0.0, 0.17]]",
            "the cues cannot be told apart",
        ),
        // Four cues at a rectangle's corners: a mirror relabelling keeps every distance.
        (
            DEFAULT_CUES_LINE,
            "cues_pf_m = [[0.0, 0.0, 0.0], [0.30, 0.0, 0.0], [0.30, 0.0, 0.17], [0.0, 0.0, 0.17]]",
            "the cues cannot be told apart",
        ),
        // A cue off the cue plane (PF y = 0).
        (
            DEFAULT_CUES_LINE,
            "cues_pf_m = [[0.0, 0.0, 0.0], [0.30, 0.0, 0.0], [0.08, 0.0, 0.17], [0.33, 0.02, 0.21]]",
            "every cue is on the cue plane",
        ),
        // A tool's LEDs that could not be told apart (the design's two, changed): one
        // without a blink code, two periods within two frames, one frame named twice.
        (
            "frame = \"led\"\nblink = { period_frames = 3.0, duty = 0.5 }\n",
            "frame = \"led\"\n",
            "robot.leds[0].blink",
        ),
        (
            "blink = { period_frames = 5.0, duty = 0.5 }",
            "blink = { period_frames = 4.0, duty = 0.5 }",
            "robot.leds[1].blink.period_frames",
        ),
        (
            "frame = \"led_upper\"",
            "frame = \"led\"",
            "names two LEDs",
        ),
        // Too few and too many cues.
        (
            DEFAULT_CUES_LINE,
            "cues_pf_m = [[0.0, 0.0, 0.0], [0.30, 0.0, 0.0]]",
            "lists 2 cues: a fixture has 3 to 6",
        ),
        (
            DEFAULT_CUES_LINE,
            "cues_pf_m = [[0.0, 0.0, 0.0], [0.30, 0.0, 0.0], [0.08, 0.0, 0.17], [0.33, 0.0, 0.21], [-0.03, 0.0, 0.10], [0.20, 0.0, 0.21], [0.1, 0.0, -0.04]]",
            "lists 7 cues",
        ),
    ] {
        assert!(good.contains(from), "{from}");
        let p = dir.join("d.toml");
        std::fs::write(&p, good.replacen(from, to, 1)).unwrap();
        let e = CellDesign::load(&p).unwrap_err().to_string();
        assert!(e.contains(want), "expected `{want}` in: {e}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn the_nominal_twin_of_a_design_is_the_cell_as_designed() {
    let design = CellDesign::load(&scenes().join("glue_cell_design.toml")).unwrap();
    let twin = Scene::nominal_twin(&design).unwrap();
    for c in &twin.cameras {
        assert_eq!(c.truth, c.nominal);
        assert_eq!(c.true_model().unwrap(), c.nominal_model().unwrap());
    }
    // The URDF's nominal LEDs and tip, in tool0 (irb140_axis_leds.urdf: `led` at
    // (-0.019, 0, 0.128), `led_upper` at (-0.030, 0, 0.050), `tool_tip` at (0, 0, 0.150)).
    let close = |a: [f64; 3], b: [f64; 3]| (0..3).all(|k| (a[k] - b[k]).abs() < 1e-12);
    assert!(
        close(twin.robot.led_true_m, [-0.019, 0.0, 0.128]),
        "{:?}",
        twin.robot.led_true_m
    );
    assert!(
        twin.robot.more_leds_true_m.len() == 1
            && close(twin.robot.more_leds_true_m[0], [-0.030, 0.0, 0.050]),
        "{:?}",
        twin.robot.more_leds_true_m
    );
    assert!(
        close(twin.robot.tip_true_m, [0.0, 0.0, 0.150]),
        "{:?}",
        twin.robot.tip_true_m
    );
    assert_eq!(twin.analytic.led_sigma_px, 0.0);
    assert_eq!(twin.fixture.placement_range_m, 0.0);
    assert_eq!(
        twin.design().cell_setup().unwrap(),
        design.cell_setup().unwrap()
    );
}

/// An arc's via point without its end, or an end without its via, is an error naming the
/// target (both silently became straight moves).
#[test]
fn a_half_arc_is_an_error_naming_the_target() {
    let good = std::fs::read_to_string(scenes().join("glue_cell_design.toml")).unwrap();
    let dir = std::env::temp_dir().join(format!("teachless-arcs-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let target = |id: &str, x: f64, motion: &str| {
        format!(
            "\n[[targets]]\nid = \"{id}\"\nposition_pf_m = [{x}, 0.01, 0.05]\nmotion = \"{motion}\"\n"
        )
    };
    for (targets, want) in [
        (
            target("a", 0.10, "line") + &target("b", 0.12, "arc_via"),
            "\"b\" is an arc's via point",
        ),
        (
            target("a", 0.10, "arc_end") + &target("b", 0.12, "line"),
            "\"a\" ends an arc",
        ),
        (
            target("a", 0.10, "arc_via") + &target("b", 0.12, "line"),
            "\"a\" is an arc's via point",
        ),
    ] {
        let p = dir.join("d.toml");
        std::fs::write(&p, format!("{good}{targets}")).unwrap();
        let e = CellDesign::load(&p).unwrap_err().to_string();
        assert!(e.contains(want), "expected `{want}` in: {e}");
    }
    // A whole arc is fine.
    let p = dir.join("d.toml");
    let whole =
        target("a", 0.10, "line") + &target("b", 0.12, "arc_via") + &target("c", 0.14, "arc_end");
    std::fs::write(&p, format!("{good}{whole}")).unwrap();
    assert_eq!(CellDesign::load(&p).unwrap().targets.len(), 3);
    let _ = std::fs::remove_dir_all(&dir);
}

/// Two cameras at one place (a zero baseline) were accepted, and the engine failed later with
/// a message about singular equations: the design names the two cameras.
#[test]
fn cameras_without_a_baseline_are_refused_naming_them() {
    let good = std::fs::read_to_string(scenes().join("glue_cell_design.toml")).unwrap();
    let same = good.replacen(
        "position_m = [1.1552, -0.8501, 0.958]",
        "position_m = [1.0458, -0.9361, 0.944]",
        1,
    );
    assert_ne!(same, good);
    let dir = std::env::temp_dir().join(format!("teachless-baseline-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let p = dir.join("d.toml");
    std::fs::write(&p, same).unwrap();
    let e = CellDesign::load(&p).unwrap_err().to_string();
    assert!(
        e.contains("cameras[1].nominal.position_m") && e.contains("0.0 mm from camera"),
        "{e}"
    );
    // The twin's real cameras likewise (a scene beside its design, in the test's folder).
    let scene = common::default_scene_text_anywhere().replacen(
        "position_m = [1.1622, -0.8581, 0.95]",
        "position_m = [1.0378, -0.9419, 0.95]",
        1,
    );
    let p = dir.join("s.toml");
    std::fs::write(&p, scene).unwrap();
    let e = teachless::sim::Scene::load(&p).unwrap_err().to_string();
    assert!(
        e.contains("cameras[1].true.position_m") && e.contains("0.0 mm from camera"),
        "{e}"
    );
    let _ = std::fs::remove_dir_all(dir);
}

/// The two-LED scene (the default's tool) refuses a true place missing for its second LED, and a twin LED that
/// blinks with another code than the design's first LED, each naming the key.
#[test]
fn a_two_led_scene_names_what_does_not_fit_its_design() {
    // The default cell's two-LED tool, its keys given again over the default scene.
    let base = scenes().join("glue_cell.toml").display().to_string();
    let absolute = format!(
        "extends = {base:?}\n\
         [robot]\n\
         more_leds_true_m = [[-0.0304, -0.0003, 0.0497]]\n\n\
         [[robot.leds]]\n\
         frame = \"led\"\n\
         blink = {{ period_frames = 3.0, duty = 0.5 }}\n\n\
         [[robot.leds]]\n\
         frame = \"led_upper\"\n\
         blink = {{ period_frames = 5.0, duty = 0.5 }}\n"
    );
    let dir = std::env::temp_dir().join(format!("teachless-two-led-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let p = dir.join("s.toml");
    std::fs::write(&p, &absolute).unwrap();
    let scene = teachless::sim::Scene::load(&p).unwrap();
    assert_eq!(scene.led_blinks().len(), 2);
    for (from, to, want) in [
        (
            "more_leds_true_m = [[-0.0304, -0.0003, 0.0497]]\n",
            "more_leds_true_m = []\n",
            "robot.more_leds_true_m",
        ),
        (
            "frame = \"led\"\nblink = { period_frames = 3.0, duty = 0.5 }",
            "frame = \"led\"\nblink = { period_frames = 7.0, duty = 0.5 }",
            "led.period_frames",
        ),
    ] {
        assert!(absolute.contains(from), "{from}");
        std::fs::write(&p, absolute.replacen(from, to, 1)).unwrap();
        let e = teachless::sim::Scene::load(&p).unwrap_err().to_string();
        assert!(e.contains(want), "expected `{want}` in: {e}");
    }
    // An LED frame the URDF does not have: the engine names the key.
    std::fs::write(
        &p,
        absolute.replacen("frame = \"led_upper\"", "frame = \"led_top\"", 1),
    )
    .unwrap();
    let scene = teachless::sim::Scene::load(&p).unwrap();
    let mut twin =
        teachless::sim::TwinWorld::new(scene.clone(), 1, teachless::sim::SensorMode::Analytic)
            .unwrap();
    let e = teachless::engine::Engine::new(&mut twin, scene.teach.clone())
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("robot.leds[1].frame") && e.contains("led_top"),
        "{e}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}
