//! Checkpoints: after every iteration the trainer writes the model of that
//! iteration and a checkpoint of the run (Adam's state and the run's
//! state); `--resume` continues from the newest complete checkpoint.
//!
//! A checkpoint directory holds
//!
//! | path | contents |
//! |---|---|
//! | `iter-NNN.safetensors` | the model after iteration `NNN` (0-based), the project's weights format |
//! | `ckpt-<n>/state.json` | after `n` iterations: the config, `n` and the history ([`CheckpointState`]) |
//! | `ckpt-<n>/optimizer.bpk` | after `n` iterations: Adam's state |
//! | `LATEST` | `ckpt-<n>`: the newest complete checkpoint |
//!
//! A checkpoint is atomic as a whole. [`CheckpointDir::save`] writes the
//! model (a temporary file, synced, renamed into place), then the
//! checkpoint's files into a fresh `ckpt-<n>.tmp/` (each synced, then the
//! directory), renames it to `ckpt-<n>`, and only then replaces `LATEST`
//! (a temporary, synced, renamed; the directory synced after each rename).
//! A kill at any point leaves `LATEST` naming a complete checkpoint whose
//! models all exist (or no `LATEST` yet), and resuming reads only what
//! `LATEST` names: a leftover `ckpt-<n>.tmp/`, a `ckpt-<n>` that `LATEST`
//! does not name yet, or the model file of an iteration no checkpoint
//! counts are ignored and replaced by the next save. Once `LATEST` has
//! moved on, older `ckpt-*` directories are removed.
//!
//! Every model is kept: resuming re-collects the datasets still in the
//! union (`keep_datasets`) with the models that collected them, which is
//! deterministic, instead of storing the data.
//!
//! A directory written before this layout (`state.json` and `optimizer.bpk`
//! at its top, which a kill between the two could leave from different
//! iterations) is refused by `--resume`.

use alloc::boxed::Box;
use alloc::format;
use alloc::string::{String, ToString};
use alloc::vec::Vec;
use std::io::Write;
use std::path::{Path, PathBuf};

use bn_estimators::lstm::LoadedModel;
use bn_sim::input::{self, MAX_DOCUMENT_BYTES, MAX_WEIGHTS_BYTES};
use serde::{Deserialize, Serialize};

use crate::config::TrainConfig;
use crate::error::TrainError;
use crate::history::TrainHistory;

/// Format tag of `state.json`.
pub const STATE_FORMAT: &str = "bn-train-checkpoint";
/// Version of `state.json`.
pub const STATE_VERSION: u32 = 1;

