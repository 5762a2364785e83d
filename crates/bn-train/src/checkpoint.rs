//! Checkpoints: after every iteration the trainer writes the model
//! (`iter-NNN.safetensors`, the project's weights format), Adam's state
//! (`optimizer.bpk`) and `state.json` (the config, the iterations done and
//! the history). `--resume` continues from there.
//!
//! Every model is kept: resuming re-collects the datasets still in the
//! union (`keep_datasets`) with the models that collected them, which is
//! deterministic, instead of storing the data.

use alloc::boxed::Box;
use alloc::string::{String, ToString};
use alloc::vec::Vec;
use std::io::Write;
use std::path::{Path, PathBuf};

use bn_estimators::lstm::LoadedModel;
use serde::{Deserialize, Serialize};

use crate::config::TrainConfig;
use crate::error::TrainError;
use crate::history::TrainHistory;

/// Format tag of `state.json`.
pub const STATE_FORMAT: &str = "bn-train-checkpoint";
/// Version of `state.json`.
pub const STATE_VERSION: u32 = 1;

/// The contents of `state.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CheckpointState {
    /// [`STATE_FORMAT`].
    pub format: String,
    /// [`STATE_VERSION`].
    pub version: u32,
    /// The run's config; a resumed run must use the same.
    pub config: TrainConfig,
    /// Iterations finished (the next one to run).
    pub completed: usize,
    /// What happened so far.
    pub history: TrainHistory,
}

/// A checkpoint directory.
#[derive(Debug, Clone)]
pub struct CheckpointDir {
    dir: PathBuf,
}

impl CheckpointDir {
    /// The directory `dir` (created on the first save).
    pub fn new(dir: impl Into<PathBuf>) -> Self {
        Self { dir: dir.into() }
    }

    /// The directory.
    pub fn path(&self) -> &Path {
        &self.dir
    }

    /// The model file of `iteration`.
    pub fn model_path(&self, iteration: usize) -> PathBuf {
        self.dir.join(format!("iter-{iteration:03}.safetensors"))
    }

    fn state_path(&self) -> PathBuf {
        self.dir.join("state.json")
    }

    fn optimizer_path(&self) -> PathBuf {
        self.dir.join("optimizer.bpk")
    }

    fn io(path: &Path) -> impl FnOnce(std::io::Error) -> TrainError + '_ {
        move |source| TrainError::Io {
            path: path.display().to_string(),
            source,
        }
    }

    /// Writes `bytes` to `path` through a temporary file in the same
    /// directory, so a crash never leaves a half-written file.
    fn write_atomic(&self, path: &Path, bytes: &[u8]) -> Result<(), TrainError> {
        std::fs::create_dir_all(&self.dir).map_err(Self::io(&self.dir))?;
        let mut tmp = tempfile::NamedTempFile::new_in(&self.dir).map_err(Self::io(&self.dir))?;
        tmp.write_all(bytes).map_err(Self::io(path))?;
        tmp.persist(path).map_err(|e| TrainError::Io {
            path: path.display().to_string(),
            source: e.error,
        })?;
        Ok(())
    }

    /// Saves the model of `iteration`, the optimiser state and the state
    /// file (written last, so it never names a missing model).
    pub fn save(
        &self,
        iteration: usize,
        model: &LoadedModel,
        optimizer: &[u8],
        state: &CheckpointState,
    ) -> Result<(), TrainError> {
        let weights = model
            .to_safetensors()
            .map_err(|source| TrainError::CheckpointWeights {
                path: self.model_path(iteration).display().to_string(),
                source: Box::new(source),
            })?;
        self.write_atomic(&self.model_path(iteration), &weights)?;
        self.write_atomic(&self.optimizer_path(), optimizer)?;
        let json = serde_json::to_vec_pretty(state)
            .map_err(|e| TrainError::Backend(format!("serialising state.json: {e}")))?;
        self.write_atomic(&self.state_path(), &json)
    }

    /// Reads `state.json`.
    pub fn load_state(&self) -> Result<CheckpointState, TrainError> {
        let path = self.state_path();
        let bytes = std::fs::read(&path).map_err(|e| TrainError::Resume {
            path: self.dir.display().to_string(),
            message: format!("cannot read {}: {e}", path.display()),
        })?;
        let state: CheckpointState =
            serde_json::from_slice(&bytes).map_err(|e| TrainError::Resume {
                path: self.dir.display().to_string(),
                message: format!("{} is not a checkpoint state: {e}", path.display()),
            })?;
        if state.format != STATE_FORMAT || state.version != STATE_VERSION {
            return Err(TrainError::Resume {
                path: self.dir.display().to_string(),
                message: format!(
                    "state.json is `{}` version {}, expected `{STATE_FORMAT}` version {STATE_VERSION}",
                    state.format, state.version
                ),
            });
        }
        Ok(state)
    }

    /// Reads the model of `iteration`.
    pub fn load_model(&self, iteration: usize) -> Result<LoadedModel, TrainError> {
        let path = self.model_path(iteration);
        let bytes = std::fs::read(&path).map_err(Self::io(&path))?;
        LoadedModel::from_safetensors(&bytes).map_err(|source| TrainError::CheckpointWeights {
            path: path.display().to_string(),
            source: Box::new(source),
        })
    }

    /// Reads the optimiser state.
    pub fn load_optimizer(&self) -> Result<Vec<u8>, TrainError> {
        let path = self.optimizer_path();
        std::fs::read(&path).map_err(Self::io(&path))
    }
}
