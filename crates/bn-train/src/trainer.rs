//! The paper's iterative on-policy training (seed §II-C, spec §3) on Burn.
//!
//! Iteration `i` of `I`:
//! 1. collect a dataset in closed loop ([`collect_iteration`]): at every
//!    step the controller uses the ground truth with probability
//!    `s = 1 − 2i/I` and the current model's estimate otherwise (the model
//!    runs on the fast `bn-estimators` path, trials in parallel);
//! 2. train `epochs` epochs of Adam on the MSE of the normalised `[d, v_T]`
//!    over the union of the last `keep_datasets` datasets;
//! 3. validate the model in closed loop (optional) and checkpoint.
//!
//! The output is the last model or the best on validation
//! ([`Selection`]).

use alloc::string::{String, ToString};
use alloc::sync::Arc;
use alloc::vec::Vec;
use std::path::PathBuf;
use std::time::Instant;

use bn_estimators::lstm::{INPUT_SIZE, LoadedModel, OUTPUT_SIZE};
use bn_sim::Models;
use burn::optim::{AdamConfig, GradientsParams};
use burn::tensor::{Bytes, Device, Tensor, TensorData};

use crate::checkpoint::{CheckpointDir, CheckpointState, STATE_FORMAT, STATE_VERSION};
use crate::config::{EpochSize, Plan, Selection, TrainConfig};
use crate::dataset::{KeptData, collect_iteration};
use crate::error::TrainError;
use crate::history::{EpochRecord, IterationRecord, TrainHistory, ValidationRecord};
use crate::model::{LstmConfig, LstmEstimator};
use crate::{default_device, from_loaded_model, to_loaded_model};

/// Where a run keeps its checkpoints and whether it continues one.
#[derive(Debug, Clone, Default)]
pub struct TrainOptions {
    /// Checkpoint directory (none: no checkpoints, no resume).
    pub checkpoints: Option<PathBuf>,
    /// Continue the run in `checkpoints` (its config must equal this one).
    pub resume: bool,
    /// Run at most this many iterations in this call, then return with
    /// [`TrainOutcome::finished`] false (continue later with `resume`).
    pub stop_after: Option<usize>,
}

/// Progress reports, in order, for a progress bar or a log.
#[derive(Debug, Clone, PartialEq)]
pub enum TrainEvent {
    /// The run starts at `first_iteration` (0, or where a resumed run was).
    Started {
        /// First iteration to run.
        first_iteration: usize,
        /// `I`.
        iterations: usize,
        /// Epochs per iteration.
        epochs: usize,
    },
    /// An iteration starts.
    IterationStarted {
        /// Iteration (0-based).
        iteration: usize,
        /// `s`.
        truth_probability: f64,
        /// Learning rate.
        learning_rate: f64,
    },
    /// The iteration's dataset is collected.
    Collected {
        /// Iteration.
        iteration: usize,
        /// New windows.
        windows: usize,
        /// Windows in the union trained on.
        kept_windows: usize,
        /// Minibatches per epoch.
        batches: usize,
    },
    /// A minibatch is done.
    Batch {
        /// Iteration.
        iteration: usize,
        /// Epoch.
        epoch: usize,
        /// Minibatch (0-based).
        batch: usize,
        /// Its MSE.
        loss: f32,
    },
    /// An epoch is done.
    Epoch(EpochRecord),
    /// An iteration is done (validated and checkpointed).
    Iteration(IterationRecord),
}

/// The result of a run.
#[derive(Debug, Clone)]
pub struct TrainOutcome {
    /// The selected model, with `training_config` holding the config as TOML.
    pub model: LoadedModel,
    /// The iteration it comes from.
    pub selected_iteration: usize,
    /// Everything the run did (a resumed run includes the earlier part).
    pub history: TrainHistory,
    /// Wall time of this process's part of the run (s).
    pub seconds: f64,
    /// False when [`TrainOptions::stop_after`] ended the call early; the
    /// model is then the latest iteration's.
    pub finished: bool,
}

