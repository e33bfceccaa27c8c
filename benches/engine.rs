//! Engine benchmarks (criterion). Target from issue 4: `rehearse` with the analytic sensor
//! ≤ 3 s wall on 2 cores (preplan, detection, teach of 14 targets, two repeats and a
//! re-teach). The rendered rehearsal (≤ 60 s) is timed by the `rehearse` command itself, in the README.

use std::path::Path;

use criterion::{criterion_group, criterion_main, Criterion};
use teachless::sim::SensorMode;
use teachless::study::{rehearse, RehearsalOptions};

fn bench(c: &mut Criterion) {
    let scene = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/glue_cell.toml");
    let mut o = RehearsalOptions::new(scene);
    o.sensor = SensorMode::Analytic;
    let mut g = c.benchmark_group("engine");
    g.sample_size(10);
    g.bench_function("rehearse_analytic", |b| {
        b.iter(|| rehearse(&o, Box::new(|_| {})).unwrap())
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
