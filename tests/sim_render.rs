//! The twin's renderer: frames drawn by wgpu (llvmpipe here) through the true CAHVOR model
//! must agree with that model. The detectors (src/vision) find white discs and an emissive LED
//! in rendered frames within 0.2 px of their true centres projected through the model, at the
//! image centre and near the corners, where the distortion is strongest.

use crate::common;

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector2, Vector3};
use teachless::camera::Cahvor;
use teachless::robot::Shape;
use teachless::sim::{DistortionMap, Drawable, Lamp, OffscreenRenderer};
use teachless::vision::{detect_fiducials, detect_leds, FiducialOptions, LedOptions};

/// A disc of radius `r` (m) at `p`, facing the camera centre `c`.
fn disc_facing(p: Vector3<f64>, c: Vector3<f64>, r: f64) -> Drawable {
    let z = (c - p).normalize();
    let rot = UnitQuaternion::rotation_between(&Vector3::z(), &z)
        .unwrap_or_else(UnitQuaternion::identity);
    Drawable {
        shape: Shape::Cylinder {
            radius: r,
            length: 0.0005,
        },
        bf_from_shape: Isometry3::from_parts(Translation3::from(p), rot),
        rgb: [0.93, 0.93, 0.92],
        emissive: false,
        gloss: None,
    }
}

/// A dark plate behind the discs, facing the camera.
fn backdrop(model: &Cahvor) -> Drawable {
    let p = model.c + 1.6 * model.a;
    let rot = UnitQuaternion::rotation_between(&Vector3::z(), &(-model.a)).unwrap();
    Drawable {
        shape: Shape::Box {
            size: Vector3::new(3.0, 3.0, 0.01),
        },
        bf_from_shape: Isometry3::from_parts(Translation3::from(p), rot),
        rgb: [0.25, 0.25, 0.27],
        emissive: false,
        gloss: None,
    }
}

fn renderer_for(map: &DistortionMap) -> Option<OffscreenRenderer> {
    match OffscreenRenderer::new(map.view.width, map.view.height) {
        Ok(r) => Some(r),
        Err(e @ teachless::Error::NoGraphicsAdapter(_)) => {
            // Without any adapter the error is clear; on CI (Mesa installed) it is a failure.
            assert!(std::env::var_os("CI").is_none(), "{e}");
            assert!(e.to_string().contains("analytic sensor"), "{e}");
            eprintln!("note: {e}; skipping the render test");
            None
        }
        Err(e) => panic!("{e}"),
    }
}

#[test]
fn rendered_discs_and_led_are_where_the_true_model_projects_them() {
    let model = common::scene_camera();
    let map = DistortionMap::new(&model, 640, 480, 2.0).unwrap();
    let Some(gpu) = renderer_for(&map) else {
        return;
    };
    eprintln!("adapter: {}", gpu.adapter_name);
    let light = Lamp {
        towards_bf: Vector3::new(0.3, -0.2, 1.0).normalize(),
        glare: 1.0,
    };

    // Discs at the centre and towards the four corners, 1.2 m away, radius 10 mm.
    let pixels = [
        (320.0, 240.0),
        (70.0, 60.0),
        (575.0, 70.0),
        (80.0, 420.0),
        (560.0, 410.0),
    ];
    let centres: Vec<Vector3<f64>> = pixels
        .iter()
        .map(|&(u, v)| model.unproject(&Vector2::new(u, v)).at(1.2))
        .collect();
    let mut scene = vec![backdrop(&model)];
    scene.extend(centres.iter().map(|p| disc_facing(*p, model.c, 0.010)));
    let render = gpu
        .render(&map.view.vertices(&scene, &light), [0.1, 0.1, 0.1])
        .unwrap();
    let frame = map.apply(&render);
    if let Some(dir) = std::env::var_os("TEACHLESS_SAVE_FRAMES") {
        frame
            .save(std::path::Path::new(&dir).join("render_discs.png"))
            .unwrap();
    }
    let cues = detect_fiducials(
        &frame,
        &FiducialOptions {
            max_cues: 5,
            ..Default::default()
        },
    );
    assert_eq!(cues.len(), 5, "{cues:?}");
    let mut worst = 0.0f64;
    for p in &centres {
        let truth = model.project(p).unwrap();
        let e = cues
            .iter()
            .map(|c| (c.uv - truth).norm())
            .fold(f64::INFINITY, f64::min);
        worst = worst.max(e);
    }
    eprintln!("rendered discs vs the true model: worst {worst:.4} px");
    assert!(worst < 0.2, "worst disc error {worst} px");

    // An LED (emissive sphere, 3 mm) near a corner, blinking: on, on, off, ... over 9 frames.
    let led_p = model.unproject(&Vector2::new(120.0, 380.0)).at(1.1);
    let led = |on: bool| Drawable {
        shape: Shape::Sphere { radius: 0.003 },
        bf_from_shape: Isometry3::translation(led_p.x, led_p.y, led_p.z),
        rgb: if on {
            [0.2, 1.0, 1.0]
        } else {
            [0.05, 0.12, 0.12]
        },
        emissive: on,
        gloss: None,
    };
    let frames: Vec<_> = [true, false]
        .iter()
        .map(|&on| {
            let mut s = vec![backdrop(&model)];
            s.push(led(on));
            map.apply(
                &gpu.render(&map.view.vertices(&s, &light), [0.1, 0.1, 0.1])
                    .unwrap(),
            )
        })
        .collect();
    let burst: Vec<&image::RgbImage> = (0..9).map(|k| &frames[usize::from(k % 3 == 2)]).collect();
    let leds = detect_leds(&burst, &LedOptions::default()).unwrap();
    assert_eq!(leds.len(), 1, "{leds:?}");
    let truth = model.project(&led_p).unwrap();
    let e = (leds[0].uv - truth).norm();
    eprintln!("rendered LED vs the true model: {e:.4} px");
    assert!(e < 0.2, "LED error {e} px");

    // Same scene, same frame, bit for bit.
    let again = map.apply(
        &gpu.render(&map.view.vertices(&scene, &light), [0.1, 0.1, 0.1])
            .unwrap(),
    );
    assert!(again == frame);
}

