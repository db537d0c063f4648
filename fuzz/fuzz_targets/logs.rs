//! libFuzzer target for the CSV log readers: any bytes, read as an IMU, a DVL and a depth
//! log, must give an error naming the file or rows all counted as used or rejected.
#![no_main]

use auvnav::formats::logs::{parse_depth, parse_dvl, parse_imu};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    for r in [parse_imu("FUZZ", data).map(|(_, s)| s), parse_dvl("FUZZ", data).map(|(_, s)| s), parse_depth("FUZZ", data).map(|(_, s)| s)] {
        match r {
            Ok(s) => assert_eq!(s.records_read, s.records_used + s.rejected_total()),
            Err(e) => assert!(format!("{e:#}").contains("FUZZ")),
        }
    }
});
