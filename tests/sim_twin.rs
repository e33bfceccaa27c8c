//! The twin of the default cell (scenes/glue_cell.toml; with the paper's one-LED tool,
//! scenes/paper_cell.toml, where a test looks for one LED): rendered frames agree with the true
//! camera models, bursts are deterministic for a seed, and the sensor noise has the configured
//! statistics.

use std::path::Path;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use teachless::engine::cues_in_burst;
use teachless::sim::{analytic_cues, on_fraction, CellRenderer, Scene};
use teachless::vision::{
    detect_coded_leds, detect_fiducials, detect_leds, BlinkCode, FiducialOptions, LedDetection,
    LedOptions,
};

/// A burst of camera `cam` at `truth` (its start time and draws from `rng`), and the LED
/// detector's findings in it as the twin's cameras deliver it (Bayer or not).
fn burst_and_leds(
    twin: &CellRenderer,
    cam: usize,
    truth: &teachless::sim::CellTruth,
    rng: &mut ChaCha8Rng,
) -> (
    Vec<image::RgbImage>,
    teachless::sim::BurstDraw,
    Vec<teachless::vision::LedDetection>,
) {
    let start_s = rng.random_range(0.0..10.0);
    let draw = twin.draw_burst(rng, start_s, (0.0, 0.0));
    let frames = twin.render_burst(cam, truth, &draw).unwrap();
    let refs: Vec<&image::RgbImage> = frames.iter().collect();
    let options = LedOptions {
        bayer: twin.scene.sensor.bayer,
        ..LedOptions::default()
    };
    let leds = detect_leds(&refs, &options).unwrap();
    (frames, draw, leds)
}

/// Poses (joint angles, deg) where the LED faces both cameras (at others the forearm or the
/// nozzle hides it, as it would in the real cell).
const LED_FACING_POSES_DEG: [[f64; 6]; 4] = [
    [0.0, 20.0, 10.0, 0.0, 60.0, 0.0],
    [-10.0, 20.0, 10.0, -20.0, 60.0, 0.0],
    [10.0, 25.0, 5.0, 10.0, 60.0, 0.0],
    [5.0, 10.0, 25.0, 0.0, 55.0, 30.0],
];

/// The paper's cell: the default's with the paper's one-LED tool.
const PAPER_SCENE: &str = "scenes/paper_cell.toml";

fn twin(seed: u64) -> Option<(CellRenderer, ChaCha8Rng)> {
    twin_with(seed, &[])
}

/// A burst of camera `cam` at `truth`: the cues found in it (the mean over its frames) and
/// where the analytic sensor of `exact` (its cue noise set to 0) puts them, in the order of
/// `truth.cues_bf`.
fn found_and_exact_cues(
    twin: &CellRenderer,
    exact: &Scene,
    cam: usize,
    truth: &teachless::sim::CellTruth,
    rng: &mut ChaCha8Rng,
) -> (
    Vec<nalgebra::Vector2<f64>>,
    Vec<Option<nalgebra::Vector2<f64>>>,
) {
    let (frames, draw, _) = burst_and_leds(twin, cam, truth, rng);
    let found = cues_in_burst(&frames, 3);
    let want = analytic_cues(
        exact,
        cam,
        &twin.cameras[cam].true_model,
        &truth.bf_from_pf,
        &truth.cues_bf,
        None,
        &draw,
        rng,
    );
    (found, want)
}

/// The paper's cell's twin (scenes/paper_cell.toml: the default's cameras, fixture, part and
/// effects, and the paper's one-LED tool, which [`LED_FACING_POSES_DEG`] face to the cameras)
/// with some of its numbers replaced (`Scene::load_with`). The default's two LEDs are
/// `the_two_led_tools_leds_are_told_apart_in_rendered_frames`'s.
fn twin_with(seed: u64, overrides: &[(String, f64)]) -> Option<(CellRenderer, ChaCha8Rng)> {
    twin_of(PAPER_SCENE, seed, overrides)
}

/// The twin of the scene file `scene` (relative to the crate) with some of its numbers
/// replaced; None, with a note, only where there is no graphics adapter (never on CI).
fn twin_of(
    scene: &str,
    seed: u64,
    overrides: &[(String, f64)],
) -> Option<(CellRenderer, ChaCha8Rng)> {
    let scene = Scene::load_with(
        &Path::new(env!("CARGO_MANIFEST_DIR")).join(scene),
        overrides,
    )
    .unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    // Skipped only without a graphics adapter, and never on CI.
    match CellRenderer::new(scene, &mut rng) {
        Ok(t) => Some((t, rng)),
        Err(e @ teachless::Error::NoGraphicsAdapter(_)) => {
            assert!(std::env::var_os("CI").is_none(), "{e}");
            eprintln!("note: {e}; skipping");
            None
        }
        Err(e) => panic!("{e}"),
    }
}

#[test]
fn detections_in_rendered_frames_match_the_true_models() {
    let Some((twin, _)) = twin(1) else {
        return;
    };
    let fixture = twin.nominal_bf_from_pf();
    let mut worst_led = 0.0f64;
    let mut worst_cue = 0.0f64;
    for q_deg in LED_FACING_POSES_DEG {
        let q = q_deg.map(f64::to_radians);
        let truth = twin.truth(&q, &fixture, None::<&mut ChaCha8Rng>).unwrap();
        for (i, cam) in twin.cameras.iter().enumerate() {
            // Noise-free frames isolate the geometry; blink by alternating the two renders.
            let on = twin.render_clean(i, &truth, true).unwrap();
            let off = twin.render_clean(i, &truth, false).unwrap();
            let burst: Vec<&image::RgbImage> = (0..9)
                .map(|k| if k % 3 == 0 { &on } else { &off })
                .collect();
            let leds = detect_leds(&burst, &LedOptions::default()).unwrap();
            let want = cam.true_model.project(&truth.led_bf).unwrap();
            // The LED once, and otherwise only its mirror images (the frames show them).
            let mirrors = twin.led_mirror_images(i, &truth).unwrap();
            let (on_led, others): (Vec<&LedDetection>, Vec<&LedDetection>) =
                leds.iter().partition(|d| (d.uv - want).norm() < 0.5);
            assert_eq!(on_led.len(), 1, "{} at {q_deg:?}: {leds:?}", cam.name);
            assert!(
                others
                    .iter()
                    .all(|d| mirrors.iter().any(|m| (d.uv - m.uv_px).norm() < 0.5)),
                "{} at {q_deg:?}: {leds:?}, mirror images {mirrors:?}",
                cam.name
            );
            worst_led = worst_led.max((on_led[0].uv - want).norm());
            let cues = detect_fiducials(&off, &FiducialOptions::default());
            assert_eq!(cues.len(), 3, "{} at {q_deg:?}: {cues:?}", cam.name);
            for c in &truth.cues_bf {
                let want = cam.true_model.project(c).unwrap();
                let e = cues
                    .iter()
                    .map(|d| (d.uv - want).norm())
                    .fold(f64::INFINITY, f64::min);
                worst_cue = worst_cue.max(e);
            }
        }
    }
    eprintln!("rendered vs true model: LED worst {worst_led:.3} px, cues worst {worst_cue:.3} px");
    // Measured: LED 0.136 px (0.129 px with the centroid of the deviation, before the blink
    // amplitude's), cues 0.131 px at worst: cue 0 in the left camera, −0.125 px in u, under
    // this twin's glue drop, whose detector fits the uncovered arc (without the drop,
    // `cue_cover.probability = 0`, the worst cue is 0.040 px; the others here within 0.04 px).
    // The LED was 0.069 px before the lens (src/sim/optics.rs): its
    // halo lifts the LED's graded rim into the clipped core, whose edge then falls on whole
    // pixels (0.091 px with the halo alone; vignetting alone changes nothing; weighting the
    // centroid away from the clipped core was tried: 0.21 px). With one sample a render pixel
    // (before 4× multisampling became the default) the cues were 0.074 px at worst, with or
    // without the glue drop: four samples halve the uncovered cues' worst error and move the
    // covered one's fit (docs/findings.md, "The renderer's clears, and multisampling
    // as the default").
    assert!(worst_led < 0.2, "LED {worst_led} px");
    assert!(worst_cue < 0.2, "cues {worst_cue} px");
}