#[test]
fn without_an_adapter_the_error_is_clear() {
    // No backend at all: what a machine without Mesa sees.
    let e = OffscreenRenderer::with_backends(64, 48, wgpu::Backends::empty()).unwrap_err();
    let m = e.to_string();
    assert!(matches!(e, teachless::Error::NoGraphicsAdapter(_)), "{m}");
    assert!(m.contains("analytic sensor") && m.contains("Mesa"), "{m}");
    assert!(OffscreenRenderer::new(0, 10).is_err());
}

/// The lamp's highlight on a glossy plate, as the fragment shader computes it, against the
/// published microfacet formulas evaluated here in f64: GGX's normal distribution
/// `D = α² / (π ((n·h)² (α² − 1) + 1)²)` (Walter et al. 2007, eq. 33), the height-correlated
/// Smith visibility `V = ½ / (n·l √((n·v)² (1 − α²) + α²) + n·v √((n·l)² (1 − α²) + α²))`
/// (Heitz 2014, eq. 99, divided by `4 n·l n·v`) and Schlick's Fresnel (1994). On the axis
/// (`v = l = n`) it is the closed form `D V = 1 / (4 π α²)`: with the lamp's irradiance
/// `0.65 π` (what the Lambert term implies) the highlight there adds `0.65 F0 / (4 α²)` of full
/// scale, 26.5 grey levels for F0 0.04 and roughness 0.5.
#[test]
fn a_glossy_plate_shows_the_lamps_ggx_highlight() {
    use teachless::camera::Intrinsics;
    use teachless::sim::{Gloss, PinholeView};
    let view = PinholeView {
        k: Intrinsics {
            fx: 800.0,
            fy: 800.0,
            cx: 320.0,
            cy: 240.0,
        },
        width: 640,
        height: 480,
        camera_from_world: Isometry3::identity(),
    };
    let Ok(gpu) = OffscreenRenderer::new(640, 480) else {
        assert!(std::env::var_os("CI").is_none(), "no adapter on CI");
        eprintln!("note: no graphics adapter; skipping the highlight test");
        return;
    };
    let (roughness, f0, rgb) = (0.5, 0.04, 0.3);
    let plate = |gloss| Drawable {
        shape: Shape::Box {
            size: Vector3::new(2.0, 2.0, 0.01),
        },
        bf_from_shape: Isometry3::translation(0.0, 0.0, 1.0),
        rgb: [rgb; 3],
        emissive: false,
        gloss,
    };
    // The lamp behind the camera, on its axis: the plate faces it (n · l = 1 everywhere).
    let lamp = Lamp {
        towards_bf: -Vector3::z(),
        glare: 1.0,
    };
    let gloss = Gloss { f0, roughness };
    let render = |d: Drawable| gpu.render(&view.vertices(&[d], &lamp), [0.0; 3]).unwrap();
    let (glossy, matte) = (render(plate(Some(gloss))), render(plate(None)));
    let a = roughness * roughness;
    let a2 = a * a;
    let expected_dn = |u: u32, v: u32| {
        // The plate's point seen at pixel (u, v), its direction towards the camera.
        let ray = Vector3::new((u as f64 - 320.0) / 800.0, (v as f64 - 240.0) / 800.0, 1.0);
        let (n, l, w) = (-Vector3::z(), -Vector3::z(), -ray.normalize());
        let h = (l + w).normalize();
        let (nl, nv, nh) = (n.dot(&l), n.dot(&w), n.dot(&h));
        let d = a2 / (std::f64::consts::PI * (nh * nh * (a2 - 1.0) + 1.0).powi(2));
        let vis = 0.5
            / (nl * (nv * nv * (1.0 - a2) + a2).sqrt() + nv * (nl * nl * (1.0 - a2) + a2).sqrt());
        let f = f0 + (1.0 - f0) * (1.0 - w.dot(&h)).powi(5);
        255.0 * (rgb + d * vis * f * nl * 0.65 * std::f64::consts::PI)
    };
    assert!((expected_dn(320, 240) - 255.0 * (rgb + 0.65 * f0 / (4.0 * a2))).abs() < 1e-9);
    let mut worst = 0.0f64;
    for (u, v) in [
        (320, 240),
        (470, 240),
        (620, 240),
        (320, 20),
        (40, 460),
        (600, 100),
    ] {
        let got = glossy.get_pixel(u, v)[1] as f64;
        let e = got - expected_dn(u, v);
        eprintln!(
            "highlight at ({u}, {v}): {got} DN, expected {:.2} (matte {})",
            expected_dn(u, v),
            matte.get_pixel(u, v)[1]
        );
        worst = worst.max(e.abs());
        assert!((matte.get_pixel(u, v)[1] as f64 - 255.0 * rgb).abs() <= 1.0);
    }
    // The 8-bit target rounds: within a grey level of the formula everywhere.
    assert!(worst <= 1.0, "worst {worst} DN off the formula");
    // No highlight without glare.
    let dark = gpu
        .render(
            &view.vertices(&[plate(Some(gloss))], &Lamp { glare: 0.0, ..lamp }),
            [0.0; 3],
        )
        .unwrap();
    assert!(dark == matte);
}
