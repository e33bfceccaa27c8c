//! The shipped camera example (`scenes/camera_example/`), which the README's quick start fits.
//!
//! The files are made by `make_example` below from fixed seeds: a stereo pair like the default
//! scene's (true CAHVOR with r1 = −0.15, r2 = 0.03), 200 preplan points per camera with
//! 0.2 px Gaussian noise, and 20 stereo pixel pairs of known points. This test checks that the
//! shipped files are exactly what the generator makes; to rewrite them after a deliberate
//! change, run `TEACHLESS_REGENERATE=1 cargo test --release camera_example::`.
//! These are golden files made by our own code: beside that check, an independent one has
//! Debian's python3-mrcal read the shipped `*_true.cahvor` and project the shipped points — its
//! pixels must sit from the shipped ones by the 0.2 px noise the generator added, and no more.

use crate::common;

use std::path::{Path, PathBuf};

use nalgebra::Vector3;
use teachless::camera::{Cahvor, CameraModelFile};

fn example_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/camera_example")
}

fn cameras() -> [Cahvor; 2] {
    [
        common::scene_camera_at(Vector3::new(1.6, 0.0, 1.1)),
        common::scene_camera_at(Vector3::new(1.6, 0.15, 1.1)),
    ]
}

fn make_example() -> Vec<(String, String)> {
    let mut files = Vec::new();
    let cams = cameras();
    for (name, cam, seed) in [("left", &cams[0], 100), ("right", &cams[1], 200)] {
        let pts = common::points_in_view(cam, 200, seed, (0.8, 1.6));
        let obs = common::observe(cam, &pts, 0.2, seed + 1);
        let mut csv = String::from("x,y,z,u,v\n");
        for o in &obs {
            csv += &format!(
                "{},{},{},{},{}\n",
                o.point.x, o.point.y, o.point.z, o.uv.x, o.uv.y
            );
        }
        files.push((format!("{name}_preplan.csv"), csv));
        files.push((
            format!("{name}_true.cahvor"),
            CameraModelFile::new(*cam, Some((640, 480))).to_text(&format!(
                "teachless example: the TRUE {name} camera (made by tests/camera_example.rs)"
            )),
        ));
    }
    let mut pixels = String::from("u1,v1,u2,v2\n");
    let mut truth = String::from("x,y,z\n");
    for p in common::points_in_view(&cams[0], 60, 300, (1.0, 1.4))
        .into_iter()
        .filter(|p| cams[1].project(p).is_some())
        .take(20)
    {
        let (a, b) = (cams[0].project(&p).unwrap(), cams[1].project(&p).unwrap());
        pixels += &format!("{},{},{},{}\n", a.x, a.y, b.x, b.y);
        truth += &format!("{},{},{}\n", p.x, p.y, p.z);
    }
    files.push(("stereo_pixels.csv".into(), pixels));
    files.push(("stereo_points_true.csv".into(), truth));
    files
}

#[test]
fn shipped_example_is_what_the_generator_makes() {
    let dir = example_dir();
    common::check_shipped(&dir, &make_example());
}

/// The golden files checked by someone else's code: mrcal reads each shipped true model and
/// projects the shipped preplan points; the shipped pixels differ from mrcal's by the
/// generator's noise (0.2 px σ per coordinate over 200 points: the RMS lies in 0.17–0.23 px
/// with near certainty), so a wrong model, point or pixel in the files shows.
#[test]
fn shipped_example_agrees_with_mrcal() {
    if !common::python_module("mrcal", "python3-mrcal") {
        return;
    }
    for cam in ["left", "right"] {
        let dir = example_dir();
        let script = format!(
            "import mrcal, numpy as np\n\
             m = mrcal.cameramodel('{}')\n\
             d = np.loadtxt('{}', delimiter=',', skiprows=1, ndmin=2)\n\
             q = mrcal.project(mrcal.transform_point_rt(m.extrinsics_rt_fromref(), d[:, :3]), *m.intrinsics())\n\
             e = q - d[:, 3:5]\n\
             print(len(d), np.sqrt(np.mean(e * e)))\n",
            dir.join(format!("{cam}_true.cahvor")).display(),
            dir.join(format!("{cam}_preplan.csv")).display()
        );
        let text = common::run_python(&script);
        let v: Vec<f64> = text
            .split_whitespace()
            .map(|x| x.parse().unwrap())
            .collect();
        assert_eq!(v[0], 200.0, "{cam}: {text}");
        assert!((0.17..0.23).contains(&v[1]), "{cam}: noise RMS {} px", v[1]);
    }
}
