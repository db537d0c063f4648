//! The DVL–IMU clock offset, estimated from the logs before the run.
//!
//! A DVL measures the velocity of the vehicle in its body frame, v^b; an IMU measures the
//! specific force f^b and the rate ω^b. In the body frame (Earth rate and transport rate
//! neglected, ≲ 1e-4 m/s² at AUV speeds)
//!
//!   dv^b/dt = f^b + g^b − ω^b × v^b,
//!
//! where g^b, gravity in the body frame, changes only as the vehicle pitches and rolls. Over the
//! interval between the DVL rows k−1 and k+1 (times t_{k∓1} on the DVL's clock) the central
//! difference of the DVL velocities is the mean of dv/dt, so with the IMU's means over the same
//! interval shifted by τ onto the IMU's clock (f̄_k(τ), ω̄_k(τ), from the running integrals of
//! the rows),
//!
//!   r_k(τ) = (v_{k+1} − v_{k−1}) / (t_{k+1} − t_{k−1}) + ω̄_k(τ) × v_k − f̄_k(τ)  ≈ g^b(t_k)
//!
//! is slowly varying at the right τ and carries the vehicle's accelerations and turns (mis-timed)
//! at any other. The estimate τ̂ minimises J(τ) = Σ_k |r_k(τ) − r̃_k(τ)|², r̃ the centred moving
//! average of r over [`SMOOTHING`] seconds (which takes g^b out), on a coarse grid over
//! ±`max_offset` and then a fine one around the coarse minimum, refined by the parabola through
//! the three grid points about the minimum. The IMU and DVL readings are first turned into the
//! vehicle frame by the configured mounting.
//!
//! σ(τ̂) is the delete-one-group jackknife (Efron & Tibshirani 1993, §11.2): the DVL rows are cut
//! into [`GROUPS`] contiguous groups, τ̂_(i) minimises J without group i's terms, and
//! σ² = (G−1)/G Σ (τ̂_(i) − τ̂_(·))². It needs no model of the residuals, and it is large when
//! only a few manoeuvres carry the information (a straight, steady run carries none: then the
//! estimate is reported as not estimable).
//!
//! Water track. A water-track row (`track = water`) is the velocity through the water,
//! v_w^b = v^b − C_n^b c. For a current c constant in the navigation frame (slowly varying:
//! tides, shear; the moving average takes such changes out) C_n^b c is a fixed vector seen
//! from the rotating body, d(C_n^b c)/dt = −ω^b × C_n^b c, so dv_w^b/dt + ω^b × v_w^b =
//! dv^b/dt + ω^b × v^b: r_k is the same with water rows, and they are used. A central
//! difference across a switch between bottom and water track is not (its velocity jumps by
//! C_n^b c): the three rows of an interval must share their track.
//!
//! Sign: τ̂ is what to **add** to the DVL's times (after the configured `time_offset`s) to put
//! them on the IMU's clock: a DVL whose stamps run 2 s late gives τ̂ ≈ −2 s, and
//! `dvl.time_offset = "-2 s"` corrects it.

use super::logs::{DvlRow, ImuRow};
use crate::nav::config::Mounting;
use nalgebra::Vector3;

/// Width of the moving average that removes g^b, s.
pub const SMOOTHING: f64 = 20.0;
/// Jackknife groups.
pub const GROUPS: usize = 8;
/// The largest offset searched by default, s.
pub const MAX_OFFSET: f64 = 30.0;

/// The estimate, as `summary.json` reports it.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct ClockEstimate {
    /// τ̂: add to the DVL times to put them on the IMU's clock, s (None: not estimable).
    pub dvl_offset_s: Option<f64>,
    /// Its jackknife 1σ, s.
    pub sigma_s: Option<f64>,
    /// DVL intervals (central differences) used.
    pub intervals_used: usize,
    /// Offsets searched: ±this, s.
    pub searched_s: f64,
    /// RMS of the high-passed residual at τ̂ (m/s²): the DVL noise differentiated and what the
    /// model leaves out.
    pub residual_rms_mps2: Option<f64>,
    /// Why there is no estimate, or caveats.
    pub note: String,
}

