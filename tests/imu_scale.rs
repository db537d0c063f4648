//! The IMU scale-factor states (`gyro_scale`, `accel_scale`; crate::nav::layout) against the
//! simulated truth (issue 12, item 4): the simulated IMU multiplies each increment by 1 + s
//! (crate::sim::imu), the engine divides by 1 + ŝ, so ŝ estimates s, reported in ppm with the
//! truth in `simulate`'s `calibration`. Oracle: the drawn s of each run. Over 32 runs of
//! scenarios/compass.toml (turns of 90°, 90°, −180° at 3°/s, a compass, a 1 Hz DVL) with both
//! blocks, every axis's Σ((ŝ − s)/σ)² lies inside the 99.9 % χ²(32) interval, and the turns
//! make the vertical gyro's scale observable: its σ ends below its prior.

use auvnav::filters::chi2_quantile;
use auvnav::sim::closed_loop::{self, RunOptions};
use auvnav::sim::scenario::Scenario;

const RUNS: u64 = 32;

#[test]
fn scale_factor_estimates_are_consistent_with_the_drawn_truth() {
    let text = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/scenarios/compass.toml"))
        .unwrap()
        .replacen("rate = \"100 Hz\"", "rate = \"20 Hz\"", 1)
        .replacen("\"accel_bias_constant\"]", "\"accel_bias_constant\", \"gyro_scale\", \"accel_scale\"]", 1);
    assert!(text.contains("\"gyro_scale\""));
    let sc = Scenario::from_str(&text, "compass-scale").unwrap();
    let truth = closed_loop::truth(&sc);
    let runs: Vec<_> = (0..RUNS).map(|r| closed_loop::run_once(&sc, &truth, sc.filter.kind, 2027, r, &RunOptions::default()).unwrap()).collect();
    let (lo, hi) = (chi2_quantile(0.0005, RUNS as usize), chi2_quantile(0.9995, RUNS as usize));
    let prior = |name: &str| if name.starts_with("gyro") { 300.0 } else { 500.0 };
    for name in ["gyro_scale_x", "gyro_scale_y", "gyro_scale_z", "accel_scale_x", "accel_scale_y", "accel_scale_z"] {
        let (mut z2, mut sig, mut moved) = (0.0, 0.0, 0.0);
        let mut pairs = Vec::new();
        for r in &runs {
            let cal = r.calibration.as_ref().unwrap();
            let i = cal.iter().position(|c| c.name == name).unwrap_or_else(|| panic!("{name}"));
            let (est, s, truth) = (cal[i].value, cal[i].sigma, r.calibration_truth[i]);
            assert_eq!(cal[i].unit, "ppm");
            assert!(truth.is_finite(), "{name}: the truth is given");
            z2 += ((est - truth) / s).powi(2);
            sig += s / RUNS as f64;
            moved += (est - truth).powi(2) / RUNS as f64;
            pairs.push((est, truth));
        }
        // The correlation of estimate and truth over the runs: for a state the data observe,
        // positive (a sign error in the model would make it negative); ≈ √(1 − σ²/σ₀²).
        let corr = {
            let n = pairs.len() as f64;
            let (me, mt) = (pairs.iter().map(|p| p.0).sum::<f64>() / n, pairs.iter().map(|p| p.1).sum::<f64>() / n);
            let c: f64 = pairs.iter().map(|p| (p.0 - me) * (p.1 - mt)).sum();
            c / (pairs.iter().map(|p| (p.0 - me).powi(2)).sum::<f64>() * pairs.iter().map(|p| (p.1 - mt).powi(2)).sum::<f64>()).sqrt()
        };
        eprintln!("{name}: Σz² {z2:.1} ({lo:.1} … {hi:.1}), σ {sig:.1} ppm (prior {}), RMS error {:.1} ppm, corr(estimate, truth) {corr:.2}", prior(name), moved.sqrt());
        assert!(z2 > lo && z2 < hi, "{name}: Σz² {z2} not in {lo} … {hi}");
        if name == "gyro_scale_z" {
            assert!(sig < 0.9 * prior(name), "{name}: σ {sig} ppm not below the prior");
            assert!(corr > 0.3, "{name}: the estimates do not follow the truth (correlation {corr})");
        }
    }
}
