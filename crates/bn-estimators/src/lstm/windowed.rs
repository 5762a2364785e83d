//! The paper's windowed LSTM estimator: the last `l` observations, re-run
//! from a zero state at every step.

use crate::error::EstimatorError;
use crate::estimator::Estimator;
use crate::math::Vec2;
use crate::observation::{Estimate, Observation};

use super::config::ModelConfig;
use super::model::{INPUT_SIZE, LstmModel};
use super::weights_error::WeightsError;
use super::window::ObservationWindow;

/// The LSTM estimator of the paper (spec §3), as an [`Estimator`].
///
/// Each update pushes `O(k) = [φ(k), v_A(k)]` into an
/// [`ObservationWindow`] of the last `l` observations. Once it is full, the
/// whole window is rotated into the model's [`Frame`](super::Frame),
/// normalised, run through the network from a zero state, de-normalised and
/// rotated back. Before that (the first `l − 1` steps) the estimate is held
/// at `p̂_T(0)` with `v̂_T = 0`, and the paper's controller acts tangentially
/// only; a model trained on partial windows
/// ([`PartialWindows::ZeroPad`](super::PartialWindows)) instead runs the
/// window so far, left-padded with zero rows, from the first step on.
///
/// A non-finite bearing or agent velocity repeats the last finite one in
/// the window (see [`ObservationWindow`]); the agent position is not an
/// input, so a non-finite one matters only while the estimate is held,
/// where that step fails with `EstimatorError::NonFiniteObservation`. The
/// estimator fails for nothing else.
///
/// All memory is one caller-provided `f32` buffer `B` of at least
/// [`buffer_len`](Self::buffer_len) elements (a `Vec` on a host, an array on
/// a microcontroller), so an update never allocates and never panics.
#[derive(Debug, Clone)]
pub struct WindowedLstm<W, B> {
    model: LstmModel<W>,
    window: ObservationWindow,
    buffer: B,
}

impl<W: AsRef<[f32]>, B: AsRef<[f32]> + AsMut<[f32]>> WindowedLstm<W, B> {
    /// `f32` elements of buffer needed for hidden size `hidden` and window
    /// `horizon`: the ring and the network's input window (`4 l` each) and
    /// the network's scratch (`6 H`).
    pub const fn buffer_len(hidden: usize, horizon: usize) -> usize {
        2 * INPUT_SIZE * horizon + 6 * hidden
    }

    /// Builds the estimator. `config` must match the model (hidden size);
    /// `initial_position` is `p̂_T(0)`, held until the window is full.
    pub fn new(
        model: LstmModel<W>,
        config: ModelConfig,
        buffer: B,
        initial_position: Vec2,
    ) -> Result<Self, WeightsError> {
        let window = ObservationWindow::new(config, initial_position)?;
        if config.hidden_size != model.hidden_size() {
            return Err(WeightsError::Mismatch { key: "hidden_size" });
        }
        let needed = Self::buffer_len(config.hidden_size, config.horizon);
        if buffer.as_ref().len() < needed {
            return Err(WeightsError::BufferTooSmall {
                needed,
                got: buffer.as_ref().len(),
            });
        }
        Ok(Self {
            model,
            window,
            buffer,
        })
    }

    /// The model's configuration.
    pub fn config(&self) -> &ModelConfig {
        self.window.config()
    }

    /// The network.
    pub fn model(&self) -> &LstmModel<W> {
        &self.model
    }

    /// True once the network runs: after `l` observations, or from the
    /// first for a model trained on partial windows.
    pub fn is_ready(&self) -> bool {
        self.window.is_ready()
    }
}

impl<W: AsRef<[f32]>, B: AsRef<[f32]> + AsMut<[f32]>> Estimator for WindowedLstm<W, B> {
    fn step(&mut self, obs: &Observation) -> Result<Estimate, EstimatorError> {
        let ring_len = ObservationWindow::ring_len(self.window.config().horizon);
        let Some((ring, rest)) = self.buffer.as_mut().split_at_mut_checked(ring_len) else {
            return Ok(self.window.held(&obs.agent_position));
        };
        if !self.window.push(ring, obs) {
            // The held estimate is relative to the agent: none without one.
            crate::filter::gaussian::check_agent_position(obs)?;
            return Ok(self.window.held(&obs.agent_position));
        }
        let Some((inputs, scratch)) = rest.split_at_mut_checked(ring_len) else {
            return Ok(self.window.held(&obs.agent_position));
        };
        let (inputs, _) = inputs.as_chunks_mut::<INPUT_SIZE>();
        let rotation = self.window.write_inputs(ring, inputs);
        Ok(match self.model.forward(inputs, scratch) {
            Ok(raw) => self.window.finish(&raw, rotation),
            Err(_) => self.window.held(&obs.agent_position),
        })
    }

