//! The weighted CAHVOR fit (paper eq 4): recovery of known models, accuracy under noise, the
//! covariance against a Monte Carlo spread, weights, the nominal-K start (eqs 6–7), and errors.
//! Truth is a synthetic camera like the default scene's (tests/common).

use crate::common;

use nalgebra::{Isometry3, Vector2, Vector3};
use teachless::camera::{
    fit_cahvor, fit_cahvor_from_dlt, fit_extrinsics, initial_cahvor_from_nominal, Cahvor,
    FitOptions, FitStatus, Intrinsics, Observation, Pinhole,
};
use teachless::Error;

#[test]
fn recovers_a_known_model_from_noise_free_data_from_a_dlt_start() {
    let truth = common::scene_camera();
    let pts = common::points_in_view(&truth, 120, 10, (0.8, 1.6));
    let obs = common::observe(&truth, &pts, 0.0, 0);
    let fit = fit_cahvor_from_dlt(&obs, &FitOptions::default()).unwrap();
    assert_eq!(fit.status, FitStatus::Converged);
    assert!(fit.rms_px < 1e-6, "rms {}", fit.rms_px);
    let held_out = common::points_in_view(&truth, 500, 11, (0.7, 1.8));
    let err = common::rms_between(&fit.model, &truth, &held_out);
    assert!(err < 1e-6, "held-out error {err} px");
    assert!(
        (fit.model.c - truth.c).norm() < 1e-6,
        "C off by {} m",
        (fit.model.c - truth.c).norm()
    );
    assert!((fit.model.a.norm() - 1.0).abs() < 1e-12 && (fit.model.o.norm() - 1.0).abs() < 1e-12);
}

#[test]
fn noisy_fit_is_accurate_on_held_out_points() {
    let truth = common::scene_camera();
    let pts = common::points_in_view(&truth, 300, 20, (0.8, 1.6));
    let obs = common::observe(&truth, &pts, 0.2, 21);
    let fit = fit_cahvor_from_dlt(&obs, &FitOptions::default()).unwrap();
    // The residual RMS (2-D length) of 0.2 px per-coordinate noise is ~0.28 px.
    assert!((0.24..0.32).contains(&fit.rms_px), "rms {}", fit.rms_px);
    let held_out = common::points_in_view(&truth, 1000, 22, (0.8, 1.6));
    let err = common::rms_between(&fit.model, &truth, &held_out);
    assert!(err < 0.08, "held-out error {err} px");
    assert_eq!(fit.residuals_px.len(), 300);
}

#[test]
fn warm_start_converges_in_few_iterations() {
    let truth = common::scene_camera();
    let pts = common::points_in_view(&truth, 200, 30, (0.8, 1.6));
    let obs = common::observe(&truth, &pts, 0.2, 31);
    let cold = fit_cahvor_from_dlt(&obs, &FitOptions::default()).unwrap();
    // One more sample, as after a teach move: refit from the previous model.
    let mut more = obs.clone();
    let extra = common::points_in_view(&truth, 1, 32, (1.0, 1.1));
    more.extend(common::observe(&truth, &extra, 0.2, 33));
    let warm = fit_cahvor(&more, &cold.model, &FitOptions::default()).unwrap();
    assert!(
        warm.iterations <= cold.iterations,
        "{} vs {}",
        warm.iterations,
        cold.iterations
    );
    assert!(
        warm.iterations <= 6,
        "warm start took {} iterations",
        warm.iterations
    );
    assert!(common::rms_between(&warm.model, &cold.model, &pts) < 0.02);
}

