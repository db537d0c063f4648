//! Real-data processing is honest about its uncertainty: the example CSV logs processed with
//! start errors drawn from the configuration's own `[initial]` σ (position 1 m per axis,
//! heading 0.2°, tilt 0.01°), 24 draws, give a mean position NEES (error against
//! examples/logs/truth.csv, the oracle, through the filter's 2×2 position covariance) inside
//! the 99 % χ² interval of a consistent filter. The start error is unobservable to a DVL, so
//! each draw's NEES is nearly constant over the run: the interval is χ²(2·24)/24's,
//! [1.10, 3.21].

use auvnav::formats::log_source::{run_logs, LogsConfig};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use std::collections::HashMap;
use std::path::PathBuf;

#[test]
fn processing_the_example_logs_is_consistent_with_its_own_covariance() {
    let ex = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("examples/logs");
    let mut truth: HashMap<i64, (f64, f64)> = HashMap::new();
    let mut r = csv::Reader::from_path(ex.join("truth.csv")).unwrap();
    for rec in r.records() {
        let rec = rec.unwrap();
        let t: f64 = rec[0].parse().unwrap();
        truth.insert(t.round() as i64, (rec[1].parse::<f64>().unwrap().to_radians(), rec[2].parse::<f64>().unwrap().to_radians()));
    }
    let base = std::fs::read_to_string(ex.join("config.toml")).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(2026);
    let mut n = || -> f64 { StandardNormal.sample(&mut rng) };
    let (r_n, r_e) = (6_351_000.0 * 1.0023, 6_383_000.0 * 30f64.to_radians().cos());
    let (mut sum, mut count) = (0.0, 0usize);
    let runs = 24;
    for _ in 0..runs {
        let (dn, de) = (n() * 1.0, n() * 1.0);
        let (dh, dp, dr) = (n() * 0.2, n() * 0.01, n() * 0.01);
        let text = base
            .replace("latitude = \"30 deg\"", &format!("latitude = \"{} deg\"", 30.0 + (dn / r_n).to_degrees()))
            .replace("longitude = \"120 deg\"", &format!("longitude = \"{} deg\"", 120.0 + (de / r_e).to_degrees()))
            .replace("alignment = \"110 s\"", &format!("heading = \"{} deg\"\npitch = \"{dp} deg\"\nroll = \"{dr} deg\"", 60.0 + dh));
        let setup = LogsConfig::from_str(&text, "draw").unwrap().resolve(&ex).unwrap();
        let mut nees = Vec::new();
        run_logs(&setup, |rec, nav, _| {
            let (Some(_), Some(s)) = (rec, nav.solution()) else { return };
            let Some(&(lat, lon)) = truth.get(&(s.t.round() as i64)) else { return };
            if (s.t - s.t.round()).abs() > 1e-6 {
                return;
            }
            let e = nalgebra::Vector2::new(s.nav.lat - lat, s.nav.lon - lon);
            let p = s.covariance.fixed_view::<2, 2>(0, 0).into_owned();
            nees.push((e.transpose() * p.try_inverse().unwrap() * e)[0]);
        })
        .unwrap();
        assert!(nees.len() > 400, "{} epochs", nees.len());
        sum += nees.iter().sum::<f64>() / nees.len() as f64;
        count += 1;
    }
    let mean = sum / count as f64;
    eprintln!("mean position NEES over {runs} draws: {mean:.3}");
    assert!((1.10..=3.21).contains(&mean), "mean position NEES {mean:.2} over {runs} draws");
}
