//! Earth models: radii of curvature, gravity and rotation rate.
//!
//! The seed paper assumes a sphere (R = 6371 km), a constant g₀ = 9.80665 m/s² and
//! ω_ie = 7.29211e-5 rad/s (section 3.1). [`Wgs84`] adds the ellipsoid's meridian and
//! prime-vertical radii and Somigliana normal gravity with the free-air correction, so
//! simulations can be run on the real Earth beside the paper's idealisation.

pub mod local;
pub mod magnetic;

use serde::Deserialize;

/// What the navigation equations need to know about the Earth.
pub trait EarthModel: Send + Sync + std::fmt::Debug {
    /// Meridian radius of curvature R_M at latitude `lat` (rad), metres.
    fn meridian_radius(&self, lat: f64) -> f64;
    /// Prime-vertical (transverse) radius of curvature R_N at latitude `lat`, metres.
    fn transverse_radius(&self, lat: f64) -> f64;
    /// Magnitude of gravity (gravitation + centrifugal) at `lat` and ellipsoidal height `h`
    /// (metres, up positive; a depth is a negative height), m/s².
    fn gravity(&self, lat: f64, h: f64) -> f64;
    /// Earth rotation rate ω_ie, rad/s.
    fn rate(&self) -> f64;
    /// (sin L, R_M, R_N, g) at latitude `lat` and height `h` at once: the same numbers as
    /// `lat.sin()` and the three methods, bit for bit (WGS-84 computes its sine once; the
    /// truth generator of crate::sim::trajectory needs all four at every quadrature node).
    fn terms(&self, lat: f64, h: f64) -> (f64, f64, f64, f64) {
        let s = lat.sin();
        let (rm, rn, g) = self.radii_gravity(s, h);
        (s, rm, rn, g)
    }
    /// (R_M, R_N, g) from sin L and the height `h`: on both models they depend on the
    /// latitude only through sin L (R_M = a(1 − e²)/x^{3/2}, R_N = a/√x, Somigliana's γ with
    /// x = 1 − e² sin²L), so a caller that already has sin L (the mechanization's midpoint
    /// from its sin_cos, the truth generator's nodes from an addition formula) pays no sine.
    /// The same bits as [`EarthModel::meridian_radius`], [`EarthModel::transverse_radius`]
    /// and [`EarthModel::gravity`] at a latitude whose sine is `sin_lat`.
    fn radii_gravity(&self, sin_lat: f64, h: f64) -> (f64, f64, f64);
    /// The model as one of this module's own, if it is one: a caller with a per-sample loop
    /// (crate::sim::trajectory::TruthGen) then runs it monomorphic, with the model's terms
    /// inlined, instead of a virtual call a quadrature node. None (the default) for any other
    /// model, which is then called through the trait object: the same numbers either way.
    fn known(&self) -> Option<KnownEarth> {
        None
    }
}

/// One of this module's Earth models, by value ([`EarthModel::known`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum KnownEarth {
    /// A sphere with constant gravity.
    Sphere(SphericalEarth),
    /// WGS-84.
    Wgs84,
}

/// The seed's spherical Earth with constant gravity.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
pub struct SphericalEarth {
    /// Radius R, m.
    pub radius: f64,
    /// Gravity g, m/s², the same everywhere.
    pub gravity: f64,
    /// Earth rate ω_ie, rad/s.
    pub rate: f64,
}

impl SphericalEarth {
    /// The values of the seed, section 3 (2): R_e = 6371 km, g₀ = 9.80665 m/s²,
    /// ω_ie = 15.0411 °/h = 7.29211e-5 rad/s.
    pub const SEED: SphericalEarth = SphericalEarth { radius: 6_371_000.0, gravity: 9.80665, rate: 7.29211e-5 };
}

impl EarthModel for SphericalEarth {
    fn meridian_radius(&self, _lat: f64) -> f64 {
        self.radius
    }
    fn transverse_radius(&self, _lat: f64) -> f64 {
        self.radius
    }
    fn gravity(&self, _lat: f64, _h: f64) -> f64 {
        self.gravity
    }
    fn rate(&self) -> f64 {
        self.rate
    }
    #[inline]
    fn radii_gravity(&self, _sin_lat: f64, _h: f64) -> (f64, f64, f64) {
        (self.radius, self.radius, self.gravity)
    }
    fn known(&self) -> Option<KnownEarth> {
        Some(KnownEarth::Sphere(*self))
    }
}

/// WGS-84 ellipsoid (NIMA TR8350.2) with Somigliana normal gravity and the second-order
/// free-air correction (TR8350.2 eq. 4-3).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Wgs84;