#[test]
fn covariance_predicts_the_monte_carlo_spread() {
    let truth = common::scene_camera();
    let pts = common::points_in_view(&truth, 200, 40, (0.8, 1.6));
    let sigma = 0.3;
    let mut cx = Vec::new();
    let mut hs = Vec::new();
    let mut predicted = None;
    for trial in 0..40 {
        let obs = common::observe(&truth, &pts, sigma, 1000 + trial);
        let fit = fit_cahvor(&obs, &truth, &FitOptions::default()).unwrap();
        cx.push(fit.model.c.x);
        hs.push(fit.model.cahv().internal().hs);
        if predicted.is_none() {
            predicted = Some(fit.covariance);
            assert_eq!(fit.covariance_rank, fit.free_parameters);
            // held r0: zero row and column
            assert_eq!(fit.covariance[(15, 15)], 0.0);
        }
    }
    let var = |x: &[f64]| {
        let m = x.iter().sum::<f64>() / x.len() as f64;
        x.iter().map(|v| (v - m).powi(2)).sum::<f64>() / (x.len() - 1) as f64
    };
    let s = predicted.unwrap();
    let ratio = var(&cx) / s[(0, 0)];
    // 40 samples: the sample variance is within a factor ~1.6 of the truth at 99 %.
    assert!((0.5..2.0).contains(&ratio), "var(Cx) / predicted = {ratio}");
    assert!(var(&hs) > 0.0);
}

#[test]
fn zero_weight_ignores_a_sample_and_uniform_scaling_changes_nothing() {
    let truth = common::scene_camera();
    let pts = common::points_in_view(&truth, 80, 50, (0.8, 1.6));
    let obs = common::observe(&truth, &pts, 0.2, 51);
    let base = fit_cahvor(&obs, &truth, &FitOptions::default()).unwrap();
    let mut with_garbage = obs.clone();
    with_garbage.push(Observation {
        point: pts[0],
        uv: Vector2::new(10.0, 10.0),
        weight: 0.0,
    });
    let g = fit_cahvor(&with_garbage, &truth, &FitOptions::default()).unwrap();
    assert!(common::rms_between(&g.model, &base.model, &pts) < 1e-6);
    let scaled: Vec<Observation> = obs
        .iter()
        .map(|o| Observation { weight: 7.0, ..*o })
        .collect();
    let s = fit_cahvor(&scaled, &truth, &FitOptions::default()).unwrap();
    assert!(common::rms_between(&s.model, &base.model, &pts) < 1e-6);
}

#[test]
fn weights_make_the_model_best_where_they_are_high() {
    // A truth the fitted model cannot represent exactly (r0 differs from the held value and
    // the scene has a mild extra distortion): the weighted fit must trade global error for
    // local error near the heavily weighted region, as the paper's teach loop intends.
    let truth = common::scene_camera();
    let pts = common::points_in_view(&truth, 300, 60, (0.8, 1.6));
    let target = truth.unproject(&Vector2::new(500.0, 380.0)).at(1.2);
    let warp = |p: &Vector3<f64>| {
        let uv = truth.project(p).unwrap();
        let d = uv - Vector2::new(320.0, 240.0);
        uv + 1.5e-6 * d * d.norm_squared() // extra radial term CAHVOR's r2 cannot absorb
    };
    let make = |weighted: bool| -> Vec<Observation> {
        pts.iter()
            .map(|p| Observation {
                point: *p,
                uv: warp(p),
                weight: if weighted {
                    1.0 + 100.0 * (-(p - target).norm_squared() / (2.0 * 0.05f64.powi(2))).exp()
                } else {
                    1.0
                },
            })
            .collect()
    };
    let plain = fit_cahvor(&make(false), &truth, &FitOptions::default()).unwrap();
    let weighted = fit_cahvor(&make(true), &truth, &FitOptions::default()).unwrap();
    // Held-out points within 3 cm of the target.
    let near: Vec<Vector3<f64>> = (0..200)
        .map(|i| {
            let f = i as f64;
            target
                + 0.03 * Vector3::new((0.37 * f).sin(), (0.91 * f).cos(), (1.73 * f).sin())
                    / 3f64.sqrt()
        })
        .collect();
    let err = |m: &Cahvor| {
        (near
            .iter()
            .map(|p| (m.project(p).unwrap() - warp(p)).norm_squared())
            .sum::<f64>()
            / near.len() as f64)
            .sqrt()
    };
    let (e_plain, e_weighted) = (err(&plain.model), err(&weighted.model));
    assert!(
        e_weighted < 0.5 * e_plain,
        "near the target: weighted {e_weighted} px vs plain {e_plain} px"
    );
}

