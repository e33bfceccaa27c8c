//! CAHVOR projection against references no one on this project wrote.
//!
//! - JPL/mrcal public test vectors (their source: tests/reference/README.md): mrcal's
//!   `test/test-cahvor.c` (a raw CAHVOR model) and `test/test-projections.py` (mrcal's
//!   LENSMODEL_CAHVOR intrinsics layout).
//! - 90 projections recorded from Debian's python3-mrcal 2.2 by
//!   `tests/reference/make_mrcal_vectors.py` (random skew-free models, with poses and r0 ≠ 0).
//! - OpenCV's radial model, written out from its documentation, which CAHVOR equals when
//!   `O = A` and `r0 = 0` (k1 = r1, k2 = r2).

use crate::common;

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector2, Vector3};
use teachless::camera::{Cahv, Cahvor, Intrinsics, Pinhole};

fn cahvor_from_mrcal(intr: &[f64], cam_from_ref: Isometry3<f64>) -> Cahvor {
    let (fx, fy, cx, cy, alpha, beta) = (intr[0], intr[1], intr[2], intr[3], intr[4], intr[5]);
    let pin = Pinhole {
        k: Intrinsics { fx, fy, cx, cy },
        camera_from_world: cam_from_ref,
    };
    let mut m = Cahvor::from(pin.to_cahv());
    let o_cam = Vector3::new(
        alpha.sin() * beta.cos(),
        beta.sin(),
        alpha.cos() * beta.cos(),
    );
    m.o = cam_from_ref.rotation.inverse() * o_cam;
    m.r = Vector3::new(intr[6], intr[7], intr[8]);
    m
}

#[test]
fn mrcal_test_cahvor_c_vector() {
    let m = Cahvor {
        c: Vector3::zeros(),
        a: Vector3::new(0.0, 0.0, 1.0),
        h: Vector3::new(11.0, 0.0, 23.0),
        v: Vector3::new(0.0, 13.0, 7.0),
        o: Vector3::new(0.1, 0.2, 0.9).normalize(),
        r: Vector3::new(7.0, 8.0, 2.0),
    };
    let uv = m.project(&Vector3::new(12.0, 13.0, 99.0)).unwrap();
    assert!((uv.x - 25.0171915432).abs() < 1e-8, "u = {}", uv.x);
    assert!((uv.y - 1.4333061115).abs() < 1e-8, "v = {}", uv.y);
}

#[test]
fn mrcal_test_projections_vectors() {
    let intr = [
        4842.918, 4842.771, 1970.528, 1085.302, -0.001, 0.002, -0.637, -0.002, 0.016,
    ];
    let m = cahvor_from_mrcal(&intr, Isometry3::identity());
    for (p, want) in [
        (
            Vector3::new(1.0, 2.0, 10.0),
            Vector2::new(2143.17840406, 1442.93419919),
        ),
        (
            Vector3::new(-1.1, 0.3, 1.0),
            Vector2::new(-92.63813066, 1653.09646897),
        ),
    ] {
        let uv = m.project(&p).unwrap();
        assert!((uv - want).amax() < 1e-8, "{p:?}: {uv:?} vs {want:?}");
    }
}

#[test]
fn recorded_mrcal_projections() {
    let text = include_str!("reference/mrcal_cahvor_vectors.csv");
    let rows = teachless::table::parse_table(
        text,
        "mrcal_cahvor_vectors.csv".as_ref(),
        20,
        20,
        &[
            "fx", "fy", "cx", "cy", "alpha", "beta", "r0", "r1", "r2", "rx", "ry", "rz", "tx",
            "ty", "tz", "x", "y", "z", "u", "v",
        ],
    )
    .unwrap();
    assert_eq!(rows.len(), 90);
    let mut worst = 0.0f64;
    for r in &rows {
        let rot = UnitQuaternion::from_scaled_axis(Vector3::new(r[9], r[10], r[11]));
        let pose = Isometry3::from_parts(Translation3::new(r[12], r[13], r[14]), rot);
        let m = cahvor_from_mrcal(&r[0..9], pose);
        let uv = m.project(&Vector3::new(r[15], r[16], r[17])).unwrap();
        worst = worst.max((uv - Vector2::new(r[18], r[19])).amax());
    }
    assert!(worst < 1e-8, "worst difference to mrcal: {worst:e} px");
}

#[test]
fn equals_opencv_radial_model_when_o_is_a() {
    let (fx, fy, cx, cy, k1, k2) = (810.0, 805.0, 321.0, 243.0, -0.15, 0.03);
    let pin = Pinhole {
        k: Intrinsics { fx, fy, cx, cy },
        camera_from_world: Isometry3::identity(),
    };
    let mut m = Cahvor::from(pin.to_cahv());
    m.r = Vector3::new(0.0, k1, k2);
    for p in [
        Vector3::new(0.3, -0.2, 1.1),
        Vector3::new(-0.4, 0.3, 0.9),
        Vector3::new(0.01, 0.02, 2.0),
    ] {
        // OpenCV: x' = X/Z, r² = x'² + y'², x'' = x'(1 + k1 r² + k2 r⁴), u = fx x'' + cx.
        let (x, y) = (p.x / p.z, p.y / p.z);
        let r2 = x * x + y * y;
        let s = 1.0 + k1 * r2 + k2 * r2 * r2;
        let want = Vector2::new(fx * x * s + cx, fy * y * s + cy);
        let uv = m.project(&p).unwrap();
        assert!((uv - want).amax() < 1e-9, "{uv:?} vs {want:?}");
    }
}

#[test]
fn cahv_is_cahvor_without_distortion() {
    let m = common::scene_camera();
    let lin: Cahv = m.cahv();
    let m0 = Cahvor::from(lin);
    for p in common::points_in_view(&m, 50, 1, (0.8, 1.6)) {
        let a = lin.project(&p).unwrap();
        let b = m0.project(&p).unwrap();
        assert!((a - b).amax() < 1e-12);
    }
}

#[test]
fn behind_the_camera_is_an_error() {
    let m = common::scene_camera();
    let behind = m.c - 0.5 * m.a;
    assert!(m.project(&behind).is_none());
    let e = m.project_checked(&behind, 7).unwrap_err();
    assert!(e.to_string().contains("point 7"), "{e}");
}
