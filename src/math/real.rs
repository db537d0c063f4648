//! The scalar types a filter may run in.
//!
//! Every filter in auvnav is generic over [`Real`], implemented for `f64` and `f32`, so the
//! seed's claim that round-off destroys positive-definiteness can be measured in both
//! precisions with the same code. Navigation quantities (latitude, velocity, A(t), H(t)) are
//! always formed in `f64` and converted to the filter's precision at the filter's boundary.

use nalgebra::RealField;

/// A floating-point scalar a filter can run in.
pub trait Real: RealField + Copy + Send + Sync + std::fmt::Debug + 'static {
    /// Unit roundoff of the type (2⁻⁵³ for f64, 2⁻²⁴ for f32).
    const EPSILON: Self;
    /// Name used in outputs ("f64" or "f32").
    const NAME: &'static str;
    /// From f64 (rounded for f32).
    fn from_f(x: f64) -> Self;
    /// To f64 (exact).
    fn as_f64(self) -> f64;
}

impl Real for f64 {
    const EPSILON: f64 = f64::EPSILON;
    const NAME: &'static str = "f64";
    #[inline]
    fn from_f(x: f64) -> Self {
        x
    }
    #[inline]
    fn as_f64(self) -> f64 {
        self
    }
}

impl Real for f32 {
    const EPSILON: f32 = f32::EPSILON;
    const NAME: &'static str = "f32";
    #[inline]
    fn from_f(x: f64) -> Self {
        x as f32
    }
    #[inline]
    fn as_f64(self) -> f64 {
        self as f64
    }
}

/// Convert an f64 matrix to the filter's precision.
pub fn cast<T: Real, const R: usize, const C: usize>(
    m: &nalgebra::SMatrix<f64, R, C>,
) -> nalgebra::SMatrix<T, R, C> {
    m.map(T::from_f)
}

/// Convert a filter-precision matrix back to f64 (exactly; f32 → f64 is lossless).
pub fn widen<T: Real, const R: usize, const C: usize>(
    m: &nalgebra::SMatrix<T, R, C>,
) -> nalgebra::SMatrix<f64, R, C> {
    m.map(|v| v.as_f64())
}
