//! `auvnav paper --runs 1000` as a benchmark: the covariance run plus 1000 Monte Carlo runs of
//! the seed's 15 000 s case (1500 filter steps each), and the covariance run alone, so the
//! Monte Carlo's share and its time per run-step can be read side by side.
//!
//! Run: `cargo bench --bench paper`.

use auvnav::analysis::linear_mc::{run, LinearCase};
use auvnav::filters::{make_filter, FilterKind};
use auvnav::paper::params::builtin;
use auvnav::math::discretize::Discretisation;
use auvnav::paper::seed::{NoiseScale, SeedModel};
use criterion::{criterion_group, criterion_main, Criterion};

fn case(runs: usize) -> LinearCase {
    LinearCase {
        model: SeedModel::new(builtin("printed").unwrap()),
        truth: NoiseScale::ONE,
        discretisation: Discretisation::Seed,
        runs,
        seed: 1,
    }
}

fn bench(c: &mut Criterion) {
    let mut g = c.benchmark_group("paper");
    g.sample_size(10);
    for (name, runs) in [("covariance_run_only", 1usize), ("covariance_plus_1000_runs", 1000)] {
        let cs = case(runs);
        g.bench_function(name, |b| {
            b.iter(|| run::<f64>(&cs, &|x0, p0| make_filter::<f64, 13, 2>(FilterKind::Conventional, x0, p0), &|_| {}).unwrap())
        });
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
