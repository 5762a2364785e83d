//! Running many trials of one method: the one execution policy that
//! [`evaluate`](crate::eval::evaluate) (the CLI) and the wheel's
//! `summarize` share.
//!
//! [`summarize_trials`] picks the runner by a documented rule:
//! - Deghat's own pair without mixing, with an exact sensor and no
//!   `[standoff]` metrics: the lane runner ([`batch`](crate::batch)),
//!   eight trials in lock step, bit-identical to the per-trial runner;
//! - the built-in LSTM estimator with any controller, without mixing, when
//!   [`Models::effective_lockstep_batch`] is above 1 (the default): the
//!   lock-step runner
//!   ([`lockstep`](crate::lockstep)), one batched network call per step,
//!   bit-identical to the per-trial runner;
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

/// The bytes of the summaries of `trials` trials, as [`summarize_trials`]
/// returns them: `trials × size_of::<TrialSummary>()`. `None` when that
/// overflows `u64`.
pub fn summaries_bytes(trials: usize) -> Option<u64> {
    crate::limits::product(&[trials, core::mem::size_of::<TrialSummary>()])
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
pub fn runner_for(
    scenario: &Scenario,
    method: Method,
    models: &Models,
    truth_probability: Option<f64>,
) -> RunnerKind {
    if truth_probability.is_some() || method.runs_as_team(scenario) || scenario.has_scans() {
        return RunnerKind::PerTrial;
    }
    // The built-in entries themselves, not entries that share their names.
    // The lanes model an exact sensor only, and no stand-off metrics.
    if method.is(Method::DEGHAT)
        && scenario.sensor.is_perfect()
        && scenario.standoff.is_none()
        && !scenario.has_scans()
    {
        return RunnerKind::Lanes;
    }
    let batch = models.effective_lockstep_batch();
    if core::ptr::eq(method.estimator(), Method::LSTM.estimator()) && batch > 1 {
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
    summarize_checked(
        scenario,
        method,
        models,
        truth_probability,
        indices,
        on_progress,
    )
}

/// A runner of one chunk of trials.
type ChunkRun<'a> = dyn Fn(&[usize]) -> Result<Vec<TrialSummary>, SimError> + Sync + 'a;

/// [`summarize_trials`] for a request [`check_request`] has accepted.
pub(crate) fn summarize_checked(
    scenario: &Scenario,
    method: Method,
    models: &Models,
    truth_probability: Option<f64>,
    indices: &[usize],
    on_progress: &(dyn Fn(usize) + Sync),
) -> Result<Vec<TrialSummary>, SimError> {
    // Chunks of `width` trials through `run`, in parallel, flattened in order.
    let in_chunks = |width: usize, run: &ChunkRun<'_>| {
        let groups = par_map(indices.chunks(width).collect(), |chunk: &[usize]| {
            let r = run(chunk);
            on_progress(chunk.len());
            r
        })?;
        Ok(groups.into_iter().flatten().collect())
    };
    match runner_for(scenario, method, models, truth_probability) {
        RunnerKind::Lanes => in_chunks(crate::batch::LANES, &|chunk| {
            crate::batch::deghat_summaries(scenario, chunk)
        }),
        RunnerKind::Lockstep(batch) => {
            let runner = LstmLockstep::with_method(models.check_lstm(scenario)?, method);
            in_chunks(batch, &|chunk| runner.run::<()>(scenario, chunk, None))
        }
        RunnerKind::PerTrial => par_map(indices.to_vec(), |index| {
            let r = method.run_trial_mixed(scenario, models, index, truth_probability, &mut ());
            on_progress(1);
            r
        }),
    }
}

#[cfg(test)]
mod tests {
    use alloc::sync::Arc;

    use bn_estimators::LstmModel;
    use bn_estimators::lstm::{LoadedModel, ModelConfig};

    use std::path::Path;

    use super::*;

    /// The shipped H = 64 model embedded in H = 256: the extra units have
    /// zero weights and biases (their cell stays 0, their output 0) and the
    /// head ignores them, so the network computes the trained estimator —
    /// a closed loop that behaves like the shipped one — with H = 256 work.
    fn model_h256() -> LoadedModel {
        let path = concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../../weights/lstm-h64.safetensors"
        );
        let small = LoadedModel::from_safetensors(&std::fs::read(path).unwrap()).unwrap();
        let (h0, h) = (small.model.hidden_size(), 256);
        let (w_ih, w_hh) = small.model.gate_weights_pytorch();
        let [_, _, b_ih, b_hh, head_w, head_b] = small.model.tensors();
        let (mut ih, mut hh) = (vec![0.0; 4 * h * 4], vec![0.0; 4 * h * h]);
        let (mut bi, mut bh, mut head) = (vec![0.0; 4 * h], vec![0.0; 4 * h], vec![0.0; 4 * h]);
        for q in 0..4 {
            for j in 0..h0 {
                let (old, new) = (q * h0 + j, q * h + j);
                ih[new * 4..new * 4 + 4].copy_from_slice(&w_ih[old * 4..old * 4 + 4]);
                hh[new * h..new * h + h0].copy_from_slice(&w_hh[old * h0..old * h0 + h0]);
                bi[new] = b_ih[old];
                bh[new] = b_hh[old];
            }
            head[q * h..q * h + h0].copy_from_slice(&head_w[q * h0..q * h0 + h0]);
        }
        let model = LstmModel::from_pytorch(h, &ih, &hh, bi, bh, head, head_b.to_vec()).unwrap();
        LoadedModel {
            model,
            config: ModelConfig {
                hidden_size: h,
                ..small.config
            },
            training_config: String::new(),
        }
    }

    #[test]
    fn parsed_names_take_the_built_in_runners() {
        let r = crate::method::Registry::builtin();
        let models = Models::default();
        let s = Scenario::preset("nonholonomic").unwrap();
        let deghat = r.method("deghat").unwrap();
        assert_eq!(runner_for(&s, deghat, &models, None), RunnerKind::Lanes);
        let mut noisy = s.clone();
        noisy.sensor.bearing_std = 0.01;
        assert_eq!(
            runner_for(&noisy, deghat, &models, None),
            RunnerKind::PerTrial
        );
        assert_eq!(
            runner_for(&s, deghat, &models, Some(0.5)),
            RunnerKind::PerTrial
        );
        let pair = r.method("deghat+torok").unwrap();
        assert_eq!(runner_for(&s, pair, &models, None), RunnerKind::PerTrial);
    }

    /// The lock-step runner (one batched network call per step) and the
    /// per-trial batch-1 kernel give the same bits in closed loop, whatever
    /// the chunk size: at H = 256 (two column blocks and several gate tiles
    /// in the batched kernel), with the shipped H = 64 model and with it as
    /// a zero-pad (partial-window) model, for the paper's pair and for the
    /// LSTM with the exact orbit law.
    #[test]
    fn lockstep_equals_the_per_trial_lstm_bit_for_bit() {
        let mut scenario = Scenario::preset("nonholonomic").unwrap();
        scenario.trials = 7;
        scenario.steps = 300;
        let path = concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../../weights/lstm-h64.safetensors"
        );
        let small = Models::with_lstm_file(Path::new(path)).unwrap();
        let loaded = Arc::new(model_h256());
        let indices: Vec<usize> = (0..7).collect();
        let bits = |s: &TrialSummary| {
            [
                s.control.whole,
                s.estimation.whole,
                s.control.last,
                s.estimation.last,
            ]
            .map(f64::to_bits)
        };
        // The shipped network as a zero-pad model: estimates from step 0.
        let mut padded = (**small.lstm.as_ref().unwrap()).clone();
        padded.config.partial_windows = bn_estimators::lstm::PartialWindows::ZeroPad;
        for lstm in [
            small.lstm.clone().unwrap(),
            loaded.clone(),
            Arc::new(padded),
        ] {
            let with = |lockstep_batch| Models {
                lstm: Some(lstm.clone()),
                lockstep_batch,
            };
            let auto = with(0).effective_lockstep_batch();
            let want = if lstm.config.hidden_size == 256 {
                48
            } else {
                24
            };
            assert_eq!(
                auto, want,
                "the kernel's group at H {}",
                lstm.config.hidden_size
            );
            assert_eq!(
                runner_for(&scenario, Method::LSTM, &with(0), None),
                RunnerKind::Lockstep(auto)
            );
            // The paper's pair, and the LSTM with another controller.
            let exact = crate::method::Registry::builtin()
                .method("lstm+exact-orbit")
                .unwrap();
            assert_eq!(
                runner_for(&scenario, exact, &with(0), None),
                RunnerKind::Lockstep(auto)
            );
            for method in [Method::LSTM, exact] {
                let run = |batch| {
                    summarize_trials(&scenario, method, &with(batch), None, &indices, &|_| {})
                        .unwrap()
                };
                let per_trial = run(1);
                for batch in [0, 3, 7] {
                    let lockstep = run(batch);
                    for (x, y) in per_trial.iter().zip(&lockstep) {
                        assert_eq!(
                            bits(x),
                            bits(y),
                            "{method} H {} batch {batch}",
                            lstm.config.hidden_size
                        );
                        assert_eq!(x.lost, y.lost);
                    }
                }
            }
        }
        let a = summarize_trials(
            &scenario,
            Method::LSTM,
            &Models {
                lstm: Some(loaded),
                lockstep_batch: 1,
            },
            None,
            &indices,
            &|_| {},
        )
        .unwrap();
        // The embedded model is the shipped estimator: it tracks (the loop
        // would not behave otherwise) within rounding of the H = 64 run.
        let c = summarize_trials(&scenario, Method::LSTM, &small, None, &indices, &|_| {}).unwrap();
        for (x, y) in a.iter().zip(&c) {
            assert!(x.control.last < 2.0, "the loop tracks: {}", x.control.last);
            let rel = (x.estimation.whole - y.estimation.whole).abs() / y.estimation.whole;
            assert!(rel < 1e-3, "H = 256 embedding vs H = 64: {rel:e}");
        }
    }
}
