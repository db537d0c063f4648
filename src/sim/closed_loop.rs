//! The simulation source and its Monte Carlo: a simulated run emits the sensor events of a
//! truth trajectory (IMU samples, depth readings, DVL pings with their no-lock and dropout
//! epochs) into the one engine, crate::nav::Navigator, and keeps the truth to measure the
//! navigation's errors at each DVL epoch.
//!
//! Event times: IMU sample j ends at j·Δt; depth reading m is at m·T_depth, DVL ping k at
//! k·T_DVL, each on an IMU sample (a whole number of samples, odd or even). A dropout is a
//! tick (the epoch's covariance is propagated, nothing measured).
//!
//! Position fixes and ranges (crate::aiding::fix, crate::aiding::range): a scenario's `[usbl]`,
//! `[gps]` and `[beacons]` tables add USBL fixes, surface GPS fixes and beacon ranges, emitted at
//! DVL epochs after the epoch's ping (at the fix's ping time; with `usbl.apply = "arrival"` at
//! its arrival, between IMU samples if so). Near the surface (depth < `gps.dvl_min_depth`) the
//! DVL has no bottom lock. Each fix and range is recorded ([`FixOut`], [`RangeOut`]): its
//! outcome, its NIS, and the forward filter's error just before it, which is the innovation plus
//! the fix's own simulated error (computed − measured + measured − true = computed − true, of
//! the antenna's position at the time the fix is applied).
//!
//! Headings (crate::aiding::heading, "A simulated heading sensor"): a scenario's
//! `[heading_sensor]` adds a compass or AHRS heading at DVL epochs after the epoch's ping, handled
//! as the fixes and ranges are (recorded one by one, [`HeadingOut`]; tallied over runs in
//! [`AidMetrics::heading`]).
//!
//! Beams (crate::aiding::beams): a ping with too few beams locked ([`Ping::Beams`], in water
//! track [`Ping::WaterBeams`] to [`Navigator::dvl_water_beams`]) goes to the
//! navigator beam by beam when [`crate::aiding::beams::BeamsModel::classify`] says so
//! (`dvl.beams.per_beam = true` and enough beams, its status `updated` etc. like a
//! ping's, counted in [`Counts::beam_updates`], its epoch NIS NaN: it has k, not 2, degrees
//! of freedom) or is dropped as no bottom lock (`per_beam = false`); the DVL's random numbers
//! do not depend on that choice, so the two runs of a seed see the same errors.
//!
//! Monte Carlo: run r draws its sensor errors from ChaCha8 seeded with `seed`, streams 4r … 4r+3
//! (initial errors, IMU, DVL, depth), and the fix and range sources from streams 2⁴⁰ + 4r … +2
//! (USBL, GPS, beacons; + 3 the heading sensor), so that adding them leaves every other
//! sensor's numbers as they were;
//! runs are grouped in fixed chunks whose per-epoch sums are
//! merged in chunk order, so results are bit-identical for any number of threads. The chunks
//! are computed and folded a window at a time, and can be sharded over processes and merged
//! bit for bit ([`monte_carlo_planned`], `crate::report::shard`).

use crate::sim::sensors::{mounted, BeaconSim, DepthSim, DvlSim, GpsSim, HeadingSim, Ping, SimFix, UsblSim};
use crate::aiding::fix::FixTiming;
use crate::nav::{Aid, BeamsEvent, Corrections, DepthEvent, DvlEvent, Event, FixEvent, HeadingEvent, ImuEvent, Linearisation, NavConfig, Navigator, RangeEvent, Start, UpdateRecord, UpdateStatus};
use std::collections::{BTreeMap, VecDeque};
use crate::filters::{FilterKind, RejectReason};
use crate::sim::imu::ImuSim;
use crate::ins::{euler_from_dcm, rot_exp, ImuSample, NavState};
use crate::sim::scenario::Scenario;
use crate::sim::trajectory::{Prefetch, StreamedTruth, Truth, TruthCursor, TruthRecord, TruthSource};
use crate::earth::EarthModel;
use crate::error::Result;
use crate::math::words::{ChunkPlan, WordError, WordReader, WordWriter};
use nalgebra::{Matrix2, Vector2, Vector3};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

/// Runs per chunk of the deterministic reduction.
const CHUNK: usize = 4;
/// First random stream of the fix and range sources (module docs).
const AID_STREAMS: u64 = 1 << 40;

/// The source of a position fix.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum FixSource {
    /// USBL from the support ship.
    Usbl,
    /// GPS at the surface.
    Gps,
}

/// One position fix of one run.
#[derive(Debug, Clone, Copy, serde::Serialize)]
pub struct FixOut {
    /// Its source.
    pub source: FixSource,
    /// The time it describes (the acoustic ping; for GPS its time), s.
    pub t_ping: f64,
    /// The time it was applied, s.
    pub t_applied: f64,
    /// What the filter did with it (crate::nav::UpdateStatus names; `not-applied` if the run
    /// ended first).
    pub status: &'static str,
    /// Its NIS (2 d.o.f.).
    pub nis: f64,
    /// The σ per axis the source reported, m.
    pub sigma_m: f64,
    /// Slant range from the ship (USBL), m.
    pub slant_range_m: f64,
    /// Whether the simulation made it an outlier.
    pub outlier: bool,
    /// The fix's own error (measured − true), north, east, m.
    pub fix_error_ne_m: [f64; 2],
    /// The forward filter's error of the antenna position just before the fix (computed −
    /// true), north, east, m.
    pub error_before_ne_m: [f64; 2],
    /// With smoothing: the smoothed track's error of the antenna position at the epoch the fix
    /// was applied at (computed − true), north, east, m; NaN without smoothing or if the fix
    /// was not applied.
    pub error_smoothed_ne_m: [f64; 2],
}

/// One beacon range of one run.
#[derive(Debug, Clone, Copy, serde::Serialize)]
pub struct RangeOut {
    /// Time, s.
    pub t: f64,
    /// The beacon's index in `[[beacons.beacon]]` (from 0).
    pub beacon: usize,
    /// What the filter did with it.
    pub status: &'static str,
    /// Its NIS (1 d.o.f.).
    pub nis: f64,
    /// The true slant range, m.
    pub true_range_m: f64,
    /// The forward filter's range error just before it (computed − true), m.
    pub error_before_m: f64,
    /// With smoothing: the smoothed track's range error at the epoch it was applied at
    /// (computed − true), m; NaN otherwise.
    pub error_smoothed_m: f64,
}

/// One heading of one run (`[heading_sensor]`).
#[derive(Debug, Clone, Copy, serde::Serialize)]
pub struct HeadingOut {
    /// Time, s.
    pub t: f64,
    /// What the filter did with it.
    pub status: &'static str,
    /// Its NIS (1 d.o.f.).
    pub nis: f64,
    /// The true heading, deg.
    pub true_heading_deg: f64,
    /// The measurement's own error (measured − true, bias included), deg.
    pub heading_error_deg: f64,
    /// The forward filter's heading error just before it (computed − true), deg.
    pub error_before_deg: f64,
    /// With smoothing: the smoothed attitude's heading error at the epoch it was applied at
    /// (computed − true), deg; NaN otherwise.
    pub error_smoothed_deg: f64,
}

/// A fix, range or heading emitted, waiting for the navigator's record of it. A range and a
/// heading carry their own simulated error (measured − true).
#[derive(Debug, Clone, Copy)]
enum Emitted {
    Fix(FixOut),
    Range(RangeOut, f64),
    Heading(HeadingOut, f64),
}

/// The sources of fixes and ranges of one run, and what became of their measurements.
struct AidSources {
    usbl: Option<(UsblSim, ChaCha8Rng)>,
    gps: Option<(GpsSim, ChaCha8Rng)>,
    beacons: Option<(BeaconSim, ChaCha8Rng)>,
    heading: Option<(HeadingSim, ChaCha8Rng)>,
    /// Events not yet given to the navigator (arrival-time USBL fixes), in time order.
    pending: VecDeque<(Event, Emitted)>,
    /// Events given, waiting for their record.
    awaiting: VecDeque<(Event, Emitted)>,
    fixes: Vec<FixOut>,
    ranges: Vec<RangeOut>,
    headings: Vec<HeadingOut>,
    /// Per entry of `fixes` / `ranges` / `headings`: the event and the time of the state it was
    /// applied to (for the smoothed errors; ranges and headings with their own error), None if
    /// never applied.
    fix_applied: Vec<Option<(Event, f64)>>,
    range_applied: Vec<Option<(Event, f64, f64)>>,
    heading_applied: Vec<Option<(Event, f64, f64)>>,
}

impl AidSources {
    fn new(sc: &Scenario, earth: &dyn crate::earth::EarthModel, seed: u64, run: u64, lat0: f64, lon0: f64) -> Self {
        AidSources {
            usbl: sc.usbl.as_ref().map(|_| (UsblSim::new(lat0, lon0), rng(seed, AID_STREAMS + 4 * run))),
            gps: sc.gps.as_ref().map(|_| (GpsSim, rng(seed, AID_STREAMS + 4 * run + 1))),
            beacons: sc.beacons.as_ref().map(|b| (BeaconSim::new(b, earth, lat0, lon0), rng(seed, AID_STREAMS + 4 * run + 2))),
            heading: sc.heading_sensor.as_ref().map(|_| (HeadingSim, rng(seed, AID_STREAMS + 4 * run + 3))),
            pending: VecDeque::new(),
            awaiting: VecDeque::new(),
            fixes: Vec::new(),
            ranges: Vec::new(),
            headings: Vec::new(),
            fix_applied: Vec::new(),
            range_applied: Vec::new(),
            heading_applied: Vec::new(),
        }
    }

    /// Whether the scenario has a source of fixes, ranges or headings.
    fn any(&self) -> bool {
        self.usbl.is_some() || self.gps.is_some() || self.beacons.is_some() || self.heading.is_some()
    }

    /// Whether DVL epoch time `t` (s) is on a schedule of `interval` from `start` (both whole
    /// numbers of DVL intervals).
    fn due(t: f64, start: f64, interval: f64) -> bool {
        let k = (t - start) / interval;
        t >= start - 1e-9 && (k - k.round()).abs() < 1e-6
    }

    /// The measurements of DVL epoch `t` of the truth `truth`, queued in `pending`.
    fn emit(&mut self, sc: &Scenario, earth: &dyn crate::earth::EarthModel, t: f64, truth: &NavState) {
        let fix_event = |f: &SimFix, t: f64, lever: &[f64; 3]| {
            Event::Fix(FixEvent { t, lat: f.lat, lon: f.lon, covariance: Matrix2::identity() * (f.sigma * f.sigma), lever_arm: Vector3::from(*lever) })
        };
        let out = |source, f: &SimFix, t_applied| FixOut {
            source,
            t_ping: t,
            t_applied,
            status: "not-applied",
            nis: f64::NAN,
            sigma_m: f.sigma,
            slant_range_m: f.slant_range,
            outlier: f.outlier,
            fix_error_ne_m: f.error_ne,
            error_before_ne_m: [f64::NAN; 2],
            error_smoothed_ne_m: [f64::NAN; 2],
        };
        if let (Some(m), Some((sim, rng))) = (&sc.usbl, &mut self.usbl) {
            if Self::due(t, m.start, m.interval) {
                let f = sim.fix(m, earth, truth, rng);
                let ta = if m.timing == FixTiming::Arrival { t + m.latency } else { t };
                self.pending.push_back((fix_event(&f, ta, &m.lever_arm), Emitted::Fix(out(FixSource::Usbl, &f, ta))));
            }
        }
        if let (Some(m), Some((sim, rng))) = (&sc.gps, &mut self.gps) {
            if Self::due(t, m.interval, m.interval) {
                if let Some(f) = sim.fix(m, earth, truth, rng) {
                    self.pending.push_back((fix_event(&f, t, &m.lever_arm), Emitted::Fix(out(FixSource::Gps, &f, t))));
                }
            }
        }
        if let (Some(m), Some((sim, rng))) = (&sc.beacons, &mut self.beacons) {
            if Self::due(t, m.interval, m.interval) {
                for (i, range, rho) in sim.ranges(m, earth, truth, rng) {
                    let b = sim.beacons[i];
                    let ev = Event::Range(RangeEvent { t, beacon: b, range, sigma: m.sigma, lever_arm: Vector3::from(m.lever_arm) });
                    let o = RangeOut { t, beacon: i, status: "not-applied", nis: f64::NAN, true_range_m: rho, error_before_m: f64::NAN, error_smoothed_m: f64::NAN };
                    self.pending.push_back((ev, Emitted::Range(o, range - rho)));
                }
            }
        }
        if let (Some(m), Some((sim, rng))) = (&sc.heading_sensor, &mut self.heading) {
            if Self::due(t, m.interval, m.interval) {
                let (psi, err) = sim.heading(m, truth, rng);
                let ev = Event::Heading(HeadingEvent { t, heading: psi, sigma: m.sigma });
                let deg = 180.0 / std::f64::consts::PI;
                let o = HeadingOut {
                    t,
                    status: "not-applied",
                    nis: f64::NAN,
                    true_heading_deg: crate::aiding::heading::heading_of(&truth.c_bn) * deg,
                    heading_error_deg: err * deg,
                    error_before_deg: f64::NAN,
                    error_smoothed_deg: f64::NAN,
                };
                self.pending.push_back((ev, Emitted::Heading(o, err)));
            }
        }
        // Arrival-time fixes may come after later epochs' fixes.
        self.pending.make_contiguous().sort_by(|a, b| event_time(&a.0).total_cmp(&event_time(&b.0)));
    }

