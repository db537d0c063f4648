//! Post-processing of a [`super::Navigator`] run: the epoch store and the Rauch–Tung–Striebel
//! pass over it ([`crate::filters::rts`]), giving a smoothed track.
//!
//! # What is stored
//!
//! With smoothing on ([`super::Navigator::enable_smoothing`]), every filter epoch (every
//! covariance propagation: at each aiding event, and every `filter.max_step` through an
//! outage) leaves one record:
//!
//! - t, and the nominal state at t *after* the epoch's updates and their feedback
//!   (latitude, longitude, height, velocity, C_b^n);
//! - Φ_k (the transition the filter propagated with, FEJ/OC modifications included),
//!   P⁻_k (after the propagation), P_k (after the epoch's last update);
//! - the prior error state relative to that nominal, x̂⁻_k = −Σ δx̂ (the corrections fed back
//!   at t; several updates at one epoch, a DVL ping and a fix, add). The posterior error state
//!   is zero (the reset).
//!
//! The backward pass is [`crate::filters::rts::step`] on these records (module docs there:
//! the error-state form with closed-loop reset), last epoch first. The smoothed state of
//! epoch k is the nominal corrected by the smoothed error x̂ˢ_k exactly as the filter's
//! feedback corrects it (δx = nominal − truth): L −= δL, λ −= δλ, v −= δv,
//! C_b^n ← exp([φ×]) C_b^n. The depth channel is not in the error state (it is held by the
//! depth loop) and is the nominal's.
//!
//! # Memory
//!
//! A record is (17 + N + 3N²) f64: 4.4 kB for 13 states, 6.3 kB for 16. Records stay in
//! memory up to [`SmoothingConfig::memory_bytes`]; beyond that the store appends them to an
//! anonymous temporary file (the `tempfile` crate: removed when the store is dropped, also
//! on a crash) and the backward pass reads them back last first, one record at a time. Peak
//! memory is then the in-memory budget plus one record, plus the smoothed output
//! ([`SmoothedEpoch`], 25 f64 per epoch). For a 24 h mission with 1 Hz aiding (86 400
//! epochs, 16 states) the records take 545 MB, on disk past the budget; the output 17.3 MB.
//! The output is a [`SmoothedTrack`]: [`super::Navigator::smooth`] gathers it into memory;
//! [`super::Navigator::smooth_track`] keeps it in memory up to its own budget
//! ([`DEFAULT_TRACK_BYTES`] for `process logs --smooth`) and the rest, the later epochs the
//! backward pass produced first, in a second temporary file that
//! [`SmoothedTrack::for_each`] reads back in time order — so a run's memory does not grow
//! with its length (tests/stream_logs.rs, `--smooth` over 6·10⁴ and 1.8·10⁵ epochs).
//! The default budget is 64 MiB ([`DEFAULT_MEMORY_BYTES`]; it was 256 MiB, with which one
//! `simulate scenarios/long-transit.toml --runs 1 --smooth` peaked at 299 MB): the spilled
//! records cost a sequential write and read of the file, small against the filter's own
//! work per epoch. The measured peaks are in docs/postprocessing.md ("Memory").

use crate::filters::rts::{self, RtsEpoch, Smoothed};
use crate::ins::error_model::idx;
use crate::ins::{rot_exp, NavState};
use nalgebra::{Matrix3, SMatrix, SVector, Vector3};
use std::io::{Read, Seek, SeekFrom, Write};

/// Configuration of the epoch store.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SmoothingConfig {
    /// Records kept in memory before the store spills them to a temporary file, bytes.
    pub memory_bytes: usize,
}

impl Default for SmoothingConfig {
    /// 64 MiB in memory (module docs, "Memory": with it a 20 h or 24 h mission's
    /// `simulate --smooth` or `process --smooth` stays well under 200 MB).
    fn default() -> Self {
        SmoothingConfig { memory_bytes: DEFAULT_MEMORY_BYTES }
    }
}

/// The default in-memory budget of the epoch store, bytes (64 MiB; module docs, "Memory").
pub const DEFAULT_MEMORY_BYTES: usize = 64 << 20;

