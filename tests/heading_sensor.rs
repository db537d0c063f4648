//! A heading sensor in simulation (issue 12, item 5: heading aids; `[heading_sensor]`,
//! crate::aiding::heading "A simulated heading sensor"), each claim against an independent
//! oracle:
//! - the simulated compass against its own specification (mean = the bias, spread = σ, over
//!   run 0's headings, and its true heading against the truth's);
//! - the filter's heading against the truth over 32 runs: the heading NEES (1 d.o.f.) at
//!   epochs through the mission inside the χ²(32)/32 interval, the mean NIS of the headings
//!   inside the χ² interval of their count;
//! - the same runs without the compass (same random numbers for every other sensor: the
//!   compass has its own stream) have a heading σ larger by far, and with a bias the filter is
//!   not told the heading error ends at the bias and the position NEES shows the optimism.

use auvnav::filters::chi2_quantile;
use auvnav::sim::closed_loop::{self, McResult, RunOptions, RunResult};
use auvnav::sim::scenario::Scenario;

const RUNS: u64 = 32;
const SEED: u64 = 2027;

fn no_progress(_: u64) {}

fn text() -> String {
    // The statistics do not depend on the IMU rate: 20 Hz makes the truth and the runs five
    // times cheaper.
    let t = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/scenarios/compass.toml")).unwrap();
    assert!(t.contains("rate = \"100 Hz\""));
    t.replacen("rate = \"100 Hz\"", "rate = \"20 Hz\"", 1)
}

fn without_compass(t: &str) -> String {
    let (a, b) = t.split_once("[heading_sensor]").unwrap();
    format!("{a}{}", &b[b.find("[initial]").unwrap()..])
}

fn runs(sc: &Scenario, n: u64) -> Vec<RunResult> {
    let truth = closed_loop::truth(sc);
    let opt = RunOptions { keep_rows: true, ..Default::default() };
    (0..n).map(|r| closed_loop::run_once(sc, &truth, sc.filter.kind, SEED, r, &opt).unwrap()).collect()
}

fn mc(sc: &Scenario) -> McResult {
    let truth = closed_loop::truth(sc);
    closed_loop::monte_carlo(sc, &truth, sc.filter.kind, RUNS as usize, SEED, &no_progress).unwrap()
}

fn wrap_deg(a: f64) -> f64 {
    (a + 180.0).rem_euclid(360.0) - 180.0
}

/// Heading error (deg) and its variance (deg²) of run `r` at row `k`.
fn heading(r: &RunResult, k: usize) -> (f64, f64) {
    let row = &r.rows[k];
    (wrap_deg((row.est_euler.0 - row.true_euler.0).to_degrees()), row.var_heading.to_degrees().to_degrees())
}

#[test]
fn the_simulated_compass_is_its_specification() {
    for bias in [0.0, 2.0] {
        let t = text().replacen("bias = \"0 deg\"", &format!("bias = \"{bias} deg\""), 1);
        let sc = Scenario::from_str(&t, "compass").unwrap();
        let r = &runs(&sc, 1)[0];
        let h = &r.headings;
        let n = h.len() as f64;
        assert_eq!(h.len(), r.rows.len(), "one heading per 1 s DVL epoch");
        // Oracle: mean = bias within 4 standard errors; Σ(e − bias)²/σ² ~ χ²(n) (99.9 %).
        let mean = h.iter().map(|o| o.heading_error_deg).sum::<f64>() / n;
        assert!((mean - bias).abs() < 4.0 * 0.5 / n.sqrt(), "bias {bias}: mean error {mean}");
        let s2: f64 = h.iter().map(|o| ((o.heading_error_deg - bias) / 0.5).powi(2)).sum();
        let (lo, hi) = (chi2_quantile(0.0005, h.len()), chi2_quantile(0.9995, h.len()));
        assert!(s2 > lo && s2 < hi, "Σz² {s2} not in {lo} … {hi}");
        // Its true heading is the truth's, at the epoch's time.
        for (o, row) in h.iter().zip(&r.rows) {
            assert_eq!(o.t, row.out.t);
            assert!(wrap_deg(o.true_heading_deg - row.true_euler.0.to_degrees()).abs() < 1e-9, "{} vs {}", o.true_heading_deg, row.true_euler.0.to_degrees());
            assert!(matches!(o.status, "updated" | "rejected"), "{}", o.status);
        }
    }
}