#[test]
fn six_cues_are_all_found_in_rendered_frames() {
    // scenes/six_cue_cell.toml: the default cell with six cues on its plate.
    let Some((twin, mut rng)) = twin_of("scenes/six_cue_cell.toml", 6, &[]) else {
        return;
    };
    let q = twin.scene.robot.home_joints_deg.map(f64::to_radians);
    let mut worst = 0.0f64;
    for placement in 0..3 {
        let fixture = if placement == 0 {
            twin.nominal_bf_from_pf()
        } else {
            twin.random_bf_from_pf(&mut rng)
        };
        let truth = twin.truth(&q, &fixture, None::<&mut ChaCha8Rng>).unwrap();
        assert_eq!(truth.cues_bf.len(), 6);
        for (i, cam) in twin.cameras.iter().enumerate() {
            // A noisy burst, as the engine reads it.
            let (frames, _, _) = burst_and_leds(&twin, i, &truth, &mut rng);
            let cues = cues_in_burst(&frames, 6);
            assert_eq!(
                cues.len(),
                6,
                "{} placement {placement}: {cues:?}",
                cam.name
            );
            for c in &truth.cues_bf {
                let want = cam.true_model.project(c).unwrap();
                let e = cues
                    .iter()
                    .map(|d| (d - want).norm())
                    .fold(f64::INFINITY, f64::min);
                worst = worst.max(e);
            }
        }
    }
    eprintln!("six cues, rendered bursts against the true models: worst {worst:.3} px");
    // Measured: 0.233 px at worst over 36 views (noise, vibration, glare, and the ellipse
    // centre's offset from the disc centre's projection, which the engine removes).
    assert!(worst < 0.35, "worst {worst} px");
}

/// The twin's LED, rendered through the harsh scene (flicker, Bayer, bloom, its mirror
/// images), read for its blink code: it blinks with the scene's code (3 frames, half duty),
/// not with another tool LED's (5 frames).
#[test]
fn the_rendered_led_blinks_with_its_code() {
    let Some((twin, mut rng)) = twin(11) else {
        return;
    };
    let led = &twin.scene.led;
    let codes = [
        BlinkCode {
            period_frames: led.period_frames,
            duty: led.duty,
        },
        BlinkCode {
            period_frames: 5.0,
            duty: 0.5,
        },
    ];
    let fixture = twin.nominal_bf_from_pf();
    let (mut right, mut views) = (0, 0);
    for q_deg in LED_FACING_POSES_DEG {
        let q = q_deg.map(f64::to_radians);
        let truth = twin.truth(&q, &fixture, None::<&mut ChaCha8Rng>).unwrap();
        for (i, cam) in twin.cameras.iter().enumerate() {
            let (frames, _, _) = burst_and_leds(&twin, i, &truth, &mut rng);
            let refs: Vec<&image::RgbImage> = frames.iter().collect();
            let options = LedOptions {
                bayer: twin.scene.sensor.bayer,
                ..LedOptions::default()
            };
            let want = cam.true_model.project(&truth.led_bf).unwrap();
            let found = detect_coded_leds(&refs, &options, &codes).unwrap();
            let (_, code) = found
                .iter()
                .find(|(d, _)| (d.uv - want).norm() < 0.5)
                .unwrap_or_else(|| panic!("{} at {q_deg:?}: no LED in {found:?}", cam.name));
            assert_ne!(*code, Some(1), "{} at {q_deg:?}", cam.name);
            right += usize::from(*code == Some(0));
            views += 1;
        }
    }
    eprintln!("rendered LED given its code in {right} of {views} bursts");
    assert_eq!(right, views);
}

/// The two-LED tool (the default's, scenes/glue_cell_design.toml): in rendered noisy bursts through the harsh
/// scene, each LED is found within 0.5 px of its true projection and given its own code (3 and
/// 5 frames), never the other's, and only it and its mirror images carry that code. Measured:
/// 32 of 32 views (4 poses × 2 cameras × 2 LEDs, each burst drawn at its own time).
#[test]
fn the_two_led_tools_leds_are_told_apart_in_rendered_frames() {
    let Some((twin, mut rng)) = twin_of("scenes/glue_cell.toml", 12, &[]) else {
        return;
    };
    let codes: Vec<BlinkCode> = twin.scene.led_blinks();
    assert_eq!(codes.len(), 2);
    let fixture = twin.nominal_bf_from_pf();
    let (mut right, mut views) = (0, 0);
    for q_deg in LED_FACING_POSES_DEG {
        let q = q_deg.map(f64::to_radians);
        let truth = twin.truth(&q, &fixture, None::<&mut ChaCha8Rng>).unwrap();
        assert_eq!(truth.more_leds_bf.len(), 1);
        for (i, cam) in twin.cameras.iter().enumerate() {
            let (frames, _, _) = burst_and_leds(&twin, i, &truth, &mut rng);
            let found =
                teachless::engine::coded_leds_in_burst(&frames, twin.scene.sensor.bayer, &codes)
                    .unwrap();
            for (k, led_bf) in truth.leds_bf().enumerate() {
                let want = cam.true_model.project(led_bf).unwrap();
                let mirrors = twin.mirror_images_of(i, &truth, k).unwrap();
                assert!(
                    found[1 - k].iter().all(|uv| (uv - want).norm() > 2.0),
                    "{} at {q_deg:?}: LED {k} given the other's code: {found:?}",
                    cam.name
                );
                for uv in &found[k] {
                    assert!(
                        (uv - want).norm() < 0.5
                            || mirrors.iter().any(|m| (uv - m.uv_px).norm() < 1.0),
                        "{} at {q_deg:?}: LED {k}'s code on {uv} (the LED at {want}, its \
                         mirror images {mirrors:?})",
                        cam.name
                    );
                }
                right += usize::from(found[k].iter().any(|uv| (uv - want).norm() < 0.5));
                views += 1;
            }
        }
    }
    eprintln!("two-LED tool: each LED found with its own code in {right} of {views} views");
    assert_eq!(right, views);
}

