//! Helpers shared by the integration tests: a camera like the default scene's and seeded
//! point clouds in its view.
#![allow(dead_code)]

use nalgebra::{Isometry3, Point3, UnitQuaternion, Vector2, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use teachless::camera::{Cahvor, Intrinsics, Observation, Pinhole};

/// A camera like the default scene's left camera: 640×480, f ≈ 810 px, 1.2 m from the work
/// volume, true distortion r1 = −0.15, r2 = 0.03, O tilted 0.3° from A.
pub fn scene_camera() -> Cahvor {
    scene_camera_at(Vector3::new(1.6, 0.075, 1.1))
}

/// The same camera, looking at (0.5, 0, 0.3) m from `eye` (BF, m).
pub fn scene_camera_at(eye: Vector3<f64>) -> Cahvor {
    let target = Point3::new(0.5, 0.0, 0.3);
    // Camera frame: z toward the target, x right, y down (world z is up).
    let z = (target.coords - eye).normalize();
    let x = z.cross(&Vector3::z()).normalize();
    let y = z.cross(&x);
    let rot = nalgebra::Rotation3::from_matrix_unchecked(nalgebra::Matrix3::from_rows(&[
        x.transpose(),
        y.transpose(),
        z.transpose(),
    ]));
    let q = UnitQuaternion::from_rotation_matrix(&rot);
    let pose = Isometry3::from_parts((-(q * eye)).into(), q);
    let pin = Pinhole {
        k: Intrinsics {
            fx: 812.0,
            fy: 809.5,
            cx: 322.4,
            cy: 236.8,
        },
        camera_from_world: pose,
    };
    let mut m = Cahvor::from(pin.to_cahv());
    // O: A tilted by 0.3° about the camera's x axis.
    m.o = (UnitQuaternion::from_axis_angle(&nalgebra::Unit::new_normalize(x), 0.3f64.to_radians())
        * m.a)
        .normalize();
    m.r = Vector3::new(0.0, -0.15, 0.03);
    m
}

/// `n` points seen by `model` at pixels drawn uniformly over a 640×480 image (10 px margin)
/// and depths in `depth_m` along the ray, from `seed`.
pub fn points_in_view(
    model: &Cahvor,
    n: usize,
    seed: u64,
    depth_m: (f64, f64),
) -> Vec<Vector3<f64>> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    (0..n)
        .map(|_| {
            let uv = Vector2::new(rng.random_range(10.0..630.0), rng.random_range(10.0..470.0));
            let s = rng.random_range(depth_m.0..depth_m.1);
            model.unproject(&uv).at(s)
        })
        .collect()
}

/// Observations of `points` through `model` with Gaussian pixel noise of `sigma_px` per
/// coordinate (seeded).
pub fn observe(
    model: &Cahvor,
    points: &[Vector3<f64>],
    sigma_px: f64,
    seed: u64,
) -> Vec<Observation> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let noise = Normal::new(0.0, sigma_px.max(1e-300)).unwrap();
    points
        .iter()
        .map(|p| {
            let mut uv = model.project(p).expect("point in view");
            if sigma_px > 0.0 {
                uv += Vector2::new(noise.sample(&mut rng), noise.sample(&mut rng));
            }
            Observation::new(*p, uv)
        })
        .collect()
}

/// RMS over points of the image distance between two models' projections (px).
pub fn rms_between(a: &Cahvor, b: &Cahvor, points: &[Vector3<f64>]) -> f64 {
    let s: f64 = points
        .iter()
        .map(|p| (a.project(p).unwrap() - b.project(p).unwrap()).norm_squared())
        .sum();
    (s / points.len() as f64).sqrt()
}

/// Debian's Python, for which python3-mrcal and python3-opencv are installed.
pub const PYTHON: &str = "/usr/bin/python3";

/// Runs `script` with [`PYTHON`] and returns what it printed; a failing script fails the test
/// with its error output.
pub fn run_python(script: &str) -> String {
    let out = std::process::Command::new(PYTHON)
        .args(["-c", script])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "python failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout).unwrap()
}

/// Whether Debian's Python can import `module` (a reference implementation a test compares
/// against). When it cannot: on CI (`CI` set) that is a failure, since `.ci/run` installs
/// `package`; elsewhere the caller skips, and a note says so.
pub fn python_module(module: &str, package: &str) -> bool {
    let have = std::process::Command::new(PYTHON)
        .args(["-c", &format!("import {module}")])
        .output()
        .map(|o| o.status.success())
        .unwrap_or(false);
    if !have {
        assert!(
            std::env::var_os("CI").is_none(),
            "CI must install {package} (see .ci/run)"
        );
        eprintln!("note: {package} is not installed; skipping the comparison with it");
    }
    have
}

/// Asserts that a command failed and that its error output contains `text`.
pub fn assert_fails_with(out: &std::process::Output, text: &str) {
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        !out.status.success(),
        "expected a failure mentioning `{text}`, got success"
    );
    assert!(
        err.contains(text),
        "expected `{text}` in the error, got: {err}"
    );
}

/// Checks that each shipped file under `dir` is exactly the generator's `text`; with
/// `TEACHLESS_REGENERATE` set, rewrites them first (after a deliberate change).
pub fn check_shipped(dir: &std::path::Path, files: &[(String, String)]) {
    for (name, text) in files {
        let path = dir.join(name);
        if std::env::var_os("TEACHLESS_REGENERATE").is_some() {
            teachless::atomic_file::write_atomic(&path, text.as_bytes()).unwrap();
        }
        let shipped =
            std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        assert!(
            shipped == *text,
            "{} differs from the generator's output",
            path.display()
        );
    }
}

pub mod failing_cell;
pub mod synthetic;

/// The default scene's text (`scenes/glue_cell.toml`) with the paths it gives made absolute
/// (its design, the arm's error model), so that a copy of it can be written anywhere.
pub fn default_scene_text_anywhere() -> String {
    let scenes = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes");
    std::fs::read_to_string(scenes.join("glue_cell.toml"))
        .unwrap()
        .replace(
            "design = \"glue_cell_design.toml\"",
            &format!("design = {:?}", scenes.join("glue_cell_design.toml")),
        )
        .replace(
            "\"../robots/",
            &format!("\"{}/../robots/", scenes.display()),
        )
}