/// Runs a training config to the end.
///
/// Collection and validation run on the current rayon pool; Burn's `flex`
/// backend trains on the calling thread. The run is deterministic: the
/// same config and seed give the same model on the same machine (the
/// estimator kernels are chosen by CPU features, so another CPU may round
/// differently).
///
/// ## Errors
/// A bad config ([`TrainError::Invalid`]), a checkpoint that does not
/// belong to this config, I/O, or a diverging loss.
pub fn train(
    config: &TrainConfig,
    options: &TrainOptions,
    on_event: &mut dyn FnMut(&TrainEvent),
) -> Result<TrainOutcome, TrainError> {
    let started = Instant::now();
    let plan = config.plan()?;
    let training_config = toml::to_string(config)
        .map_err(|e| TrainError::Backend(format!("serialising the config: {e}")))?;
    let device = default_device().autodiff();
    let checkpoints = options.checkpoints.as_ref().map(CheckpointDir::new);
    let schedule = &config.schedule;
    let mut kept = KeptData::new(schedule.keep_datasets, config.model.horizon);
    let optimizer = AdamConfig::new().with_epsilon(1e-8).init();

    // `latest`: the newest model in the project's format (exported after each
    // iteration, or the checkpoint resumed from). It collects the next
    // dataset and is the output when the last iteration is selected.
    let (start, resumed) = start(
        config,
        &plan,
        checkpoints.as_ref(),
        options.resume,
        &device,
        optimizer,
        &mut kept,
    )?;
    let mut optimizer = resumed;
    let Start {
        mut model,
        mut latest,
        mut history,
        first,
    } = start;
    on_event(&TrainEvent::Started {
        first_iteration: first,
        iterations: schedule.iterations,
        epochs: schedule.epochs,
    });

    let end = match options.stop_after {
        Some(n) => schedule.iterations.min(first.saturating_add(n)),
        None => schedule.iterations,
    };
    for iteration in first..end {
        let s = config.truth_probability(iteration);
        let lr = config.learning_rate(iteration);
        on_event(&TrainEvent::IterationStarted {
            iteration,
            truth_probability: s,
            learning_rate: lr,
        });

        let t0 = Instant::now();
        if s < 1.0 && latest.is_none() {
            // Only a schedule with s < 1 at iteration 0 gets here.
            latest = Some(export(&model, &plan, &training_config)?);
        }
        let collector = latest.as_ref().filter(|_| s < 1.0);
        kept.push(collect_iteration(&plan, iteration, collector)?);
        let collect_seconds = t0.elapsed().as_secs_f64();
        let per_epoch = match schedule.epoch_size {
            EpochSize::Newest => kept.newest_len(),
            EpochSize::All => kept.len(),
        };
        on_event(&TrainEvent::Collected {
            iteration,
            windows: kept.newest_len(),
            kept_windows: kept.len(),
            batches: per_epoch.div_ceil(schedule.batch_size),
        });

        let t1 = Instant::now();
        let epochs = Epochs {
            config,
            device: &device,
            kept: &kept,
            per_epoch,
            iteration,
            learning_rate: lr,
        };
        let (trained, loss) = epochs.run(model, &mut optimizer, &mut history, on_event)?;
        model = trained;
        let train_seconds = t1.elapsed().as_secs_f64();

        let t2 = Instant::now();
        let exported = export(&model, &plan, &training_config)?;
        let validation = match &plan.validation {
            Some(_) => Some(validate(&plan, &exported)?),
            None => None,
        };
        let record = IterationRecord {
            iteration,
            truth_probability: s,
            learning_rate: lr,
            collected_windows: kept.newest_len(),
            kept_windows: kept.len(),
            loss,
            validation,
            collect_seconds,
            train_seconds,
            validate_seconds: t2.elapsed().as_secs_f64(),
        };
        history.iterations.push(record.clone());
        if let Some(dir) = &checkpoints {
            save_checkpoint(dir, config, iteration, &exported, &optimizer, &history)?;
        }
        latest = Some(exported);
        on_event(&TrainEvent::Iteration(record));
    }

    let finished = end == schedule.iterations;
    let last = history.iterations.len().saturating_sub(1);
    let selected = if finished {
        select(config, &history)
    } else {
        last
    };
    let model = match latest {
        Some(m) if selected == last => m,
        _ if selected == last => export(&model, &plan, &training_config)?,
        _ => earlier_model(checkpoints.as_ref(), selected, training_config)?,
    };
    Ok(TrainOutcome {
        model,
        selected_iteration: selected,
        history,
        seconds: started.elapsed().as_secs_f64(),
        finished,
    })
}

/// The model of iteration `selected` (not the last) from the checkpoints.
fn earlier_model(
    checkpoints: Option<&CheckpointDir>,
    selected: usize,
    training_config: String,
) -> Result<LoadedModel, TrainError> {
    let dir = checkpoints.ok_or_else(|| {
        TrainError::Backend(
            "best-validation selection of an earlier iteration needs a checkpoint directory".into(),
        )
    })?;
    let mut m = dir.load_model(selected)?;
    m.training_config = training_config;
    Ok(m)
}

