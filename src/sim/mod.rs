//! Layer 7b, simulation: truth trajectories, simulated IMU and aiding sensors, the scenario
//! files of `auvnav simulate`, and the closed-loop SINS/DVL filter with its Monte Carlo. A
//! sibling of `formats`: neither uses the other.

pub mod closed_loop;
pub mod imu;
pub mod scenario;
pub mod sensors;
pub mod trajectory;
