//! Errors raised when an estimator is configured.

/// A bad estimator configuration. The per-step update never fails.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum EstimatorError {
    /// A gain is negative, zero where it must be positive, or not finite.
    #[error("estimator gain `{name}` must be finite and positive, got {value}")]
    BadGain {
        /// The gain's name.
        name: &'static str,
        /// The rejected value.
        value: f32,
    },
    /// The time step is zero, negative or not finite.
    #[error("time step dt must be finite and positive, got {0}")]
    BadTimeStep(f32),
    /// An initial state component is NaN or infinite.
    #[error("initial `{0}` must be finite")]
    NonFiniteInitialState(&'static str),
}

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