/// One smoothed epoch: time, state and 1σ.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SmoothedEpoch {
    /// Time, s.
    pub t: f64,
    /// Smoothed position, velocity, attitude.
    pub nav: NavState,
    /// Smoothed 1σ north, east position error, m.
    pub sigma_north: f64,
    /// Smoothed 1σ east position error, m.
    pub sigma_east: f64,
    /// Smoothed 1σ east, north velocity error, m/s.
    pub sigma_velocity: [f64; 2],
    /// Smoothed 1σ heading error, rad.
    pub sigma_heading: f64,
    /// Smoothed horizontal position covariance [δL, δλ] block, rad².
    pub p_pos: nalgebra::Matrix2<f64>,
}

/// What the epoch store held over a run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
pub struct SmoothingStats {
    /// Epochs smoothed.
    pub epochs: usize,
    /// Epochs that went through the temporary file.
    pub spilled: usize,
    /// The largest number of records held in memory at once.
    pub peak_in_memory: usize,
    /// Bytes of one record.
    pub record_bytes: usize,
}

impl SmoothedEpoch {
    /// The epoch as a row of the common track schema ([`crate::nav::track`]), status
    /// `smoothed`, no NIS or lag.
    pub fn track_row(&self, frame: &crate::earth::local::LocalFrame) -> crate::nav::TrackRow {
        let (lat, lon) = (self.nav.lat.to_degrees(), self.nav.lon.to_degrees());
        let p = frame.to_local(lat, lon);
        let (heading, pitch, roll) = crate::ins::euler_from_dcm(&self.nav.c_bn);
        crate::nav::TrackRow {
            t: self.t,
            lat_deg: lat,
            lon_deg: lon,
            east_m: p.x,
            north_m: p.y,
            depth_m: -self.nav.h,
            v_east: self.nav.vel.x,
            v_north: self.nav.vel.y,
            v_up: self.nav.vel.z,
            heading_deg: heading.to_degrees().rem_euclid(360.0),
            pitch_deg: pitch.to_degrees(),
            roll_deg: roll.to_degrees(),
            sigma_east_m: self.sigma_east,
            sigma_north_m: self.sigma_north,
            sigma_v_east: self.sigma_velocity[0],
            sigma_v_north: self.sigma_velocity[1],
            sigma_heading_deg: self.sigma_heading.to_degrees(),
            status: "smoothed".into(),
            nis: f64::NAN,
            lag_s: f64::NAN,
            extras: Vec::new(),
        }
    }
}

/// The residual of an aiding measurement against the smoothed track: the measurement model
/// evaluated at the smoothed state of the epoch the filter applied it at (`t_state`, the
/// record's [`crate::nav::UpdateRecord::t_state`]), minus the measurement — in the units and
/// axes of [`crate::nav::UpdateRecord::innovation`], which is the same quantity at the forward
/// filter's prior:
///
/// - a fix: (north, east) m of the antenna, p̂ˢ + C_b^n l − p_fix (crate::aiding::fix);
/// - a range: (ρ(p̂ˢ) − ρ, NaN) m (crate::aiding::range::slant_range);
/// - a heading: (ψ(Ĉˢ) − ψ wrapped to ±π, NaN) rad.
///
/// `epochs` are in time order ([`super::Navigator::smooth`]); None when no epoch is within
/// 1 µs of `t_state` or for other events.
pub fn aid_residual(earth: &dyn crate::earth::EarthModel, epochs: &[SmoothedEpoch], t_state: f64, ev: &crate::nav::Event) -> Option<[f64; 2]> {
    use crate::nav::Event;
    let k = epochs.partition_point(|e| e.t < t_state - 1e-6);
    let e = epochs.get(k).filter(|e| (e.t - t_state).abs() <= 1e-6)?;
    match ev {
        Event::Fix(f) => {
            let (z, _, _, m) = crate::aiding::fix::fix_innovation(earth, &e.nav, f.lat, f.lon, &f.covariance, &f.lever_arm);
            Some([z[0] * m[0], z[1] * m[1]])
        }
        Event::Range(r) => Some([crate::aiding::range::slant_range(earth, &e.nav, &r.beacon, &r.lever_arm) - r.range, f64::NAN]),
        Event::Heading(h) => {
            Some([crate::aiding::heading::wrap(crate::aiding::heading::heading_of(&e.nav.c_bn) - h.heading), f64::NAN])
        }
        _ => None,
    }
}

