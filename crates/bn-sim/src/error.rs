//! The simulator's error type.

use bn_control::ControlError;
use bn_estimators::EstimatorError;
use bn_estimators::lstm::WeightsError;

/// Everything that can go wrong when a scenario is loaded, checked or run.
#[derive(Debug, thiserror::Error)]
pub enum SimError {
    /// A scenario name that is not one of the presets.
    #[error("unknown scenario `{name}`; expected one of: {known}")]
    UnknownScenario {
        /// The name given.
        name: String,
        /// The preset names, comma separated.
        known: String,
    },
    /// A method name that is not known.
    #[error("unknown method `{name}`; expected one of: {known}")]
    UnknownMethod {
        /// The name given.
        name: String,
        /// The method names, comma separated.
        known: String,
    },
    /// An estimator name that is not in the registry.
    #[error("unknown estimator `{name}`; expected one of: {known}")]
    UnknownEstimator {
        /// The name given.
        name: String,
        /// The estimator names, comma separated.
        known: String,
    },
    /// A controller name that is not in the registry.
    #[error("unknown controller `{name}`; expected one of: {known}")]
    UnknownController {
        /// The name given.
        name: String,
        /// The controller names, comma separated.
        known: String,
    },
    /// A registry entry's name is empty or not `[a-z0-9-]+`.
    #[error("registry entry name `{0}` must be non-empty lowercase letters, digits and `-`")]
    BadEntryName(String),
    /// A registry entry's name is already taken.
    #[error("registry already has an entry named `{0}`")]
    DuplicateEntry(String),
    /// An estimator failed at a step of a trial (where a caller asks for
    /// failures to be fatal; the closed loop itself holds the last good
    /// estimate and counts the step in `TrialSummary::failed_steps`).
    #[error("trial {trial}, step {step}: the estimator failed")]
    EstimatorStep {
        /// Trial index.
        trial: usize,
        /// Step index.
        step: usize,
        /// What the estimator reported.
        source: EstimatorError,
    },
    /// A scenario field is out of range.
    #[error("invalid scenario: `{field}` {problem}")]
    InvalidScenario {
        /// The dotted path of the field.
        field: String,
        /// What is wrong with it.
        problem: String,
    },
    /// A scenario file could not be read.
    #[error("cannot read scenario file `{path}`")]
    Io {
        /// The file.
        path: String,
        /// The underlying error.
        source: std::io::Error,
    },
    /// A scenario file is not valid TOML or JSON, or has unknown fields.
    #[error("cannot parse scenario file `{path}`: {message}")]
    Parse {
        /// The file.
        path: String,
        /// The parser's message, with the line and column where known.
        message: String,
    },
    /// A scenario document given as a value (not read from a file: a
    /// training config's embedded scenario, a Python dict) is malformed,
    /// has unknown fields or lacks `base`.
    #[error("invalid scenario document: {message}")]
    Document {
        /// What is wrong, with the field's path where known.
        message: String,
    },
    /// The overrides given to [`Scenario::with_overrides`](crate::Scenario::with_overrides)
    /// (a partial scenario document) are malformed or name an unknown field.
    #[error("invalid scenario overrides: {message}")]
    Overrides {
        /// What is wrong, with the field's path where known.
        message: String,
    },
    /// An estimator rejected its configuration.
    #[error(transparent)]
    Estimator(#[from] EstimatorError),
    /// A controller rejected its configuration.
    #[error(transparent)]
    Control(#[from] ControlError),
    /// No methods were asked for.
    #[error("no methods to evaluate")]
    NoMethods,
    /// A method needs LSTM weights and none were given.
    #[error("estimator `lstm` needs LSTM weights, and none were loaded")]
    MissingWeights,
    /// A weights file could not be read.
    #[error("cannot read weights file `{path}`")]
    WeightsIo {
        /// The file.
        path: String,
        /// The underlying error.
        source: std::io::Error,
    },
    /// An input file (weights, scenario, recording) was refused before it
    /// was read (not a regular file, over its size limit, not safetensors
    /// by its first 8 bytes) or could not be read; see
    /// [`input`](crate::input).
    #[error(transparent)]
    Input(Box<crate::input::InputError>),
    /// A weights file is malformed or inconsistent.
    #[error("invalid weights file `{path}`")]
    WeightsFile {
        /// The file.
        path: String,
        /// What is wrong.
        source: Box<WeightsError>,
    },
    /// The weights were trained for other gains or another period than the
    /// scenario uses.
    #[error(
        "the LSTM weights were trained for {field} = {model}, but the scenario uses {field} = {scenario}; \
         use weights trained for this setting"
    )]
    ModelMismatch {
        /// The setting (`k_t`, `k_r`, `d_star`, `dt`).
        field: &'static str,
        /// The model's value.
        model: f64,
        /// The scenario's value.
        scenario: f64,
    },
    /// The LSTM weights or buffers were rejected at run time.
    #[error(transparent)]
    Weights(Box<WeightsError>),
    /// A request's output would exceed the caller's limit, or its size
    /// overflows (see [`limits`](crate::limits)).
    #[error("{what} would take {}, over the limit of {}", size_text(*.bytes), size_text(Some(*.max)))]
    TooLarge {
        /// What would be built (`100 trials x 1000 steps recorded`).
        what: String,
        /// Its size in bytes; `None` when that overflows `u64`.
        bytes: Option<u64>,
        /// The limit in bytes.
        max: u64,
    },
    /// The allocator refused a buffer (see [`limits::try_vec`](crate::limits::try_vec)).
    #[error("cannot allocate {what}: {} is more memory than the system grants", size_text(*.bytes))]
    AllocationFailed {
        /// What the buffer was for.
        what: String,
        /// Its size in bytes; `None` when that overflows `u64`.
        bytes: Option<u64>,
    },
    /// More worker threads than [`limits::MAX_THREADS`](crate::limits::MAX_THREADS).
    #[error(
        "threads = {threads} is over the limit of {max} worker threads \
         (0 means one per core; results never depend on the thread count)"
    )]
    TooManyThreads {
        /// The count asked for.
        threads: usize,
        /// The limit.
        max: usize,
    },
}

