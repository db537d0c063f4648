//! libFuzzer target for the PD0 reader: any bytes must decode without a panic, with every
//! byte accounted for, and processing the result must keep its record accounting.
#![no_main]

use auvnav::formats::pd0::source::{dead_reckon, Pd0Options};
use auvnav::nav::dead_reckoning::DrConfig;
use auvnav::filters::FilterKind;
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let p = auvnav::formats::pd0::decode(data);
    let inside: usize = p.ensembles.iter().map(|e| e.size).sum();
    assert_eq!(inside + p.stats.bytes_skipped, data.len());
    let cfg = DrConfig { bt_sigma: 0.03, heading_sigma: 0.017, accel_psd: 0.01, pos0_sigma: 0.0, vel0_sigma: 5.0, filter: FilterKind::Joseph };
    let run = dead_reckon(&p, "fuzz", cfg, &Pd0Options { declination: 0.0, max_speed: 10.0, max_gap: 30.0 });
    assert!(run.accounting.balanced());
    assert_eq!(run.accounting.records_read, p.stats.candidates());
});