/// One stored epoch: its time, the nominal state after feedback, and the RTS quantities.
#[derive(Debug, Clone, Copy)]
struct Record<const N: usize> {
    t: f64,
    nav: NavState,
    rts: RtsEpoch<N>,
}

impl<const N: usize> Record<N> {
    const LEN: usize = 17 + N + 3 * N * N;

    fn write(&self, out: &mut Vec<f64>) {
        let n = &self.nav;
        out.extend_from_slice(&[self.t, n.lat, n.lon, n.h]);
        out.extend_from_slice(n.vel.as_slice());
        out.extend_from_slice(n.c_bn.as_slice());
        out.extend_from_slice(self.rts.x_prior.as_slice());
        out.extend_from_slice(self.rts.phi.as_slice());
        out.extend_from_slice(self.rts.p_prior.as_slice());
        out.extend_from_slice(self.rts.p_post.as_slice());
        out.push(0.0);
    }

    fn read(v: &[f64]) -> Record<N> {
        let mut at = 16;
        let mut take = |len: usize| {
            let s = &v[at..at + len];
            at += len;
            s
        };
        let x_prior = SVector::<f64, N>::from_column_slice(take(N));
        let phi = SMatrix::<f64, N, N>::from_column_slice(take(N * N));
        let p_prior = SMatrix::<f64, N, N>::from_column_slice(take(N * N));
        let p_post = SMatrix::<f64, N, N>::from_column_slice(take(N * N));
        Record {
            t: v[0],
            nav: NavState { lat: v[1], lon: v[2], h: v[3], vel: Vector3::new(v[4], v[5], v[6]), c_bn: Matrix3::from_column_slice(&v[7..16]) },
            rts: RtsEpoch { phi, x_prior, p_prior, x_post: SVector::zeros(), p_post },
        }
    }
}

/// The epoch store of one run (module docs).
pub(crate) struct EpochStore<const N: usize> {
    cfg: SmoothingConfig,
    /// The epoch being filled (its updates may still come).
    open: Option<Record<N>>,
    mem: Vec<Record<N>>,
    spill: Option<std::fs::File>,
    spilled: usize,
    buf: Vec<f64>,
    /// The largest number of records held in memory at once.
    peak_in_memory: usize,
    /// The first error writing the temporary file (reported by [`Self::smooth`]).
    failed: Option<std::io::Error>,
}

impl<const N: usize> EpochStore<N> {
    pub(crate) fn new(cfg: SmoothingConfig) -> Self {
        EpochStore { cfg, open: None, mem: Vec::new(), spill: None, spilled: 0, buf: Vec::new(), peak_in_memory: 0, failed: None }
    }

    /// f64 values in one record.
    pub(crate) fn record_len(&self) -> usize {
        Record::<N>::LEN
    }

    fn record_bytes() -> usize {
        Record::<N>::LEN * 8
    }

    /// A new epoch at `t` after a propagation with `phi` to prior covariance `p_prior`, at the
    /// nominal `nav`; closes the previous one.
    pub(crate) fn begin(&mut self, t: f64, nav: NavState, phi: SMatrix<f64, N, N>, p_prior: SMatrix<f64, N, N>) {
        if let Err(e) = self.close() {
            self.failed.get_or_insert(e);
        }
        let z = SVector::zeros();
        self.open = Some(Record { t, nav, rts: RtsEpoch { phi, x_prior: z, p_prior, x_post: z, p_post: p_prior } });
    }