/// The file naming the newest complete checkpoint.
pub const LATEST: &str = "LATEST";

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

    /// The directory of the checkpoint after `completed` iterations.
    pub fn checkpoint_path(&self, completed: usize) -> PathBuf {
        self.dir.join(checkpoint_name(completed))
    }

    fn latest_path(&self) -> PathBuf {
        self.dir.join(LATEST)
    }

    /// `state.json` of the layout before checkpoint directories.
    fn legacy_state_path(&self) -> PathBuf {
        self.dir.join("state.json")
    }

    /// Whether the directory holds a run that a new run must not overwrite:
    /// a complete checkpoint (`LATEST`), or `state.json` of the layout
    /// before checkpoint directories. The leftovers of a first iteration
    /// that never finished its checkpoint do not count.
    pub fn holds_run(&self) -> bool {
        self.latest_path().exists() || self.legacy_state_path().exists()
    }

    fn resume_error(&self, message: String) -> TrainError {
        TrainError::Resume {
            path: self.dir.display().to_string(),
            message,
        }
    }

    /// Saves the model of `iteration` and the checkpoint after it
    /// (`state.completed == iteration + 1` iterations), atomically as a
    /// whole (see the [module docs](self)).
    pub fn save(
        &self,
        iteration: usize,
        model: &LoadedModel,
        optimizer: &[u8],
        state: &CheckpointState,
    ) -> Result<(), TrainError> {
        let completed = state.completed;
        if completed != iteration + 1 {
            return Err(TrainError::Backend(format!(
                "checkpoint after iteration {iteration} says {completed} iterations done"
            )));
        }
        let weights = model
            .to_safetensors()
            .map_err(|source| TrainError::CheckpointWeights {
                path: self.model_path(iteration).display().to_string(),
                source: Box::new(source),
            })?;
        let json = serde_json::to_vec_pretty(state)
            .map_err(|e| TrainError::Backend(format!("serialising state.json: {e}")))?;
        std::fs::create_dir_all(&self.dir).map_err(io_error(&self.dir))?;

        // 1. The model. No complete checkpoint names it yet.
        write_atomic(&self.dir, &self.model_path(iteration), &weights)?;

        // 2. The checkpoint's files, in a fresh temporary directory that
        //    becomes `ckpt-<n>` in one rename.
        let name = checkpoint_name(completed);
        let tmp = self.dir.join(format!("{name}.tmp"));
        remove_dir_if_present(&tmp)?;
        std::fs::create_dir(&tmp).map_err(io_error(&tmp))?;
        write_synced(&tmp.join("optimizer.bpk"), optimizer)?;
        write_synced(&tmp.join("state.json"), &json)?;
        sync_dir(&tmp)?;
        let done = self.dir.join(&name);
        // A `ckpt-<n>` that `LATEST` does not name (a kill after the
        // rename, before `LATEST` moved): replaced.
        remove_dir_if_present(&done)?;
        std::fs::rename(&tmp, &done).map_err(io_error(&done))?;
        sync_dir(&self.dir)?;

        // 3. `LATEST` moves to it: from here on a resume starts from it.
        write_atomic(
            &self.dir,
            &self.latest_path(),
            format!("{name}\n").as_bytes(),
        )?;

        // 4. Older checkpoints and leftovers (best effort: they are ignored
        //    anyway).
        if let Ok(entries) = std::fs::read_dir(&self.dir) {
            for entry in entries.flatten() {
                let other = entry.file_name();
                let other = other.to_string_lossy();
                if other.starts_with("ckpt-") && other != name.as_str() {
                    let _ = std::fs::remove_dir_all(entry.path());
                }
            }
        }
        Ok(())
    }

    /// Reads the state of the newest complete checkpoint (the one `LATEST`
    /// names), checking its format and that it is the checkpoint its name
    /// says.
    pub fn load_state(&self) -> Result<CheckpointState, TrainError> {
        let latest = self.latest_path();
        if !latest.exists() {
            if self.legacy_state_path().exists() {
                return Err(self.resume_error(
                    "it was written by an older bn-train (`state.json` and `optimizer.bpk` at \
                     its top, which an interrupted save could leave from different iterations); \
                     start the run again in a new directory"
                        .into(),
                ));
            }
            return Err(self.resume_error(format!(
                "it holds no complete checkpoint (no `{LATEST}` file)"
            )));
        }
        let pointer = input::read_text(&latest, "checkpoint pointer", 256)
            .map_err(|e| self.resume_error(chain(&e)))?;
        let completed = parse_checkpoint_name(pointer.trim_end_matches('\n')).ok_or_else(|| {
            self.resume_error(format!(
                "`{LATEST}` holds `{}`, not `ckpt-<n>`",
                pointer.escape_debug()
            ))
        })?;
        let path = self.checkpoint_path(completed).join("state.json");
        let text = input::read_text(&path, "checkpoint state", MAX_DOCUMENT_BYTES)
            .map_err(|e| self.resume_error(chain(&e)))?;
        let state: CheckpointState = serde_json::from_str(&text).map_err(|e| {
            self.resume_error(format!("{} is not a checkpoint state: {e}", path.display()))
        })?;
        if state.format != STATE_FORMAT || state.version != STATE_VERSION {
            return Err(self.resume_error(format!(
                "state.json is `{}` version {}, expected `{STATE_FORMAT}` version {STATE_VERSION}",
                state.format, state.version
            )));
        }
        if state.completed != completed {
            return Err(self.resume_error(format!(
                "{} says {} iterations done, its directory {completed}",
                path.display(),
                state.completed
            )));
        }
        Ok(state)
    }

    /// Reads the model of `iteration`.
    pub fn load_model(&self, iteration: usize) -> Result<LoadedModel, TrainError> {
        let path = self.model_path(iteration);
        let bytes = input::read_safetensors(&path, "checkpoint model", MAX_WEIGHTS_BYTES)
            .map_err(|e| TrainError::Sim(e.into()))?;
        LoadedModel::from_safetensors(&bytes).map_err(|source| TrainError::CheckpointWeights {
            path: path.display().to_string(),
            source: Box::new(source),
        })
    }

    /// Reads the optimiser state of the checkpoint after `completed`
    /// iterations.
    pub fn load_optimizer(&self, completed: usize) -> Result<Vec<u8>, TrainError> {
        let path = self.checkpoint_path(completed).join("optimizer.bpk");
        input::read_file(&path, "checkpoint optimiser state", MAX_WEIGHTS_BYTES)
            .map_err(|e| TrainError::Sim(e.into()))
    }
}