    /// Give the navigator every pending event with a time before `t` (or at it, `inclusive`).
    #[inline]
    fn flush(&mut self, nav: &mut Navigator, t: f64, inclusive: bool) -> Result<()> {
        while let Some((ev, _)) = self.pending.front() {
            let te = event_time(ev);
            if te > t + 1e-9 || (!inclusive && te >= t - 1e-9) {
                break;
            }
            let (ev, em) = self.pending.pop_front().expect("front exists");
            nav.push(&ev)?;
            self.awaiting.push_back((ev, em));
        }
        Ok(())
    }

    /// A fix or range record from the navigator: it belongs to the oldest event given.
    fn record(&mut self, r: &UpdateRecord) {
        let Some((ev, em)) = self.awaiting.pop_front() else { return };
        match em {
            Emitted::Fix(mut f) => {
                f.status = r.status.name();
                f.nis = r.nis;
                f.t_applied = r.t;
                f.error_before_ne_m = [r.innovation[0] + f.fix_error_ne_m[0], r.innovation[1] + f.fix_error_ne_m[1]];
                self.fixes.push(f);
                self.fix_applied.push(Some((ev, r.t_state)));
            }
            Emitted::Range(mut o, meas_err) => {
                o.status = r.status.name();
                o.nis = r.nis;
                o.error_before_m = r.innovation[0] + meas_err;
                self.ranges.push(o);
                self.range_applied.push(Some((ev, r.t_state, meas_err)));
            }
            Emitted::Heading(mut o, meas_err) => {
                o.status = r.status.name();
                o.nis = r.nis;
                // computed − true = (computed − measured) + (measured − true), wrapped.
                o.error_before_deg = crate::aiding::heading::wrap(r.innovation[0] + meas_err).to_degrees();
                self.headings.push(o);
                self.heading_applied.push(Some((ev, r.t_state, meas_err)));
            }
        }
    }

    /// At the end of the run: the events never applied.
    fn finish(&mut self) {
        for em in self.awaiting.drain(..).chain(self.pending.drain(..)).map(|(_, e)| e) {
            match em {
                Emitted::Fix(f) => {
                    self.fixes.push(f);
                    self.fix_applied.push(None);
                }
                Emitted::Range(o, _) => {
                    self.ranges.push(o);
                    self.range_applied.push(None);
                }
                Emitted::Heading(o, _) => {
                    self.headings.push(o);
                    self.heading_applied.push(None);
                }
            }
        }
    }

    /// With the smoothed track: each applied fix's and range's smoothed error against the
    /// truth — the residual of the measurement at the smoothed state
    /// (crate::nav::smoothing::aid_residual: computed − measured) plus the measurement's own
    /// simulated error (measured − true).
    fn smoothed(&mut self, earth: &dyn crate::earth::EarthModel, sm: &[crate::nav::SmoothedEpoch]) {
        use crate::nav::smoothing::aid_residual;
        for (f, a) in self.fixes.iter_mut().zip(&self.fix_applied) {
            if let Some(r) = a.and_then(|(ev, ts)| aid_residual(earth, sm, ts, &ev)) {
                f.error_smoothed_ne_m = [r[0] + f.fix_error_ne_m[0], r[1] + f.fix_error_ne_m[1]];
            }
        }
        for (o, a) in self.ranges.iter_mut().zip(&self.range_applied) {
            if let Some((r, e)) = a.and_then(|(ev, ts, e)| aid_residual(earth, sm, ts, &ev).map(|r| (r, e))) {
                o.error_smoothed_m = r[0] + e;
            }
        }
        for (o, a) in self.headings.iter_mut().zip(&self.heading_applied) {
            if let Some((r, e)) = a.and_then(|(ev, ts, e)| aid_residual(earth, sm, ts, &ev).map(|r| (r, e))) {
                o.error_smoothed_deg = crate::aiding::heading::wrap(r[0] + e).to_degrees();
            }
        }
    }
}

fn event_time(e: &Event) -> f64 {
    match e {
        Event::Fix(f) => f.t,
        Event::Range(r) => r.t,
        Event::Heading(h) => h.t,
        Event::Imu(i) => i.t,
        Event::Dvl(d) => d.t,
        Event::Depth(d) => d.t,
        Event::Beams(b) | Event::WaterBeams(b) => b.t,
        Event::DvlWater(d) => d.t,
        Event::Tick(t) => *t,
    }
}

/// What happened to the DVL ping of an epoch.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Status {
    /// The ping updated the filter.
    Updated,
    /// The innovation gate rejected the ping (or the update failed).
    Rejected,
    /// The DVL had no bottom lock (the ping carries no velocity).
    NoBottomLock,
    /// The ping was lost (no report at all).
    Dropout,
    /// A valid ping that a free-inertial (diagnostic) run does not use.
    Unused,
}

impl Status {
    /// The name written in nav.csv and the summaries.
    pub fn name(self) -> &'static str {
        match self {
            Status::Updated => "updated",
            Status::Rejected => "rejected",
            Status::NoBottomLock => "no-bottom-lock",
            Status::Dropout => "dropout",
            Status::Unused => "unused",
        }
    }
}

/// One epoch of one run, after the update.
#[derive(Debug, Clone, Copy)]
pub struct EpochOut {
    /// Time, s.
    pub t: f64,
    /// Position error (computed − true), north and east, m.
    pub err_n: f64,
    /// Position error (computed − true), east, m.
    pub err_e: f64,
    /// Filter variance of the north and east position error, m².
    pub var_n: f64,
    /// Filter variance of the east position error, m².
    pub var_e: f64,
    /// Horizontal position NEES (2 d.o.f.).
    pub nees: f64,
    /// NIS of the ping (NaN without a ping, and for a per-beam update).
    pub nis: f64,
    /// NIS of a per-beam update (χ² with `beams_used` − 1 degrees of freedom with the vertical
    /// eliminated, `beams_used` with it inflated; NaN otherwise).
    pub beam_nis: f64,
    /// Beams of a per-beam update (0 otherwise).
    pub beams_used: u8,
    /// What happened to the epoch's ping.
    pub status: Status,
}

/// A row of nav.csv.
#[derive(Debug, Clone, Copy)]
pub struct NavRow {
    /// The epoch's errors, variances and status.
    pub out: EpochOut,
    /// The estimated navigation state.
    pub est: NavState,
    /// The true navigation state.
    pub truth: NavState,
    /// Estimated heading, pitch, roll, rad.
    pub est_euler: (f64, f64, f64),
    /// True heading, pitch, roll, rad.
    pub true_euler: (f64, f64, f64),
    /// Filter variance of the heading error, rad².
    pub var_heading: f64,
}

/// Counts of one run or summed over runs. Every ping is counted once:
/// pings = updates + rejected + no_bottom_lock + dropouts + unused + alignment (failed updates
/// are counted among the rejected; inside an in-motion alignment's window a ping is used by the
/// alignment, or has no bottom lock, is a dropout, or is unused, as the navigator counts it).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize)]
pub struct Counts {
    /// DVL pings, all outcomes.
    pub pings: u64,
    /// Pings that updated the filter.
    pub updates: u64,
    /// Pings the gate rejected (and failed updates).
    pub rejected: u64,
    /// Pings without bottom lock.
    pub no_bottom_lock: u64,
    /// Pings lost (dropouts and outages).
    pub dropouts: u64,
    /// Outliers the simulation injected.
    pub outliers_injected: u64,
    /// Injected outliers the gate rejected.
    pub outliers_rejected: u64,
    /// Depth updates applied.
    pub depth_updates: u64,
    /// Updates that failed in the filter (counted among the rejected too).
    pub failed_updates: u64,
    /// Valid pings a free-inertial run ignores.
    pub unused: u64,
    /// Pings with too few beams for a velocity (used beam by beam, or dropped as no bottom
    /// lock: crate::aiding::beams).
    pub beam_pings: u64,
    /// Of those, the ones used beam by beam (counted among the updates too).
    pub beam_updates: u64,
    /// Of those, the ones dropped for too few beams (`per_beam = false`, or a single beam with
    /// the vertical eliminated), counted among the pings without bottom lock too.
    pub beam_dropped: u64,
    /// Water-track pings that updated the filter (counted among the updates too).
    pub water_updates: u64,
    /// Pings the in-motion alignment used ([`Scenario::in_motion`]; not written when 0, so
    /// the other summaries are unchanged).
    #[serde(skip_serializing_if = "is_zero")]
    pub alignment: u64,
}

fn is_zero(v: &u64) -> bool {
    *v == 0
}

impl Counts {
    fn add(&mut self, o: &Counts) {
        self.pings += o.pings;
        self.updates += o.updates;
        self.rejected += o.rejected;
        self.no_bottom_lock += o.no_bottom_lock;
        self.dropouts += o.dropouts;
        self.outliers_injected += o.outliers_injected;
        self.outliers_rejected += o.outliers_rejected;
        self.depth_updates += o.depth_updates;
        self.failed_updates += o.failed_updates;
        self.unused += o.unused;
        self.beam_pings += o.beam_pings;
        self.beam_updates += o.beam_updates;
        self.water_updates += o.water_updates;
        self.beam_dropped += o.beam_dropped;
        self.alignment += o.alignment;
    }
}

/// Errors to impose instead of drawing them (for tests of sign and observability).
#[derive(Debug, Clone, Copy, Default)]
pub struct Injection {
    /// Initial attitude error φ, rad (instead of the drawn one).
    pub phi: Option<Vector3<f64>>,
    /// Gyro bias, rad/s (instead of the drawn one).
    pub gyro_bias: Option<Vector3<f64>>,
    /// Accelerometer bias, m/s² (instead of the drawn one).
    pub accel_bias: Option<Vector3<f64>>,
}

/// Where a run's [`NavRow`]s go as they are produced ([`RunOptions::row_sink`]): nav.csv
/// written row by row, so that its memory does not grow with the mission. An error it returns
/// ends the run with that error.
#[derive(Clone)]
pub struct RowSink(pub std::sync::Arc<dyn Fn(&NavRow) -> Result<()> + Send + Sync>);

impl std::fmt::Debug for RowSink {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("RowSink")
    }
}

/// Where a run's update records go as the navigator produces them ([`RunOptions::record_sink`]):
/// every DVL, depth, fix, range and heading record, accepted or not, for a check that reads
/// them all (the noise self-check of `simulate`, crate::analysis::noise_check) without the run
/// keeping them.
#[derive(Clone)]
pub struct RecordSink(pub std::sync::Arc<dyn Fn(&UpdateRecord) + Send + Sync>);

impl std::fmt::Debug for RecordSink {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("RecordSink")
    }
}

