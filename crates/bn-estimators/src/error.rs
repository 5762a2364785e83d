//! Errors raised when an estimator is configured.
//!
//! `bn-estimators` depends on nalgebra and libm alone (it goes onto
//! vehicles), so `Display` and `Error` are implemented by hand here rather
//! than derived with thiserror.

use core::fmt;

/// Why an estimator could not be built, or could not take a step.
///
/// Configuration errors come from the constructors;
/// [`NumericalFailure`](Self::NumericalFailure) and
/// [`NonFiniteObservation`](Self::NonFiniteObservation) from a fallible
/// [`Estimator::step`](crate::Estimator::step). New variants may be added.
#[derive(Debug, Clone, Copy, PartialEq)]
#[non_exhaustive]
pub enum EstimatorError {
    /// A gain is negative, zero where it must be positive, or not finite.
    BadGain {
        /// The gain's name.
        name: &'static str,
        /// The rejected value.
        value: f32,
    },
    /// The time step is zero, negative or not finite.
    BadTimeStep(f32),
    /// An initial state component is NaN or infinite.
    NonFiniteInitialState(&'static str),
    /// A step could not be computed: the named quantity became singular,
    /// indefinite or non-finite (a filter's innovation covariance, say).
    NumericalFailure(&'static str),
    /// A step's observation has a non-finite component the estimator
    /// cannot do without (a filter's agent position, say: its estimate is
    /// relative to the agent). The step still predicts, so the next
    /// observation carries on from there.
    NonFiniteObservation(&'static str),
}

impl fmt::Display for EstimatorError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::BadGain { name, value } => {
                write!(
                    f,
                    "estimator gain `{name}` must be finite and positive, got {value}"
                )
            }
            Self::BadTimeStep(dt) => {
                write!(f, "time step dt must be finite and positive, got {dt}")
            }
            Self::NonFiniteInitialState(what) => write!(f, "initial `{what}` must be finite"),
            Self::NumericalFailure(what) => {
                write!(
                    f,
                    "estimator step failed: `{what}` is singular or not finite"
                )
            }
            Self::NonFiniteObservation(what) => {
                write!(f, "estimator step failed: observed `{what}` is not finite")
            }
        }
    }
}

impl core::error::Error for EstimatorError {}

/// Checks that a gain is finite and strictly positive.
pub(crate) fn check_gain(name: &'static str, value: f32) -> Result<f32, EstimatorError> {
    if value.is_finite() && value > 0.0 {
        Ok(value)
    } else {
        Err(EstimatorError::BadGain { name, value })
    }
}

/// Checks that a time step is finite and strictly positive.
pub(crate) fn check_dt(dt: f32) -> Result<f32, EstimatorError> {
    if dt.is_finite() && dt > 0.0 {
        Ok(dt)
    } else {
        Err(EstimatorError::BadTimeStep(dt))
    }
}
