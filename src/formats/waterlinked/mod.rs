//! Water Linked DVL A50 / A125 JSON reports, as the DVL sends them on its TCP port 16171.
//!
//! Protocol followed: Water Linked "DVL protocol", JSON protocol `json_v3.1` (software 2.4–2.6;
//! `json_v3` reports, which lack only the trigger-ping and cycling commands, and `json_v3.x`
//! reports with extra keys such as `tracking_mode` are read the same way). One JSON object per
//! line (LF or CR LF):
//! - `"type": "velocity"`: `time` (ms since the previous velocity report), `vx`, `vy`, `vz`
//!   (m/s, DVL body frame: x forward, y right, z down), `fom` (m/s), `covariance` (3×3,
//!   (m/s)²), `altitude` (m), `velocity_valid`, `status`, `format`, `transducers[]` (`id`,
//!   `velocity`, `distance`, `rssi`, `nsd`, `beam_valid`), `time_of_validity` and
//!   `time_of_transmission` (Unix µs, from json_v3 on);
//! - `"type": "position_local"`: `ts` (Unix s), `x`, `y`, `z` (m, the DVL's own dead
//!   reckoning), `std` (m), `roll`, `pitch`, `yaw` (degrees; yaw is the heading), `status`,
//!   `format`.
//!
//! Command responses (`"type": "response"`) are recognised and counted, not used.
//!
//! This module decodes and validates one line at a time; [`LineError::reason`] is the short
//! category a summary counts, [`LineError::detail`] the message for a human. [`source`] turns
//! a stream of lines into dead-reckoned track rows.

pub mod event;
pub mod source;

use serde_json::{Map, Value};

/// Port of the DVL's JSON TCP server.
pub const DEFAULT_PORT: u16 = 16171;

/// One transducer (beam) of a velocity report.
#[derive(Debug, Clone, PartialEq)]
pub struct Transducer {
    /// Beam number.
    pub id: i64,
    /// Velocity along the beam, m/s.
    pub velocity: f64,
    /// Distance to the bottom along the beam, m.
    pub distance: f64,
    /// Received signal strength, dBm.
    pub rssi: f64,
    /// Noise spectral density, dBm.
    pub nsd: f64,
    /// Whether the beam has bottom lock.
    pub beam_valid: bool,
}

/// A velocity-and-transducer report.
#[derive(Debug, Clone, PartialEq)]
pub struct VelocityReport {
    /// Milliseconds since the previous velocity report.
    pub time_ms: f64,
    /// Velocity in the DVL frame (x forward, y right, z down), m/s.
    pub v: [f64; 3],
    /// Figure of merit: an estimate of the velocity's standard deviation, m/s.
    pub fom: f64,
    /// Covariance of the velocity, (m/s)², where given.
    pub covariance: Option<[[f64; 3]; 3]>,
    /// Altitude above the bottom, m.
    pub altitude: f64,
    /// Whether the velocity is valid (enough beams locked).
    pub velocity_valid: bool,
    /// Status: 0 normal, 1 operational issue.
    pub status: i64,
    /// Format of the report, e.g. `json_v3.1`.
    pub format: String,
    /// The transducers (beams).
    pub transducers: Vec<Transducer>,
    /// Centre of the ping, Unix µs (json_v3 and later).
    pub time_of_validity_us: Option<i64>,
    /// Transmission of the report, Unix µs (json_v3 and later).
    pub time_of_transmission_us: Option<i64>,
    /// Attitude in the report itself (degrees), where a firmware adds `roll`, `pitch`, `yaw`.
    pub attitude_deg: Option<[f64; 3]>,
}