/// `1000 bytes`, `5000000 bytes (4.8 MiB)`, or what an overflowing size is.
fn size_text(bytes: Option<u64>) -> String {
    match bytes {
        Some(b) if b < 1024 => format!("{b} bytes"),
        Some(b) => format!("{b} bytes ({})", human_bytes(b)),
        None => "more bytes than a u64 holds (its size overflows)".into(),
    }
}

/// `n` bytes in binary units: `931.3 GiB`, `12.0 MiB`, `512 bytes`.
pub(crate) fn human_bytes(n: u64) -> String {
    const UNITS: [&str; 6] = ["KiB", "MiB", "GiB", "TiB", "PiB", "EiB"];
    if n < 1024 {
        return format!("{n} bytes");
    }
    let mut value = n as f64 / 1024.0;
    let mut unit = 0;
    while value >= 1024.0 && unit + 1 < UNITS.len() {
        value /= 1024.0;
        unit += 1;
    }
    format!("{value:.1} {}", UNITS[unit])
}

impl From<WeightsError> for SimError {
    fn from(e: WeightsError) -> Self {
        Self::Weights(Box::new(e))
    }
}

impl From<crate::input::InputError> for SimError {
    fn from(e: crate::input::InputError) -> Self {
        Self::Input(Box::new(e))
    }
}

/// Shorthand for an out-of-range scenario field.
pub(crate) fn invalid(field: impl Into<String>, problem: impl Into<String>) -> SimError {
    SimError::InvalidScenario {
        field: field.into(),
        problem: problem.into(),
    }
}
