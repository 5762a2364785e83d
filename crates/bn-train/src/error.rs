//! Errors of the training pipeline.

use alloc::boxed::Box;
use alloc::string::String;

use bn_estimators::lstm::WeightsError;
use bn_sim::SimError;

use crate::export::ExportError;

/// Why training could not run or finish.
#[derive(Debug, thiserror::Error)]
pub enum TrainError {
    /// A file could not be read or written.
    #[error("cannot access `{path}`")]
    Io {
        /// The file.
        path: String,
        /// The OS error.
        #[source]
        source: std::io::Error,
    },
    /// The config is not valid TOML or does not fit the schema.
    #[error("bad training config `{path}`: {message}")]
    Config {
        /// The config file (`<config>` for a string).
        path: String,
        /// What is wrong, with the key's path.
        message: String,
    },
    /// A config value is out of range.
    #[error("training config: `{field}` {message}")]
    Invalid {
        /// The key, e.g. `schedule.epochs`.
        field: String,
        /// What is wrong.
        message: String,
    },
    /// Simulation or data collection failed.
    #[error(transparent)]
    Sim(#[from] SimError),
    /// Exporting the network failed.
    #[error(transparent)]
    Export(Box<ExportError>),
    /// A checkpoint's weights could not be read.
    #[error("checkpoint `{path}`: {source}")]
    CheckpointWeights {
        /// The file.
        path: String,
        /// The loader's error.
        #[source]
        source: Box<WeightsError>,
    },
    /// The checkpoint directory cannot be resumed from.
    #[error("cannot resume from `{path}`: {message}")]
    Resume {
        /// The checkpoint directory.
        path: String,
        /// Why.
        message: String,
    },
    /// The backend failed (reading a tensor, the optimiser state).
    #[error("burn: {0}")]
    Backend(String),
    /// The loss became NaN or infinite.
    #[error("training diverged: the loss is {loss} at iteration {iteration}, epoch {epoch}")]
    Diverged {
        /// Iteration (0-based).
        iteration: usize,
        /// Epoch (0-based).
        epoch: usize,
        /// The loss value.
        loss: f32,
    },
}

impl From<ExportError> for TrainError {
    fn from(e: ExportError) -> Self {
        Self::Export(Box::new(e))
    }
}