/// What run 0 of a Monte Carlo hands on as it goes ([`monte_carlo_streamed`]).
#[derive(Debug, Clone, Default)]
pub struct Run0Sinks {
    /// Its nav rows ([`RunOptions::row_sink`]; [`McResult::run0`]'s rows then stay empty).
    pub rows: Option<RowSink>,
    /// Its update records ([`RunOptions::record_sink`]).
    pub records: Option<RecordSink>,
}

/// Options of one run.
#[derive(Debug, Clone, Default)]
pub struct RunOptions {
    /// Keep every epoch's [`NavRow`] (for nav.csv) in [`RunResult::rows`] — or, with
    /// [`RunOptions::row_sink`], hand each to the sink as it is produced and keep none — and
    /// the tracks in [`RunResult::track`].
    pub keep_rows: bool,
    /// With `keep_rows`: give each row to this sink instead of keeping it.
    pub row_sink: Option<RowSink>,
    /// Give each update record to this sink as it is produced (none kept).
    pub record_sink: Option<RecordSink>,
    /// Errors to impose instead of drawing them.
    pub inject: Injection,
    /// Run the INS without the filter (no DVL updates, no feedback).
    pub free_inertial: bool,
    /// Start at the truth (no initial errors are drawn into the state; the random numbers
    /// are still consumed, so the sensors' errors are the same).
    pub start_at_truth: bool,
    /// Diagnostic: linearise A and H at the truth instead of the estimate (what the linear
    /// covariance analysis of `auvnav paper` does); not available to a real vehicle.
    pub oracle_linearization: bool,
    /// Simulate the sensors with these models instead of the scenario's (the filter keeps
    /// the scenario's): for tests with known errors.
    pub truth_imu: Option<crate::ins::imu_model::ImuModel>,
    /// Simulate the DVL with this model instead of the scenario's.
    pub truth_dvl: Option<crate::aiding::dvl::DvlModel>,
    /// Run the RTS smoother after the run (its epoch store's configuration): fills
    /// [`RunResult::smoothed`]. Off by default.
    pub smooth: Option<crate::nav::SmoothingConfig>,
    /// Sum the DVL updates' NIS into consecutive windows of this many updates
    /// ([`RunResult::nis_windows`]) instead of keeping each ([`RunResult::update_nis`] stays
    /// empty): memory 24 B per window instead of 16 B per update. None by default.
    pub nis_window: Option<usize>,
    /// Generate the truth ahead of the run on a second thread
    /// ([`crate::sim::trajectory::Prefetch`]): the same bits, about a third less wall time
    /// when a core would otherwise be idle (fewer runs than threads). Ignored with
    /// `oracle_linearization`, which reads the truth ahead itself. Off by default.
    pub prefetch_truth: bool,
}

impl RunOptions {
    /// The navigator's update records so far, each given to [`RunOptions::record_sink`] as it
    /// is taken.
    fn take_records<'a>(&'a self, nav: &'a mut Navigator) -> impl Iterator<Item = UpdateRecord> + 'a {
        nav.take_records().inspect(move |r| {
            if let Some(k) = &self.record_sink {
                (k.0)(r);
            }
        })
    }
}

/// What one closed-loop run produced.
#[derive(Debug, Clone)]
pub struct RunResult {
    /// Every output epoch's errors and status (every DVL epoch unless `[output] interval`
    /// says otherwise: [`Scenario::output_every`]).
    pub epochs: Vec<EpochOut>,
    /// The nav.csv rows (empty unless [`RunOptions::keep_rows`], and with
    /// [`RunOptions::row_sink`], where they went instead).
    pub rows: Vec<NavRow>,
    /// With [`RunOptions::keep_rows`]: the estimated and true (latitude, longitude), rad, and
    /// the true height, m, at every output epoch, for track.svg, track.geojson and the smoothed
    /// track (40 B an epoch, kept also when the rows are streamed).
    pub track: Vec<[f64; 5]>,
    /// What became of the pings.
    pub counts: Counts,
    /// The filter's accumulated corrections.
    pub corrections: Corrections,
    /// The run's true gyro drift at the end (b + m), and true DVL errors.
    pub true_gyro_drift: Vector3<f64>,
    /// The run's true DVL errors at the end.
    pub true_dvl: (f64, f64, f64),
    /// Every position fix (USBL, GPS), in time order.
    pub fixes: Vec<FixOut>,
    /// Every beacon range, in time order.
    pub ranges: Vec<RangeOut>,
    /// Every heading (`[heading_sensor]`), in time order.
    pub headings: Vec<HeadingOut>,
    /// With [`RunOptions::smooth`]: the smoothed estimate's errors at the epochs of
    /// [`RunResult::epochs`] (NIS NaN, the forward status), else empty.
    pub smoothed: Vec<EpochOut>,
    /// With [`RunOptions::smooth`]: what the smoother's epoch store held.
    pub smoothing: Option<crate::nav::SmoothingStats>,
    /// The calibration states' estimates and σ at the end (a named `filter.states` layout
    /// only, crate::nav::layout).
    pub calibration: Option<Vec<crate::nav::layout::CalibrationEstimate>>,
    /// The simulated truth of each of [`RunResult::calibration`], in its unit (NaN where the
    /// simulation has none to give), at the end of the run.
    pub calibration_truth: Vec<f64>,
    /// Length of the truth trajectory at the end of the run, m.
    pub truth_distance: f64,
    /// (time, NIS) of every DVL update of the run (also between output epochs), for the
    /// consistency monitor; empty with [`RunOptions::nis_window`].
    pub update_nis: Vec<(f64, f64)>,
    /// With [`RunOptions::nis_window`]: the run's consecutive windows of W DVL updates (the
    /// last may be shorter), each its NIS sum, its last update's DVL epoch and time.
    pub nis_windows: Vec<NisWindow>,
    /// Bit k−1 is set when DVL epoch k (1-based) had an update with a finite NIS (what
    /// [`RunResult::update_nis`] lists): 1 bit per DVL epoch.
    pub update_epochs: Vec<u64>,
    /// With the state block `current` (water track): the current estimate against the
    /// simulated current at every output epoch; else empty.
    pub current: Vec<CurrentOut>,
    /// With an in-motion start ([`Scenario::in_motion`]): what the alignment found, against
    /// the truth at the window's end.
    pub in_motion: Option<InMotionOut>,
}

/// An in-motion alignment of one run against the truth ([`RunResult::in_motion`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct InMotionOut {
    /// The alignment's solution (what `process` reports).
    pub solution: crate::ins::oba::InMotionSolution,
    /// The true heading at the solution's time, rad.
    pub true_heading: f64,
    /// The heading error (solution − truth), wrapped to (−π, π], rad.
    pub heading_error: f64,
}

/// The in-motion alignments' heading errors over the runs of a Monte Carlo
/// ([`McResult::alignment`]): sums, merged in chunk order.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct AlignmentStats {
    /// Runs.
    pub n: u64,
    /// Σ heading error², rad².
    pub sum_err2: f64,
    /// Σ (heading error / the alignment's σ)².
    pub sum_z2: f64,
    /// Σ the alignment's σ², rad².
    pub sum_sigma2: f64,
    /// Runs whose heading error was within 2σ.
    pub within_2sigma: u64,
}

impl AlignmentStats {
    fn add(&mut self, o: &InMotionOut) {
        let (e, s) = (o.heading_error, o.solution.sigma_heading);
        self.n += 1;
        self.sum_err2 += e * e;
        self.sum_z2 += (e / s).powi(2);
        self.sum_sigma2 += s * s;
        self.within_2sigma += u64::from(e.abs() <= 2.0 * s);
    }

    fn merge(&mut self, o: &AlignmentStats) {
        self.n += o.n;
        self.sum_err2 += o.sum_err2;
        self.sum_z2 += o.sum_z2;
        self.sum_sigma2 += o.sum_sigma2;
        self.within_2sigma += o.within_2sigma;
    }

    /// RMS heading error, rad.
    pub fn rms_error(&self) -> f64 {
        (self.sum_err2 / self.n as f64).sqrt()
    }

    /// RMS of the alignments' own σ, rad.
    pub fn rms_sigma(&self) -> f64 {
        (self.sum_sigma2 / self.n as f64).sqrt()
    }

    /// Mean of (error/σ)²: χ²(n)/n for a consistent σ (mean 1, σ √(2/n)).
    pub fn mean_z2(&self) -> f64 {
        self.sum_z2 / self.n as f64
    }
}

/// One window of a run's DVL-update NIS sequence ([`RunOptions::nis_window`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NisWindow {
    /// Σ NIS over the window's updates, summed in order as `[f64]::iter().sum()` sums them.
    pub sum: f64,
    /// Updates in the window.
    pub len: usize,
    /// DVL epoch (1-based) of its last update.
    pub epoch: usize,
    /// Time of its last update, s.
    pub t: f64,
}

/// Accumulates a run's NIS into windows ([`RunOptions::nis_window`]).
struct WindowSums {
    w: usize,
    buf: Vec<f64>,
    last: (usize, f64),
    out: Vec<NisWindow>,
}

impl WindowSums {
    fn new(w: usize) -> WindowSums {
        WindowSums { w: w.max(1), buf: Vec::with_capacity(w.max(1)), last: (0, 0.0), out: Vec::new() }
    }
    fn push(&mut self, epoch: usize, t: f64, nis: f64) {
        self.buf.push(nis);
        self.last = (epoch, t);
        if self.buf.len() == self.w {
            self.close();
        }
    }
    fn close(&mut self) {
        if !self.buf.is_empty() {
            self.out.push(NisWindow { sum: self.buf.iter().sum(), len: self.buf.len(), epoch: self.last.0, t: self.last.1 });
            self.buf.clear();
        }
    }
    fn finish(mut self) -> Vec<NisWindow> {
        self.close();
        self.out
    }
}

/// The estimated against the simulated ocean current at one output epoch (water track,
/// crate::aiding::dvl).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CurrentOut {
    /// Time, s.
    pub t: f64,
    /// Estimated current (east, north), m/s.
    pub estimate: [f64; 2],
    /// Simulated current (east, north), m/s.
    pub truth: [f64; 2],
    /// The estimate's covariance (EE, EN, NN), (m/s)².
    pub covariance: [f64; 3],
    /// Whether the epoch's ping was a water-track ping the filter used.
    pub water: bool,
}

impl CurrentOut {
    /// The error (estimate − truth), east and north, m/s.
    pub fn error(&self) -> [f64; 2] {
        [self.estimate[0] - self.truth[0], self.estimate[1] - self.truth[1]]
    }

    /// The NEES of the current's 2 states (NaN if the covariance is not positive definite).
    pub fn nees(&self) -> f64 {
        let [a, b, c] = self.covariance;
        let det = a * c - b * b;
        let [e, n] = self.error();
        if !(det > 0.0 && a > 0.0) {
            return f64::NAN;
        }
        (c * e * e - 2.0 * b * e * n + a * n * n) / det
    }
}

/// Generate the truth of a scenario.
pub fn truth(sc: &Scenario) -> Truth {
    let earth = sc.earth.model();
    let t = &sc.trajectory;
    crate::sim::trajectory::generate(
        earth.as_ref(),
        &sc.profile,
        t.latitude.si,
        t.longitude.si,
        t.depth.si,
        sc.dt,
        sc.samples(),
        sc.record_every,
    )
}

/// The truth of a scenario as a generator (crate::sim::trajectory::TruthGen): each run
/// generates it again as it consumes it, so memory does not grow with the mission; the
/// numbers are those of [`truth`] bit for bit.
pub fn truth_stream(sc: &Scenario) -> StreamedTruth {
    let t = &sc.trajectory;
    StreamedTruth { earth: std::sync::Arc::from(sc.earth.model()), profile: sc.profile.clone(), start: (t.latitude.si, t.longitude.si, t.depth.si), dt: sc.dt }
}

/// The engine configuration of a scenario (the filter's model of its sensors).
pub fn nav_config(sc: &Scenario, kind: FilterKind, free_inertial: bool) -> NavConfig {
    let mut cfg = NavConfig::new(sc.earth, sc.imu, sc.dvl.clone(), sc.depth, sc.initial);
    cfg.filter = sc.filter;
    cfg.filter.kind = kind;
    cfg.max_imu_gap = 1.5 * sc.dt;
    cfg.max_lag = 0.0;
    cfg.free_inertial = free_inertial;
    cfg.mounting = sc.mounting;
    cfg.beams = sc.beams.clone();
    cfg.water_track = sc.water_track;
    cfg
}