#[test]
fn same_seed_same_frames_and_noise_has_the_configured_statistics() {
    // In steady light: the room's flicker (tested below) would swamp the sensor's noise.
    let steady = [("lighting.flicker_depth".to_string(), 0.0)];
    let burst = |seed: u64| {
        let (twin, mut rng) = twin_with(seed, &steady)?;
        let fixture = twin.random_bf_from_pf(&mut rng);
        let q = twin.scene.robot.home_joints_deg.map(f64::to_radians);
        let truth = twin.truth(&q, &fixture, Some(&mut rng)).unwrap();
        let draw = twin.draw_burst(&mut rng, 0.0, (0.0, 0.0));
        Some((
            twin.render_burst(0, &truth, &draw).unwrap(),
            twin.render_clean(0, &truth, false).unwrap(),
            truth,
            draw,
        ))
    };
    let Some((a, clean, truth_a, draw)) = burst(5) else {
        return;
    };
    // The LED in a real burst (blink, 0.1 px vibration, noise) sits on its true projection.
    let model = Scene::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join(PAPER_SCENE))
        .unwrap()
        .cameras[0]
        .true_model()
        .unwrap();
    let refs: Vec<&image::RgbImage> = a.iter().collect();
    let options = LedOptions {
        bayer: true,
        ..LedOptions::default()
    };
    let leds = detect_leds(&refs, &options).unwrap();
    assert_eq!(leds.len(), 1, "{leds:?}");
    let e = (leds[0].uv - model.project(&truth_a.led_bf).unwrap()).norm();
    eprintln!("LED in a noisy, vibrating burst: {e:.3} px from the true projection");
    // In steady light every frame's gain is estimated as 1 — exactly, on this burst: the
    // median ratio lands on the many pixels whose 8-bit value equals their burst mean — so
    // the burst is summed as it is (the figures are those of before the flicker correction).
    let gains = teachless::vision::BurstStats::from_frames(&refs)
        .unwrap()
        .gains;
    let off = gains.iter().map(|g| (g - 1.0).abs()).fold(0.0, f64::max);
    eprintln!("steady light: frame gains within {off:.3e} of 1");
    assert!(off < teachless::vision::GAIN_TOLERANCE / 5.0, "{gains:?}");
    // Measured 0.073 px.
    assert!(e < 0.11, "{e} px");
    let (b, _, truth_b, _) = burst(5).unwrap();
    assert!(a == b, "same seed, different frames");
    assert_eq!(truth_a, truth_b);
    let (c, _, truth_c, _) = burst(6).unwrap();
    assert!(a != c && truth_a != truth_c);

    // Noise: on a flat, dark region (the plate) away from the LED, the temporal σ over the
    // burst matches √(read² + shot · signal) within 15 %; vibration of 0.1 px adds little there.
    let scene = Scene::load_with(
        &Path::new(env!("CARGO_MANIFEST_DIR")).join(PAPER_SCENE),
        &steady,
    )
    .unwrap();
    let mut sum_var = 0.0;
    let mut sum_pred = 0.0;
    let mut n = 0.0;
    for v in (200..260).step_by(3) {
        for u in (330..400).step_by(3) {
            let ref_ = clean.get_pixel(u, v)[1] as f64;
            let neighbours = (-2i32..=2)
                .all(|d| (clean.get_pixel((u as i32 + d) as u32, v)[1] as f64 - ref_).abs() < 1.5);
            // A Bayer sensor's green is its own sample only at green sites (elsewhere the
            // demosaic's mean of four, with half the noise).
            let own =
                !scene.sensor.bayer || teachless::vision::site_channel(u as usize, v as usize) == 1;
            if !neighbours || ref_ > 100.0 || !own {
                continue;
            }
            let xs: Vec<f64> = a.iter().map(|f| f.get_pixel(u, v)[1] as f64).collect();
            let m = xs.iter().sum::<f64>() / xs.len() as f64;
            sum_var += xs.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (xs.len() - 1) as f64;
            sum_pred +=
                scene.sensor.read_noise_dn.powi(2) + scene.sensor.shot_noise_dn2_per_dn * ref_;
            n += 1.0;
        }
    }
    assert!(n > 50.0, "{n} flat pixels");
    let ratio = (sum_var / sum_pred).sqrt();
    eprintln!("temporal noise / predicted: {ratio:.3} over {n} pixels");
    // Measured 1.005 over 462 pixels with full-colour frames, 1.013 over the 231 green sites
    // of the Bayer sensor (seed 5; a σ from 231 × 9 degrees of freedom scatters by 1.5 %).
    assert!((0.97..1.03).contains(&ratio), "{ratio}");
    // The blink is integrated over the exposure: on-fractions of a 3-frame, 50 % wave.
    let total: f64 = (0..9)
        .map(|k| on_fraction(k as f64, 3.0, 0.5, draw.blink_phase_frames))
        .sum();
    assert!((total - 4.5).abs() < 1e-9);
}