/// Running integrals of an IMU log: ∫f dt and ∫ω dt at each row's time (rows cover
/// (t_{i−1}, t_i], the first row its median interval).
struct Integrals {
    t: Vec<f64>,
    f: Vec<Vector3<f64>>,
    w: Vec<Vector3<f64>>,
}

impl Integrals {
    fn new(rows: &[ImuRow], mounting: &Mounting) -> Integrals {
        let n = rows.len();
        let mut d: Vec<f64> = rows.windows(2).map(|w| w[1].t - w[0].t).collect();
        d.sort_by(f64::total_cmp);
        let dt0 = d.get(d.len() / 2).copied().unwrap_or(0.0);
        let (mut t, mut f, mut w) = (Vec::with_capacity(n + 1), Vec::with_capacity(n + 1), Vec::with_capacity(n + 1));
        t.push(rows[0].t - dt0);
        f.push(Vector3::zeros());
        w.push(Vector3::zeros());
        let rot = |x: &Vector3<f64>| match &mounting.imu {
            Some(c) => c * x,
            None => *x,
        };
        for r in rows {
            let dt = r.t - t.last().unwrap();
            f.push(f.last().unwrap() + rot(&r.f) * dt);
            w.push(w.last().unwrap() + rot(&r.w) * dt);
            t.push(r.t);
        }
        Integrals { t, f, w }
    }

    /// The integrals at `x`, interpolated; `x` is first clamped to the rows' span (a time
    /// asked for lies inside it but for the rounding of `t + τ` at the trimmed ends, which
    /// made it fall a few ulps outside).
    fn at(&self, x: f64) -> Option<(Vector3<f64>, Vector3<f64>)> {
        let x = clamp_to(x, (self.t[0], *self.t.last().unwrap()));
        let i = self.t.partition_point(|&ti| ti < x).max(1);
        let (a, b) = (self.t[i - 1], self.t[i]);
        let u = if b > a { (x - a) / (b - a) } else { 0.0 };
        Some((self.f[i - 1].lerp(&self.f[i], u), self.w[i - 1].lerp(&self.w[i], u)))
    }

    /// Mean f and ω over [a, b].
    fn mean(&self, a: f64, b: f64) -> Option<(Vector3<f64>, Vector3<f64>)> {
        let (fa, wa) = self.at(a)?;
        let (fb, wb) = self.at(b)?;
        Some(((fb - fa) / (b - a), (wb - wa) / (b - a)))
    }
}

/// A central difference of the DVL: the interval, the velocity change rate and the middle
/// velocity, in the vehicle frame.
struct Diff {
    a: f64,
    b: f64,
    t: f64,
    accel: Vector3<f64>,
    v: Vector3<f64>,
}

/// Estimate the DVL–IMU clock offset (module docs) from rows already on the configured clocks;
/// offsets within ±`max_offset` s are searched.
pub fn estimate_dvl_offset(imu: &[ImuRow], dvl: &[DvlRow], mounting: &Mounting, max_offset: f64) -> ClockEstimate {
    if imu.len() < 10 || dvl.len() < 10 {
        return not_estimable(max_offset, 0, "too few IMU or DVL rows");
    }
    let ints = Integrals::new(imu, mounting);
    let span = (ints.t[0], *ints.t.last().unwrap());
    let costs = |diffs: &[Diff], taus: &[f64]| -> crate::error::Result<Vec<[f64; GROUPS]>> {
        let n = diffs.len();
        Ok(taus
            .iter()
            .map(|&tau| {
                let r: Vec<Vector3<f64>> = diffs
                    .iter()
                    .map(|d| {
                        let (f, w) = ints.mean(d.a + tau, d.b + tau).expect("inside the trimmed range");
                        d.accel + w.cross(&d.v) - f
                    })
                    .collect();
                let mut out = [0.0; GROUPS];
                let mut ma = MovingAverage::default();
                for k in 0..n {
                    ma.finish(k, diffs, |i| &r[i], |g, e| out[g] += e);
                }
                out
            })
            .collect())
    };
    estimate(dvl, mounting, max_offset, span, costs).expect("no I/O")
}

