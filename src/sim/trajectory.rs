//! Truth trajectories: a vehicle path from segments, and the exact IMU increments along it.
//!
//! The vehicle is described by three smooth kinematic channels — horizontal speed s(t), heading
//! rate r(t) (clockwise positive) and vertical velocity w(t) (up positive) — each piecewise a
//! constant or a quintic smoothstep S(u) = 10u³ − 15u⁴ + 6u⁵ between two values, so that every
//! channel is C² and the IMU outputs are C¹. From them, in closed form:
//!   ψ(t) = ψ₀ + ∫r,  v^n = [s sinψ, s cosψ, w],  v̇^n = [ṡ sinψ + s r cosψ, ṡ cosψ − s r sinψ, ẇ],
//!   pitch θ = atan2(w, s) (the body's forward axis along the velocity: no angle of attack),
//!   roll γ = atan(s r / g) in a coordinated turn (no lateral specific force), else 0.
//! With C_b^n = R_z(−ψ) R_x(θ) R_y(γ) (crate::ins), differentiating gives the body rate
//!   ω_nb^b = R_y(γ)ᵀ R_x(θ)ᵀ [0, 0, −ψ̇]ᵀ + R_y(γ)ᵀ [θ̇, 0, 0]ᵀ + [0, γ̇, 0]ᵀ,
//! and the IMU senses (Titterton & Weston 2004 eqs. 3.69, 3.72)
//!   ω_ib^b = ω_nb^b + C_n^b (ω_ie^n + ω_en^n),   f^b = C_n^b (v̇^n + (2ω_ie^n + ω_en^n) × v^n − g^n).
//! Position follows L̇ = v_N/(R_M+h), λ̇ = v_E/((R_N+h) cos L), ḣ = w.
//!
//! Surfacing. A scenario's `[gps]` table schedules surfacings: at each time t₀ the vertical
//! channel climbs from the depth d there to 0 (w rises by a smoothstep to w_peak = 2d/T over
//! T/2 and falls back over T/2, T = max(2d/v_peak, ramp), as a depth segment does), stays for
//! the surface duration, and dives back to d the same way. The horizontal channels are left
//! as they are.
//!
//! The IMU outputs are *increments*, as a real strapdown IMU delivers them: Δθ_k = ∫ω_ib^b dt
//! and Δv_k = ∫f^b dt over each sample interval, by 3-point Gauss–Legendre quadrature (exact
//! for polynomials of degree 5; the integrands are smooth, so the quadrature error is far below
//! the mechanization's). Position is advanced with the same nodes. Error-free sensors fed to the
//! mechanization then reproduce this truth up to the mechanization's own algorithm error.

use crate::earth::{EarthModel, KnownEarth, Wgs84};
use crate::ins::{ImuSample, earth_rate_n, specific_force_n, transport_rate_n, NavState};
use crate::math::units::{Angle, AngularRate, Length, Qty, Time, Velocity};
use crate::error::{invalid, Result};
use nalgebra::{Matrix3, Vector3};
use serde::Deserialize;

/// Quintic smoothstep S(u), its derivative S'(u) and its integral ∫₀ᵘ S.
#[inline]
fn smoothstep(u: f64) -> (f64, f64, f64) {
    let u = u.clamp(0.0, 1.0);
    let u2 = u * u;
    let u3 = u2 * u;
    (
        u3 * (10.0 - 15.0 * u + 6.0 * u2),
        30.0 * u2 * (1.0 - 2.0 * u + u2),
        u2 * u2 * (2.5 - 3.0 * u + u2),
    )
}

/// One transition of a channel from `a` to `b` over [t0, t1].
#[derive(Debug, Clone, Copy)]
struct Ramp {
    t0: f64,
    t1: f64,
    a: f64,
    b: f64,
}

/// A piecewise-smooth channel: `initial` until the first ramp, then each ramp's end value until
/// the next ramp. Ramps are sorted and do not overlap.
#[derive(Debug, Clone)]
struct Channel {
    initial: f64,
    ramps: Vec<Ramp>,
    /// ∫₀^{t0_i} of the channel, for each ramp i.
    cum: Vec<f64>,
}

impl Channel {
    fn new(initial: f64) -> Self {
        Channel { initial, ramps: Vec::new(), cum: Vec::new() }
    }
    fn last(&self) -> f64 {
        self.ramps.last().map(|r| r.b).unwrap_or(self.initial)
    }
    fn push(&mut self, t0: f64, t1: f64, b: f64) {
        let a = self.last();
        let cum = match self.ramps.last() {
            None => self.initial * t0,
            Some(r) => {
                let c = self.cum.last().copied().unwrap_or(0.0);
                c + r.a * (r.t1 - r.t0) + (r.b - r.a) * (r.t1 - r.t0) * 0.5 + r.b * (t0 - r.t1)
            }
        };
        self.ramps.push(Ramp { t0, t1, a, b });
        self.cum.push(cum);
    }
    /// If the channel holds still at `t` (before its first ramp or after a ramp's end), the
    /// start of its next ramp (∞ if none): until then [`Channel::eval`] gives the same value
    /// and derivative (0), bit for bit.
    fn holds_until(&self, t: f64) -> Option<f64> {
        let i = self.ramps.partition_point(|r| r.t0 <= t);
        if i > 0 && t < self.ramps[i - 1].t1 {
            return None;
        }
        Some(self.ramps.get(i).map_or(f64::INFINITY, |r| r.t0))
    }
    /// (value, derivative, integral from 0) at t.
    fn eval(&self, t: f64) -> (f64, f64, f64) {
        let i = self.ramps.partition_point(|r| r.t0 <= t);
        if i == 0 {
            return (self.initial, 0.0, self.initial * t);
        }
        let r = &self.ramps[i - 1];
        let d = r.t1 - r.t0;
        if t >= r.t1 {
            let int = self.cum[i - 1] + r.a * d + (r.b - r.a) * d * 0.5 + r.b * (t - r.t1);
            return (r.b, 0.0, int);
        }
        let u = (t - r.t0) / d;
        let (s, ds, is) = smoothstep(u);
        (r.a + (r.b - r.a) * s, (r.b - r.a) * ds / d, self.cum[i - 1] + r.a * (t - r.t0) + (r.b - r.a) * d * is)
    }
}

/// Kinematics at one instant.
#[derive(Debug, Clone, Copy)]
pub struct Kinematics {
    /// Heading ψ, rad (clockwise from North).
    pub heading: f64,
    /// Pitch θ, rad.
    pub pitch: f64,
    /// Roll γ, rad.
    pub roll: f64,
    /// ENU velocity and its time derivative.
    pub vel: Vector3<f64>,
    /// Acceleration in ENU, m/s².
    pub vel_dot: Vector3<f64>,
    /// Body rate relative to n, resolved in b.
    pub w_nb_b: Vector3<f64>,
    /// Attitude C_b^n.
    pub c_bn: Matrix3<f64>,
}

