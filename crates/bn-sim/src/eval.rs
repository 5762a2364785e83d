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
//! per-trial averages. The report holds no timings, so it is bit-identical
//! for any thread count.

use serde::{Deserialize, Serialize};

use crate::error::SimError;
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
    Ok(TrialRecord {
        index,
        sweep_value: scenario
            .target
            .sweep(index, scenario.trials)
            .map(|(_, v)| v),
        results,
    })
}

/// Runs every trial of `scenario` for every method and summarises.
///
/// Trials run in parallel on the current rayon pool (feature `parallel`);
/// wrap the call in `ThreadPool::install` to choose the thread count. Each
/// trial depends only on `(seed, index)` and results are gathered in index
/// order, so the report is the same for any thread count. `on_trial_done` is
/// called once per finished trial, from worker threads.
pub fn evaluate(
    scenario: &Scenario,
    methods: &[Method],
    models: &Models,
    on_trial_done: &(dyn Fn() + Sync),
) -> Result<EvalReport, SimError> {
    scenario.validate()?;
    if methods.is_empty() {
        return Err(SimError::NoMethods);
    }
    if methods.iter().any(|m| m.needs_lstm()) {
        models.check_lstm(scenario)?;
    }
    let one = |index: usize| {
        let record = run_trial(scenario, methods, models, index);
        on_trial_done();
        record
    };
    #[cfg(feature = "parallel")]
    let trials: Vec<TrialRecord> = {
        use rayon::prelude::*;
        (0..scenario.trials)
            .into_par_iter()
            .with_min_len(1)
            .map(one)
            .collect::<Result<_, _>>()?
    };
    #[cfg(not(feature = "parallel"))]
    let trials: Vec<TrialRecord> = (0..scenario.trials).map(one).collect::<Result<_, _>>()?;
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