#[test]
fn bad_scene_files_name_the_key() {
    let dir = std::env::temp_dir().join(format!("teachless-scene-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let scenes = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes");
    // The copies name the repository's design by its full path.
    let good = std::fs::read_to_string(scenes.join("glue_cell.toml"))
        .unwrap()
        .replacen(
            "design = \"glue_cell_design.toml\"",
            &format!("design = {:?}", scenes.join("glue_cell_design.toml")),
            1,
        );
    let cases = [
        (
            good.replacen("seed = 2012", "seed = 2012\nsed = 3", 1),
            "unknown field `sed`",
        ),
        (
            good.replacen("read_noise_dn = 2.0", "read_noise_dn = -2.0", 1),
            "sensor.read_noise_dn",
        ),
        (
            good.replacen("cue_print_sigma_m = 0.0001", "cue_print_sigma_m = 0.5", 1),
            "fixture.cue_print_sigma_m",
        ),
        // What the user measured has one place, the design: the twin may not say otherwise.
        (
            good.replacen("[fixture]\n", "[fixture]\ncue_radius_m = 0.02\n", 1),
            "`fixture.cue_radius_m` is given here and in the design",
        ),
        (
            good.replacen("design = ", "design_x = 1\ndesign = ", 1),
            "unknown field `design_x`",
        ),
        (
            {
                let a = good.find("[[cameras]]\nname = \"right\"").unwrap();
                let b = good.find("[table]").unwrap();
                format!("{}{}", &good[..a], &good[b..])
            },
            "`cameras` has 1 entries here and 2 in the design",
        ),
        (good.replacen("duty = 0.5", "duty = 1.5", 1), "led.duty"),
        (
            good.replacen("bayer = true", "bayer = true\nantialias_samples = 2", 1),
            "sensor.antialias_samples",
        ),
        (
            good.replacen("focal_px = [812.0, 809.5]", "focal_px = [812.0, nan]", 1),
            "cameras[0].true.focal_px",
        ),
        (good.replacen("[vibration]", "[vibrations]", 1), "vibration"),
    ];
    for (i, (text, want)) in cases.iter().enumerate() {
        let p = dir.join(format!("s{i}.toml"));
        std::fs::write(&p, text).unwrap();
        let e = Scene::load(&p).unwrap_err().to_string();
        assert!(e.contains(want), "case {i}: expected `{want}` in: {e}");
    }
}

/// The analytic sensor's noise is the rendered detectors' (the studies on the analytic sensor
/// rest on it): over 30 placements of the fixture, both cameras, every LED of the tool and the
/// cues, the rendered detection less the exact analytic value scatters within 20 % of the
/// scene's `analytic` σ. Measured on the default cell (its two LEDs, each found by its blink
/// code) and on the paper's tool (scenes/paper_cell.toml, one LED), which share the σ.
#[test]
fn analytic_sensor_matches_rendered_detections() {
    for scene in ["scenes/glue_cell.toml", "scenes/paper_cell.toml"] {
        analytic_sensor_matches_rendered_detections_in(scene);
    }
}

fn analytic_sensor_matches_rendered_detections_in(scene: &str) {
    let Some((twin, mut rng)) = twin_of(scene, 3, &[]) else {
        return;
    };
    let mut exact = twin.scene.clone();
    exact.analytic.led_sigma_px = 0.0;
    exact.analytic.cue_sigma_px = 0.0;
    let codes = twin.scene.led_blinks();
    let q = twin.scene.robot.home_joints_deg.map(f64::to_radians);
    let (mut led_sq, mut cue_sq, mut n_led, mut n_cue) = (0.0, 0.0, 0.0, 0.0);
    // 30 placements, both cameras: 120 coordinates of each LED and 360 of the cues, enough to
    // tell a σ within 20 % (the RMS of n normal draws scatters by about 1/√(2n): 6 % for
    // 120).
    for _ in 0..30 {
        let fixture = twin.random_bf_from_pf(&mut rng);
        let truth = twin.truth(&q, &fixture, Some(&mut rng)).unwrap();
        for (i, cam) in twin.cameras.iter().enumerate() {
            let (frames, draw, leds) = burst_and_leds(&twin, i, &truth, &mut rng);
            // One LED: the detector's one light; several: each by its code, the candidate
            // nearest the exact place (the others are its mirror images).
            let found: Vec<Vec<nalgebra::Vector2<f64>>> = if codes.len() == 1 {
                assert_eq!(leds.len(), 1, "{scene}");
                vec![vec![leds[0].uv]]
            } else {
                teachless::engine::coded_leds_in_burst(&frames, twin.scene.sensor.bayer, &codes)
                    .unwrap()
            };
            for (k, led_bf) in truth.leds_bf().enumerate() {
                let a = teachless::sim::analytic_blinking_led(
                    &exact,
                    i,
                    &cam.true_model,
                    led_bf,
                    &codes[k],
                    &draw,
                    &mut rng,
                )
                .unwrap();
                let e = found[k]
                    .iter()
                    .map(|d| (d - a).norm())
                    .fold(f64::INFINITY, f64::min);
                assert!(e < 0.5, "{scene}: LED {k} {e} px from the analytic one");
                led_sq += e * e;
                n_led += 1.0;
            }
            // The cues as the engine measures them: the mean over the burst's frames.
            let cues = cues_in_burst(&frames, 3);
            // A partly covered cue is measured on its own (below).
            let covered = truth.cue_cover.map(|c| c.cue);
            for (k, a) in analytic_cues(
                &exact,
                i,
                &cam.true_model,
                &truth.bf_from_pf,
                &truth.cues_bf,
                None,
                &draw,
                &mut rng,
            )
            .into_iter()
            .enumerate()
            {
                if covered == Some(k) {
                    continue;
                }
                let a = a.unwrap();
                let e = cues
                    .iter()
                    .map(|d| (d - a).norm())
                    .fold(f64::INFINITY, f64::min);
                assert!(e < 0.3, "cue {e} px from the analytic one");
                cue_sq += e * e;
                n_cue += 1.0;
            }
        }
    }
    // Per-coordinate RMS of rendered minus exact analytic: the detectors' own noise.
    let (led_rms, cue_rms) = ((led_sq / n_led / 2.0).sqrt(), (cue_sq / n_cue / 2.0).sqrt());
    eprintln!("{scene}: rendered - analytic: LED {led_rms:.4} px ({} LEDs), cues {cue_rms:.4} px per coordinate (scene: {}, {})", codes.len(), twin.scene.analytic.led_sigma_px, twin.scene.analytic.cue_sigma_px);
    for (what, measured, configured) in [
        ("LED", led_rms, twin.scene.analytic.led_sigma_px),
        ("cues", cue_rms, twin.scene.analytic.cue_sigma_px),
    ] {
        assert!(
            (measured / configured - 1.0).abs() <= 0.2,
            "{scene}: {what}: the detectors scatter {measured:.4} px on rendered frames, the analytic sensor is set to {configured} px"
        );
    }
}

/// The renderer's aliasing of the cues' rims (`[sensor] antialias_samples`): with the
/// cameras still (no vibration, no drift), a burst's mean cue centre less the exact image
/// ellipse centre is the detector's systematic error at that placement, which averaging does
/// not remove. Over 8 placements of the default cell (seed 11), both cameras, every uncovered
/// cue, RMS per coordinate: 0.0375 px in each camera with one sample a render pixel and
/// 0.0293 px with 4× multisampling; of the difference between the two cameras' errors, which
/// is what moves a cue's depth (14 mm a pixel of disparity), 0.0473 and 0.0214 px. (Seed 4's
/// rendered rehearsal, still cameras, ends 1.46 mm off at every target with one sample and
/// 0.40 mm with four: docs/findings.md, "The renderer's aliasing".) Bounds: four samples'
/// difference at most 1.5× its measure, and one sample's at least 1.5× four's.
#[test]
fn multisampling_takes_out_most_of_the_cues_rendered_bias() {
    let still = |samples: f64| {
        vec![
            ("vibration.amplitude_px".to_string(), 0.0),
            ("vibration.drift_px".to_string(), 0.0),
            ("sensor.antialias_samples".to_string(), samples),
        ]
    };
    // Per placement and cue, the error in each camera (px), and the RMS per coordinate of
    // each and of their difference between the two cameras (what moves the cue's depth).
    let bias = |samples: f64| -> Option<(f64, f64)> {
        let (twin, mut rng) = twin_of("scenes/glue_cell.toml", 11, &still(samples))?;
        assert_eq!(twin.scene.sensor.antialias_samples, samples as u32);
        let mut exact = twin.scene.clone();
        exact.analytic.cue_sigma_px = 0.0;
        let q = twin.scene.robot.home_joints_deg.map(f64::to_radians);
        let (mut sq, mut dsq, mut n, mut nd) = (0.0, 0.0, 0.0, 0.0);
        for _ in 0..8 {
            let fixture = twin.random_bf_from_pf(&mut rng);
            let truth = twin.truth(&q, &fixture, Some(&mut rng)).unwrap();
            let covered = truth.cue_cover.map(|c| c.cue);
            let mut errors = Vec::new();
            for i in 0..twin.cameras.len() {
                let (found, exact_cues) = found_and_exact_cues(&twin, &exact, i, &truth, &mut rng);
                let mut e_cam = Vec::new();
                for a in exact_cues {
                    let a = a.unwrap();
                    let d = found
                        .iter()
                        .map(|d| d - a)
                        .min_by(|x, y| x.norm().total_cmp(&y.norm()))
                        .unwrap();
                    assert!(d.norm() < 0.3, "cue {} px from its exact centre", d.norm());
                    e_cam.push(d);
                }
                errors.push(e_cam);
            }
            for k in 0..truth.cues_bf.len() {
                if covered == Some(k) {
                    continue;
                }
                for e in &errors {
                    sq += e[k].norm_squared();
                    n += 2.0;
                }
                dsq += (errors[0][k] - errors[1][k]).norm_squared();
                nd += 2.0;
            }
        }
        Some(((sq / n).sqrt(), (dsq / nd).sqrt()))
    };
    let Some(one) = bias(1.0) else { return };
    let four = bias(4.0).unwrap();
    eprintln!("cues' systematic error on still rendered frames (RMS per coordinate; of the two cameras' difference): {:.4} / {:.4} px with one sample a pixel, {:.4} / {:.4} px with four", one.0, one.1, four.0, four.1);
    assert!(four.1 <= 1.5 * 0.0214, "{four:?} px with four samples");
    assert!(
        one.1 >= 1.5 * four.1,
        "{one:?} px with one sample, {four:?} px with four"
    );
}

/// A swept key the scene does not have is an error naming it, also inside an array of tables
/// (it panicked there).
#[test]
fn an_unknown_swept_key_is_an_error_naming_it() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/glue_cell.toml");
    for key in ["cameras.0.bogus", "cameras.0.true.bogus", "teach.bogus"] {
        let e = Scene::load_with(&path, &[(key.to_string(), 1.0)])
            .unwrap_err()
            .to_string();
        assert!(e.contains("bogus"), "{key}: {e}");
    }
}

