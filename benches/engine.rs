//! Engine benchmarks (criterion). Target from issue 4: `rehearse` with the analytic sensor
//! ≤ 3 s wall on 2 cores (preplan, detection, teach of 15 targets, three repeats and a
//! re-teach). One study trial (issue 7: 200 analytic trials ≤ 60 s on 2 cores, i.e. ≤ 0.6 s
//! of one core each). The rendered rehearsal (≤ 60 s) and whole studies are timed by their
//! commands, in the README.

use std::path::Path;

use criterion::{criterion_group, criterion_main, Criterion};
use teachless::sim::SensorMode;
use teachless::study::{rehearse, run_trial, trial_seed, RehearsalOptions};

fn bench(c: &mut Criterion) {
    let scene = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/glue_cell.toml");
    let mut o = RehearsalOptions::new(scene);
    o.sensor = SensorMode::Analytic;
    let mut g = c.benchmark_group("engine");
    g.sample_size(10);
    g.bench_function("rehearse_analytic", |b| {
        b.iter(|| rehearse(&o, Box::new(|_| {})).unwrap())
    });
    g.bench_function("study_trial_analytic", |b| {
        b.iter(|| {
            run_trial(
                &o.scene,
                SensorMode::Analytic,
                0,
                trial_seed(1, 0),
                None,
                None,
            )
            .unwrap()
        })
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
