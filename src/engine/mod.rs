//! The navigation engine: one streaming [`Navigator`] that every command, every input format
//! and every binding drives.
//!
//! - [`config`]: the configuration schema (the `[filter]` table shared by scenario files and
//!   process configurations) and its validated form [`NavConfig`];
//! - [`model`]: the error-state filter's model (P₀, Q, correlation times, FEJ/OC transitions,
//!   the extended accelerometer-bias states, feedback);
//! - [`aiding`]: the measurement models (DVL, position fix), each giving (z, H, R);
//! - [`navigator`]: the engine itself.
//!
//! The DVL measurement (seed §2.2): the body-frame velocity is turned into the seed's ground
//! speed V and drift angle Δ, corrected by the estimated DVL errors (V_c = (V − δV̂_d)/(1 + δK̂),
//! Δ_c = Δ − δΔ̂), rebuilt as a body vector, compensated for the lever arm and resolved through
//! the computed attitude: z = V_SINS − C_b^p v_DVL (E, N), z ≈ H x + v with H the Jacobian of
//! the nonlinear DVL function (error_model::measurement_matrix, plus the φ_E, φ_N terms of a
//! non-zero v_U).

pub mod aiding;
pub mod config;
pub mod model;
pub mod navigator;

pub use config::{EarthChoice, FilterOptions, FilterSpec, GateOptions, Initial, NavConfig};
pub use model::{Corrections, Jacobians};
pub use navigator::{
    Aid, AidCounts, DepthEvent, DvlEvent, Event, FixEvent, ImuEvent, Linearisation, NavError, Navigator, SensorErrors, Solution, Start,
    UpdateRecord, UpdateStatus,
};
