//! `auvnav process --pd0 FILE`: dead reckoning from a DVL with its own compass (heading and
//! bottom-track velocity of each PD0 ensemble through [`crate::nav::dead_reckoning`]), with the
//! file's WinRiver II GPS used only as the reference it is compared with.
//!
//! Outputs in DIR: `summary.json`, `track.csv`, `gps_error.csv`, `track.geojson`, `track.svg`.

use crate::commands::pd0::read_file;
use crate::nav::dead_reckoning::{DeadReckoning, DrConfig, DrEpoch};
use crate::earth::local::LocalFrame;
use crate::filters::FilterKind;
use crate::formats::pd0::{iso_from_epoch, transform::bottom_velocity_earth, Pd0};
use crate::report::{num, output_dir, write_csv, write_json};
use crate::math::units::{parse_quantity, Dim};
use anyhow::{bail, Result};
use clap::Args;
use nalgebra::Vector2;
use serde_json::json;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

#[derive(Debug, Args)]
pub struct ProcessArgs {
    /// IMU + DVL (+ depth) CSV logs described by a configuration file (docs/formats.md):
    /// coarse alignment or given attitude, then the closed-loop SINS/DVL filter.
    pub config: Option<PathBuf>,
    /// Live: connect to a Water Linked DVL's JSON TCP port (HOST:PORT, the DVL serves 16171)
    /// and dead-reckon as its reports arrive, until it closes the connection (or --duration).
    #[arg(long, value_name = "HOST:PORT")]
    pub waterlinked: Option<String>,
    /// A recording of a Water Linked DVL's JSON stream (one report per line).
    #[arg(long, value_name = "FILE")]
    pub waterlinked_file: Option<PathBuf>,
    /// Live mode: stop after this long (with its unit, e.g. "10 min"); default: until the
    /// stream ends.
    #[arg(long)]
    pub duration: Option<String>,
    /// Live mode: stop when no data arrived for this long.
    #[arg(long, default_value = "10 s")]
    pub idle_timeout: String,
    /// Water Linked: a velocity report uses the latest position_local attitude only if it is
    /// at most this far from it in time.
    #[arg(long, default_value = "2 s")]
    pub max_attitude_age: String,
    /// A PD0 file from a DVL with its own compass: dead reckoning from its heading and bottom
    /// track; GPS in the file (WinRiver II) is used only as the reference.
    #[arg(long)]
    pub pd0: Option<PathBuf>,
    /// Magnetic declination added to the recorded heading, degrees, east positive.
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    pub declination: f64,
    /// Start latitude, degrees (only used when the file has no GPS; default 0).
    #[arg(long, allow_negative_numbers = true)]
    pub start_lat: Option<f64>,
    /// Start longitude, degrees (only used when the file has no GPS; default 0).
    #[arg(long, allow_negative_numbers = true)]
    pub start_lon: Option<f64>,
    /// Bottom-track velocity noise, 1σ per axis, with its unit.
    #[arg(long, default_value = "0.03 m/s")]
    pub bt_noise: String,
    /// Heading noise, 1σ, with its unit.
    #[arg(long, default_value = "1 deg")]
    pub heading_noise: String,
    /// Unmodelled acceleration, 1σ over one second (the white-acceleration PSD is its square
    /// times 1 s), with its unit.
    #[arg(long, default_value = "0.1 m/s^2")]
    pub accel_noise: String,
    /// Speeds above this are out of physical range for the vehicle: the ping is rejected.
    #[arg(long, default_value = "10 m/s")]
    pub max_speed: String,
    /// A time step longer than this is reported as a gap (the filter coasts through it).
    #[arg(long, default_value = "30 s")]
    pub max_gap: String,
    /// Form of the Kalman filter's covariance update.
    #[arg(long, value_enum, default_value_t = FilterKind::Joseph)]
    pub filter: FilterKind,
    /// Output folder (default ./auvnav-out/process-<file stem>).
    #[arg(long)]
    pub out: Option<PathBuf>,
}

fn qty(text: &str, dim: Dim, what: &str) -> Result<f64> {
    let v = parse_quantity(text, dim).map_err(|e| anyhow::anyhow!("--{what}: {e}"))?;
    if v < 0.0 {
        bail!("--{what}: must not be negative (\"{text}\")");
    }
    Ok(v)
}