/// [`estimate_dvl_offset`] without the IMU rows in memory: `imu_pass()` gives the rows (on the
/// configured clock) from the first again at each call — the log read anew, once for each of
/// the three grids — and `n_imu`, `t_first`, `t_last` and `median` are their count, the first
/// and last row's times and the median interval between rows, from an earlier reading. The
/// running integrals are kept over a sliding window of the rows ([`MAX_OFFSET`] either side of
/// the DVL intervals being evaluated) and the high-pass of each offset over [`SMOOTHING`] s of
/// intervals, so the memory does not grow with the logs' length; the arithmetic is the same
/// operations in the same order, so the estimate is the same bit for bit (tests).
pub fn estimate_dvl_offset_streamed<I: Iterator<Item = crate::error::Result<ImuRow>>>(
    n_imu: usize,
    (t_first, t_last, median): (f64, f64, f64),
    mut imu_pass: impl FnMut() -> crate::error::Result<I>,
    dvl: &[DvlRow],
    mounting: &Mounting,
    max_offset: f64,
) -> crate::error::Result<ClockEstimate> {
    if n_imu < 10 || dvl.len() < 10 {
        return Ok(not_estimable(max_offset, 0, "too few IMU or DVL rows"));
    }
    let t0 = t_first - median;
    let costs = |diffs: &[Diff], taus: &[f64]| streamed_costs(imu_pass()?, (t0, t_last), mounting, diffs, taus);
    estimate(dvl, mounting, max_offset, (t0, t_last), costs)
}

fn not_estimable(max_offset: f64, used: usize, note: &str) -> ClockEstimate {
    ClockEstimate { dvl_offset_s: None, sigma_s: None, intervals_used: used, searched_s: max_offset, residual_rms_mps2: None, note: note.to_string() }
}

/// `x` within `[lo, hi]` (NaN stays NaN).
fn clamp_to(x: f64, (lo, hi): (f64, f64)) -> f64 {
    if x < lo {
        lo
    } else if x > hi {
        hi
    } else {
        x
    }
}

/// The centred moving average over [`SMOOTHING`] s of the residuals r_k (two pointers over the
/// sorted times), finished one interval at a time in order: the pointers depend on the times
/// only.
struct MovingAverage {
    sum: Vector3<f64>,
    lo: usize,
    hi: usize,
}

impl Default for MovingAverage {
    fn default() -> MovingAverage {
        MovingAverage { sum: Vector3::zeros(), lo: 0, hi: 0 }
    }
}

impl MovingAverage {
    /// Finish interval `k`: `r(i)` is the residual of interval i (needed for i up to the last
    /// interval within SMOOTHING/2 after k's time), `add(group, e²)` takes k's squared
    /// high-passed residual.
    fn finish<'a>(&mut self, k: usize, diffs: &[Diff], r: impl Fn(usize) -> &'a Vector3<f64>, mut add: impl FnMut(usize, f64)) {
        let n = diffs.len();
        while self.hi < n && diffs[self.hi].t <= diffs[k].t + 0.5 * SMOOTHING {
            self.sum += r(self.hi);
            self.hi += 1;
        }
        while diffs[self.lo].t < diffs[k].t - 0.5 * SMOOTHING {
            self.sum -= r(self.lo);
            self.lo += 1;
        }
        let e = r(k) - self.sum / (self.hi - self.lo) as f64;
        add(k * GROUPS / n, e.norm_squared());
    }
}