/// The analytic motion profile (module docs).
#[derive(Debug, Clone)]
pub struct Profile {
    speed: Channel,
    rate: Channel,
    vert: Channel,
    heading0: f64,
    coordinated: bool,
    /// Gravity used for the coordinated-turn bank angle.
    g_bank: f64,
    /// Duration, s.
    pub duration: f64,
}

impl Profile {
    /// The vehicle's motion at time `t`.
    pub fn kinematics(&self, t: f64) -> Kinematics {
        let (s, s_dot, _) = self.speed.eval(t);
        let (r, r_dot, r_int) = self.rate.eval(t);
        let (w, w_dot, _) = self.vert.eval(t);
        let psi = self.heading0 + r_int;
        let (sp, cp) = psi.sin_cos();
        let vel = Vector3::new(s * sp, s * cp, w);
        let vel_dot = Vector3::new(s_dot * sp + s * r * cp, s_dot * cp - s * r * sp, w_dot);
        let (theta, theta_dot) = if s == 0.0 && w == 0.0 {
            (0.0, 0.0)
        } else {
            (w.atan2(s), (w_dot * s - w * s_dot) / (s * s + w * w))
        };
        let (gamma, gamma_dot) = if self.coordinated {
            let x = s * r / self.g_bank;
            (x.atan(), (s_dot * r + s * r_dot) / self.g_bank / (1.0 + x * x))
        } else {
            (0.0, 0.0)
        };
        let (st, ct) = theta.sin_cos();
        let (sg, cg) = gamma.sin_cos();
        // R_xᵀ [0,0,−ψ̇] + [θ̇,0,0], then R_yᵀ, then + [0, γ̇, 0].
        let a = Vector3::new(theta_dot, -r * st, -r * ct);
        let w_nb_b = Vector3::new(cg * a.x - sg * a.z, a.y + gamma_dot, sg * a.x + cg * a.z);
        // C_b^n = R_z(−ψ) R_x(θ) R_y(γ) as crate::ins::dcm_from_euler builds it, from the sines
        // and cosines above (sin is odd and cos even in IEEE arithmetic: the same bits).
        let (sn, cn) = (-sp, cp);
        let rz = Matrix3::new(cn, -sn, 0.0, sn, cn, 0.0, 0.0, 0.0, 1.0);
        let rx = Matrix3::new(1.0, 0.0, 0.0, 0.0, ct, -st, 0.0, st, ct);
        let ry = Matrix3::new(cg, 0.0, sg, 0.0, 1.0, 0.0, -sg, 0.0, cg);
        Kinematics { heading: psi, pitch: theta, roll: gamma, vel, vel_dot, w_nb_b, c_bn: rz * rx * ry }
    }

    /// If every channel holds still at `t` and the turn rate there is 0, the time until which
    /// they do: [`Profile::kinematics`] is then the same bits over [t, that time). (A still
    /// rate channel's integral is `c + 0·(t − t₁)`, the same for every t; a non-zero rate turns
    /// the heading.)
    fn still_until(&self, t: f64) -> Option<f64> {
        let r = self.rate.holds_until(t)?;
        if self.rate.eval(t).0 != 0.0 {
            return None;
        }
        Some(r.min(self.speed.holds_until(t)?).min(self.vert.holds_until(t)?))
    }
}

/// One segment of a scenario's trajectory.
#[derive(Debug, Clone, Deserialize)]
#[serde(tag = "type", rename_all = "kebab-case", deny_unknown_fields)]
pub enum Segment {
    /// Constant speed and heading, level.
    Straight {
        /// How long.
        duration: Qty<Time>,
    },
    /// Turn by `angle` (clockwise positive) at `rate`: the rate ramps up over the ramp time,
    /// holds, and ramps down, so the heading changes by exactly `angle` in |angle|/rate + ramp.
    Turn {
        /// Heading change, clockwise positive.
        angle: Qty<Angle>,
        /// Plateau turn rate (positive).
        rate: Qty<AngularRate>,
    },
    /// Change horizontal speed to `to` over `duration`.
    Speed {
        /// The new speed.
        to: Qty<Velocity>,
        /// How long the change takes.
        duration: Qty<Time>,
    },
    /// Change depth to `to` (positive down) over `duration`, pitching along the path.
    Depth {
        /// The new depth, positive down.
        to: Qty<Length>,
        /// How long the change takes.
        duration: Qty<Time>,
    },
    /// Keep every channel as it is (a stationary vehicle stays stationary).
    Hold {
        /// How long.
        duration: Qty<Time>,
    },
}

/// Named trajectories built from segments.
#[derive(Debug, Clone, Deserialize)]
#[serde(tag = "name", rename_all = "kebab-case", deny_unknown_fields)]
pub enum Preset {
    /// The seed's run: constant speed and heading for `duration`.
    SeedStraight {
        /// How long.
        duration: Qty<Time>,
    },
    /// Parallel survey lines joined by two 90° turns and a cross leg.
    Lawnmower {
        /// Number of survey lines.
        lines: u32,
        /// Length of each line.
        line_length: Qty<Length>,
        /// Distance between neighbouring lines.
        spacing: Qty<Length>,
        /// Rate of the 90° turns.
        turn_rate: Qty<AngularRate>,
    },
    /// Dive at the start speed, transit, survey lines, climb back.
    DiveTransitSurvey {
        /// Depth of the transit and the survey, positive down.
        dive_depth: Qty<Length>,
        /// Peak vertical speed of the dive and the climb.
        vertical_speed: Qty<Velocity>,
        /// Length of the transit leg.
        transit_length: Qty<Length>,
        /// Number of survey lines.
        lines: u32,
        /// Length of each line.
        line_length: Qty<Length>,
        /// Distance between neighbouring lines.
        spacing: Qty<Length>,
        /// Rate of the 90° turns.
        turn_rate: Qty<AngularRate>,
    },
}

fn default_true() -> bool {
    true
}
fn default_ramp() -> Qty<Time> {
    Qty::new(10.0)
}
fn zero_len() -> Qty<Length> {
    Qty::new(0.0)
}

/// The `[trajectory]` table of a scenario file.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrajectorySpec {
    /// Start latitude.
    pub latitude: Qty<Angle>,
    /// Start longitude.
    pub longitude: Qty<Angle>,
    /// Start depth, positive down.
    #[serde(default = "zero_len")]
    pub depth: Qty<Length>,
    /// Start heading (clockwise from North).
    pub heading: Qty<Angle>,
    /// Start horizontal speed.
    pub speed: Qty<Velocity>,
    /// Bank in turns so that there is no lateral specific force (default true).
    #[serde(default = "default_true")]
    pub coordinated_turns: bool,
    /// Duration of every smooth transition (turn-rate ramps).
    #[serde(default = "default_ramp")]
    pub ramp: Qty<Time>,
    /// A named trajectory.
    pub preset: Option<Preset>,
    #[serde(default, rename = "segment")]
    /// Explicit segments (`[[trajectory.segment]]`).
    pub segments: Vec<Segment>,
}