pub fn run(a: &ProcessArgs) -> Result<()> {
    let sources = [a.pd0.is_some(), a.config.is_some(), a.waterlinked.is_some(), a.waterlinked_file.is_some()];
    if sources.iter().filter(|&&s| s).count() > 1 {
        bail!("give only one of CONFIG.toml, --pd0 FILE, --waterlinked HOST:PORT, --waterlinked-file FILE");
    }
    if let Some(h) = &a.waterlinked {
        return crate::commands::waterlinked::run(a, Some(h), None);
    }
    if let Some(f) = &a.waterlinked_file {
        return crate::commands::waterlinked::run(a, None, Some(f));
    }
    if let Some(c) = &a.config {
        return crate::commands::logs::run(c, a.out.as_deref());
    }
    match (&a.pd0, &a.config) {
        (Some(p), None) => run_pd0(a, p),
        (Some(_), Some(_)) => bail!("give either CONFIG.toml or --pd0 FILE, not both"),
        (None, Some(c)) => bail!(
            "{}: IMU + DVL processing from a configuration file is not in this build; use --pd0 FILE",
            c.display()
        ),
        (None, None) => bail!("nothing to process: give CONFIG.toml, --pd0 FILE, --waterlinked HOST:PORT or --waterlinked-file FILE"),
    }
}

/// A GPS fix on the instrument clock.
#[derive(Debug, Clone, Copy)]
pub struct RefFix {
    /// Instrument-clock time of the fix, s since 1970.
    pub t: f64,
    pub lat_deg: f64,
    pub lon_deg: f64,
    /// UTC time of day minus instrument time of day, s (the two clocks' offset).
    pub clock_offset_s: f64,
}

/// The file's GGA fixes, once each (WinRiver II repeats a fix in several ensembles and may
/// hold both a binary and a text copy), in time order. A fix arrived `delta_s` before its
/// ensemble.
pub fn reference_fixes(p: &Pd0) -> Vec<RefFix> {
    let mut out: Vec<RefFix> = Vec::new();
    let mut seen: std::collections::HashSet<(i64, i64, i64)> = std::collections::HashSet::new();
    for e in &p.ensembles {
        let te = e.variable.time.epoch_seconds();
        for f in &e.gga {
            let key = ((f.utc_seconds_of_day * 1000.0).round() as i64, (f.lat_deg * 1e7) as i64, (f.lon_deg * 1e7) as i64);
            if !seen.insert(key) {
                continue;
            }
            let t = te - f.delta_s;
            let tod = t.rem_euclid(86400.0);
            let off = (f.utc_seconds_of_day - tod + 43200.0).rem_euclid(86400.0) - 43200.0;
            out.push(RefFix { t, lat_deg: f.lat_deg, lon_deg: f.lon_deg, clock_offset_s: off });
        }
    }
    out.sort_by(|a, b| a.t.total_cmp(&b.t));
    out
}

/// Linear interpolation of the track's position at time t (None outside it).
fn position_at(track: &[DrEpoch], t: f64) -> Option<Vector2<f64>> {
    let (first, last) = (track.first()?, track.last()?);
    if t < first.t || t > last.t {
        return None;
    }
    // First epoch after t; k ≥ 1 because track[0].t ≤ t.
    let k = track.partition_point(|e| e.t <= t);
    if k == track.len() {
        return Some(last.pos);
    }
    let (a, b) = (&track[k - 1], &track[k]);
    Some(a.pos + (b.pos - a.pos) * ((t - a.t) / (b.t - a.t)))
}

/// What the run did with each ensemble, for the summary.
pub struct Pd0Run {
    pub track: Vec<DrEpoch>,
    /// Per track epoch: (ensemble index, beams used or 0, heading °).
    pub info: Vec<(usize, u8, f64)>,
    pub records_read: usize,
    pub records_used: usize,
    pub rejected: BTreeMap<String, usize>,
    pub gaps: Vec<(f64, f64)>,
}

