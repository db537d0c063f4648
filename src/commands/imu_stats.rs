//! `auvnav imu-stats IMU.csv [--latitude DEG] [--points-per-decade N] [--out DIR]`: characterise a
//! stationary IMU log (crate::analysis::allan): `allan.csv` (the overlapping Allan deviation of
//! each axis), `allan.svg` (its log-log plot), `summary.json` (noise terms, directions, sample
//! intervals) and `imu.toml` (the `[imu]` table a process configuration needs).

use crate::analysis::allan::{imu_stats, imu_table, AXES};
use crate::formats::logs::read_imu;
use crate::report::{write_csv, write_json};
use anyhow::{bail, Context, Result};
use clap::Args;
use serde_json::json;
use std::path::PathBuf;

#[derive(Debug, Clone, Args)]
pub(crate) struct ImuStatsArgs {
    /// The IMU log (CSV, docs/formats.md), recorded at rest.
    pub imu: PathBuf,
    /// Latitude of the recording, degrees (for the accelerometer bias against normal gravity).
    #[arg(long, allow_hyphen_values = true)]
    pub latitude: Option<f64>,
    /// Cluster times per decade of τ.
    #[arg(long, default_value_t = 10)]
    pub points_per_decade: usize,
    /// Output folder (default: ./auvnav-out/imu-stats-<stem>) and --force.
    #[command(flatten)]
    pub out: crate::commands::options::OutArgs,
}

/// Run the command.
pub(crate) fn run(a: &ImuStatsArgs) -> Result<()> {
    if let Some(l) = a.latitude {
        if !(l.abs() <= 90.0) {
            bail!("--latitude must be within ±90 degrees, got {l}");
        }
    }
    if !(1..=100).contains(&a.points_per_decade) {
        bail!("--points-per-decade must be between 1 and 100, got {}", a.points_per_decade);
    }
    a.out.check()?;
    let (rows, acc) = read_imu(&a.imu)?;
    let stats = imu_stats(&rows, a.points_per_decade)
        .with_context(|| format!("{}: {} usable rows: at least 20 with a non-zero specific force are needed", a.imu.display(), rows.len()))?;
    let stem = a.imu.file_stem().map(|s| s.to_string_lossy().to_string()).unwrap_or_else(|| "imu".into());
    let dir = a.out.dir(&format!("imu-stats-{stem}"), &["allan.csv", "allan.svg", "summary.json", "imu.toml"])?;
    // allan.csv: τ, then σ per axis (gyros deg/h, accelerometers µg), clusters, relative σ.
    let (dph, ug) = (180.0 / std::f64::consts::PI * 3600.0, 1.0 / 9.80665e-6);
    let header = ["tau_s", "wx_deg_h", "wy_deg_h", "wz_deg_h", "fx_ug", "fy_ug", "fz_ug", "clusters", "rel_sigma"];
    let c0 = &stats.curves[0];
    let rows_out = (0..c0.len()).map(|k| {
        let mut r = vec![format!("{:.6}", c0[k].tau)];
        for (i, c) in stats.curves.iter().enumerate() {
            r.push(format!("{:.6e}", c[k].adev * if i < 3 { dph } else { ug }));
        }
        r.push(c0[k].clusters.to_string());
        r.push(format!("{:.4}", c0[k].rel_sigma));
        r
    });
    write_csv(&dir.join("allan.csv"), &header, rows_out)?;
    // allan.svg: log10 σ against log10 τ (plot::line_plot has linear axes).
    let x: Vec<f64> = c0.iter().map(|p| p.tau.log10()).collect();
    let ys: Vec<Vec<f64>> = stats.curves.iter().enumerate().map(|(i, c)| c.iter().map(|p| (p.adev * if i < 3 { dph } else { ug }).log10()).collect()).collect();
    let labels = ["ω x (deg/h)", "ω y (deg/h)", "ω z (deg/h)", "f x (µg)", "f y (µg)", "f z (µg)"];
    let curves: Vec<crate::report::plot::Curve> = (0..6)
        .map(|i| crate::report::plot::Curve { label: labels[i], x: &x, y: &ys[i], color: crate::report::plot::PALETTE[i], dashed: i >= 3 })
        .collect();
    crate::report::plot::line_plot(&dir.join("allan.svg"), &format!("Allan deviation — {}", a.imu.display()), "log10 τ (s)", "log10 σ(τ)", &curves, &[])?;
    let terms: serde_json::Map<String, serde_json::Value> = AXES
        .iter()
        .zip(&stats.terms)
        .enumerate()
        .map(|(i, (name, t))| {
            let v = match t {
                None => serde_json::Value::Null,
                Some(t) if i < 3 => json!({
                    "angle_random_walk_deg_sqrt_h": t.random_walk.to_degrees() * 60.0,
                    "random_walk_fit_points": t.random_walk_points,
                    "bias_instability_deg_h": t.bias_instability * dph,
                    "tau_min_s": t.tau_min,
                    "rel_sigma_at_min": t.min_rel_sigma,
                    "rate_random_walk_deg_h_sqrt_h": t.rate_random_walk.map(|k| k * dph * 60.0),
                }),
                Some(t) => json!({
                    "velocity_random_walk_ug_sqrt_hz": t.random_walk * ug,
                    "random_walk_fit_points": t.random_walk_points,
                    "bias_instability_ug": t.bias_instability * ug,
                    "tau_min_s": t.tau_min,
                    "rel_sigma_at_min": t.min_rel_sigma,
                    "acceleration_random_walk_ug_sqrt_s": t.rate_random_walk.map(|k| k * ug),
                }),
            };
            (name.to_string(), v)
        })
        .collect();
    write_json(
        &dir.join("summary.json"),
        &json!({
            "imu_log": a.imu.display().to_string(),
            "log": acc,
            "sample_intervals": stats.intervals,
            "noise_terms": terms,
            "directions": stats.directions,
            "notes": "noise terms read off the overlapping Allan deviation (docs/calibration.md); the directions are in the IMU's axes after the log's `frame` (rfu)",
        }),
    )?;
    let table = imu_table(&stats, a.latitude.map(f64::to_radians));
    std::fs::write(dir.join("imu.toml"), &table).with_context(|| format!("cannot write {}", dir.join("imu.toml").display()))?;
    let d = &stats.directions;
    eprintln!(
        "{}: {} rows over {:.0} s (median interval {:.5} s, {} gaps); |f| {:.4} m/s², IMU z axis {:.2}° from the vertical; |ω| {:.2} deg/h",
        a.imu.display(),
        stats.intervals.rows,
        stats.intervals.duration_s,
        stats.intervals.median_s,
        stats.intervals.gaps,
        d.gravity,
        d.z_tilt_deg,
        d.rate_norm_deg_h
    );
    print!("{table}");
    eprintln!("outputs in {}", dir.display());
    Ok(())
}
