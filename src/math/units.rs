//! Quantities typed by humans carry their unit: `"0.1 deg/h"`, `"8 kn"`, `"50 ug/sqrt(Hz)"`.
//!
//! Internally everything is SI (m, s, rad, m/s, m/s², rad/s). A quantity string is a number
//! followed by a unit; the unit must belong to the dimension the field expects, otherwise the
//! parse fails with a message that names the expected dimension and the accepted units.
//! Serde wrappers ([`Qty`]) let parameter and scenario files be plain TOML.

use serde::de::{self, Deserializer};
use serde::{Deserialize, Serialize, Serializer};
use std::fmt;
use std::marker::PhantomData;

/// Physical dimension of a typed quantity.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Dim {
    /// Length (m).
    Length,
    /// Time (s).
    Time,
    /// Angle (rad).
    Angle,
    /// Angular rate (rad/s).
    AngularRate,
    /// Velocity (m/s).
    Velocity,
    /// Acceleration (m/s²).
    Acceleration,
    /// Dimensionless (a ratio: 1, %, ppm).
    Dimensionless,
    /// Angle random walk, SI rad/√s.
    AngleRandomWalk,
    /// Velocity random walk, SI (m/s)/√s = m/s^1.5.
    VelocityRandomWalk,
    /// Frequency (Hz).
    Frequency,
    /// Pressure (Pa).
    Pressure,
    /// Mass density (kg/m³).
    Density,
    /// An amount of data (bytes): SI prefixes (kB = 10³ B) and binary ones (KiB = 2¹⁰ B).
    DataSize,
}

/// Standard gravity used to convert g, mg and µg (CGPM 1901).
pub const G0: f64 = 9.80665;
const DEG: f64 = std::f64::consts::PI / 180.0;

