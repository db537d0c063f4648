//! Layer 7a, sensor data formats: the Teledyne RDI PD0 reader, Water Linked DVL JSON reports,
//! and the IMU/DVL/depth CSV logs, each read as a source with one [`Accounting`] of its records,
//! and the process configuration that runs the CSV logs through the engine ([`log_source`]), and
//! the DVL–IMU clock-offset estimate made from the logs before a run ([`clock`]).
//! A sibling of `sim`: neither uses the other.

pub mod accounting;
pub mod clock;
pub mod bounded;
pub mod log_source;
pub mod logs;
pub mod pd0;
pub mod progress;
pub mod rosbag;
pub mod waterlinked;

pub use accounting::{Accounting, At};
