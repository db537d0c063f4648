//! Layer 8, the seed paper: its parameter sets and its linear error-state model and scenario.

pub mod params;
pub mod seed;
