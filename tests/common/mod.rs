//! Helpers shared by the tests: the example logs of `process logs`, and statistical intervals.
#![allow(dead_code)]

use std::collections::HashMap;
use std::path::{Path, PathBuf};

/// The crate's folder.
pub fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// A CSV file as rows of column → field.
pub fn table(p: &Path) -> Vec<HashMap<String, String>> {
    let mut r = csv::Reader::from_path(p).unwrap();
    let h: Vec<String> = r.headers().unwrap().iter().map(String::from).collect();
    r.records().map(|x| h.iter().cloned().zip(x.unwrap().iter().map(String::from)).collect()).collect()
}

/// A numeric field of a row.
pub fn f(m: &HashMap<String, String>, k: &str) -> f64 {
    m[k].parse().unwrap()
}

/// Two-sided 99 % acceptance interval of k ~ Binomial(n, p): the smallest and largest k with
/// P(X < k_lo) ≤ 0.005 and P(X > k_hi) ≤ 0.005.
pub fn binomial_interval(n: u64, p: f64) -> (u64, u64) {
    let mut pmf = vec![0.0f64; n as usize + 1];
    pmf[0] = (1.0 - p).powi(n as i32);
    for k in 1..=n as usize {
        pmf[k] = pmf[k - 1] * (n as f64 - k as f64 + 1.0) / k as f64 * p / (1.0 - p);
    }
    let (mut lo, mut below) = (0usize, 0.0);
    while below + pmf[lo] <= 0.005 {
        below += pmf[lo];
        lo += 1;
    }
    let (mut hi, mut above) = (n as usize, 0.0);
    while above + pmf[hi] <= 0.005 {
        above += pmf[hi];
        hi -= 1;
    }
    (lo as u64, hi as u64)
}

/// The velocity a DVL at lever arm `l` (vehicle axes, m) sees at `t` on the profile `p`, in
/// vehicle axes: C_n^b v^n + ω_eb^b × l, with ω_ib^b from the profile's own turn rate and the
/// Earth and transport rates at the latitude `lat` and height `h` (held fixed).
pub fn head_velocity(p: &auvnav::sim::trajectory::Profile, earth: &dyn auvnav::earth::EarthModel, lat: f64, h: f64, l: &nalgebra::Vector3<f64>, t: f64) -> nalgebra::Vector3<f64> {
    use auvnav::ins::{earth_rate_n, transport_rate_n};
    let k = p.kinematics(t);
    let c_nb = k.c_bn.transpose();
    let w_ib = k.w_nb_b + c_nb * (earth_rate_n(earth, lat) + transport_rate_n(earth, lat, h, &k.vel));
    let w_eb = w_ib - c_nb * earth_rate_n(earth, lat);
    c_nb * k.vel + w_eb.cross(l)
}
