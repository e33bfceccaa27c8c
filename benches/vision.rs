//! Vision benchmarks (criterion). Targets from issue 8 on a 2-core machine: LED detection on
//! 10 frames of 640×480 RGB ≤ 1 ms; fiducial detection ≤ 0.8 ms per 640×480 frame.

use std::hint::black_box;

use criterion::{criterion_group, criterion_main, Criterion};
use teachless::vision::{
    demosaic_bilinear, detect_fiducials, detect_leds, mosaic_of, FiducialOptions, LedOptions,
};

#[path = "../tests/common/mod.rs"]
mod common;
use common::synthetic::{Ellipse, Led, Scene2d};

fn bench(c: &mut Criterion) {
    let mut s = Scene2d::new(640, 480, 1);
    s.leds.push(Led {
        cu: 321.3,
        cv: 200.6,
        radius: 2.5,
        period_frames: 3.0,
        phase_frames: 0.4,
    });
    s.discs
        .push(Ellipse::circle(100.0, 100.0, 4.0, [250.0, 250.0, 250.0]));
    let frames = s.burst(10, 2.0, 2);
    let refs: Vec<_> = frames.iter().collect();
    c.bench_function("led_burst_10_frames_640x480", |b| {
        b.iter(|| detect_leds(black_box(&refs), &LedOptions::default()).unwrap())
    });
    // The same burst from a Bayer sensor: demosaic one frame, and detect with the refinement
    // on the mosaic.
    let mosaic = mosaic_of(&frames[0]);
    c.bench_function("demosaic_bilinear_640x480", |b| {
        b.iter(|| demosaic_bilinear(black_box(&mosaic), 640, 480))
    });
    let bayer: Vec<_> = frames
        .iter()
        .map(|f| demosaic_bilinear(&mosaic_of(f), 640, 480))
        .collect();
    let bayer_refs: Vec<_> = bayer.iter().collect();
    let bayer_options = LedOptions {
        bayer: true,
        ..LedOptions::default()
    };
    c.bench_function("led_burst_10_bayer_frames_640x480", |b| {
        b.iter(|| detect_leds(black_box(&bayer_refs), &bayer_options).unwrap())
    });
    // Three cues on a fixture plate over a textured background, 2 grey levels of noise.
    let mut f = Scene2d::new(640, 480, 3);
    f.plate = Some((120, 90, 520, 400, 70.0));
    for (u, v) in [(200.3, 160.6), (440.2, 180.1), (270.8, 330.4)] {
        f.discs.push(Ellipse {
            cu: u,
            cv: v,
            a: 10.0,
            b: 8.5,
            angle: 0.4,
            rgb: [238.0, 236.0, 232.0],
        });
    }
    let frame = f.burst(1, 2.0, 4).remove(0);
    c.bench_function("fiducials_640x480", |b| {
        b.iter(|| detect_fiducials(black_box(&frame), &FiducialOptions::default()))
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