#[test]
fn nominal_intrinsics_and_extrinsic_fit_start_the_full_fit() {
    let truth = common::scene_camera();
    let pts = common::points_in_view(&truth, 200, 70, (0.8, 1.6));
    let obs = common::observe(&truth, &pts, 0.2, 71);
    // Nominal K off by 2 % in focal and 10 px in the principal point; pose guess off by ~1°, 10 mm.
    let true_pin = Pinhole::from_cahv(&truth.cahv()).unwrap();
    let k = Intrinsics {
        fx: true_pin.k.fx * 1.02,
        fy: true_pin.k.fy * 1.02,
        cx: true_pin.k.cx + 10.0,
        cy: true_pin.k.cy - 8.0,
    };
    let guess = Isometry3::new(
        Vector3::new(0.01, -0.005, 0.004),
        Vector3::new(0.012, -0.01, 0.008),
    ) * true_pin.camera_from_world;
    let ext = fit_extrinsics(&k, &obs, Some(guess)).unwrap();
    assert!(ext.rms_px < 15.0, "extrinsic rms {}", ext.rms_px);
    let ext_dlt = fit_extrinsics(&k, &obs, None).unwrap();
    assert!(
        (ext_dlt.rms_px - ext.rms_px).abs() < 1e-3,
        "{} vs {}",
        ext_dlt.rms_px,
        ext.rms_px
    );
    let start = initial_cahvor_from_nominal(&k, &obs, Some(guess)).unwrap();
    let fit = fit_cahvor(&obs, &start, &FitOptions::default()).unwrap();
    let held_out = common::points_in_view(&truth, 1000, 72, (0.8, 1.6));
    assert!(common::rms_between(&fit.model, &truth, &held_out) < 0.08);
}

#[test]
fn bad_input_is_a_clear_error() {
    let truth = common::scene_camera();
    let pts = common::points_in_view(&truth, 50, 80, (0.8, 1.6));
    let obs = common::observe(&truth, &pts, 0.2, 81);
    let opts = FitOptions::default();

    match fit_cahvor_from_dlt(&obs[..5], &opts) {
        Err(Error::TooFewPoints {
            needed: 8, got: 5, ..
        }) => {}
        other => panic!("{other:?}"),
    }

    let mut nan = obs.clone();
    nan[3].uv.x = f64::NAN;
    let e = fit_cahvor_from_dlt(&nan, &opts).unwrap_err();
    assert!(
        matches!(e, Error::NotFinite { .. }) && e.to_string().contains("observation 3 u"),
        "{e}"
    );

    let mut inf = obs.clone();
    inf[4].point.z = f64::INFINITY;
    assert!(matches!(
        fit_cahvor(&inf, &truth, &opts),
        Err(Error::NotFinite { .. })
    ));

    // Coplanar 3-D points (all on one plane): the DLT is degenerate.
    let plane: Vec<Observation> = (0..40)
        .map(|i| {
            let p = Vector3::new(
                0.3 + 0.01 * (i % 7) as f64,
                -0.1 + 0.013 * (i / 7) as f64,
                0.25,
            );
            Observation::new(p, truth.project(&p).unwrap())
        })
        .collect();
    let e = fit_cahvor_from_dlt(&plane, &opts).unwrap_err();
    assert!(matches!(e, Error::DegeneratePoints { .. }), "{e}");
    assert!(e.to_string().contains("coplanar"), "{e}");

    // A point behind the starting camera.
    let mut behind = obs.clone();
    behind[2].point = truth.c - 0.3 * truth.a;
    let e = fit_cahvor(&behind, &truth, &opts).unwrap_err();
    assert!(matches!(e, Error::BehindCamera { index: 2, .. }), "{e}");

    // Pixels that no camera could produce: the fit diverges, with a reason.
    let garbage: Vec<Observation> = obs
        .iter()
        .enumerate()
        .map(|(i, o)| {
            Observation::new(
                o.point,
                Vector2::new(((i * 7919) % 640) as f64, ((i * 104729) % 480) as f64),
            )
        })
        .collect();
    let e = fit_cahvor(&garbage, &truth, &opts).unwrap_err();
    assert!(matches!(e, Error::FitDiverged { .. }), "{e}");

    // A negative weight.
    let mut neg = obs.clone();
    neg[0].weight = -1.0;
    assert!(matches!(
        fit_cahvor(&neg, &truth, &opts),
        Err(Error::InvalidArgument { .. })
    ));

    // An invalid starting model.
    let mut bad = truth;
    bad.a = Vector3::zeros();
    assert!(fit_cahvor(&obs, &bad, &opts).is_err());
}