/// The group costs at each offset of `taus`, from one reading of the IMU rows (`t0`: the start
/// of the first row's interval, `t_last` the last row's time): the integrals in a window that slides with the intervals, the
/// residuals of the intervals within the moving average's reach.
fn streamed_costs<I: Iterator<Item = crate::error::Result<ImuRow>>>(
    mut rows: I,
    (t0, t_last): (f64, f64),
    mounting: &Mounting,
    diffs: &[Diff],
    taus: &[f64],
) -> crate::error::Result<Vec<[f64; GROUPS]>> {
    let n = diffs.len();
    let tmin = taus.iter().copied().fold(f64::INFINITY, f64::min);
    let tmax = taus.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let rot = |x: &Vector3<f64>| match &mounting.imu {
        Some(c) => c * x,
        None => *x,
    };
    // (t, ∫f, ∫ω) of the rows in the window.
    let mut win: std::collections::VecDeque<(f64, Vector3<f64>, Vector3<f64>)> = std::collections::VecDeque::new();
    win.push_back((t0, Vector3::zeros(), Vector3::zeros()));
    let mut exhausted = false;
    // Residuals at every offset of the intervals base.. (those the moving average still needs).
    let mut rs: std::collections::VecDeque<Vec<Vector3<f64>>> = std::collections::VecDeque::new();
    let mut base = 0usize;
    let mut ma: Vec<MovingAverage> = (0..taus.len()).map(|_| MovingAverage::default()).collect();
    let mut out = vec![[0.0; GROUPS]; taus.len()];
    let mut k_fin = 0usize;
    for m in 0..n {
        let d = &diffs[m];
        while !exhausted && win.back().unwrap().0 < d.b + tmax {
            match rows.next() {
                Some(r) => {
                    let r = r?;
                    let (t, f, w) = *win.back().unwrap();
                    let dt = r.t - t;
                    win.push_back((r.t, f + rot(&r.f) * dt, w + rot(&r.w) * dt));
                }
                None => exhausted = true,
            }
        }
        // Keep one row before the earliest time still asked for (Integrals::at's pair).
        while win.len() > 2 && win[1].0 < d.a + tmin {
            win.pop_front();
        }
        let at = |x: f64| {
            let x = clamp_to(x, (t0, t_last));
            let i = win.partition_point(|s| s.0 < x).max(1);
            let (a, b) = (win[i - 1], win[i]);
            let u = if b.0 > a.0 { (x - a.0) / (b.0 - a.0) } else { 0.0 };
            (a.1.lerp(&b.1, u), a.2.lerp(&b.2, u))
        };
        rs.push_back(
            taus.iter()
                .map(|&tau| {
                    let (x, y) = (d.a + tau, d.b + tau);
                    let ((fa, wa), (fb, wb)) = (at(x), at(y));
                    let (f, w) = ((fb - fa) / (y - x), (wb - wa) / (y - x));
                    d.accel + w.cross(&d.v) - f
                })
                .collect(),
        );
        // Finish the intervals whose moving average is complete.
        while k_fin <= m && (m + 1 == n || diffs[m].t > diffs[k_fin].t + 0.5 * SMOOTHING) {
            for (j, (ma, o)) in ma.iter_mut().zip(out.iter_mut()).enumerate() {
                ma.finish(k_fin, diffs, |i| &rs[i - base][j], |g, e| o[g] += e);
            }
            k_fin += 1;
            while base < ma[0].lo {
                rs.pop_front();
                base += 1;
            }
        }
    }
    Ok(out)
}

