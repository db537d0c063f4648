//! Layer 7a, sensor data formats: the Teledyne RDI PD0 reader, Water Linked DVL JSON reports,
//! and the IMU/DVL/depth CSV logs, each read as a source with one [`Accounting`] of its records.
//! A sibling of `sim`: neither uses the other.

pub mod accounting;
pub mod logs;
pub mod pd0;
pub mod waterlinked;

pub use accounting::{Accounting, At};