    /// An update at the open epoch: the correction δx̂ fed back, the nominal after it and the
    /// posterior covariance.
    pub(crate) fn updated(&mut self, dx: &SVector<f64, N>, nav: NavState, p_post: SMatrix<f64, N, N>) {
        if let Some(r) = &mut self.open {
            r.rts.x_prior -= dx;
            r.nav = nav;
            r.rts.p_post = p_post;
        }
    }

    fn close(&mut self) -> std::io::Result<()> {
        if let Some(r) = self.open.take() {
            self.mem.push(r);
            self.peak_in_memory = self.peak_in_memory.max(self.mem.len());
            if self.mem.len() * Self::record_bytes() >= self.cfg.memory_bytes {
                self.spill_all()?;
            }
        }
        Ok(())
    }

    fn spill_all(&mut self) -> std::io::Result<()> {
        if self.spill.is_none() {
            self.spill = Some(tempfile::tempfile()?);
        }
        let f = self.spill.as_mut().expect("created above");
        f.seek(SeekFrom::End(0))?;
        // Record by record through a small buffer: no second copy of the budget in memory.
        let mut w = std::io::BufWriter::with_capacity(1 << 16, f);
        let n = self.mem.len();
        for r in self.mem.drain(..) {
            self.buf.clear();
            r.write(&mut self.buf);
            for v in &self.buf {
                w.write_all(&v.to_le_bytes())?;
            }
        }
        w.flush()?;
        self.spilled += n;
        Ok(())
    }

    /// Stored epochs (the open one included).
    pub(crate) fn len(&self) -> usize {
        self.spilled + self.mem.len() + usize::from(self.open.is_some())
    }

    /// Epochs written to the temporary file.
    pub(crate) fn spilled(&self) -> usize {
        self.spilled
    }

    /// The largest number of records held in memory at once.
    pub(crate) fn peak_in_memory(&self) -> usize {
        self.peak_in_memory
    }

    fn read_spilled(&mut self, k: usize) -> std::io::Result<Record<N>> {
        let f = self.spill.as_mut().expect("spilled records have a file");
        let rb = Self::record_bytes();
        f.seek(SeekFrom::Start((k * rb) as u64))?;
        let mut bytes = vec![0u8; rb];
        f.read_exact(&mut bytes)?;
        self.buf.clear();
        self.buf.extend(bytes.chunks_exact(8).map(|c| f64::from_le_bytes(c.try_into().expect("8 bytes"))));
        Ok(Record::read(&self.buf))
    }

    /// The backward pass over every stored epoch; the smoothed epochs in time order, held in
    /// memory up to `out_bytes`, beyond that in a temporary file ([`SmoothedTrack`]).
    pub(crate) fn smooth(&mut self, pos_scale: impl Fn(&NavState) -> (f64, f64), out_bytes: usize) -> crate::error::Result<SmoothedTrack> {
        let io = |action, e| crate::error::Error::io(action, std::env::temp_dir(), e);
        if let Some(e) = self.failed.take() {
            return Err(io("write the smoother's temporary file in", e));
        }
        self.close().map_err(|e| io("write the smoother's temporary file in", e))?;
        let total = self.len();
        let mut out = SmoothedTrack::new(out_bytes);
        let mut next: Option<(Record<N>, Smoothed<N>)> = None;
        for k in (0..total).rev() {
            let rec = if k >= self.spilled {
                self.mem[k - self.spilled]
            } else {
                self.read_spilled(k).map_err(|e| io("read the smoother's temporary file in", e))?
            };
            let s = match &next {
                None => Smoothed::last(&rec.rts),
                Some((nr, ns)) => rts::step(&rec.rts, &nr.rts, ns)?.0,
            };
            out.push_earlier(smoothed_epoch(&rec, &s, &pos_scale)).map_err(|e| io("write the smoother's temporary file in", e))?;
            next = Some((rec, s));
        }
        Ok(out)
    }
}