fn rng(seed: u64, stream: u64) -> ChaCha8Rng {
    let mut r = ChaCha8Rng::seed_from_u64(seed);
    r.set_stream(stream);
    r
}

/// The truth as a run reads it: a cursor on this thread, or generated ahead on another
/// ([`RunOptions::prefetch_truth`]); the same samples and records, bit for bit.
enum Reader<'a> {
    Direct(TruthCursor<'a>),
    Ahead(Prefetch),
}

impl Reader<'_> {
    #[inline]
    fn next_imu(&mut self) -> ImuSample {
        match self {
            Reader::Direct(c) => c.next_imu(),
            Reader::Ahead(p) => p.next_imu(),
        }
    }
    fn record(&self) -> TruthRecord {
        match self {
            Reader::Direct(c) => c.record(),
            Reader::Ahead(p) => p.record(),
        }
    }
    /// The record `n` samples ahead, the reader left where it is (a direct cursor only:
    /// `run_once` does not prefetch when it needs this).
    fn record_ahead(&self, n: usize) -> Result<TruthRecord> {
        match self {
            Reader::Direct(c) => {
                let mut ahead = c.clone();
                for _ in 0..n {
                    ahead.next_imu();
                }
                Ok(ahead.record())
            }
            Reader::Ahead(_) => Err(crate::error::Error::invalid("RunOptions", "oracle_linearization reads the truth ahead: it cannot be combined with prefetch_truth")),
        }
    }
}

/// The threads the Monte Carlo may use: those of the rayon pool it runs in, or, outside one,
/// the global pool's as rayon counts them (`RAYON_NUM_THREADS` when set to a positive number,
/// else the machine's parallelism), without starting that pool.
pub fn thread_budget() -> usize {
    if rayon::current_thread_index().is_some() {
        return rayon::current_num_threads();
    }
    std::env::var("RAYON_NUM_THREADS").ok().and_then(|v| v.trim().parse::<usize>().ok()).filter(|&n| n > 0).unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()))
}

/// One closed-loop run.
pub fn run_once(sc: &Scenario, truth: &dyn TruthSource, kind: FilterKind, seed: u64, run: u64, opt: &RunOptions) -> Result<RunResult> {
    debug_assert_eq!(sc.dt, truth.dt(), "the truth's IMU interval is the scenario's");
    if opt.prefetch_truth && !opt.oracle_linearization {
        let samples = sc.epochs * sc.epoch_samples;
        std::thread::scope(|s| run_with(sc, Reader::Ahead(Prefetch::spawn(s, truth, samples, sc.record_every)), kind, seed, run, opt))
    } else {
        run_with(sc, Reader::Direct(truth.cursor()), kind, seed, run, opt)
    }
}

fn run_with(sc: &Scenario, mut cursor: Reader<'_>, kind: FilterKind, seed: u64, run: u64, opt: &RunOptions) -> Result<RunResult> {
    let mut rng_init = rng(seed, 4 * run);
    let mut rng_imu = rng(seed, 4 * run + 1);
    let mut rng_dvl = rng(seed, 4 * run + 2);
    let mut rng_depth = rng(seed, 4 * run + 3);
    let dt = sc.dt;
    let r0 = &cursor.record();
    let earth = sc.earth.model();
    let earth = earth.as_ref();

    // Initial errors, drawn from the filter's own P₀ (a matched filter).
    let mut n = || -> f64 { StandardNormal.sample(&mut rng_init) };
    let i = &sc.initial;
    let (dn, de) = (i.position * n(), i.position * n());
    let dvel = Vector3::new(i.velocity * n(), i.velocity * n(), 0.0);
    let mut phi0 = Vector3::new(i.tilt * n(), i.tilt * n(), i.heading * n());
    if let Some(p) = opt.inject.phi {
        phi0 = p;
    }
    let (dn, de, dvel) = if opt.start_at_truth { (0.0, 0.0, Vector3::zeros()) } else { (dn, de, dvel) };
    if opt.start_at_truth {
        phi0 = Vector3::zeros();
    }
    let rm = earth.meridian_radius(r0.nav.lat) + r0.nav.h;
    let rn = (earth.transverse_radius(r0.nav.lat) + r0.nav.h) * r0.nav.lat.cos();
    let nav0 = NavState {
        lat: r0.nav.lat + dn / rm,
        lon: r0.nav.lon + de / rn,
        h: r0.nav.h,
        vel: r0.nav.vel + dvel,
        c_bn: rot_exp(&(-phi0)) * r0.nav.c_bn,
    };
    let imu_model = opt.truth_imu.unwrap_or(sc.imu);
    let dvl_model = opt.truth_dvl.clone().unwrap_or_else(|| sc.dvl.clone());
    let mut imu = ImuSim::new(&imu_model, dt, &mut rng_imu);
    if let Some(b) = opt.inject.gyro_bias {
        imu.set_gyro_bias(&b);
    }
    if let Some(b) = opt.inject.accel_bias {
        imu.set_accel_bias(&b);
    }
    let field = sc.current.unwrap_or(crate::sim::sensors::CurrentField { mean: [0.0; 2], amplitude: 0.0, period: f64::INFINITY, phase: 0.0, markov_sigma: 0.0, markov_time: f64::INFINITY });
    let mut dvl = DvlSim::new(&dvl_model, &mut rng_dvl);
    dvl = dvl.with_water_track(sc.water_track.map(|w| (w, field)), &mut rng_dvl);
    let mut current_out = Vec::new();
    let depth = DepthSim::new(&sc.depth, &mut rng_depth);
    let mut cfg = nav_config(sc, kind, opt.free_inertial);
    // P₀'s position σ (m) converted to radians at the true start, as the seed's model does.
    cfg.p0_latitude = Some(r0.nav.lat);
    // An in-motion start (Scenario::in_motion): the navigator's own in-motion alignment over
    // the first window (what `process` runs); the filter starts at its end, from the truth
    // there plus the drawn position error (the drawn velocity and attitude errors are not used:
    // the alignment's own errors are the run's).
    let first = sc.first_epoch();
    let mut nav = match sc.in_motion {
        None => Navigator::new(&cfg, Start::Given { t: 0.0, nav: nav0 })?,
        Some(m) => Navigator::new(&cfg, Start::InMotion { lat: r0.nav.lat, lon: r0.nav.lon, depth: -r0.nav.h, window: m.window })?,
    };
    let mut true_heading_at_start = f64::NAN;
    let mut aids = AidSources::new(sc, earth, seed, run, r0.nav.lat, r0.nav.lon);
    let dvl_min_depth = sc.gps.as_ref().map(|g| g.dvl_min_depth);
    if let Some(s) = opt.smooth {
        nav.enable_smoothing(s);
    }
    let out_epochs = sc.output_epochs();
    let mut truths = Vec::with_capacity(if opt.smooth.is_some() { out_epochs } else { 0 });

    let mut counts = Counts::default();
    let mut epochs = Vec::with_capacity(out_epochs);
    let stream_rows = opt.row_sink.as_ref().filter(|_| opt.keep_rows);
    let mut rows = Vec::with_capacity(if opt.keep_rows && stream_rows.is_none() { out_epochs } else { 0 });
    let mut track = Vec::with_capacity(if opt.keep_rows { out_epochs } else { 0 });
    let mut update_nis = Vec::new();
    let mut windows = opt.nis_window.map(WindowSums::new);
    let mut update_epochs = vec![0u64; sc.epochs.div_ceil(64)];
    let mut j = 0usize;
    for k in 1..=sc.epochs {
        if opt.oracle_linearization {
            // A at the truth of t_{k−1}, H at the truth of t_k (what `auvnav paper` does).
            // The cursor is at t_{k−1}; a copy of it reads ahead to t_k.
            let rp = &cursor.record();
            let rk = &cursor.record_ahead(sc.epoch_samples)?;
            let force = crate::ins::specific_force_n(earth, &rp.nav, &Vector3::zeros());
            nav.set_linearisation(Some(Linearisation { nav: rp.nav, force, vel_h: rk.nav.vel }));
        }
        // The IMU samples of (t_{k−1}, t_k], and the depth readings among them.
        while j < k * sc.epoch_samples {
            let m = imu.measure(&cursor.next_imu(), &mut rng_imu);
            j += 1;
            let tj = j as f64 * dt;
            if !aids.pending.is_empty() {
                aids.flush(&mut nav, tj, false)?;
            }
            let (dtheta, dv) = (mounted(&sc.mounting.imu, m.dtheta), mounted(&sc.mounting.imu, m.dv));
            nav.imu(&ImuEvent { t: tj, dt, dtheta, dv })?;
            if !aids.pending.is_empty() {
                aids.flush(&mut nav, tj, true)?;
            }
            if j % sc.depth_samples == 0 {
                let rec = &cursor.record();
                let d = depth.measure(-rec.nav.h, &mut rng_depth);
                let t = (j / sc.depth_samples) as f64 * sc.depth.interval;
                nav.depth(&DepthEvent { t, depth: d, sigma: sc.depth.noise_sigma })?;
            }
        }
        let rec = &cursor.record();
        let t = k as f64 * sc.dvl.interval;
        // The DVL ping.
        counts.pings += 1;
        // A DVL clock offset δt (`dvl.clock_offset`): the ping stamped t reports the truth of t − δt.
        let late = (sc.dvl_clock_offset != 0.0).then(|| delayed_record(sc, earth, rec));
        let mut ping = dvl.ping_beams(&dvl_model, sc.beams.as_ref(), &sc.mounting.dvl, earth, late.as_ref().unwrap_or(rec), &mut rng_dvl);
        if dvl_min_depth.is_some_and(|d| -rec.nav.h < d) {
            ping = Ping::NoBottomLock;
        }
        let outlier = matches!(ping, Ping::Velocity { outlier: true, .. } | Ping::Water { outlier: true, .. });
        let water = matches!(ping, Ping::Water { .. } | Ping::WaterBeams(_));
        if outlier {
            counts.outliers_injected += 1;
        }
        let before = nav.counts();
        match ping {
            Ping::NoBottomLock => nav.dvl(&DvlEvent { t, velocity: None, covariance: None })?,
            Ping::Dropout => nav.tick(t)?,
            Ping::Velocity { v, .. } => nav.dvl(&DvlEvent { t, velocity: Some(mounted(&sc.mounting.dvl, v)), covariance: None })?,
            Ping::Water { v, .. } => nav.dvl_water(&DvlEvent { t, velocity: Some(mounted(&sc.mounting.dvl, v)), covariance: None })?,
            Ping::Beams(beams) | Ping::WaterBeams(beams) => {
                counts.beam_pings += 1;
                let locked = beams.iter().filter(|x| x.is_some()).count();
                if sc.beams.as_ref().is_some_and(|b| b.classify(locked) == crate::aiding::beams::PingUse::PerBeam) {
                    if water {
                        nav.dvl_water_beams(&BeamsEvent { t, beams })?
                    } else {
                        nav.dvl_beams(&BeamsEvent { t, beams })?
                    }
                } else {
                    counts.beam_dropped += 1;
                    nav.dvl(&DvlEvent { t, velocity: None, covariance: None })?
                }
            }
        }
        if k <= first {
            // Inside the in-motion alignment's window: counted as the navigator counted it.
            let after = nav.counts();
            if after.dvl_alignment > before.dvl_alignment {
                counts.alignment += 1;
            } else if after.dvl_no_lock > before.dvl_no_lock {
                counts.no_bottom_lock += 1;
            } else if after.ticks > before.ticks {
                counts.dropouts += 1;
            } else {
                counts.unused += 1;
            }
            // The window's records go to the record sink only (none is an epoch's).
            opt.take_records(&mut nav).for_each(drop);
            if k == first {
                // The window's end: the filter starts here from the truth plus the drawn
                // position error.
                let lat = rec.nav.lat + dn / (earth.meridian_radius(rec.nav.lat) + rec.nav.h);
                let lon = rec.nav.lon + de / ((earth.transverse_radius(rec.nav.lat) + rec.nav.h) * rec.nav.lat.cos());
                nav.set_in_motion_position(lat, lon, rec.nav.h)?;
                true_heading_at_start = rec.heading;
            }
            continue;
        }
        let mut nis = f64::NAN;
        let mut beam_nis = f64::NAN;
        let beams_used = match ping {
            Ping::Beams(b) | Ping::WaterBeams(b) if sc.beams.as_ref().is_some_and(|m| m.classify(b.iter().filter(|x| x.is_some()).count()) == crate::aiding::beams::PingUse::PerBeam) => {
                b.iter().filter(|x| x.is_some()).count() as u8
            }
            _ => 0,
        };
        let mut status = Status::Dropout;
        for r in opt.take_records(&mut nav) {
            if matches!(r.aid, Aid::Fix | Aid::Range | Aid::Heading) {
                aids.record(&r);
                continue;
            }
            if r.aid != Aid::Dvl && r.aid != Aid::Tick && r.aid != Aid::DvlBeams {
                continue;
            }
            nis = if r.aid == Aid::DvlBeams { f64::NAN } else { r.nis };
            if r.aid == Aid::DvlBeams {
                beam_nis = r.nis;
            }
            status = match r.status {
                UpdateStatus::Updated | UpdateStatus::Forced => {
                    counts.updates += 1;
                    if water {
                        counts.water_updates += 1;
                    }
                    if r.aid == Aid::DvlBeams {
                        counts.beam_updates += 1;
                    }
                    Status::Updated
                }
                UpdateStatus::Rejected(_) | UpdateStatus::Failed => {
                    counts.rejected += 1;
                    if r.status != UpdateStatus::Rejected(RejectReason::Chi2) {
                        counts.failed_updates += 1;
                    }
                    if outlier {
                        counts.outliers_rejected += 1;
                    }
                    Status::Rejected
                }
                UpdateStatus::NoBottomLock => {
                    counts.no_bottom_lock += 1;
                    Status::NoBottomLock
                }
                UpdateStatus::Propagated => {
                    counts.dropouts += 1;
                    Status::Dropout
                }
                UpdateStatus::Unused => {
                    counts.unused += 1;
                    Status::Unused
                }
            };
        }

        // The epoch's fixes, ranges and headings, after its ping.
        if aids.any() {
            aids.emit(sc, earth, t, &rec.nav);
            aids.flush(&mut nav, t, true)?;
            for r in opt.take_records(&mut nav) {
                if matches!(r.aid, Aid::Fix | Aid::Range | Aid::Heading) {
                    aids.record(&r);
                }
            }
        }

        // Errors against the truth.
        let est = nav.nav_state().expect("started");
        let t = rec.t;
        let rm = earth.meridian_radius(rec.nav.lat) + rec.nav.h;
        let rn = (earth.transverse_radius(rec.nav.lat) + rec.nav.h) * rec.nav.lat.cos();
        let d_lat = est.lat - rec.nav.lat;
        let d_lon = est.lon - rec.nav.lon;
        let (pp, var_heading): (Matrix2<f64>, f64) = nav.position_heading_covariance().expect("started");
        let e = Vector2::new(d_lat, d_lon);
        let nees = pp.cholesky().map(|c| (e.transpose() * c.inverse() * e)[0]).unwrap_or(f64::NAN);
        let out = EpochOut {
            t,
            err_n: d_lat * rm,
            err_e: d_lon * rn,
            var_n: pp[(0, 0)] * rm * rm,
            var_e: pp[(1, 1)] * rn * rn,
            nees: if opt.free_inertial { f64::NAN } else { nees },
            nis,
            beam_nis,
            beams_used,
            status,
        };
        if nis.is_finite() {
            update_epochs[(k - 1) / 64] |= 1 << ((k - 1) % 64);
            match &mut windows {
                Some(w) => w.push(k, out.t, nis),
                None => update_nis.push((out.t, nis)),
            }
        }
        // Only the output epochs are kept ([output] interval): memory ∝ output epochs.
        if k % sc.output_every != 0 {
            continue;
        }
        epochs.push(out);
        if let Some((c, p)) = nav.current() {
            let tc = dvl.current();
            current_out.push(CurrentOut { t, estimate: [c.x, c.y], truth: [tc.x, tc.y], covariance: [p[(0, 0)], p[(0, 1)], p[(1, 1)]], water: water && status == Status::Updated });
        }
        if opt.smooth.is_some() {
            truths.push(rec.nav);
        }
        if opt.keep_rows {
            let row = NavRow {
                out,
                est,
                truth: rec.nav,
                est_euler: euler_from_dcm(&est.c_bn),
                true_euler: (rec.heading, rec.pitch, rec.roll),
                var_heading,
            };
            track.push([est.lat, est.lon, rec.nav.lat, rec.nav.lon, rec.nav.h]);
            match stream_rows {
                Some(sink) => (sink.0)(&row)?,
                None => rows.push(row),
            }
        }
    }
    counts.depth_updates = nav.counts().depth_updated;
    for r in opt.take_records(&mut nav) {
        if matches!(r.aid, Aid::Fix | Aid::Range | Aid::Heading) {
            aids.record(&r);
        }
    }
    aids.finish();
    let (smoothed, smoothing) = match opt.smooth {
        Some(_) => {
            let (sm, stats) = nav.smooth()?;
            aids.smoothed(earth, &sm);
            (smoothed_errors(earth, &sm, &epochs, &truths), Some(stats))
        }
        None => (Vec::new(), None),
    };
    let calibration = nav.calibration();
    let calibration_truth = calibration.as_ref().map_or_else(Vec::new, |c| {
        let deg = 180.0 / std::f64::consts::PI;
        let (g, a) = (imu.gyro_drift(), imu.accel_bias());
        // With a two-state bias (crate::nav::layout) `*_bias_*` is the Markov part alone and
        // `*_bias_constant_*` the random constant.
        let ((gc, gm), (ac, am)) = (imu.gyro_drift_parts(), imu.accel_bias_parts());
        let (gs, as_) = imu.scale_factors();
        let two = |p: &str| c.iter().any(|e| e.name.starts_with(p));
        let (g, a) = (if two("gyro_bias_constant_") { gm } else { g }, if two("accel_bias_constant_") { am } else { a });
        c.iter()
            .map(|e| {
                let axis = |n: &str| match n.as_bytes().last() {
                    Some(b'x') => 0,
                    Some(b'y') => 1,
                    _ => 2,
                };
                match e.name {
                    n if n.starts_with("gyro_bias_constant_") => gc[axis(n)] * deg * 3600.0,
                    // The engine's ŝ divides the measured increment by 1 + ŝ (crate::nav::layout):
                    // the same s the simulated IMU multiplies it by; in ppm.
                    n if n.starts_with("gyro_scale_") => gs[axis(n)] * 1e6,
                    n if n.starts_with("accel_scale_") => as_[axis(n)] * 1e6,
                    n if n.starts_with("accel_bias_constant_") => ac[axis(n)] / 9.80665e-6,
                    n if n.starts_with("gyro_bias_") => g[axis(n)] * deg * 3600.0,
                    n if n.starts_with("accel_bias_") => a[axis(n)] / 9.80665e-6,
                    n if n.starts_with("dvl_misalignment_") => dvl_model.misalignment[axis(n)] * deg,
                    "dvl_offset" => dvl.offset,
                    "dvl_drift_angle" => dvl.drift * deg,
                    "dvl_scale" => dvl.scale * 100.0,
                    "time_offset" => sc.dvl_clock_offset,
                    _ => f64::NAN,
                }
            })
            .collect()
    });
    let in_motion = nav.in_motion_alignment().map(|sol| {
        let e = sol.heading - true_heading_at_start;
        let heading_error = e - (2.0 * std::f64::consts::PI) * (e / (2.0 * std::f64::consts::PI)).round();
        InMotionOut { solution: *sol, true_heading: true_heading_at_start, heading_error }
    });
    Ok(RunResult {
        in_motion,
        calibration_truth,
        current: current_out,
        truth_distance: cursor.record().distance,
        update_nis,
        nis_windows: windows.map_or_else(Vec::new, WindowSums::finish),
        update_epochs,
        smoothed,
        smoothing,
        epochs,
        rows,
        track,
        counts,
        corrections: nav.corrections().expect("started"),
        calibration,
        true_gyro_drift: imu.gyro_drift(),
        true_dvl: (dvl.offset, dvl.drift, dvl.scale),
        fixes: aids.fixes,
        ranges: aids.ranges,
        headings: aids.headings,
    })
}

