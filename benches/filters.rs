//! Time per predict and per update step of every filter in `FilterKind`, on the seed's
//! 13-state model (printed parameters, a filter state after 100 epochs), f64 and f32.
//!
//! `cargo bench --bench filters`; the numbers are reported in docs/filters-numerics.md.
//! - `predict`: the seed's diagonal Q_k (the factored filters skip its zero entries);
//! - `predict_full_q`: Van Loan's full Q_k (the factored filters factor Q each step);
//! - `update`: one 2-component DVL update (diagonal R).

use auvnav::ins::error_model::{M, N};
use auvnav::filters::{make_filter, FilterKind, KalmanFilter};
use auvnav::paper::params::builtin;
use auvnav::math::real::{cast, Real};
use auvnav::math::discretize::Discretisation;
use auvnav::paper::seed::{NoiseScale, SeedModel};
use criterion::{criterion_group, criterion_main, BatchSize, Criterion};
use nalgebra::{SMatrix, SVector};
use std::time::Duration;

fn bench_precision<T: Real>(c: &mut Criterion) {
    let model = SeedModel::new(builtin("printed").unwrap());
    let one = NoiseScale::ONE;
    let p0: SMatrix<T, N, N> = cast(&SMatrix::<f64, N, N>::from_diagonal(&model.p0_diag(&one)));
    let r: SMatrix<T, M, M> = cast(&model.r(&one));
    let (phi, q) = model.discretise(101, &one, Discretisation::Seed);
    let (phi_vl, q_vl) = model.discretise(101, &one, Discretisation::VanLoan);
    let (phi, q, phi_vl, q_vl): (SMatrix<T, N, N>, SMatrix<T, N, N>, SMatrix<T, N, N>, SMatrix<T, N, N>) =
        (cast(&phi), cast(&q), cast(&phi_vl), cast(&q_vl));
    let h: SMatrix<T, M, N> = cast(&model.measurement_matrix(1000.0));
    let z: SVector<T, M> = cast(&SVector::<f64, M>::new(0.004, -0.003));
    let mut group = c.benchmark_group(format!("filters-{}", T::NAME));
    for kind in FilterKind::ALL {
        // A filter in a realistic state: 100 epochs of the seed's covariance run.
        let mut f: Box<dyn KalmanFilter<T, N, M>> = make_filter::<T, N, M>(kind, SVector::zeros(), p0);
        for k in 1..=100 {
            let (ph, qq) = model.discretise(k, &one, Discretisation::Seed);
            f.predict(&cast(&ph), &cast(&qq));
            let _ = f.update(&SVector::zeros(), &cast(&model.measurement_matrix(k as f64 * model.step)), &r);
        }
        group.bench_function(format!("{}/predict", kind.name()), |b| {
            b.iter_batched(|| f.boxed_clone(), |mut g| { g.predict(&phi, &q); g }, BatchSize::SmallInput)
        });
        group.bench_function(format!("{}/predict_full_q", kind.name()), |b| {
            b.iter_batched(|| f.boxed_clone(), |mut g| { g.predict(&phi_vl, &q_vl); g }, BatchSize::SmallInput)
        });
        f.predict(&phi, &q);
        group.bench_function(format!("{}/update", kind.name()), |b| {
            b.iter_batched(|| f.boxed_clone(), |mut g| { let i = g.update(&z, &h, &r); (g, i) }, BatchSize::SmallInput)
        });
    }
    group.finish();
}

fn benches(c: &mut Criterion) {
    bench_precision::<f64>(c);
    bench_precision::<f32>(c);
}

criterion_group! {
    name = filters;
    config = Criterion::default().warm_up_time(Duration::from_millis(300)).measurement_time(Duration::from_secs(1)).sample_size(30);
    targets = benches
}
criterion_main!(filters);
