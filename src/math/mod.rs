//! Layer 1, mathematics: typed quantities and units, the filters' scalar precision, and the
//! discretisation of linear stochastic systems. Uses no other layer.

pub mod discretize;
pub mod normal_lanes;
pub mod real;
pub mod blocked;
pub mod structured;
pub mod units;
pub mod words;
