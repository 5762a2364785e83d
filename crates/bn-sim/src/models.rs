//! Learned models that some methods need, shared read-only by every trial.

use alloc::sync::Arc;
use std::path::Path;

use bn_estimators::lstm::LoadedModel;

use crate::error::SimError;
use crate::scenario::Scenario;

/// The learned models available to an evaluation. Cheap to clone.
///
/// ```
/// use bn_sim::Models;
/// let none = Models::default();
/// assert!(none.lstm.is_none());
/// ```
#[derive(Debug, Clone, Default)]
pub struct Models {
    /// Weights for [`Method::LSTM`](crate::Method::LSTM).
    pub lstm: Option<Arc<LoadedModel>>,
    /// Trials stepped in lock step per batched LSTM call in
    /// [`summarize_trials`](crate::runner::summarize_trials) (so `evaluate`
    /// and the wheel's `summarize`): `1` runs each trial on its own
    /// (the batch-1 path, numerically identical to
    /// [`Method::run_trial`](crate::Method::run_trial) and the firmware);
    /// `0` (the default) chooses by hidden size, see
    /// [`Models::effective_lockstep_batch`].
    pub lockstep_batch: usize,
}

/// Hidden sizes from which `lockstep_batch = 0` picks lock step.
///
/// Measured on the project's 2-core machine (`cargo bench --bench
/// lstm_window`, one window of l = 60): the batch-1 kernel runs a window in
/// 53 µs at H = 64 and 198 µs at H = 128, the same per core as the batched
/// GEMM (24.5 µs and 97 µs per window on two threads), because at these
/// sizes it already runs at GEMM speed. At H = 512 the batch-1 kernel streams
/// 4 MiB of weights per step (7.8 ms per window) while the GEMM reuses them
/// across the batch (0.74 ms per window on two threads): lock step wins 5×
/// per core. The end-to-end `lstm_closed_loop` bench at H = 64 agrees
/// (per-trial 29.8 µs per window, lock step 16 / 64: 27.5 / 28.0 µs, noise
/// about ±30 %).
pub const LOCKSTEP_FROM_HIDDEN: usize = 256;

/// Chunk size used when lock step is chosen automatically.
pub const AUTO_LOCKSTEP_BATCH: usize = 64;

impl Models {
    /// Models holding the LSTM weights in `path` (the project's safetensors
    /// format), checked on load.
    pub fn with_lstm_file(path: &Path) -> Result<Self, SimError> {
        let shown = path.display().to_string();
        let bytes = std::fs::read(path).map_err(|source| SimError::WeightsIo {
            path: shown.clone(),
            source,
        })?;
        let model =
            LoadedModel::from_safetensors(&bytes).map_err(|source| SimError::WeightsFile {
                path: shown,
                source: Box::new(source),
            })?;
        Ok(Self {
            lstm: Some(Arc::new(model)),
            ..Self::default()
        })
    }

    /// The chunk size [`summarize_trials`](crate::runner::summarize_trials) uses: 1 (per trial)
    /// or more (lock step). Lock step agrees with the per-trial path only to
    /// rounding, and its results depend on the chunk size (the GEMM kernel
    /// depends on the batch width), never on the thread count.
    pub fn effective_lockstep_batch(&self) -> usize {
        match (self.lockstep_batch, &self.lstm) {
            (0, Some(m)) if m.config.hidden_size >= LOCKSTEP_FROM_HIDDEN => AUTO_LOCKSTEP_BATCH,
            (0, _) => 1,
            (n, _) => n,
        }
    }

    /// Checks that the LSTM exists and was trained for the scenario's gains
    /// and period.
    pub fn check_lstm(&self, scenario: &Scenario) -> Result<&LoadedModel, SimError> {
        let model = self.lstm.as_deref().ok_or(SimError::MissingWeights)?;
        let c = &model.config;
        let pairs = [
            ("k_t", c.k_t, scenario.control.k_t),
            ("k_r", c.k_r, scenario.control.k_r),
            ("d_star", c.d_star, scenario.control.d_star),
            ("dt", c.dt, scenario.dt),
        ];
        for (field, m, s) in pairs {
            let m = f64::from(m);
            if (m - s).abs() > 1e-6 * s.abs().max(1.0) {
                return Err(SimError::ModelMismatch {
                    field,
                    model: m,
                    scenario: s,
                });
            }
        }
        Ok(model)
    }
}