/// Dead-reckon every ensemble of `p` in a local frame starting at the origin.
pub fn dead_reckon(p: &Pd0, cfg: DrConfig, declination: f64, max_speed: f64, max_gap: f64) -> Pd0Run {
    let mut rejected: BTreeMap<String, usize> = p.stats.rejected.clone();
    if p.stats.truncated.is_some() {
        *rejected.entry("truncated last ensemble".into()).or_default() += 1;
    }
    let mut dr = DeadReckoning::new(cfg, Vector2::zeros());
    let mut track = Vec::with_capacity(p.ensembles.len());
    let mut info = Vec::with_capacity(p.ensembles.len());
    let mut gaps = Vec::new();
    let mut used = 0;
    let mut last_t: Option<f64> = None;
    for (k, e) in p.ensembles.iter().enumerate() {
        let t = e.variable.time.epoch_seconds();
        if let Some(t0) = last_t {
            if t <= t0 {
                *rejected.entry("time not increasing".into()).or_default() += 1;
                continue;
            }
            if t - t0 > max_gap {
                gaps.push((t0, t));
            }
        }
        last_t = Some(t);
        let vl = &e.variable;
        // RDI's ranges: heading 0–359.99°, pitch and roll ±90° / ±180° (the u16/i16 fields
        // can hold more); outside them the attitude, and so the velocity's direction, is junk.
        let attitude_ok = (0.0..360.0).contains(&vl.heading_deg) && vl.pitch_deg.abs() <= 90.0 && vl.roll_deg.abs() <= 180.0;
        let meas = match (&e.bottom_track, bottom_velocity_earth(e, declination)) {
            _ if !attitude_ok => Err("attitude out of range"),
            (None, _) => Err("no bottom track"),
            (Some(_), None) => Err("bottom track invalid (fewer than 3 beams)"),
            (Some(_), Some(v)) => {
                // PD0 bottom track is the bottom's velocity relative to the instrument.
                let veh = -v.enu.xy();
                if !veh.norm().is_finite() || veh.norm() > max_speed {
                    Err("velocity out of range")
                } else {
                    Ok((veh, v.beams_used))
                }
            }
        };
        let (z, beams) = match meas {
            Ok((v, b)) => (Some(v), b),
            Err(reason) => {
                *rejected.entry(reason.into()).or_default() += 1;
                (None, 0)
            }
        };
        let ep = dr.step(t, z);
        if ep.updated {
            used += 1;
        } else if z.is_some() {
            *rejected.entry("filter update failed".into()).or_default() += 1;
        }
        track.push(ep);
        info.push((k, if ep.updated { beams } else { 0 }, e.variable.heading_deg));
    }
    Pd0Run { track, info, records_read: p.stats.candidates(), records_used: used, rejected, gaps }
}

/// Least-squares similarity between the estimated and the GPS displacements from the origin:
/// the rotation φ and scale s minimising Σ|g_k − s R(φ) e_k|² (closed form in complex numbers:
/// s e^{iφ} = Σ g_k ē_k / Σ |e_k|²). Returned as the heading correction that would remove the
/// rotation (clockwise positive, degrees: −φ) and the scale factor s. A DVL/compass user reads
/// them as "declination or compass misalignment of about this much" and "scale error".
pub fn similarity_fit(est: &[Vector2<f64>], gps: &[Vector2<f64>]) -> Option<(f64, f64)> {
    let (mut re, mut im, mut den) = (0.0, 0.0, 0.0);
    for (e, g) in est.iter().zip(gps) {
        re += g.x * e.x + g.y * e.y;
        im += g.y * e.x - g.x * e.y;
        den += e.norm_squared();
    }
    (den > 0.0).then(|| (-(im.atan2(re)).to_degrees(), (re * re + im * im).sqrt() / den))
}

fn path_length(pts: impl Iterator<Item = Vector2<f64>>) -> f64 {
    let v: Vec<_> = pts.collect();
    v.windows(2).map(|w| (w[1] - w[0]).norm()).sum()
}

