//! Throughput of the PD0 reader and of PD0 dead reckoning on a real recording
//! (`cargo bench --bench pd0`). RDI_withBT.000: 1 MB, 1721 ensembles.

use criterion::{criterion_group, criterion_main, Criterion, Throughput};

fn bench(c: &mut Criterion) {
    let path = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../shared/data/pd0/RDI_withBT.000");
    let bytes = std::fs::read(&path).expect("../shared/data/pd0/RDI_withBT.000");
    let mut g = c.benchmark_group("pd0");
    g.throughput(Throughput::Bytes(bytes.len() as u64));
    g.bench_function("decode RDI_withBT.000", |b| b.iter(|| auvnav::formats::pd0::decode(std::hint::black_box(&bytes))));
    let p = auvnav::formats::pd0::decode(&bytes);
    let cfg = auvnav::nav::dead_reckoning::DrConfig {
        bt_sigma: 0.03,
        heading_sigma: 0.017,
        accel_psd: 0.01,
        pos0_sigma: 0.0,
        vel0_sigma: 5.0,
        filter: auvnav::filters::FilterKind::Joseph,
    };
    let opt = auvnav::formats::pd0::source::Pd0Options { declination: 0.0, max_speed: 10.0, max_gap: 30.0 };
    g.throughput(Throughput::Elements(p.ensembles.len() as u64));
    g.bench_function("dead reckoning RDI_withBT.000", |b| {
        b.iter(|| auvnav::formats::pd0::source::dead_reckon(std::hint::black_box(&p), "RDI_withBT.000", cfg, &opt))
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
