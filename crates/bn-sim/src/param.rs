//! A scenario parameter that is fixed, drawn at random per trial, or swept
//! evenly across the trials.

use core::fmt;

use serde::de::{self, MapAccess, Visitor};
use serde::{Deserialize, Deserializer, Serialize};

use crate::error::{SimError, invalid};
use crate::rng::CounterRng;

/// A scalar scenario parameter.
///
/// In TOML it is written as a number (`speed = 5.0`), as a uniform range
/// (`speed = { uniform = [0.0, 20.0] }`), as a uniform magnitude with a random
/// sign (`omega = { uniform_abs = [0.03, 0.6] }`) or as an even sweep over the
/// trials (`speed = { linspace = [1.0, 15.0] }`, trial `i` of `n` gets
/// `from + (to − from) i / (n − 1)`, like `numpy.linspace`).
///
/// Every number must be finite; a value that fits none of the forms is an
/// error that says which forms there are and what was found.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
#[serde(untagged)]
pub enum Param {
    /// The same value in every trial.
    Fixed(f64),
    /// Drawn uniformly from `[low, high)` once per trial.
    Uniform {
        /// `[low, high]`.
        uniform: [f64; 2],
    },
    /// Magnitude drawn uniformly from `[low, high)`, sign drawn with equal odds.
    UniformAbs {
        /// `[low, high]` of the magnitude.
        uniform_abs: [f64; 2],
    },
    /// Swept evenly over the trials, first to last.
    Linspace {
        /// `[from, to]`.
        linspace: [f64; 2],
    },
}

/// The forms a [`Param`] is written in, for error messages.
const FORMS: &str = "a finite number, { uniform = [low, high] }, \
                     { uniform_abs = [low, high] } or { linspace = [from, to] }";

/// A number as a scenario file spells it (`nan`, `inf`, `-inf`).
pub(crate) fn show(v: f64) -> String {
    if v.is_nan() {
        "nan".into()
    } else {
        format!("{v}")
    }
}

fn finite<E: de::Error>(v: f64) -> Result<f64, E> {
    if v.is_finite() {
        Ok(v)
    } else {
        Err(E::custom(format!(
            "must be a finite number, found {}",
            show(v)
        )))
    }
}

/// Deserialises the forms of [`Param`] by hand (the derived untagged enum
/// only says "data did not match any variant"); the values are the same
/// `f64`s the derived form produced.
impl<'de> Deserialize<'de> for Param {
    fn deserialize<D: Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        deserializer.deserialize_any(ParamVisitor)
    }
}

struct ParamVisitor;

impl<'de> Visitor<'de> for ParamVisitor {
    type Value = Param;

    fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(FORMS)
    }

    fn visit_f64<E: de::Error>(self, v: f64) -> Result<Param, E> {
        finite(v).map(Param::Fixed)
    }

    // As serde's own `f64` reads an integer.
    fn visit_i64<E: de::Error>(self, v: i64) -> Result<Param, E> {
        Ok(Param::Fixed(v as f64))
    }

    fn visit_u64<E: de::Error>(self, v: u64) -> Result<Param, E> {
        Ok(Param::Fixed(v as f64))
    }

    fn visit_map<A: MapAccess<'de>>(self, mut map: A) -> Result<Param, A::Error> {
        let Some(key) = map.next_key::<String>()? else {
            return Err(de::Error::custom(format!(
                "found an empty table, expected {FORMS}"
            )));
        };
        let form: fn(f64, f64) -> Param = match key.as_str() {
            "uniform" => Param::uniform,
            "uniform_abs" => |low, high| Param::UniformAbs {
                uniform_abs: [low, high],
            },
            "linspace" => Param::linspace,
            other => {
                return Err(de::Error::custom(format!(
                    "unknown form `{other}`, expected {FORMS}"
                )));
            }
        };
        let [a, b]: [f64; 2] = map.next_value()?;
        if let Some(extra) = map.next_key::<String>()? {
            return Err(de::Error::custom(format!(
                "`{key}` and `{extra}` in one table, expected {FORMS}"
            )));
        }
        if !(a.is_finite() && b.is_finite()) {
            return Err(de::Error::custom(format!(
                "{key} = [{}, {}]: must be finite numbers, found {}",
                show(a),
                show(b),
                show(if a.is_finite() { b } else { a })
            )));
        }
        Ok(form(a, b))
    }
}

impl Param {
    /// A uniform range `[low, high)`.
    pub const fn uniform(low: f64, high: f64) -> Self {
        Self::Uniform {
            uniform: [low, high],
        }
    }

    /// An even sweep from `from` to `to` over the trials.
    pub const fn linspace(from: f64, to: f64) -> Self {
        Self::Linspace {
            linspace: [from, to],
        }
    }

    /// True for a sweep: the value then identifies the trial in a table.
    pub fn is_sweep(&self) -> bool {
        matches!(self, Self::Linspace { .. })
    }

    /// The value for trial `index` of `trials`. Random forms draw from `rng`;
    /// fixed and swept forms draw nothing, so they leave the stream untouched.
    pub fn value(&self, index: usize, trials: usize, rng: &mut CounterRng) -> f64 {
        match *self {
            Self::Fixed(v) => v,
            Self::Uniform { uniform: [lo, hi] } => rng.uniform(lo, hi),
            Self::UniformAbs {
                uniform_abs: [lo, hi],
            } => {
                let magnitude = rng.uniform(lo, hi);
                if rng.uniform01() < 0.5 {
                    -magnitude
                } else {
                    magnitude
                }
            }
            Self::Linspace {
                linspace: [from, to],
            } => {
                if trials <= 1 {
                    from
                } else {
                    from + (to - from) * index as f64 / (trials - 1) as f64
                }
            }
        }
    }