fn lawnmower_segments(
    out: &mut Vec<Segment>,
    speed: f64,
    lines: u32,
    line_length: f64,
    spacing: f64,
    turn_rate: f64,
    ramp: f64,
) -> Result<()> {
    if lines == 0 {
        invalid!("trajectory.preset.lines", "`trajectory.preset.lines` must be at least 1");
    }
    if speed <= 0.0 {
        invalid!("trajectory.speed", "the lawnmower preset needs a positive `trajectory.speed`");
    }
    if turn_rate <= 0.0 {
        invalid!("trajectory.preset.turn_rate", "`trajectory.preset.turn_rate` must be positive, got {turn_rate} rad/s");
    }
    if line_length <= 0.0 {
        invalid!("trajectory.preset.line_length", "`trajectory.preset.line_length` must be positive");
    }
    // A 90° turn at rate r displaces the path laterally by about s/r; the cross leg makes up
    // the rest of the spacing.
    let radius = speed / turn_rate;
    let cross = spacing - 2.0 * radius;
    if cross < 0.0 {
        invalid!(
            "trajectory.preset.spacing",
            "`trajectory.preset.spacing` ({spacing:.1} m) is less than the turn diameter 2·speed/turn_rate = {:.1} m",
            2.0 * radius);
    }
    let q = std::f64::consts::FRAC_PI_2;
    if q / turn_rate < ramp {
        invalid!("trajectory.preset.turn_rate", "a 90° turn at `trajectory.preset.turn_rate` is shorter than `trajectory.ramp`");
    }
    for i in 0..lines {
        out.push(Segment::Straight { duration: Qty::new(line_length / speed) });
        if i + 1 < lines {
            let sign = if i % 2 == 0 { 1.0 } else { -1.0 };
            out.push(Segment::Turn { angle: Qty::new(sign * q), rate: Qty::new(turn_rate) });
            if cross > 0.0 {
                out.push(Segment::Straight { duration: Qty::new(cross / speed) });
            }
            out.push(Segment::Turn { angle: Qty::new(sign * q), rate: Qty::new(turn_rate) });
        }
    }
    Ok(())
}

impl TrajectorySpec {
    /// The segment list: the preset's expansion, or the explicit segments.
    pub fn expand(&self) -> Result<Vec<Segment>> {
        let ramp = self.ramp.si;
        let s = self.speed.si;
        let mut out = Vec::new();
        match (&self.preset, self.segments.is_empty()) {
            (Some(_), false) => invalid!("trajectory.preset", "give either `trajectory.preset` or `[[trajectory.segment]]`s, not both"),
            (None, true) => invalid!("trajectory", "`trajectory` needs a `preset` table or at least one `[[trajectory.segment]]`"),
            (None, false) => out = self.segments.clone(),
            (Some(Preset::SeedStraight { duration }), true) => out.push(Segment::Straight { duration: *duration }),
            (Some(Preset::Lawnmower { lines, line_length, spacing, turn_rate }), true) => {
                lawnmower_segments(&mut out, s, *lines, line_length.si, spacing.si, turn_rate.si, ramp)?
            }
            (
                Some(Preset::DiveTransitSurvey {
                    dive_depth,
                    vertical_speed,
                    transit_length,
                    lines,
                    line_length,
                    spacing,
                    turn_rate,
                }),
                true,
            ) => {
                if vertical_speed.si <= 0.0 {
                    invalid!("trajectory.preset.vertical_speed", "`trajectory.preset.vertical_speed` must be positive");
                }
                if transit_length.si <= 0.0 || s <= 0.0 {
                    invalid!("trajectory.preset.transit_length", "`trajectory.preset.transit_length` and `trajectory.speed` must be positive");
                }
                let dz = (dive_depth.si - self.depth.si).abs();
                // The depth segment's peak vertical speed is 2Δd/T (Segment::Depth).
                let t_dive = (2.0 * dz / vertical_speed.si).max(ramp);
                out.push(Segment::Depth { to: *dive_depth, duration: Qty::new(t_dive) });
                out.push(Segment::Straight { duration: Qty::new(transit_length.si / s) });
                lawnmower_segments(&mut out, s, *lines, line_length.si, spacing.si, turn_rate.si, ramp)?;
                out.push(Segment::Depth { to: self.depth, duration: Qty::new(t_dive) });
            }
        }
        Ok(out)
    }

    /// Build the motion profile, validating every segment.
    pub fn profile(&self, earth: &dyn EarthModel) -> Result<Profile> {
        self.profile_with_surfacings(earth, None)
    }

    /// Build the motion profile with scheduled surfacings (module docs, "Surfacing"): the
    /// vertical channel alone gets the climbs and dives, so the horizontal path is unchanged.
    pub fn profile_with_surfacings(&self, earth: &dyn EarthModel, surfacing: Option<&Surfacing>) -> Result<Profile> {
        let lat = self.latitude.si;
        if !(lat.abs() <= 85f64.to_radians()) {
            invalid!("trajectory.latitude", "`trajectory.latitude` must be within ±85° (the ENU mechanization is singular at the poles)");
        }
        if self.speed.si < 0.0 {
            invalid!("trajectory.speed", "`trajectory.speed` must not be negative");
        }
        if self.depth.si < 0.0 {
            invalid!("trajectory.depth", "`trajectory.depth` is a depth, positive down; it must not be negative");
        }
        let ramp = self.ramp.si;
        if !(ramp > 0.0) {
            invalid!("trajectory.ramp", "`trajectory.ramp` must be positive");
        }
        let segs = self.expand()?;
        let mut speed = Channel::new(self.speed.si);
        let mut rate = Channel::new(0.0);
        let mut vert = Channel::new(0.0);
        let mut t = 0.0;
        let mut depth = self.depth.si;
        // Vertical moves (start, duration, peak w), pushed onto the channel in time order at
        // the end (with the surfacings among them).
        let mut moves: Vec<(f64, f64, f64)> = Vec::new();
        for (i, seg) in segs.iter().enumerate() {
            let n = i + 1;
            let positive = |name: &str, v: f64| -> Result<()> {
                if !(v > 0.0) {
                    invalid!("trajectory.segment", "`trajectory.segment` {n}: `{name}` must be positive, got {v} (SI)");
                }
                Ok(())
            };
            match seg {
                Segment::Straight { duration } | Segment::Hold { duration } => {
                    positive("duration", duration.si)?;
                    t += duration.si;
                }
                Segment::Turn { angle, rate: r } => {
                    positive("rate", r.si)?;
                    if angle.si == 0.0 {
                        invalid!("trajectory.segment", "`trajectory.segment` {n}: a turn needs a non-zero `angle`");
                    }
                    let plateau = angle.si.abs() / r.si - ramp;
                    if plateau < 0.0 {
                        invalid!(
                            "trajectory.segment",
                            "`trajectory.segment` {n}: a turn of {:.2}° at {:.3}°/s is shorter than `trajectory.ramp` ({ramp} s)",
                            angle.si.to_degrees(),
                            r.si.to_degrees());
                    }
                    let signed = r.si * angle.si.signum();
                    rate.push(t, t + ramp, signed);
                    rate.push(t + ramp + plateau, t + 2.0 * ramp + plateau, 0.0);
                    t += 2.0 * ramp + plateau;
                }
                Segment::Speed { to, duration } => {
                    positive("duration", duration.si)?;
                    if to.si < 0.0 {
                        invalid!("trajectory.segment", "`trajectory.segment` {n}: speed `to` must not be negative");
                    }
                    speed.push(t, t + duration.si, to.si);
                    t += duration.si;
                }
                Segment::Depth { to, duration } => {
                    positive("duration", duration.si)?;
                    if to.si < 0.0 {
                        invalid!("trajectory.segment", "`trajectory.segment` {n}: depth `to` is positive down and must not be negative");
                    }
                    if speed.last() < 0.3 {
                        invalid!("trajectory.segment", "`trajectory.segment` {n}: a depth change pitches along the path and needs a speed of at least 0.3 m/s");
                    }
                    // w rises by a smoothstep to w_peak over T/2 and falls back over T/2; each
                    // half integrates to w_peak·T/4, so w_peak = −2Δd/T gives exactly −Δd (up +).
                    let dz = to.si - depth;
                    let tt = duration.si;
                    let peak = 2.0 * dz.abs() / tt;
                    if peak > 0.5 * speed.last() {
                        invalid!("trajectory.segment", "`trajectory.segment` {n}: depth change too steep (peak vertical speed {peak:.2} m/s exceeds half the speed)");
                    }
                    moves.push((t, tt, -2.0 * dz / tt));
                    depth = to.si;
                    t += tt;
                }
            }
        }
        if let Some(sf) = surfacing {
            self.add_surfacings(sf, &speed, &mut moves, t)?;
        }
        for (t0, tt, w) in moves {
            vert.push(t0, t0 + 0.5 * tt, w);
            vert.push(t0 + 0.5 * tt, t0 + tt, 0.0);
        }
        Ok(Profile {
            speed,
            rate,
            vert,
            heading0: self.heading.si,
            coordinated: self.coordinated_turns,
            g_bank: earth.gravity(lat, -self.depth.si),
            duration: t,
        })
    }
}

