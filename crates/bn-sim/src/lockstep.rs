//! The LSTM, with any controller, for many trials stepped in lock step: at
//! each step the windows of all trials in a chunk go through the network as
//! one batch ([`BatchedLstm`]), which loads each weight once for several
//! windows.
//! [`summarize_trials`](crate::runner::summarize_trials) (so `evaluate` and
//! the wheel alike) runs the LSTM this way unless
//! [`Models::lockstep_batch`](crate::Models::lockstep_batch) is 1; the
//! per-trial path ([`Method::run_trial`](crate::Method::run_trial)) is the
//! batch-1 (firmware) path.
//!
//! The batched kernel sums every gate in the batch-1 order, so the two paths
//! give the same bits, for any chunk size and thread count (the runner's
//! tests check the closed loop at H = 64 and H = 256).

use bn_estimators::lstm::batch::{BatchWorkspace, BatchedLstm};
use bn_estimators::lstm::{INPUT_SIZE, LoadedModel, OUTPUT_SIZE, ObservationWindow, Rotation};

use crate::episode::{Episode, Measurement, StepRecorder};
use crate::error::SimError;
use crate::method::Method;
use crate::metrics::TrialSummary;
use crate::models::Models;
use crate::scenario::Scenario;

/// Runs the LSTM with a controller over chunks of trials in lock step.
#[derive(Debug, Clone)]
pub struct LstmLockstep<'m> {
    loaded: &'m LoadedModel,
    batched: BatchedLstm,
    method: Method,
}

impl<'m> LstmLockstep<'m> {
    /// Prepares the batched network for `loaded` (copies its weights once),
    /// with the paper's controller ([`Method::LSTM`]).
    pub fn new(loaded: &'m LoadedModel) -> Self {
        Self::with_method(loaded, Method::LSTM)
    }

    /// As [`new`](Self::new), with `method`'s controller (built per trial
    /// from the scenario's `[controllers.NAME]` table, as the per-trial
    /// runner builds it); `method`'s estimator is taken to be the LSTM.
    pub fn with_method(loaded: &'m LoadedModel, method: Method) -> Self {
        Self {
            loaded,
            batched: BatchedLstm::new(&loaded.model),
            method,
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

        let mut episodes: Vec<Episode<'_>> =
            indices.iter().map(|&i| Episode::new(scenario, i)).collect();
        let mut windows = vec![ObservationWindow::new(config, p_hat0)?; n];
        let models = Models::default();
        let mut controllers = (0..n)
            .map(|_| self.method.build_controller(scenario, &models))
            .collect::<Result<Vec<_>, _>>()?;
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