/// The smoothed epochs of a run ([`super::Navigator::smooth_track`]), produced last first by
/// the backward pass: held in memory up to a budget of bytes, the rest (the later epochs,
/// produced first) in an anonymous temporary file of fixed-size records, 25 f64 an epoch
/// (`SmoothedEpoch::LEN`), removed when the track is dropped. [`SmoothedTrack::for_each`]
/// walks them in time order, the file read back in blocks: memory stays within the budget
/// whatever the run's length (module docs, "Memory").
#[derive(Debug)]
pub struct SmoothedTrack {
    /// The earliest epochs, last first (the order the backward pass produced them).
    head: Vec<SmoothedEpoch>,
    /// Epochs in the file, last first.
    file: Option<std::fs::File>,
    in_file: usize,
    cap: usize,
}

impl SmoothedEpoch {
    /// f64 values of one epoch in [`SmoothedTrack`]'s file.
    const LEN: usize = 25;

    fn write(&self, out: &mut Vec<u8>) {
        let n = &self.nav;
        let head = [self.t, n.lat, n.lon, n.h];
        let tail = [self.sigma_north, self.sigma_east, self.sigma_velocity[0], self.sigma_velocity[1], self.sigma_heading];
        for v in head.iter().chain(n.vel.as_slice()).chain(n.c_bn.as_slice()).chain(&tail).chain(self.p_pos.as_slice()) {
            out.extend_from_slice(&v.to_le_bytes());
        }
    }

    fn read(b: &[u8]) -> SmoothedEpoch {
        let v: Vec<f64> = b.chunks_exact(8).map(|c| f64::from_le_bytes(c.try_into().expect("8 bytes"))).collect();
        SmoothedEpoch {
            t: v[0],
            nav: NavState { lat: v[1], lon: v[2], h: v[3], vel: Vector3::new(v[4], v[5], v[6]), c_bn: Matrix3::from_column_slice(&v[7..16]) },
            sigma_north: v[16],
            sigma_east: v[17],
            sigma_velocity: [v[18], v[19]],
            sigma_heading: v[20],
            p_pos: nalgebra::Matrix2::from_column_slice(&v[21..25]),
        }
    }
}

/// The default in-memory budget of a [`SmoothedTrack`], bytes (8 MiB: about 42 000 epochs,
/// 11.6 h at 1 Hz).
pub const DEFAULT_TRACK_BYTES: usize = 8 << 20;

impl SmoothedTrack {
    fn new(bytes: usize) -> SmoothedTrack {
        let cap = (bytes / std::mem::size_of::<SmoothedEpoch>()).max(1);
        SmoothedTrack { head: Vec::new(), file: None, in_file: 0, cap }
    }

    /// The epoch before every one pushed so far.
    fn push_earlier(&mut self, e: SmoothedEpoch) -> std::io::Result<()> {
        if self.head.len() >= self.cap {
            if self.file.is_none() {
                self.file = Some(tempfile::tempfile()?);
            }
            let f = self.file.as_mut().expect("created above");
            let mut w = std::io::BufWriter::with_capacity(1 << 16, f);
            let mut b = Vec::with_capacity(SmoothedEpoch::LEN * 8);
            for e in self.head.drain(..) {
                b.clear();
                e.write(&mut b);
                w.write_all(&b)?;
            }
            w.flush()?;
            self.in_file += self.cap;
        }
        self.head.push(e);
        Ok(())
    }

    /// Epochs in the track.
    pub fn len(&self) -> usize {
        self.head.len() + self.in_file
    }

    /// True when the track has no epoch.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Epochs that went through the temporary file.
    pub fn spilled(&self) -> usize {
        self.in_file
    }

    /// Call `f` on every epoch in time order (the file read back in blocks of 4096 epochs);
    /// stops at `f`'s first error. An error reading the temporary file is an I/O error.
    pub fn for_each<E: From<crate::error::Error>>(&mut self, mut f: impl FnMut(&SmoothedEpoch) -> Result<(), E>) -> Result<(), E> {
        for e in self.head.iter().rev() {
            f(e)?;
        }
        let Some(file) = self.file.as_mut() else { return Ok(()) };
        let io = |e| crate::error::Error::io("read the smoother's temporary file in", std::env::temp_dir(), e);
        let rb = SmoothedEpoch::LEN * 8;
        let mut buf = Vec::new();
        let mut hi = self.in_file;
        while hi > 0 {
            let lo = hi.saturating_sub(4096);
            buf.resize((hi - lo) * rb, 0);
            file.seek(SeekFrom::Start((lo * rb) as u64)).map_err(io)?;
            file.read_exact(&mut buf).map_err(io)?;
            for rec in buf.chunks_exact(rb).rev() {
                f(&SmoothedEpoch::read(rec))?;
            }
            hi = lo;
        }
        Ok(())
    }