/// The room light flickering 25 % at 100 Hz (50 Hz mains), each frame exposed 2 ms at 15 FPS:
/// every frame's level is the light's mean over its exposure (checked against a midpoint-rule
/// integral of the light written here), the flicker aliases to the LED's 3-frame period, and
/// the LED is still found on its true projection.
#[test]
fn room_light_flicker_is_integrated_over_each_exposure() {
    let Some((twin, mut rng)) = twin_with(9, &[("lighting.flicker_depth".into(), 0.25)]) else {
        return;
    };
    let l = &twin.scene.lighting;
    let (depth, mains, exposure) = (l.flicker_depth, l.mains_hz, l.exposure_s);
    assert_eq!((depth, mains, exposure), (0.25, 50.0, 0.002));
    let fps = twin.scene.cameras[0].fps;
    let fixture = twin.nominal_bf_from_pf();
    let q = twin.scene.robot.home_joints_deg.map(f64::to_radians);
    let truth = twin.truth(&q, &fixture, None::<&mut ChaCha8Rng>).unwrap();
    let start_s = 12.3456;
    let draw = twin.draw_burst(&mut rng, start_s, (0.0, 0.0));
    let frames = twin.render_burst(0, &truth, &draw).unwrap();
    let clean = twin.render_clean(0, &truth, false).unwrap();
    let led = twin.cameras[0].true_model.project(&truth.led_bf).unwrap();
    let light = |k: usize| {
        let steps = 1000;
        (0..steps)
            .map(|i| {
                let t = start_s + k as f64 / fps + exposure * (i as f64 + 0.5) / steps as f64;
                1.0 + depth * (2.0 * std::f64::consts::PI * 2.0 * mains * t).sin()
            })
            .sum::<f64>()
            / steps as f64
    };
    let mut gains = Vec::new();
    for (k, f) in frames.iter().enumerate() {
        let mut r: Vec<f64> = clean
            .enumerate_pixels()
            .filter(|(u, v, p)| {
                p[1] > 60 && p[1] < 180 && (u % 3, v % 3) == (0, 0) && {
                    let (du, dv) = (*u as f64 - led.x, *v as f64 - led.y);
                    du * du + dv * dv > 400.0
                }
            })
            .map(|(u, v, p)| f.get_pixel(u, v)[1] as f64 / p[1] as f64)
            .collect();
        let mid = r.len() / 2;
        let g = *r.select_nth_unstable_by(mid, f64::total_cmp).1;
        assert!(
            (g - light(k)).abs() < 0.01,
            "frame {k}: level {g:.4}, the light's mean over the exposure {:.4}",
            light(k)
        );
        gains.push(g);
    }
    eprintln!("frame levels under 25 % flicker: {gains:.3?}");
    // Aliased to a 3-frame period: frames k and k + 3 see the same light.
    for k in 0..frames.len() - 3 {
        assert!((light(k) - light(k + 3)).abs() < 1e-6);
    }
    assert!(
        gains.iter().cloned().fold(0.0, f64::max) - gains.iter().cloned().fold(9.0, f64::min) > 0.2
    );
    let refs: Vec<&image::RgbImage> = frames.iter().collect();
    let leds = detect_leds(&refs, &LedOptions::default()).unwrap();
    let mirrors = twin.led_mirror_images(0, &truth).unwrap();
    assert_eq!(leds.len(), 1, "{leds:?}; mirror images {mirrors:?}");
    let e = (leds[0].uv - led).norm();
    eprintln!("LED under 25 % flicker: {e:.3} px from its true projection");
    assert!(e < 0.11, "{e} px");
}

/// The lit LED's mirror image on the plate and the part (src/sim/led_reflection.rs): at the
/// default scene's teach poses (the 15 targets taught on the analytic twin), the rendered
/// bursts — noise, flicker, vibration — show a second blinking light where the truth says
/// each camera sees the mirror image, and nothing else beside the LED. The analytic sensor
/// reports a mirror image when its peak reaches `analytic.mirror_min_peak_dn`; the rendered
/// detector's limit is not sharp (the blink phase moves the burst's mean, which must stand a
/// threshold above the image's median): over these 30 views (the Bayer sensor and the lens's
/// vignetting on; peaks as vignetted) the dimmest found is 102 grey levels, the brightest
/// missed 122. The scene's 112 disagrees with the rendered findings in 4 of the 30
/// (measured); at most 5.
#[test]
fn the_leds_mirror_image_is_found_where_the_truth_puts_it() {
    use teachless::engine::Engine;
    use teachless::sim::{SensorMode, TwinWorld};
    let Some((twin, mut rng)) = twin(11) else {
        return;
    };
    let scene = twin.scene.clone();
    let targets = scene.teach_targets().unwrap();
    let mut world = TwinWorld::new(scene.clone(), 11, SensorMode::Analytic).unwrap();
    let mut engine = Engine::new(&mut world, scene.teach.clone()).unwrap();
    engine.preplan(&mut world).unwrap();
    engine.detect(&mut world).unwrap();
    let program = engine.teach(&mut world, &targets).unwrap();
    let fixture = twin.nominal_bf_from_pf();
    let floor = scene.analytic.mirror_min_peak_dn;
    let (mut found, mut agree, mut views) = (0, 0, 0);
    let (mut dimmest_found, mut brightest_missed) = (f64::INFINITY, 0.0f64);
    for t in &program.targets {
        let truth = twin
            .truth(&t.joints_rad, &fixture, None::<&mut ChaCha8Rng>)
            .unwrap();
        for (i, cam) in twin.cameras.iter().enumerate() {
            let (_, _, leds) = burst_and_leds(&twin, i, &truth, &mut rng);
            let mirrors = twin.led_mirror_images(i, &truth).unwrap();
            let led = cam.true_model.project(&truth.led_bf).unwrap();
            for d in &leds {
                // The LED's detections reach 0.31 px here (noise, the saturated core's halo).
                let on_led = (d.uv - led).norm() < 0.45;
                let on_mirror = mirrors.iter().any(|m| (d.uv - m.uv_px).norm() < 0.5);
                assert!(
                    on_led || on_mirror,
                    "{} at {}: {d:?} is neither the LED {led:?} nor a mirror image {mirrors:?}",
                    cam.name,
                    t.id
                );
            }
            for m in &mirrors {
                views += 1;
                let seen = leds.iter().any(|d| (d.uv - m.uv_px).norm() < 0.5);
                if seen {
                    found += 1;
                    dimmest_found = dimmest_found.min(m.peak_dn);
                } else {
                    brightest_missed = brightest_missed.max(m.peak_dn);
                }
                agree += usize::from(seen == (m.peak_dn >= floor));
            }
        }
    }
    eprintln!(
        "mirror images: {found} of {views} found; dimmest found {dimmest_found:.0}, brightest \
         missed {brightest_missed:.0} grey levels; the analytic rule ({floor}) agrees in {agree}"
    );
    assert!(found >= 10, "{found} mirror images found in {views} views");
    assert!(views >= 20, "{views} views with a mirror image");
    assert!(
        views - agree <= 5,
        "the analytic rule disagrees in {} of {views}",
        views - agree
    );
}

