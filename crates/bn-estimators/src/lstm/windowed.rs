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
/// only.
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

    /// True once `l` observations have been seen.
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
