//! auvnav — SINS/DVL integrated navigation for long-range AUVs.
//!
//! The folder tree is the architecture. Each top folder of `src/` is a layer, and data and
//! dependencies flow one way: a layer uses only the layers above it in this list (`formats`
//! and `sim` are siblings and use neither each other). `tests/architecture.rs` checks it, on
//! every `crate::` path outside test code.
//!
//! ```text
//! math → earth → ins → filters → aiding → nav → formats, sim → paper → analysis → report → commands → cli
//! ```
//!
//! - [`math`]: typed quantities and their units ([`math::units`]), the filters' scalar
//!   precision ([`math::real`]), Φ by series (seed eq. 13) and by Van Loan ([`math::discretize`]);
//! - [`earth`]: Earth models (the seed's sphere, WGS-84) and a local East/North tangent plane
//!   ([`earth::local`]);
//! - [`ins`]: the inertial navigation system: navigation state, IMU samples and the continuous
//!   navigation equations in ENU ([`ins::equations`], re-exported from `ins`), the strapdown
//!   mechanization, the seed's 13-state error model A(t), H(t) and where its Jacobians are
//!   evaluated ([`ins::error_model`]), the IMU error models and grades ([`ins::imu_model`]),
//!   and the TRIAD coarse alignment ([`ins::alignment`]);
//! - [`filters`]: Kalman filters behind one trait (conventional, Joseph, U-D, square root,
//!   Sage–Husa, variational Bayes) and the χ² innovation gate;
//! - [`aiding`]: the DVL and depth-sensor error models and their scenario tables;
//! - [`nav`]: navigation from real sensors: DVL dead reckoning through a Kalman filter;
//! - [`formats`]: sensor data formats: Teledyne RDI PD0, Water Linked DVL JSON reports, and
//!   the IMU/DVL/depth CSV logs;
//! - [`sim`]: simulation: truth trajectories, simulated IMU and aiding sensors, the scenario
//!   files of `auvnav simulate`, the closed-loop SINS/DVL filter and its Monte Carlo;
//! - [`paper`]: the seed paper's parameter sets and its linear error-state model;
//! - [`analysis`]: covariance analysis, linear Monte Carlo, positive-definiteness diagnostics,
//!   the consistency monitor, identifiability, the Huang et al. 2018 comparison;
//! - [`report`]: output folders, JSON summaries and CSV tables; SVG figures (`report::plot`,
//!   with the `cli` feature);
//! - `commands`, `cli` (feature `cli`, on by default): the `auvnav` command, one module per
//!   subcommand.
//!
//! [`error`] holds the library's error type, [`error::Error`], which every layer returns.
//!
//! Without the `cli` feature (`--no-default-features`) the library builds without clap,
//! plotters and indicatif.

#![warn(missing_docs)]

pub mod error;
pub mod math;
pub mod earth;
pub mod ins;
pub mod filters;
pub mod aiding;
pub mod nav;
pub mod formats;
pub mod sim;
pub mod paper;
pub mod analysis;
pub mod report;
#[cfg(feature = "cli")]
pub mod commands;
#[cfg(feature = "cli")]
pub mod cli;

pub use error::{Error, Result};
