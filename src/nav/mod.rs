//! Layer 6, the navigation engine: one streaming [`Navigator`] that every command, every input
//! format and every binding drives, and the DVL dead reckoner for a DVL with its own compass.
//!
//! - [`config`]: the configuration schema (the `[filter]` table shared by scenario files and
//!   process configurations) and its validated form [`NavConfig`];
//! - [`layout`]: the state vector composed from named blocks (calibration states);
//! - [`model`]: the error-state filter's model (P₀, Q, correlation times, FEJ/OC transitions,
//!   the extended accelerometer-bias states, feedback);
//! - [`navigator`]: the engine itself (events in, solution and update records out);
//! - [`dead_reckoning`]: DVL dead reckoning through a Kalman filter;
//! - [`dr_driver`]: the dead-reckoning drive loop (earth-frame velocity measurements of any
//!   source → dead reckoner → track rows);
//! - [`estimator`]: the read-out shared by the estimators a mode drives;
//! - [`ranges`]: the valid range of every numeric key of a scenario or a configuration;
//! - [`smoothing`]: the epoch store of a run and the RTS smoother over it;
//! - [`track`]: the one track schema every processing mode writes.

pub mod config;
pub mod dead_reckoning;
pub mod dr_driver;
pub mod dr_options;
pub mod estimator;
pub mod layout;
pub mod model;
pub mod navigator;
pub mod ranges;
pub mod smoothing;
pub mod track;

pub use config::{EarthChoice, FilterOptions, FilterSpec, GateOptions, Initial, NavConfig};
pub use model::{Corrections, Jacobians};
pub use smoothing::{SmoothedEpoch, SmoothedTrack, SmoothingConfig, SmoothingStats};
pub use track::{TrackRow, TRACK_COLUMNS};
pub use navigator::{
    Aid, AidCounts, BeamsEvent, DepthEvent, DvlEvent, Event, FixEvent, HeadingEvent, ImuEvent, Linearisation, MAX_CONSTRAINED_JUMP, NavError, Navigator, RangeEvent, SensorErrors, Solution, Start,
    UpdateRecord, UpdateStatus,
};