impl Wgs84 {
    /// Semi-major axis a, m.
    pub const A: f64 = 6_378_137.0;
    /// Flattening f.
    pub const F: f64 = 1.0 / 298.257_223_563;
    /// First eccentricity squared e² = f (2 − f).
    pub const E2: f64 = Self::F * (2.0 - Self::F);
    /// Earth rate ω_ie, rad/s.
    pub const OMEGA: f64 = 7.292_115e-5;
    /// Gravitational constant GM, m³/s².
    pub const GM: f64 = 3.986_004_418e14;
    /// Normal gravity at the equator and the pole, m/s².
    pub const GAMMA_E: f64 = 9.780_325_335_9;
    /// Normal gravity at the poles γ_p, m/s².
    pub const GAMMA_P: f64 = 9.832_184_937_8;
}

impl EarthModel for Wgs84 {
    fn meridian_radius(&self, lat: f64) -> f64 {
        self.radii_gravity(lat.sin(), 0.0).0
    }
    fn transverse_radius(&self, lat: f64) -> f64 {
        self.radii_gravity(lat.sin(), 0.0).1
    }
    fn gravity(&self, lat: f64, h: f64) -> f64 {
        self.radii_gravity(lat.sin(), h).2
    }
    fn rate(&self) -> f64 {
        Self::OMEGA
    }
    /// One square root for all three: x^{3/2} as x·√x (within an ulp or two of `powf(1.5)`,
    /// and several times faster), √x shared by R_N and γ.
    #[inline]
    fn radii_gravity(&self, s: f64, h: f64) -> (f64, f64, f64) {
        let s2 = s * s;
        let x = 1.0 - Self::E2 * s2;
        let sx = x.sqrt();
        let rm = Self::A * (1.0 - Self::E2) / (x * sx);
        let rn = Self::A / sx;
        (rm, rn, Self::gravity_s2(s2, sx, h))
    }
    fn known(&self) -> Option<KnownEarth> {
        Some(KnownEarth::Wgs84)
    }
}

impl Wgs84 {
    /// Normal gravity from sin²L, √(1 − e² sin²L) and the height (EarthModel::gravity).
    #[inline]
    fn gravity_s2(s2: f64, sqrt_x: f64, h: f64) -> f64 {
        let b = Self::A * (1.0 - Self::F);
        let k = b * Self::GAMMA_P / (Self::A * Self::GAMMA_E) - 1.0;
        let g0 = Self::GAMMA_E * (1.0 + k * s2) / sqrt_x;
        let m = Self::OMEGA * Self::OMEGA * Self::A * Self::A * b / Self::GM;
        g0 * (1.0 - 2.0 / Self::A * (1.0 + Self::F + m - 2.0 * Self::F * s2) * h + 3.0 / (Self::A * Self::A) * h * h)
    }
}

/// sin and cos of the latitude `target` from those (`s`, `c`) of a nearby latitude `base`:
/// with δ = target − base (exact: the two are close), sin(L + δ) = s + δc − ½δ²s and
/// cos(L + δ) = c − δs − ½δ²c, whose truncation (δ³/6) is below 2e-19 for |δ| ≤ 1e-6 rad, far
/// below an ulp of either; beyond, libm's sin_cos of `target`. The truth generator's quadrature
/// nodes and the mechanization's mean latitude sit within ~1e-8 rad of a latitude whose sine
/// and cosine are already known, so they pay no transcendental for theirs.
#[inline]
pub fn sin_cos_near(s: f64, c: f64, base: f64, target: f64) -> (f64, f64) {
    let d = target - base;
    if d.abs() <= 1e-6 {
        let hd = 0.5 * d * d;
        (s + d * c - hd * s, c - d * s - hd * c)
    } else {
        target.sin_cos()
    }
}

