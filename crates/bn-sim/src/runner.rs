//! Running many trials of one method: the one execution policy that
//! [`evaluate`](crate::eval::evaluate) (the CLI) and the wheel's
//! `summarize` share.
//!
//! [`summarize_trials`] picks the runner by a documented rule:
//! - Deghat's own pair without mixing: the lane runner ([`batch`](crate::batch)),
//!   eight trials in lock step, bit-identical to the per-trial runner;
//! - the LSTM without mixing, when [`Models::effective_lockstep_batch`] is
//!   above 1 (by default from H = 256): the lock-step runner
//!   ([`lockstep`](crate::lockstep)), one batched network call per step;
//! - anything else: trial by trial through [`Method::run_trial_mixed`].
//!
//! Trials run in parallel on the current rayon pool (feature `parallel`).
//! Each depends only on `(seed, index)` and results come back in index
//! order, so the output is the same for any thread count.

use alloc::vec::Vec;

use crate::error::{SimError, invalid};
use crate::lockstep::LstmLockstep;
use crate::method::Method;
use crate::metrics::TrialSummary;
use crate::models::Models;
use crate::scenario::Scenario;

/// Maps `f` over `items` in order, in parallel with the `parallel` feature.
pub fn par_map<T, R, F>(items: Vec<T>, f: F) -> Result<Vec<R>, SimError>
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

/// The runner [`summarize_trials`] uses for a method.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RunnerKind {
    /// Trial by trial.
    PerTrial,
    /// Deghat's lane runner, bit-identical to per trial.
    Lanes,
    /// The lock-step LSTM over chunks of this many trials.
    Lockstep(usize),
}

/// The runner for `method`: see the module's rule.
pub fn runner_for(method: Method, models: &Models, truth_probability: Option<f64>) -> RunnerKind {
    if truth_probability.is_some() {
        return RunnerKind::PerTrial;
    }
    if method == Method::DEGHAT {
        return RunnerKind::Lanes;
    }
    let batch = models.effective_lockstep_batch();
    if method == Method::LSTM && batch > 1 {
        return RunnerKind::Lockstep(batch);
    }
    RunnerKind::PerTrial
}

/// Checks a request for trials `indices` of `scenario` with `method`: the
/// scenario, the mixing probability, the indices, and the method's
/// parameters and weights (built once, before any trial runs).
pub fn check_request(
    scenario: &Scenario,
    method: Method,
    models: &Models,
    truth_probability: Option<f64>,
    indices: &[usize],
) -> Result<(), SimError> {
    scenario.validate()?;
    if let Some(s) = truth_probability
        && !s.is_finite()
    {
        return Err(invalid("truth_probability", "must be finite"));
    }
    if let Some(&bad) = indices.iter().find(|&&i| i >= scenario.trials) {
        return Err(invalid(
            "trial index",
            alloc::format!("{bad} is not below trials = {}", scenario.trials),
        ));
    }
    method.check(scenario, models)
}

/// Each trial's summary for trials `indices` of `scenario` with `method`,
/// in order (what `bn-cli eval` reports per trial). With
/// `truth_probability = Some(s)` the controller acts on the ground truth
/// with probability `s` at each step. `on_progress(n)` is called from
/// worker threads as `n` more trials finish.
pub fn summarize_trials(
    scenario: &Scenario,
    method: Method,
    models: &Models,
    truth_probability: Option<f64>,
    indices: &[usize],
    on_progress: &(dyn Fn(usize) + Sync),
) -> Result<Vec<TrialSummary>, SimError> {
    check_request(scenario, method, models, truth_probability, indices)?;
    match runner_for(method, models, truth_probability) {
        RunnerKind::Lanes => {
            let chunks: Vec<&[usize]> = indices.chunks(crate::batch::LANES).collect();
            let groups = par_map(chunks, |chunk| {
                let r = crate::batch::deghat_summaries(scenario, chunk);
                on_progress(chunk.len());
                r
            })?;
            Ok(groups.into_iter().flatten().collect())
        }
        RunnerKind::Lockstep(batch) => {
            let runner = LstmLockstep::new(models.check_lstm(scenario)?);
            let chunks: Vec<&[usize]> = indices.chunks(batch).collect();
            let groups = par_map(chunks, |chunk| {
                let r = runner.run::<()>(scenario, chunk, None);
                on_progress(chunk.len());
                r
            })?;
            Ok(groups.into_iter().flatten().collect())
        }
        RunnerKind::PerTrial => par_map(indices.to_vec(), |index| {
            let r = method.run_trial_mixed(scenario, models, index, truth_probability, &mut ());
            on_progress(1);
            r
        }),
    }
}