/// A dead-reckoning (`position_local`) report.
#[derive(Debug, Clone, PartialEq)]
pub struct PositionReport {
    /// Unix time, s.
    pub ts: f64,
    /// Dead-reckoned position, x (forward at the reset), m.
    pub x: f64,
    /// Dead-reckoned position, y (right at the reset), m.
    pub y: f64,
    /// Dead-reckoned position, z (down), m.
    pub z: f64,
    /// Standard deviation of the position, m.
    pub std: f64,
    /// Roll, degrees.
    pub roll_deg: f64,
    /// Pitch, degrees.
    pub pitch_deg: f64,
    /// Yaw (heading), degrees.
    pub yaw_deg: f64,
    /// Status: 0 normal, 1 operational issue.
    pub status: i64,
    /// Format of the report, e.g. `json_v3.1`.
    pub format: String,
}

/// One decoded line.
#[derive(Debug, Clone, PartialEq)]
pub enum Report {
    /// A `velocity` report.
    Velocity(VelocityReport),
    /// A `position_local` report.
    Position(PositionReport),
    /// A reply to a command (`get_config`, …): valid, but carries no navigation data.
    Response,
}

/// Why a line was not decoded.
#[derive(Debug, Clone, PartialEq)]
pub struct LineError {
    /// The short category a summary counts.
    pub reason: &'static str,
    /// The message for a human.
    pub detail: String,
}

fn err(reason: &'static str, detail: impl Into<String>) -> LineError {
    LineError { reason, detail: detail.into() }
}

/// Speeds above this (m/s) are outside any A50/A125 specification (max 3 m/s, 4 m/s
/// respectively) by a wide margin: the report is junk.
pub const MAX_SPEED: f64 = 20.0;
/// Altitude range of the A125 (the longer-range model) with margin, m.
pub const MAX_ALTITUDE: f64 = 1000.0;

fn f(obj: &Map<String, Value>, key: &str) -> Result<f64, LineError> {
    match obj.get(key) {
        None | Some(Value::Null) => Err(err("missing field", format!("no `{key}`"))),
        Some(Value::Number(n)) => {
            let x = n.as_f64().ok_or_else(|| err("value out of range", format!("`{key}` does not fit a double")))?;
            if x.is_finite() {
                Ok(x)
            } else {
                Err(err("non-finite value", format!("`{key}` is {x}")))
            }
        }
        // serde_json rejects the bare NaN / Infinity tokens as malformed; Python's json module
        // writes them, and some loggers quote them.
        Some(Value::String(s)) if matches!(s.to_ascii_lowercase().as_str(), "nan" | "inf" | "-inf" | "infinity" | "-infinity") => {
            Err(err("non-finite value", format!("`{key}` is \"{s}\"")))
        }
        Some(v) => Err(err("wrong field type", format!("`{key}` is {v}, not a number"))),
    }
}

fn opt_f(obj: &Map<String, Value>, key: &str) -> Result<Option<f64>, LineError> {
    match obj.get(key) {
        None | Some(Value::Null) => Ok(None),
        _ => f(obj, key).map(Some),
    }
}

fn int(obj: &Map<String, Value>, key: &str) -> Result<i64, LineError> {
    let x = f(obj, key)?;
    if x.fract() != 0.0 || x.abs() > 9.0e15 {
        return Err(err("wrong field type", format!("`{key}` = {x} is not an integer")));
    }
    Ok(x as i64)
}

fn boolean(obj: &Map<String, Value>, key: &str) -> Result<bool, LineError> {
    match obj.get(key) {
        Some(Value::Bool(b)) => Ok(*b),
        None | Some(Value::Null) => Err(err("missing field", format!("no `{key}`"))),
        Some(v) => Err(err("wrong field type", format!("`{key}` is {v}, not true/false"))),
    }
}

fn text(obj: &Map<String, Value>, key: &str) -> String {
    obj.get(key).and_then(|v| v.as_str()).unwrap_or("").to_string()
}

