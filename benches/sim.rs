//! Twin benchmarks (criterion), on llvmpipe here. Targets from issue 3 on a 2-core machine: a
//! stereo pair rendered and read back ≤ 8 ms; a 10-frame stereo burst ≤ 15 ms; a simulated
//! move with settling ≤ 2 ms of CPU (the arm's rapier multibody, servos and collision checks).

use std::hint::black_box;
use std::path::Path;

use criterion::{criterion_group, criterion_main, Criterion};
use nalgebra::{Isometry3, Translation3};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use teachless::engine::{PixelWindow, LED_WINDOW_MARGIN_PX, NOMINAL_GATE_PX};
use teachless::sim::{
    compose_burst, compose_burst_in, CellRenderer, LinearImage, OffscreenRenderer, Scene,
    SensorMode, TwinWorld,
};

/// Simulated moves of the twin's arm, each to its settled end, alternating between two goals:
/// a 3 mm linear step of the tool tip at 20 mm/s (what an approach step of the teach does),
/// and a 40° joint move of the whole arm at full speed (a preplan move).
fn moves(c: &mut Criterion) {
    let scene =
        Scene::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/glue_cell.toml")).unwrap();
    let mut w = TwinWorld::new(scene, 1, SensorMode::Analytic).unwrap();
    let a = w.reported_pose("tool_tip").unwrap();
    let b = Translation3::new(0.003, 0.0, 0.0) * a;
    let mut flip = false;
    c.bench_function("move_linear_3mm_settled", |bn| {
        bn.iter(|| {
            flip = !flip;
            let goal: &Isometry3<f64> = if flip { &b } else { &a };
            black_box(w.move_linear(goal, "tool_tip", 0.02).unwrap());
        })
    });
    let q0 = w.joints();
    let mut q1 = q0;
    q1[0] += 40f64.to_radians();
    c.bench_function("move_joints_40deg_settled", |bn| {
        bn.iter(|| {
            flip = !flip;
            w.move_joints(if flip { &q1 } else { &q0 }, 1.0).unwrap();
        })
    });
}

fn bench(c: &mut Criterion) {
    let scene =
        Scene::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/glue_cell.toml")).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let twin = match CellRenderer::new(scene, &mut rng) {
        Ok(t) => t,
        Err(e) => {
            eprintln!("no renderer: {e}");
            return;
        }
    };
    let q = twin.scene.robot.home_joints_deg.map(f64::to_radians);
    let truth = twin
        .truth(&q, &twin.nominal_bf_from_pf(), None::<&mut ChaCha8Rng>)
        .unwrap();
    // Each camera redraws only what moved since its last view (src/sim/render_cache.rs): the
    // pair and burst benchmarks alternate between two poses of the arm a small step apart
    // (every joint by 0.1–0.3°, about the tool's few millimetres of an approach step), as the
    // rehearsal's bursts do; the same pose again would measure the cache alone.
    let mut q2 = q;
    for (a, d) in q2.iter_mut().zip([0.2, -0.1, 0.15, 0.3, -0.2, 0.3]) {
        *a += f64::to_radians(d);
    }
    let stepped = twin
        .truth(&q2, &twin.nominal_bf_from_pf(), None::<&mut ChaCha8Rng>)
        .unwrap();
    let poses = [truth.clone(), stepped];
    let mut turn = 0usize;
    c.bench_function("stereo_pair_render_readback_distort", |b| {
        b.iter(|| {
            turn += 1;
            for cam in 0..2 {
                black_box(
                    twin.render_clean(cam, black_box(&poses[turn % 2]), true)
                        .unwrap(),
                );
            }
        })
    });
    // The floor under the pair: clearing and reading back the two supersampled targets with
    // nothing drawn (llvmpipe's fixed cost at this size).
    let empty: Vec<OffscreenRenderer> = twin
        .cameras
        .iter()
        .map(|c| {
            let v = c.view().expect("rendered camera");
            OffscreenRenderer::new(v.width, v.height).unwrap()
        })
        .collect();
    c.bench_function("stereo_pair_clear_readback_only", |b| {
        b.iter(|| {
            for r in &empty {
                black_box(r.render(&[], [0.1, 0.1, 0.1]).unwrap());
            }
        })
    });
    let draw = twin.draw_burst(&mut rng, 0.0, (0.0, 0.0));
    // The sensor alone (blink, vibration, flicker, noise, Bayer and demosaic) on one camera's
    // two lens images, as 8-bit renders made linear.
    let linear = |led_on: bool| {
        let img = twin.render_clean(0, &truth, led_on).unwrap();
        LinearImage {
            width: img.width(),
            height: img.height(),
            data: img.as_raw().iter().map(|&x| x as f32).collect(),
        }
    };
    let (off, on) = (linear(false), vec![linear(true)]);
    let fps = twin.cameras[0].fps;
    c.bench_function("compose_burst_10_frames_one_camera", |b| {
        b.iter(|| black_box(compose_burst(&off, &on, &twin.scene, fps, black_box(&draw))))
    });
    // What an LED observation reads: each camera's burst in the window around the LED that
    // the engine asks for (160 × 160 px, its smallest; see `PixelWindow::around`).
    let windows: Vec<PixelWindow> = (0..2)
        .map(|cam| {
            let uv = twin.cameras[cam].true_model.project(&truth.led_bf).unwrap();
            PixelWindow::around(&uv, NOMINAL_GATE_PX + LED_WINDOW_MARGIN_PX, 640, 480).unwrap()
        })
        .collect();
    c.bench_function("compose_burst_10_frames_one_camera_led_window", |b| {
        b.iter(|| {
            black_box(compose_burst_in(
                &off,
                &on,
                &twin.scene,
                fps,
                black_box(&draw),
                &windows[0],
            ))
        })
    });
    c.bench_function("stereo_burst_10_frames_led_window", |b| {
        b.iter(|| {
            turn += 1;
            for (cam, window) in windows.iter().enumerate() {
                black_box(
                    twin.render_burst_in(cam, black_box(&poses[turn % 2]), &draw, window)
                        .unwrap(),
                );
            }
        })
    });
    c.bench_function("stereo_burst_10_frames", |b| {
        b.iter(|| {
            turn += 1;
            for cam in 0..2 {
                black_box(
                    twin.render_burst(cam, black_box(&poses[turn % 2]), &draw)
                        .unwrap(),
                );
            }
        })
    });
}

criterion_group!(benches, moves, bench);
criterion_main!(benches);
