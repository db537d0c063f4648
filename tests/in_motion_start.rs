//! The in-motion start of a simulation (issue 12, item 3; `[initial] alignment_mode =
//! "in-motion"`, crate::sim::scenario::InMotionStart): the run's first window of IMU samples
//! and DVL pings goes to the navigator's in-motion alignment (crate::ins::oba), the filter
//! starts at the window's end. Each claim against an independent oracle:
//! - 32 runs of scenarios/in-motion.toml, each from its own random true heading in [0°, 360°)
//!   (the trajectory turned per run): the heading the alignment hands over against the
//!   trajectory generator's heading at the window's end (`Profile::kinematics`, not the
//!   closed loop's truth records): Σ(error/σ)² inside the 99 % χ²(32) interval of the
//!   alignment's own σ, every |error| within 4σ; the horizontal position NEES afterwards (2
//!   d.o.f., summed over the 32 runs) inside the 99 % χ²(64) interval at five checkpoints
//!   and on average;
//! - with the first turn inside the window (96 random headings): the same heading check, the
//!   σ carrying the body-fixed errors the turn swings round (crate::ins::oba, "The σ of the
//!   errors through the fit");
//! - every ping counted once (the window's as used by the alignment), the outputs start at
//!   the first DVL epoch after the window;
//! - bad combinations are refused naming the key.
//!
//! Re-measure: `cargo test --release --test in_motion_start -- --nocapture`.

use auvnav::filters::chi2_quantile;
use auvnav::sim::closed_loop::{self, RunOptions};
use auvnav::sim::scenario::Scenario;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

const RUNS: usize = 32;
const SEED: u64 = 2031;

fn text() -> String {
    std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/scenarios/in-motion.toml")).unwrap()
}

fn at_heading(deg: f64) -> Scenario {
    let t = text();
    assert!(t.contains("heading = \"237 deg\""));
    Scenario::from_str(&t.replacen("heading = \"237 deg\"", &format!("heading = \"{deg} deg\""), 1), "in-motion").unwrap()
}

fn wrap(a: f64) -> f64 {
    (a + std::f64::consts::PI).rem_euclid(2.0 * std::f64::consts::PI) - std::f64::consts::PI
}

#[test]
fn a_turn_inside_the_window_is_in_the_heading_sigma() {
    // 96 random headings (the first 32 those of the test below) with the first turn (90° at 3°/s) starting at 50 s, inside the
    // 120 s window: the turn swings the body-fixed errors round (the accelerometer bias, the
    // DVL's scale factor, offset and drift angle), and the σ must carry them (it did not
    // before session 12: mean (error/σ)² 2.10). Oracle: the trajectory's own heading.
    const TURN_RUNS: usize = 96;
    let mut rng = ChaCha8Rng::seed_from_u64(SEED);
    let headings: Vec<f64> = (0..TURN_RUNS).map(|_| rng.gen_range(0.0..360.0)).collect();
    let (mut z2, mut zmax, mut sig2) = (0.0, 0.0f64, 0.0);
    for (r, &h0) in headings.iter().enumerate() {
        let t = text();
        assert!(t.contains("duration = \"200 s\""));
        let t = t.replacen("heading = \"237 deg\"", &format!("heading = \"{h0} deg\""), 1).replacen("duration = \"200 s\"", "duration = \"50 s\"", 1);
        let sc = Scenario::from_str(&t, "in-motion, turn in the window").unwrap();
        let m = sc.in_motion.expect("an in-motion start");
        let truth = closed_loop::truth(&sc);
        let res = closed_loop::run_once(&sc, &truth, sc.filter.kind, SEED, r as u64, &RunOptions::default()).unwrap();
        let o = res.in_motion.expect("the alignment's solution");
        let e = wrap(o.solution.heading - sc.profile.kinematics(m.window).heading);
        let s = o.solution.sigma_heading;
        println!("run {r:2}: aligned error {:+.3}° (σ {:.3}°, {:+.2}σ)", e.to_degrees(), s.to_degrees(), e / s);
        z2 += (e / s).powi(2);
        zmax = zmax.max((e / s).abs());
        sig2 += s * s;
    }
    let n = TURN_RUNS as f64;
    let (lo, hi) = (chi2_quantile(0.005, TURN_RUNS) / n, chi2_quantile(0.995, TURN_RUNS) / n);
    println!("turn in the window, {TURN_RUNS} runs: RMS σ {:.3}°, mean (error/σ)² {:.3} (99 % interval {lo:.3} … {hi:.3}), max |error|/σ {zmax:.2}", (sig2 / n).sqrt().to_degrees(), z2 / n);
    assert!((lo..=hi).contains(&(z2 / n)), "mean (error/σ)² {} outside {lo} … {hi}", z2 / n);
    // The largest of 96 |error|/σ: beyond this with probability 0.001 (4.41σ).
    let zlim = chi2_quantile(1.0 - 0.001 / n, 1).sqrt();
    assert!(zmax < zlim, "a heading error of {zmax:.2}σ (limit {zlim:.2})");
}