/// Someone walking past the cameras during bursts (`[passer_by]`, here in every burst): the
/// dark shape hides the LED and the cues it passes over, and neither detector reports anything
/// that is not the LED, one of its mirror images or a cue, nor a cue displaced by the shape's
/// edge.
#[test]
fn someone_walking_past_hides_what_is_behind_them_and_fakes_nothing() {
    // The passer-by alone: no glue on the cues (measured on its own below).
    let only = [
        ("passer_by.probability".into(), 1.0),
        ("cue_cover.probability".into(), 0.0),
    ];
    let Some((twin, mut rng)) = twin_with(5, &only) else {
        return;
    };
    let fixture = twin.nominal_bf_from_pf();
    let n = twin.scene.led.burst_frames;
    // What counts as covered: the shape within the LED's or a cue's image radius (about 2 and
    // 5 px here) and the blur of demosaic and vibration (2 px) of it.
    const LED_MARGIN_PX: f64 = 4.0;
    const CUE_MARGIN_PX: f64 = 7.0;
    let (mut bursts, mut led_hidden, mut led_found_hidden, mut led_found_clear) = (0, 0, 0, 0);
    let (mut refused, mut clear_accepted) = (0, 0);
    let (mut cue_views, mut cue_hidden, mut cues_found_hidden, mut cues_found_clear) = (0, 0, 0, 0);
    let (mut worst_led, mut worst_cue) = (0.0f64, 0.0f64);
    for q_deg in LED_FACING_POSES_DEG {
        let q = q_deg.map(f64::to_radians);
        let truth = twin.truth(&q, &fixture, None::<&mut ChaCha8Rng>).unwrap();
        for (i, cam) in twin.cameras.iter().enumerate() {
            let spec = &twin.scene.cameras[i];
            let (w, h) = (spec.width as usize, spec.height as usize);
            let mirrors = twin.led_mirror_images(i, &truth).unwrap();
            for _ in 0..4 {
                let start_s = rng.random_range(0.0..10.0);
                let draw = twin.draw_burst(&mut rng, start_s, (0.0, 0.0));
                let crossing = draw.passer_by.expect("someone passes in every burst");
                let frames = twin.render_burst(i, &truth, &draw).unwrap();
                let refs: Vec<&image::RgbImage> = frames.iter().collect();
                let options = LedOptions {
                    bayer: twin.scene.sensor.bayer,
                    ..LedOptions::default()
                };
                bursts += 1;
                let (leds, accepted) = match detect_leds(&refs, &options) {
                    Ok(l) => (l, true),
                    Err(teachless::Error::ViewChanged { .. }) => {
                        refused += 1;
                        (Vec::new(), false)
                    }
                    Err(e) => panic!("{e}"),
                };
                let led = cam.true_model.project(&truth.led_bf).unwrap();
                let hidden = crossing.covers_in_burst((led.x, led.y), LED_MARGIN_PX, n, w, h);
                led_hidden += usize::from(hidden);
                clear_accepted += usize::from(accepted && !hidden);
                for d in &leds {
                    let e = (d.uv - led).norm();
                    let on_mirror = mirrors.iter().any(|m| (d.uv - m.uv_px).norm() < 0.5);
                    assert!(
                        e < 0.3 || on_mirror,
                        "{} at {q_deg:?}: {d:?} is neither the LED {led:?} nor a mirror image \
                         (someone crossing {crossing:?})",
                        cam.name
                    );
                    if e < 0.3 {
                        worst_led = worst_led.max(e);
                        *(if hidden {
                            &mut led_found_hidden
                        } else {
                            &mut led_found_clear
                        }) += 1;
                    }
                }
                let cues = cues_in_burst(&frames, 3);
                for c in &truth.cues_bf {
                    let want = cam.true_model.project(c).unwrap();
                    let hidden = crossing.covers_in_burst((want.x, want.y), CUE_MARGIN_PX, n, w, h);
                    cue_views += 1;
                    cue_hidden += usize::from(hidden);
                    if let Some(e) = cues
                        .iter()
                        .map(|d| (d - want).norm())
                        .filter(|&e| e < 2.0)
                        .reduce(f64::min)
                    {
                        worst_cue = worst_cue.max(e);
                        *(if hidden {
                            &mut cues_found_hidden
                        } else {
                            &mut cues_found_clear
                        }) += 1;
                    }
                }
                for d in &cues {
                    let near = truth
                        .cues_bf
                        .iter()
                        .any(|c| (cam.true_model.project(c).unwrap() - d).norm() < 2.0);
                    assert!(
                        near,
                        "{} at {q_deg:?}: a cue at {d:?} that is none",
                        cam.name
                    );
                }
            }
        }
    }
    eprintln!(
        "passer-by in {bursts} bursts ({refused} refused: the view changed): LED hidden in {led_hidden} (found anyway {led_found_hidden}), \
         found in {led_found_clear} of {clear_accepted} clear bursts not refused, worst \
         {worst_led:.3} px; cues hidden in {cue_hidden} of {cue_views} views (found anyway \
         {cues_found_hidden}), found {cues_found_clear} of {} clear, worst {worst_cue:.3} px",
        cue_views - cue_hidden
    );
    // Measured (32 bursts, a shape of 120 px radius crossing at 50 px a frame): 25 bursts
    // refused as "the view changed" (the engine captures those again), the LED hidden in 9;
    // found in each of the 7 clear bursts not refused, within 0.188 px; the cues hidden in 36
    // of 96 views, found in every view all the same (in the frames the shape left free: a
    // frame where its edge moved a cue is left out of the mean), within 0.146 px at worst
    // (0.51 px before that rule).
    assert!(refused >= 17, "{refused} of {bursts} bursts refused");
    assert!(
        clear_accepted >= 5,
        "{clear_accepted} clear bursts accepted"
    );
    assert_eq!(
        led_found_clear, clear_accepted,
        "the LED missed in a clear burst"
    );
    assert!(worst_led <= 0.25, "LED {worst_led:.3} px");
    assert!(cue_hidden >= 24 && cues_found_clear == cue_views - cue_hidden);
    assert!(worst_cue <= 0.22, "cue {worst_cue:.3} px");
}

/// A drop of glue over a cue's rim (`[cue_cover]`): the engine's cue measurement (the mean of
/// the burst's detections) finds the covered cue where its disc is, its bitten edge left out
/// of the fit, or not at all; the clean cues as ever.
#[test]
fn a_partly_covered_cue_is_found_at_its_centre_or_not_at_all() {
    let always = [("cue_cover.probability".to_string(), 1.0)];
    let Some((twin, mut rng)) = twin_with(5, &always) else {
        return;
    };
    let mut exact = twin.scene.clone();
    exact.analytic.cue_sigma_px = 0.0;
    exact.analytic.covered_cue_sigma_px = Some(0.0);
    exact.analytic.covered_cue_miss_rate = 0.0;
    let q = twin.scene.robot.home_joints_deg.map(f64::to_radians);
    let (mut covered, mut missed, mut worst_covered, mut worst_clean) = (0, 0, 0.0f64, 0.0f64);
    let mut spurious = 0;
    let mut errs = Vec::new();
    for _ in 0..20 {
        let fixture = twin.random_bf_from_pf(&mut rng);
        let truth = twin.truth(&q, &fixture, Some(&mut rng)).unwrap();
        let cover = truth.cue_cover.expect("every placement covered");
        for i in 0..twin.cameras.len() {
            let (cues, want) = found_and_exact_cues(&twin, &exact, i, &truth, &mut rng);
            spurious += cues
                .iter()
                .filter(|d| want.iter().flatten().all(|a| (*d - a).norm() > 5.0))
                .count();
            for (k, a) in want.iter().enumerate() {
                let a = a.unwrap();
                let e = cues
                    .iter()
                    .map(|d| (d - a).norm())
                    .fold(f64::INFINITY, f64::min);
                assert!(
                    !(1.0..5.0).contains(&e),
                    "a cue measured {e:.2} px off (covered: {})",
                    k == cover.cue
                );
                if k == cover.cue {
                    covered += 1;
                    if e > 1.0 {
                        missed += 1;
                    } else {
                        worst_covered = worst_covered.max(e);
                        errs.push(e);
                    }
                } else {
                    worst_clean = worst_clean.max(e);
                }
            }
        }
    }
    errs.sort_by(f64::total_cmp);
    let median = errs[errs.len() / 2];
    let rms = (errs.iter().map(|e| e * e).sum::<f64>() / errs.len() as f64 / 2.0).sqrt();
    let miss_rate = missed as f64 / covered as f64;
    eprintln!(
        "covered cue: {covered} views, not found in {missed}, found at worst {worst_covered:.3} px, median {median:.3}, {rms:.4} px per coordinate; clean cues worst {worst_clean:.3} px; {spurious} spurious cues"
    );
    // Measured (seed 5, 20 placements × 2 cameras): not found in 1 of 40 views, found within
    // 0.288 px at worst (median 0.112); the clean cues 0.163 px. Before the detector's arcs
    // (`consensus_ellipse`) the worst was 0.98 px; with arcs scored by their inliers alone,
    // 0.476 px and 4 views missed. Nothing is found 1–5 px from a cue, nothing where no cue is.
    assert_eq!(covered, 40);
    assert!(missed <= 3, "covered cue not found in {missed} of 40 views");
    assert!(
        worst_covered < 0.5,
        "covered cue found {worst_covered} px off"
    );
    assert!(median < 0.18, "covered cue median {median} px");
    assert!(worst_clean < 0.25, "clean cues {worst_clean} px");
    assert_eq!(spurious, 0);
    // The analytic sensor's covered cue follows (within 25 %: 36 found cues, a heavy tail).
    let a = &twin.scene.analytic;
    let sigma = a.covered_cue_sigma_px.unwrap_or(a.cue_sigma_px);
    assert!(
        (rms / sigma - 1.0).abs() <= 0.25,
        "covered cue {rms:.4} px per coordinate on rendered frames, the analytic sensor {sigma}"
    );
    assert!(
        (miss_rate - a.covered_cue_miss_rate).abs() <= 0.05,
        "covered cue missed in {miss_rate:.3} of views, the analytic sensor {}",
        a.covered_cue_miss_rate
    );
}

