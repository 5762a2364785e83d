//! What a training run did, epoch by epoch and iteration by iteration: the
//! training log (CSV or JSON) and the input of a model card.

use alloc::string::{String, ToString};
use alloc::vec::Vec;
use core::fmt::Write;

use serde::{Deserialize, Serialize};

/// One epoch.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EpochRecord {
    /// Iteration (0-based).
    pub iteration: usize,
    /// Epoch within the iteration (0-based).
    pub epoch: usize,
    /// Learning rate.
    pub learning_rate: f64,
    /// Mean minibatch MSE (normalised units).
    pub loss: f64,
    /// Windows visited.
    pub windows: usize,
    /// Wall time (s).
    pub seconds: f64,
}

/// Closed-loop validation of one iteration's model.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ValidationRecord {
    /// Mean control error (m) over the trials.
    pub control: f64,
    /// Standard deviation of the per-trial control error.
    pub control_std: f64,
    /// Mean estimation error (m).
    pub estimation: f64,
    /// Standard deviation of the per-trial estimation error.
    pub estimation_std: f64,
    /// Trials lost.
    pub lost: usize,
    /// Trials run.
    pub trials: usize,
}

impl ValidationRecord {
    /// The selection score: control + estimation error (m); lost trials
    /// count through their (large) errors.
    pub fn score(&self) -> f64 {
        self.control + self.estimation
    }
}

/// One iteration.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct IterationRecord {
    /// Iteration (0-based).
    pub iteration: usize,
    /// Probability `s` that the collecting controller used the ground truth.
    pub truth_probability: f64,
    /// Learning rate.
    pub learning_rate: f64,
    /// Windows collected at this iteration.
    pub collected_windows: usize,
    /// Windows in the union trained on.
    pub kept_windows: usize,
    /// The last epoch's loss.
    pub loss: f64,
    /// Validation of the model after this iteration, if configured.
    pub validation: Option<ValidationRecord>,
    /// Collection wall time (s).
    pub collect_seconds: f64,
    /// Training wall time (s).
    pub train_seconds: f64,
    /// Validation wall time (s).
    pub validate_seconds: f64,
}

/// The whole run.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct TrainHistory {
    /// Every epoch, in order.
    pub epochs: Vec<EpochRecord>,
    /// Every iteration, in order.
    pub iterations: Vec<IterationRecord>,
}

impl TrainHistory {
    /// Total wall time of collection, training and validation (s).
    pub fn seconds(&self) -> (f64, f64, f64) {
        self.iterations.iter().fold((0.0, 0.0, 0.0), |acc, r| {
            (
                acc.0 + r.collect_seconds,
                acc.1 + r.train_seconds,
                acc.2 + r.validate_seconds,
            )
        })
    }

    /// Windows trained on (windows × epochs, summed).
    pub fn window_passes(&self) -> usize {
        self.epochs.iter().map(|e| e.windows).sum()
    }

    /// The log as CSV, one row per epoch; the iteration's validation is on
    /// its last epoch's row.
    pub fn to_csv(&self) -> String {
        let mut out = String::from(
            "iteration,epoch,truth_probability,learning_rate,loss,windows,seconds,\
             val_control,val_estimation,val_lost\n",
        );
        for (n, e) in self.epochs.iter().enumerate() {
            let it = self.iterations.iter().find(|r| r.iteration == e.iteration);
            let last_epoch = self
                .epochs
                .get(n + 1)
                .is_none_or(|next| next.iteration != e.iteration);
            let s = it.map_or(f64::NAN, |r| r.truth_probability);
            let val = it
                .and_then(|r| r.validation.as_ref())
                .filter(|_| last_epoch);
            // Writing to a String cannot fail.
            let _ = writeln!(
                out,
                "{},{},{},{},{},{},{:.3},{},{},{}",
                e.iteration,
                e.epoch,
                s,
                e.learning_rate,
                e.loss,
                e.windows,
                e.seconds,
                val.map(|v| v.control.to_string()).unwrap_or_default(),
                val.map(|v| v.estimation.to_string()).unwrap_or_default(),
                val.map(|v| v.lost.to_string()).unwrap_or_default(),
            );
        }
        out
    }
}

/// The run summary written beside a trained model (`*.train.json`): the
/// config, the encoding, the selected iteration, timings and the history.
/// Its shape is this struct's serde form; `scripts/train_table.py` and the
/// model cards read it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunSummary {
    /// The configuration as run.
    pub config: crate::TrainConfig,
    /// The model's encoding and the gains it is trained for.
    pub encoding: EncodingSummary,
    /// The iteration whose model was kept.
    pub selected_iteration: usize,
    /// Time spent per phase (s).
    pub seconds: PhaseSeconds,
    /// Windows passed through the network in training, all epochs.
    pub window_passes: usize,
    /// Every iteration.
    pub history: TrainHistory,
}

/// The encoding block of a [`RunSummary`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EncodingSummary {
    /// Hidden size `H`.
    pub hidden_size: usize,
    /// Window length `l`.
    pub horizon: usize,
    /// The frame's name (`world`, `latest-bearing`).
    pub frame: String,
    /// What the model does while its window fills (`hold`, `zero-pad`);
    /// written only when not `hold`.
    #[serde(default = "hold", skip_serializing_if = "is_hold")]
    pub partial_windows: String,
    /// Tangential gain `k_t` the model was trained for.
    pub k_t: f32,
    /// Radial gain `k_r`.
    pub k_r: f32,
    /// Orbit radius `d*`.
    pub d_star: f32,
    /// Control period `dt`.
    pub dt: f32,
}

fn hold() -> String {
    "hold".into()
}

fn is_hold(name: &String) -> bool {
    name == "hold"
}

/// The timing block of a [`RunSummary`] (s).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PhaseSeconds {
    /// Collecting datasets.
    pub collect: f64,
    /// Training (Burn).
    pub train: f64,
    /// Validating.
    pub validate: f64,
    /// Wall time of the process that wrote the summary.
    pub this_process: f64,
}

impl RunSummary {
    /// The summary of a run of `config` that ended in `outcome`.
    pub fn new(
        config: &crate::TrainConfig,
        encoding: &bn_estimators::lstm::ModelConfig,
        outcome: &crate::TrainOutcome,
    ) -> Self {
        let (collect, train, validate) = outcome.history.seconds();
        Self {
            config: config.clone(),
            encoding: EncodingSummary {
                hidden_size: encoding.hidden_size,
                horizon: encoding.horizon,
                frame: encoding.frame.name().to_string(),
                partial_windows: encoding.partial_windows.name().to_string(),
                k_t: encoding.k_t,
                k_r: encoding.k_r,
                d_star: encoding.d_star,
                dt: encoding.dt,
            },
            selected_iteration: outcome.selected_iteration,
            seconds: PhaseSeconds {
                collect,
                train,
                validate,
                this_process: outcome.seconds,
            },
            window_passes: outcome.history.window_passes(),
            history: outcome.history.clone(),
        }
    }
}
