//! Learned models that some methods need, shared read-only by every trial.

use alloc::sync::Arc;
use std::path::Path;

use bn_estimators::lstm::LoadedModel;
use bn_estimators::lstm::batch::preferred_batch;

use crate::error::SimError;
use crate::input;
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
    /// (the batch-1 path of [`Method::run_trial`](crate::Method::run_trial)
    /// and the firmware); `0` (the default) is the batched kernel's
    /// preferred batch for the model's size
    /// (`bn_estimators::lstm::batch::preferred_batch`; [`AUTO_LOCKSTEP_BATCH`]
    /// without a model).
    /// Every choice gives the same bits; only the speed differs.
    pub lockstep_batch: usize,
}

/// The automatic lock-step chunk without a model, and with one up to
/// H = 128, where it is the batched kernel's group.
///
/// Lock step gives the same bits as the per-trial path (the batched kernel
/// sums in the batch-1 order, see `bn_estimators::lstm::batch`), so the only
/// question is speed, and it wins at every hidden size (`cargo bench --bench
/// lstm_window`: at H = 64 a window takes 46.8 µs batch 1 and 24.1 µs per
/// window batched on one core, on the project's 2-core machine). Chunks of
/// one group keep both cores busy to the end of a run (`bn-cli eval
/// nonholonomic --trials 1000`, before the last kernel changes: 13.9 s with
/// chunks of 24, 14.7 s with 48).
pub const AUTO_LOCKSTEP_BATCH: usize = 24;

impl Models {
    /// Models holding the LSTM weights in `path` (the project's safetensors
    /// format), checked on load.
    ///
    /// The file is read with [`input::read_safetensors`]: a directory, FIFO,
    /// device or socket is refused by name without being opened for reading,
    /// a file over [`input::MAX_WEIGHTS_BYTES`] (1 GiB) without being read,
    /// and a file whose first 8 bytes give a header length it cannot hold
    /// after those 8 bytes ([`SimError::Input`]). The bytes are then parsed
    /// strictly ([`LoadedModel::from_safetensors`]; [`SimError::WeightsFile`]).
    pub fn with_lstm_file(path: &Path) -> Result<Self, SimError> {
        let shown = path.display().to_string();
        let bytes = input::read_safetensors(path, "weights file", input::MAX_WEIGHTS_BYTES)?;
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

    /// The chunk size [`summarize_trials`](crate::runner::summarize_trials)
    /// uses: 1 (per trial) or more (lock step). The results are the same
    /// bits either way, for any chunk size and thread count.
    pub fn effective_lockstep_batch(&self) -> usize {
        match (self.lockstep_batch, &self.lstm) {
            (0, Some(m)) => preferred_batch(m.config.hidden_size),
            (0, None) => AUTO_LOCKSTEP_BATCH,
            (n, _) => n,
        }
    }

    /// Checks that the LSTM exists, was trained for the scenario's gains
    /// and period, and that its window (`horizon` steps) is shorter than the
    /// trial: with `horizon >= steps` its first estimate would come at the
    /// last step or never, and the estimate would stay at `p̂_T(0)` for the
    /// whole trial, so that is an error naming both numbers.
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
        if c.horizon >= scenario.steps {
            return Err(crate::error::invalid(
                "steps",
                format!(
                    "must be above the LSTM weights' horizon of {} steps, got {}: \
                     the estimate would stay at the initial guess for the whole trial; \
                     use steps > {} or weights with a shorter horizon",
                    c.horizon, scenario.steps, c.horizon
                ),
            ));
        }
        Ok(model)
    }
}
