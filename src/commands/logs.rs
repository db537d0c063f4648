//! `auvnav process CONFIG.toml [--out DIR]`: recorded IMU + DVL (+ depth) CSV logs
//! (crate::formats::logs, docs/formats.md) through the closed-loop SINS/DVL filter of
//! crate::sim::closed_loop — the same mechanization, 13-state model, innovation, gate and feedback
//! as `auvnav simulate`, driven by measured samples instead of simulated ones.
//!
//! Per DVL row k (filter epoch, interval T_k = t_k − t_{k−1}, not necessarily constant):
//! time update with Φ, Q_k by Van Loan over T_k from the model's continuous noise densities
//! (a recorded log's ping interval varies, so the seed's fixed-T series is not used); the IMU
//! rows of (t_{k−1}, t_k] in pairs through the strapdown, depth rows damping the vertical
//! channel; then the ping's innovation, χ² gate, update and feedback.
//!
//! IMU rows sit on the grid of the configured rate: a row more than half an interval off the
//! grid is rejected; a missing row (gap) is filled by holding the next row's rate and force,
//! up to `imu.max_gap` — a longer gap stops the run (the strapdown cannot bridge it).
//!
//! Initial attitude: given in `[start]`, or a coarse alignment over the first
//! `start.alignment` seconds, the vehicle stationary (module [`crate::ins::alignment`]).