#[test]
fn r0_can_be_fitted_and_cahv_alone_can_be_fitted() {
    // r0 free: noise-free data from a truth with r0 ≠ 0 and O ≠ A, started from the truth
    // with r0 = 0. Its near-degeneracy with Hs, Vs means the model, not r0 itself, is the
    // well-determined quantity: held-out agreement is what we require.
    let mut truth = common::scene_camera();
    truth.r[0] = 0.01;
    let pts = common::points_in_view(&truth, 200, 90, (0.8, 1.6));
    let obs = common::observe(&truth, &pts, 0.0, 0);
    let mut start = truth;
    start.r[0] = 0.0;
    let options = FitOptions {
        hold_r0: false,
        ..FitOptions::default()
    };
    let fit = fit_cahvor(&obs, &start, &options).unwrap();
    assert_eq!(fit.free_parameters, 16);
    let held_out = common::points_in_view(&truth, 500, 91, (0.8, 1.6));
    assert!(common::rms_between(&fit.model, &truth, &held_out) < 1e-4);

    // Distortion off: a linear camera is recovered exactly, O and R untouched.
    let lin = Cahvor::from(truth.cahv());
    let obs = common::observe(&lin, &pts, 0.0, 0);
    let mut start = lin;
    start.c += Vector3::new(0.01, -0.01, 0.005);
    let options = FitOptions {
        distortion: false,
        ..FitOptions::default()
    };
    let fit = fit_cahvor(&obs, &start, &options).unwrap();
    assert_eq!(fit.free_parameters, 11);
    assert!(fit.rms_px < 1e-6, "rms {}", fit.rms_px);
    assert_eq!(fit.model.r, Vector3::zeros());
}

/// An under-determined fit is refused with the count it needs (6 points gave "Converged",
/// RMS 0 and a covariance of 1e-25, and 2.1 px against all 200 points), and a NaN RMS limit is
/// an error — reproductions from the hostile-input review.
#[test]
fn an_under_determined_fit_is_refused_with_the_count_needed() {
    let truth = common::scene_camera();
    let pts = common::points_in_view(&truth, 200, 3, (0.8, 1.6));
    let obs = common::observe(&truth, &pts, 0.2, 4);
    // Two equations per point, more than the free parameters: 15 (CAHVOR, r0 held) need 8
    // points, 16 (r0 free) 9, 11 (CAHV) 6.
    for (options, needed) in [
        (FitOptions::default(), 8),
        (
            FitOptions {
                hold_r0: false,
                ..FitOptions::default()
            },
            9,
        ),
        (
            FitOptions {
                distortion: false,
                ..FitOptions::default()
            },
            6,
        ),
    ] {
        match fit_cahvor(&obs[..needed - 1], &truth, &options) {
            Err(Error::TooFewPoints { needed: n, got, .. }) => {
                assert_eq!((n, got), (needed, needed - 1))
            }
            other => panic!("expected too few points, got {other:?}"),
        }
        assert!(fit_cahvor(&obs[..needed], &truth, &options).is_ok());
    }
    let nan = FitOptions {
        max_rms_px: f64::NAN,
        ..FitOptions::default()
    };
    let e = fit_cahvor(&obs, &truth, &nan).unwrap_err().to_string();
    assert!(e.contains("max_rms_px"), "{e}");
}
