//! auvnav — SINS/DVL integrated navigation for long-range AUVs.
//!
//! PLACEHOLDER_DOCS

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