    /// Every epoch in time order, in memory.
    pub fn to_vec(&mut self) -> crate::error::Result<Vec<SmoothedEpoch>> {
        let mut v = Vec::with_capacity(self.len());
        self.for_each(|e| {
            v.push(*e);
            Ok::<(), crate::error::Error>(())
        })?;
        Ok(v)
    }
}

/// Each aiding record's residual against the smoothed track ([`aid_residual`], the same
/// epoch matched), found in one walk over `track` in time order: `records` give
/// (t_state, event) and need not be sorted. The result is in `records`' order.
pub fn aid_residuals_walk(
    earth: &dyn crate::earth::EarthModel,
    track: &mut SmoothedTrack,
    records: &[(f64, Option<crate::nav::Event>)],
) -> crate::error::Result<Vec<Option<[f64; 2]>>> {
    let mut order: Vec<usize> = (0..records.len()).collect();
    order.sort_by(|&a, &b| records[a].0.total_cmp(&records[b].0));
    let mut out = vec![None; records.len()];
    let mut j = 0;
    track.for_each(|e| {
        // Record j's epoch is the first with t ≥ t_state − 1 µs (aid_residual's partition
        // point): this one, once it is reached.
        while j < order.len() && e.t >= records[order[j]].0 - 1e-6 {
            let (t_state, ev) = &records[order[j]];
            if let Some(ev) = ev {
                out[order[j]] = aid_residual(earth, std::slice::from_ref(e), *t_state, ev);
            }
            j += 1;
        }
        Ok::<(), crate::error::Error>(())
    })?;
    Ok(out)
}

