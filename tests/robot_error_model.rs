//! The real arm's error model: its statistics (absolute accuracy, ISO 9283 repeatability), each
//! error term on its own against hand-computed truth, the off switch, determinism, and the
//! configuration's checks.

use std::path::Path;

use nalgebra::Vector3;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use teachless::robot::{RobotErrorModel, SerialChain, TrueRobot, GRAVITY_M_S2, IRB140_URDF};

fn nominal() -> SerialChain {
    SerialChain::from_urdf_file(&Path::new(env!("CARGO_MANIFEST_DIR")).join(IRB140_URDF)).unwrap()
}

fn shipped() -> RobotErrorModel {
    RobotErrorModel::from_toml_file(
        &Path::new(env!("CARGO_MANIFEST_DIR")).join("robots/abb_irb140/error_model.toml"),
    )
    .unwrap()
}

/// Joint configurations over the work volume in front of the robot (a glue cell's).
fn work_volume(n: usize, seed: u64) -> Vec<[f64; 6]> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    (0..n)
        .map(|_| {
            [
                rng.random_range(-60f64..60.0),
                rng.random_range(-20f64..60.0),
                rng.random_range(-110f64..-10.0),
                rng.random_range(-90f64..90.0),
                rng.random_range(20f64..110.0),
                rng.random_range(-180f64..180.0),
            ]
            .map(f64::to_radians)
        })
        .collect()
}

const NO_RNG: Option<&mut ChaCha8Rng> = None;

#[test]
fn shipped_model_gives_about_1_mm_absolute_and_0_03_mm_repeatability() {
    let chain = nominal();
    let real = TrueRobot::new(&chain, shipped()).unwrap();
    let configs = work_volume(2000, 1);
    let sq: f64 = configs
        .iter()
        .map(|q| {
            let a = chain.forward(q, "tool_tip").unwrap().translation.vector;
            let b = real
                .forward(q, "tool_tip", NO_RNG)
                .unwrap()
                .translation
                .vector;
            (a - b).norm_squared()
        })
        .sum();
    let rms_mm = (sq / configs.len() as f64).sqrt() * 1e3;
    eprintln!("absolute accuracy: {rms_mm:.3} mm RMS over the work volume");
    // Deterministic (seeded configurations, no repeatability draw): measured 1.050 mm.
    assert!(
        (1.04..1.06).contains(&rms_mm),
        "absolute error {rms_mm} mm RMS"
    );

    // ISO 9283 pose repeatability: 30 visits of one pose, RP = mean + 3 σ of the distances
    // to their barycentre.
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    let mut rps = Vec::new();
    for q in work_volume(10, 3) {
        let pts: Vec<Vector3<f64>> = (0..30)
            .map(|_| {
                real.forward(&q, "tool_tip", Some(&mut rng))
                    .unwrap()
                    .translation
                    .vector
            })
            .collect();
        let bary = pts.iter().sum::<Vector3<f64>>() / 30.0;
        let l: Vec<f64> = pts.iter().map(|p| (p - bary).norm()).collect();
        let mean = l.iter().sum::<f64>() / 30.0;
        let s = (l.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / 29.0).sqrt();
        rps.push((mean + 3.0 * s) * 1e3);
    }
    let rp = rps.iter().sum::<f64>() / rps.len() as f64;
    eprintln!("ISO 9283 repeatability RP: {rp:.4} mm");
    // Seeded: measured 0.0307 mm.
    assert!((0.030..0.032).contains(&rp), "RP {rp} mm");
}

#[test]
fn disabled_or_empty_model_is_the_nominal_robot() {
    let chain = nominal();
    let off = TrueRobot::new(
        &chain,
        RobotErrorModel {
            enabled: false,
            ..shipped()
        },
    )
    .unwrap();
    let none = TrueRobot::new(&chain, RobotErrorModel::default()).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(4);
    for q in work_volume(50, 5) {
        let a = chain.forward(&q, "tool_tip").unwrap();
        for r in [&off, &none] {
            let b = r.forward(&q, "tool_tip", Some(&mut rng)).unwrap();
            assert_eq!(a, b);
        }
    }
}

#[test]
fn each_error_moves_the_tool_by_the_configured_amount() {
    let chain = nominal();
    let q = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0];
    let tip = chain.forward(&q, "tool_tip").unwrap().translation.vector;
    // A 0.1° offset of joint 1 swings the tip about the z axis: arc = r · θ.
    let m = RobotErrorModel {
        joint_offsets_deg: vec![0.1, 0.0, 0.0, 0.0, 0.0, 0.0],
        ..RobotErrorModel::default()
    };
    let t = TrueRobot::new(&chain, m)
        .unwrap()
        .forward(&q, "tool_tip", NO_RNG)
        .unwrap()
        .translation
        .vector;
    let r = (tip.x.powi(2) + tip.y.powi(2)).sqrt();
    let chord = 2.0 * r * (0.05f64.to_radians()).sin();
    assert!(((t - tip).norm() - chord).abs() < 1e-12);
    // A 1 mm displacement of joint 1's origin along x moves everything 1 mm along x.
    let m = RobotErrorModel {
        link_offsets_mm: vec![
            [1.0, 0.0, 0.0],
            [0.0; 3],
            [0.0; 3],
            [0.0; 3],
            [0.0; 3],
            [0.0; 3],
        ],
        ..RobotErrorModel::default()
    };
    let t = TrueRobot::new(&chain, m)
        .unwrap()
        .forward(&q, "tool_tip", NO_RNG)
        .unwrap()
        .translation
        .vector;
    assert!((t - tip - Vector3::new(0.001, 0.0, 0.0)).norm() < 1e-12);
}