use crate::filters::gate::DEFAULT_GATE;
use crate::aiding::dvl::dvl_innovation;
use crate::nav::model::{feedback, Corrections, FilterModel};
use crate::earth::local::LocalFrame;
use crate::math::discretize::van_loan;
use crate::aiding::depth::{DepthModel, DepthSpec};
use crate::aiding::dvl::DvlSpec;
use crate::earth::{EarthModel, SphericalEarth, Wgs84};
use crate::ins::error_model::{idx, system_matrix, StateMatrix, StateVector};
use crate::filters::make_filter;
use crate::ins::imu_model::ImuModel;
use crate::formats::logs::{read_depth, read_dvl, read_imu, DepthRow, ImuRow, LogStats};
use crate::ins::{dcm_from_euler, euler_from_dcm, NavState};
use crate::report::{num, output_dir, write_csv, write_json};
use crate::sim::scenario::{parse_filter_kind, EarthChoice, FilterSpec, ImuSpec, Initial, InitialSpec};
use crate::ins::strapdown::Strapdown;
use crate::math::units::{Angle, Length, Qty, Time};
use anyhow::{bail, Context, Result};
use nalgebra::{Matrix2, Vector2, Vector3};
use serde::Deserialize;
use serde_json::json;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LogFiles {
    /// Paths relative to the configuration file's folder.
    pub imu: PathBuf,
    pub dvl: PathBuf,
    pub depth: Option<PathBuf>,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StartSpec {
    pub latitude: Qty<Angle>,
    pub longitude: Qty<Angle>,
    /// Start depth, positive down (default 0, or the first depth row).
    pub depth: Option<Qty<Length>>,
    /// Initial attitude; give all three, or `alignment`.
    pub heading: Option<Qty<Angle>>,
    pub pitch: Option<Qty<Angle>>,
    pub roll: Option<Qty<Angle>>,
    /// Coarse alignment over this stationary start of the IMU log.
    pub alignment: Option<Qty<Time>>,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ImuLogSpec {
    #[serde(flatten)]
    pub model: ImuSpec,
    /// Longest run of missing IMU rows filled by holding (default 5 sample intervals).
    pub max_gap: Option<Qty<Time>>,
}

/// The configuration file.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LogsConfig {
    #[serde(default)]
    pub description: String,
    #[serde(default)]
    pub earth: EarthChoice,
    pub logs: LogFiles,
    pub start: StartSpec,
    /// The IMU's rate and error model (grade and/or triads, as in a scenario file).
    pub imu: ImuLogSpec,
    /// The DVL's error model for the filter (as in a scenario; `interval` is the nominal one).
    pub dvl: DvlSpec,
    pub depth_sensor: Option<DepthSpec>,
    pub initial: InitialSpec,
    #[serde(default)]
    pub filter: FilterSpec,
}

/// One row of track.csv.
struct TrackRow {
    t: f64,
    nav: NavState,
    sigma_n: f64,
    sigma_e: f64,
    status: &'static str,
    nis: f64,
}

fn resolve(path: &Path, base: &Path, key: &str) -> Result<PathBuf> {
    let p = if path.is_absolute() { path.to_path_buf() } else { base.join(path) };
    if !p.exists() {
        bail!("`logs.{key}` = {}: no such file ({})", path.display(), p.display());
    }
    Ok(p)
}

pub fn run(config: &Path, out: Option<&Path>) -> Result<()> {
    let text = std::fs::read_to_string(config).with_context(|| format!("cannot read configuration {}", config.display()))?;
    let cfg: LogsConfig = toml::from_str(&text).with_context(|| format!("in configuration {}", config.display()))?;
    let base = config.parent().map(Path::to_path_buf).unwrap_or_default();
    let ctx = || format!("in configuration {}", config.display());
    let imu_path = resolve(&cfg.logs.imu, &base, "imu").with_context(ctx)?;
    let dvl_path = resolve(&cfg.logs.dvl, &base, "dvl").with_context(ctx)?;
    let depth_path = cfg.logs.depth.as_ref().map(|d| resolve(d, &base, "depth")).transpose().with_context(ctx)?;
    let stem = config.file_stem().map(|s| s.to_string_lossy().to_string()).unwrap_or_else(|| "logs".into());
    let dir = output_dir(out, &format!("process-{stem}"))?;
    match cfg.earth {
        EarthChoice::Seed => run_in(SphericalEarth::SEED, &cfg, config, &imu_path, &dvl_path, depth_path.as_deref(), &dir),
        EarthChoice::Wgs84 => run_in(Wgs84, &cfg, config, &imu_path, &dvl_path, depth_path.as_deref(), &dir),
    }
}

fn imu_model(s: &ImuSpec) -> Result<ImuModel> {
    let mut imu = match &s.grade {
        Some(g) => crate::ins::imu_model::grade(g).context("in `imu.grade`")?,
        None => {
            if s.gyro.is_none() || s.accel.is_none() {
                bail!("`imu` needs a `grade` or both `[imu.gyro]` and `[imu.accel]` tables");
            }
            ImuModel::PERFECT
        }
    };
    if let Some(g) = &s.gyro {
        imu.gyro = g.si();
    }
    if let Some(ac) = &s.accel {
        imu.accel = ac.si();
    }
    imu.validate("imu")?;
    Ok(imu)
}

#[allow(clippy::too_many_arguments)]
fn run_in<E: EarthModel + Copy>(
    earth: E,
    cfg: &LogsConfig,
    config: &Path,
    imu_path: &Path,
    dvl_path: &Path,
    depth_path: Option<&Path>,
    dir: &Path,
) -> Result<()> {
    let imu = imu_model(&cfg.imu.model).with_context(|| format!("in configuration {}", config.display()))?;
    let rate = cfg.imu.model.rate.si;
    if !(rate > 0.0) {
        bail!("{}: `imu.rate` must be positive", config.display());
    }
    let dt = 1.0 / rate;
    let dvl_model = cfg.dvl.model().with_context(|| format!("in configuration {}", config.display()))?;
    let depth_model = match &cfg.depth_sensor {
        Some(d) => d.model()?,
        None => DepthModel::DEFAULT,
    };
    let initial = Initial {
        position: cfg.initial.position.si,
        velocity: cfg.initial.velocity.si,
        tilt: cfg.initial.attitude.si,
        heading: cfg.initial.heading.map(|q| q.si).unwrap_or(cfg.initial.attitude.si),
    };
    let kind = parse_filter_kind(cfg.filter.kind.as_deref().unwrap_or("joseph"))?;
    let gate = match cfg.filter.gate.map(|q| q.si) {
        None => Some(DEFAULT_GATE),
        Some(0.0) => None,
        Some(g) if g > 0.0 => Some(g),
        Some(g) => bail!("`filter.gate` must be positive (or 0 to disable), got {g}"),
    };
    let max_gap = cfg.imu.max_gap.map(|q| q.si).unwrap_or(5.0 * dt);
    let s = &cfg.start;
    let (lat0, lon0) = (s.latitude.si, s.longitude.si);
    if !(lat0.abs() <= std::f64::consts::FRAC_PI_2 && lon0.abs() <= std::f64::consts::PI) {
        bail!("{}: `start.latitude`/`start.longitude` out of range", config.display());
    }

    let (imu_rows, mut imu_st) = read_imu(imu_path)?;
    let (dvl_rows, mut dvl_st) = read_dvl(dvl_path)?;
    let (depth_rows, depth_st) = match depth_path {
        Some(p) => {
            let (r, st) = read_depth(p)?;
            (r, Some(st))
        }
        None => (Vec::new(), None),
    };
    if imu_rows.len() < 4 {
        bail!("{}: fewer than 4 usable IMU rows", imu_path.display());
    }

    // IMU rows on the sample grid; gaps filled by holding up to max_gap.
    let t_grid0 = imu_rows[0].t;
    let mut grid: Vec<ImuRow> = Vec::with_capacity(imu_rows.len());
    let mut filled = 0usize;
    let mut k_prev: i64 = -1;
    for r in &imu_rows {
        let kf = (r.t - t_grid0) / dt;
        let k = kf.round() as i64;
        if (kf - k as f64).abs() > 0.5 - 1e-9 || k <= k_prev {
            imu_st.unuse(r.line, "off the sample grid", format!("time {} s is not on the {rate} Hz grid after the previous row", r.t));
            continue;
        }
        let missing = (k - k_prev - 1) as usize;
        if k_prev >= 0 && missing > 0 {
            if missing as f64 * dt > max_gap + 1e-9 {
                bail!(
                    "{} line {}: gap of {:.3} s ({missing} missing IMU rows) before this row exceeds `imu.max_gap` = {max_gap} s: the strapdown cannot bridge it",
                    imu_path.display(),
                    r.line,
                    missing as f64 * dt
                );
            }
            for _ in 0..missing {
                grid.push(*r);
            }
            filled += missing;
        }
        grid.push(*r);
        k_prev = k;
    }

    // Start: attitude given or aligned.
    let depth0 = s.depth.map(|d| d.si).or(depth_rows.first().map(|d| d.depth)).unwrap_or(0.0);
    let given = (s.heading, s.pitch, s.roll);
    let (c_bn, start_idx, how) = match (s.alignment, given) {
        (Some(_), (Some(_), _, _) | (_, Some(_), _) | (_, _, Some(_))) => {
            bail!("{}: give either `start.alignment` or `start.heading`/`pitch`/`roll`, not both", config.display())
        }
        (Some(al), _) => {
            let n = (al.si / dt).round() as usize;
            if n < 2 || n >= grid.len() {
                bail!("{}: `start.alignment` = {} s needs between 2 IMU rows and the whole log", config.display(), al.si);
            }
            let fm: Vector3<f64> = grid[..n].iter().map(|r| r.f).sum::<Vector3<f64>>() / n as f64;
            let wm: Vector3<f64> = grid[..n].iter().map(|r| r.w).sum::<Vector3<f64>>() / n as f64;
            let g = earth.gravity(lat0, -depth0);
            if (fm.norm() - g).abs() > 0.05 * g || wm.norm() > 10.0 * Wgs84::OMEGA {
                bail!(
                    "{}: the first {} s are not stationary (mean |f| {:.3} m/s² vs g {g:.3}, mean |ω| {:.2e} rad/s): give start.heading/pitch/roll",
                    imu_path.display(),
                    al.si,
                    fm.norm(),
                    wm.norm()
                );
            }
            let c = crate::ins::alignment::triad(&fm, &wm, lat0).context("coarse alignment failed (parallel vectors)")?;
            (c, n, "coarse alignment (leveling + gyrocompassing)")
        }
        (None, (Some(h), Some(p), Some(r))) => (dcm_from_euler(h.si, p.si, r.si), 0, "given in [start]"),
        _ => bail!("{}: give `start.alignment` or all of `start.heading`, `pitch`, `roll`", config.display()),
    };
    // The mechanization consumes pairs from start_idx; its first epoch time is the time the
    // first sample's interval began.
    let t_start = grid[start_idx].t - dt;
    let nav0 = NavState { lat: lat0, lon: lon0, h: -depth0, vel: Vector3::zeros(), c_bn };
    let fmodel = FilterModel::from_models(&imu, &dvl_model, &initial, &earth, lat0);
    let mut sd = Strapdown::new(earth, &nav0, dt);
    let mut filter = make_filter::<f64, 13, 2>(kind, StateVector::zeros(), StateMatrix::from_diagonal(&fmodel.p0));
    let r_mat = Matrix2::identity() * fmodel.r;
    let lever = Vector3::from(dvl_model.lever_arm);
    let tc = depth_model.loop_time_constant;
    let (k1, k2) = (2.0 / tc, 1.0 / (tc * tc));
    let mut corr = Corrections::default();
    let zero = StateVector::zeros();
    let mut nav_prev = sd.nav_state();
    let mut f_prev = Vector3::new(0.0, 0.0, earth.gravity(lat0, -depth0));
    let mut last_rate = grid[start_idx].w;
    let mut j = start_idx;
    let mut di = depth_rows.partition_point(|d| d.t <= t_start);
    let mut t_prev = t_start;
    let mut t_mech = t_start;
    let mut last_depth_t: Option<f64> = None;
    let mut track: Vec<TrackRow> = vec![TrackRow { t: t_start, nav: nav0, sigma_n: initial.position, sigma_e: initial.position, status: "start", nis: f64::NAN }];
    let mut counts: BTreeMap<&'static str, usize> = BTreeMap::new();
    let mut depth_used = 0usize;
    let mut gaps: Vec<(f64, f64)> = Vec::new();

    for row in dvl_rows.iter() {
        if row.t <= t_start {
            dvl_st.unuse(row.line, "before the navigation start", format!("time {} s before the start {} s (alignment)", row.t, t_start));
            continue;
        }
        if j + 1 >= grid.len() {
            dvl_st.unuse(row.line, "after the end of the IMU log", format!("time {} s after the last IMU row", row.t));
            continue;
        }
        let tk = row.t;
        let step = tk - t_prev;
        if step > 5.0 * dvl_model.interval {
            gaps.push((t_prev, tk));
        }
        // 1. Time update over the actual interval.
        let amat = system_matrix(&earth, &nav_prev, &f_prev, &fmodel.tau);
        let (phi, q) = van_loan(&amat, &StateMatrix::from_diagonal(&fmodel.qc), step);
        filter.predict(&phi, &q);
        // 2. Mechanization: IMU pairs whose end time is ≤ t_k; depth rows as their time passes.
        while j + 1 < grid.len() && grid[j + 1].t <= tk + 1e-9 {
            let (r1, r2) = (&grid[j], &grid[j + 1]);
            let dth1 = (r1.w - corr.gyro) * dt;
            let dth2 = (r2.w - corr.gyro) * dt;
            sd.update(&dth1, &(r1.f * dt), &dth2, &(r2.f * dt));
            last_rate = r2.w - corr.gyro;
            t_mech = r2.t;
            j += 2;
            while di < depth_rows.len() && depth_rows[di].t <= t_mech {
                let d: &DepthRow = &depth_rows[di];
                let interval = last_depth_t.map(|t0| d.t - t0).unwrap_or(depth_model.interval).min(10.0 * depth_model.interval);
                sd.damp_vertical(-d.depth, k1, k2, interval);
                last_depth_t = Some(d.t);
                depth_used += 1;
                di += 1;
            }
        }
        // 3. The ping.
        let nav = sd.nav_state();
        let mut nis = f64::NAN;
        let status = match &row.v {
            None => {
                dvl_st.unuse(row.line, "invalid (no bottom lock)", "valid = 0: the filter coasts");
                "no-bottom-lock"
            }
            Some(v) => {
                let (z, h) = dvl_innovation(&earth, &nav, v, &corr, &last_rate, &lever);
                let p = filter.covariance();
                let sm = h * p * h.transpose() + r_mat;
                let ni = sm.try_inverse().map(|si| (z.transpose() * si * z)[0]).unwrap_or(f64::INFINITY);
                nis = ni;
                if gate.is_some_and(|g| ni > g) {
                    dvl_st.unuse(row.line, "rejected by the χ² gate", format!("NIS {ni:.1}"));
                    "rejected"
                } else {
                    match filter.update(&z, &h, &r_mat) {
                        Ok(_) => {
                            let x = filter.state();
                            feedback(&mut sd, &mut corr, &x);
                            filter.set_state(&zero);
                            "updated"
                        }
                        Err(_) => {
                            dvl_st.unuse(row.line, "filter update failed", "the Kalman update failed");
                            "failed"
                        }
                    }
                }
            }
        };
        *counts.entry(status).or_default() += 1;
        let decay = |tau: f64| (-step / tau).exp();
        corr.gyro *= decay(fmodel.tau.gyro[0]);
        corr.dvl_offset *= decay(fmodel.tau.dvl_offset);
        corr.drift_angle *= decay(fmodel.tau.drift_angle);
        f_prev = sd.take_specific_force().unwrap_or(f_prev);
        nav_prev = sd.nav_state();
        t_prev = tk;
        let p = filter.covariance();
        let rm = earth.meridian_radius(nav_prev.lat) + nav_prev.h;
        let rn = (earth.transverse_radius(nav_prev.lat) + nav_prev.h) * nav_prev.lat.cos();
        track.push(TrackRow {
            t: tk,
            nav: nav_prev,
            sigma_n: p[(idx::LAT, idx::LAT)].max(0.0).sqrt() * rm,
            sigma_e: p[(idx::LON, idx::LON)].max(0.0).sqrt() * rn,
            status,
            nis,
        });
    }
    // After the last ping the INS runs on to the end of the IMU log (the filter only
    // predicts), so that every IMU row is mechanized.
    if j + 1 < grid.len() && track.len() > 1 {
        while j + 1 < grid.len() {
            let (r1, r2) = (&grid[j], &grid[j + 1]);
            sd.update(&((r1.w - corr.gyro) * dt), &(r1.f * dt), &((r2.w - corr.gyro) * dt), &(r2.f * dt));
            t_mech = r2.t;
            j += 2;
            while di < depth_rows.len() && depth_rows[di].t <= t_mech {
                let d: &DepthRow = &depth_rows[di];
                let interval = last_depth_t.map(|t0| d.t - t0).unwrap_or(depth_model.interval).min(10.0 * depth_model.interval);
                sd.damp_vertical(-d.depth, k1, k2, interval);
                last_depth_t = Some(d.t);
                depth_used += 1;
                di += 1;
            }
        }
        let step = t_mech - t_prev;
        if step > 0.0 {
            let amat = system_matrix(&earth, &nav_prev, &f_prev, &fmodel.tau);
            let (phi, q) = van_loan(&amat, &StateMatrix::from_diagonal(&fmodel.qc), step);
            filter.predict(&phi, &q);
            let nav = sd.nav_state();
            let p = filter.covariance();
            let rm = earth.meridian_radius(nav.lat) + nav.h;
            let rn = (earth.transverse_radius(nav.lat) + nav.h) * nav.lat.cos();
            track.push(TrackRow {
                t: t_mech,
                nav,
                sigma_n: p[(idx::LAT, idx::LAT)].max(0.0).sqrt() * rm,
                sigma_e: p[(idx::LON, idx::LON)].max(0.0).sqrt() * rn,
                status: "end-of-imu-log",
                nis: f64::NAN,
            });
        }
    }
    // An odd last IMU row cannot make a pair for the two-sample mechanization.
    if j < grid.len() && track.len() > 1 {
        imu_st.unuse(grid[j].line, "unpaired last row", "the mechanization takes rows in pairs");
    }
    // Depth rows outside the mechanized span are counted, not silently dropped.
    let mut depth_st = depth_st;
    if let Some(st) = depth_st.as_mut() {
        for d in depth_rows.iter() {
            if d.t <= t_start || d.t > t_mech {
                st.unuse(d.line, "outside the navigated span", format!("time {} s outside {t_start} … {t_mech} s", d.t));
            }
        }
    }
    if track.len() < 2 {
        bail!("{}: no DVL row inside the IMU log after the start: nothing to navigate", dvl_path.display());
    }

    // Outputs.
    let frame = LocalFrame::new(lat0.to_degrees(), lon0.to_degrees());
    let en: Vec<Vector2<f64>> = track.iter().map(|r| frame.to_local(r.nav.lat.to_degrees(), r.nav.lon.to_degrees())).collect();
    let dist: f64 = en.windows(2).map(|w| (w[1] - w[0]).norm()).sum();
    let rows = track.iter().zip(&en).map(|(r, p)| {
        let (hd, pt, rl) = euler_from_dcm(&r.nav.c_bn);
        vec![
            format!("{:.3}", r.t),
            format!("{:.9}", r.nav.lat.to_degrees()),
            format!("{:.9}", r.nav.lon.to_degrees()),
            format!("{:.3}", p.x),
            format!("{:.3}", p.y),
            format!("{:.3}", -r.nav.h),
            format!("{:.4}", r.nav.vel.x),
            format!("{:.4}", r.nav.vel.y),
            format!("{:.4}", r.nav.vel.z),
            format!("{:.4}", hd.to_degrees()),
            format!("{:.4}", pt.to_degrees()),
            format!("{:.4}", rl.to_degrees()),
            format!("{:.3}", r.sigma_e),
            format!("{:.3}", r.sigma_n),
            r.status.to_string(),
            if r.nis.is_finite() { format!("{:.3}", r.nis) } else { String::new() },
        ]
    });
    write_csv(
        &dir.join("track.csv"),
        &[
            "time_s", "lat_deg", "lon_deg", "east_m", "north_m", "depth_m", "v_east_mps", "v_north_mps", "v_up_mps", "heading_deg",
            "pitch_deg", "roll_deg", "sigma_east_m", "sigma_north_m", "dvl", "nis",
        ],
        rows,
    )?;
    let coords: Vec<_> = track.iter().map(|r| json!([r.nav.lon.to_degrees(), r.nav.lat.to_degrees()])).collect();
    write_json(
        &dir.join("track.geojson"),
        &json!({"type": "FeatureCollection", "features": [{
            "type": "Feature",
            "properties": {"name": "SINS/DVL", "source": config.display().to_string(), "stroke": "#1f77b4"},
            "geometry": {"type": "LineString", "coordinates": coords},
        }]}),
    )?;
    let xy: Vec<(f64, f64)> = en.iter().map(|p| (p.x, p.y)).collect();
    crate::report::plot::track_plot(
        &dir.join("track.svg"),
        &format!("{} — SINS/DVL", config.file_name().map(|s| s.to_string_lossy()).unwrap_or_default()),
        &[("SINS/DVL closed loop", &xy, crate::report::plot::PALETTE[0])],
    )?;

    let logs: Vec<&LogStats> = [Some(&imu_st), Some(&dvl_st), depth_st.as_ref()].into_iter().flatten().collect();
    let mut rejected: BTreeMap<String, usize> = BTreeMap::new();
    for (name, st) in [("imu", Some(&imu_st)), ("dvl", Some(&dvl_st)), ("depth", depth_st.as_ref())] {
        if let Some(st) = st {
            for (k, v) in &st.rejected {
                *rejected.entry(format!("{name}: {k}")).or_default() += v;
            }
        }
    }
    let read: usize = logs.iter().map(|s| s.records_read).sum();
    let used: usize = logs.iter().map(|s| s.records_used).sum();
    let (t_a, t_b) = (track[0].t, track.last().unwrap().t);
    let (h0, p0, r0) = euler_from_dcm(&c_bn);
    let summary = json!({
        "config": config.display().to_string(),
        "description": cfg.description,
        "records_read": read,
        "records_used": used,
        "records_rejected": rejected.values().sum::<usize>(),
        "rejected": rejected,
        "logs": {
            "imu": imu_st,
            "dvl": dvl_st,
            "depth": depth_st,
        },
        "imu_rows_filled_across_gaps": filled,
        "alignment_imu_rows": start_idx,
        "depth_updates": depth_used,
        "dvl_epochs": counts,
        "gps_fixes": 0,
        "distance_m": num(dist),
        "duration_s": num(t_b - t_a),
        "start_time_s": t_a,
        "end_time_s": t_b,
        "gaps": gaps.iter().map(|(a, b)| json!({"from_s": a, "to_s": b, "length_s": b - a})).collect::<Vec<_>>(),
        "initial_attitude": {"source": how, "heading_deg": h0.to_degrees(), "pitch_deg": p0.to_degrees(), "roll_deg": r0.to_degrees()},
        "start": {"lat_deg": lat0.to_degrees(), "lon_deg": lon0.to_degrees(), "depth_m": depth0},
        "final": {
            "lat_deg": track.last().unwrap().nav.lat.to_degrees(),
            "lon_deg": track.last().unwrap().nav.lon.to_degrees(),
            "sigma_east_m": track.last().unwrap().sigma_e,
            "sigma_north_m": track.last().unwrap().sigma_n,
        },
        "estimated_sensor_errors": {
            "gyro_drift_deg_h": (corr.gyro * (180.0 / std::f64::consts::PI * 3600.0)).as_slice(),
            "dvl_offset_mps": corr.dvl_offset,
            "drift_angle_deg": corr.drift_angle.to_degrees(),
            "scale_factor": corr.scale,
        },
        "filter": {"kind": kind.name(), "discretisation": "van-loan (actual ping interval)", "gate": gate, "imu_rate_hz": rate},
    });
    write_json(&dir.join("summary.json"), &summary)?;
    eprintln!(
        "{}: {read} records read, {used} used, {} rejected; distance {dist:.1} m over {:.0} s; final σ E/N {:.2}/{:.2} m",
        config.display(),
        rejected.values().sum::<usize>(),
        t_b - t_a,
        track.last().unwrap().sigma_e,
        track.last().unwrap().sigma_n
    );
    for st in &logs {
        for m in st.messages.iter().take(5) {
            eprintln!("  rejected: {m}");
        }
    }
    eprintln!("outputs in {}", dir.display());
    Ok(())
}
