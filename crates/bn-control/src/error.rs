//! Errors raised when a controller is configured.

/// A bad controller configuration. [`Controller::control`](crate::Controller::control)
/// never fails.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum ControlError {
    /// A gain or the orbit radius is not finite, or not positive where it must be.
    #[error("control parameter `{name}` must be finite and positive, got {value}")]
    BadParameter {
        /// The parameter's name.
        name: &'static str,
        /// The rejected value.
        value: f32,
    },
}

/// Checks that a parameter is finite and strictly positive.
pub(crate) fn check_positive(name: &'static str, value: f32) -> Result<f32, ControlError> {
    if value.is_finite() && value > 0.0 {
        Ok(value)
    } else {
        Err(ControlError::BadParameter { name, value })
    }
}