/// The nominal of `rec` corrected by the smoothed error (module docs), with its σ.
fn smoothed_epoch<const N: usize>(rec: &Record<N>, s: &Smoothed<N>, pos_scale: &impl Fn(&NavState) -> (f64, f64)) -> SmoothedEpoch {
    let x = &s.x;
    let mut nav = rec.nav;
    nav.lat -= x[idx::LAT];
    nav.lon -= x[idx::LON];
    nav.vel -= Vector3::new(x[idx::VE], x[idx::VN], 0.0);
    nav.c_bn = rot_exp(&Vector3::new(x[idx::PHI_E], x[idx::PHI_N], x[idx::PHI_U])) * nav.c_bn;
    let (m_lat, m_lon) = pos_scale(&nav);
    let sd = |i: usize| s.p[(i, i)].max(0.0).sqrt();
    SmoothedEpoch {
        t: rec.t,
        nav,
        sigma_north: sd(idx::LAT) * m_lat,
        sigma_east: sd(idx::LON) * m_lon,
        sigma_velocity: [sd(idx::VE), sd(idx::VN)],
        sigma_heading: sd(idx::PHI_U),
        p_pos: nalgebra::Matrix2::new(s.p[(0, 0)], s.p[(0, 1)], s.p[(1, 0)], s.p[(1, 1)]),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const N: usize = 13;

    fn record(k: usize) -> (f64, NavState, SMatrix<f64, N, N>, SMatrix<f64, N, N>) {
        let t = k as f64;
        let nav = NavState { lat: 0.1 + 1e-6 * t, lon: 0.2, h: -5.0, vel: Vector3::new(1.0, t, 0.0), c_bn: Matrix3::identity() };
        let mut phi = SMatrix::<f64, N, N>::identity();
        phi[(0, 3)] = 1e-7;
        phi[(1, 2)] = 1e-7;
        let p = SMatrix::<f64, N, N>::identity() * (1.0 + t) * 1e-4 + SMatrix::<f64, N, N>::from_element(1e-6);
        (t, nav, phi, p)
    }

    /// Closed forms: a fix 30 m north and 40 m east of the antenna (lever arm 2 m forward on
    /// a vehicle heading east) leaves a residual of (−30, −40) m; a beacon 100 m straight below
    /// the transducer, a measured range of 99 m, leaves +1 m; a heading 10° left of the
    /// smoothed one, +10°. No epoch at the time: None.
    #[test]
    fn aid_residuals_are_the_measurement_model_at_the_smoothed_state() {
        use crate::earth::{EarthModel, SphericalEarth};
        use crate::nav::{Event, FixEvent, HeadingEvent, RangeEvent};
        let earth = SphericalEarth::SEED;
        // Heading east: body forward (y) along east (x of n).
        let c_bn = Matrix3::new(0.0, 1.0, 0.0, -1.0, 0.0, 0.0, 0.0, 0.0, 1.0);
        let nav = NavState { lat: 0.5, lon: 0.2, h: -50.0, vel: Vector3::zeros(), c_bn };
        let ep = SmoothedEpoch { t: 10.0, nav, sigma_north: 1.0, sigma_east: 1.0, sigma_velocity: [0.1; 2], sigma_heading: 0.01, p_pos: nalgebra::Matrix2::identity() };
        let epochs = [SmoothedEpoch { t: 9.0, ..ep }, ep, SmoothedEpoch { t: 11.0, ..ep }];
        let rm = earth.meridian_radius(0.5) - 50.0;
        let rn = (earth.transverse_radius(0.5) - 50.0) * 0.5f64.cos();
        let lever = Vector3::new(0.0, 2.0, 0.0);
        let fix = FixEvent { t: 10.0, lat: 0.5 + 30.0 / rm, lon: 0.2 + 42.0 / rn, covariance: nalgebra::Matrix2::identity(), lever_arm: lever };
        let r = aid_residual(&earth, &epochs, 10.0, &Event::Fix(fix)).unwrap();
        assert!((r[0] + 30.0).abs() < 1e-6 && (r[1] + 40.0).abs() < 1e-6, "{r:?}");
        let beacon = crate::aiding::range::Beacon { lat: 0.5, lon: 0.2, depth: 150.0 };
        let range = RangeEvent { t: 10.0, beacon, range: 99.0, sigma: 1.0, lever_arm: Vector3::zeros() };
        let r = aid_residual(&earth, &epochs, 10.0, &Event::Range(range)).unwrap();
        assert!((r[0] - 1.0).abs() < 1e-6 && r[1].is_nan(), "{r:?}");
        let heading = HeadingEvent { t: 10.0, heading: 80f64.to_radians(), sigma: 0.01 };
        let r = aid_residual(&earth, &epochs, 10.0, &Event::Heading(heading)).unwrap();
        assert!((r[0] - 10f64.to_radians()).abs() < 1e-12, "{r:?}");
        assert!(aid_residual(&earth, &epochs, 10.5, &Event::Heading(heading)).is_none());
        assert!(aid_residual(&earth, &epochs, 10.0, &Event::Tick(10.0)).is_none());
    }

    /// A store that spills gives the same smoothed epochs as one that does not, bit for bit,
    /// and keeps no more records in memory than its budget.
    #[test]
    fn spilling_to_a_file_changes_nothing_and_bounds_memory() {
        let run = |bytes: usize| {
            let mut st = EpochStore::<N>::new(SmoothingConfig { memory_bytes: bytes });
            for k in 0..50 {
                let (t, nav, phi, p) = record(k);
                st.begin(t, nav, phi, p);
                if k % 3 == 0 {
                    st.updated(&SVector::<f64, N>::from_fn(|i, _| 1e-7 * (i as f64 - 6.0)), nav, p * 0.5);
                }
            }
            let out = st.smooth(|_| (6.4e6, 6.4e6), usize::MAX).unwrap().to_vec().unwrap();
            (out, st.spilled(), st.peak_in_memory())
        };
        let (a, spilled_a, _) = run(usize::MAX);
        // The smoothed track through its own file: the same epochs, bit for bit, in order.
        for out_bytes in [1, 7 * std::mem::size_of::<SmoothedEpoch>(), 50 * std::mem::size_of::<SmoothedEpoch>()] {
            let mut st = EpochStore::<N>::new(SmoothingConfig { memory_bytes: 4 * EpochStore::<N>::record_bytes() });
            for k in 0..50 {
                let (t, nav, phi, p) = record(k);
                st.begin(t, nav, phi, p);
            }
            let mut track = st.smooth(|_| (6.4e6, 6.4e6), out_bytes).unwrap();
            assert_eq!(track.len(), 50);
            let cap = (out_bytes / std::mem::size_of::<SmoothedEpoch>()).max(1);
            assert_eq!(track.spilled(), (50 - 1) / cap * cap, "{out_bytes}");
            let mut no_file = EpochStore::<N>::new(SmoothingConfig { memory_bytes: usize::MAX });
            for k in 0..50 {
                let (t, nav, phi, p) = record(k);
                no_file.begin(t, nav, phi, p);
            }
            let expected = no_file.smooth(|_| (6.4e6, 6.4e6), usize::MAX).unwrap().to_vec().unwrap();
            assert_eq!(track.to_vec().unwrap(), expected, "{out_bytes}");
            // Walked twice: the file is read again from its end.
            assert_eq!(track.to_vec().unwrap(), expected, "{out_bytes}");
        }
        let rb = EpochStore::<N>::record_bytes();
        let (b, spilled_b, peak_b) = run(4 * rb);
        assert_eq!(spilled_a, 0);
        assert!(spilled_b >= 48 && peak_b <= 4, "{spilled_b} {peak_b}");
        assert_eq!(a, b);
        assert_eq!(a.len(), 50);
        assert!(a.windows(2).all(|w| w[0].t < w[1].t));
    }

    /// The one-walk residuals over a spilled track equal aid_residual on the whole slice,
    /// record by record, for records out of time order, between epochs, past the last one and
    /// of events without a residual.
    #[test]
    fn residuals_in_one_walk_equal_the_lookup_per_record() {
        use crate::earth::SphericalEarth;
        use crate::nav::{Event, HeadingEvent, RangeEvent};
        let mut st = EpochStore::<N>::new(SmoothingConfig { memory_bytes: usize::MAX });
        for k in 0..50 {
            let (t, nav, phi, p) = record(k);
            st.begin(t, nav, phi, p);
        }
        let mut track = st.smooth(|_| (6.4e6, 6.4e6), 3 * std::mem::size_of::<SmoothedEpoch>()).unwrap();
        assert!(track.spilled() > 0);
        let all = track.to_vec().unwrap();
        let beacon = crate::aiding::range::Beacon { lat: 0.1, lon: 0.2, depth: 100.0 };
        let range = |t| Some(Event::Range(RangeEvent { t, beacon, range: 90.0, sigma: 1.0, lever_arm: Vector3::zeros() }));
        let heading = |t| Some(Event::Heading(HeadingEvent { t, heading: 0.3, sigma: 0.01 }));
        let records = vec![
            (30.0, range(30.0)),
            (2.0, heading(2.0)),
            (2.0 + 5e-7, range(2.0)),
            (2.5, range(2.5)),
            (49.0, heading(49.0)),
            (60.0, range(60.0)),
            (10.0, Some(Event::Tick(10.0))),
            (11.0, None),
            (0.0, heading(0.0)),
            (30.0, heading(30.0)),
        ];
        let earth = SphericalEarth::SEED;
        let walked = aid_residuals_walk(&earth, &mut track, &records).unwrap();
        let each: Vec<_> = records.iter().map(|(t, ev)| ev.and_then(|ev| aid_residual(&earth, &all, *t, &ev))).collect();
        assert_eq!(format!("{walked:?}"), format!("{each:?}"));
        assert_eq!(walked.iter().filter(|r| r.is_some()).count(), 6, "{walked:?}");
    }
}