/// `process --pd0 FILE`: everything from decoding to the output folder.
/// The dead-reckoning filter's settings from the options shared by every `process` mode that
/// dead-reckons a DVL (`--pd0`, Water Linked), with `--declination` checked.
pub fn dr_config(a: &ProcessArgs) -> Result<DrConfig> {
    let cfg = DrConfig {
        bt_sigma: qty(&a.bt_noise, Dim::Velocity, "bt-noise")?,
        heading_sigma: qty(&a.heading_noise, Dim::Angle, "heading-noise")?,
        accel_psd: qty(&a.accel_noise, Dim::Acceleration, "accel-noise")?.powi(2),
        pos0_sigma: 0.0,
        vel0_sigma: 5.0,
        filter: a.filter,
    };
    if cfg.bt_sigma == 0.0 {
        bail!("--bt-noise: must be positive (\"{}\"): a noiseless velocity leaves the filter nothing to weigh", a.bt_noise);
    }
    if !a.declination.is_finite() || a.declination.abs() > 180.0 {
        bail!("--declination {}: must be a finite angle within ±180 degrees", a.declination);
    }
    Ok(cfg)
}

pub fn run_pd0(a: &ProcessArgs, file: &Path) -> Result<()> {
    let cfg = dr_config(a)?;
    let max_speed = qty(&a.max_speed, Dim::Velocity, "max-speed")?;
    let max_gap = qty(&a.max_gap, Dim::Time, "max-gap")?;
    for (v, lim, name) in [(a.start_lat, 90.0, "start-lat"), (a.start_lon, 180.0, "start-lon")] {
        if let Some(x) = v {
            if !x.is_finite() || x.abs() > lim {
                bail!("--{name} {x}: must be within ±{lim} degrees");
            }
        }
    }
    let p = read_file(file)?;
    let stem = file.file_stem().map(|s| s.to_string_lossy().to_string()).unwrap_or_else(|| "pd0".into());
    let dir = output_dir(a.out.as_deref(), &format!("process-{stem}"))?;
    let run = dead_reckon(&p, cfg, a.declination.to_radians(), max_speed, max_gap);
    if run.track.is_empty() {
        bail!("{}: no ensemble with increasing time to navigate from", file.display());
    }
    let fixes = reference_fixes(&p);

    // Origin: the first GPS fix inside the track (the track is shifted to pass through it);
    // without GPS, the given start or 0°N 0°E.
    let (t_first, t_last) = (run.track[0].t, run.track.last().unwrap().t);
    let inside: Vec<RefFix> = fixes.iter().copied().filter(|f| f.t >= t_first && f.t <= t_last).collect();
    let (frame, shift, origin_source) = match inside.first() {
        Some(f0) => {
            let fr = LocalFrame::new(f0.lat_deg, f0.lon_deg);
            (fr, -position_at(&run.track, f0.t).unwrap_or_default(), "first GPS fix")
        }
        None => {
            let src = if a.start_lat.is_some() || a.start_lon.is_some() { "--start-lat/--start-lon" } else { "none (0°N 0°E)" };
            (LocalFrame::new(a.start_lat.unwrap_or(0.0), a.start_lon.unwrap_or(0.0)), Vector2::zeros(), src)
        }
    };
    let track: Vec<DrEpoch> = run.track.iter().map(|e| DrEpoch { pos: e.pos + shift, ..*e }).collect();

    // Errors against GPS at each fix's instrument time.
    let mut err_rows = Vec::new();
    let mut errs = Vec::new();
    let mut gps_pts = Vec::new();
    let mut pairs: (Vec<Vector2<f64>>, Vec<Vector2<f64>>) = (Vec::new(), Vec::new());
    for f in &inside {
        let g = frame.to_local(f.lat_deg, f.lon_deg);
        gps_pts.push(g);
        if let Some(est) = position_at(&track, f.t) {
            let err = (est - g).norm();
            errs.push(err);
            pairs.0.push(est);
            pairs.1.push(g);
            err_rows.push(vec![
                iso_from_epoch(f.t),
                format!("{:.3}", f.t - t_first),
                format!("{:.3}", g.x),
                format!("{:.3}", g.y),
                format!("{:.3}", est.x),
                format!("{:.3}", est.y),
                format!("{:.3}", err),
            ]);
        }
    }
    let gps_len = path_length(gps_pts.iter().copied());
    let dist = path_length(track.iter().map(|e| e.pos));
    let final_err = errs.last().copied();
    let rms = (!errs.is_empty()).then(|| (errs.iter().map(|e| e * e).sum::<f64>() / errs.len() as f64).sqrt());
    let max_err = errs.iter().copied().reduce(f64::max);
    let mut offsets: Vec<f64> = fixes.iter().map(|f| f.clock_offset_s).collect();
    offsets.sort_by(f64::total_cmp);
    let clock_offset = offsets.get(offsets.len() / 2).copied();

    // track.csv
    let rows = track.iter().zip(&run.info).map(|(e, &(k, beams, hdg))| {
        let (lat, lon) = frame.to_geo(&e.pos);
        vec![
            p.ensembles[k].variable.ensemble_number.to_string(),
            iso_from_epoch(e.t),
            format!("{:.3}", e.t - t_first),
            format!("{:.3}", e.pos.x),
            format!("{:.3}", e.pos.y),
            format!("{lat:.8}"),
            format!("{lon:.8}"),
            format!("{:.4}", e.vel.x),
            format!("{:.4}", e.vel.y),
            format!("{:.3}", e.pos_sigma.x),
            format!("{:.3}", e.pos_sigma.y),
            (e.updated as u8).to_string(),
            beams.to_string(),
            format!("{hdg:.2}"),
        ]
    });
    write_csv(
        &dir.join("track.csv"),
        &[
            "ensemble", "time", "t_s", "east_m", "north_m", "lat_deg", "lon_deg", "v_east_mps", "v_north_mps",
            "sigma_east_m", "sigma_north_m", "bt_used", "beams_used", "heading_deg",
        ],
        rows,
    )?;
    write_csv(
        &dir.join("gps_error.csv"),
        &["time", "t_s", "gps_east_m", "gps_north_m", "est_east_m", "est_north_m", "error_m"],
        err_rows,
    )?;

    // track.geojson: RFC 7946 positions are [lon, lat].
    let est_coords: Vec<_> = track.iter().map(|e| frame.to_geo(&e.pos)).map(|(la, lo)| json!([lo, la])).collect();
    let gps_coords: Vec<_> = inside.iter().map(|f| json!([f.lon_deg, f.lat_deg])).collect();
    let mut features = vec![json!({
        "type": "Feature",
        "properties": {"name": "dead reckoning", "source": file.display().to_string(), "stroke": "#1f77b4"},
        "geometry": {"type": "LineString", "coordinates": est_coords},
    })];
    if gps_coords.len() >= 2 {
        features.push(json!({
            "type": "Feature",
            "properties": {"name": "GPS (reference)", "stroke": "#d62728"},
            "geometry": {"type": "LineString", "coordinates": gps_coords},
        }));
    }
    write_json(&dir.join("track.geojson"), &json!({"type": "FeatureCollection", "features": features}))?;

    let est_xy: Vec<(f64, f64)> = track.iter().map(|e| (e.pos.x, e.pos.y)).collect();
    let gps_xy: Vec<(f64, f64)> = gps_pts.iter().map(|g| (g.x, g.y)).collect();
    crate::report::plot::track_plot(
        &dir.join("track.svg"),
        &format!("{} — dead reckoning vs GPS", file.file_name().map(|s| s.to_string_lossy()).unwrap_or_default()),
        &[("dead reckoning (DVL + compass)", &est_xy, crate::report::plot::PALETTE[0]), ("GPS (reference)", &gps_xy, crate::report::plot::PALETTE[1])],
    )?;

    let f0 = &p.ensembles[0].fixed;
    let rejected_total: usize = run.rejected.values().sum();
    let summary = json!({
        "file": file.display().to_string(),
        "instrument": {
            "serial_number": f0.serial_number,
            "firmware": format!("{}.{:02}", f0.firmware_version, f0.firmware_revision),
            "frequency_khz": f0.frequency_khz,
            "frame": f0.frame.name(),
            "beam_angle_deg": f0.beam_angle_deg,
            "heading_bias_eb_deg": f0.heading_bias_deg,
            "heading_alignment_ea_deg": f0.heading_alignment_deg,
        },
        "records_read": run.records_read,
        "records_used": run.records_used,
        "records_rejected": rejected_total,
        "rejected": run.rejected,
        "decode": {
            "bytes_total": p.stats.bytes_total,
            "bytes_skipped": p.stats.bytes_skipped,
            "false_headers": p.stats.false_headers,
            "checksum_valid_ensembles": p.stats.ensembles,
            "data_types": p.stats.data_types.iter().map(|(k, v)| (format!("{k:#06x}"), *v)).collect::<BTreeMap<_, _>>(),
            "unknown_data_types": p.stats.unknown_types.iter().map(|(k, v)| (format!("{k:#06x}"), *v)).collect::<BTreeMap<_, _>>(),
            "truncated": p.stats.truncated,
        },
        "gps_fixes": fixes.len(),
        "gps_fixes_in_track": inside.len(),
        "gps_path_length_m": num(gps_len),
        "gps_utc_minus_instrument_clock_s": clock_offset.map(num),
        "distance_m": num(dist),
        "duration_s": num(t_last - t_first),
        "start_time": iso_from_epoch(t_first),
        "end_time": iso_from_epoch(t_last),
        "time_reference": "instrument clock (local time of the DVL)",
        "gaps": run.gaps.iter().map(|(a, b)| json!({"from": iso_from_epoch(*a), "to": iso_from_epoch(*b), "length_s": b - a})).collect::<Vec<_>>(),
        "origin": {"lat_deg": frame.lat0, "lon_deg": frame.lon0, "source": origin_source},
        "declination_deg": a.declination,
        "final_error_vs_gps_m": final_err.map(num),
        "rms_error_vs_gps_m": rms.map(num),
        "max_error_vs_gps_m": max_err.map(num),
        "fit_vs_gps": similarity_fit(&pairs.0, &pairs.1).map(|(rot, scale)| json!({
            "heading_correction_deg": num(rot),
            "scale_factor": num(scale),
            "note": "diagnostic only, not applied: the rotation (clockwise +) and scale that best map the dead-reckoned track onto GPS",
        })),
        "percent_dt_final": final_err.filter(|_| gps_len > 0.0).map(|e| num(e / gps_len * 100.0)),
        "filter": {
            "kind": a.filter.name(),
            "bt_noise_mps": cfg.bt_sigma,
            "heading_noise_rad": cfg.heading_sigma,
            "accel_psd_m2_s3": cfg.accel_psd,
            "max_speed_mps": max_speed,
            "max_gap_s": max_gap,
        },
    });
    write_json(&dir.join("summary.json"), &summary)?;
    eprintln!(
        "{}: {} ensembles read, {} used, {} rejected; {} GPS fixes; distance {:.1} m over {:.0} s{}",
        file.display(),
        run.records_read,
        run.records_used,
        rejected_total,
        fixes.len(),
        dist,
        t_last - t_first,
        match (final_err, rms) {
            (Some(f), Some(r)) => format!(
                "; error vs GPS final {f:.1} m ({:.2} % of {gps_len:.0} m), RMS {r:.1} m",
                if gps_len > 0.0 { f / gps_len * 100.0 } else { f64::NAN }
            ),
            _ => String::new(),
        }
    );
    if run.records_used == 0 {
        eprintln!("warning: no ensemble had a usable bottom-track velocity; the track stays at its start");
    }
    eprintln!("outputs in {}", dir.display());
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn similarity_fit_recovers_a_known_rotation_and_scale() {
        // Oracle: GPS made from the estimate by a known clockwise heading error and scale.
        let est: Vec<Vector2<f64>> = (0..50).map(|k| Vector2::new(k as f64 * 3.0, (k as f64 * 0.2).sin() * 40.0)).collect();
        let (psi, s) = (12f64.to_radians(), 1.03);
        // A heading larger by ψ turns ENU vectors clockwise by ψ: R_z(−ψ).
        let gps: Vec<Vector2<f64>> = est
            .iter()
            .map(|e| s * Vector2::new(e.x * psi.cos() + e.y * psi.sin(), -e.x * psi.sin() + e.y * psi.cos()))
            .collect();
        let (rot, scale) = similarity_fit(&est, &gps).unwrap();
        assert!((rot - 12.0).abs() < 1e-9 && (scale - 1.03).abs() < 1e-12, "{rot} {scale}");
    }
}
