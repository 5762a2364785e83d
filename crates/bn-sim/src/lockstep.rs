//! The LSTM method for many trials stepped in lock step: at each step the
//! windows of all trials in a chunk go through the network as one batch, so
//! the window × hidden work becomes matrix–matrix products
//! ([`BatchedLstm`]). [`evaluate`](crate::eval::evaluate) runs the LSTM this
//! way when [`Models::effective_lockstep_batch`](crate::Models::effective_lockstep_batch)
//! is above 1 (by default from H = 256 up, where it is several times faster);
//! the per-trial path ([`Method::run_trial`](crate::Method::run_trial)) is the
//! batch-1 (firmware) path.
//!
//! The two paths compute the same estimator but sum in different orders, so
//! they agree to rounding (≈1e-7 relative per window), which the closed loop
//! can amplify over a trial. Lock step is deterministic for a given chunk
//! size and any thread count; a trial's result can change at rounding level
//! with the chunk it shares (the GEMM kernel depends on the batch width).

use bn_control::TorokController;
use bn_estimators::lstm::batch::{BatchWorkspace, BatchedLstm};
use bn_estimators::lstm::{INPUT_SIZE, LoadedModel, OUTPUT_SIZE, ObservationWindow, Rotation};

use crate::episode::{Episode, Measurement, StepRecorder};
use crate::error::SimError;
use crate::metrics::TrialSummary;
use crate::scenario::Scenario;

/// Runs the LSTM method over chunks of trials in lock step.
#[derive(Debug, Clone)]
pub struct LstmLockstep<'m> {
    loaded: &'m LoadedModel,
    batched: BatchedLstm,
}

impl<'m> LstmLockstep<'m> {
    /// Prepares the batched network for `loaded` (copies its weights once).
    pub fn new(loaded: &'m LoadedModel) -> Self {
        Self {
            loaded,
            batched: BatchedLstm::new(&loaded.model),
        }
    }

    /// Runs `indices` of `scenario` together and returns their summaries in
    /// order; `recorders[i]` (if given) sees every step of `indices[i]`.
    pub fn run<R: StepRecorder>(
        &self,
        scenario: &Scenario,
        indices: &[usize],
        mut recorders: Option<&mut [R]>,
    ) -> Result<Vec<TrialSummary>, SimError> {
        let config = self.loaded.config;
        let l = config.horizon;
        let n = indices.len();
        let ring_len = ObservationWindow::ring_len(l);
        let p_hat0 = scenario.initial_estimate();
        let gains = scenario.gains();

        let mut episodes: Vec<Episode<'_>> =
            indices.iter().map(|&i| Episode::new(scenario, i)).collect();
        let mut windows = vec![ObservationWindow::new(config, p_hat0)?; n];
        let mut controllers = vec![TorokController::new(gains, scenario.warmup_steps)?; n];
        let mut rings = vec![0.0f32; n * ring_len];
        let mut inputs = vec![[0.0f32; INPUT_SIZE]; n * l];
        let mut outputs = vec![[0.0f32; OUTPUT_SIZE]; n];
        let mut measured: Vec<Option<Measurement>> = vec![None; n];
        let mut slots: Vec<Option<(usize, Rotation)>> = vec![None; n];
        let mut workspace = BatchWorkspace::default();

        for _ in 0..scenario.steps {
            let mut ready = 0;
            for b in 0..n {
                let m = episodes[b].measure();
                let ring = &mut rings[b * ring_len..(b + 1) * ring_len];
                slots[b] = if windows[b].push(ring, &m.observation) {
                    let rotation =
                        windows[b].write_inputs(ring, &mut inputs[ready * l..(ready + 1) * l]);
                    ready += 1;
                    Some((ready - 1, rotation))
                } else {
                    None
                };
                measured[b] = Some(m);
            }
            if ready > 0 {
                self.batched.forward(
                    &inputs[..ready * l],
                    l,
                    &mut outputs[..ready],
                    &mut workspace,
                )?;
            }
            for b in 0..n {
                let Some(m) = measured[b].take() else {
                    continue;
                };
                let estimate = match slots[b] {
                    Some((slot, rotation)) => windows[b].finish(&outputs[slot], rotation),
                    None => windows[b].held(&m.observation.agent_position),
                };
                match recorders.as_deref_mut() {
                    Some(recs) => episodes[b].act(&m, estimate, &mut controllers[b], &mut recs[b]),
                    None => episodes[b].act(&m, estimate, &mut controllers[b], &mut ()),
                }
            }
        }
        Ok(episodes.iter().map(Episode::summary).collect())
    }
}

#[cfg(test)]
mod tests {
    use alloc::sync::Arc;

    use bn_estimators::LstmModel;
    use bn_estimators::lstm::ModelConfig;

    use std::path::Path;

    use super::*;
    use crate::method::Method;
    use crate::models::Models;
    use crate::runner::summarize_trials;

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

    /// The lock-step runner (one batched GEMM per step) and the per-trial
    /// batch-1 kernel compute the same estimator but sum in different
    /// orders: they agree to rounding per window, which the closed loop can
    /// amplify. At H = 256 (where `evaluate` and the wheel switch to lock
    /// step) the per-trial means agree within 1e-4 relative.
    #[test]
    fn lockstep_agrees_with_the_per_trial_lstm_at_h256() {
        let mut scenario = Scenario::preset("nonholonomic").unwrap();
        scenario.trials = 6;
        scenario.steps = 300;
        let loaded = Arc::new(model_h256());
        let per_trial = Models {
            lstm: Some(loaded.clone()),
            lockstep_batch: 1,
        };
        let auto = Models {
            lstm: Some(loaded),
            lockstep_batch: 0,
        };
        assert_eq!(
            crate::runner::runner_for(Method::LSTM, &auto, None),
            crate::runner::RunnerKind::Lockstep(crate::models::AUTO_LOCKSTEP_BATCH)
        );
        let indices: Vec<usize> = (0..6).collect();
        let a =
            summarize_trials(&scenario, Method::LSTM, &per_trial, None, &indices, &|_| {}).unwrap();
        let b = summarize_trials(&scenario, Method::LSTM, &auto, None, &indices, &|_| {}).unwrap();
        let mut worst = 0.0f64;
        for (x, y) in a.iter().zip(&b) {
            for (p, q) in [
                (x.control.whole, y.control.whole),
                (x.estimation.whole, y.estimation.whole),
                (x.control.last, y.control.last),
                (x.estimation.last, y.estimation.last),
            ] {
                assert!(p.is_finite() && q.is_finite());
                worst = worst.max((p - q).abs() / p.abs().max(1e-3));
            }
            assert_eq!(x.lost, y.lost);
        }
        std::eprintln!("lock step vs per trial at H = 256: {worst:e} relative at worst");
        assert!(worst < 1e-4, "lock step vs per trial: {worst:e} relative");
        // The embedded model is the shipped estimator: it tracks (the loop
        // would not behave otherwise) within rounding of the H = 64 run.
        let path = concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../../weights/lstm-h64.safetensors"
        );
        let small = Models::with_lstm_file(Path::new(path)).unwrap();
        let c = summarize_trials(&scenario, Method::LSTM, &small, None, &indices, &|_| {}).unwrap();
        for (x, y) in a.iter().zip(&c) {
            assert!(x.control.last < 2.0, "the loop tracks: {}", x.control.last);
            let rel = (x.estimation.whole - y.estimation.whole).abs() / y.estimation.whole;
            assert!(rel < 1e-3, "H = 256 embedding vs H = 64: {rel:e}");
        }
    }
}
