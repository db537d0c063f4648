//! libFuzzer target for the PD0 reader: any bytes must decode without a panic, with every
//! byte accounted for, and processing the result must keep its record accounting.
#![no_main]

use auvnav::commands::process::dead_reckon;
use auvnav::nav::dead_reckoning::DrConfig;
use auvnav::filters::FilterKind;
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let p = auvnav::formats::pd0::decode(data);
    let inside: usize = p.ensembles.iter().map(|e| e.size).sum();
    assert_eq!(inside + p.stats.bytes_skipped, data.len());
    let cfg = DrConfig { bt_sigma: 0.03, heading_sigma: 0.017, accel_psd: 0.01, pos0_sigma: 0.0, vel0_sigma: 5.0, filter: FilterKind::Joseph };
    let run = dead_reckon(&p, cfg, 0.0, 10.0, 30.0);
    assert_eq!(run.records_read, run.records_used + run.rejected.values().sum::<usize>());
});