/// Scheduled surfacings (module docs, "Surfacing").
#[derive(Debug, Clone, Copy)]
pub struct Surfacing<'a> {
    /// Times the climbs start, s (increasing).
    pub at: &'a [f64],
    /// Time at the surface, s.
    pub duration: f64,
    /// Peak vertical speed, m/s.
    pub vertical_speed: f64,
}

impl TrajectorySpec {
    /// Insert each surfacing (climb, stay, dive back) among the depth segments' moves; none may
    /// overlap another or end after the trajectory (`end`).
    fn add_surfacings(&self, sf: &Surfacing, speed: &Channel, moves: &mut Vec<(f64, f64, f64)>, end: f64) -> Result<()> {
        let key = "gps.surface_at";
        for (i, &t0) in sf.at.iter().enumerate() {
            // Depth at t0: the start depth moved by every depth segment that ended before it.
            let mut depth = self.depth.si;
            for &(a, tt, w) in moves.iter() {
                if a + tt <= t0 {
                    depth -= 0.5 * w * tt;
                }
            }
            if depth <= 0.0 {
                invalid!(key, "`{key}` entry {}: the vehicle is already at the surface at {t0} s", i + 1);
            }
            let tt = (2.0 * depth / sf.vertical_speed).max(self.ramp.si);
            let t_end = t0 + 2.0 * tt + sf.duration;
            if t_end > end {
                invalid!(key, "`{key}` entry {}: the surfacing ({t0} … {t_end:.0} s) ends after the trajectory ({end:.0} s)", i + 1);
            }
            if moves.iter().any(|&(a, d, _)| a < t_end && t0 < a + d) {
                invalid!(key, "`{key}` entry {}: the surfacing ({t0} … {t_end:.0} s) overlaps a depth change or another surfacing", i + 1);
            }
            let s = speed.eval(t0).0.min(speed.eval(t_end).0);
            if 2.0 * depth / tt > 0.5 * s {
                invalid!(
                    key,
                    "`{key}` entry {}: climbing {depth:.0} m at {:.2} m/s peak exceeds half the speed ({s:.2} m/s); lower `gps.vertical_speed`",
                    i + 1,
                    2.0 * depth / tt);
            }
            moves.push((t0, tt, 2.0 * depth / tt));
            moves.push((t0 + tt + sf.duration, tt, -2.0 * depth / tt));
            moves.sort_by(|a, b| a.0.total_cmp(&b.0));
        }
        Ok(())
    }
}

/// The truth at one record time.
#[derive(Debug, Clone, Copy)]
pub struct TruthRecord {
    /// Time, s.
    pub t: f64,
    /// The true navigation state.
    pub nav: NavState,
    /// Heading, rad.
    pub heading: f64,
    /// Pitch, rad.
    pub pitch: f64,
    /// Roll, rad.
    pub roll: f64,
    /// Instantaneous ω_ib^b, for the DVL lever arm.
    pub w_ib_b: Vector3<f64>,
    /// Path length so far, m.
    pub distance: f64,
}

/// A generated truth: IMU increments at every sample, the state at every `record_every`-th.
#[derive(Debug, Clone)]
pub struct Truth {
    /// IMU sample interval, s.
    pub dt: f64,
    /// The error-free IMU increments of every sample.
    pub imu: Vec<ImuSample>,
    /// A record every this many samples.
    pub record_every: usize,
    /// The recorded truth.
    pub records: Vec<TruthRecord>,
}

impl Truth {
    /// Duration, s.
    pub fn duration(&self) -> f64 {
        self.imu.len() as f64 * self.dt
    }
    /// Distance travelled, m.
    pub fn distance(&self) -> f64 {
        self.records.last().map(|r| r.distance).unwrap_or(0.0)
    }
}

fn sensed(earth: &dyn EarthModel, k: &Kinematics, lat: f64, lon: f64, h: f64) -> (Vector3<f64>, Vector3<f64>) {
    let s = NavState { lat, lon, h, vel: k.vel, c_bn: k.c_bn };
    let c_nb = k.c_bn.transpose();
    let w_in = earth_rate_n(earth, lat) + transport_rate_n(earth, lat, h, &k.vel);
    let w_ib = k.w_nb_b + c_nb * w_in;
    let f_b = c_nb * specific_force_n(earth, &s, &k.vel_dot);
    (w_ib, f_b)
}

/// The truth as a generator: the IMU increments of one sample after another, and the state
/// at the end of each, computed from the profile as they are consumed (nothing stored), so
/// that memory does not depend on the mission's length. [`generate`] collects the same
/// numbers into a [`Truth`]: the arithmetic is this one, in the same order, bit for bit.
#[derive(Clone)]
pub struct TruthGen<'a> {
    earth: &'a dyn EarthModel,
    profile: &'a Profile,
    dt: f64,
    /// Samples generated so far.
    i: usize,
    lat: f64,
    lon: f64,
    h: f64,
    dist: f64,
    /// The motion of a node where every channel held still and the turn rate was 0, and the
    /// time span [from, until) over which it is the same bits ([`Profile::still_until`]).
    still: Option<(f64, f64, NodeMotion)>,
    /// The Earth as one of the crate's own models, for the monomorphic path.
    known: Option<KnownEarth>,
}