#[test]
fn the_heading_from_any_start_is_within_its_sigma_and_the_position_stays_consistent() {
    let mut rng = ChaCha8Rng::seed_from_u64(SEED);
    let headings: Vec<f64> = (0..RUNS).map(|_| rng.gen_range(0.0..360.0)).collect();
    let (mut z2, mut err2, mut sig2, mut zmax) = (0.0, 0.0, 0.0, 0.0f64);
    let mut nees: Vec<f64> = Vec::new();
    let mut times: Vec<f64> = Vec::new();
    for (r, &h0) in headings.iter().enumerate() {
        let sc = at_heading(h0);
        let m = sc.in_motion.expect("an in-motion start");
        let truth = closed_loop::truth(&sc);
        let res = closed_loop::run_once(&sc, &truth, sc.filter.kind, SEED, r as u64, &RunOptions::default()).unwrap();
        let o = res.in_motion.expect("the alignment's solution");
        // The oracle: the trajectory's own heading at the hand-over time.
        assert!((o.solution.t - m.window).abs() < 1e-9, "hand-over at {} s", o.solution.t);
        let truth_heading = sc.profile.kinematics(m.window).heading;
        let e = wrap(o.solution.heading - truth_heading);
        assert!((e - o.heading_error).abs() < 1e-9, "run {r}: the run's own heading error {} vs {e}", o.heading_error);
        let s = o.solution.sigma_heading;
        z2 += (e / s).powi(2);
        zmax = zmax.max((e / s).abs());
        err2 += e * e;
        sig2 += s * s;
        println!("run {r:2}: true heading {:7.2}° at {:.0} s, aligned error {:+.3}° (σ {:.3}°, {:+.2}σ), {} pings", truth_heading.to_degrees().rem_euclid(360.0), m.window, e.to_degrees(), s.to_degrees(), e / s, o.solution.pings);
        // Every ping counted once; the window's used by the alignment.
        let c = &res.counts;
        assert_eq!(c.pings, c.updates + c.rejected + c.no_bottom_lock + c.dropouts + c.unused + c.alignment, "{c:?}");
        assert_eq!(c.alignment as usize, m.epochs);
        assert_eq!(o.solution.pings, m.epochs);
        assert_eq!(res.epochs.len(), sc.output_epochs());
        assert!((res.epochs[0].t - (m.window + sc.dvl.interval)).abs() < 1e-9, "first output at {} s", res.epochs[0].t);
        if nees.is_empty() {
            nees = vec![0.0; res.epochs.len()];
            times = res.epochs.iter().map(|e| e.t).collect();
        }
        for (s, ep) in nees.iter_mut().zip(&res.epochs) {
            *s += ep.nees;
        }
    }
    let n = RUNS as f64;
    let (lo, hi) = (chi2_quantile(0.005, RUNS) / n, chi2_quantile(0.995, RUNS) / n);
    println!(
        "{RUNS} runs: RMS heading error {:.3}°, RMS σ {:.3}°, mean (error/σ)² {:.3} (99 % interval {lo:.3} … {hi:.3}), max |error|/σ {zmax:.2}",
        (err2 / n).sqrt().to_degrees(),
        (sig2 / n).sqrt().to_degrees(),
        z2 / n
    );
    assert!((lo..=hi).contains(&(z2 / n)), "mean (error/σ)² {} outside {lo} … {hi}", z2 / n);
    assert!(zmax < 4.0, "a heading error of {zmax:.2}σ");
    // Position NEES: at each epoch Σ over runs ~ χ²(2·RUNS).
    let (nlo, nhi) = (chi2_quantile(0.005, 2 * RUNS) / n, chi2_quantile(0.995, 2 * RUNS) / n);
    let k = nees.len();
    let mean: Vec<f64> = nees.iter().map(|s| s / n).collect();
    let avg = mean.iter().sum::<f64>() / k as f64;
    let cps: Vec<usize> = (1..=5).map(|i| i * k / 5 - 1).collect();
    println!(
        "position NEES (2 if consistent; 99 % per epoch {nlo:.2} … {nhi:.2}): mean over epochs {avg:.3}; at {}",
        cps.iter().map(|&i| format!("{:.0} s {:.3}", times[i], mean[i])).collect::<Vec<_>>().join(", ")
    );
    assert!((nlo..=nhi).contains(&avg), "mean NEES {avg}");
    for &i in &cps {
        assert!((nlo..=nhi).contains(&mean[i]), "NEES {} at {} s", mean[i], times[i]);
    }
}

