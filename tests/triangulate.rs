//! Stereo / multi-camera triangulation (paper eq 5) and the fixture frame from three cues
//! (paper IV-C), against synthetic truth.

use crate::common;

use nalgebra::{Isometry3, Point3, Vector2, Vector3};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use teachless::camera::{triangulate, Cahvor};
use teachless::fixture_frame::fixture_frame_from_cues;
use teachless::Error;

/// A stereo pair like the default scene's: 150 mm baseline, slight toe-in.
fn stereo() -> [Cahvor; 2] {
    [
        common::scene_camera_at(Vector3::new(1.6, 0.0, 1.1)),
        common::scene_camera_at(Vector3::new(1.6, 0.15, 1.1)),
    ]
}

#[test]
fn exact_images_give_the_exact_point() {
    let cams = stereo();
    for p in common::points_in_view(&cams[0], 100, 1, (0.9, 1.5)) {
        let Some(uv1) = cams[1].project(&p) else {
            continue;
        };
        let uvs = [cams[0].project(&p).unwrap(), uv1];
        let t = triangulate(&cams, &uvs).unwrap();
        assert!((t.point - p).norm() < 1e-9, "{:?} vs {p:?}", t.point);
        assert!(t.residuals_px.iter().all(|r| r.norm() < 1e-6));
    }
}

#[test]
fn three_cameras_and_noise_match_the_predicted_covariance() {
    let cams = [
        stereo()[0],
        stereo()[1],
        common::scene_camera_at(Vector3::new(1.2, -0.7, 1.3)),
    ];
    let p = Vector3::new(0.5, 0.02, 0.31);
    let sigma = 0.2;
    let noise = Normal::new(0.0, sigma).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let mut errs = Vec::new();
    let mut cov = None;
    for _ in 0..400 {
        let uvs: Vec<Vector2<f64>> = cams
            .iter()
            .map(|c| {
                c.project(&p).unwrap()
                    + Vector2::new(noise.sample(&mut rng), noise.sample(&mut rng))
            })
            .collect();
        let t = triangulate(&cams, &uvs).unwrap();
        errs.push(t.point - p);
        cov.get_or_insert(t.covariance_m2_per_px2 * sigma * sigma);
    }
    let emp = errs
        .iter()
        .map(|e| e * e.transpose())
        .sum::<nalgebra::Matrix3<f64>>()
        / errs.len() as f64;
    let pred = cov.unwrap();
    let ratio = emp.trace() / pred.trace();
    assert!(
        (0.8..1.25).contains(&ratio),
        "empirical/predicted variance = {ratio}"
    );
}

#[test]
fn bad_input_is_an_error() {
    let cams = stereo();
    let uv = Vector2::new(320.0, 240.0);
    assert!(matches!(
        triangulate(&cams[..1], &[uv]),
        Err(Error::Triangulation(_))
    ));
    assert!(matches!(
        triangulate(&cams, &[uv]),
        Err(Error::InvalidArgument { .. })
    ));
    assert!(matches!(
        triangulate(&cams, &[uv, Vector2::new(f64::NAN, 1.0)]),
        Err(Error::NotFinite { .. })
    ));
    // The same camera twice: parallel rays.
    assert!(triangulate(&[cams[0], cams[0]], &[uv, uv]).is_err());
    // Pixels that are not images of one point (a mismatched pair, or rays that diverge): either
    // an error or a large residual that the caller sees, never a quiet point.
    for (a, b) in [(620.0, 20.0), (20.0, 620.0)] {
        match triangulate(&cams, &[Vector2::new(a, 240.0), Vector2::new(b, 240.0)]) {
            Err(_) => {}
            Ok(t) => {
                let worst = t.residuals_px.iter().map(|r| r.norm()).fold(0.0, f64::max);
                assert!(worst > 5.0, "{a},{b}: residual {worst} px");
            }
        }
    }
}

fn cues_pf() -> [Vector3<f64>; 3] {
    // A scalene layout (m, in PF): origin cue, x-axis cue, third cue with z > 0.
    [
        Vector3::new(0.0, 0.0, 0.0),
        Vector3::new(0.30, 0.0, 0.0),
        Vector3::new(0.08, 0.0, 0.17),
    ]
}

#[test]
fn fixture_frame_recovers_a_known_pose_whatever_the_cue_order() {
    let bf_from_pf = Isometry3::new(
        Vector3::new(0.55, -0.05, 0.21),
        Vector3::new(0.05, -0.1, 0.6),
    );
    let pf = cues_pf();
    let bf: Vec<Vector3<f64>> = pf
        .iter()
        .map(|p| (bf_from_pf * Point3::from(*p)).coords)
        .collect();
    for order in [[0, 1, 2], [2, 0, 1], [1, 2, 0], [2, 1, 0]] {
        let cues = [bf[order[0]], bf[order[1]], bf[order[2]]];
        let f = fixture_frame_from_cues(&cues, 0.005).unwrap();
        let d = f.bf_from_pf.inverse() * bf_from_pf;
        assert!(
            d.translation.vector.norm() < 1e-12 && d.rotation.angle() < 1e-12,
            "order {order:?}: {d:?}"
        );
        // every cue lies in the plane Y_f = 0
        for c in &cues {
            assert!((f.bf_from_pf.inverse() * Point3::from(*c)).y.abs() < 1e-12);
        }
    }
}

#[test]
fn triangulated_cues_give_the_fixture_within_noise() {
    let cams = stereo();
    let bf_from_pf = Isometry3::new(Vector3::new(0.42, -0.12, 0.22), Vector3::new(0.0, 0.0, 0.3));
    let cues: Vec<Vector3<f64>> = cues_pf()
        .iter()
        .map(|p| (bf_from_pf * Point3::from(*p)).coords)
        .collect();
    let tri: Vec<Vector3<f64>> = cues
        .iter()
        .map(|p| {
            triangulate(
                &cams,
                &[cams[0].project(p).unwrap(), cams[1].project(p).unwrap()],
            )
            .unwrap()
            .point
        })
        .collect();
    let f = fixture_frame_from_cues(&[tri[0], tri[1], tri[2]], 0.005).unwrap();
    let d = f.bf_from_pf.inverse() * bf_from_pf;
    assert!(d.translation.vector.norm() < 1e-9);
}

#[test]
fn ambiguous_or_degenerate_cues_are_errors() {
    let iso = [
        Vector3::new(0.0, 0.0, 0.0),
        Vector3::new(0.3, 0.0, 0.0),
        Vector3::new(0.15, 0.0, 0.2),
    ];
    assert!(matches!(
        fixture_frame_from_cues(&iso, 0.005),
        Err(Error::DegeneratePoints { .. })
    ));
    let line = [
        Vector3::new(0.0, 0.0, 0.0),
        Vector3::new(0.3, 0.0, 0.0),
        Vector3::new(0.1, 0.0, 0.0),
    ];
    assert!(fixture_frame_from_cues(&line, 0.005).is_err());
    let nan = [
        Vector3::new(f64::NAN, 0.0, 0.0),
        Vector3::new(0.3, 0.0, 0.0),
        Vector3::new(0.1, 0.0, 0.1),
    ];
    assert!(matches!(
        fixture_frame_from_cues(&nan, 0.005),
        Err(Error::NotFinite { .. })
    ));
}
