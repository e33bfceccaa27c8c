//! The `teachless camera` command line on the shipped example: formats, precision, errors.

use crate::common;

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_teachless"))
}

fn example(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("scenes/camera_example")
        .join(name)
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("teachless-cli-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d.join(name)
}

fn run(cmd: &mut Command) -> Output {
    cmd.output().unwrap()
}

/// Output rows (the CLI prints no header).
fn rows(text: &str) -> Vec<Vec<f64>> {
    text.lines()
        .map(|l| l.split(',').map(|x| x.parse().unwrap()).collect())
        .collect()
}

#[test]
fn fit_then_project_then_triangulate() {
    let left = tmp("left.cahvor");
    let right = tmp("sub/right.cahvor");
    for (csv, out) in [("left_preplan.csv", &left), ("right_preplan.csv", &right)] {
        let o = run(bin()
            .args(["camera", "fit", "--points"])
            .arg(example(csv))
            .arg("--out")
            .arg(out)
            .args(["--dimensions", "640", "480"]));
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let text = String::from_utf8(o.stdout).unwrap();
        assert!(
            text.starts_with("rms_px=0.2") && text.contains("iterations="),
            "{text}"
        );
    }
    let model = std::fs::read_to_string(&left).unwrap();
    assert!(model.contains("Dimensions = 640 480"));

    // Project the true points with the fitted models, compare with the true models.
    let pts = tmp("pts.csv");
    std::fs::write(
        &pts,
        std::fs::read_to_string(example("stereo_points_true.csv")).unwrap(),
    )
    .unwrap();
    let fitted = run(bin()
        .args(["camera", "project", "--model"])
        .arg(&left)
        .arg("--points")
        .arg(&pts));
    let truth = run(bin()
        .args(["camera", "project", "--model"])
        .arg(example("left_true.cahvor"))
        .arg("--points")
        .arg(&pts));
    assert!(fitted.status.success() && truth.status.success());
    let (f, t) = (
        rows(&String::from_utf8(fitted.stdout).unwrap()),
        rows(&String::from_utf8(truth.stdout).unwrap()),
    );
    assert_eq!(f.len(), 20);
    let rms = (f
        .iter()
        .zip(&t)
        .map(|(a, b)| (a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2))
        .sum::<f64>()
        / 20.0)
        .sqrt();
    assert!(rms < 0.1, "fitted vs true: {rms} px");

    // Triangulate exact pixels with the true models: the true points to full precision.
    let o = run(bin()
        .args(["camera", "triangulate", "--model"])
        .arg(example("left_true.cahvor"))
        .arg("--model")
        .arg(example("right_true.cahvor"))
        .arg("--points")
        .arg(example("stereo_pixels.csv")));
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let got = rows(&String::from_utf8(o.stdout).unwrap());
    let want =
        teachless::table::read_table(&example("stereo_points_true.csv"), 3, 3, &["x", "y", "z"])
            .unwrap();
    assert_eq!(got.len(), want.len());
    for (g, w) in got.iter().zip(&want) {
        for k in 0..3 {
            assert!((g[k] - w[k]).abs() < 1e-9, "{g:?} vs {w:?}");
        }
    }
}

#[test]
fn project_prints_full_precision() {
    let pts = tmp("one.csv");
    std::fs::write(&pts, "0.5,0.01,0.3\n").unwrap();
    let o = run(bin()
        .args(["camera", "project", "--model"])
        .arg(example("left_true.cahvor"))
        .arg("--points")
        .arg(&pts));
    let text = String::from_utf8(o.stdout).unwrap();
    let line = text.lines().next().unwrap();
    for field in line.split(',') {
        let digits = field.chars().filter(|c| c.is_ascii_digit()).count();
        assert!(digits >= 12, "`{field}` has {digits} digits");
    }
}

#[test]
fn errors_name_the_file_and_line_and_exit_non_zero() {
    let bad = tmp("bad.csv");
    std::fs::write(&bad, "x,y,z\n0.5,0.0,0.3\n0.5,zero,0.3\n").unwrap();
    let o = run(bin()
        .args(["camera", "project", "--model"])
        .arg(example("left_true.cahvor"))
        .arg("--points")
        .arg(&bad));
    common::assert_fails_with(&o, "bad.csv:3: `zero` is not a number");

    // A point behind the camera.
    let behind = tmp("behind.csv");
    std::fs::write(&behind, "0.5,0.0,0.3\n3.0,0.0,2.0\n").unwrap();
    let o = run(bin()
        .args(["camera", "project", "--model"])
        .arg(example("left_true.cahvor"))
        .arg("--points")
        .arg(&behind));
    common::assert_fails_with(&o, "data row 2");
    common::assert_fails_with(&o, "behind the camera");

    // Too few points to fit.
    let few = tmp("few.csv");
    std::fs::write(&few, "0,0,1,1,1\n0,1,1,2,2\n").unwrap();
    let o = run(bin()
        .args(["camera", "fit", "--points"])
        .arg(&few)
        .arg("--out")
        .arg(tmp("x.cahvor")));
    common::assert_fails_with(&o, "needs at least 8 points, got 2");
    assert!(!tmp("x.cahvor").exists(), "no output file on failure");

    // Missing model file; wrong column count for two cameras.
    let o = run(bin()
        .args([
            "camera",
            "project",
            "--model",
            "/nonexistent.cahvor",
            "--points",
        ])
        .arg(&bad));
    common::assert_fails_with(&o, "/nonexistent.cahvor");
    // The operating system's reason, said once (it was repeated as the error's cause).
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(err.matches("os error 2").count(), 1, "{err}");
    let o = triangulate(&bad);
    // Another command's header is not this one's.
    common::assert_fails_with(&o, "bad.csv:1: `x` is not a number");
    common::assert_fails_with(&o, "a header would be `u1,v1,u2,v2`");
    let rows3 = tmp("rows3.csv");
    std::fs::write(&rows3, "u1,v1,u2,v2\n0.5,0.0,0.3\n").unwrap();
    let o = triangulate(&rows3);
    common::assert_fails_with(&o, "rows3.csv:2: expected 4 columns");
}

#[test]
fn robot_fk_and_ik_formats_and_errors() {
    let o = run(bin().args(["robot", "fk", "--joints", "0,0,0,0,0,0"]));
    assert!(o.status.success());
    let v: Vec<f64> = String::from_utf8(o.stdout)
        .unwrap()
        .trim()
        .split(',')
        .map(|x| x.parse().unwrap())
        .collect();
    // tool0 at zero joints: (0.515, 0, 0.712) m, the flange rotated 90° about y.
    let want = [0.515, 0.0, 0.712, 0.5f64.sqrt(), 0.0, 0.5f64.sqrt(), 0.0];
    assert!(
        v.iter().zip(&want).all(|(a, b)| (a - b).abs() < 1e-12),
        "{v:?}"
    );

    // IK of an FK pose, nearest first to the joints that made it.
    let joints = "10,-20,30,40,50,60";
    let fk = run(bin().args(["robot", "fk", "--joints", joints, "--frame", "tool_tip"]));
    let pose = String::from_utf8(fk.stdout).unwrap().trim().to_string();
    let ik = run(bin().args([
        "robot", "ik", "--pose", &pose, "--frame", "tool_tip", "--near", joints,
    ]));
    assert!(
        ik.status.success(),
        "{}",
        String::from_utf8_lossy(&ik.stderr)
    );
    let text = String::from_utf8(ik.stdout).unwrap();
    let first: Vec<f64> = text
        .lines()
        .next()
        .unwrap()
        .split(',')
        .map(|x| x.parse().unwrap())
        .collect();
    assert!(
        first
            .iter()
            .zip([10.0, -20.0, 30.0, 40.0, 50.0, 60.0])
            .all(|(a, b)| (a - b).abs() < 1e-6),
        "{first:?}"
    );
    assert!(
        text.lines().count() >= 2,
        "several solutions expected:\n{text}"
    );

    let o = run(bin().args(["robot", "ik", "--pose", "1.5,0,0.7,1,0,0,0"]));
    common::assert_fails_with(&o, "out of the arm's reach");
    let o = run(bin().args(["robot", "fk", "--joints", "0,200,0,0,0,0"]));
    common::assert_fails_with(&o, "joint_2");
    let o = run(bin().args(["robot", "fk", "--joints", "0,1,2"]));
    common::assert_fails_with(&o, "6 comma-separated");
    let o = run(bin().args(["robot", "ik", "--pose", "0.5,0,0.5,2,0,0,0"]));
    common::assert_fails_with(&o, "norm");
    let o = run(bin().args([
        "robot",
        "fk",
        "--joints",
        "0,0,0,0,0,0",
        "--urdf",
        "/nonexistent.urdf",
    ]));
    common::assert_fails_with(&o, "/nonexistent.urdf");
}

/// CSV that is not what it looks like is an error naming the row (reproductions from the
/// hostile-input review): a typo in the first row was taken for a header and the row dropped;
/// a single row with `;`, a trailing comma or quotes gave exit 0 and no output.
#[test]
fn csv_rows_that_are_not_numbers_are_errors_never_headers() {
    for (name, text, want) in [
        (
            "typo",
            "0.6,O.02,0.33\n0.5,0.0,0.3\n",
            "typo.csv:1: `O.02` is not a number",
        ),
        (
            "semicolons",
            "0.6;0.02;0.33\n",
            "semicolons.csv:1: `0.6;0.02;0.33` is not a number",
        ),
        (
            "trailing",
            "0.6,0.02,0.33,\n",
            "trailing.csv:1: an empty field",
        ),
        (
            "quotes",
            "\"0.6\",\"0.02\",\"0.33\"\n",
            "quotes.csv:1: `\"0.6\"` is not a number",
        ),
        (
            "wrongheader",
            "a,b,c\n0.5,0.0,0.3\n",
            "a header would be `x,y,z`",
        ),
        ("onlyheader", "x,y,z\n", "no data rows"),
    ] {
        let p = tmp(&format!("{name}.csv"));
        std::fs::write(&p, text).unwrap();
        let o = project(&p);
        common::assert_fails_with(&o, want);
        assert!(o.stdout.is_empty(), "{name}: printed {:?}", o.stdout);
    }
    // The header is the expected names, in any case.
    let p = tmp("header.csv");
    std::fs::write(&p, "X,Y,Z\n0.5,0.0,0.3\n").unwrap();
    let o = project(&p);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(String::from_utf8_lossy(&o.stdout).lines().count(), 1);
}

/// `camera fit --dimensions 0 0` is an error, and nothing is written.
#[test]
fn a_fit_with_zero_dimensions_is_refused() {
    let out = tmp("zero.cahvor");
    let o = run(bin()
        .args(["camera", "fit", "--points"])
        .arg(example("left_preplan.csv"))
        .arg("--out")
        .arg(&out)
        .args(["--dimensions", "0", "0"]));
    common::assert_fails_with(&o, "--dimensions 0 0");
    assert!(!out.exists());
    let o = run(bin()
        .args(["camera", "fit", "--points"])
        .arg(example("left_preplan.csv"))
        .arg("--out")
        .arg(&out)
        .args(["--max-rms-px", "nan"]));
    common::assert_fails_with(&o, "max_rms_px");
    assert!(!out.exists());
}

/// `camera project` of `points` through the example's left camera.
fn project(points: &Path) -> Output {
    run(bin()
        .args(["camera", "project", "--model"])
        .arg(example("left_true.cahvor"))
        .arg("--points")
        .arg(points))
}

/// `camera triangulate` of `points` through the example's two cameras.
fn triangulate(points: &Path) -> Output {
    run(bin()
        .args(["camera", "triangulate", "--model"])
        .arg(example("left_true.cahvor"))
        .arg("--model")
        .arg(example("right_true.cahvor"))
        .arg("--points")
        .arg(points))
}

/// `camera project`: a point in front of the camera that the model has no image of (O 80°
/// from A) was reported "behind the camera", after the rows before it were printed. Now the
/// message says why, and a bad row prints no row at all.
#[test]
fn project_says_why_a_point_has_no_image_and_prints_nothing_then() {
    let text = std::fs::read_to_string(example("left_true.cahvor")).unwrap();
    let a = [-8.087360843031886e-1, 0.0, -5.881716976750461e-1];
    let (c80, s80) = (80f64.to_radians().cos(), 80f64.to_radians().sin());
    let o = [c80 * a[0], s80, c80 * a[2]];
    let tilted: String = text
        .lines()
        .map(|l| {
            if l.starts_with("O =") {
                format!("O = {:e} {:e} {:e}\n", o[0], o[1], o[2])
            } else {
                format!("{l}\n")
            }
        })
        .collect();
    let model = tmp("tilted-o.cahvor");
    std::fs::write(&model, tilted).unwrap();
    // C + A − y: in front along A, behind along O.
    let p = [1.6 + a[0], -1.0, 1.1 + a[2]];
    let pts = tmp("in-front.csv");
    let good = "0.6408602495183506,0.027658563812547568,0.3386185604705725";
    std::fs::write(&pts, format!("x,y,z\n{good}\n{},{},{}\n", p[0], p[1], p[2])).unwrap();
    let out = run(bin()
        .args(["camera", "project", "--model"])
        .arg(&model)
        .arg("--points")
        .arg(&pts));
    common::assert_fails_with(&out, "data row 2");
    common::assert_fails_with(&out, "in front of the camera but outside");
    common::assert_fails_with(&out, "80.0° from A");
    assert!(
        out.stdout.is_empty(),
        "{}",
        String::from_utf8_lossy(&out.stdout)
    );
    // Behind the camera is still said so, and nothing printed either.
    let behind = tmp("behind.csv");
    std::fs::write(&behind, format!("x,y,z\n{good}\n1.6,0,1.1\n")).unwrap();
    let out = project(&behind);
    common::assert_fails_with(&out, "behind the camera");
    assert!(out.stdout.is_empty());
}

/// `camera triangulate` with one model twice (a zero baseline) said "singular normal
/// equations"; `camera fit` on pixels of points behind the camera (reflected through its
/// centre) said "left-handed image frame".
#[test]
fn a_shared_centre_and_points_behind_the_camera_are_said_so() {
    let pts = tmp("shared.csv");
    std::fs::write(&pts, "u1,v1,u2,v2\n320,240,330,240\n").unwrap();
    let out = run(bin()
        .args(["camera", "triangulate", "--model"])
        .arg(example("left_true.cahvor"))
        .arg("--model")
        .arg(example("left_true.cahvor"))
        .arg("--points")
        .arg(&pts));
    common::assert_fails_with(&out, "share their centre");
    let text = std::fs::read_to_string(example("left_preplan.csv")).unwrap();
    let c = [1.6, 0.0, 1.1];
    let reflected: String = text
        .lines()
        .enumerate()
        .map(|(i, l)| {
            if i == 0 {
                return format!("{l}\n");
            }
            let v: Vec<f64> = l.split(',').map(|x| x.parse().unwrap()).collect();
            format!(
                "{},{},{},{},{}\n",
                2.0 * c[0] - v[0],
                2.0 * c[1] - v[1],
                2.0 * c[2] - v[2],
                v[3],
                v[4]
            )
        })
        .collect();
    let behind = tmp("reflected.csv");
    std::fs::write(&behind, reflected).unwrap();
    let out_model = tmp("reflected.cahvor");
    let out = run(bin()
        .args(["camera", "fit", "--points"])
        .arg(&behind)
        .arg("--out")
        .arg(&out_model));
    common::assert_fails_with(&out, "behind the camera");
    assert!(!out_model.exists());
}

/// `camera fit` on points 2 mm thick over a metre (nearly coplanar) "Converged" at 0.27 px
/// RMS and was 5.7 px off over the volume; 0.5 mm thick it stopped at its evaluation limit,
/// 194 px off, and still exited 0. Both are refused; the example's full volume still fits.
#[test]
fn a_fit_on_nearly_coplanar_points_is_refused() {
    let text = std::fs::read_to_string(example("left_preplan.csv")).unwrap();
    for (thickness_m, refused) in [(0.002, true), (0.0005, true), (0.2, false)] {
        // The example's points squashed onto z = 0.4 m ± thickness, seen by its true camera.
        let xyz: String = text
            .lines()
            .skip(1)
            .enumerate()
            .map(|(i, l)| {
                let v: Vec<f64> = l.split(',').map(|x| x.parse().unwrap()).collect();
                let z = 0.4 + thickness_m * ((i * 7919 % 200) as f64 / 100.0 - 1.0);
                format!("{},{},{z}\n", v[0], v[1])
            })
            .collect();
        let pts = tmp("squashed-xyz.csv");
        std::fs::write(&pts, format!("x,y,z\n{xyz}")).unwrap();
        let uv = project(&pts);
        assert!(
            uv.status.success(),
            "{}",
            String::from_utf8_lossy(&uv.stderr)
        );
        let rows: String = xyz
            .lines()
            .zip(String::from_utf8(uv.stdout).unwrap().lines())
            .map(|(p, q)| format!("{p},{q}\n"))
            .collect();
        let obs = tmp("squashed.csv");
        std::fs::write(&obs, format!("x,y,z,u,v\n{rows}")).unwrap();
        let model = tmp("squashed.cahvor");
        let _ = std::fs::remove_file(&model);
        let out = run(bin()
            .args(["camera", "fit", "--points"])
            .arg(&obs)
            .arg("--out")
            .arg(&model));
        if refused {
            common::assert_fails_with(&out, "nearly coplanar");
            common::assert_fails_with(&out, "at least 5 % needed");
            assert!(!model.exists());
        } else {
            assert!(
                out.status.success(),
                "{}",
                String::from_utf8_lossy(&out.stderr)
            );
        }
    }
}