/// The estimate from the DVL rows and the group costs of a grid of offsets (`costs(diffs,
/// grid)`); `span` is the IMU integrals' time range.
fn estimate(
    dvl: &[DvlRow],
    mounting: &Mounting,
    max_offset: f64,
    span: (f64, f64),
    mut costs: impl FnMut(&[Diff], &[f64]) -> crate::error::Result<Vec<[f64; GROUPS]>>,
) -> crate::error::Result<ClockEstimate> {
    let none = |used: usize, note: &str| ClockEstimate {
        dvl_offset_s: None,
        sigma_s: None,
        intervals_used: used,
        searched_s: max_offset,
        residual_rms_mps2: None,
        note: note.to_string(),
    };
    let mut gaps: Vec<f64> = dvl.windows(2).map(|w| w[1].t - w[0].t).collect();
    gaps.sort_by(f64::total_cmp);
    let nominal = gaps[gaps.len() / 2];
    let rot = |v: Vector3<f64>| match &mounting.dvl {
        Some(c) => c * v,
        None => v,
    };
    let (t_lo, t_hi) = (span.0 + max_offset, span.1 - max_offset);
    let diffs: Vec<Diff> = dvl
        .windows(3)
        .filter_map(|w| {
            let (p, m, n) = (&w[0], &w[1], &w[2]);
            let (vp, vm, vn) = (p.v?, m.v?, n.v?);
            // Not across a bottom/water switch (module docs, "Water track").
            if n.t - p.t > 2.5 * nominal || p.t < t_lo || n.t > t_hi || p.water != m.water || m.water != n.water {
                return None;
            }
            Some(Diff { a: p.t, b: n.t, t: m.t, accel: rot(vn - vp) / (n.t - p.t), v: rot(vm) })
        })
        .collect();
    let n = diffs.len();
    if n < 4 * GROUPS || diffs[n - 1].t - diffs[0].t < 4.0 * SMOOTHING {
        return Ok(none(n, "too few valid DVL intervals inside the IMU log (after trimming the search range at both ends)"));
    }
    let minimise = |grid: &[f64], costs: &[[f64; GROUPS]], skip: Option<usize>| -> f64 {
        let j: Vec<f64> = costs.iter().map(|c| c.iter().enumerate().filter(|(g, _)| Some(*g) != skip).map(|(_, x)| x).sum()).collect();
        let i = (0..j.len()).min_by(|&a, &b| j[a].total_cmp(&j[b])).unwrap();
        if i == 0 || i + 1 == j.len() {
            return grid[i];
        }
        let (jm, j0, jp) = (j[i - 1], j[i], j[i + 1]);
        let den = jm - 2.0 * j0 + jp;
        let h = grid[i + 1] - grid[i];
        if den > 0.0 {
            grid[i] + 0.5 * h * (jm - jp) / den
        } else {
            grid[i]
        }
    };
    // Coarse grid: a tenth of the DVL interval, then a fine one around its minimum.
    let coarse_step = (0.1 * nominal).max(1e-3);
    let m = (max_offset / coarse_step).ceil() as i64;
    let coarse: Vec<f64> = (-m..=m).map(|i| i as f64 * coarse_step).filter(|x| x.abs() <= max_offset).collect();
    let cc: Vec<[f64; GROUPS]> = costs(&diffs, &coarse)?;
    let t0 = minimise(&coarse, &cc, None);
    let fine_step = coarse_step / 20.0;
    let fine: Vec<f64> = (-60..=60).map(|i| t0 + i as f64 * fine_step).filter(|x| x.abs() <= max_offset).collect();
    let fc: Vec<[f64; GROUPS]> = costs(&diffs, &fine)?;
    let tau = minimise(&fine, &fc, None);
    let jack: Vec<f64> = (0..GROUPS).map(|g| minimise(&fine, &fc, Some(g))).collect();
    let mean = jack.iter().sum::<f64>() / GROUPS as f64;
    let gf = GROUPS as f64;
    let sigma = ((gf - 1.0) / gf * jack.iter().map(|x| (x - mean).powi(2)).sum::<f64>()).sqrt();
    let j_min: f64 = costs(&diffs, &[tau])?[0].iter().sum();
    // Information check: the cost must rise clearly away from τ̂ (a steady run is flat).
    let j_far: f64 = cc.iter().map(|c| c.iter().sum::<f64>()).fold(0.0, f64::max);
    let mut note = String::from("add to the DVL times to put them on the IMU clock; σ by jackknife over 8 groups");
    if !(j_far > 1.5 * j_min) {
        return Ok(ClockEstimate { note: "the logs hold too little acceleration or turning for an estimate (J flat)".into(), ..none(n, "") });
    }
    if sigma > fine_step * 40.0 {
        note.push_str("; σ is beyond the fine search range: the estimate is weak");
    }
    Ok(ClockEstimate {
        dvl_offset_s: Some(tau),
        sigma_s: Some(sigma),
        intervals_used: n,
        searched_s: max_offset,
        residual_rms_mps2: Some((j_min / n as f64).sqrt()),
        note,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A synthetic vehicle: level, forward speed v(t) = 1.5 + 0.5 sin(2πt/40) and a yaw rate
    /// ω(t) = 0.05 sin(2πt/70), so that a body-frame IMU reads f = dv/dt + ω × v − g^b (g^b =
    /// (0, 0, −9.8) for a level vehicle: f_z = +9.8), at 50 Hz; a 1 Hz DVL reads v, with its
    /// clock `late` seconds behind. Oracle: the offset put in, −late.
    fn logs(late: f64) -> (Vec<ImuRow>, Vec<DvlRow>) {
        use std::f64::consts::PI;
        let v = |t: f64| 1.5 + 0.5 * (2.0 * PI * t / 40.0).sin();
        let dv = |t: f64| 0.5 * 2.0 * PI / 40.0 * (2.0 * PI * t / 40.0).cos();
        let w = |t: f64| 0.05 * (2.0 * PI * t / 70.0).sin();
        // Body velocity (0, v, 0) rotating at ω about z: d/dt v^b = (0, dv, 0), and
        // f = dv^b/dt + ω × v^b − g^b with ω × (0, v, 0) = (−ω v, 0, 0).
        let imu = (1..=30_000)
            .map(|i| {
                let t = i as f64 * 0.02 - 0.01;
                ImuRow { t: t + 0.01, w: Vector3::new(0.0, 0.0, w(t)), f: Vector3::new(-w(t) * v(t), dv(t), 9.8), line: i as u64 }
            })
            .collect();
        let dvl = (1..600).map(|k| DvlRow { t: k as f64 + late, v: Some(Vector3::new(0.0, v(k as f64), 0.0)), beams: vec![], water: false, line: k as u64 }).collect();
        (imu, dvl)
    }

    #[test]
    fn a_known_offset_between_synthetic_logs_is_found() {
        for late in [0.0, 2.3, -4.75] {
            let (imu, dvl) = logs(late);
            let e = estimate_dvl_offset(&imu, &dvl, &Mounting::default(), MAX_OFFSET);
            let tau = e.dvl_offset_s.unwrap_or(f64::NAN);
            assert!((tau + late).abs() < 0.02, "late {late}: {e:?}");
        }
    }

    /// The streamed estimate (rows read again for each grid, a sliding window) against the
    /// estimate from the rows in memory: the same bits, with a mounting rotation and offsets.
    #[test]
    fn the_streamed_estimate_is_the_in_memory_one_bit_for_bit() {
        let mut mounting = Mounting::default();
        mounting.imu = Some(crate::ins::dcm_from_euler(0.02, -0.01, 0.03));
        for (late, m) in [(0.0, Mounting::default()), (2.3, mounting.clone()), (-4.75, Mounting::default()), (0.37, mounting)] {
            let (imu, dvl) = logs(late);
            let a = estimate_dvl_offset(&imu, &dvl, &m, MAX_OFFSET);
            let mut d: Vec<f64> = imu.windows(2).map(|w| w[1].t - w[0].t).collect();
            d.sort_by(f64::total_cmp);
            let span = (imu[0].t, imu.last().unwrap().t, d[d.len() / 2]);
            let mut passes = 0;
            let b = estimate_dvl_offset_streamed(imu.len(), span, || { passes += 1; Ok(imu.iter().map(|r| Ok(*r))) }, &dvl, &m, MAX_OFFSET).unwrap();
            assert!(a.dvl_offset_s.is_some(), "{a:?}");
            assert_eq!(format!("{a:?}"), format!("{b:?}"), "late {late}");
            assert_eq!(a.dvl_offset_s.map(f64::to_bits), b.dvl_offset_s.map(f64::to_bits));
            assert_eq!(a.residual_rms_mps2.map(f64::to_bits), b.residual_rms_mps2.map(f64::to_bits));
            assert_eq!(passes, 3);
        }
    }

    /// A time asked for a few ulps outside the rows' span (t + τ rounded at the trimmed ends)
    /// is clamped to it, in both methods alike, not a panic.
    #[test]
    fn times_rounded_outside_the_span_are_clamped_in_both_methods() {
        let (imu, _) = logs(0.0);
        let ints = Integrals::new(&imu, &Mounting::default());
        let (t0, tl) = (ints.t[0], *ints.t.last().unwrap());
        let below = t0 - 1e-12;
        assert_eq!(ints.at(below), ints.at(t0));
        assert_eq!(ints.at(tl + 1e-9), ints.at(tl));
        assert!(ints.at(f64::NAN).is_some());
    }

    #[test]
    fn a_steady_run_is_not_estimable() {
        let (mut imu, mut dvl) = logs(0.0);
        imu.iter_mut().for_each(|r| r.f = Vector3::new(0.0, 0.0, 9.8));
        imu.iter_mut().for_each(|r| r.w = Vector3::zeros());
        dvl.iter_mut().for_each(|r| r.v = Some(Vector3::new(0.0, 1.5, 0.0)));
        let e = estimate_dvl_offset(&imu, &dvl, &Mounting::default(), MAX_OFFSET);
        assert!(e.dvl_offset_s.is_none(), "{e:?}");
    }
}
