//! Layer 6, navigation from real sensor data: DVL dead reckoning through a Kalman filter.

pub mod dead_reckoning;