/// (unit spelling, dimension, factor to SI). Spellings are matched after removing spaces.
const UNITS: &[(&str, Dim, f64)] = &[
    ("m", Dim::Length, 1.0),
    ("ft", Dim::Length, 0.3048), // international foot (1959)
    ("km", Dim::Length, 1e3),
    ("cm", Dim::Length, 1e-2),
    ("mm", Dim::Length, 1e-3),
    ("nmi", Dim::Length, 1852.0),
    ("s", Dim::Time, 1.0),
    ("ms", Dim::Time, 1e-3),
    ("min", Dim::Time, 60.0),
    ("h", Dim::Time, 3600.0),
    ("rad", Dim::Angle, 1.0),
    ("mrad", Dim::Angle, 1e-3),
    ("urad", Dim::Angle, 1e-6),
    ("µrad", Dim::Angle, 1e-6),
    ("deg", Dim::Angle, DEG),
    ("°", Dim::Angle, DEG),
    ("arcmin", Dim::Angle, DEG / 60.0),
    ("arcsec", Dim::Angle, DEG / 3600.0),
    ("rad/s", Dim::AngularRate, 1.0),
    ("deg/s", Dim::AngularRate, DEG),
    ("°/s", Dim::AngularRate, DEG),
    ("deg/h", Dim::AngularRate, DEG / 3600.0),
    ("°/h", Dim::AngularRate, DEG / 3600.0),
    ("m/s", Dim::Velocity, 1.0),
    ("cm/s", Dim::Velocity, 1e-2),
    ("mm/s", Dim::Velocity, 1e-3),
    ("kn", Dim::Velocity, 1852.0 / 3600.0),
    ("km/h", Dim::Velocity, 1e3 / 3600.0),
    ("m/s^2", Dim::Acceleration, 1.0),
    ("m/s²", Dim::Acceleration, 1.0),
    ("g", Dim::Acceleration, G0),
    ("mg", Dim::Acceleration, 1e-3 * G0),
    ("ug", Dim::Acceleration, 1e-6 * G0),
    ("µg", Dim::Acceleration, 1e-6 * G0),
    ("", Dim::Dimensionless, 1.0),
    ("1", Dim::Dimensionless, 1.0),
    ("%", Dim::Dimensionless, 1e-2),
    ("ppm", Dim::Dimensionless, 1e-6),
    ("rad/sqrt(s)", Dim::AngleRandomWalk, 1.0),
    ("rad/√s", Dim::AngleRandomWalk, 1.0),
    ("deg/sqrt(h)", Dim::AngleRandomWalk, DEG / 60.0),
    ("deg/√h", Dim::AngleRandomWalk, DEG / 60.0),
    ("°/√h", Dim::AngleRandomWalk, DEG / 60.0),
    ("deg/h/sqrt(Hz)", Dim::AngleRandomWalk, DEG / 3600.0),
    ("deg/h/√Hz", Dim::AngleRandomWalk, DEG / 3600.0),
    ("m/s/sqrt(s)", Dim::VelocityRandomWalk, 1.0),
    ("m/s/√s", Dim::VelocityRandomWalk, 1.0),
    ("m/s/sqrt(h)", Dim::VelocityRandomWalk, 1.0 / 60.0),
    ("m/s/√h", Dim::VelocityRandomWalk, 1.0 / 60.0),
    ("ug/sqrt(Hz)", Dim::VelocityRandomWalk, 1e-6 * G0),
    ("ug/√Hz", Dim::VelocityRandomWalk, 1e-6 * G0),
    ("µg/sqrt(Hz)", Dim::VelocityRandomWalk, 1e-6 * G0),
    ("µg/√Hz", Dim::VelocityRandomWalk, 1e-6 * G0),
    ("m/s^2/sqrt(Hz)", Dim::VelocityRandomWalk, 1.0),
    ("Hz", Dim::Frequency, 1.0),
    ("Pa", Dim::Pressure, 1.0),
    ("hPa", Dim::Pressure, 1e2),
    ("kPa", Dim::Pressure, 1e3),
    ("mbar", Dim::Pressure, 1e2),
    ("dbar", Dim::Pressure, 1e4),
    ("bar", Dim::Pressure, 1e5),
    ("kg/m^3", Dim::Density, 1.0),
    ("kg/m³", Dim::Density, 1.0),
    ("g/cm^3", Dim::Density, 1e3),
    ("g/cm³", Dim::Density, 1e3),
    ("B", Dim::DataSize, 1.0),
    ("kB", Dim::DataSize, 1e3),
    ("MB", Dim::DataSize, 1e6),
    ("GB", Dim::DataSize, 1e9),
    ("TB", Dim::DataSize, 1e12),
    ("KiB", Dim::DataSize, 1024.0),
    ("MiB", Dim::DataSize, 1_048_576.0),
    ("GiB", Dim::DataSize, 1_073_741_824.0),
    ("TiB", Dim::DataSize, 1_099_511_627_776.0),
];

impl Dim {
    /// The units accepted for this dimension, for error messages.
    pub fn accepted(self) -> String {
        UNITS
            .iter()
            .filter(|(_, d, _)| *d == self)
            .map(|(u, _, _)| if u.is_empty() { "(none)" } else { u })
            .collect::<Vec<_>>()
            .join(", ")
    }
    /// The dimension's name in messages.
    pub fn name(self) -> &'static str {
        match self {
            Dim::Length => "length",
            Dim::Time => "time",
            Dim::Angle => "angle",
            Dim::AngularRate => "angular rate",
            Dim::Velocity => "velocity",
            Dim::Acceleration => "acceleration",
            Dim::Dimensionless => "dimensionless number",
            Dim::AngleRandomWalk => "angle random walk",
            Dim::VelocityRandomWalk => "velocity random walk",
            Dim::Frequency => "frequency",
            Dim::Pressure => "pressure",
            Dim::Density => "density",
            Dim::DataSize => "data size",
        }
    }
}

