//! The noise self-check in `simulate` (issue 12, item 7; crate::analysis::noise_check): run 0's
//! innovations suggest the σ of each aid beside the declared one. In simulation the declared σ
//! is the simulated one, which is the oracle: every aid's suggestion must land near it —
//! DVL (0.01 m/s), USBL fixes (σ = 0.5 % of the slant range, at least 0.5 m, 5 % outliers of
//! 50 m that the robust spread must ignore) and compass headings (0.5°). The fixes' innovations
//! are metres north/east while the update is in latitude and longitude: their S and R must be in
//! metres too (before session 10 they were not, and the fix σ came out as 0 declared against
//! 6.5 m suggested, failing every run with fixes).

use auvnav::report::api::{simulate_toml, SimulateOptions};

fn scenario(name: &str) -> String {
    let t = std::fs::read_to_string(format!("{}/scenarios/{name}.toml", env!("CARGO_MANIFEST_DIR"))).unwrap();
    // The statistics do not depend on the IMU rate: 20 Hz is five times cheaper.
    t.replacen("rate = \"100 Hz\"", "rate = \"20 Hz\"", 1)
}

fn check(name: &str, aids: &[(&str, f64, &str)]) {
    let out = simulate_toml(&scenario(name), name, &SimulateOptions { runs: 1, ..Default::default() }).unwrap();
    let nc = out.summary["noise_check"].as_array().unwrap_or_else(|| panic!("{name}: no noise_check"));
    for (aid, declared, unit) in aids {
        let s = nc.iter().find(|s| s["aid"] == *aid).unwrap_or_else(|| panic!("{name}: no {aid} in {nc:?}"));
        let (d, sg, n) = (s["declared_sigma"].as_f64().unwrap(), s["suggested_sigma"].as_f64().unwrap(), s["innovations"].as_u64().unwrap());
        eprintln!("{name} {aid}: declared {d:.4} {unit}, suggested {sg:.4} {unit} ({n} innovations), NIS/dof {}", s["nis_per_dof"]);
        assert_eq!(s["unit"], *unit);
        // The declared σ is the scenario's (a median over the run for the fixes, whose σ
        // grows with the slant range).
        if *declared > 0.0 {
            assert!((d - declared).abs() < 1e-9 * declared, "{name} {aid}: declared {d} vs the scenario's {declared}");
        }
        // The robust spread of n innovations has a relative standard error ≈ 1.1/√n; with the
        // prior's share subtracted, 25 % is wide for n ≥ 500 and a wrong unit is off by 10⁶.
        assert!(n >= 500, "{name} {aid}: {n} innovations");
        assert!(sg > d / 1.25 && sg < d * 1.25, "{name} {aid}: suggested {sg} vs declared {d}");
        assert_eq!(s["flagged"], false);
    }
    assert_ne!(out.summary["verdict"], "failed", "{name}: {}", out.summary["verdict_reasons"]);
}

#[test]
fn the_suggested_sigma_of_each_aid_is_the_simulated_one() {
    check("usbl-survey", &[("dvl", 0.01, "m/s"), ("fix", 0.0, "m")]);
    check("compass", &[("dvl", 0.01, "m/s"), ("heading", 0.5, "deg")]);
}
