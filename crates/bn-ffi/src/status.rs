//! Status codes: what every call returns.

use bn_control::ControlError;
use bn_estimators::EstimatorError;
use bn_estimators::lstm::WeightsError;
use core::ffi::c_char;

/// What a call returns: `BN_OK` (0) or the reason it failed. On a failure
/// the call's float outputs are NaN and its sizes, kinds and handles 0 or
/// null (an output pointer that is itself null is not written), except that
/// `bn_method_step` keeps the estimate when only the controller failed.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum bn_status {
    /// Success.
    BN_OK = 0,
    /// A required pointer argument is null.
    BN_ERR_NULL_POINTER = 1,
    /// The memory given to an `*_init` function is smaller than its
    /// `bn_*_size()` query says.
    BN_ERR_MEMORY_TOO_SMALL = 2,
    /// Memory or a handle is not aligned to `BN_ALIGN` bytes.
    BN_ERR_MISALIGNED = 3,
    /// A configuration value is out of range (not finite, not positive, an
    /// unknown option, a latency above the maximum).
    BN_ERR_BAD_PARAMETER = 4,
    /// The weights bytes are not a valid bearing-nav LSTM file (framing,
    /// metadata, a tensor's presence, dtype, shape or finiteness).
    BN_ERR_BAD_WEIGHTS = 5,
    /// The step could not produce a result: a filter lost its covariance's
    /// positive definiteness, or a command overflowed.
    BN_ERR_STEP_FAILED = 6,
    /// An input the step needs is not finite: the agent position, an
    /// estimate given to a controller, or a missing bearing given to a law
    /// that steers by it (Deghat's, the exact orbit law with
    /// `BN_STEER_BEARING`). An estimator takes a non-finite bearing as "no
    /// measurement this step", which is not an error.
    BN_ERR_NON_FINITE_INPUT = 7,
    /// The handle's header is not that of this kind of object: zeroed or
    /// reused memory, a handle whose `*_init` failed, an estimator passed
    /// where a controller is expected. A best-effort check of the first 8
    /// bytes: a pointer to memory you do not own is not caught (reading it
    /// is already undefined behaviour in C).
    BN_ERR_BAD_HANDLE = 8,
    /// A panic inside the library was caught (none is known; please report
    /// it). The handle must be initialised again.
    BN_ERR_INTERNAL = 9,
}

/// Every status, in code order.
pub(crate) const ALL: [bn_status; 10] = [
    bn_status::BN_OK,
    bn_status::BN_ERR_NULL_POINTER,
    bn_status::BN_ERR_MEMORY_TOO_SMALL,
    bn_status::BN_ERR_MISALIGNED,
    bn_status::BN_ERR_BAD_PARAMETER,
    bn_status::BN_ERR_BAD_WEIGHTS,
    bn_status::BN_ERR_STEP_FAILED,
    bn_status::BN_ERR_NON_FINITE_INPUT,
    bn_status::BN_ERR_BAD_HANDLE,
    bn_status::BN_ERR_INTERNAL,
];

impl bn_status {
    /// The status of code `code`, if it is one.
    pub fn from_code(code: i32) -> Option<Self> {
        ALL.iter().copied().find(|s| *s as i32 == code)
    }

    /// The code's name and a sentence, both NUL-terminated.
    const fn texts(self) -> (&'static str, &'static str) {
        match self {
            Self::BN_OK => ("BN_OK\0", "success\0"),
            Self::BN_ERR_NULL_POINTER => (
                "BN_ERR_NULL_POINTER\0",
                "a required pointer argument is null\0",
            ),
            Self::BN_ERR_MEMORY_TOO_SMALL => (
                "BN_ERR_MEMORY_TOO_SMALL\0",
                "the memory is smaller than the size query says\0",
            ),
            Self::BN_ERR_MISALIGNED => (
                "BN_ERR_MISALIGNED\0",
                "the memory or handle is not aligned to BN_ALIGN bytes\0",
            ),
            Self::BN_ERR_BAD_PARAMETER => (
                "BN_ERR_BAD_PARAMETER\0",
                "a configuration value is out of range\0",
            ),
            Self::BN_ERR_BAD_WEIGHTS => (
                "BN_ERR_BAD_WEIGHTS\0",
                "the weights are not a valid bearing-nav LSTM file\0",
            ),
            Self::BN_ERR_STEP_FAILED => (
                "BN_ERR_STEP_FAILED\0",
                "the step could not produce a finite result\0",
            ),
            Self::BN_ERR_NON_FINITE_INPUT => (
                "BN_ERR_NON_FINITE_INPUT\0",
                "an input the step needs is not finite\0",
            ),
            Self::BN_ERR_BAD_HANDLE => (
                "BN_ERR_BAD_HANDLE\0",
                "the handle was not made by this library for this kind of object\0",
            ),
            Self::BN_ERR_INTERNAL => (
                "BN_ERR_INTERNAL\0",
                "a panic inside the library was caught\0",
            ),
        }
    }
}

/// The name of status code `code` (`"BN_ERR_NULL_POINTER"`), a static
/// NUL-terminated string; `"BN_UNKNOWN_STATUS"` for a code that is none.
#[unsafe(no_mangle)]
pub extern "C" fn bn_status_name(code: i32) -> *const c_char {
    bn_status::from_code(code)
        .map_or("BN_UNKNOWN_STATUS\0", |s| s.texts().0)
        .as_ptr()
        .cast()
}

/// A sentence saying what status code `code` means, a static NUL-terminated
/// string.
#[unsafe(no_mangle)]
pub extern "C" fn bn_status_message(code: i32) -> *const c_char {
    bn_status::from_code(code)
        .map_or("not a bearing-nav status code\0", |s| s.texts().1)
        .as_ptr()
        .cast()
}

impl From<EstimatorError> for bn_status {
    fn from(e: EstimatorError) -> Self {
        match e {
            EstimatorError::BadGain { .. }
            | EstimatorError::BadTimeStep(_)
            | EstimatorError::NonFiniteInitialState(_) => Self::BN_ERR_BAD_PARAMETER,
            EstimatorError::NumericalFailure(_) => Self::BN_ERR_STEP_FAILED,
            EstimatorError::NonFiniteObservation(_) => Self::BN_ERR_NON_FINITE_INPUT,
            // A failure added to the library later: the step did not work.
            _ => Self::BN_ERR_STEP_FAILED,
        }
    }
}

impl From<ControlError> for bn_status {
    fn from(_: ControlError) -> Self {
        Self::BN_ERR_BAD_PARAMETER
    }
}

impl From<WeightsError> for bn_status {
    fn from(e: WeightsError) -> Self {
        match e {
            WeightsError::BufferTooSmall { .. } => Self::BN_ERR_MEMORY_TOO_SMALL,
            _ => Self::BN_ERR_BAD_WEIGHTS,
        }
    }
}
