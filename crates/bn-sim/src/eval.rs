//! Evaluation of several methods over all trials of a scenario, and the
//! report's JSON shape.
//!
//! # JSON shape (`format_version` 1)
//!
//! ```text
//! {
//!   "format_version": 1,
//!   "scenario": { ...the full Scenario, every field... },
//!   "methods": ["deghat", "sui"],
//!   "average": "whole" | "last",          // the per-trial average the summary uses
//!   "sweep_label": "speed (m/s)" | null,
//!   "trials": [
//!     { "index": 0, "sweep_value": 1.0 | null,
//!       "results": [                         // one per method, in `methods` order
//!         { "control": {"whole": .., "last": ..},
//!           "estimation": {"whole": .., "last": ..},
//!           "lost": false, "lost_at_step": null, "mean_target_speed": .. } ] } ],
//!   "summary": [                             // one per method, in `methods` order
//!     { "method": "deghat", "lost": 0, "lost_fraction": 0.0,
//!       "control": {"mean": .., "std": .., "count": ..},
//!       "estimation": {..},
//!       "control_common": {..},              // over trials that no method lost
//!       "estimation_common": {..} } ],
//!   "common_trials": 1000
//! }
//! ```
//! Means are in metres; `std` is the population standard deviation of the
//! per-trial averages. A value that is not finite (the statistics of an
//! empty set, a diverged trial) is written as `null` and reads back as NaN. The report holds no timings, so it is bit-identical
//! for any thread count.

use serde::{Deserialize, Serialize};

use crate::error::SimError;
use crate::lockstep::LstmLockstep;
use crate::method::Method;
use crate::metrics::{Stats, TrialSummary};
use crate::models::Models;
use crate::scenario::{Average, Scenario};

/// Version of the report's JSON shape.
pub const FORMAT_VERSION: u32 = 1;

/// The results of one trial for every method.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrialRecord {
    /// Trial index.
    pub index: usize,
    /// Value of the swept parameter, if the scenario sweeps one.
    pub sweep_value: Option<f64>,
    /// One summary per method, in the report's method order.
    pub results: Vec<TrialSummary>,
}

/// Across-trial statistics of one method.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MethodSummary {
    /// The method's name.
    pub method: Method,
    /// Trials this method lost.
    pub lost: usize,
    /// `lost / trials`.
    pub lost_fraction: f64,
    /// Control error over all trials.
    pub control: Stats,
    /// Estimation error over all trials.
    pub estimation: Stats,
    /// Control error over the trials that no method lost.
    pub control_common: Stats,
    /// Estimation error over the trials that no method lost.
    pub estimation_common: Stats,
}

/// Everything an evaluation produced.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EvalReport {
    /// [`FORMAT_VERSION`].
    pub format_version: u32,
    /// The scenario as run.
    pub scenario: Scenario,
    /// Methods, in column order.
    pub methods: Vec<Method>,
    /// The per-trial average used by `summary`.
    pub average: Average,
    /// Label of the swept parameter, if any.
    pub sweep_label: Option<String>,
    /// Per-trial results.
    pub trials: Vec<TrialRecord>,
    /// Per-method statistics.
    pub summary: Vec<MethodSummary>,
    /// Number of trials that no method lost.
    pub common_trials: usize,
}

/// Runs one trial for every method.
pub fn run_trial(
    scenario: &Scenario,
    methods: &[Method],
    models: &Models,
    index: usize,
) -> Result<TrialRecord, SimError> {
    let results = methods
        .iter()
        .map(|m| m.run_trial(scenario, models, index, &mut ()))
        .collect::<Result<Vec<_>, _>>()?;
    Ok(scenario.trial_record(index, results))
}

/// Maps `f` over `items` in order, in parallel with the `parallel` feature.
pub(crate) fn par_map<T, R, F>(items: Vec<T>, f: F) -> Result<Vec<R>, SimError>
where
    T: Send,
    R: Send,
    F: Fn(T) -> Result<R, SimError> + Sync + Send,
{
    #[cfg(feature = "parallel")]
    {
        use rayon::prelude::*;
        items.into_par_iter().with_min_len(1).map(f).collect()
    }
    #[cfg(not(feature = "parallel"))]
    {
        items.into_iter().map(f).collect()
    }
}

