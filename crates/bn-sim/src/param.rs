//! A scenario parameter that is fixed, drawn at random per trial, or swept
//! evenly across the trials.

use serde::{Deserialize, Serialize};

use crate::error::{SimError, invalid};
use crate::rng::CounterRng;

/// A scalar scenario parameter.
///
/// In TOML it is written as a number (`speed = 5.0`), as a uniform range
/// (`speed = { uniform = [0.0, 20.0] }`), as a uniform magnitude with a random
/// sign (`omega = { uniform_abs = [0.03, 0.6] }`) or as an even sweep over the
/// trials (`speed = { linspace = [1.0, 15.0] }`, trial `i` of `n` gets
/// `from + (to − from) i / (n − 1)`, like `numpy.linspace`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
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