/// The truth record `rec` as a DVL whose clock is `sc.dvl_clock_offset` late sees it: the
/// velocity, attitude and body rate of t − δt from the profile (position, depth and the time
/// stay `rec`'s: the ping keeps its stamp, and the Earth terms of the lever arm change by
/// nothing measurable over δt).
fn delayed_record(sc: &Scenario, earth: &dyn EarthModel, rec: &TruthRecord) -> TruthRecord {
    let k = sc.profile.kinematics((rec.t - sc.dvl_clock_offset).max(0.0));
    let nav = NavState { vel: k.vel, c_bn: k.c_bn, ..rec.nav };
    let w_in = crate::ins::earth_rate_n(earth, nav.lat) + crate::ins::transport_rate_n(earth, nav.lat, nav.h, &nav.vel);
    TruthRecord { nav, w_ib_b: k.w_nb_b + nav.c_bn.transpose() * w_in, heading: k.heading, pitch: k.pitch, roll: k.roll, ..*rec }
}

/// The smoothed estimate's errors at the forward epochs: each epoch's smoothed state is the
/// smoother's epoch of the same time (NaN errors if the filter had no epoch there).
fn smoothed_errors(earth: &dyn EarthModel, sm: &[crate::nav::SmoothedEpoch], fwd: &[EpochOut], truths: &[NavState]) -> Vec<EpochOut> {
    let mut j = 0;
    fwd.iter()
        .zip(truths)
        .map(|(f, tr)| {
            while j < sm.len() && sm[j].t < f.t - 1e-6 {
                j += 1;
            }
            let mut out = EpochOut { err_n: f64::NAN, err_e: f64::NAN, var_n: f64::NAN, var_e: f64::NAN, nees: f64::NAN, nis: f64::NAN, ..*f };
            if let Some(s) = sm.get(j).filter(|s| (s.t - f.t).abs() <= 1e-6) {
                let rm = earth.meridian_radius(tr.lat) + tr.h;
                let rn = (earth.transverse_radius(tr.lat) + tr.h) * tr.lat.cos();
                let e = Vector2::new(s.nav.lat - tr.lat, s.nav.lon - tr.lon);
                out.err_n = e.x * rm;
                out.err_e = e.y * rn;
                out.var_n = s.p_pos[(0, 0)] * rm * rm;
                out.var_e = s.p_pos[(1, 1)] * rn * rn;
                out.nees = s.p_pos.cholesky().map(|c| (e.transpose() * c.inverse() * e)[0]).unwrap_or(f64::NAN);
            }
            out
        })
        .collect()
}

/// Mergeable per-epoch statistics over runs: sums and sums of squares.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct EpochStats {
    /// Epochs summed.
    pub n: u64,
    /// Σ north error, m.
    pub sum_en: f64,
    /// Σ north error², m².
    pub sum_en2: f64,
    /// Σ east error, m.
    pub sum_ee: f64,
    /// Σ east error², m².
    pub sum_ee2: f64,
    /// Σ filter north variance, m².
    pub sum_var_n: f64,
    /// Σ filter east variance, m².
    pub sum_var_e: f64,
    /// Σ finite NEES.
    pub sum_nees: f64,
    /// Epochs with a finite NEES.
    pub n_nees: u64,
    /// Σ finite NIS.
    pub sum_nis: f64,
    /// Epochs with a finite NIS.
    pub n_nis: u64,
    /// Epochs whose ping updated the filter.
    pub updates: u64,
    /// Epochs without bottom lock.
    pub no_lock: u64,
}