/// What a quadrature node needs of the kinematics.
#[derive(Clone, Copy)]
struct NodeMotion {
    vel: Vector3<f64>,
    vel_dot: Vector3<f64>,
    w_nb_b: Vector3<f64>,
    c_nb: Matrix3<f64>,
    speed: f64,
}

/// Gauss–Legendre 3-point nodes and weights on [0, 1].
#[inline]
fn gauss3() -> ([f64; 3], [f64; 3]) {
    let r = (0.6f64).sqrt();
    ([0.5 * (1.0 - r), 0.5, 0.5 * (1.0 + r)], [5.0 / 18.0, 8.0 / 18.0, 5.0 / 18.0])
}

impl<'a> TruthGen<'a> {
    /// A generator starting at t = 0 at (`lat0`, `lon0`), depth `depth0` (positive down),
    /// sample interval `dt`.
    pub fn new(earth: &'a dyn EarthModel, profile: &'a Profile, lat0: f64, lon0: f64, depth0: f64, dt: f64) -> Self {
        TruthGen { earth, profile, dt, i: 0, lat: lat0, lon: lon0, h: -depth0, dist: 0.0, still: None, known: earth.known() }
    }

    /// Samples generated so far (the state is that at `samples() · dt`).
    pub fn samples(&self) -> usize {
        self.i
    }

    /// The truth now (at the end of the last sample generated).
    pub fn record(&self) -> TruthRecord {
        let t = if self.i == 0 { 0.0 } else { self.i as f64 * self.dt };
        let k = self.profile.kinematics(t);
        let (w_ib, _) = sensed(self.earth, &k, self.lat, self.lon, self.h);
        TruthRecord {
            t,
            nav: NavState { lat: self.lat, lon: self.lon, h: self.h, vel: k.vel, c_bn: k.c_bn },
            heading: k.heading,
            pitch: k.pitch,
            roll: k.roll,
            w_ib_b: w_ib,
            distance: self.dist,
        }
    }

    /// The node motion at `t`: the kept one while the channels hold still (straight legs at
    /// constant speed and depth: the same bits as evaluating it again), else evaluated.
    #[inline]
    fn motion(&mut self, t: f64) -> NodeMotion {
        if let Some((from, until, m)) = self.still {
            if t >= from && t < until {
                return m;
            }
        }
        let k = self.profile.kinematics(t);
        let m = NodeMotion { vel: k.vel, vel_dot: k.vel_dot, w_nb_b: k.w_nb_b, c_nb: k.c_bn.transpose(), speed: k.vel.norm() };
        self.still = self.profile.still_until(t).map(|until| (t, until, m));
        m
    }

    /// The error-free increments of the next sample, advancing the position.
    ///
    /// Cost: the sample's start takes one sin_cos(L) and R_M, R_N from its sine
    /// (crate::earth::EarthModel::radii_gravity); each node's sin L and cos L follow from
    /// them by crate::earth::sin_cos_near (the node is ~1e-9 rad away: exact to rounding),
    /// tan L as their quotient, and its R_M, R_N, g again from sin L; the kinematics are
    /// reused while the channels hold still ([`Profile::kinematics`] is a pure function of
    /// their values). Outside turns and depth changes a sample takes one transcendental.
    /// The crate's own Earth models ([`EarthModel::known`]) run monomorphic, their terms
    /// inlined; any other through the trait object, with the same arithmetic.
    #[inline]
    pub fn next_sample(&mut self) -> ImuSample {
        match self.known {
            Some(KnownEarth::Sphere(e)) => self.sample_in(&e),
            Some(KnownEarth::Wgs84) => self.sample_in(&Wgs84),
            None => {
                let earth = self.earth;
                self.sample_in(earth)
            }
        }
    }

    /// [`TruthGen::next_sample`] on the Earth `earth` (the generator's own, as a concrete type
    /// or the trait object). When the kept motion covers all three nodes, they read it in
    /// place and its v_N/(R_M + h), v_D of the node's first-order position are taken once:
    /// the same operands, so the same bits as node by node.
    #[inline(always)]
    fn sample_in<E: EarthModel + ?Sized>(&mut self, earth: &E) -> ImuSample {
        let (nodes, weights) = gauss3();
        let dt = self.dt;
        let (lat, h) = (self.lat, self.h);
        let t0 = self.i as f64 * dt;
        let mut acc = NodeSums { dth: Vector3::zeros(), dv: Vector3::zeros(), dpos: Vector3::zeros(), dist: self.dist };
        // The radii at the sample's start, shared by its three nodes.
        let (s0, c0) = lat.sin_cos();
        let rm0 = earth.radii_gravity(s0, h).0 + h;
        let start = SampleStart { lat, h, s0, c0, rate: earth.rate(), dt };
        let taus = [nodes[0] * dt, nodes[1] * dt, nodes[2] * dt];
        // The node times t0 + τ increase with τ (a rounded sum is monotone in each operand),
        // so the first at or past `from` and the last before `until` put all three in the span.
        let kept = match &self.still {
            Some((from, until, m)) if t0 + taus[0] >= *from && t0 + taus[2] < *until => Some(m),
            _ => None,
        };
        if let Some(k) = kept {
            let pr0 = (k.vel.y / rm0, k.vel.z);
            node(earth, &start, k, pr0, taus[0], weights[0], &mut acc);
            node(earth, &start, k, pr0, taus[1], weights[1], &mut acc);
            node(earth, &start, k, pr0, taus[2], weights[2], &mut acc);
        } else {
            for (tau, w) in taus.into_iter().zip(weights) {
                let k = self.motion(t0 + tau);
                let pr0 = (k.vel.y / rm0, k.vel.z);
                node(earth, &start, &k, pr0, tau, w, &mut acc);
            }
        }
        self.dist = acc.dist;
        self.lat += acc.dpos.x;
        self.lon += acc.dpos.y;
        self.h += acc.dpos.z;
        self.i += 1;
        ImuSample { dtheta: acc.dth, dv: acc.dv }
    }
}

/// What a sample's three nodes share: its start's latitude, height, sin L, cos L, the Earth
/// rate and the interval.
struct SampleStart {
    lat: f64,
    h: f64,
    s0: f64,
    c0: f64,
    rate: f64,
    dt: f64,
}

/// A sample's weighted sums over its nodes so far.
struct NodeSums {
    dth: Vector3<f64>,
    dv: Vector3<f64>,
    dpos: Vector3<f64>,
    dist: f64,
}

