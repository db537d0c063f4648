//! The sensor corrections a closed-loop filter feeds back into the mechanization and the
//! aiding measurement models (estimated sensor errors, output − true).

use nalgebra::Vector3;

/// The sensor corrections the loop has fed back.
#[derive(Debug, Clone, Copy, Default)]
pub struct Corrections {
    /// Gyro drift, body axes, rad/s.
    pub gyro: Vector3<f64>,
    /// Accelerometer bias (extended 16-state model only).
    pub accel: Vector3<f64>,
    /// DVL velocity offset, m/s.
    pub dvl_offset: f64,
    /// DVL drift angle, rad.
    pub drift_angle: f64,
    /// DVL scale-factor error.
    pub scale: f64,
    /// DVL mounting misalignment about body x, y, z, rad (`dvl_misalignment` block).
    pub dvl_misalignment: Vector3<f64>,
    /// Gyro scale-factor errors (`gyro_scale` block).
    pub gyro_scale: Vector3<f64>,
    /// Accelerometer scale-factor errors (`accel_scale` block).
    pub accel_scale: Vector3<f64>,
    /// Random-constant part of the gyro drift, rad/s (`gyro_bias_constant` block): the
    /// mechanization subtracts `gyro + gyro_constant`; unlike `gyro` (the Markov part, which
    /// decays with its correlation time) it is held.
    pub gyro_constant: Vector3<f64>,
    /// Random-constant part of the accelerometer bias, m/s² (`accel_bias_constant` block),
    /// subtracted with `accel`; held.
    pub accel_constant: Vector3<f64>,
}

impl Corrections {
    /// The gyro drift the mechanization subtracts: the Markov part plus, when `constant`
    /// (the `gyro_bias_constant` block is estimated), the random constant.
    #[inline]
    pub fn gyro_total(&self, constant: bool) -> Vector3<f64> {
        if constant {
            self.gyro + self.gyro_constant
        } else {
            self.gyro
        }
    }

    /// The accelerometer bias the mechanization subtracts (as [`Corrections::gyro_total`]).
    #[inline]
    pub fn accel_total(&self, constant: bool) -> Vector3<f64> {
        if constant {
            self.accel + self.accel_constant
        } else {
            self.accel
        }
    }
}