impl EpochStats {
    /// Add one run's epoch.
    pub fn add(&mut self, e: &EpochOut) {
        self.n += 1;
        self.sum_en += e.err_n;
        self.sum_en2 += e.err_n * e.err_n;
        self.sum_ee += e.err_e;
        self.sum_ee2 += e.err_e * e.err_e;
        self.sum_var_n += e.var_n;
        self.sum_var_e += e.var_e;
        if e.nees.is_finite() {
            self.sum_nees += e.nees;
            self.n_nees += 1;
        }
        if e.nis.is_finite() {
            self.sum_nis += e.nis;
            self.n_nis += 1;
        }
        if e.status == Status::Updated {
            self.updates += 1;
        }
        if e.status == Status::NoBottomLock {
            self.no_lock += 1;
        }
    }
    /// Merge the sums of another set of runs.
    pub fn merge(&mut self, o: &EpochStats) {
        self.n += o.n;
        self.sum_en += o.sum_en;
        self.sum_en2 += o.sum_en2;
        self.sum_ee += o.sum_ee;
        self.sum_ee2 += o.sum_ee2;
        self.sum_var_n += o.sum_var_n;
        self.sum_var_e += o.sum_var_e;
        self.sum_nees += o.sum_nees;
        self.n_nees += o.n_nees;
        self.sum_nis += o.sum_nis;
        self.n_nis += o.n_nis;
        self.updates += o.updates;
        self.no_lock += o.no_lock;
    }
    fn nf(&self) -> f64 {
        self.n.max(1) as f64
    }
    /// RMS over runs of the horizontal position error, m.
    pub fn rms_h(&self) -> f64 {
        ((self.sum_en2 + self.sum_ee2) / self.nf()).sqrt()
    }
    /// RMS over runs of the north position error, m.
    pub fn rms_n(&self) -> f64 {
        (self.sum_en2 / self.nf()).sqrt()
    }
    /// RMS over runs of the east position error, m.
    pub fn rms_e(&self) -> f64 {
        (self.sum_ee2 / self.nf()).sqrt()
    }
    /// Filter σ of the horizontal position error (root of the mean variance), m.
    pub fn sigma_h(&self) -> f64 {
        ((self.sum_var_n + self.sum_var_e) / self.nf()).sqrt()
    }
    /// Filter σ of the north position error, m.
    pub fn sigma_n(&self) -> f64 {
        (self.sum_var_n / self.nf()).sqrt()
    }
    /// Filter σ of the east position error, m.
    pub fn sigma_e(&self) -> f64 {
        (self.sum_var_e / self.nf()).sqrt()
    }
    /// Mean NEES over the epochs with one (NaN if none).
    pub fn nees(&self) -> f64 {
        if self.n_nees == 0 {
            f64::NAN
        } else {
            self.sum_nees / self.n_nees as f64
        }
    }
    /// Mean NIS over the epochs with one (NaN if none).
    pub fn nis(&self) -> f64 {
        if self.n_nis == 0 {
            f64::NAN
        } else {
            self.sum_nis / self.n_nis as f64
        }
    }
}

/// The Monte Carlo of a scenario.
#[derive(Debug, Clone)]
pub struct McResult {
    /// The epochs' times, s.
    pub times: Vec<f64>,
    /// Statistics over runs, per epoch.
    pub stats: Vec<EpochStats>,
    /// Run 0's nav rows and its epochs.
    pub run0: RunResult,
    /// Counts summed over runs.
    pub counts: Counts,
    /// Runs made.
    pub runs: usize,
    /// The consistency monitor's outcome over runs, as counts (independent of the run count:
    /// [`NisTally`]).
    pub monitor: NisTally,
    /// The fix and range metrics (None for a scenario without `[usbl]`, `[gps]`, `[beacons]`).
    pub aids: Option<AidMetrics>,
    /// Statistics of the smoothed estimate over runs, per epoch (with smoothing).
    pub smoothed: Option<Vec<EpochStats>>,
    /// Each estimated calibration's statistics over runs, at the end of the runs (a named
    /// `filter.states` layout; else empty), in the order of [`RunResult::calibration`].
    pub calibration: Vec<CalibrationStats>,
    /// With an in-motion start ([`Scenario::in_motion`]): the alignments' heading errors over
    /// the runs.
    pub alignment: Option<AlignmentStats>,
}

/// One estimated calibration over the runs of a Monte Carlo, at the end of each run: sums,
/// so that chunks and shards merge (in chunk order, reproducibly).
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize)]
pub struct CalibrationStats {
    /// The state's name (crate::nav::layout::CalibrationEstimate).
    pub name: &'static str,
    /// The unit of every value.
    pub unit: &'static str,
    /// Runs.
    pub n: u64,
    /// Σ estimate, Σ estimate².
    pub sum_est: f64,
    /// Σ estimate².
    pub sum_est2: f64,
    /// Runs with a known truth, and over them: Σ truth, Σ (estimate − truth)², Σ σ²,
    /// Σ (estimate − truth)²/σ².
    pub n_truth: u64,
    /// Σ truth.
    pub sum_truth: f64,
    /// Σ (estimate − truth)².
    pub sum_err2: f64,
    /// Σ σ² (over every run).
    pub sum_var: f64,
    /// Σ (estimate − truth)²/σ².
    pub sum_z2: f64,
    /// Runs with |estimate − truth| ≤ σ, and ≤ 2σ.
    pub within: [u64; 2],
}

impl CalibrationStats {
    fn add(&mut self, e: &crate::nav::layout::CalibrationEstimate, truth: f64) {
        self.name = e.name;
        self.unit = e.unit;
        self.n += 1;
        self.sum_est += e.value;
        self.sum_est2 += e.value * e.value;
        self.sum_var += e.sigma * e.sigma;
        if truth.is_finite() {
            let d = e.value - truth;
            self.n_truth += 1;
            self.sum_truth += truth;
            self.sum_err2 += d * d;
            self.sum_z2 += d * d / (e.sigma * e.sigma);
            for (k, m) in [1.0, 2.0].into_iter().enumerate() {
                self.within[k] += u64::from(d.abs() <= m * e.sigma);
            }
        }
    }

    fn merge(&mut self, o: &CalibrationStats) {
        if self.n == 0 {
            (self.name, self.unit) = (o.name, o.unit);
        }
        self.n += o.n;
        self.sum_est += o.sum_est;
        self.sum_est2 += o.sum_est2;
        self.n_truth += o.n_truth;
        self.sum_truth += o.sum_truth;
        self.sum_err2 += o.sum_err2;
        self.sum_var += o.sum_var;
        self.sum_z2 += o.sum_z2;
        for k in 0..2 {
            self.within[k] += o.within[k];
        }
    }
}

/// The windowed NIS test the consistency monitor makes of one run, given to the Monte Carlo by
/// the layer that owns the monitor (`crate::analysis::consistency`): the window length W in
/// DVL updates, and `first_alarm(n, sums)`: the index of the first alarming window of a run of
/// `n` updates whose consecutive window sums are `sums`, if any.
pub struct WindowTest<'a> {
    /// Window length W, updates.
    pub window: usize,
    /// The first alarming window of a run (see the type's docs).
    pub first_alarm: &'a (dyn Fn(usize, &[f64]) -> Option<usize> + Sync),
}

/// The consistency monitor over the runs of a Monte Carlo, as counts: memory 8 B per DVL epoch
/// (and 24 B per epoch at which some run first alarmed), independent of the run count; every
/// field is an integer count, so chunks and shards merge exactly in any order.
///
/// Each run keeps only its window sums while it runs ([`RunOptions::nis_window`]); at its end
/// the test ([`WindowTest`]) gives its first alarming window, whose last update's DVL epoch is
/// counted in `first_alarms`. The median and the earliest first-alarm time over runs follow
/// exactly from these counts (epoch times increase strictly with the epoch), as does the
/// number of updates after a time.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct NisTally {
    /// Runs tallied.
    pub runs: u64,
    /// Updates with a finite NIS at DVL epoch k (index k − 1), over runs.
    pub updates: Vec<u64>,
    /// By DVL epoch (1-based) of the end of a run's first alarming window: (its time, runs).
    pub first_alarms: BTreeMap<usize, (f64, u64)>,
}

impl NisTally {
    fn new(epochs: usize) -> NisTally {
        NisTally { runs: 0, updates: vec![0; epochs], first_alarms: BTreeMap::new() }
    }

    fn add_run(&mut self, res: &RunResult, test: Option<&WindowTest>) {
        self.runs += 1;
        for (k, u) in self.updates.iter_mut().enumerate() {
            *u += (res.update_epochs[k / 64] >> (k % 64)) & 1;
        }
        if let Some(test) = test {
            let n: usize = res.nis_windows.iter().map(|w| w.len).sum();
            let sums: Vec<f64> = res.nis_windows.iter().map(|w| w.sum).collect();
            if let Some(i) = (test.first_alarm)(n, &sums) {
                let w = res.nis_windows[i];
                self.first_alarms.entry(w.epoch).or_insert((w.t, 0)).1 += 1;
            }
        }
    }

    /// Add another tally's counts.
    pub fn merge(&mut self, o: &NisTally) {
        self.runs += o.runs;
        for (a, b) in self.updates.iter_mut().zip(&o.updates) {
            *a += b;
        }
        for (k, (t, n)) in &o.first_alarms {
            self.first_alarms.entry(*k).or_insert((*t, 0)).1 += n;
        }
    }

    /// Runs in which the monitor alarmed.
    pub fn alarmed_runs(&self) -> u64 {
        self.first_alarms.values().map(|v| v.1).sum()
    }

    /// The i-th smallest (0-based) first-alarm time over the alarmed runs.
    fn nth_alarm(&self, i: u64) -> f64 {
        let mut seen = 0;
        for (t, n) in self.first_alarms.values() {
            seen += n;
            if i < seen {
                return *t;
            }
        }
        f64::NAN
    }

    /// Median over alarmed runs of the first alarm time (the mean of the middle two for an even
    /// count), s; None when no run alarmed.
    pub fn median_first_alarm_s(&self) -> Option<f64> {
        let n = self.alarmed_runs();
        (n > 0).then(|| if n % 2 == 1 { self.nth_alarm(n / 2) } else { 0.5 * (self.nth_alarm(n / 2 - 1) + self.nth_alarm(n / 2)) })
    }

    /// Earliest first alarm over runs, s.
    pub fn earliest_alarm_s(&self) -> Option<f64> {
        self.first_alarms.values().next().map(|v| v.0)
    }

    /// Updates, over all runs, later than the earliest first alarm (0 when none alarmed).
    pub fn updates_after_earliest_alarm(&self) -> u64 {
        self.first_alarms.keys().next().map_or(0, |&k| self.updates[k.min(self.updates.len())..].iter().sum())
    }

    fn encode(&self, w: &mut WordWriter) {
        w.u64(self.runs);
        w.usize(self.updates.len());
        for &u in &self.updates {
            w.u64(u);
        }
        w.usize(self.first_alarms.len());
        for (k, (t, n)) in &self.first_alarms {
            w.usize(*k);
            w.f64(*t);
            w.u64(*n);
        }
    }

    fn decode(r: &mut WordReader, epochs: usize) -> std::result::Result<NisTally, WordError> {
        let runs = r.u64("monitor runs")?;
        let n = r.len("monitor epochs", epochs)?;
        let updates = (0..n).map(|_| r.u64("updates")).collect::<std::result::Result<_, _>>()?;
        let m = r.len("alarm epochs", epochs)?;
        let mut first_alarms = BTreeMap::new();
        for _ in 0..m {
            let k = r.len("alarm epoch", epochs)?;
            first_alarms.insert(k, (r.f64("alarm time")?, r.u64("alarmed runs")?));
        }
        Ok(NisTally { runs, updates, first_alarms })
    }
}

/// What became of one source's measurements, over all runs.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize)]
pub struct SourceTally {
    /// Measurements emitted.
    pub emitted: u64,
    /// By outcome (crate::nav::UpdateStatus names, and `not-applied`).
    pub by_status: BTreeMap<&'static str, u64>,
    /// Outliers the simulation injected.
    pub outliers_injected: u64,
    /// Injected outliers not used by the filter (rejected by the gate).
    pub outliers_rejected: u64,
    /// Good (not outlier) measurements not used by the filter.
    pub good_rejected: u64,
    /// RMS of the forward filter's error just before each measurement (horizontal for fixes,
    /// along the line of sight for ranges), m.
    pub rms_error_before_m: f64,
    /// Largest such error, m.
    pub max_error_before_m: f64,
    /// Mean NIS of the measurements used (2 for fixes, 1 for ranges when consistent).
    pub mean_nis_used: f64,
    /// With smoothing: RMS of the smoothed track's error at each applied measurement (same
    /// axes as `rms_error_before_m`), m; None without smoothing.
    pub rms_error_smoothed_m: Option<f64>,
}

