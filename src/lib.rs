//! auvnav — SINS/DVL integrated navigation for long-range AUVs.
//!
//! Data flows one way: sensors → mechanization → filter → outputs. The modules, in that order:
//! - [`units`], [`real`]: typed quantities and the filter's scalar precision;
//! - [`earth`]: Earth models (the seed's sphere, WGS-84);
//! - [`nav`]: navigation state and the continuous navigation equations (ENU);
//! - [`error_model`]: the seed's 13-state error model A(t) and DVL measurement H(t);
//! - [`discretize`]: Φ by series (seed eq. 13) and by Van Loan;
//! - [`params`], [`seed`]: the seed's parameter sets and scenario;
//! - [`trajectory`], [`imu`], [`dvl`]: truth trajectories and sensor error models;
//! - [`strapdown`], [`closed_loop`], [`scenario`]: the mechanization, the closed-loop filter and
//!   its Monte Carlo, and the scenario files of `auvnav simulate`;
//! - [`filters`]: Kalman filters behind one trait;
//! - [`dead_reckoning`]: DVL dead reckoning through a Kalman filter (DVL with its own compass);
//! - [`analysis`]: covariance analysis, Monte Carlo, positive-definiteness diagnostics;
//! - [`pd0`]: the Teledyne RDI PD0 reader (DVL/ADCP ensembles, bottom track, WinRiver II GPS);
//! - [`waterlinked`]: the Water Linked DVL (A50/A125) JSON reports;
//! - [`logs`]: IMU, DVL and depth CSV logs;
//! - [`plot`], [`report`]: SVG figures and summary files;
//! - [`cli`]: the `auvnav` command.

pub mod analysis;
pub mod cli;
pub mod closed_loop;
pub mod commands;
pub mod dead_reckoning;
pub mod discretize;
pub mod dvl;
pub mod earth;
pub mod engine;
pub mod error_model;
pub mod filters;
pub mod imu;
pub mod logs;
pub mod nav;
pub mod params;
pub mod pd0;
pub mod plot;
pub mod real;
pub mod report;
pub mod scenario;
pub mod seed;
pub mod strapdown;
pub mod trajectory;
pub mod units;
pub mod waterlinked;