/// Parse `"<number> <unit>"` as a quantity of dimension `dim`, returning its SI value.
pub fn parse_quantity(text: &str, dim: Dim) -> Result<f64, String> {
    let t = text.trim();
    // The number is the longest prefix that parses as f64.
    let split = t
        .char_indices()
        .map(|(i, _)| i)
        .chain(std::iter::once(t.len()))
        .filter(|&i| t[..i].trim().parse::<f64>().is_ok())
        .last()
        .ok_or_else(|| format!("\"{text}\" does not start with a number"))?;
    let value: f64 = t[..split].trim().parse().map_err(|_| format!("bad number in \"{text}\""))?;
    if !value.is_finite() {
        return Err(format!("\"{text}\" is not a finite number"));
    }
    let unit: String = t[split..].chars().filter(|c| !c.is_whitespace()).collect();
    if unit.is_empty() && dim != Dim::Dimensionless {
        return Err(format!("\"{text}\" has no unit; a {} is expected (units: {})", dim.name(), dim.accepted()));
    }
    match UNITS.iter().find(|(u, _, _)| *u == unit) {
        Some((_, d, f)) if *d == dim => Ok(value * f),
        Some((_, d, _)) => Err(format!(
            "\"{text}\" is a {} but a {} is expected (units: {})",
            d.name(),
            dim.name(),
            dim.accepted()
        )),
        None => Err(format!(
            "unknown unit \"{unit}\" in \"{text}\"; a {} is expected (units: {})",
            dim.name(),
            dim.accepted()
        )),
    }
}

/// Parse an option's quantity that must be positive and finite, e.g. `--max-gap "30 s"`: zero
/// and negative values are refused alike (a zero noise, gap, timeout or limit has no meaning
/// in any option), and the error names the option (`--{option}: …`).
pub fn parse_option_quantity(text: &str, dim: Dim, option: &str) -> crate::error::Result<f64> {
    let v = parse_quantity(text, dim).map_err(|e| crate::error::Error::invalid(option, format!("--{option}: {e}")))?;
    if !(v > 0.0 && v.is_finite()) {
        return Err(crate::error::Error::invalid(option, format!("--{option}: must be positive and finite (\"{text}\")")));
    }
    Ok(v)
}

/// Marker types naming a dimension at the type level.
pub trait DimMarker {
    /// The dimension.
    const DIM: Dim;
}
macro_rules! dims {
    ($($t:ident),*) => {$(
        #[doc = concat!("The dimension [`Dim::", stringify!($t), "`] at the type level.")]
        #[derive(Debug, Clone, Copy, PartialEq)]
        pub struct $t;
        impl DimMarker for $t { const DIM: Dim = Dim::$t; }
    )*};
}
dims!(
    Length,
    Time,
    Angle,
    AngularRate,
    Velocity,
    Acceleration,
    Dimensionless,
    AngleRandomWalk,
    VelocityRandomWalk,
    Frequency,
    Pressure,
    Density,
    DataSize
);

/// A quantity read from a file, stored in SI. Deserializes from a string with a unit; a bare
/// number is accepted only for dimensionless quantities.
#[derive(Clone, Copy, PartialEq)]
pub struct Qty<D: DimMarker> {
    /// The value in SI units.
    pub si: f64,
    _d: PhantomData<D>,
}

impl<D: DimMarker> Qty<D> {
    /// A quantity of `si` SI units.
    pub fn new(si: f64) -> Self {
        Qty { si, _d: PhantomData }
    }
}

impl<D: DimMarker> fmt::Debug for Qty<D> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{} (SI, {})", self.si, D::DIM.name())
    }
}

