//! The dead-reckoning drive loop shared by every source of earth-frame DVL velocities (PD0
//! ensembles, Water Linked reports): a [`Measurement`] per ping in, the
//! [`super::dead_reckoning`] filter stepped, a [`TrackRow`] of the common schema out.
//!
//! The sources validate their records and say what each ping carries ([`Velocity`]): a
//! velocity, no bottom lock, or a velocity they rejected; the driver owns time (a ping not
//! after the previous epoch is refused: the filter cannot step backwards) and the filter's
//! outcome (`updated`, or `failed` when the update is numerically impossible). Accounting of
//! the records is the source's: the driver's [`Outcome`] says what to count.

use super::dead_reckoning::{DeadReckoning, DrConfig, DrEpoch};
use super::estimator::Estimator;
use super::track::TrackRow;
use crate::earth::local::LocalFrame;
use nalgebra::Vector2;

/// What a ping carries for the filter.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Velocity {
    /// East, North velocity of the vehicle over ground, m/s: an update.
    Measured(Vector2<f64>),
    /// The instrument had no bottom lock: the filter coasts (status `no-bottom-lock`).
    NoBottomLock,
    /// The source rejected the ping's velocity (out of range, no attitude, …): the filter
    /// coasts (status `rejected`).
    Rejected,
}

/// One ping, already in the earth frame.
#[derive(Debug, Clone, PartialEq)]
pub struct Measurement {
    /// Time on the source's clock, s.
    pub t: f64,
    /// The velocity of the ping.
    pub velocity: Velocity,
    /// Heading used to resolve the velocity (declination included), degrees; NaN if unknown.
    pub heading_deg: f64,
    /// Pitch, roll of the ping, degrees (NaN if unknown).
    pub pitch_deg: f64,
    /// Roll of the ping, degrees (NaN if unknown).
    pub roll_deg: f64,
    /// Depth, positive down, m (NaN if unknown).
    pub depth_m: f64,
    /// The source's extra track columns.
    pub extras: Vec<f64>,
}

impl Measurement {
    /// A ping with only a time and a velocity (attitude, depth unknown; no extras).
    pub fn new(t: f64, velocity: Velocity) -> Measurement {
        Measurement { t, velocity, heading_deg: f64::NAN, pitch_deg: f64::NAN, roll_deg: f64::NAN, depth_m: f64::NAN, extras: Vec::new() }
    }
}

/// What the driver did with a measurement.
#[derive(Debug, Clone, PartialEq)]
pub enum Outcome {
    /// The filter stepped: the epoch's row. Its status says whether the velocity was used
    /// (`updated`) or not (`no-bottom-lock`, `rejected`, `failed`).
    Row(TrackRow),
    /// The ping's time is not after the previous epoch's: not used, no row.
    TimeNotIncreasing {
        /// The previous epoch's time, s.
        last: f64,
    },
    /// No usable velocity before the first epoch (see [`DrDriver::wait_for_velocity`]): no row.
    NotStarted,
}

/// Measurements → dead reckoner → track rows, in the local frame of `frame` (position 0 at
/// its origin).
pub struct DrDriver {
    dr: DeadReckoning,
    frame: LocalFrame,
    wait_for_velocity: bool,
    last: Option<TrackRow>,
    epochs: usize,
}

impl DrDriver {
    /// A driver with no epoch yet, in `frame`.
    pub fn new(cfg: DrConfig, frame: LocalFrame) -> DrDriver {
        DrDriver { dr: DeadReckoning::new(cfg, Vector2::zeros()), frame, wait_for_velocity: false, last: None, epochs: 0 }
    }

    /// Start the track only at the first measured velocity (a source whose pings cannot be
    /// placed without one: nothing to coast from before it). Default: the first ping starts it.
    pub fn wait_for_velocity(mut self, yes: bool) -> DrDriver {
        self.wait_for_velocity = yes;
        self
    }

    /// The local frame the rows are in.
    pub fn frame(&self) -> &LocalFrame {
        &self.frame
    }

    /// Time of the latest epoch.
    pub fn last_time(&self) -> Option<f64> {
        self.last.as_ref().map(|r| r.t)
    }

    /// Filter epochs so far (rows produced).
    pub fn epochs(&self) -> usize {
        self.epochs
    }

