//! Layer 5, aiding sensors: the error models and scenario specs of the Doppler velocity log
//! and the depth sensor. Their simulators live in `sim::sensors`.

pub mod depth;
pub mod dvl;