/// `e` and its sources, `: `-separated.
fn chain(e: &dyn core::error::Error) -> String {
    let mut text = e.to_string();
    let mut source = e.source();
    while let Some(s) = source {
        text.push_str(": ");
        text.push_str(&s.to_string());
        source = s.source();
    }
    text
}

/// `ckpt-<completed>`.
fn checkpoint_name(completed: usize) -> String {
    format!("ckpt-{completed}")
}

/// The `n` of `ckpt-<n>` (decimal digits only).
fn parse_checkpoint_name(name: &str) -> Option<usize> {
    let digits = name.strip_prefix("ckpt-")?;
    if digits.is_empty() || !digits.bytes().all(|b| b.is_ascii_digit()) {
        return None;
    }
    digits.parse().ok()
}

fn io_error(path: &Path) -> impl FnOnce(std::io::Error) -> TrainError + '_ {
    move |source| TrainError::Io {
        path: path.display().to_string(),
        source,
    }
}

/// Removes the directory `path` and its contents, if it exists.
fn remove_dir_if_present(path: &Path) -> Result<(), TrainError> {
    match std::fs::remove_dir_all(path) {
        Err(e) if e.kind() != std::io::ErrorKind::NotFound => Err(io_error(path)(e)),
        _ => Ok(()),
    }
}

/// Creates `path` with `bytes` and syncs it to disk.
fn write_synced(path: &Path, bytes: &[u8]) -> Result<(), TrainError> {
    let mut file = std::fs::File::create(path).map_err(io_error(path))?;
    file.write_all(bytes)
        .and_then(|()| file.sync_all())
        .map_err(io_error(path))
}

/// Writes `bytes` to `path` (in `dir`) through a synced temporary file in
/// the same directory and a rename, then syncs the directory: a crash
/// leaves the old file or the new one, never a half-written one.
fn write_atomic(dir: &Path, path: &Path, bytes: &[u8]) -> Result<(), TrainError> {
    let mut tmp = tempfile::NamedTempFile::new_in(dir).map_err(io_error(dir))?;
    tmp.write_all(bytes)
        .and_then(|()| tmp.as_file().sync_all())
        .map_err(io_error(path))?;
    tmp.persist(path).map_err(|e| io_error(path)(e.error))?;
    sync_dir(dir)
}

/// Syncs a directory's entries (renames, new files) to disk; a no-op where
/// directories cannot be opened (Windows).
fn sync_dir(dir: &Path) -> Result<(), TrainError> {
    #[cfg(unix)]
    {
        std::fs::File::open(dir)
            .and_then(|d| d.sync_all())
            .map_err(io_error(dir))?;
    }
    #[cfg(not(unix))]
    let _ = dir;
    Ok(())
}