#[test]
fn bad_combinations_are_refused_naming_the_key() {
    let t = text();
    let refused = |doc: &str, words: &[&str]| {
        let e = format!("{:#}", Scenario::from_str(doc, "in-motion").expect_err("refused"));
        for w in words {
            assert!(e.contains(w), "{w:?} not in: {e}");
        }
    };
    // Replace inside `[initial]` only (the file's comments name the keys too).
    let edit = |from: &str, to: &str| {
        let (head, tail) = t.split_once("\n[initial]\n").unwrap();
        assert!(tail.contains(from), "{from}");
        format!("{head}\n[initial]\n{}", tail.replacen(from, to, 1))
    };
    let mode = "alignment_mode = \"in-motion\"";
    let window = "alignment = \"120 s\"";
    refused(&edit(mode, "alignment_mode = \"in-motion\"\nattitude = \"0.01 deg\"\n#"), &["initial.attitude", "in-motion"]);
    refused(&edit(mode, "alignment_mode = \"in-motion\"\nheading = \"1 deg\"\n#"), &["initial.heading", "in-motion"]);
    refused(&edit(window, "alignment = \"2000 s\""), &["initial.alignment", "mission"]);
    refused(&edit(window, "alignment = \"1800 s\""), &["initial.alignment", "mission"]);
    refused(&edit(window, "alignment = \"3 s\""), &["initial.alignment", "at least 5"]);
    refused(&edit(window, "alignment = \"120.5 s\""), &["initial.alignment", "whole number"]);
    refused(&edit(window, "alignment = \"0 s\""), &["initial.alignment"]);
    refused(&edit(window, "alignment = \"-5 s\""), &["initial.alignment"]);
    refused(&edit(window, "alignment = \"120 m\""), &["alignment"]);
    refused(&edit(mode, "#"), &["initial.alignment", "alignment_mode"]);
    refused(&edit(window, "attitude = \"0.01 deg\" #"), &["initial.alignment", "needs"]);
    refused(&edit(mode, "alignment_mode = \"at-rest\""), &["initial.alignment_mode", "not simulated"]);
    refused(&edit(mode, "alignment_mode = \"moving\""), &["initial.alignment_mode", "in-motion"]);
    refused(&edit(mode, "alignment_mode = \"in-motion\"\nalignment_window = \"120 s\"\n#"), &["alignment_window"]);
    // A tactical MEMS gyro cannot find North from the Earth rate (σ ≈ 14°).
    refused(&t.replacen("grade = \"navigation-grade\"", "grade = \"tactical-mems\"", 1), &["initial.alignment", "heading only to", "imu"]);
    // Without the in-motion keys the attitude is required, as before.
    let (head, tail) = t.split_once("\n[initial]\n").unwrap();
    let at_truth = format!("{head}\n[initial]\n{}", tail.replacen(mode, "#", 1).replacen(window, "#", 1));
    refused(&at_truth, &["initial.attitude", "required"]);
    let sc = Scenario::from_str(&at_truth.replacen("\n[initial]\n", "\n[initial]\nattitude = \"0.01 deg\"\n", 1), "in-motion").unwrap();
    assert!(sc.in_motion.is_none());
    assert_eq!(sc.first_epoch(), 0);
    assert_eq!(sc.output_epochs(), sc.epochs);
}