/// One quadrature node at `tau` into the sample, weight `w`, its motion `k` and its
/// first-order position's (v_N/(R_M + h), v_D) at the sample's start `pr0`, added to `acc`.
#[inline(always)]
fn node<E: EarthModel + ?Sized>(earth: &E, s: &SampleStart, k: &NodeMotion, pr0: (f64, f64), tau: f64, w: f64, acc: &mut NodeSums) {
    let v = &k.vel;
    let dt = s.dt;
    // Position at the node to first order: its O(a·dt²) error (≈1e-5 m) changes the
    // Earth-dependent terms by ~1e-12 relative, far below anything measured.
    let (ln, hn) = (s.lat + pr0.0 * tau, s.h + pr0.1 * tau);
    let (sin_l, cos_l) = crate::earth::sin_cos_near(s.s0, s.c0, s.lat, ln);
    let (rm, rn, g) = earth.radii_gravity(sin_l, hn);
    let (rm, rn) = (rm + hn, rn + hn);
    let rate = s.rate;
    let w_ie = Vector3::new(0.0, rate * cos_l, rate * sin_l);
    let w_en = Vector3::new(-v.y / rm, v.x / rn, v.x * (sin_l / cos_l) / rn);
    let w_ib = k.w_nb_b + k.c_nb * (w_ie + w_en);
    let g_n = Vector3::new(0.0, 0.0, -g);
    let f_b = k.c_nb * (k.vel_dot + (2.0 * w_ie + w_en).cross(v) - g_n);
    acc.dth += w * dt * w_ib;
    acc.dv += w * dt * f_b;
    // v_N/(R_M + h) is −w_en.x: (−a)/b and −(a/b) are the same bits.
    acc.dpos += w * dt * Vector3::new(-w_en.x, v.x / (rn * cos_l), v.z);
    acc.dist += w * dt * k.speed;
}

impl Iterator for TruthGen<'_> {
    type Item = ImuSample;
    fn next(&mut self) -> Option<ImuSample> {
        Some(self.next_sample())
    }
}

/// Where a run reads its truth from, one sample after another: a stored [`Truth`] (shared by
/// the runs of a Monte Carlo, 48 bytes a sample) or a [`StreamedTruth`] (generated again by
/// each run as it is consumed, memory independent of the mission's length). Both give the
/// same numbers bit for bit.
pub trait TruthSource: Sync {
    /// IMU sample interval, s.
    fn dt(&self) -> f64;
    /// A reader at t = 0.
    fn cursor(&self) -> TruthCursor<'_>;
}

/// A reader of a [`TruthSource`], at the end of the samples it has given.
#[derive(Clone)]
pub enum TruthCursor<'a> {
    /// Reading a stored truth: `j` samples given.
    Stored {
        /// The truth.
        truth: &'a Truth,
        /// Samples given.
        j: usize,
    },
    /// Generating the truth as it is read.
    Live(TruthGen<'a>),
}

impl TruthCursor<'_> {
    /// The next sample's error-free increments.
    #[inline]
    pub fn next_imu(&mut self) -> ImuSample {
        match self {
            TruthCursor::Stored { truth, j } => {
                let s = truth.imu[*j];
                *j += 1;
                s
            }
            TruthCursor::Live(g) => g.next_sample(),
        }
    }

    /// The truth now. A stored truth holds a record every `record_every` samples only: the
    /// samples given must be a multiple of it.
    pub fn record(&self) -> TruthRecord {
        match self {
            TruthCursor::Stored { truth, j } => {
                debug_assert_eq!(*j % truth.record_every, 0, "no truth record at sample {j}");
                truth.records[*j / truth.record_every]
            }
            TruthCursor::Live(g) => g.record(),
        }
    }

    /// Samples given so far.
    pub fn samples(&self) -> usize {
        match self {
            TruthCursor::Stored { j, .. } => *j,
            TruthCursor::Live(g) => g.samples(),
        }
    }
}

/// The truth generated ahead of its reader on a second thread: while one core runs the
/// navigator on sample j, the other generates the samples after it, in blocks. A study of
/// one run (or fewer runs than threads) otherwise leaves a core idle, and the truth generator
/// is about a third of a run's work (docs/performance.md, "One run on two cores").
///
/// The producer is a [`TruthCursor`] of the same source, read in the same order, so the
/// samples and records are the same bits as reading the cursor directly (tested); only where
/// the arithmetic runs changes. Memory: at most four blocks of [`Prefetch::BLOCK`] samples
/// and their records, recycled (no allocation once the first four exist), whatever the
/// mission's length. As with a stored truth, [`Prefetch::record`] is available after a
/// multiple of `every` samples only (the scenario's record interval).
pub struct Prefetch {
    rx: std::sync::mpsc::Receiver<TruthBlock>,
    back: std::sync::mpsc::Sender<TruthBlock>,
    cur: TruthBlock,
    pos: usize,
    every: usize,
    r0: TruthRecord,
}

/// A block of prefetched truth: samples `start + 1 …= start + imu.len()` (1-based counts of
/// samples given), and the record after every `every`-th.
struct TruthBlock {
    start: usize,
    imu: Vec<ImuSample>,
    records: Vec<TruthRecord>,
}

impl Prefetch {
    /// Samples a block (rounded up to a multiple of the record interval).
    pub const BLOCK: usize = 4096;

    /// Start generating the first `samples` samples of `truth` on a thread of `scope`, with a
    /// record after every `every`-th (`every` ≥ 1 must divide `samples`, and, for a stored
    /// truth, be a multiple of its record interval). The thread ends when it has given them
    /// all or when the reader is dropped.
    pub fn spawn<'scope, 'env>(scope: &'scope std::thread::Scope<'scope, 'env>, truth: &'env dyn TruthSource, samples: usize, every: usize) -> Prefetch {
        let every = every.max(1);
        let block = Self::BLOCK.div_ceil(every) * every;
        let (tx, rx) = std::sync::mpsc::sync_channel::<TruthBlock>(2);
        let (back, back_rx) = std::sync::mpsc::channel::<TruthBlock>();
        let r0 = truth.cursor().record();
        scope.spawn(move || {
            let mut c = truth.cursor();
            let mut given = 0usize;
            while given < samples {
                let mut b = back_rx.try_recv().unwrap_or_else(|_| TruthBlock { start: 0, imu: Vec::with_capacity(block), records: Vec::with_capacity(block / every) });
                b.start = given;
                b.imu.clear();
                b.records.clear();
                for _ in 0..block.min(samples - given) {
                    b.imu.push(c.next_imu());
                    given += 1;
                    if given % every == 0 {
                        b.records.push(c.record());
                    }
                }
                if tx.send(b).is_err() {
                    return;
                }
            }
        });
        Prefetch { rx, back, cur: TruthBlock { start: 0, imu: Vec::new(), records: Vec::new() }, pos: 0, every, r0 }
    }

    /// The next sample's error-free increments. Reading past the `samples` the producer was
    /// given is a caller's error (it panics: nothing is left to read).
    #[inline]
    pub fn next_imu(&mut self) -> ImuSample {
        if self.pos == self.cur.imu.len() {
            let next = self.rx.recv().expect("Prefetch: read past the samples it was spawned for");
            let done = std::mem::replace(&mut self.cur, next);
            // The producer may have finished: then the buffer is simply dropped.
            let _ = self.back.send(done);
            self.pos = 0;
        }
        let s = self.cur.imu[self.pos];
        self.pos += 1;
        s
    }

    /// The truth now; after a multiple of `every` samples only (see the type's docs).
    pub fn record(&self) -> TruthRecord {
        let n = self.samples();
        if n == 0 {
            return self.r0;
        }
        debug_assert_eq!(n % self.every, 0, "no prefetched truth record at sample {n}");
        self.cur.records[self.pos / self.every - 1]
    }

