//! The fixture's cues, three to six: matched between cameras and labelled by their distances
//! alone, and the fixture pose from them, against synthetic truth (the default design's
//! nominal cameras as the true ones, each cue's image the exact projection of its disc's
//! centre, `disc_image_centre`).

use std::path::Path;

use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector2, Vector3};
use rand::seq::SliceRandom;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use teachless::camera::{disc_image_centre, Cahvor};
use teachless::design::CellDesign;
use teachless::engine::{estimate_fixture, match_cues, CellSetup};

/// The six cues of `scenes/six_cue_cell.toml` (PF, m): the default design's three first.
const SIX_CUES_PF_M: [[f64; 3]; 6] = [
    [0.0, 0.0, 0.0],
    [0.30, 0.0, 0.0],
    [0.08, 0.0, 0.17],
    [0.33, 0.0, 0.21],
    [-0.03, 0.0, 0.10],
    [0.20, 0.0, 0.21],
];

/// The default design's setup with its first `n` of the six cues, and the cameras' models.
fn setup_with(n: usize) -> (CellSetup, Vec<Cahvor>) {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/glue_cell_design.toml");
    let mut setup = CellDesign::load(&path).unwrap().cell_setup().unwrap();
    setup.cues_pf_m = SIX_CUES_PF_M[..n]
        .iter()
        .map(|c| Vector3::from(*c))
        .collect();
    let models = setup
        .cameras
        .iter()
        .map(|c| Cahvor::from(c.nominal.to_cahv()))
        .collect();
    (setup, models)
}

/// The fixture where the operator put it: 12 mm and 7 mm off its nominal place, turned 3°.
fn placed(setup: &CellSetup) -> Isometry3<f64> {
    let turn = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), 3f64.to_radians());
    let n = setup.nominal_bf_from_pf;
    Isometry3::from_parts(
        Translation3::from(n.translation.vector + Vector3::new(0.012, -0.007, 0.0)),
        turn * n.rotation,
    )
}

/// Camera `cam`'s image of each cue (px, design order), with `sigma_px` of noise per axis.
fn images(
    setup: &CellSetup,
    model: &Cahvor,
    bf_from_pf: &Isometry3<f64>,
    sigma_px: f64,
    rng: &mut ChaCha8Rng,
) -> Vec<Vector2<f64>> {
    let normal = bf_from_pf.rotation * setup.cue_normal_pf;
    let noise = Normal::new(0.0, sigma_px.max(1e-300)).unwrap();
    setup
        .cues_pf_m
        .iter()
        .map(|c| {
            let centre = (bf_from_pf * Point3::from(*c)).coords;
            let uv = disc_image_centre(model, &centre, &normal, setup.cue_radius_m).unwrap();
            if sigma_px > 0.0 {
                uv + Vector2::new(noise.sample(rng), noise.sample(rng))
            } else {
                uv
            }
        })
        .collect()
}

#[test]
fn three_to_six_cues_shuffled_among_strays_are_labelled_and_give_the_exact_pose() {
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    for n in 3..=6 {
        let (setup, models) = setup_with(n);
        let truth = placed(&setup);
        let exact: Vec<Vec<Vector2<f64>>> = models
            .iter()
            .map(|m| images(&setup, m, &truth, 0.0, &mut rng))
            .collect();
        // What a detector reports: the cues in no order, and two stray round lights.
        let detections: Vec<Vec<Vector2<f64>>> = exact
            .iter()
            .map(|cues| {
                let mut d = cues.clone();
                d.push(Vector2::new(101.0, 77.0));
                d.push(Vector2::new(517.0, 402.0));
                d.shuffle(&mut rng);
                d
            })
            .collect();
        let matched = match_cues(&models, &setup, &detections, 3.0, 0.005).unwrap();
        for (cam, got) in matched.per_camera.iter().enumerate() {
            assert_eq!(got.as_ref(), Some(&exact[cam]), "{n} cues, camera {cam}");
        }
        for level in [true, false] {
            let f = estimate_fixture(&models, &setup, &matched.per_camera, level).unwrap();
            let dt = (f.bf_from_pf.translation.vector - truth.translation.vector).norm();
            let da = f.bf_from_pf.rotation.angle_to(&truth.rotation);
            // Measured: at most 2.6e-13 m and 1.2e-13 rad (the free fit; the level one 10×
            // less): rounding.
            assert!(
                dt < 1e-12 && da < 1e-12,
                "{n} cues, level {level}: {dt:e} m, {da:e} rad"
            );
            assert_eq!(f.cues_bf_m.len(), n);
        }
    }
}

/// The fixture's position error (RMS over `draws`, m) from cue images with `sigma_px` of noise,
/// estimated as the engine does by default (level table).
fn fixture_rms_m(n: usize, sigma_px: f64, draws: usize) -> f64 {
    let (setup, models) = setup_with(n);
    let truth = placed(&setup);
    let mut rng = ChaCha8Rng::seed_from_u64(2012);
    let mut sum = 0.0;
    for _ in 0..draws {
        let cues: Vec<_> = models
            .iter()
            .map(|m| Some(images(&setup, m, &truth, sigma_px, &mut rng)))
            .collect();
        let f = estimate_fixture(&models, &setup, &cues, true).unwrap();
        // The error where it matters: at the part's centre on the plate (PF).
        let at = Point3::new(0.2, 0.03, 0.09);
        sum += (f.bf_from_pf * at - truth * at).norm_squared();
    }
    (sum / draws as f64).sqrt()
}

#[test]
fn six_cues_average_the_stereo_noise_of_the_fixture_estimate() {
    // The detectors' measured noise on the default scene (docs/findings.md: 0.045-0.048 px).
    let three = fixture_rms_m(3, 0.048, 400);
    let six = fixture_rms_m(6, 0.048, 400);
    eprintln!("fixture RMS at the part: 3 cues {three:e} m, 6 cues {six:e} m");
    // Measured (400 draws of one observation each): 3 cues 0.626 mm, 6 cues 0.398 mm, 1.57x
    // (sqrt(2) = 1.41 from the count alone; the added cues also widen the spread in x and z).
    // The engine averages 12 observations per detection, a further sqrt(12).
    assert!(six < three / 1.3, "3 cues {three:e} m, 6 cues {six:e} m");
    assert!(
        three < 0.95e-3 && six < 0.6e-3,
        "3 cues {three:e} m, 6 cues {six:e} m"
    );
}
