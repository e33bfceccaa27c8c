//! Camera models other tools read exactly: the skew-free fit (`camera fit --no-skew`), the
//! skew report, and `camera convert` to and from mrcal's `.cameramodel`, OpenCV's FileStorage
//! YAML and ROS `camera_info`, checked against the real tools: Debian's python3-mrcal
//! (`mrcal.cameramodel`, `mrcal.project`) and python3-opencv (`cv2.FileStorage`,
//! `cv2.projectPoints`), which `.ci/run` installs, and PyYAML for the ROS file. The tools
//! also write the files read back here, so our readers are checked against their writers.

use crate::common;

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use nalgebra::{Rotation3, Vector2, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use teachless::camera::{skew_rad, Cahvor, CameraModelFile};

fn teachless(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_teachless"))
        .args(args)
        .output()
        .unwrap()
}

/// `teachless camera convert --model MODEL --to TO --out OUT EXTRA...`.
fn convert_to(model: &Path, to: &str, out: &Path, extra: &[&str]) -> Output {
    let mut args = vec![
        "camera",
        "convert",
        "--model",
        model.to_str().unwrap(),
        "--to",
        to,
        "--out",
        out.to_str().unwrap(),
    ];
    args.extend_from_slice(extra);
    teachless(&args)
}

/// `teachless camera convert --from KIND --model MODEL --out OUT`.
fn convert_from(kind: &str, model: &Path, out: &Path) -> Output {
    teachless(&[
        "camera",
        "convert",
        "--from",
        kind,
        "--model",
        model.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ])
}

fn ok(out: &Output) -> String {
    assert!(
        out.status.success(),
        "teachless failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout.clone()).unwrap()
}

fn tmpdir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("teachless-interop-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// The number after `key=` in a printed line.
fn field(line: &str, key: &str) -> f64 {
    let start = line
        .find(&format!("{key}="))
        .unwrap_or_else(|| panic!("no {key}= in {line}"))
        + key.len()
        + 1;
    line[start..]
        .split_whitespace()
        .next()
        .unwrap()
        .parse()
        .unwrap()
}

/// A camera like a cell's: looking at the work volume from about 1.3 m, focal lengths 700–950
/// px, principal point within 15 px of the centre, distortion r1 in −0.2..0, r2 in 0..0.05, O
/// tilted `o_tilt_rad` from A, the image axes `skew` rad from orthogonal; from `seed`.
fn camera(seed: u64, o_tilt_rad: f64, skew: f64) -> Cahvor {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let eye = Vector3::new(
        rng.random_range(1.2..1.7),
        rng.random_range(-0.3..0.3),
        rng.random_range(0.8..1.3),
    );
    let mut m = common::scene_camera_at(eye);
    let int = m.cahv().internal();
    let hp = (m.h - int.hc * m.a) / int.hs;
    let vp = (m.v - int.vc * m.a) / int.vs;
    let roll = Rotation3::from_axis_angle(
        &nalgebra::Unit::new_normalize(m.a),
        rng.random_range(-0.1..0.1),
    );
    let (hp, vp) = (roll * hp, roll * vp);
    let hp_skewed = (hp + skew * vp).normalize();
    let (fx, fy) = (
        rng.random_range(700.0..950.0),
        rng.random_range(700.0..950.0),
    );
    let (cx, cy) = (
        320.0 + rng.random_range(-15.0..15.0),
        240.0 + rng.random_range(-15.0..15.0),
    );
    m.h = fx * hp_skewed + cx * m.a;
    m.v = fy * vp + cy * m.a;
    let phi: f64 = rng.random_range(0.0..std::f64::consts::TAU);
    m.o = (m.a + o_tilt_rad * (phi.cos() * hp + phi.sin() * vp)).normalize();
    m.r = Vector3::new(
        0.0,
        rng.random_range(-0.2..0.0),
        rng.random_range(0.0..0.05),
    );
    m
}

fn write_csv(path: &Path, points: &[Vector3<f64>]) {
    let csv: String = points
        .iter()
        .map(|p| format!("{:?},{:?},{:?}\n", p.x, p.y, p.z))
        .collect();
    std::fs::write(path, csv).unwrap();
}

/// `reader`'s projections of `points` (BF, m) through the model file `model`:
/// - `mrcal`: `mrcal.cameramodel(model)` (a `.cahvor` or a `.cameramodel`), `mrcal.project`;
/// - `cv2`: `cv2.FileStorage(model)` and `cv2.projectPoints` with its `rvec`, `tvec`,
///   `camera_matrix` and `distortion_coefficients`.
fn project_with(reader: &str, model: &Path, points: &[Vector3<f64>]) -> Vec<Vector2<f64>> {
    let csv = model.with_extension("points.csv");
    write_csv(&csv, points);
    let body = match reader {
        "mrcal" => format!(
            "import mrcal\n\
             m = mrcal.cameramodel({model:?})\n\
             q = mrcal.project(mrcal.transform_point_rt(m.extrinsics_rt_fromref(), p), *m.intrinsics())\n",
            model = model.display().to_string()
        ),
        "cv2" => format!(
            "import cv2\n\
             fs = cv2.FileStorage({model:?}, cv2.FILE_STORAGE_READ)\n\
             assert fs.isOpened()\n\
             m = lambda k: fs.getNode(k).mat()\n\
             q, _ = cv2.projectPoints(p.reshape(-1, 1, 3), m('rvec'), m('tvec'), m('camera_matrix'), m('distortion_coefficients'))\n\
             q = q.reshape(-1, 2)\n",
            model = model.display().to_string()
        ),
        other => panic!("no reader {other}"),
    };
    let script = format!(
        "import numpy as np, sys\n\
         p = np.loadtxt({csv:?}, delimiter=',', ndmin=2)\n\
         {body}\
         np.savetxt(sys.stdout, q, fmt='%.17g', delimiter=',')\n",
        csv = csv.display().to_string()
    );
    let text = common::run_python(&script);
    let q: Vec<Vector2<f64>> = text
        .lines()
        .map(|l| {
            let v: Vec<f64> = l.split(',').map(|x| x.parse().unwrap()).collect();
            Vector2::new(v[0], v[1])
        })
        .collect();
    assert_eq!(q.len(), points.len());
    q
}

/// The largest distance (px) between `model`'s projections and `other`'s.
fn worst(model: &Cahvor, points: &[Vector3<f64>], other: &[Vector2<f64>]) -> f64 {
    points
        .iter()
        .zip(other)
        .map(|(p, q)| (model.project(p).unwrap() - q).norm())
        .fold(0.0, f64::max)
}

/// Points seen anywhere in a 640×480 image (corners included) at 0.8–1.6 m.
fn points_over_image(m: &Cahvor, n: usize, seed: u64) -> Vec<Vector3<f64>> {
    points_over_image_at(m, n, seed, (0.8, 1.6))
}

/// Points seen anywhere in a 640×480 image at `depth_m` along their rays.
fn points_over_image_at(m: &Cahvor, n: usize, seed: u64, depth_m: (f64, f64)) -> Vec<Vector3<f64>> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    (0..n)
        .map(|_| {
            let uv = Vector2::new(rng.random_range(0.0..639.0), rng.random_range(0.0..479.0));
            m.unproject(&uv).at(rng.random_range(depth_m.0..depth_m.1))
        })
        .collect()
}

fn have_tools() -> bool {
    common::python_module("mrcal", "python3-mrcal")
        && common::python_module("cv2", "python3-opencv")
        && common::python_module("yaml", "python3-yaml")
}

/// The must-show: `camera fit --no-skew` recovers hidden models (0.2 px noise, 300
/// points) to < 0.08 px held-out RMS, with image axes orthogonal to the arithmetic, and mrcal
/// reads the `.cahvor` it writes within 1e-6 px of our projection. The free fit of the same
/// points has a skew (measured 3e-5–2e-4 rad here) and says what it costs.
///
/// Measured: held-out RMS 0.02–0.05 px; mrcal within 4e-7 px (its reading of a `.cahvor` turns
/// the pose into a Rodrigues vector near π and back: tests/cahvor_file.rs).
#[test]
fn the_skew_free_fit_recovers_hidden_models_and_mrcal_reads_it_exactly() {
    if !have_tools() {
        return;
    }
    let dir = tmpdir("noskew");
    for seed in 0..4u64 {
        let truth = camera(100 + seed, 0.004, 0.0);
        assert!(skew_rad(&truth).abs() < 1e-12);
        let pts = common::points_in_view(&truth, 300, 200 + seed, (0.8, 1.6));
        let obs = common::observe(&truth, &pts, 0.2, 300 + seed);
        let csv = dir.join(format!("obs{seed}.csv"));
        let rows: String = obs
            .iter()
            .map(|o| {
                format!(
                    "{:?},{:?},{:?},{:?},{:?}\n",
                    o.point.x, o.point.y, o.point.z, o.uv.x, o.uv.y
                )
            })
            .collect();
        std::fs::write(&csv, rows).unwrap();
        let out = dir.join(format!("ns{seed}.cahvor"));
        let line = ok(&teachless(&[
            "camera",
            "fit",
            "--points",
            csv.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--dimensions",
            "640",
            "480",
            "--no-skew",
        ]));
        assert_eq!(field(&line, "skew_reader_max_px"), 0.0, "{line}");
        let file = CameraModelFile::read(&out).unwrap();
        assert!(
            skew_rad(&file.model).abs() < 1e-12,
            "{}",
            skew_rad(&file.model)
        );
        let text = std::fs::read_to_string(&out).unwrap();
        assert!(text.contains("# skew-free"), "{text}");
        let held_out = common::points_in_view(&truth, 1000, 400 + seed, (0.8, 1.6));
        let err = common::rms_between(&file.model, &truth, &held_out);
        eprintln!("seed {seed}: no-skew held-out RMS {err:.4} px");
        assert!(err < 0.08, "held-out RMS {err} px");
        let mrcal = project_with("mrcal", &out, &held_out);
        let off = worst(&file.model, &held_out, &mrcal);
        eprintln!("seed {seed}: mrcal reads the .cahvor within {off:.2e} px");
        assert!(off < 1e-6, "mrcal is {off} px from us");

        // The free fit of the same points: some skew, reported and warned about.
        let free = dir.join(format!("free{seed}.cahvor"));
        let fit = teachless(&[
            "camera",
            "fit",
            "--points",
            csv.to_str().unwrap(),
            "--out",
            free.to_str().unwrap(),
            "--dimensions",
            "640",
            "480",
        ]);
        let line = ok(&fit);
        let skew = field(&line, "skew_rad");
        let cost = field(&line, "skew_reader_max_px");
        eprintln!("seed {seed}: free fit skew {skew:.2e} rad, {cost:.4} px");
        // Measured 1.2e-5–1.5e-4 rad (the README's "a few 1e-5 rad").
        assert!(
            skew.abs() > 5e-6 && skew.abs() < 3e-4 && cost > 0.0,
            "{line}"
        );
        let text = std::fs::read_to_string(&free).unwrap();
        assert!(
            text.contains(&format!("off by up to {cost:.3} px")),
            "{text}"
        );
        // What we print for mrcal's reading of the skewed .cahvor is what mrcal does: its
        // projections of points over the image at 0.5–2 m (where the figure is computed) are
        // off by no more than the printed figure, and by at least 80 % of it (measured 89–91 %).
        // It is 8–10 times what an orthogonalising reader is off by (the README's "about ten
        // times"): asked at least 5.
        let mrcal_printed = field(&line, "mrcal_cahvor_max_px");
        assert!(
            mrcal_printed > 5.0 * cost,
            "mrcal {mrcal_printed} px, orthogonalised {cost}"
        );
        let fitted = CameraModelFile::read(&free).unwrap().model;
        let far = points_over_image_at(&fitted, 400, 600 + seed, (0.5, 2.0));
        let off = worst(&fitted, &far, &project_with("mrcal", &free, &far));
        eprintln!("seed {seed}: mrcal reads the skewed .cahvor {off:.4} px off, printed {mrcal_printed:.4}");
        assert!(
            off <= mrcal_printed * 1.05 + 1e-6 && off >= 0.8 * mrcal_printed,
            "mrcal {off} px, printed {mrcal_printed}"
        );
        if cost > 0.01 {
            assert!(String::from_utf8_lossy(&fit.stderr).contains("warning: skew"));
        }

        // The fitted (skewed, O ≠ A) model to OpenCV: cv2.projectPoints confirms the printed
        // residual.
        let yaml = dir.join(format!("free{seed}.yaml"));
        let line = ok(&convert_to(&free, "opencv", &yaml, &[]));
        let printed = field(&line, "residual_max_px");
        let fitted = CameraModelFile::read(&free).unwrap().model;
        let pts = points_over_image(&fitted, 300, 500 + seed);
        let off = worst(&fitted, &pts, &project_with("cv2", &yaml, &pts));
        eprintln!(
            "seed {seed}: fitted model to OpenCV: cv2 off {off:.2e} px, printed {printed:.2e}"
        );
        assert!(
            off < printed * 1.05 + 1e-6,
            "cv2 {off} px, printed {printed}"
        );
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// Every file `camera convert --to` writes is read by the real tool as we project, within the
/// residual the conversion prints (exact where it says so):
/// - `.cameramodel` by mrcal: exact (1e-6 px) without skew; with skew, within the printed
///   cost of dropping it;
/// - OpenCV YAML by `cv2.FileStorage` and `cv2.projectPoints`: exact for O = A without skew,
///   otherwise within the printed `residual_max_px` (measured over a 10 px grid; random
///   points between its nodes are allowed 5 % more, and 1e-6 px of arithmetic);
/// - ROS `camera_info` by PyYAML: the same numbers as the OpenCV file, in ROS's layout.
#[test]
fn mrcal_and_opencv_read_every_converted_file_within_the_printed_residual() {
    if !have_tools() {
        return;
    }
    let dir = tmpdir("convert");
    let cases = [
        ("exact", camera(1, 0.0, 0.0), true),
        ("tilted_o", camera(2, 0.005, 0.0), false),
        ("skewed", camera(3, 0.003, 8e-5), false),
    ];
    for (name, m, exact) in cases {
        let model = dir.join(format!("{name}.cahvor"));
        CameraModelFile::new(m, Some((640, 480)))
            .write(&model, name)
            .unwrap();
        let pts = points_over_image(&m, 400, 7);
        let convert = |to: &str, extra: &[&str]| {
            let out = dir.join(format!("{name}.{to}{}", extra.len()));
            let line = ok(&convert_to(&model, to, &out, extra));
            (out, line)
        };

        let (cm, line) = convert("cameramodel", &[]);
        let printed = field(&line, "residual_max_px");
        let off = worst(&m, &pts, &project_with("mrcal", &cm, &pts));
        eprintln!("{name}: mrcal .cameramodel off {off:.2e} px, printed {printed:.2e}");
        if name == "skewed" {
            assert!(printed > 1e-3, "{line}");
        } else {
            assert!(line.contains("exact=true"), "{line}");
        }
        assert!(
            off < printed * 1.05 + 1e-6,
            "mrcal {off} px, printed {printed}"
        );

        let (cv, line) = convert("opencv", &[]);
        let printed = field(&line, "residual_max_px");
        let rms = field(&line, "residual_rms_px");
        assert_eq!(line.contains("exact=true"), exact, "{line}");
        let text = std::fs::read_to_string(&cv).unwrap();
        assert!(
            text.contains(&format!("residual_max_px={printed:.3e}")),
            "the file's comment holds the residual: {text}"
        );
        let off = worst(&m, &pts, &project_with("cv2", &cv, &pts));
        eprintln!("{name}: cv2 off {off:.2e} px, printed max {printed:.2e} rms {rms:.2e}");
        assert!(
            off < printed * 1.05 + 1e-6,
            "cv2 {off} px, printed {printed}"
        );
        if !exact {
            // A fit, and a useful one: measured 7.5e-3 (O tilted) and 1.9e-2 px (skewed).
            assert!(printed > 1e-6 && printed < 0.04, "{line}");
        }

        let (cv8, line8) = convert("opencv", &["--distortion", "rational_polynomial"]);
        let printed8 = field(&line8, "residual_max_px");
        let off8 = worst(&m, &pts, &project_with("cv2", &cv8, &pts));
        assert!(
            off8 < printed8 * 1.05 + 1e-6,
            "cv2 {off8} px, printed {printed8}"
        );
        assert!(
            field(&line8, "residual_rms_px") <= rms * 1.001 + 1e-9,
            "{line8} vs {line}"
        );

        // ROS: the OpenCV file's numbers in camera_info's layout.
        let (ros, _) = convert("ros", &[]);
        let check = common::run_python(&format!(
            "import yaml, cv2, numpy as np\n\
             r = yaml.safe_load(open({ros:?}))\n\
             fs = cv2.FileStorage({cv:?}, cv2.FILE_STORAGE_READ)\n\
             K = fs.getNode('camera_matrix').mat(); D = fs.getNode('distortion_coefficients').mat()\n\
             assert r['distortion_model'] == 'plumb_bob', r['distortion_model']\n\
             assert (r['image_width'], r['image_height']) == (640, 480)\n\
             assert np.array_equal(np.array(r['camera_matrix']['data']).reshape(3, 3), K)\n\
             assert np.array_equal(np.array(r['distortion_coefficients']['data']), D.ravel())\n\
             P = np.array(r['projection_matrix']['data']).reshape(3, 4)\n\
             assert np.array_equal(P[:, :3], K) and not P[:, 3].any()\n\
             assert np.array_equal(np.array(r['rectification_matrix']['data']), np.eye(3).ravel())\n\
             print('ok')\n",
            ros = ros.display().to_string(),
            cv = cv.display().to_string()
        ));
        assert_eq!(check.trim(), "ok");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// Round trips are exact where exactness is claimed: a model with `O = A` and no skew goes to
/// OpenCV and back, and any skew-free model to `.cameramodel` and back, projecting the same to
/// 1e-9 px (with `r0 = 0`, the same 18 numbers to 1e-12); a fitted model with `O ≠ A` comes
/// back within the two conversions' printed residuals.
#[test]
fn round_trips_are_exact_where_claimed() {
    let dir = tmpdir("roundtrip");
    let trip = |name: &str, m: &Cahvor, to: &str, from: &str| -> (Cahvor, f64) {
        let model = dir.join(format!("{name}.cahvor"));
        CameraModelFile::new(*m, Some((640, 480)))
            .write(&model, name)
            .unwrap();
        let mid = dir.join(format!("{name}.{to}"));
        let back = dir.join(format!("{name}.back.cahvor"));
        let l1 = ok(&convert_to(&model, to, &mid, &[]));
        let l2 = ok(&convert_from(from, &mid, &back));
        let printed = field(&l1, "residual_max_px") + field(&l2, "residual_max_px");
        (CameraModelFile::read(&back).unwrap().model, printed)
    };
    for r0 in [0.0, 0.02] {
        let mut m = camera(11, 0.0, 0.0);
        m.r[0] = r0;
        let pts = points_over_image(&m, 300, 12);
        for (to, from) in [("opencv", "opencv"), ("cameramodel", "cameramodel")] {
            let (back, printed) = trip(&format!("exact{r0}{to}"), &m, to, from);
            let off = worst(
                &m,
                &pts,
                &pts.iter()
                    .map(|p| back.project(p).unwrap())
                    .collect::<Vec<_>>(),
            );
            assert!(printed < 1e-9, "{to}: printed {printed}");
            assert!(off < 1e-9, "{to} r0 {r0}: {off} px");
            if r0 == 0.0 || to == "cameramodel" {
                let d = (back.to_params() - m.to_params()).amax();
                assert!(
                    d < 1e-12 * m.to_params().amax(),
                    "{to}: parameters differ by {d}"
                );
            }
        }
    }
    // A skew-free model with O ≠ A: exact through mrcal, within the residuals through OpenCV.
    let m = camera(13, 0.005, 0.0);
    let pts = points_over_image(&m, 300, 14);
    let (back, printed) = trip("tilted_cm", &m, "cameramodel", "cameramodel");
    assert!(printed < 1e-9);
    assert!((back.to_params() - m.to_params()).amax() < 1e-12 * m.to_params().amax());
    let (back, printed) = trip("tilted_cv", &m, "opencv", "opencv");
    let projected: Vec<Vector2<f64>> = pts.iter().map(|p| back.project(p).unwrap()).collect();
    let off = worst(&m, &pts, &projected);
    eprintln!("O ≠ A through OpenCV and back: {off:.2e} px (printed {printed:.2e})");
    assert!(
        printed > 1e-6 && off < printed * 1.05 + 1e-6,
        "{off} vs {printed}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// Files the tools write themselves are read: OpenCV's FileStorage with a full plumb_bob
/// calibration (`p1, p2, k3` too, so a CAHVOR fit within the printed residual) and one with
/// only the camera matrix and distortion (a checkerboard calibration's `K`: no pose, said so);
/// mrcal's own `.cameramodel` writer, for LENSMODEL_CAHVOR (exact) and LENSMODEL_OPENCV8.
#[test]
fn files_written_by_opencv_and_mrcal_are_read() {
    if !have_tools() {
        return;
    }
    let dir = tmpdir("foreign");
    let d = dir.display().to_string();
    common::run_python(&format!(
        "import cv2, numpy as np, mrcal\n\
         fs = cv2.FileStorage('{d}/full.yaml', cv2.FILE_STORAGE_WRITE)\n\
         fs.write('image_width', 640); fs.write('image_height', 480)\n\
         fs.write('camera_matrix', np.array([[805.0, 0, 318.5], [0, 803.0, 242.25], [0, 0, 1]]))\n\
         fs.write('distortion_coefficients', np.array([[-0.16, 0.035, 4e-4, -3e-4, -0.004]]))\n\
         fs.write('rvec', np.array([[2.2], [-0.9], [0.3]])); fs.write('tvec', np.array([[0.05], [-0.1], [1.6]]))\n\
         fs.release()\n\
         fs = cv2.FileStorage('{d}/k_only.yaml', cv2.FILE_STORAGE_WRITE)\n\
         fs.write('image_width', 640); fs.write('image_height', 480)\n\
         fs.write('camera_matrix', np.array([[805.0, 0, 318.5], [0, 803.0, 242.25], [0, 0, 1]]))\n\
         fs.write('distortion_coefficients', np.array([[-0.16, 0.035, 0, 0, 0]]))\n\
         fs.release()\n\
         rt = np.array([2.2, -0.9, 0.3, 0.05, -0.1, 1.6])\n\
         mrcal.cameramodel(intrinsics=('LENSMODEL_CAHVOR', np.array([805.0, 803.0, 318.5, 242.25, 0.004, -0.003, 0.0, -0.16, 0.035])),\n\
             imagersize=np.array([640, 480]), extrinsics_rt_fromref=rt).write('{d}/cahvor.cameramodel')\n\
         mrcal.cameramodel(intrinsics=('LENSMODEL_OPENCV8', np.array([805.0, 803.0, 318.5, 242.25, -0.16, 0.035, 4e-4, -3e-4, -0.004, 0.01, 0.002, 0.0])),\n\
             imagersize=np.array([640, 480]), extrinsics_rt_fromref=rt).write('{d}/opencv8.cameramodel')\n"
    ));
    let from = |name: &str, kind: &str| -> (Cahvor, String) {
        let out = dir.join(format!("{name}.cahvor"));
        let line = ok(&convert_from(kind, &dir.join(name), &out));
        (CameraModelFile::read(&out).unwrap().model, line)
    };
    for (name, kind, reader) in [
        ("full.yaml", "opencv", "cv2"),
        ("cahvor.cameramodel", "cameramodel", "mrcal"),
        ("opencv8.cameramodel", "cameramodel", "mrcal"),
    ] {
        let (m, line) = from(name, kind);
        let pts = points_over_image(&m, 300, 21);
        let theirs = project_with(reader, &dir.join(name), &pts);
        let off = worst(&m, &pts, &theirs);
        let printed = field(&line, "residual_max_px");
        eprintln!("{name}: {off:.2e} px from {reader}, printed {printed:.2e}");
        if name == "cahvor.cameramodel" {
            assert!(line.contains("exact=true") && off < 1e-6, "{line}: {off}");
        } else {
            // Measured 4.4e-3 (OpenCV's full plumb_bob) and 3.6e-3 px (OPENCV8).
            assert!(printed > 1e-6 && printed < 0.01, "{line}");
            assert!(off < printed * 1.05 + 1e-6, "{off} vs {line}");
        }
    }
    let (m, line) = from("k_only.yaml", "opencv");
    assert!(
        line.contains("exact=true") && line.contains("no rvec/tvec"),
        "{line}"
    );
    assert!((m.c.norm()) < 1e-15 && (m.a - Vector3::z()).norm() < 1e-15);
    let _ = std::fs::remove_dir_all(&dir);
}

/// Bad input is an error naming the file and what is wrong, and writes nothing.
#[test]
fn bad_input_is_named_and_writes_nothing() {
    let dir = tmpdir("bad");
    let out = dir.join("out.cahvor");
    let cases: [(&str, &str, &str, &str); 8] = [
        ("opencv", "nok.yaml", "%YAML:1.0\n---\nimage_width: 640\nimage_height: 480\n", "`camera_matrix` is missing"),
        (
            "opencv",
            "skew.yaml",
            "%YAML:1.0\nimage_width: 640\nimage_height: 480\ncamera_matrix: !!opencv-matrix\n   rows: 3\n   cols: 3\n   dt: d\n   data: [ 800., 2., 320., 0., 800., 240., 0., 0., 1. ]\ndistortion_coefficients: !!opencv-matrix\n   rows: 1\n   cols: 5\n   dt: d\n   data: [ 0., 0., 0., 0., 0. ]\n",
            "skew K[0][1] = 2",
        ),
        (
            "opencv",
            "nan.yaml",
            "image_width: 640\nimage_height: 480\ncamera_matrix:\n  rows: 3\n  cols: 3\n  data: [ 800, 0, 320, 0, .nan, 240, 0, 0, 1 ]\n",
            "`.nan` is not a finite number",
        ),
        (
            "opencv",
            "short.yaml",
            "image_width: 640\nimage_height: 480\ncamera_matrix:\n  rows: 3\n  cols: 3\n  data: [ 800, 0, 320, 0, 800,\n    240, 0, 0 ]\n",
            "3×3 but its data has 8 numbers",
        ),
        (
            "opencv",
            "six.yaml",
            "image_width: 640\nimage_height: 480\ncamera_matrix:\n  rows: 3\n  cols: 3\n  data: [ 800, 0, 320, 0, 800, 240, 0, 0, 1 ]\ndistortion_coefficients:\n  rows: 1\n  cols: 6\n  data: [ 0, 0, 0, 0, 0, 0 ]\n",
            "`distortion_coefficients` is 1×6",
        ),
        (
            "opencv",
            "halfpose.yaml",
            "image_width: 640\nimage_height: 480\ncamera_matrix:\n  rows: 3\n  cols: 3\n  data: [ 800, 0, 320, 0, 800, 240, 0, 0, 1 ]\ndistortion_coefficients:\n  rows: 1\n  cols: 5\n  data: [ 0, 0, 0, 0, 0 ]\nrvec:\n  rows: 3\n  cols: 1\n  data: [ 0, 0, 0 ]\n",
            "only one of `rvec` and `tvec`",
        ),
        (
            "cameramodel",
            "splined.cameramodel",
            "{ 'lensmodel': 'LENSMODEL_SPLINED_STEREOGRAPHIC_order=3_Nx=16_Ny=12_fov_x_deg=100', 'intrinsics': [1, 2], 'imagersize': [640, 480], }\n",
            "is not read",
        ),
        (
            "cameramodel",
            "short.cameramodel",
            "# a comment\n{ 'lensmodel': 'LENSMODEL_CAHVOR', 'intrinsics': [ 800, 800, 320, 240, 0, 0, 0, ], 'imagersize': [640, 480], }\n",
            "LENSMODEL_CAHVOR has 9 intrinsics; the file gives 7",
        ),
    ];
    for (kind, name, text, expect) in cases {
        let path = dir.join(name);
        std::fs::write(&path, text).unwrap();
        let o = convert_from(kind, &path, &out);
        common::assert_fails_with(&o, expect);
        common::assert_fails_with(&o, name);
        assert!(!out.exists(), "{name}: an output was written");
    }
    // A .cahvor without Dimensions needs --dimensions for OpenCV's image size.
    let model = dir.join("nodims.cahvor");
    CameraModelFile::new(camera(5, 0.0, 0.0), None)
        .write(&model, "no dimensions")
        .unwrap();
    let yaml = dir.join("nodims.yaml");
    let o = convert_to(&model, "opencv", &yaml, &[]);
    common::assert_fails_with(&o, "no `Dimensions`; give the image size with --dimensions");
    assert!(!yaml.exists());
    let o = convert_to(&model, "opencv", &yaml, &["--dimensions", "640", "480"]);
    assert!(ok(&o).contains("exact=true"));
    let _ = std::fs::remove_dir_all(&dir);
}