/// Decode one line (without its line ending). Blank lines are an error of reason
/// "empty line" so that the caller can count them too.
pub fn parse_line(line: &str) -> Result<Report, LineError> {
    let line = line.trim_matches(|c: char| c == '\r' || c == '\n' || c == ' ' || c == '\t');
    if line.is_empty() {
        return Err(err("empty line", "empty line"));
    }
    let v: Value = serde_json::from_str(line).map_err(|e| err("malformed JSON", format!("malformed JSON: {e}")))?;
    let Value::Object(obj) = v else {
        return Err(err("malformed JSON", "not a JSON object"));
    };
    let ty = match obj.get("type") {
        Some(Value::String(s)) => s.clone(),
        None => return Err(err("missing field", "no `type`")),
        Some(o) => return Err(err("wrong field type", format!("`type` is {o}, not a string"))),
    };
    match ty.as_str() {
        "velocity" => velocity(&obj).map(Report::Velocity),
        "position_local" => position(&obj).map(Report::Position),
        "response" => Ok(Report::Response),
        other => Err(err("unknown type", format!("unknown report type \"{other}\""))),
    }
}

fn velocity(o: &Map<String, Value>) -> Result<VelocityReport, LineError> {
    let v = [f(o, "vx")?, f(o, "vy")?, f(o, "vz")?];
    let velocity_valid = boolean(o, "velocity_valid")?;
    let time_ms = f(o, "time")?;
    if time_ms < 0.0 {
        return Err(err("value out of range", format!("`time` = {time_ms} ms since the last report is negative")));
    }
    let fom = f(o, "fom")?;
    let altitude = f(o, "altitude")?;
    let covariance = match o.get("covariance") {
        None | Some(Value::Null) => None,
        Some(Value::Array(rows)) if rows.len() == 3 => {
            let mut c = [[0.0; 3]; 3];
            for (i, r) in rows.iter().enumerate() {
                let Some(r) = r.as_array().filter(|r| r.len() == 3) else {
                    return Err(err("wrong field type", "`covariance` is not a 3×3 array"));
                };
                for (j, x) in r.iter().enumerate() {
                    c[i][j] = x.as_f64().ok_or_else(|| err("wrong field type", "`covariance` holds a non-number"))?;
                    if !c[i][j].is_finite() {
                        return Err(err("non-finite value", "`covariance` holds a non-finite value"));
                    }
                }
            }
            Some(c)
        }
        Some(_) => return Err(err("wrong field type", "`covariance` is not a 3×3 array")),
    };
    let mut transducers = Vec::new();
    if let Some(t) = o.get("transducers") {
        let Some(arr) = t.as_array() else {
            return Err(err("wrong field type", "`transducers` is not an array"));
        };
        for (k, t) in arr.iter().enumerate() {
            let Some(t) = t.as_object() else {
                return Err(err("wrong field type", format!("`transducers[{k}]` is not an object")));
            };
            let tr = Transducer {
                id: int(t, "id")?,
                velocity: f(t, "velocity")?,
                distance: f(t, "distance")?,
                rssi: f(t, "rssi")?,
                nsd: f(t, "nsd")?,
                beam_valid: boolean(t, "beam_valid")?,
            };
            transducers.push(tr);
        }
    }
    let tov = o.get("time_of_validity").filter(|v| !v.is_null()).map(|_| int(o, "time_of_validity")).transpose()?;
    let tot = o.get("time_of_transmission").filter(|v| !v.is_null()).map(|_| int(o, "time_of_transmission")).transpose()?;
    let attitude_deg = match (opt_f(o, "roll")?, opt_f(o, "pitch")?, opt_f(o, "yaw")?) {
        (Some(r), Some(p), Some(y)) => Some([r, p, y]),
        _ => None,
    };
    let rep = VelocityReport {
        time_ms,
        v,
        fom,
        covariance,
        altitude,
        velocity_valid,
        status: int(o, "status")?,
        format: text(o, "format"),
        transducers,
        time_of_validity_us: tov,
        time_of_transmission_us: tot,
        attitude_deg,
    };
    // Out-of-range values only matter where the DVL claims the velocity is valid (an invalid
    // report carries placeholders such as altitude −1).
    if rep.velocity_valid {
        let speed = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
        if speed > MAX_SPEED {
            return Err(err("value out of range", format!("speed {speed:.3} m/s above {MAX_SPEED} m/s")));
        }
        if !(0.0..=MAX_ALTITUDE).contains(&altitude) {
            return Err(err("value out of range", format!("altitude {altitude} m outside 0 … {MAX_ALTITUDE} m")));
        }
        if fom < 0.0 {
            return Err(err("value out of range", format!("figure of merit {fom} m/s is negative")));
        }
    }
    Ok(rep)
}