/// A covered cue seen steeply (its image 10 × 6 px), the drop over a third of its outline: the
/// placement of a study trial (seed 16490336266968443936, full-colour sensor) whose tip errors
/// were 5 mm when the detector's arcs left out at most 3/16 of the outline (the cue 1.2 px off
/// in every frame of the left camera). With arcs leaving out 6/16 too: measured 0.07 px.
#[test]
fn a_steeply_seen_covered_cue_is_fitted_on_its_uncovered_arc() {
    // The placement of a rendered study trial (seed 16490336266968443936) whose covered cue
    // is seen steeply by both cameras; on both sensors.
    for bayer in [0.0, 1.0] {
        let sensor = [("sensor.bayer".to_string(), bayer)];
        let Some((twin, mut rng)) = twin_with(16490336266968443936, &sensor) else {
            return;
        };
        // As `teachless render` and the twin place the fixture.
        let placed = twin.random_bf_from_pf(&mut rng);
        let fixture = teachless::sim::settle_fixture(&twin.scene, &placed, 0.01)
            .unwrap()
            .bf_from_pf;
        let q = twin.scene.robot.home_joints_deg.map(f64::to_radians);
        let truth = twin.truth(&q, &fixture, Some(&mut rng)).unwrap();
        let cover = truth.cue_cover.expect("this placement has a covered cue");
        let mut worst = 0.0f64;
        for (i, cam) in twin.cameras.iter().enumerate() {
            let (frames, _, _) = burst_and_leds(&twin, i, &truth, &mut rng);
            let want = cam.true_model.project(&truth.cues_bf[cover.cue]).unwrap();
            let e = cues_in_burst(&frames, 3)
                .iter()
                .map(|d| (d - want).norm())
                .fold(f64::INFINITY, f64::min);
            worst = worst.max(e);
        }
        eprintln!(
            "steeply seen covered cue (bayer {bayer}): {worst:.3} px from its projected centre"
        );
        assert!(
            worst < 0.15,
            "covered cue {worst:.3} px off (bayer {bayer})"
        );
    }
}

/// The view-cache tests' twin (vignetting off, so that a clean frame is the remap rounded
/// to grey levels), its nominal fixture and the arm's home joints (rad).
fn view_cache_twin() -> Option<(CellRenderer, nalgebra::Isometry3<f64>, [f64; 6])> {
    view_cache_twin_sampled(1)
}

/// As [`view_cache_twin`], rendering with `samples` samples a pixel
/// (`sensor.antialias_samples`).
fn view_cache_twin_sampled(
    samples: u32,
) -> Option<(CellRenderer, nalgebra::Isometry3<f64>, [f64; 6])> {
    let (twin, _) = twin_with(
        7,
        &[
            ("optics.vignetting_corner".into(), 0.0),
            ("sensor.antialias_samples".into(), samples as f64),
        ],
    )?;
    let fixture = twin.nominal_bf_from_pf();
    let home = twin.scene.robot.home_joints_deg.map(f64::to_radians);
    Some((twin, fixture, home))
}

/// Joints `q` (rad) with each moved by `by_deg`.
fn nudged(q: &[f64; 6], by_deg: [f64; 6]) -> [f64; 6] {
    let mut q = *q;
    q.iter_mut()
        .zip(by_deg)
        .for_each(|(a, d)| *a += d.to_radians());
    q
}

/// A renderer of its own for camera `cam` of `twin` and its lens remap: the reference the
/// view cache is checked against (it draws and remaps every pixel, every time).
fn reference_renderer(
    twin: &CellRenderer,
    cam: usize,
) -> (
    teachless::sim::DistortionMap,
    teachless::sim::OffscreenRenderer,
) {
    let c = &twin.scene.cameras[cam];
    let map = teachless::sim::DistortionMap::new(
        &twin.cameras[cam].true_model,
        c.width,
        c.height,
        teachless::sim::RENDER_SCALE,
    )
    .unwrap();
    let gpu = teachless::sim::OffscreenRenderer::with_samples(
        map.view.width,
        map.view.height,
        twin.scene.sensor.antialias_samples,
    )
    .unwrap();
    (map, gpu)
}

#[test]
fn a_view_redrawn_where_the_arm_moved_is_the_full_redraw() {
    // Each camera keeps its last LED-off view and redraws only the rectangle the moved links
    // cover (src/sim/render_cache.rs). Reference: the same vertices drawn whole by a renderer
    // of its own and remapped whole, at small and large moves, back and forth. Vignetting
    // off, so that the clean frame is that remap rounded to grey levels. With one sample a
    // pixel and with 4× multisampling (`sensor.antialias_samples`).
    for samples in [1, 4] {
        let Some(twin) = view_cache_twin_sampled(samples) else {
            return;
        };
        view_redrawn_where_the_arm_moved_is_the_full_redraw(twin);
    }
}

fn view_redrawn_where_the_arm_moved_is_the_full_redraw(
    (twin, fixture, home): (CellRenderer, nalgebra::Isometry3<f64>, [f64; 6]),
) {
    use teachless::sim::Lamp;
    let samples = twin.scene.sensor.antialias_samples;
    let poses = [
        home,
        nudged(&home, [0.2, -0.1, 0.15, 0.3, -0.2, 0.5]),
        nudged(&home, [0.2, -0.1, 0.15, 0.3, -0.2, 0.5]),
        nudged(&home, [-25.0, 10.0, -5.0, 20.0, 15.0, -40.0]),
        home,
    ];
    let lamp = Lamp::of(&twin.scene.lighting);
    let bg = twin.scene.lighting.background_rgb.map(|x| x as f32);
    for cam in 0..twin.cameras.len() {
        let (map, gpu) = reference_renderer(&twin, cam);
        for (i, q) in poses.iter().enumerate() {
            let truth = twin.truth(q, &fixture, None::<&mut ChaCha8Rng>).unwrap();
            let cached = twin.render_clean(cam, &truth, false).unwrap();
            let verts = map
                .view
                .vertices(&twin.drawables(&truth, false).unwrap(), &lamp);
            let full = map.apply_linear(&gpu.render(&verts, bg).unwrap()).to_rgb8();
            let differ = cached
                .as_raw()
                .iter()
                .zip(full.as_raw())
                .filter(|(a, b)| a != b)
                .count();
            assert_eq!(
                differ, 0,
                "{samples} samples a pixel, camera {cam}, pose {i}: {differ} samples differ"
            );
        }
    }
}