/// Where a run starts: its model, the newest exported model, the history
/// so far and the first iteration to run.
struct Start {
    model: LstmEstimator,
    latest: Option<LoadedModel>,
    history: TrainHistory,
    first: usize,
}

/// The start of a run: a fresh model from the config's seed, or (with
/// `resume`) the state of the checkpoint directory `checkpoints`.
fn start(
    config: &TrainConfig,
    plan: &Plan,
    checkpoints: Option<&CheckpointDir>,
    resume: bool,
    device: &Device,
    optimizer: burn::optim::ModuleOptimizer,
    kept: &mut KeptData,
) -> Result<(Start, burn::optim::ModuleOptimizer), TrainError> {
    match (checkpoints, resume) {
        (Some(dir), true) => self::resume(config, plan, dir, device, optimizer, kept),
        (None, true) => Err(TrainError::Resume {
            path: String::new(),
            message: "resuming needs a checkpoint directory".into(),
        }),
        _ => {
            let model = LstmConfig {
                hidden_size: config.model.hidden_size,
                horizon: config.model.horizon,
            }
            .init_seeded(config.seed, device);
            let start = Start {
                model,
                latest: None,
                history: TrainHistory::default(),
                first: 0,
            };
            Ok((start, optimizer))
        }
    }
}

/// Continues the run in `dir`: the last checkpoint's model and `optimizer`
/// with its saved state, and the kept datasets recollected (collection is
/// deterministic).
fn resume(
    config: &TrainConfig,
    plan: &Plan,
    dir: &CheckpointDir,
    device: &Device,
    optimizer: burn::optim::ModuleOptimizer,
    kept: &mut KeptData,
) -> Result<(Start, burn::optim::ModuleOptimizer), TrainError> {
    let schedule = &config.schedule;
    let state = dir.load_state()?;
    if state.config != *config {
        return Err(TrainError::Resume {
            path: dir.path().display().to_string(),
            message: "its config differs from this one (resume with the same config)".into(),
        });
    }
    if state.completed == 0 || state.completed > schedule.iterations {
        return Err(TrainError::Resume {
            path: dir.path().display().to_string(),
            message: format!("state.json says {} iterations done", state.completed),
        });
    }
    let last = dir.load_model(state.completed - 1)?;
    let model = from_loaded_model(&last, device);
    let bytes = dir.load_optimizer(state.completed)?;
    let optimizer = optimizer
        .from_bytes(Bytes::from_bytes_vec(bytes))
        .map_err(|e| TrainError::Backend(format!("loading the optimiser state: {e}")))?;
    // The union of the next iteration still holds these datasets.
    let from = (state.completed + 1).saturating_sub(schedule.keep_datasets);
    for j in from..state.completed {
        let collector = match j {
            0 => None,
            _ => Some(dir.load_model(j - 1)?),
        };
        kept.push(collect_iteration(plan, j, collector.as_ref())?);
    }
    let start = Start {
        model,
        latest: Some(last),
        history: state.history,
        first: state.completed,
    };
    Ok((start, optimizer))
}

/// One iteration's epochs over the kept datasets.
struct Epochs<'a> {
    config: &'a TrainConfig,
    device: &'a Device,
    kept: &'a KeptData,
    per_epoch: usize,
    iteration: usize,
    learning_rate: f64,
}

impl Epochs<'_> {
    /// Trains `model` for the schedule's epochs; returns it and the last
    /// epoch's mean loss, recording every epoch in `history`.
    fn run(
        &self,
        mut model: LstmEstimator,
        optimizer: &mut burn::optim::ModuleOptimizer,
        history: &mut TrainHistory,
        on_event: &mut dyn FnMut(&TrainEvent),
    ) -> Result<(LstmEstimator, f64), TrainError> {
        let (config, iteration) = (self.config, self.iteration);
        let schedule = &config.schedule;
        let mut inputs = Vec::new();
        let mut targets = Vec::new();
        let mut loss = f64::NAN;
        for epoch in 0..schedule.epochs {
            let te = Instant::now();
            let key = (iteration as u64) << 32 | epoch as u64;
            let order = self.kept.epoch_order(self.per_epoch, config.seed, key);
            let mut sum = 0.0f64;
            for (batch, picks) in order.chunks(schedule.batch_size).enumerate() {
                self.kept.gather(picks, &mut inputs, &mut targets);
                let (next, value) = step(
                    model,
                    optimizer,
                    self.learning_rate,
                    self.device,
                    (&inputs, &targets, picks.len()),
                    config.model.horizon,
                )?;
                model = next;
                if !value.is_finite() {
                    return Err(TrainError::Diverged {
                        iteration,
                        epoch,
                        loss: value,
                    });
                }
                sum += f64::from(value) * picks.len() as f64;
                on_event(&TrainEvent::Batch {
                    iteration,
                    epoch,
                    batch,
                    loss: value,
                });
            }
            loss = sum / order.len().max(1) as f64;
            let record = EpochRecord {
                iteration,
                epoch,
                learning_rate: self.learning_rate,
                loss,
                windows: order.len(),
                seconds: te.elapsed().as_secs_f64(),
            };
            on_event(&TrainEvent::Epoch(record.clone()));
            history.epochs.push(record);
        }
        Ok((model, loss))
    }
}