    /// Samples given so far.
    pub fn samples(&self) -> usize {
        self.cur.start + self.pos
    }
}

impl TruthSource for Truth {
    fn dt(&self) -> f64 {
        self.dt
    }
    fn cursor(&self) -> TruthCursor<'_> {
        TruthCursor::Stored { truth: self, j: 0 }
    }
}

/// A truth generated as it is consumed ([`TruthGen`]): the profile and the start, nothing more.
#[derive(Debug, Clone)]
pub struct StreamedTruth {
    /// The Earth model.
    pub earth: std::sync::Arc<dyn EarthModel>,
    /// The motion profile.
    pub profile: Profile,
    /// Start latitude, longitude, rad; depth, m (positive down).
    pub start: (f64, f64, f64),
    /// IMU sample interval, s.
    pub dt: f64,
}

impl TruthSource for StreamedTruth {
    fn dt(&self) -> f64 {
        self.dt
    }
    fn cursor(&self) -> TruthCursor<'_> {
        let (lat, lon, depth) = self.start;
        TruthCursor::Live(TruthGen::new(self.earth.as_ref(), &self.profile, lat, lon, depth, self.dt))
    }
}

/// Generate the truth at IMU interval `dt` for `samples` samples, recording every
/// `record_every` samples (record 0 is t = 0): [`TruthGen`]'s numbers, stored.
#[allow(clippy::too_many_arguments)]
pub fn generate(
    earth: &dyn EarthModel,
    profile: &Profile,
    lat0: f64,
    lon0: f64,
    depth0: f64,
    dt: f64,
    samples: usize,
    record_every: usize,
) -> Truth {
    let mut g = TruthGen::new(earth, profile, lat0, lon0, depth0, dt);
    let mut imu = Vec::with_capacity(samples);
    let mut records = Vec::with_capacity(samples / record_every.max(1) + 1);
    records.push(g.record());
    for i in 0..samples {
        imu.push(g.next_sample());
        if (i + 1) % record_every == 0 {
            records.push(g.record());
        }
    }
    Truth { dt, imu, record_every, records }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::earth::SphericalEarth;

    fn spec(segments: &str) -> TrajectorySpec {
        let text = format!(
            "latitude = \"25 deg\"\nlongitude = \"120 deg\"\nheading = \"30 deg\"\nspeed = \"2 m/s\"\ndepth = \"50 m\"\n{segments}"
        );
        toml::from_str(&text).unwrap()
    }

    #[test]
    fn body_rate_is_the_derivative_of_the_attitude() {
        let s = spec(
            "[[segment]]\ntype = \"turn\"\nangle = \"120 deg\"\nrate = \"3 deg/s\"\n\
             [[segment]]\ntype = \"speed\"\nto = \"3 m/s\"\nduration = \"30 s\"\n\
             [[segment]]\ntype = \"depth\"\nto = \"80 m\"\nduration = \"100 s\"\n",
        );
        let p = s.profile(&SphericalEarth::SEED).unwrap();
        for &t in &[3.0, 9.5, 25.0, 47.0, 60.0, 100.0, 130.0, 175.0] {
            let k = p.kinematics(t);
            let e = 1e-5;
            let (a, b) = (p.kinematics(t - e), p.kinematics(t + e));
            // Ċ_b^n = C_b^n [ω_nb^b ×].
            let c_dot = (b.c_bn - a.c_bn) / (2.0 * e);
            let w = k.c_bn.transpose() * c_dot;
            let w_fd = Vector3::new(w[(2, 1)], w[(0, 2)], w[(1, 0)]);
            assert!((w_fd - k.w_nb_b).norm() < 1e-8, "t={t}: {w_fd:?} vs {:?}", k.w_nb_b);
            let v_fd = (b.vel - a.vel) / (2.0 * e);
            assert!((v_fd - k.vel_dot).norm() < 1e-7, "t={t}");
        }
        // The turn changes heading by exactly its angle, and the depth change reaches its target.
        let end = p.kinematics(p.duration);
        assert!(((end.heading - 30f64.to_radians()) - 120f64.to_radians()).abs() < 1e-12);
        assert!((p.duration - (120.0 / 3.0 + 10.0 + 30.0 + 100.0)).abs() < 1e-9);
    }

    #[test]
    fn depth_change_integrates_to_its_target_and_track_follows_speed() {
        let s = spec("[[segment]]\ntype = \"depth\"\nto = \"80 m\"\nduration = \"200 s\"\n[[segment]]\ntype = \"straight\"\nduration = \"100 s\"\n");
        let earth = SphericalEarth::SEED;
        let p = s.profile(&earth).unwrap();
        let dt = 0.01;
        let n = (p.duration / dt).round() as usize;
        let tr = generate(&earth, &p, 25f64.to_radians(), 2.0, 50.0, dt, n, 100);
        let last = tr.records.last().unwrap();
        assert!((last.nav.h + 80.0).abs() < 1e-9, "{}", last.nav.h);
        // Horizontal distance along a rhumb line at constant heading: 2 m/s × 300 s.
        let r = earth.radius;
        let dn = (last.nav.lat - 25f64.to_radians()) * (r - 65.0);
        assert!((dn - 600.0 * 30f64.to_radians().cos()).abs() < 0.01, "{dn}");
    }

    #[test]
    fn kept_motion_is_the_evaluated_motion_bit_for_bit() {
        // Oracle: Profile::kinematics evaluated afresh at every node time, through a hold, a
        // turn (rate ramps and plateau), a speed change, a depth change and straight legs.
        let s = spec(
            "[[segment]]\ntype = \"straight\"\nduration = \"20 s\"\n\
             [[segment]]\ntype = \"turn\"\nangle = \"-60 deg\"\nrate = \"3 deg/s\"\n\
             [[segment]]\ntype = \"straight\"\nduration = \"15 s\"\n\
             [[segment]]\ntype = \"speed\"\nto = \"3 m/s\"\nduration = \"30 s\"\n\
             [[segment]]\ntype = \"depth\"\nto = \"80 m\"\nduration = \"100 s\"\n\
             [[segment]]\ntype = \"straight\"\nduration = \"20 s\"\n",
        );
        let earth = SphericalEarth::SEED;
        let p = s.profile(&earth).unwrap();
        let mut g = TruthGen::new(&earth, &p, 0.4, 2.0, 50.0, 0.01);
        let (nodes, _) = gauss3();
        let (mut kept, mut n) = (0, 0);
        for i in 0..(p.duration / 0.01) as usize {
            for x in nodes {
                let t = i as f64 * 0.01 + x * 0.01;
                kept += usize::from(g.still.is_some_and(|(a, b, _)| t >= a && t < b));
                let m = g.motion(t);
                let k = p.kinematics(t);
                let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
                assert_eq!(bits(m.vel.as_slice()), bits(k.vel.as_slice()), "t = {t}");
                assert_eq!(bits(m.vel_dot.as_slice()), bits(k.vel_dot.as_slice()), "t = {t}");
                assert_eq!(bits(m.w_nb_b.as_slice()), bits(k.w_nb_b.as_slice()), "t = {t}");
                assert_eq!(bits(m.c_nb.as_slice()), bits(k.c_bn.transpose().as_slice()), "t = {t}");
                assert_eq!(m.speed.to_bits(), k.vel.norm().to_bits(), "t = {t}");
                n += 1;
            }
        }
        // The straight legs (55 s of 215 s) were served from the kept motion.
        assert!(kept > n / 5, "{kept} of {n}");
    }

    /// An Earth model the generator does not know ([`EarthModel::known`] is None): it runs
    /// through the trait object.
    #[derive(Debug)]
    struct Opaque<'a>(&'a dyn EarthModel);
    impl EarthModel for Opaque<'_> {
        fn meridian_radius(&self, lat: f64) -> f64 {
            self.0.meridian_radius(lat)
        }
        fn transverse_radius(&self, lat: f64) -> f64 {
            self.0.transverse_radius(lat)
        }
        fn gravity(&self, lat: f64, h: f64) -> f64 {
            self.0.gravity(lat, h)
        }
        fn rate(&self) -> f64 {
            self.0.rate()
        }
        fn radii_gravity(&self, sin_lat: f64, h: f64) -> (f64, f64, f64) {
            self.0.radii_gravity(sin_lat, h)
        }
    }

    #[test]
    fn monomorphic_truth_is_the_trait_objects_bit_for_bit() {
        // Oracle: the same generator over the model hidden behind a trait object, through a
        // hold, a turn, a speed change and a depth change, on both of the crate's Earths.
        let s = spec(
            "[[segment]]\ntype = \"straight\"\nduration = \"20 s\"\n\
             [[segment]]\ntype = \"turn\"\nangle = \"-60 deg\"\nrate = \"3 deg/s\"\n\
             [[segment]]\ntype = \"speed\"\nto = \"3 m/s\"\nduration = \"30 s\"\n\
             [[segment]]\ntype = \"depth\"\nto = \"80 m\"\nduration = \"40 s\"\n",
        );
        let (sphere, wgs) = (SphericalEarth::SEED, crate::earth::Wgs84);
        for earth in [&sphere as &dyn EarthModel, &wgs] {
            assert!(earth.known().is_some());
            let p = s.profile(earth).unwrap();
            let hidden = Opaque(earth);
            assert!(hidden.known().is_none());
            let (mut a, mut b) = (TruthGen::new(earth, &p, 0.4, 2.0, 50.0, 0.01), TruthGen::new(&hidden, &p, 0.4, 2.0, 50.0, 0.01));
            let bits = |v: &Vector3<f64>| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
            for i in 0..(p.duration / 0.01) as usize {
                let (x, y) = (a.next_sample(), b.next_sample());
                assert_eq!(bits(&x.dtheta), bits(&y.dtheta), "sample {i}");
                assert_eq!(bits(&x.dv), bits(&y.dv), "sample {i}");
                let (r, q) = (a.record(), b.record());
                assert_eq!([r.nav.lat, r.nav.lon, r.nav.h, r.distance].map(f64::to_bits), [q.nav.lat, q.nav.lon, q.nav.h, q.distance].map(f64::to_bits), "sample {i}");
            }
        }
    }

    /// The prefetched truth is the cursor's, sample for sample and record for record, for a
    /// streamed and a stored truth, with a record interval that does not divide the block (so
    /// blocks are rounded to it) and a sample count that is not a whole number of blocks; a
    /// reader dropped early ends its producer (the scope returns).
    #[test]
    fn prefetched_truth_is_the_cursors_bit_for_bit() {
        let s = spec(
            "[[segment]]\ntype = \"straight\"\nduration = \"30 s\"\n\
             [[segment]]\ntype = \"turn\"\nangle = \"45 deg\"\nrate = \"3 deg/s\"\n\
             [[segment]]\ntype = \"depth\"\nto = \"70 m\"\nduration = \"40 s\"\n",
        );
        let earth = crate::earth::Wgs84;
        let p = s.profile(&earth).unwrap();
        let dt = 0.01;
        let every = 7;
        let samples = ((p.duration / dt) as usize / every) * every;
        assert!(samples % Prefetch::BLOCK != 0 && Prefetch::BLOCK % every != 0 && samples > 2 * Prefetch::BLOCK);
        let streamed = StreamedTruth { earth: std::sync::Arc::new(earth), profile: p.clone(), start: (0.4, 2.0, 50.0), dt };
        let stored = generate(&earth, &p, 0.4, 2.0, 50.0, dt, samples, every);
        let rec_bits = |r: &TruthRecord| [r.t, r.nav.lat, r.nav.lon, r.nav.h, r.nav.vel.x, r.nav.c_bn[(0, 1)], r.heading, r.w_ib_b.z, r.distance].map(f64::to_bits);
        for source in [&streamed as &dyn TruthSource, &stored] {
            std::thread::scope(|sc| {
                let mut ahead = Prefetch::spawn(sc, source, samples, every);
                let mut direct = source.cursor();
                assert_eq!(rec_bits(&ahead.record()), rec_bits(&direct.record()));
                for i in 1..=samples {
                    let (a, d) = (ahead.next_imu(), direct.next_imu());
                    assert_eq!([a.dtheta.x, a.dtheta.y, a.dtheta.z, a.dv.x, a.dv.y, a.dv.z].map(f64::to_bits), [d.dtheta.x, d.dtheta.y, d.dtheta.z, d.dv.x, d.dv.y, d.dv.z].map(f64::to_bits), "sample {i}");
                    assert_eq!(ahead.samples(), i);
                    if i % every == 0 {
                        assert_eq!(rec_bits(&ahead.record()), rec_bits(&direct.record()), "record after sample {i}");
                    }
                }
            });
            // Dropped after a few samples: the producer, blocked on a full channel, ends.
            std::thread::scope(|sc| {
                let mut ahead = Prefetch::spawn(sc, source, samples, every);
                for _ in 0..10 {
                    ahead.next_imu();
                }
            });
        }
    }

    #[test]
    fn bad_segments_are_named() {
        let s = spec("[[segment]]\ntype = \"turn\"\nangle = \"5 deg\"\nrate = \"3 deg/s\"\n");
        let e = s.profile(&SphericalEarth::SEED).unwrap_err().to_string();
        assert!(e.contains("segment` 1") && e.contains("ramp"), "{e}");
        let s = spec("[[segment]]\ntype = \"turn\"\nangle = \"90 deg\"\nrate = \"-3 deg/s\"\n");
        let e = s.profile(&SphericalEarth::SEED).unwrap_err().to_string();
        assert!(e.contains("`rate` must be positive"), "{e}");
        let text = "latitude = \"25 deg\"\nlongitude = \"120 deg\"\nheading = \"0 deg\"\nspeed = \"2 m/s\"\n[[segment]]\ntype = \"straight\"\nduration = \"10 s\"\nspeed = \"3 m/s\"\n";
        let e = toml::from_str::<TrajectorySpec>(text).unwrap_err().to_string();
        assert!(e.contains("unknown field `speed`"), "{e}");
    }
}