    /// The smallest and largest value the parameter can take.
    pub fn bounds(&self) -> (f64, f64) {
        match *self {
            Self::Fixed(v) => (v, v),
            Self::Uniform { uniform: [a, b] } | Self::Linspace { linspace: [a, b] } => {
                (a.min(b), a.max(b))
            }
            Self::UniformAbs {
                uniform_abs: [a, b],
            } => (-a.abs().max(b.abs()), a.abs().max(b.abs())),
        }
    }

    /// Checks that every value lies in `[min, max]` and is finite, naming
    /// `field` in the error.
    pub fn check_within(&self, field: &str, min: f64, max: f64) -> Result<(), SimError> {
        let ends = match *self {
            Self::Fixed(v) => [v, v],
            Self::Uniform { uniform } => uniform,
            Self::UniformAbs { uniform_abs } => uniform_abs,
            Self::Linspace { linspace } => linspace,
        };
        if ends.iter().any(|v| !v.is_finite()) {
            return Err(invalid(field, "must be finite"));
        }
        match *self {
            Self::Uniform { uniform: [a, b] } if a > b => {
                return Err(invalid(field, format!("has low {a} above high {b}")));
            }
            Self::UniformAbs {
                uniform_abs: [a, b],
            } if a < 0.0 || a > b => {
                return Err(invalid(
                    field,
                    format!("uniform_abs needs 0 <= low <= high, got [{a}, {b}]"),
                ));
            }
            _ => {}
        }
        let (lo, hi) = self.bounds();
        if lo < min || hi > max {
            return Err(invalid(
                field,
                format!("must lie within [{min}, {max}], got values in [{lo}, {hi}]"),
            ));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::Stream;

    #[test]
    fn linspace_matches_numpy() {
        let p = Param::linspace(1.0, 15.0);
        let mut rng = CounterRng::new(0, 0, Stream::Target);
        let v: Vec<f64> = (0..15).map(|i| p.value(i, 15, &mut rng)).collect();
        assert_eq!(v[0], 1.0);
        assert_eq!(v[8], 9.0);
        assert_eq!(v[14], 15.0);
    }

    #[test]
    fn serde_forms() {
        #[derive(Deserialize)]
        struct T {
            a: Param,
            b: Param,
            c: Param,
            d: Param,
        }
        let t: T = toml::from_str(
            "a = 3.0\nb = { uniform = [0.0, 2.0] }\nc = { linspace = [1, 2] }\nd = { uniform_abs = [0.1, 0.2] }",
        )
        .unwrap();
        assert_eq!(t.a, Param::Fixed(3.0));
        assert_eq!(t.b, Param::uniform(0.0, 2.0));
        assert_eq!(t.c, Param::linspace(1.0, 2.0));
        assert!(matches!(t.d, Param::UniformAbs { .. }));
    }

    #[test]
    fn bad_forms_say_what_is_wrong() {
        #[derive(Debug, Deserialize)]
        #[allow(dead_code, reason = "only parsed")]
        struct T {
            a: Param,
        }
        let bad = |text: &str| toml::from_str::<T>(text).unwrap_err().to_string();
        for (text, needle) in [
            ("a = nan", "must be a finite number, found nan"),
            ("a = -inf", "must be a finite number, found -inf"),
            (
                "a = { uniform = [0, nan] }",
                "uniform = [0, nan]: must be finite numbers, found nan",
            ),
            (
                "a = { uniform_abs = [inf, 1] }",
                "uniform_abs = [inf, 1]: must be finite numbers, found inf",
            ),
            (
                "a = { linspace = [nan, 1] }",
                "linspace = [nan, 1]: must be finite numbers, found nan",
            ),
            ("a = { unifrom = [0, 1] }", "unknown form `unifrom`"),
            (
                "a = { uniform = [0, 1], linspace = [0, 1] }",
                "` in one table, expected a finite number",
            ),
            (
                "a = \"big\"",
                "expected a finite number, { uniform = [low, high] }",
            ),
        ] {
            let e = bad(text);
            assert!(e.contains(needle), "{text}: {e}");
            assert!(!e.contains("untagged"), "{text}: {e}");
        }
        // Integers are read as before.
        let t: T = toml::from_str("a = { uniform = [0, 2] }").unwrap();
        assert_eq!(t.a, Param::uniform(0.0, 2.0));
        let t: T = serde_json::from_str("{\"a\": 7}").unwrap();
        assert_eq!(t.a, Param::Fixed(7.0));
    }

    #[test]
    fn range_checks() {
        assert!(
            Param::uniform(0.0, 20.0)
                .check_within("v", 0.0, 20.0)
                .is_ok()
        );
        assert!(
            Param::uniform(0.0, 21.0)
                .check_within("v", 0.0, 20.0)
                .is_err()
        );
        assert!(
            Param::uniform(3.0, 1.0)
                .check_within("v", 0.0, 20.0)
                .is_err()
        );
        assert!(Param::Fixed(f64::NAN).check_within("v", 0.0, 20.0).is_err());
    }
}