/// A burst read out in a window (the LED observations' area of interest) has, in every pixel,
/// what the whole frame has there: compared with the sensor's noise off (so that the two are
/// deterministic), with someone walking past and the room light flickering, on a Bayer and a
/// full-colour sensor, at windows in the middle, at the image's corners and with an odd corner.
/// With the noise on, the LED is found in the window where the whole frame finds it.
#[test]
fn a_burst_read_out_in_a_window_has_the_whole_frames_pixels_there() {
    use teachless::engine::{PixelWindow, LED_WINDOW_MARGIN_PX, NOMINAL_GATE_PX};
    let quiet = [
        ("sensor.read_noise_dn".to_string(), 0.0),
        ("sensor.shot_noise_dn2_per_dn".to_string(), 0.0),
        ("passer_by.probability".to_string(), 1.0),
    ];
    for bayer in [true, false] {
        let mut scene = Scene::load_with(
            &Path::new(env!("CARGO_MANIFEST_DIR")).join(PAPER_SCENE),
            &quiet,
        )
        .unwrap();
        scene.sensor.bayer = bayer;
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let twin = match CellRenderer::new(scene, &mut rng) {
            Ok(t) => t,
            Err(e @ teachless::Error::NoGraphicsAdapter(_)) => {
                assert!(std::env::var_os("CI").is_none(), "{e}");
                eprintln!("note: {e}; skipping");
                return;
            }
            Err(e) => panic!("{e}"),
        };
        let fixture = twin.nominal_bf_from_pf();
        let q = LED_FACING_POSES_DEG[1].map(f64::to_radians);
        let truth = twin.truth(&q, &fixture, None::<&mut ChaCha8Rng>).unwrap();
        for cam in 0..twin.cameras.len() {
            let (w, h) = (
                twin.scene.cameras[cam].width,
                twin.scene.cameras[cam].height,
            );
            let led = twin.cameras[cam].true_model.project(&truth.led_bf).unwrap();
            let windows = [
                PixelWindow::around(&led, NOMINAL_GATE_PX + LED_WINDOW_MARGIN_PX, w, h).unwrap(),
                PixelWindow::around(&nalgebra::Vector2::new(0.0, 0.0), 10.0, w, h).unwrap(),
                PixelWindow::around(&nalgebra::Vector2::new(w as f64, h as f64), 10.0, w, h)
                    .unwrap(),
                PixelWindow {
                    u0: 101,
                    v0: 57,
                    width: 123,
                    height: 77,
                },
            ];
            let start_s = rng.random_range(0.0..10.0);
            let draw = twin.draw_burst(&mut rng, start_s, (0.3, -0.2));
            let whole = twin.render_burst(cam, &truth, &draw).unwrap();
            for win in windows {
                let part = twin.render_burst_in(cam, &truth, &draw, &win).unwrap();
                // A Bayer window's corner moves down to even; the demosaic at its edge has
                // only the window's pixels: compared one pixel in from it.
                let (u0, v0) = if bayer {
                    (win.u0 & !1, win.v0 & !1)
                } else {
                    (win.u0, win.v0)
                };
                let edge = u32::from(bayer);
                for (k, (a, b)) in whole.iter().zip(&part).enumerate() {
                    assert_eq!(b.width(), win.u0 + win.width - u0, "{win:?}");
                    assert_eq!(b.height(), win.v0 + win.height - v0, "{win:?}");
                    for y in edge..b.height() - edge {
                        for x in edge..b.width() - edge {
                            assert_eq!(
                                b.get_pixel(x, y),
                                a.get_pixel(u0 + x, v0 + y),
                                "bayer {bayer}, camera {cam}, frame {k}, window {win:?}, \
                                 pixel ({x}, {y})"
                            );
                        }
                    }
                }
            }
        }
    }
    // With the noise on: the LED where the whole frame finds it, to the noise's scatter.
    let Some((twin, mut rng)) = twin(3) else {
        return;
    };
    let fixture = twin.nominal_bf_from_pf();
    let options = LedOptions {
        bayer: twin.scene.sensor.bayer,
        ..LedOptions::default()
    };
    let mut worst = 0.0f64;
    for q_deg in LED_FACING_POSES_DEG {
        let q = q_deg.map(f64::to_radians);
        let truth = twin.truth(&q, &fixture, None::<&mut ChaCha8Rng>).unwrap();
        for cam in 0..twin.cameras.len() {
            let (w, h) = (
                twin.scene.cameras[cam].width,
                twin.scene.cameras[cam].height,
            );
            let led = twin.cameras[cam].true_model.project(&truth.led_bf).unwrap();
            let win = PixelWindow::around(&led, 24.0, w, h).unwrap();
            let draw = twin.draw_burst(&mut rng, 1.0, (0.0, 0.0));
            let find = |frames: Vec<image::RgbImage>, offset: nalgebra::Vector2<f64>| {
                let refs: Vec<&image::RgbImage> = frames.iter().collect();
                let found = detect_leds(&refs, &options).unwrap();
                found
                    .iter()
                    .map(|d| d.uv + offset)
                    .find(|uv| (uv - led).norm() < 1.0)
            };
            let a = find(
                twin.render_burst(cam, &truth, &draw).unwrap(),
                Default::default(),
            )
            .expect("the LED in the whole frame");
            let b = find(
                twin.render_burst_in(cam, &truth, &draw, &win).unwrap(),
                win.offset_px(),
            )
            .expect("the LED in the window");
            worst = worst.max((a - b).norm());
        }
    }
    eprintln!("LED in a window vs in the whole frame: {worst:.3} px apart at worst");
    // Measured 0.060 px (seed 3; the two bursts' noise draws differ).
    assert!(worst < 0.1, "{worst} px");
}

/// A view made only in a window (an LED observation's) redraws only the part of the moved
/// links' rectangle inside it and leaves the rest stale (src/sim/render_cache.rs): in the
/// window it is the full redraw, and a whole view asked for after windowed ones elsewhere is
/// the full redraw everywhere. Windows that follow the LED, a fixed one the arm sweeps through,
/// and whole views between them; reference as in the test above.
#[test]
fn a_view_made_only_in_a_window_is_the_full_redraw_there() {
    use teachless::engine::PixelWindow;
    use teachless::sim::Lamp;
    let Some((twin, fixture, home)) = view_cache_twin() else {
        return;
    };
    let nudge = |by: [f64; 6]| nudged(&home, by);
    // (pose, window: None whole, Some(true) around the LED, Some(false) the fixed one)
    let steps = [
        (home, None),
        (nudge([0.2, -0.1, 0.15, 0.3, -0.2, 0.5]), Some(true)),
        (nudge([-3.0, 2.0, 1.0, 5.0, -4.0, 8.0]), Some(false)),
        (nudge([-8.0, 4.0, -2.0, 10.0, 5.0, -20.0]), Some(true)),
        (nudge([-8.0, 4.0, -2.0, 10.0, 5.0, -20.0]), Some(false)),
        (nudge([-25.0, 10.0, -5.0, 20.0, 15.0, -40.0]), None),
        (nudge([-20.0, 8.0, -4.0, 15.0, 10.0, -30.0]), Some(true)),
        (home, Some(false)),
        (home, None),
    ];
    let lamp = Lamp::of(&twin.scene.lighting);
    let bg = twin.scene.lighting.background_rgb.map(|x| x as f32);
    for cam in 0..twin.cameras.len() {
        let c = &twin.scene.cameras[cam];
        let (map, gpu) = reference_renderer(&twin, cam);
        let fixed = PixelWindow::around(
            &nalgebra::Vector2::new(c.width as f64 * 0.45, c.height as f64 * 0.4),
            60.0,
            c.width,
            c.height,
        )
        .unwrap();
        for (i, (q, which)) in steps.iter().enumerate() {
            let truth = twin.truth(q, &fixture, None::<&mut ChaCha8Rng>).unwrap();
            let verts = map
                .view
                .vertices(&twin.drawables(&truth, false).unwrap(), &lamp);
            let full = map.apply_linear(&gpu.render(&verts, bg).unwrap()).to_rgb8();
            let (made, want) = match which {
                None => (twin.render_clean(cam, &truth, false).unwrap(), full),
                Some(led) => {
                    let win = if *led {
                        let uv = twin.cameras[cam].true_model.project(&truth.led_bf).unwrap();
                        PixelWindow::around(&uv, 60.0, c.width, c.height).unwrap()
                    } else {
                        fixed
                    };
                    let crop =
                        image::imageops::crop_imm(&full, win.u0, win.v0, win.width, win.height)
                            .to_image();
                    (
                        twin.render_clean_in(cam, &truth, false, &win).unwrap(),
                        crop,
                    )
                }
            };
            let differ = made
                .as_raw()
                .iter()
                .zip(want.as_raw())
                .filter(|(a, b)| a != b)
                .count();
            assert_eq!(made.dimensions(), want.dimensions());
            assert_eq!(differ, 0, "camera {cam}, step {i}: {differ} samples differ");
        }
    }
}