#[test]
fn with_the_compass_the_heading_is_consistent_and_held_near_its_accuracy() {
    let sc = Scenario::from_str(&text(), "compass").unwrap();
    let with = runs(&sc, RUNS);
    let without = runs(&Scenario::from_str(&without_compass(&text()), "compass").unwrap(), RUNS);
    let n = with[0].rows.len();
    let (lo, hi) = (chi2_quantile(0.0005, RUNS as usize) / RUNS as f64, chi2_quantile(0.9995, RUNS as usize) / RUNS as f64);
    // The heading NEES every 100 s (after the first minute): 99.9 % interval of the mean of 32
    // χ²(1) values, each epoch tested (about 18 tests: a consistent filter fails one with
    // probability ≈ 2 %).
    let mut worst: (f64, f64) = (1.0, 0.0);
    for k in (60..n).step_by(100) {
        let nees = with.iter().map(|r| heading(r, k)).map(|(e, v)| e * e / v).sum::<f64>() / RUNS as f64;
        eprintln!("t = {:5.0} s: heading NEES {nees:.3} ({lo:.3} … {hi:.3}), σ {:.3}°", with[0].rows[k].out.t, heading(&with[0], k).1.sqrt());
        assert!(nees > lo && nees < hi, "heading NEES {nees} at t = {} s not in {lo} … {hi}", with[0].rows[k].out.t);
        if (nees - 1.0).abs() > (worst.0 - 1.0).abs() {
            worst = (nees, with[0].rows[k].out.t);
        }
    }
    eprintln!("worst heading NEES {:.3} at {} s", worst.0, worst.1);
    // The compass holds the heading well below its 5° start; without it the DVL alone leaves
    // it at degrees (same IMU and DVL errors: the compass has its own random stream).
    let sd_end = |rs: &[RunResult]| (rs.iter().map(|r| heading(r, n - 1).1).sum::<f64>() / rs.len() as f64).sqrt();
    let rms_end = |rs: &[RunResult]| (rs.iter().map(|r| heading(r, n - 1).0.powi(2)).sum::<f64>() / rs.len() as f64).sqrt();
    eprintln!(
        "at the end: with the compass heading σ {:.3}°, RMS error {:.3}°; without σ {:.3}°, RMS {:.3}°",
        sd_end(&with),
        rms_end(&with),
        sd_end(&without),
        rms_end(&without)
    );
    assert!(sd_end(&with) < 0.25 && sd_end(&without) > 4.0 * sd_end(&with));
    for (a, b) in with.iter().zip(&without) {
        assert_eq!(a.true_gyro_drift, b.true_gyro_drift);
        assert_eq!(a.true_dvl, b.true_dvl);
    }
    // The mean NIS of the headings used over all runs: χ²(N)/N, 99.9 %.
    let m = mc(&sc);
    let h = m.aids.as_ref().unwrap().heading.as_ref().unwrap();
    let used = h.emitted - h.not_used;
    let (nlo, nhi) = (chi2_quantile(0.0005, used as usize) / used as f64, chi2_quantile(0.9995, used as usize) / used as f64);
    eprintln!("headings: {} emitted, {used} used, mean NIS {:.4} ({nlo:.4} … {nhi:.4}), error before RMS {:.3}°", h.emitted, h.mean_nis_used, h.rms_error_before_deg);
    assert_eq!(h.emitted, RUNS * n as u64);
    assert!(h.mean_nis_used > nlo && h.mean_nis_used < nhi);
}

#[test]
fn a_compass_bias_the_filter_is_not_told_moves_the_heading_and_shows_in_the_position_nees() {
    let biased = Scenario::from_str(&text().replacen("bias = \"0 deg\"", "bias = \"2 deg\"", 1), "compass").unwrap();
    let fair = Scenario::from_str(&text(), "compass").unwrap();
    let (b, f) = (runs(&biased, 8), runs(&fair, 8));
    let n = b[0].rows.len();
    // Oracle: the bias. The compass pulls the heading to true + bias (its own NIS cannot see
    // it: nothing else measures the heading as well).
    let mean_end = b.iter().map(|r| heading(r, n - 1).0).sum::<f64>() / b.len() as f64;
    assert!((mean_end - 2.0).abs() < 0.3, "heading error at the end {mean_end}° with a 2° bias");
    let nees = |rs: &[RunResult]| rs.iter().map(|r| r.rows[n - 1].out.nees).sum::<f64>() / rs.len() as f64;
    eprintln!("position NEES at the end: biased compass {:.1}, fair {:.2}", nees(&b), nees(&f));
    assert!(nees(&b) > 10.0 * nees(&f), "{} vs {}", nees(&b), nees(&f));
}

#[test]
fn bad_heading_sensor_keys_are_refused_naming_the_key() {
    let t = text();
    for (from, to, key) in [
        ("interval = \"1 s\"      # a whole", "interval = \"1.5 s\"      # a whole", "heading_sensor.interval"),
        ("interval = \"1 s\"      # a whole", "interval = \"0 s\"      # a whole", "heading_sensor.interval"),
        ("sigma = \"0.5 deg\"", "sigma = \"0 deg\"", "heading_sensor.sigma"),
        ("sigma = \"0.5 deg\"", "sigma = \"0.5 m\"", "angle"),
        ("bias = \"0 deg\"", "bias = \"200 deg\"", "heading_sensor.bias"),
        ("bias = \"0 deg\"", "bias = \"0 deg\"\nlatency = \"1 s\"", "latency"),
    ] {
        assert!(t.contains(from), "{from}");
        let e = Scenario::from_str(&t.replacen(from, to, 1), "compass").unwrap_err().to_string();
        assert!(e.contains(key), "{to}: {e}");
    }
}
