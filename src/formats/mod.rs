//! Layer 7a, sensor data formats: the Teledyne RDI PD0 reader, Water Linked DVL JSON reports,
//! and the IMU/DVL/depth CSV logs with the process configuration that runs them through the
//! engine ([`log_source`]). A sibling of `sim`: neither uses the other.

pub mod log_source;
pub mod logs;
pub mod pd0;
pub mod waterlinked;