    fn reset(&mut self) {
        self.window.reset();
    }
}

#[cfg(test)]
mod tests {
    use alloc::vec;
    use alloc::vec::Vec;

    use super::*;
    use crate::filter::testing::{NON_FINITE_POSITIONS, cv_observations, feed};
    use crate::lstm::LoadedModel;

    /// The H = 16, l = 30 parity fixture.
    fn fixture() -> LoadedModel {
        LoadedModel::from_safetensors(include_bytes!("../../tests/data/lstm_h16_l30.safetensors"))
            .expect("the committed fixture loads")
    }

    fn lstm(m: &LoadedModel) -> WindowedLstm<&[f32], Vec<f32>> {
        let c = m.config;
        let buffer =
            vec![0.0; WindowedLstm::<&[f32], Vec<f32>>::buffer_len(c.hidden_size, c.horizon)];
        WindowedLstm::new(m.model.view(), c, buffer, Vec2::new(5.0, 0.0)).expect("builds")
    }

    /// A non-finite agent velocity is held at the last finite one (as a
    /// missing bearing is): every step stays finite, and the run is that of
    /// the observations with the last velocity in its place. A non-finite
    /// agent position does not enter the window: once it is full, nothing
    /// changes; while it fills, only that step's held estimate is not
    /// finite (there is no agent to be relative to).
    #[test]
    fn a_non_finite_agent_input_holds_the_last_one() {
        let m = fixture();
        let l = m.config.horizon;
        let observations = cv_observations(3 * l, 7);
        let reference = feed(lstm(&m), &observations);
        assert!(reference.iter().all(|r| r.is_ok_and(|e| e.is_finite())));
        let at = 2 * l;
        for bad in NON_FINITE_POSITIONS {
            let mut spoiled = observations.clone();
            spoiled[at].agent_velocity = bad;
            let out = feed(lstm(&m), &spoiled);
            for (k, r) in out.iter().enumerate() {
                assert!(
                    r.is_ok_and(|e| e.is_finite()),
                    "step {k} after {bad:?}: {r:?}"
                );
            }
            let mut held = observations.clone();
            held[at].agent_velocity = observations[at - 1].agent_velocity;
            assert_eq!(out, feed(lstm(&m), &held), "velocity {bad:?}");
            // Once the spoiled step has left the window, the run is the
            // unspoiled one again.
            assert_eq!(out[at + l..], reference[at + l..]);

            let mut spoiled = observations.clone();
            spoiled[at].agent_position = bad;
            spoiled[1].agent_position = bad;
            let out = feed(lstm(&m), &spoiled);
            assert_eq!(
                out[1],
                Err(EstimatorError::NonFiniteObservation("agent position"))
            );
            assert_eq!(out[..1], reference[..1]);
            assert_eq!(out[2..], reference[2..], "position {bad:?}");
        }
    }

    /// A model whose metadata says `zero-pad` estimates from the first
    /// step (never the held `p̂_T(0)`), and from step `l − 1` on gives the
    /// same bits as the same network under the paper's rule.
    #[test]
    fn a_zero_pad_model_estimates_from_the_first_step() {
        let m = fixture();
        let l = m.config.horizon;
        let mut padded = m.clone();
        padded.config.partial_windows = crate::lstm::PartialWindows::ZeroPad;
        let observations = cv_observations(2 * l, 3);
        let hold = feed(lstm(&m), &observations);
        let early = feed(lstm(&padded), &observations);
        let held = Estimate::new(
            Vec2::new(5.0, 0.0) - observations[0].agent_position,
            Vec2::zeros(),
        );
        assert_eq!(hold[0], Ok(held));
        for k in 0..l - 1 {
            let e = early[k].expect("no error");
            assert!(e.is_finite(), "step {k}");
            assert_ne!(early[k], hold[k], "step {k} is estimated, not held");
        }
        assert_eq!(early[l - 1..], hold[l - 1..]);
    }
}