/// Schuler period 2π√(R/g), seconds: the period of the undamped horizontal error oscillation.
pub fn schuler_period(earth: &dyn EarthModel, lat: f64) -> f64 {
    let r = (earth.meridian_radius(lat) * earth.transverse_radius(lat)).sqrt();
    2.0 * std::f64::consts::PI * (r / earth.gravity(lat, 0.0)).sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn spherical_schuler_period_is_84_4_minutes() {
        let t = schuler_period(&SphericalEarth::SEED, 0.4);
        assert!((t / 60.0 - 84.4).abs() < 0.05, "{}", t / 60.0);
    }

    #[test]
    fn wgs84_radii_and_gravity_match_published_values() {
        let e = Wgs84;
        // Equator: R_M = a(1-e²), R_N = a; pole: both a/√(1-e²).
        assert!((e.meridian_radius(0.0) - 6_335_439.327).abs() < 1e-2);
        assert!((e.transverse_radius(0.0) - 6_378_137.0).abs() < 1e-6);
        let polar = Wgs84::A / (1.0 - Wgs84::E2).sqrt();
        assert!((e.meridian_radius(std::f64::consts::FRAC_PI_2) - polar).abs() < 1e-3);
        // Normal gravity: equator 9.7803253359, pole 9.8321849378, 45° ≈ 9.806199 (TR8350.2).
        assert!((e.gravity(0.0, 0.0) - 9.780_325_335_9).abs() < 1e-9);
        assert!((e.gravity(std::f64::consts::FRAC_PI_2, 0.0) - 9.832_184_937_8).abs() < 1e-9);
        assert!((e.gravity(std::f64::consts::FRAC_PI_4, 0.0) - 9.806_199).abs() < 2e-6);
        // Free-air gradient ≈ −3.086e-6 s⁻² near the surface.
        let grad = (e.gravity(0.7, 100.0) - e.gravity(0.7, -100.0)) / 200.0;
        assert!((grad + 3.086e-6).abs() < 0.01e-6, "{grad}");
    }

    #[test]
    fn sin_cos_near_is_libm_to_rounding() {
        // Oracle: libm's sin_cos of the target, at latitudes over the globe and offsets up to
        // the series' limit (1e-6 rad) and past it (libm itself).
        let mut worst = 0.0f64;
        for i in 0..=360 {
            let base = (i as f64 * 0.5 - 90.0).to_radians();
            let (s, c) = base.sin_cos();
            for d in [0.0, 1e-12, -3e-10, 6.3e-9, -1.7e-8, 2e-7, -1e-6, 3e-6, 0.1] {
                let target = base + d;
                let (s1, c1) = sin_cos_near(s, c, base, target);
                let (s0, c0) = target.sin_cos();
                worst = worst.max((s1 - s0).abs()).max((c1 - c0).abs());
            }
        }
        assert!(worst <= 2.0 * f64::EPSILON, "worst {worst:e}");
    }

    #[test]
    fn wgs84_shared_root_matches_the_textbook_forms() {
        // Oracle: R_M = a(1 − e²)/(1 − e² sin²L)^1.5 with libm's powf, R_N and γ with their own
        // square roots, as the module computed them before the root was shared: within 2 ulp.
        let e = Wgs84;
        let close = |a: f64, b: f64| (a - b).abs() <= 2.0 * f64::EPSILON * b.abs();
        for i in 0..=180 {
            let lat = (i as f64 - 90.0).to_radians();
            let h = -50.0 * i as f64;
            let s = lat.sin();
            let x = 1.0 - Wgs84::E2 * s * s;
            let rm = Wgs84::A * (1.0 - Wgs84::E2) / x.powf(1.5);
            let rn = Wgs84::A / x.sqrt();
            let (rm2, rn2, g2) = e.radii_gravity(s, h);
            assert!(close(rm2, rm), "{lat}: {rm2} vs {rm}");
            assert_eq!(rn2, rn);
            // γ: Somigliana's closed form γ_e (1 + k sin²L)/√x with the free-air factor.
            let b = Wgs84::A * (1.0 - Wgs84::F);
            let k = b * Wgs84::GAMMA_P / (Wgs84::A * Wgs84::GAMMA_E) - 1.0;
            let m = Wgs84::OMEGA.powi(2) * Wgs84::A.powi(2) * b / Wgs84::GM;
            let g = Wgs84::GAMMA_E * (1.0 + k * s * s) / x.sqrt()
                * (1.0 - 2.0 / Wgs84::A * (1.0 + Wgs84::F + m - 2.0 * Wgs84::F * s * s) * h + 3.0 * h * h / Wgs84::A.powi(2));
            assert!(close(g2, g), "{lat}: {g2} vs {g}");
            // The one-latitude methods and terms() give the same bits as the shared form.
            assert_eq!((e.meridian_radius(lat), e.transverse_radius(lat), e.gravity(lat, h)), (rm2, rn2, g2));
            assert_eq!(e.terms(lat, h), (s, rm2, rn2, g2));
        }
    }
}

/// Which Earth the truth and the navigation use.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, serde::Serialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum EarthChoice {
    /// The seed's sphere, R = 6371 km, constant g = 9.80665 m/s².
    #[default]
    Seed,
    /// WGS-84 ellipsoid with normal gravity.
    Wgs84,
}

impl EarthChoice {
    /// The model as a trait object.
    pub fn model(self) -> Box<dyn EarthModel> {
        match self {
            EarthChoice::Seed => Box::new(SphericalEarth::SEED),
            EarthChoice::Wgs84 => Box::new(Wgs84),
        }
    }
}

