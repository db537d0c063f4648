//! Beam → instrument → ship → earth, after Teledyne RDI, *ADCP Coordinate Transformation:
//! Formulas and Calculations* (P/N 951-6079-00, 2010), §§ 4–5.
//!
//! Frames: instrument x, y, z as RDI's beam → instrument matrix defines them (z up out of a
//! down-looking head; beam 3 on +y, the forward axis); see [`beam_directions`] for the beam
//! geometry that matrix inverts. Ship is the instrument turned by the heading alignment EA
//! (and levelled when tilts are applied); earth is East, North, Up. RDI's instrument → earth
//! matrix is M = H·P·R with H the heading, P the pitch and R the roll rotations, which is
//! exactly this crate's C_b^n = R_z(−ψ) R_x(θ) R_y(γ) ([`crate::ins::dcm_from_euler`]).

use super::{Ensemble, FixedLeader, Frame};
use crate::ins::dcm_from_euler;
use nalgebra::{Matrix3, Vector3};

/// Beam velocities → instrument (x, y, z) and error velocity e (RDI eq. 4-1, 4-2):
///   a = 1/(2 sin θ), b = 1/(4 cos θ), c = ±1 (convex/concave), d = a/√2,
///   x = c a (b1 − b2), y = c a (b4 − b3), z = b (b1 + b2 + b3 + b4), e = d (b1 + b2 − b3 − b4).
/// With one beam missing, the three-beam solution replaces it by the value that makes e = 0
/// (RDI § 4.3): b1 = b3 + b4 − b2, and so on. Returns `None` with fewer than three beams.
pub fn beam_to_instrument(beams: [Option<f64>; 4], beam_angle_deg: f64, convex: bool) -> Option<(Vector3<f64>, Option<f64>)> {
    let th = beam_angle_deg.to_radians();
    let a = 1.0 / (2.0 * th.sin());
    let b = 1.0 / (4.0 * th.cos());
    let c = if convex { 1.0 } else { -1.0 };
    let d = a / std::f64::consts::SQRT_2;
    let mut v = beams.map(|x| x.unwrap_or(0.0));
    let n_missing = beams.iter().filter(|x| x.is_none()).count();
    match (n_missing, beams.iter().position(|x| x.is_none())) {
        (0, _) => {}
        // e = 0 ⇔ b1 + b2 = b3 + b4.
        (1, Some(0)) => v[0] = v[2] + v[3] - v[1],
        (1, Some(1)) => v[1] = v[2] + v[3] - v[0],
        (1, Some(2)) => v[2] = v[0] + v[1] - v[3],
        (1, _) => v[3] = v[0] + v[1] - v[2],
        _ => return None,
    }
    let x = c * a * (v[0] - v[1]);
    let y = c * a * (v[3] - v[2]);
    let z = b * (v[0] + v[1] + v[2] + v[3]);
    let e = (n_missing == 0).then(|| d * (v[0] + v[1] - v[2] - v[3]));
    Some((Vector3::new(x, y, z), e))
}

/// The instrument's beam unit vectors in instrument coordinates (pointing from the head
/// towards where each beam looks), the geometry the matrix of [`beam_to_instrument`] inverts.
/// A beam measures the projection of the water/bottom velocity on minus its pointing vector:
/// b_i = −u_i · v (RDI's sign: positive towards the transducer).
pub fn beam_directions(beam_angle_deg: f64, convex: bool) -> [Vector3<f64>; 4] {
    let (s, c) = beam_angle_deg.to_radians().sin_cos();
    let k = if convex { 1.0 } else { -1.0 };
    // Down-looking head: beams point down (−z) and outwards; beam 1 to −x for convex so that
    // b1 − b2 ∝ +x (x = c a (b1 − b2)).
    [
        Vector3::new(-k * s, 0.0, -c),
        Vector3::new(k * s, 0.0, -c),
        Vector3::new(0.0, k * s, -c),
        Vector3::new(0.0, -k * s, -c),
    ]
}

