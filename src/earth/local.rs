//! A local tangent plane: metres East/North about an origin, for tracks and reference fixes.

use super::{EarthModel, Wgs84};
use nalgebra::Vector2;

/// Local level frame around an origin: metres East/North ↔ latitude/longitude on WGS-84
/// (radii of curvature at the origin; good to < 1e-4 relative over tens of kilometres).
#[derive(Debug, Clone, Copy)]
pub struct LocalFrame {
    /// Latitude of the origin, degrees.
    pub lat0: f64,
    /// Longitude of the origin, degrees.
    pub lon0: f64,
    rm: f64,
    rn_cos: f64,
}

impl LocalFrame {
    /// The plane tangent at (`lat0_deg`, `lon0_deg`).
    pub fn new(lat0_deg: f64, lon0_deg: f64) -> Self {
        let l = lat0_deg.to_radians();
        LocalFrame { lat0: lat0_deg, lon0: lon0_deg, rm: Wgs84.meridian_radius(l), rn_cos: Wgs84.transverse_radius(l) * l.cos() }
    }
    /// East, North (m) of a geodetic point (degrees).
    pub fn to_local(&self, lat_deg: f64, lon_deg: f64) -> Vector2<f64> {
        let dlon = (lon_deg - self.lon0 + 540.0).rem_euclid(360.0) - 180.0;
        Vector2::new(dlon.to_radians() * self.rn_cos, (lat_deg - self.lat0).to_radians() * self.rm)
    }
    /// Latitude, longitude (degrees) of a point (East, North in m).
    pub fn to_geo(&self, p: &Vector2<f64>) -> (f64, f64) {
        let lat = self.lat0 + (p.y / self.rm).to_degrees();
        let lon = (self.lon0 + (p.x / self.rn_cos).to_degrees() + 540.0).rem_euclid(360.0) - 180.0;
        (lat, lon)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn local_frame_round_trips_and_matches_the_radii() {
        let f = LocalFrame::new(44.92, -66.99);
        let p = Vector2::new(1234.5, -678.9);
        let (lat, lon) = f.to_geo(&p);
        assert!((f.to_local(lat, lon) - p).norm() < 1e-9);
        // 1' of latitude at 45° is 1852.2 m on WGS-84 (meridian radius 6 367 381 m).
        let d = f.to_local(44.92 + 1.0 / 60.0, -66.99);
        assert!((d.y - 6_367_381.8 * (1.0f64 / 60.0).to_radians()).abs() < 2.0, "{}", d.y);
        // Across the antimeridian the longitude difference stays small.
        let g = LocalFrame::new(0.0, 179.9999);
        assert!((g.to_local(0.0, -179.9999).x - 22.26).abs() < 0.1);
    }
}
