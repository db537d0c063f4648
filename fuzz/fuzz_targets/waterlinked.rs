//! libFuzzer target for the Water Linked JSON reader: any bytes, read as a DVL's TCP stream,
//! must navigate without a panic, with every line counted once as used or rejected.
#![no_main]

use auvnav::earth::local::LocalFrame;
use auvnav::formats::waterlinked::source::{drive, WlSource};
use auvnav::nav::dead_reckoning::DrConfig;
use auvnav::filters::FilterKind;
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let cfg = DrConfig { bt_sigma: 0.03, heading_sigma: 0.017, accel_psd: 0.01, pos0_sigma: 0.0, vel0_sigma: 5.0, filter: FilterKind::Joseph };
    let mut wl = WlSource::new("fuzz", 0.0, 2.0);
    let mut dr = WlSource::driver(cfg, LocalFrame::new(0.0, 0.0));
    drive(&mut std::io::Cursor::new(data), &mut wl, &mut dr, None, None, |_| Ok::<(), ()>(())).unwrap();
    let nav = &wl.accounting;
    let lines = data.split(|&c| c == b'\n').count() - usize::from(data.last().map_or(true, |&c| c == b'\n'));
    assert_eq!(nav.records_read, lines);
    assert!(nav.balanced());
});