/// Runs every trial of `scenario` for every method and summarises.
///
/// Trials run in parallel on the current rayon pool (feature `parallel`);
/// wrap the call in `ThreadPool::install` to choose the thread count. Each
/// trial depends only on `(seed, index)` and results are gathered in index
/// order, so the report is the same for any thread count.
///
/// [`Method::Lstm`] runs trial by trial, or in lock step over chunks of
/// trials (one batched network call per step and chunk), as
/// [`Models::effective_lockstep_batch`] says.
///
/// `on_progress(n)` is called from worker threads as `n` more (trial, method)
/// runs finish; they add up to `trials × methods.len()`.
pub fn evaluate(
    scenario: &Scenario,
    methods: &[Method],
    models: &Models,
    on_progress: &(dyn Fn(usize) + Sync),
) -> Result<EvalReport, SimError> {
    scenario.validate()?;
    if methods.is_empty() {
        return Err(SimError::NoMethods);
    }
    let lstm_position = methods.iter().position(|m| m.needs_lstm());
    let loaded = match lstm_position {
        Some(_) => Some(models.check_lstm(scenario)?),
        None => None,
    };
    let batch = models.effective_lockstep_batch();
    let lockstep = loaded.filter(|_| batch > 1);
    // Deghat runs in lock-step groups (`batch`), bit-identical to per trial.
    let deghat_position = methods.iter().position(|m| *m == Method::Deghat);
    let per_trial: Vec<Method> = methods
        .iter()
        .copied()
        .filter(|m| !(lockstep.is_some() && m.needs_lstm()) && *m != Method::Deghat)
        .collect();

    let indices: Vec<usize> = (0..scenario.trials).collect();
    let mut results = par_map(indices.clone(), |index| {
        let r = per_trial
            .iter()
            .map(|m| m.run_trial(scenario, models, index, &mut ()))
            .collect::<Result<Vec<_>, _>>();
        on_progress(per_trial.len());
        r
    })?;

    if let Some(position) = deghat_position {
        let chunks: Vec<&[usize]> = indices.chunks(crate::batch::LANES).collect();
        let deghat = par_map(chunks, |chunk| {
            let r = crate::batch::deghat_summaries(scenario, chunk);
            on_progress(chunk.len());
            Ok(r)
        })?;
        // Methods before Deghat in `methods` that run later (the lock-step
        // LSTM) are inserted after it, so count only those already in place.
        let before = methods[..position]
            .iter()
            .filter(|m| !(lockstep.is_some() && m.needs_lstm()))
            .count();
        for (trial, summary) in results.iter_mut().zip(deghat.into_iter().flatten()) {
            trial.insert(before, summary);
        }
    }

    if let (Some(loaded), Some(position)) = (lockstep, lstm_position) {
        let runner = LstmLockstep::new(loaded);
        let chunks: Vec<&[usize]> = indices.chunks(batch).collect();
        let lstm = par_map(chunks, |chunk| {
            let r = runner.run::<()>(scenario, chunk, None);
            on_progress(chunk.len());
            r
        })?;
        for (trial, summary) in results.iter_mut().zip(lstm.into_iter().flatten()) {
            trial.insert(position, summary);
        }
    }

    let trials = results
        .into_iter()
        .enumerate()
        .map(|(index, results)| scenario.trial_record(index, results))
        .collect();
    Ok(summarise(scenario.clone(), methods.to_vec(), trials))
}

/// Builds the report from per-trial records (in index order).
pub fn summarise(scenario: Scenario, methods: Vec<Method>, trials: Vec<TrialRecord>) -> EvalReport {
    let average = scenario.metric.average;
    let common: Vec<bool> = trials
        .iter()
        .map(|t| t.results.iter().all(|r| !r.lost))
        .collect();
    let summary = methods
        .iter()
        .enumerate()
        .map(|(m, &method)| {
            let results = || trials.iter().map(move |t| &t.results[m]);
            let common_results = || {
                trials
                    .iter()
                    .zip(&common)
                    .filter(|(_, c)| **c)
                    .map(move |(t, _)| &t.results[m])
            };
            let lost = results().filter(|r| r.lost).count();
            MethodSummary {
                method,
                lost,
                lost_fraction: lost as f64 / trials.len().max(1) as f64,
                control: Stats::of(results().map(|r| r.control.get(average))),
                estimation: Stats::of(results().map(|r| r.estimation.get(average))),
                control_common: Stats::of(common_results().map(|r| r.control.get(average))),
                estimation_common: Stats::of(common_results().map(|r| r.estimation.get(average))),
            }
        })
        .collect();
    EvalReport {
        format_version: FORMAT_VERSION,
        sweep_label: scenario.sweep_label().map(str::to_string),
        scenario,
        methods,
        average,
        trials,
        summary,
        common_trials: common.iter().filter(|c| **c).count(),
    }
}
