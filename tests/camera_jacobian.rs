//! Analytic derivatives against central finite differences, and the inverse ray against the
//! projection.

use crate::common;

use nalgebra::{SVector, Vector2, Vector3};
use teachless::camera::{Cahv, Cahvor, Internal, Pinhole};

/// Central difference of `f` at `x` along coordinate `k` with step `h`.
fn central<F: Fn(&SVector<f64, 18>) -> Vector2<f64>>(
    f: F,
    x: &SVector<f64, 18>,
    k: usize,
    h: f64,
) -> Vector2<f64> {
    let mut xp = *x;
    let mut xm = *x;
    xp[k] += h;
    xm[k] -= h;
    (f(&xp) - f(&xm)) / (2.0 * h)
}

fn models() -> Vec<Cahvor> {
    let mut strong = common::scene_camera();
    strong.r = Vector3::new(0.02, -0.3, 0.08);
    strong.o = (strong.o + 0.02 * strong.h.normalize()).normalize();
    vec![
        common::scene_camera(),
        strong,
        common::scene_camera_at(Vector3::new(1.2, -0.6, 1.4)),
    ]
}

#[test]
fn point_jacobian_matches_finite_differences() {
    for m in models() {
        for p in common::points_in_view(&m, 40, 3, (0.7, 1.8)) {
            let (_, j) = m.project_with_jacobian(&p).unwrap();
            for k in 0..3 {
                let h = 1e-6;
                let mut e = Vector3::zeros();
                e[k] = h;
                let fd = (m.project(&(p + e)).unwrap() - m.project(&(p - e)).unwrap()) / (2.0 * h);
                let an = j.column(k).into_owned();
                assert!(
                    (an - fd).amax() < 1e-5 * (1.0 + fd.amax()),
                    "d/dP{k}: {an:?} vs {fd:?}"
                );
            }
        }
    }
}

#[test]
fn parameter_jacobian_matches_finite_differences() {
    for m in models() {
        let x = m.to_params();
        for p in common::points_in_view(&m, 25, 4, (0.7, 1.8)) {
            let pr = m.project_with_partials(&p).unwrap();
            assert!((pr.uv - m.project(&p).unwrap()).amax() < 1e-12);
            for k in 0..18 {
                // Steps relative to the parameter's scale (H, V are ~1000 px).
                let h = 1e-6 * (1.0 + x[k].abs());
                let fd = central(|y| Cahvor::from_params(y).project(&p).unwrap(), &x, k, h);
                let an = pr.d_params.column(k).into_owned();
                assert!(
                    (an - fd).amax() < 1e-6 * (1.0 + fd.amax()),
                    "param {k}: {an:?} vs {fd:?}"
                );
            }
        }
    }
}

#[test]
fn cahv_jacobian_matches_finite_differences() {
    let m: Cahv = common::scene_camera().cahv();
    for p in common::points_in_view(&Cahvor::from(m), 20, 5, (0.7, 1.8)) {
        let (_, j) = m.project_with_jacobian(&p).unwrap();
        for k in 0..3 {
            let mut e = Vector3::zeros();
            e[k] = 1e-6;
            let fd = (m.project(&(p + e)).unwrap() - m.project(&(p - e)).unwrap()) / 2e-6;
            assert!((j.column(k).into_owned() - fd).amax() < 1e-4);
        }
    }
}

#[test]
fn unprojection_inverts_projection() {
    for m in models() {
        for p in common::points_in_view(&m, 200, 6, (0.5, 2.5)) {
            let uv = m.project(&p).unwrap();
            let ray = m.unproject(&uv);
            let want = (p - m.c).normalize();
            assert!(
                (ray.direction - want).norm() < 1e-9,
                "ray {:?} vs {:?}",
                ray.direction,
                want
            );
            // and back to the same pixel
            let back = m.project(&ray.at(1.3)).unwrap();
            assert!((back - uv).amax() < 1e-9 * 1000.0, "{back:?} vs {uv:?}");
        }
    }
}

#[test]
fn pinhole_round_trip_is_exact_for_skew_free_models() {
    let m = common::scene_camera().cahv();
    let pin = Pinhole::from_cahv(&m).unwrap();
    let back = pin.to_cahv();
    assert!((back.c - m.c).norm() < 1e-12);
    assert!((back.a - m.a).norm() < 1e-12);
    assert!((back.h - m.h).norm() < 1e-9);
    assert!((back.v - m.v).norm() < 1e-9);
    let int = m.internal();
    assert!((int.hs - 812.0).abs() < 1e-9 && (int.vs - 809.5).abs() < 1e-9);
    assert!((int.hc - 322.4).abs() < 1e-9 && (int.vc - 236.8).abs() < 1e-9);
    assert!((int.theta + std::f64::consts::FRAC_PI_2).abs() < 1e-12);
}

#[test]
fn internal_jacobian_matches_finite_differences() {
    let mut m = common::scene_camera().cahv();
    // add some skew so that θ ≠ −π/2
    m.h += 3.0 * m.v.normalize();
    let j = Internal::jacobian_wrt_ahv(&m);
    let f = |a: Vector3<f64>, h: Vector3<f64>, v: Vector3<f64>| {
        let i = Internal::from_cahv(&Cahv { c: m.c, a, h, v });
        [i.hs, i.hc, i.vs, i.vc, i.theta]
    };
    for k in 0..9 {
        let step = if k < 3 { 1e-7 } else { 1e-4 };
        let bump = |s: f64| {
            let (mut a, mut h, mut v) = (m.a, m.h, m.v);
            match k / 3 {
                0 => a[k % 3] += s,
                1 => h[k % 3] += s,
                _ => v[k % 3] += s,
            }
            f(a, h, v)
        };
        let (p, q) = (bump(step), bump(-step));
        for r in 0..5 {
            let fd = (p[r] - q[r]) / (2.0 * step);
            assert!(
                (j[(r, k)] - fd).abs() < 1e-5 * (1.0 + fd.abs()),
                "({r},{k}): {} vs {fd}",
                j[(r, k)]
            );
        }
    }
}