impl SourceTally {
    fn add(&mut self, status: &'static str, outlier: bool, err: f64, nis: f64, sum_e2: &mut f64, nis_sum: &mut (f64, u64)) {
        self.emitted += 1;
        *self.by_status.entry(status).or_default() += 1;
        let used = status == "updated" || status == "forced";
        if outlier {
            self.outliers_injected += 1;
            if !used {
                self.outliers_rejected += 1;
            }
        } else if !used {
            self.good_rejected += 1;
        }
        if err.is_finite() {
            *sum_e2 += err * err;
            self.max_error_before_m = self.max_error_before_m.max(err);
        }
        if used && nis.is_finite() {
            nis_sum.0 += nis;
            nis_sum.1 += 1;
        }
    }
}

/// Mission metrics of the fixes and ranges (issue 11, item 6), over all runs.
#[derive(Debug, Clone, Default, serde::Serialize)]
pub struct AidMetrics {
    /// USBL fixes.
    pub usbl: Option<SourceTally>,
    /// GPS fixes.
    pub gps: Option<SourceTally>,
    /// Beacon ranges.
    pub ranges: Option<SourceTally>,
    /// Headings (`[heading_sensor]`; absent from the summary without one).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub heading: Option<HeadingTally>,
    /// Median horizontal position error (CEP50) over every DVL epoch of every run, against the
    /// truth, m.
    pub cep50_m: f64,
    /// 95th percentile of the horizontal position error (CEP95), m.
    pub cep95_m: f64,
    /// Run 0's fixes, one by one.
    pub run0_fixes: Vec<FixOut>,
    /// Run 0's ranges, one by one.
    pub run0_ranges: Vec<RangeOut>,
    /// Run 0's headings, one by one (absent from the summary without a heading sensor).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub run0_headings: Vec<HeadingOut>,
}

/// What became of the headings over all runs: [`SourceTally`] in degrees (no outliers are
/// injected into headings).
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize)]
pub struct HeadingTally {
    /// Headings emitted.
    pub emitted: u64,
    /// By outcome (crate::nav::UpdateStatus names, and `not-applied`).
    pub by_status: BTreeMap<&'static str, u64>,
    /// Headings not used by the filter.
    pub not_used: u64,
    /// RMS of the forward filter's heading error just before each heading, deg.
    pub rms_error_before_deg: f64,
    /// Largest such |error|, deg.
    pub max_error_before_deg: f64,
    /// Mean NIS of the headings used (1 when consistent).
    pub mean_nis_used: f64,
    /// With smoothing: RMS of the smoothed heading error at each applied heading, deg.
    pub rms_error_smoothed_deg: Option<f64>,
}

impl HeadingTally {
    fn of(t: SourceTally) -> HeadingTally {
        let deg = 180.0 / std::f64::consts::PI;
        HeadingTally {
            emitted: t.emitted,
            by_status: t.by_status,
            not_used: t.good_rejected,
            rms_error_before_deg: t.rms_error_before_m * deg,
            max_error_before_deg: t.max_error_before_m * deg,
            mean_nis_used: t.mean_nis_used,
            rms_error_smoothed_deg: t.rms_error_smoothed_m.map(|v| v * deg),
        }
    }
}

/// The names a fix's or range's outcome can have (crate::nav::UpdateStatus names and
/// `not-applied`): a shard record gives a status by its index here.
const STATUS_NAMES: [&str; 10] =
    ["updated", "forced", "rejected", "rejected-non-finite", "rejected-singular", "failed", "no-bottom-lock", "unused", "propagated", "not-applied"];

/// What the mission metrics need of one fix or range of a run ([`AidMetrics::of`]): a shard
/// keeps these (4 words each) and each epoch's horizontal error (1 word) per run.
#[derive(Debug, Clone, Copy, PartialEq)]
struct AidSample {
    /// 0 USBL, 1 GPS, 2 beacon range, 3 heading.
    slot: usize,
    status: &'static str,
    outlier: bool,
    /// The error before it (horizontal for fixes, |range error| for ranges, m; |heading
    /// error| for headings, rad).
    err: f64,
    nis: f64,
    /// The smoothed error (same axes; for ranges signed), m; NaN without.
    smoothed: f64,
}

/// One run's samples and its horizontal error at every output epoch.
type RunAids = (Vec<AidSample>, Vec<f64>);

fn samples(fixes: &[FixOut], ranges: &[RangeOut], headings: &[HeadingOut]) -> Vec<AidSample> {
    let f = fixes.iter().map(|f| AidSample {
        slot: if f.source == FixSource::Usbl { 0 } else { 1 },
        status: f.status,
        outlier: f.outlier,
        err: f.error_before_ne_m[0].hypot(f.error_before_ne_m[1]),
        nis: f.nis,
        smoothed: f.error_smoothed_ne_m[0].hypot(f.error_smoothed_ne_m[1]),
    });
    let r = ranges.iter().map(|r| AidSample { slot: 2, status: r.status, outlier: false, err: r.error_before_m.abs(), nis: r.nis, smoothed: r.error_smoothed_m });
    let h = headings.iter().map(|h| AidSample {
        slot: 3,
        status: h.status,
        outlier: false,
        err: h.error_before_deg.abs().to_radians(),
        nis: h.nis,
        smoothed: h.error_smoothed_deg.to_radians(),
    });
    f.chain(r).chain(h).collect()
}

fn run_aids(res: &RunResult) -> RunAids {
    (samples(&res.fixes, &res.ranges, &res.headings), res.epochs.iter().map(|e| e.err_n.hypot(e.err_e)).collect())
}

fn encode_aids(w: &mut WordWriter, runs: &[RunAids]) {
    w.usize(runs.len());
    for (samples, herr) in runs {
        w.usize(samples.len());
        for a in samples {
            let code = STATUS_NAMES.iter().position(|n| *n == a.status).expect("a status of STATUS_NAMES");
            w.u64(a.slot as u64 | (code as u64) << 8 | (a.outlier as u64) << 16);
            w.f64s(&[a.err, a.nis, a.smoothed]);
        }
        w.usize(herr.len());
        w.f64s(herr);
    }
}

fn decode_aids(r: &mut WordReader, words: usize, epochs: usize) -> std::result::Result<Vec<RunAids>, WordError> {
    let n = r.len("runs with fixes", CHUNK)?;
    (0..n)
        .map(|_| {
            let m = r.len("fixes and ranges of a run", words)?;
            let samples = (0..m)
                .map(|_| {
                    let code = r.u64("a fix's source and status")?;
                    let (slot, status, outlier) = ((code & 0xff) as usize, ((code >> 8) & 0xff) as usize, code >> 16);
                    if slot > 3 || status >= STATUS_NAMES.len() || outlier > 1 {
                        return Err(WordError { word: 0, what: format!("fix code {code:#x}: no such source, status or outlier flag") });
                    }
                    let v = r.f64s(3, "a fix's errors")?;
                    Ok(AidSample { slot, status: STATUS_NAMES[status], outlier: outlier == 1, err: v[0], nis: v[1], smoothed: v[2] })
                })
                .collect::<std::result::Result<Vec<_>, _>>()?;
            let e = r.len("epochs of a run's errors", epochs)?;
            Ok((samples, r.f64s(e, "horizontal errors")?))
        })
        .collect()
}

impl AidMetrics {
    /// The metrics of runs given in run order: each run's fixes, ranges, headings and epochs.
    pub fn of(sc: &Scenario, runs: &[RunResult]) -> AidMetrics {
        let samples: Vec<RunAids> = runs.iter().map(run_aids).collect();
        AidMetrics::of_samples(sc, &samples, runs.first())
    }

    /// The metrics of runs' samples in run order; run 0's fixes, ranges and headings.
    fn of_samples(sc: &Scenario, runs: &[RunAids], run0: Option<&RunResult>) -> AidMetrics {
        let mut m = AidMetrics::default();
        let mut acc: [(SourceTally, f64, (f64, u64)); 4] = Default::default();
        let mut smoothed = [(0.0f64, 0u64); 4];
        let mut herr = Vec::new();
        for (samples, h) in runs {
            for a in samples {
                let (t, e2, n) = &mut acc[a.slot];
                t.add(a.status, a.outlier, a.err, a.nis, e2, n);
                if a.smoothed.is_finite() {
                    smoothed[a.slot].0 += a.smoothed * a.smoothed;
                    smoothed[a.slot].1 += 1;
                }
            }
            herr.extend_from_slice(h);
        }
        let finish = |(mut t, e2, n): (SourceTally, f64, (f64, u64))| {
            t.rms_error_before_m = (e2 / t.emitted.max(1) as f64).sqrt();
            t.mean_nis_used = if n.1 == 0 { f64::NAN } else { n.0 / n.1 as f64 };
            t
        };
        for (a, (s2, n)) in acc.iter_mut().zip(smoothed) {
            a.0.rms_error_smoothed_m = (n > 0).then(|| (s2 / n as f64).sqrt());
        }
        let [u, g, r, h] = acc;
        m.usbl = sc.usbl.is_some().then(|| finish(u));
        m.gps = sc.gps.is_some().then(|| finish(g));
        m.ranges = sc.beacons.is_some().then(|| finish(r));
        m.heading = sc.heading_sensor.is_some().then(|| HeadingTally::of(finish(h)));
        (m.cep50_m, m.cep95_m) = crate::aiding::fix::cep(&mut herr);
        if let Some(r0) = run0 {
            (m.run0_fixes, m.run0_ranges, m.run0_headings) = (r0.fixes.clone(), r0.ranges.clone(), r0.headings.clone());
        }
        m
    }
}

/// N runs in parallel, reproducible for any thread count.
pub fn monte_carlo(
    sc: &Scenario,
    truth: &dyn TruthSource,
    kind: FilterKind,
    runs: usize,
    seed: u64,
    progress: &(dyn Fn(u64) + Sync),
) -> Result<McResult> {
    monte_carlo_with(sc, truth, kind, runs, seed, None, progress)
}

/// [`monte_carlo`], with the RTS smoother after every run when `smooth` is given.
pub fn monte_carlo_with(
    sc: &Scenario,
    truth: &dyn TruthSource,
    kind: FilterKind,
    runs: usize,
    seed: u64,
    smooth: Option<crate::nav::SmoothingConfig>,
    progress: &(dyn Fn(u64) + Sync),
) -> Result<McResult> {
    Ok(monte_carlo_planned(sc, truth, kind, runs, seed, smooth, None, &mut ChunkPlan::All, progress)?.expect("a whole Monte Carlo"))
}

/// Chunks of a Monte Carlo of `runs` runs (each of at most 4 runs).
pub fn chunks(runs: usize) -> usize {
    runs.div_ceil(CHUNK)
}

/// What one chunk of runs adds to the Monte Carlo.
struct Part {
    stats: Vec<EpochStats>,
    counts: Counts,
    first: Option<RunResult>,
    monitor: NisTally,
    aids: Vec<RunAids>,
    sm_stats: Vec<EpochStats>,
    calibration: Vec<CalibrationStats>,
    /// With an in-motion start: the alignments' sums (encoded only then, so that the other
    /// scenarios' shards are unchanged).
    alignment: Option<AlignmentStats>,
}

