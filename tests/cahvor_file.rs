//! `.cahvor` files: round trip, JPL and mrcal layouts, malformed input, and a live check that
//! mrcal (Debian's python3-mrcal, which `.ci/run` installs) reads what we write and projects
//! like us.

use crate::common;

use std::path::Path;

use nalgebra::Vector3;
use teachless::camera::{fit_cahvor, CameraModelFile, FitOptions, ModelKind};
use teachless::Error;

fn tmpdir(name: &str) -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!("teachless-test-{name}-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

#[test]
fn round_trip_loses_less_than_1e_9_px() {
    let truth = common::scene_camera();
    let pts = common::points_in_view(&truth, 100, 1, (0.8, 1.6));
    let obs = common::observe(&truth, &pts, 0.2, 2);
    let fit = fit_cahvor(&obs, &truth, &FitOptions::default()).unwrap();
    let mut file = CameraModelFile::new(fit.model, Some((640, 480)));
    file.covariance = Some(fit.covariance);
    let dir = tmpdir("roundtrip");
    let path = dir.join("left.cahvor");
    file.write(&path, "round trip\nsecond comment line")
        .unwrap();
    let back = CameraModelFile::read(&path).unwrap();
    assert_eq!(back.dimensions, Some((640, 480)));
    assert_eq!(back.kind, ModelKind::Cahvor);
    assert!(common::rms_between(&back.model, &fit.model, &pts) < 1e-9);
    let s = back.covariance.unwrap();
    assert!((s - fit.covariance).amax() <= 1e-14 * fit.covariance.amax());
    // No temporary file left behind.
    let names: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    assert_eq!(names.len(), 1, "{names:?}");
}

#[test]
fn layout_follows_jpl() {
    let text = CameraModelFile::new(common::scene_camera(), Some((640, 480))).to_text("c");
    for key in [
        "Model = CAHVOR = perspective, distortion",
        "Dimensions = 640 480",
        "\nC = ",
        "\nA = ",
        "\nH = ",
        "\nV = ",
        "\nO = ",
        "\nR = ",
        "\nS =\n",
        "\nHs    = ",
        "\nHc    = ",
        "\nVs    = ",
        "\nVc    = ",
        "\nTheta = ",
        "\nS internal =\n",
    ] {
        assert!(text.contains(key), "missing `{key}` in\n{text}");
    }
    let s_rows = text
        .split("\nS =\n")
        .nth(1)
        .unwrap()
        .lines()
        .take_while(|l| !l.trim().is_empty())
        .count();
    assert_eq!(s_rows, 18);
}

#[test]
fn reads_cahv_files_comments_and_mrcal_layout() {
    // CAHV-only, as JPL tools write them, with comments and no covariance.
    let cahv = "# a linear model\n\nModel = CAHV = perspective, linear\nDimensions = 640 480\n\
        C = 1 2 3\nA = 0 0 1\nH = 800 0 320\nV = 0 800 240\n# trailing comment\n";
    let f = CameraModelFile::parse(cahv, Path::new("cahv.cahvor")).unwrap();
    assert_eq!(f.kind, ModelKind::Cahv);
    assert_eq!(f.model.o, f.model.a);
    assert_eq!(f.model.r, Vector3::zeros());
    // mrcal's writer: Dimensions first, %15.10f numbers, Theta with a comment, no S.
    let mrcal = "Dimensions = 640 480\nModel = CAHVOR = perspective, distortion\n\
        C =    0.1000000000    0.2000000000    0.3000000000\n\
        A =    0.0000000000    0.0000000000    1.0000000000\n\
        H =  810.0000000000    0.0000000000  320.0000000000\n\
        V =    0.0000000000  805.0000000000  240.0000000000\n\
        O =    0.0000000000    0.0000000000    1.0000000000\n\
        R =    0.0000000000   -0.1500000000    0.0300000000\n\
        Hs = 810.0\nHc = 320.0\nVs = 805.0\nVc = 240.0\n# this is hard-coded\nTheta = -1.5707963267948966 (-90.0 deg)\n";
    let f = CameraModelFile::parse(mrcal, Path::new("mrcal.cahvor")).unwrap();
    assert_eq!(f.kind, ModelKind::Cahvor);
    assert_eq!(f.model.r[1], -0.15);
    assert!(f.covariance.is_none());
}

#[test]
fn malformed_files_name_the_line() {
    let good = CameraModelFile::new(common::scene_camera(), Some((640, 480))).to_text("x");
    let cases: Vec<(String, usize, &str)> = vec![
        (
            good.replacen("\nH = ", "\nH = nan ", 1),
            line_of(&good, "H = "),
            "not finite",
        ),
        (
            good.replacen("\nV = ", "\nV = 1 2 ", 1),
            line_of(&good, "V = "),
            "3 numbers",
        ),
        (
            good.replacen("\nA = ", "\nA = x", 1),
            line_of(&good, "A = "),
            "not a number",
        ),
        (
            good.replacen("Dimensions = 640 480", "Dimensions = 640", 1),
            line_of(&good, "Dimensions"),
            "Dimensions",
        ),
        (
            good.replacen("\nO = ", "\nBogus = 1\nO = ", 1),
            line_of(&good, "O = "),
            "unknown key",
        ),
        (
            good.replacen("\nC = ", "\njust some words\nC = ", 1),
            line_of(&good, "C = "),
            "KEY = values",
        ),
        (
            good.replacen("CAHVOR = perspective", "CAHVORE3,1 = general", 1),
            line_of(&good, "Model"),
            "unsupported",
        ),
    ];
    for (text, line, what) in cases {
        let e = CameraModelFile::parse(&text, Path::new("m.cahvor")).unwrap_err();
        let msg = e.to_string();
        assert!(matches!(e, Error::Parse { .. }), "{msg}");
        assert!(
            msg.starts_with(&format!("m.cahvor:{line}:")),
            "expected line {line}: {msg}"
        );
        assert!(msg.contains(what), "expected `{what}`: {msg}");
    }
    // Missing vectors, non-unit A, a short S row.
    let e = CameraModelFile::parse("Model = CAHV\nC = 0 0 0\n", Path::new("m")).unwrap_err();
    assert!(e.to_string().contains("missing `A`"), "{e}");
    let bad_a = good.replacen("\nA = ", "\nA = 0.5 ", 1);
    assert!(CameraModelFile::parse(&bad_a, Path::new("m")).is_err());
    let lines: Vec<&str> = good.lines().collect();
    let s_at = lines.iter().position(|l| *l == "S =").unwrap();
    let mut short = lines.clone();
    short[s_at + 3] = " 1 2 3";
    let e = CameraModelFile::parse(&short.join("\n"), Path::new("m")).unwrap_err();
    assert!(
        e.to_string().starts_with(&format!("m:{}:", s_at + 4)),
        "{e}"
    );
    // A file that does not exist.
    assert!(matches!(
        CameraModelFile::read(Path::new("/nonexistent/x.cahvor")),
        Err(Error::Io { .. })
    ));
}

fn line_of(text: &str, key: &str) -> usize {
    text.lines().position(|l| l.starts_with(key)).unwrap() + 1
}

/// mrcal reads our file and projects like us. Skipped (with a note) only when mrcal is not
/// installed and we are not on CI; on CI its absence is a failure.
#[test]
fn mrcal_reads_our_files_and_agrees() {
    let python = common::PYTHON;
    if !common::python_module("mrcal", "python3-mrcal") {
        return;
    }
    // Compared at 1e-6 px: a misread file would be off by far more than 1e-3 px. In mrcal's
    // camera frame its CAHVOR projection equals ours to 1e-13 px (and tests/camera_reference.rs
    // holds 90 of its projections to 1e-8 px); reading a file, mrcal stores the pose as a
    // Rodrigues vector and its inverse, which costs it ~1e-11 rad here and up to ~1e-10 near
    // a rotation of π (measured: it reads C.x = 1.6 back as 1.6000000001036165), i.e. up to
    // ~2e-7 px.
    let tilt = nalgebra::UnitQuaternion::from_euler_angles(0.1, -0.2, 0.05);
    let gentle = teachless::camera::Cahvor {
        c: Vector3::new(0.1, -0.2, -1.0),
        a: tilt * Vector3::z(),
        h: tilt * Vector3::new(812.0, 0.0, 322.4),
        v: tilt * Vector3::new(0.0, 809.5, 236.8),
        o: tilt * (nalgebra::UnitQuaternion::from_euler_angles(0.005, 0.0, 0.0) * Vector3::z()),
        r: Vector3::new(0.0, -0.15, 0.03),
    };
    check_with_mrcal(python, &gentle, 1e-6);
    check_with_mrcal(python, &common::scene_camera(), 1e-6);
}

fn check_with_mrcal(python: &str, truth: &teachless::camera::Cahvor, tolerance_px: f64) {
    let dir = tmpdir("mrcal");
    let path = dir.join("cam.cahvor");
    CameraModelFile::new(*truth, Some((640, 480)))
        .write(&path, "for mrcal")
        .unwrap();
    let pts = common::points_in_view(truth, 30, 9, (0.8, 1.6));
    let csv: String = pts
        .iter()
        .map(|p| format!("{},{},{}\n", p.x, p.y, p.z))
        .collect();
    let script = format!(
        "import mrcal, numpy as np, sys\n\
         m = mrcal.cameramodel('{}')\n\
         p = np.loadtxt(sys.stdin, delimiter=',', ndmin=2)\n\
         q = mrcal.project(mrcal.transform_point_rt(m.extrinsics_rt_fromref(), p), *m.intrinsics())\n\
         np.savetxt(sys.stdout, q, fmt='%.17g', delimiter=',')\n",
        path.display()
    );
    let mut child = std::process::Command::new(python)
        .args(["-c", &script])
        .stdin(std::process::Stdio::piped())
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    use std::io::Write;
    child
        .stdin
        .take()
        .unwrap()
        .write_all(csv.as_bytes())
        .unwrap();
    let out = child.wait_with_output().unwrap();
    assert!(
        out.status.success(),
        "mrcal failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8(out.stdout).unwrap();
    let mut worst = 0.0f64;
    for (p, line) in pts.iter().zip(text.lines()) {
        let v: Vec<f64> = line.split(',').map(|x| x.parse().unwrap()).collect();
        let ours = truth.project(p).unwrap();
        worst = worst.max((ours.x - v[0]).abs().max((ours.y - v[1]).abs()));
    }
    assert_eq!(text.lines().count(), pts.len());
    assert!(worst < tolerance_px, "mrcal disagrees by {worst:e} px");
}
