//! What every estimator a processing mode drives offers its outputs: the time of its latest
//! epoch and that epoch as a row of the common track schema ([`super::track`]). The dead
//! reckoner ([`super::dr_driver::DrDriver`]) implements it; the streaming [`super::Navigator`]
//! reaches the same rows through [`TrackRow::from_solution`] with the run's local frame.

use super::track::TrackRow;

/// An estimator stepped by a source, read out one epoch at a time.
pub trait Estimator {
    /// Time of the latest epoch (None before the first).
    fn time(&self) -> Option<f64>;
    /// The latest epoch as a track row (None before the first).
    fn track_row(&self) -> Option<TrackRow>;
}