    /// Take one measurement.
    pub fn step(&mut self, m: Measurement) -> Outcome {
        if let Some(last) = self.last_time() {
            if !(m.t > last) {
                return Outcome::TimeNotIncreasing { last };
            }
        } else if self.wait_for_velocity && !matches!(m.velocity, Velocity::Measured(_)) {
            return Outcome::NotStarted;
        }
        let z = match m.velocity {
            Velocity::Measured(v) => Some(v),
            _ => None,
        };
        let ep = self.dr.step(m.t, z);
        let status = match (m.velocity, ep.updated) {
            (Velocity::Measured(_), true) => "updated",
            (Velocity::Measured(_), false) => "failed",
            (Velocity::NoBottomLock, _) => "no-bottom-lock",
            (Velocity::Rejected, _) => "rejected",
        };
        let row = row_of(&ep, &m, status, &self.frame);
        self.epochs += 1;
        self.last = Some(row.clone());
        Outcome::Row(row)
    }
}

impl Estimator for DrDriver {
    fn time(&self) -> Option<f64> {
        self.last_time()
    }
    fn track_row(&self) -> Option<TrackRow> {
        self.last.clone()
    }
}

fn row_of(ep: &DrEpoch, m: &Measurement, status: &str, frame: &LocalFrame) -> TrackRow {
    let (lat, lon) = frame.to_geo(&ep.pos);
    TrackRow {
        t: ep.t,
        lat_deg: lat,
        lon_deg: lon,
        east_m: ep.pos.x,
        north_m: ep.pos.y,
        depth_m: m.depth_m,
        v_east: ep.vel.x,
        v_north: ep.vel.y,
        v_up: f64::NAN,
        heading_deg: if m.heading_deg.is_finite() { m.heading_deg.rem_euclid(360.0) } else { f64::NAN },
        pitch_deg: m.pitch_deg,
        roll_deg: m.roll_deg,
        sigma_east_m: ep.pos_sigma.x,
        sigma_north_m: ep.pos_sigma.y,
        sigma_v_east: ep.vel_sigma.x,
        sigma_v_north: ep.vel_sigma.y,
        sigma_heading_deg: f64::NAN,
        status: status.to_string(),
        nis: ep.nis,
        lag_s: 0.0,
        extras: m.extras.clone(),
    }
}

/// Move a row by `shift` (m, East/North) and re-express it in `frame` (a track dead-reckoned
/// from a provisional origin, placed once its true start is known).
pub fn rebase(row: &mut TrackRow, frame: &LocalFrame, shift: Vector2<f64>) {
    row.east_m += shift.x;
    row.north_m += shift.y;
    let (lat, lon) = frame.to_geo(&Vector2::new(row.east_m, row.north_m));
    row.lat_deg = lat;
    row.lon_deg = lon;
}

/// Linear interpolation of the track's East/North position at time t (None outside it).
pub fn position_at(track: &[TrackRow], t: f64) -> Option<Vector2<f64>> {
    let (first, last) = (track.first()?, track.last()?);
    if t < first.t || t > last.t {
        return None;
    }
    let p = |r: &TrackRow| Vector2::new(r.east_m, r.north_m);
    // First epoch after t; k ≥ 1 because track[0].t ≤ t.
    let k = track.partition_point(|e| e.t <= t);
    if k == track.len() {
        return Some(p(last));
    }
    let (a, b) = (&track[k - 1], &track[k]);
    Some(p(a) + (p(b) - p(a)) * ((t - a.t) / (b.t - a.t)))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::filters::FilterKind;

    fn cfg() -> DrConfig {
        DrConfig { bt_sigma: 0.01, heading_sigma: 0.0, accel_psd: 0.01, pos0_sigma: 0.0, vel0_sigma: 5.0, filter: FilterKind::Joseph }
    }

    #[test]
    fn statuses_time_order_and_the_start() {
        let mut d = DrDriver::new(cfg(), LocalFrame::new(10.0, 20.0)).wait_for_velocity(true);
        assert_eq!(d.step(Measurement::new(0.0, Velocity::Rejected)), Outcome::NotStarted);
        let Outcome::Row(r) = d.step(Measurement::new(1.0, Velocity::Measured(Vector2::new(1.0, 0.0)))) else { panic!() };
        assert_eq!(r.status, "updated");
        assert!((r.lat_deg - 10.0).abs() < 1e-12 && r.nis.is_finite());
        assert_eq!(d.step(Measurement::new(1.0, Velocity::NoBottomLock)), Outcome::TimeNotIncreasing { last: 1.0 });
        let Outcome::Row(r) = d.step(Measurement::new(3.0, Velocity::NoBottomLock)) else { panic!() };
        assert_eq!(r.status, "no-bottom-lock");
        // Oracle: coasting 2 s at the measured 1 m/s East.
        assert!((r.east_m - 2.0).abs() < 1e-3 && r.nis.is_nan(), "{r:?}");
        assert_eq!(d.epochs(), 2);
        assert_eq!(position_at(&[d.track_row().unwrap()], 3.0), Some(Vector2::new(r.east_m, r.north_m)));
    }
}