fn position(o: &Map<String, Value>) -> Result<PositionReport, LineError> {
    let p = PositionReport {
        ts: f(o, "ts")?,
        x: f(o, "x")?,
        y: f(o, "y")?,
        z: f(o, "z")?,
        std: f(o, "std")?,
        roll_deg: f(o, "roll")?,
        pitch_deg: f(o, "pitch")?,
        yaw_deg: f(o, "yaw")?,
        status: int(o, "status")?,
        format: text(o, "format"),
    };
    if p.roll_deg.abs() > 180.0 || p.pitch_deg.abs() > 90.0 || p.yaw_deg.abs() > 360.0 {
        return Err(err(
            "value out of range",
            format!("attitude roll {} pitch {} yaw {} deg outside ±180/±90/±360", p.roll_deg, p.pitch_deg, p.yaw_deg),
        ));
    }
    Ok(p)
}

/// DVL-frame velocity (x forward, y right, z down) to East/North through roll φ, pitch θ and
/// yaw ψ (the usual aerospace z-y-x sequence the DVL reports): v_NED = R_z(ψ) R_y(θ) R_x(φ) v,
/// then (E, N) = (v_NED,y, v_NED,x). Angles in radians.
pub fn frd_to_en(v: [f64; 3], roll: f64, pitch: f64, yaw: f64) -> (f64, f64) {
    let (sr, cr) = roll.sin_cos();
    let (sp, cp) = pitch.sin_cos();
    let (sy, cy) = yaw.sin_cos();
    // R_x(φ) v
    let a = [v[0], cr * v[1] - sr * v[2], sr * v[1] + cr * v[2]];
    // R_y(θ)
    let b = [cp * a[0] + sp * a[2], a[1], -sp * a[0] + cp * a[2]];
    // R_z(ψ)
    let n = cy * b[0] - sy * b[1];
    let e = sy * b[0] + cy * b[1];
    (e, n)
}

#[cfg(test)]
mod tests {
    use super::*;

    const DOC_VELOCITY: &str = r#"{"time": 106.3935775756836, "vx": -3.713480691658333e-05, "vy": 5.703703573090024e-05, "vz": 2.4990416932269e-05, "fom": 0.00016016385052353144, "covariance": [[2.4471841442164077e-08, -3.3937477272871774e-09, -1.6659699175747278e-09], [-3.3937477272871774e-09, 1.4654466085062268e-08, 4.0409570134514183e-10], [-1.6659699175747278e-09, 4.0409570134514183e-10, 1.5971971523143225e-09]], "altitude": 0.4949815273284912, "transducers": [{"id": 0, "velocity": 0.00010825289791682735, "distance": 0.5568000078201294, "rssi": -30.494251251220703, "nsd": -88.73271179199219, "beam_valid": true}, {"id": 1, "velocity": -1.4719001228513662e-05, "distance": 0.5663999915122986, "rssi": -31.095735549926758, "nsd": -89.5116958618164, "beam_valid": true}, {"id": 2, "velocity": 2.7863150535267778e-05, "distance": 0.537600040435791, "rssi": -27.180519104003906, "nsd": -96.98075103759766, "beam_valid": true}, {"id": 3, "velocity": 1.9419496311456896e-05, "distance": 0.5472000241279602, "rssi": -28.006759643554688, "nsd": -88.32147216796875, "beam_valid": true}], "velocity_valid": true, "status": 0, "format": "json_v3.1", "type": "velocity", "time_of_validity": 1638191471563017, "time_of_transmission": 1638191471752336}"#;
    const DOC_POSITION: &str = r#"{"ts": 49056.809, "x": 12.43563613697886467, "y": 64.617631152402609587, "z": 1.767641898933798075, "std": 0.001959984190762043, "roll": 0.6173566579818726, "pitch": 0.6173566579818726, "yaw": 0.6173566579818726, "type": "position_local", "status": 0, "format": "json_v3.1"}"#;