/// Saves iteration `iteration`'s model, the optimiser state and the run's
/// state into `dir`.
fn save_checkpoint(
    dir: &CheckpointDir,
    config: &TrainConfig,
    iteration: usize,
    exported: &LoadedModel,
    optimizer: &burn::optim::ModuleOptimizer,
    history: &TrainHistory,
) -> Result<(), TrainError> {
    let optimizer_bytes = optimizer
        .into_bytes()
        .map_err(|e| TrainError::Backend(format!("saving the optimiser state: {e}")))?;
    let state = CheckpointState {
        format: STATE_FORMAT.into(),
        version: STATE_VERSION,
        config: config.clone(),
        completed: iteration + 1,
        history: history.clone(),
    };
    dir.save(iteration, exported, &optimizer_bytes, &state)
}

/// One Adam step on a minibatch; returns the updated model and the batch's
/// MSE before the step.
fn step(
    model: LstmEstimator,
    optimizer: &mut burn::optim::ModuleOptimizer,
    lr: f64,
    device: &Device,
    (inputs, targets, batch): (&[f32], &[f32], usize),
    horizon: usize,
) -> Result<(LstmEstimator, f32), TrainError> {
    let x = Tensor::<3>::from_data(
        TensorData::new(inputs.to_vec(), [batch, horizon, INPUT_SIZE]),
        device,
    );
    let y = Tensor::<2>::from_data(
        TensorData::new(targets.to_vec(), [batch, OUTPUT_SIZE]),
        device,
    );
    let loss = (model.forward(x) - y).powi_scalar(2).mean();
    let value = loss
        .clone()
        .try_into_vec_as::<f32>()
        .map_err(|e| TrainError::Backend(format!("reading the loss: {e:?}")))?
        .first()
        .copied()
        .unwrap_or(f32::NAN);
    let grads = GradientsParams::from_grads(loss.backward(), &model);
    Ok((optimizer.step(lr, model, grads), value))
}

/// The network in the project's format, with the config attached.
fn export(
    model: &LstmEstimator,
    plan: &Plan,
    training_config: &str,
) -> Result<LoadedModel, TrainError> {
    let mut loaded = to_loaded_model(model, plan.encoding)?;
    loaded.training_config = training_config.to_string();
    Ok(loaded)
}

/// Closed-loop validation of the LSTM with `[validation] method` (default:
/// the collection's controller, the paper's unless `[collection]
/// controller` says otherwise).
fn validate(plan: &Plan, model: &LoadedModel) -> Result<ValidationRecord, TrainError> {
    let Some(scenario) = &plan.validation else {
        return Err(TrainError::Backend("no validation scenario".into()));
    };
    let models = Models {
        lstm: Some(Arc::new(model.clone())),
        ..Models::default()
    };
    let report = bn_sim::eval::evaluate(scenario, &[plan.validation_method], &models, &|_| {})?;
    let summary = report
        .summary
        .first()
        .ok_or_else(|| TrainError::Backend("validation produced no summary".into()))?;
    Ok(ValidationRecord {
        control: summary.control.mean,
        control_std: summary.control.std,
        estimation: summary.estimation.mean,
        estimation_std: summary.estimation.std,
        lost: summary.lost,
        trials: scenario.trials,
    })
}

/// The iteration whose model the run outputs.
fn select(config: &TrainConfig, history: &TrainHistory) -> usize {
    let last = config.schedule.iterations - 1;
    match config.schedule.selection {
        Selection::Last => last,
        Selection::BestValidation => history
            .iterations
            .iter()
            .filter(|r| r.truth_probability <= 0.0 || r.iteration == last)
            .filter_map(|r| r.validation.as_ref().map(|v| (r.iteration, v.score())))
            .filter(|(_, score)| score.is_finite())
            .min_by(|a, b| a.1.total_cmp(&b.1))
            .map_or(last, |(i, _)| i),
    }
}