/// Pitch corrected for the Workhorse's gimballed tilt sensor (RDI § 5.3):
/// P = atan(tan(pitch)·cos(roll)).
pub fn corrected_pitch(pitch: f64, roll: f64) -> f64 {
    (pitch.tan() * roll.cos()).atan()
}

/// Roll as used in the transform: an up-looking instrument adds 180° (RDI § 5.2).
fn effective_roll(fixed: &FixedLeader, roll: f64) -> f64 {
    if fixed.up_facing {
        roll + std::f64::consts::PI
    } else {
        roll
    }
}

/// Instrument → ship: the heading alignment EA about z, and the tilts when `level` (RDI's ship
/// coordinates level the velocities when EX bit 2 is set).
pub fn instrument_to_ship(fixed: &FixedLeader, pitch: f64, roll: f64, level: bool) -> Matrix3<f64> {
    let ea = fixed.heading_alignment_deg.to_radians();
    let r = effective_roll(fixed, roll);
    let tilt = if level { dcm_from_euler(0.0, corrected_pitch(pitch, r), r) } else { Matrix3::identity() };
    dcm_from_euler(ea, 0.0, 0.0) * tilt
}

/// Ship → earth: the heading ψ (clockwise from North) about z.
pub fn ship_to_earth(heading: f64) -> Matrix3<f64> {
    dcm_from_euler(heading, 0.0, 0.0)
}

/// A bottom-track velocity in the earth frame (East, North, Up; bottom relative to the
/// instrument as PD0 records it, so the vehicle's velocity is its negative).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EarthVelocity {
    /// Velocity in East, North, Up, m/s.
    pub enu: Vector3<f64>,
    /// Beams (or, for transformed data, components) that went into it: 4, or 3 for a
    /// three-beam solution.
    pub beams_used: u8,
    /// Error velocity where four beams were available, m/s.
    pub error_velocity: Option<f64>,
}

/// The bottom-track velocity of `ens` turned into the earth frame, with `declination` (rad,
/// east positive) added to the recorded heading. The recorded heading is used as the
/// instrument wrote it (it already contains the instrument's own heading bias EB); data the
/// instrument already transformed to earth are turned by `declination` only. `None` when the
/// ensemble has no bottom track or fewer than three valid beams (horizontal components for
/// transformed data).
pub fn bottom_velocity_earth(ens: &Ensemble, declination: f64) -> Option<EarthVelocity> {
    let bt = ens.bottom_track.as_ref()?;
    let f = &ens.fixed;
    let vl = &ens.variable;
    let heading = vl.heading_deg.to_radians() + declination;
    let pitch = vl.pitch_deg.to_radians();
    let roll = vl.roll_deg.to_radians();
    let c = [0, 1, 2, 3].map(|i| bt.velocity_mps(i));
    let (v_frame, beams_used, err) = match f.frame {
        Frame::Beam => {
            let (v, e) = beam_to_instrument(c, f.beam_angle_deg, f.convex)?;
            (v, if e.is_some() { 4 } else { 3 }, e)
        }
        _ => {
            // Transformed data: x/E, y/N must be valid; z may be missing; the 4th slot is the
            // error velocity, missing for a three-beam solution.
            let (x, y) = (c[0]?, c[1]?);
            (Vector3::new(x, y, c[2].unwrap_or(0.0)), if c[3].is_some() { 4 } else { 3 }, c[3])
        }
    };
    let m = match f.frame {
        Frame::Beam | Frame::Instrument => ship_to_earth(heading) * instrument_to_ship(f, pitch, roll, true),
        Frame::Ship if f.tilts_used => ship_to_earth(heading),
        // Ship data not levelled by the instrument: undo EA, level, turn back, then heading.
        Frame::Ship => {
            ship_to_earth(heading) * instrument_to_ship(f, pitch, roll, true) * instrument_to_ship(f, 0.0, 0.0, false).transpose()
        }
        Frame::Earth => ship_to_earth(declination),
    };
    let enu = m * v_frame;
    enu.iter().all(|x| x.is_finite()).then_some(EarthVelocity { enu, beams_used, error_velocity: err })
}