    #[test]
    fn decodes_the_protocol_documents_examples() {
        // Oracle: the values printed in Water Linked's protocol document (json_v3.1).
        let Report::Velocity(v) = parse_line(DOC_VELOCITY).unwrap() else { panic!() };
        assert_eq!(v.v, [-3.713480691658333e-05, 5.703703573090024e-05, 2.4990416932269e-05]);
        assert_eq!(v.time_of_validity_us, Some(1638191471563017));
        assert_eq!(v.transducers.len(), 4);
        assert_eq!(v.transducers[2].distance, 0.537600040435791);
        assert_eq!(v.covariance.unwrap()[1][2], 4.0409570134514183e-10);
        assert!(v.velocity_valid && v.format == "json_v3.1");
        let Report::Position(p) = parse_line(DOC_POSITION).unwrap() else { panic!() };
        assert_eq!((p.ts, p.yaw_deg), (49056.809, 0.6173566579818726));
        assert_eq!(parse_line(&(DOC_POSITION.to_string() + "\r")).unwrap(), Report::Position(p));
    }

    #[test]
    fn bad_lines_get_their_reason() {
        let cases = [
            ("", "empty line"),
            ("{\"type\": \"velocity\"", "malformed JSON"),
            ("[1,2]", "malformed JSON"),
            ("{\"type\": \"imu\"}", "unknown type"),
            (r#"{"type": "velocity", "vx": 1}"#, "missing field"),
            (&DOC_VELOCITY.replace("\"vx\": -3.713480691658333e-05", "\"vx\": \"NaN\""), "non-finite value"),
            (&DOC_VELOCITY.replace("\"vx\": -3.713480691658333e-05", "\"vx\": 1e300"), "value out of range"),
            (&DOC_VELOCITY.replace("\"vx\": -3.713480691658333e-05", "\"vx\": true"), "wrong field type"),
            (&DOC_POSITION.replace("\"pitch\": 0.6173566579818726", "\"pitch\": 95"), "value out of range"),
        ];
        for (line, reason) in cases {
            assert_eq!(parse_line(line).unwrap_err().reason, reason, "{line}");
        }
    }

    #[test]
    fn frd_rotation_matches_the_heading_geometry() {
        // Oracle: forward motion at heading ψ goes (E, N) = (sin ψ, cos ψ) (heading clockwise
        // from North); a right (starboard) velocity at heading 0 goes East; pitch up turns a
        // downward (z) velocity partly forward: R_y(θ) (0,0,1) = (sin θ, 0, cos θ).
        for psi in [0.0f64, 0.3, 1.7, -2.5] {
            let (e, n) = frd_to_en([2.0, 0.0, 0.0], 0.0, 0.0, psi);
            assert!((e - 2.0 * psi.sin()).abs() < 1e-15 && (n - 2.0 * psi.cos()).abs() < 1e-15);
        }
        let (e, n) = frd_to_en([0.0, 1.0, 0.0], 0.0, 0.0, 0.0);
        assert!((e - 1.0).abs() < 1e-15 && n.abs() < 1e-15);
        let th = 0.2f64;
        let (e, n) = frd_to_en([0.0, 0.0, 1.0], 0.0, th, 0.0);
        assert!((n - th.sin()).abs() < 1e-15 && e.abs() < 1e-15);
        // Rotation preserves length: the horizontal part of a level-frame vector.
        let (e, n) = frd_to_en([1.0, 0.5, 0.0], 0.0, 0.0, 0.9);
        assert!((e.hypot(n) - 1.25f64.sqrt()).abs() < 1e-15);
    }
}