impl Part {
    /// The sums as exact words (sharding): the per-epoch statistics, the counts, the
    /// monitor's tally, and (scenarios with fixes or ranges) each run's fix and range samples
    /// and horizontal errors, which are not sums (their CEP is a quantile over all of them).
    /// Run 0's trajectory is not written: the merge runs it again.
    fn encode(&self) -> Vec<u64> {
        let mut w = WordWriter::new();
        for stats in [&self.stats, &self.sm_stats] {
            w.usize(stats.len());
            for e in stats.iter() {
                w.u64(e.n);
                w.f64s(&[e.sum_en, e.sum_en2, e.sum_ee, e.sum_ee2, e.sum_var_n, e.sum_var_e, e.sum_nees]);
                w.u64(e.n_nees);
                w.f64(e.sum_nis);
                for v in [e.n_nis, e.updates, e.no_lock] {
                    w.u64(v);
                }
            }
        }
        let c = &self.counts;
        for v in [c.pings, c.updates, c.rejected, c.no_bottom_lock, c.dropouts, c.outliers_injected, c.outliers_rejected, c.depth_updates, c.failed_updates, c.unused, c.beam_pings, c.beam_updates, c.water_updates, c.beam_dropped] {
            w.u64(v);
        }
        self.monitor.encode(&mut w);
        encode_aids(&mut w, &self.aids);
        // The calibration sums last (names and units come from run 0 at the merge).
        w.usize(self.calibration.len());
        for c in &self.calibration {
            w.u64(c.n);
            w.f64s(&[c.sum_est, c.sum_est2]);
            w.u64(c.n_truth);
            w.f64s(&[c.sum_truth, c.sum_err2, c.sum_var, c.sum_z2]);
            w.u64(c.within[0]);
            w.u64(c.within[1]);
        }
        if let Some(a) = &self.alignment {
            w.u64(a.n);
            w.f64s(&[a.sum_err2, a.sum_z2, a.sum_sigma2]);
            w.u64(a.within_2sigma);
            w.u64(self.counts.alignment);
        }
        w.words
    }

    fn decode(words: &[u64], epochs: usize, in_motion: bool) -> std::result::Result<Part, WordError> {
        let mut r = WordReader::new(words);
        let mut both = [Vec::new(), Vec::new()];
        for stats in &mut both {
            let n = r.len("epochs", epochs)?;
            for _ in 0..n {
                let count = r.u64("n")?;
                let v = r.f64s(7, "sums")?;
                let n_nees = r.u64("n_nees")?;
                let sum_nis = r.f64("sum_nis")?;
                let (n_nis, updates, no_lock) = (r.u64("n_nis")?, r.u64("updates")?, r.u64("no_lock")?);
                stats.push(EpochStats {
                    n: count,
                    sum_en: v[0],
                    sum_en2: v[1],
                    sum_ee: v[2],
                    sum_ee2: v[3],
                    sum_var_n: v[4],
                    sum_var_e: v[5],
                    sum_nees: v[6],
                    n_nees,
                    sum_nis,
                    n_nis,
                    updates,
                    no_lock,
                });
            }
        }
        let c: [u64; 14] = r.counts("counts")?;
        let mut counts = Counts {
            pings: c[0],
            updates: c[1],
            rejected: c[2],
            no_bottom_lock: c[3],
            dropouts: c[4],
            outliers_injected: c[5],
            outliers_rejected: c[6],
            depth_updates: c[7],
            failed_updates: c[8],
            unused: c[9],
            beam_pings: c[10],
            beam_updates: c[11],
            water_updates: c[12],
            beam_dropped: c[13],
            alignment: 0,
        };
        let monitor = NisTally::decode(&mut r, epochs)?;
        let aids = decode_aids(&mut r, words.len(), epochs)?;
        let mut calibration = Vec::new();
        for _ in 0..r.len("calibration", crate::nav::layout::MAX_STATES)? {
            let n = r.u64("calibration n")?;
            let e = r.f64s(2, "calibration sums")?;
            let n_truth = r.u64("calibration n_truth")?;
            let t = r.f64s(4, "calibration sums")?;
            let within = [r.u64("calibration within")?, r.u64("calibration within")?];
            calibration.push(CalibrationStats { name: "", unit: "", n, sum_est: e[0], sum_est2: e[1], n_truth, sum_truth: t[0], sum_err2: t[1], sum_var: t[2], sum_z2: t[3], within });
        }
        let alignment = if in_motion {
            let n = r.u64("alignment n")?;
            let v = r.f64s(3, "alignment sums")?;
            let within_2sigma = r.u64("alignment within")?;
            counts.alignment = r.u64("alignment pings")?;
            Some(AlignmentStats { n, sum_err2: v[0], sum_z2: v[1], sum_sigma2: v[2], within_2sigma })
        } else {
            None
        };
        r.finish()?;
        let [stats, sm_stats] = both;
        Ok(Part { stats, counts, first: None, monitor, aids, sm_stats, calibration, alignment })
    }
}

/// [`monte_carlo_with`] with the chunks computed, sharded or merged as `plan` says
/// (`crate::analysis::linear_mc`'s module docs); the chunks are folded a window at a time, in
/// chunk order. A shard returns None (its chunks went to the sink); a merge runs run 0 again
/// for its trajectory and its fixes. With `test`, each run sums its DVL-update NIS into the
/// test's windows and the Monte Carlo keeps only the counts of [`NisTally`] (without, the
/// tally counts runs and updates, and no run alarms).
#[allow(clippy::too_many_arguments)]
pub fn monte_carlo_planned(
    sc: &Scenario,
    truth: &dyn TruthSource,
    kind: FilterKind,
    runs: usize,
    seed: u64,
    smooth: Option<crate::nav::SmoothingConfig>,
    test: Option<&WindowTest>,
    plan: &mut ChunkPlan,
    progress: &(dyn Fn(u64) + Sync),
) -> Result<Option<McResult>> {
    monte_carlo_streamed(sc, truth, kind, runs, seed, smooth, test, plan, Run0Sinks::default(), progress)
}

/// [`monte_carlo_planned`], with run 0's nav rows and update records given to `run0`'s sinks
/// as they are produced ([`Run0Sinks`]). On a merge run 0 is run again (deterministic), so its
/// records reach the sinks there too.
#[allow(clippy::too_many_arguments)]
pub fn monte_carlo_streamed(
    sc: &Scenario,
    truth: &dyn TruthSource,
    kind: FilterKind,
    runs: usize,
    seed: u64,
    smooth: Option<crate::nav::SmoothingConfig>,
    test: Option<&WindowTest>,
    plan: &mut ChunkPlan,
    run0: Run0Sinks,
    progress: &(dyn Fn(u64) + Sync),
) -> Result<Option<McResult>> {
    let Run0Sinks { rows, records } = run0;
    let n_chunks = chunks(runs);
    let with_aids = sc.usbl.is_some() || sc.gps.is_some() || sc.beacons.is_some() || sc.heading_sensor.is_some();
    let nis_window = test.map(|t| t.window);
    // Fewer chunks than threads leaves a core idle: generate the truth on it (same bits).
    let threads = thread_budget();
    let prefetch_truth = n_chunks < threads;
    let compute = |c: usize| -> Result<Part> {
        let mut stats = vec![EpochStats::default(); sc.output_epochs()];
        let mut counts = Counts::default();
        let mut first = None;
        let mut monitor = NisTally::new(sc.epochs);
        let mut aids = Vec::new();
        let mut sm_stats = vec![EpochStats::default(); if smooth.is_some() { sc.output_epochs() } else { 0 }];
        let mut calibration: Vec<CalibrationStats> = Vec::new();
        let mut alignment = sc.in_motion.map(|_| AlignmentStats::default());
        for r in c * CHUNK..((c + 1) * CHUNK).min(runs) {
            let (row_sink, record_sink) = if r == 0 { (rows.clone(), records.clone()) } else { (None, None) };
            let opt = RunOptions { keep_rows: r == 0, row_sink, record_sink, smooth, nis_window, prefetch_truth, ..Default::default() };
            let res = run_once(sc, truth, kind, seed, r as u64, &opt)?;
            for (s, e) in stats.iter_mut().zip(&res.epochs) {
                s.add(e);
            }
            for (s, e) in sm_stats.iter_mut().zip(&res.smoothed) {
                s.add(e);
            }
            counts.add(&res.counts);
            if let (Some(a), Some(o)) = (&mut alignment, &res.in_motion) {
                a.add(o);
            }
            monitor.add_run(&res, test);
            if let Some(cal) = &res.calibration {
                calibration.resize(cal.len(), CalibrationStats::default());
                for ((s, e), t) in calibration.iter_mut().zip(cal).zip(&res.calibration_truth) {
                    s.add(e, *t);
                }
            }
            if with_aids {
                aids.push(run_aids(&res));
            }
            if r == 0 {
                first = Some(res);
            }
            progress(1);
        }
        Ok(Part { stats, counts, first, monitor, aids, sm_stats, calibration, alignment })
    };
    // The first chunk's per-epoch sums become the study's (0 + x = x, so taking them equals
    // adding them to zeros) and the later chunks' are added to them: one copy fewer in memory.
    let mut stats: Option<Vec<EpochStats>> = None;
    let mut counts = Counts::default();
    let mut run0 = None;
    let mut monitor = NisTally::new(sc.epochs);
    let mut all_aids = Vec::new();
    let mut smoothed: Option<Vec<EpochStats>> = None;
    let mut calibration: Vec<CalibrationStats> = Vec::new();
    let mut alignment = sc.in_motion.map(|_| AlignmentStats::default());
    let decode = |c: usize, words: &[u64]| {
        let p = Part::decode(words, sc.epochs, sc.in_motion.is_some()).map_err(|e| crate::error::Error::invalid("shard", format!("chunk {c} of the Monte Carlo: {e}")))?;
        let want = ((c + 1) * CHUNK).min(runs) - c * CHUNK;
        let want_aids = if with_aids { want } else { 0 };
        if p.monitor.runs != want as u64 || p.monitor.updates.len() != sc.epochs || p.aids.len() != want_aids || p.stats.len() != sc.output_epochs() {
            return Err(crate::error::Error::invalid(
                "shard",
                format!(
                    "chunk {c} of the Monte Carlo holds {} runs ({} with fixes), {} epochs and {} DVL epochs, the study has {want} ({want_aids}), {} and {}",
                    p.monitor.runs,
                    p.aids.len(),
                    p.stats.len(),
                    p.monitor.updates.len(),
                    sc.output_epochs(),
                    sc.epochs
                ),
            ));
        }
        progress(want as u64);
        Ok(p)
    };
    let add = |into: &mut Option<Vec<EpochStats>>, part: Vec<EpochStats>| match into {
        None => *into = Some(part),
        Some(sums) => {
            for (a, b) in sums.iter_mut().zip(&part) {
                a.merge(b);
            }
        }
    };
    plan.fold(n_chunks, decode, compute, Part::encode, |p| {
        if smooth.is_some() {
            add(&mut smoothed, p.sm_stats);
        }
        monitor.merge(&p.monitor);
        all_aids.extend(p.aids);
        calibration.resize(calibration.len().max(p.calibration.len()), CalibrationStats::default());
        for (a, b) in calibration.iter_mut().zip(&p.calibration) {
            a.merge(b);
        }
        add(&mut stats, p.stats);
        counts.add(&p.counts);
        if let (Some(a), Some(b)) = (&mut alignment, &p.alignment) {
            a.merge(b);
        }
        if p.first.is_some() {
            run0 = p.first;
        }
        Ok(())
    })?;
    let stats = stats.unwrap_or_else(|| vec![EpochStats::default(); sc.output_epochs()]);
    let smoothed = smooth.map(|_| smoothed.unwrap_or_else(|| vec![EpochStats::default(); sc.output_epochs()]));
    let run0 = match (plan, run0) {
        (ChunkPlan::Shard { .. }, _) => return Ok(None),
        (_, Some(r)) => r,
        // A merge: run 0's trajectory again (deterministic; its sums came from the shard).
        (_, None) => run_once(sc, truth, kind, seed, 0, &RunOptions { keep_rows: true, row_sink: rows.clone(), record_sink: records.clone(), smooth, nis_window, prefetch_truth: threads > 1, ..Default::default() })?,
    };
    let times = run0.epochs.iter().map(|e| e.t).collect();
    let aids = with_aids.then(|| AidMetrics::of_samples(sc, &all_aids, Some(&run0)));
    // Names and units from run 0 (a merge decoded sums only).
    let names = run0.calibration.as_deref().unwrap_or(&[]);
    if names.len() != calibration.len() {
        return Err(crate::error::Error::invalid("shard", format!("the Monte Carlo's chunks hold {} calibration states, run 0 has {}", calibration.len(), names.len())));
    }
    for (c, e) in calibration.iter_mut().zip(names) {
        (c.name, c.unit) = (e.name, e.unit);
    }
    Ok(Some(McResult { times, stats, run0, counts, runs, monitor, aids, smoothed, calibration, alignment }))
}