#[test]
fn gravity_torques_match_a_hand_computation() {
    // At zero joints every axis is x or y or z in BF. About joint 2 (axis +y, at x = 0.070,
    // z = 0.352), gravity −z gives τ = g Σ m (x_com − 0.070) over the links beyond it. The
    // masses and centres below are read from robots/abb_irb140/irb140.urdf by hand.
    let chain = nominal();
    let real = TrueRobot::new(&chain, RobotErrorModel::default()).unwrap();
    let tau = real.gravity_torques(&[0.0; 6]);
    // (mass kg, x of the centre of mass in BF at q = 0)
    let beyond_2 = [
        (14.0, 0.070),                        // link_2, com x = 0 in its frame
        (16.0, 0.070 + 0.01),                 // link_3
        (9.0, 0.070 + 0.380 - 0.19),          // link_4: the forearm tube behind the wrist
        (3.0, 0.070 + 0.380 + 0.02),          // link_5
        (0.5, 0.070 + 0.380 + 0.065 - 0.005), // link_6
        (0.4, 0.515 + 0.05),                  // tool: 0.05 along tool0 z = +x
        (0.3, 0.515 + 0.06),                  // led_box: 0.06 along tool0 z
    ];
    let want2: f64 = beyond_2
        .iter()
        .map(|(m, x)| GRAVITY_M_S2 * m * (x - 0.070))
        .sum();
    assert!((tau[1] - want2).abs() < 1e-9, "τ2 = {} vs {want2}", tau[1]);
    // Joint 1 is vertical: gravity has no torque about it.
    assert!(tau[0].abs() < 1e-12);
    // Compliance: joint 2 yields c·τ.
    let m = RobotErrorModel {
        compliance_urad_per_nm: vec![0.0, 10.0, 0.0, 0.0, 0.0, 0.0],
        ..RobotErrorModel::default()
    };
    let t = TrueRobot::new(&chain, m).unwrap();
    let qt = t.true_joints(&[0.0; 6], NO_RNG);
    assert!(
        (qt[1] - 10e-6 * want2).abs() < 1e-12,
        "{} vs {}",
        qt[1],
        10e-6 * want2
    );
}

#[test]
fn same_seed_same_noise() {
    let chain = nominal();
    let real = TrueRobot::new(&chain, shipped()).unwrap();
    let q = work_volume(1, 9)[0];
    let draw = |seed| {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        (0..5)
            .map(|_| real.forward(&q, "tool_tip", Some(&mut rng)).unwrap())
            .collect::<Vec<_>>()
    };
    assert_eq!(draw(7), draw(7));
    assert_ne!(draw(7), draw(8));
}

#[test]
fn bad_configuration_names_the_key() {
    let p = Path::new("scene.toml");
    let e = RobotErrorModel::from_toml_str("joint_offset_deg = [0.1]\n", p)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("joint_offset_deg") && e.starts_with("scene.toml:1:"),
        "{e}"
    );
    let e = RobotErrorModel::from_toml_str("enabled = true\nrepeatability_sigma_urad = \"x\"\n", p)
        .unwrap_err()
        .to_string();
    assert!(e.contains("scene.toml:2:"), "{e}");
    let chain = nominal();
    let bad = |m: RobotErrorModel| TrueRobot::new(&chain, m).unwrap_err().to_string();
    let e = bad(RobotErrorModel {
        joint_offsets_deg: vec![0.1; 5],
        ..RobotErrorModel::default()
    });
    assert!(
        e.contains("joint_offsets_deg") && e.contains("6 entries"),
        "{e}"
    );
    let e = bad(RobotErrorModel {
        joint_offsets_deg: vec![0.0, 2.0, 0.0, 0.0, 0.0, 0.0],
        ..RobotErrorModel::default()
    });
    assert!(e.contains("joint_offsets_deg") && e.contains("±1°"), "{e}");
    let e = bad(RobotErrorModel {
        link_offsets_mm: vec![[0.0, 9.0, 0.0]; 6],
        ..RobotErrorModel::default()
    });
    assert!(e.contains("link_offsets_mm"), "{e}");
    let e = bad(RobotErrorModel {
        compliance_urad_per_nm: vec![-1.0; 6],
        ..RobotErrorModel::default()
    });
    assert!(e.contains("compliance_urad_per_nm"), "{e}");
    let e = bad(RobotErrorModel {
        repeatability_sigma_urad: f64::NAN,
        ..RobotErrorModel::default()
    });
    assert!(e.contains("repeatability_sigma_urad"), "{e}");
}

#[test]
fn an_unknown_key_at_the_start_of_a_line_names_that_line() {
    let e =
        RobotErrorModel::from_toml_str("enabled = true\n\nbogus_key = 1\n", Path::new("m.toml"))
            .unwrap_err()
            .to_string();
    assert!(e.starts_with("m.toml:3:") && e.contains("bogus_key"), "{e}");
}