impl<'de, D: DimMarker> Deserialize<'de> for Qty<D> {
    fn deserialize<De: Deserializer<'de>>(deserializer: De) -> Result<Self, De::Error> {
        struct V<D>(PhantomData<D>);
        impl<D: DimMarker> de::Visitor<'_> for V<D> {
            type Value = Qty<D>;
            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                write!(f, "a {} written with its unit, e.g. \"1.5 {}\"", D::DIM.name(), {
                    let a = D::DIM.accepted();
                    a.split(", ").next().unwrap_or("").to_string()
                })
            }
            fn visit_str<E: de::Error>(self, s: &str) -> Result<Qty<D>, E> {
                parse_quantity(s, D::DIM).map(Qty::new).map_err(E::custom)
            }
            fn visit_f64<E: de::Error>(self, v: f64) -> Result<Qty<D>, E> {
                if D::DIM == Dim::Dimensionless && v.is_finite() {
                    Ok(Qty::new(v))
                } else {
                    Err(E::custom(format!(
                        "{v} has no unit; a {} must be written as a string with its unit (units: {})",
                        D::DIM.name(),
                        D::DIM.accepted()
                    )))
                }
            }
            fn visit_i64<E: de::Error>(self, v: i64) -> Result<Qty<D>, E> {
                self.visit_f64(v as f64)
            }
            fn visit_u64<E: de::Error>(self, v: u64) -> Result<Qty<D>, E> {
                self.visit_f64(v as f64)
            }
        }
        deserializer.deserialize_any(V(PhantomData))
    }
}

impl<D: DimMarker> Serialize for Qty<D> {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_f64(self.si)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn converts_to_si() {
        let d = std::f64::consts::PI / 180.0;
        assert!((parse_quantity("0.1 deg/h", Dim::AngularRate).unwrap() - 0.1 * d / 3600.0).abs() < 1e-20);
        assert!((parse_quantity("8 kn", Dim::Velocity).unwrap() - 8.0 * 1852.0 / 3600.0).abs() < 1e-12);
        assert!((parse_quantity("1e-4 g", Dim::Acceleration).unwrap() - 9.80665e-4).abs() < 1e-15);
        assert!((parse_quantity("5 min", Dim::Time).unwrap() - 300.0).abs() < 1e-12);
        assert!((parse_quantity("0.001", Dim::Dimensionless).unwrap() - 0.001).abs() < 1e-18);
        assert!((parse_quantity("-2.5e-3rad", Dim::Angle).unwrap() + 2.5e-3).abs() < 1e-18);
        // 1 deg/√h = (π/180)/60 rad/√s
        assert!((parse_quantity("1 deg/√h", Dim::AngleRandomWalk).unwrap() - d / 60.0).abs() < 1e-15);
    }

    #[test]
    fn rejects_wrong_dimension_and_unknown_units() {
        let e = parse_quantity("0.1 m/s", Dim::AngularRate).unwrap_err();
        assert!(e.contains("velocity") && e.contains("angular rate"), "{e}");
        let e = parse_quantity("3 furlongs", Dim::Length).unwrap_err();
        assert!(e.contains("unknown unit"), "{e}");
        let e = parse_quantity("0.1", Dim::Velocity).unwrap_err();
        assert!(e.contains("no unit"), "{e}");
        assert!(parse_quantity("abc", Dim::Length).is_err());
        assert!(parse_quantity("nan m", Dim::Length).is_err());
        assert!(parse_quantity("inf m", Dim::Length).is_err());
    }

    #[test]
    fn data_sizes_have_decimal_and_binary_prefixes() {
        // Oracle: the prefixes' definitions (SI 10³ⁿ, IEC 60027-2 2¹⁰ⁿ).
        for (text, bytes) in [("1 B", 1.0), ("16 MiB", (16u64 << 20) as f64), ("3 kB", 3e3), ("2 KiB", 2048.0), ("1.5 GB", 1.5e9), ("1 TiB", (1u64 << 40) as f64), ("100MB", 1e8)] {
            assert_eq!(parse_quantity(text, Dim::DataSize).unwrap(), bytes, "{text}");
        }
        let e = parse_quantity("16 MiB", Dim::Length).unwrap_err();
        assert!(e.contains("data size") && e.contains("length"), "{e}");
        let e = parse_quantity("16 mib", Dim::DataSize).unwrap_err();
        assert!(e.contains("unknown unit") && e.contains("MiB"), "{e}");
    }
}
