//! The paper's windowed LSTM estimator: the last `l` observations, re-run
//! from a zero state at every step.

use crate::estimator::Estimator;
use crate::math::{Vec2, is_finite};
use crate::observation::{Estimate, Observation};

use super::config::{Frame, ModelConfig};
use super::model::{INPUT_SIZE, LstmModel};
use super::weights_error::WeightsError;

/// The LSTM estimator of the paper (spec §3), as an [`Estimator`].
///
/// Each update pushes `O(k) = [φ(k), v_A(k)]` into a ring buffer of the last
/// `l` observations. Once the ring is full, the whole window is rotated into
/// the model's [`Frame`], normalised, run through the network from a zero
/// state, de-normalised and rotated back. Before that (the first `l − 1`
/// steps) the estimate is held at `p̂_T(0)` with `v̂_T = 0`, and the paper's
/// controller acts tangentially only.
///
/// All memory is one caller-provided `f32` buffer `B` of at least
/// [`buffer_len`](Self::buffer_len) elements (a `Vec` on a host, an array on
/// a microcontroller), so an update never allocates and never panics.
///
/// A non-finite bearing (a missed measurement) repeats the last bearing; a
/// non-finite agent velocity is read as 0.
#[derive(Debug, Clone)]
pub struct WindowedLstm<W, B> {
    model: LstmModel<W>,
    config: ModelConfig,
    buffer: B,
    filled: usize,
    next: usize,
    held_position: Vec2,
    last_bearing: Vec2,
}

impl<W: AsRef<[f32]>, B: AsRef<[f32]> + AsMut<[f32]>> WindowedLstm<W, B> {
    /// `f32` elements of buffer needed for hidden size `hidden` and window
    /// `horizon`: the ring and the window (`4 l` each) and the network's
    /// scratch (`6 H`).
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
        config.validate()?;
        if config.hidden_size != model.hidden_size() {
            return Err(WeightsError::Mismatch { key: "hidden_size" });
        }
        if !is_finite(&initial_position) {
            return Err(WeightsError::Mismatch {
                key: "initial_position",
            });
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
            config,
            buffer,
            filled: 0,
            next: 0,
            held_position: initial_position,
            last_bearing: Vec2::new(1.0, 0.0),
        })
    }

    /// The model's configuration.
    pub fn config(&self) -> &ModelConfig {
        &self.config
    }

    /// The network.
    pub fn model(&self) -> &LstmModel<W> {
        &self.model
    }

    /// True once `l` observations have been seen.
    pub fn is_ready(&self) -> bool {
        self.filled >= self.config.horizon
    }

    fn held(&self, agent_position: &Vec2) -> Estimate {
        Estimate {
            relative_position: self.held_position - agent_position,
            target_velocity: Vec2::zeros(),
        }
    }
}

/// Rotation that maps `bearing` to `[1, 0]`, as `(cos, sin)` of its angle;
/// identity for a zero bearing.
#[inline]
fn rotation_to_bearing(frame: Frame, bearing: &Vec2) -> (f32, f32) {
    let n = bearing.norm();
    match frame {
        Frame::LatestBearing if n > 0.0 && n.is_finite() => (bearing.x / n, bearing.y / n),
        _ => (1.0, 0.0),
    }
}

impl<W: AsRef<[f32]>, B: AsRef<[f32]> + AsMut<[f32]>> Estimator for WindowedLstm<W, B> {
    fn update(&mut self, obs: &Observation) -> Estimate {
        let l = self.config.horizon;
        let bearing = if is_finite(&obs.bearing) {
            obs.bearing
        } else {
            self.last_bearing
        };
        self.last_bearing = bearing;
        let velocity = if is_finite(&obs.agent_velocity) {
            obs.agent_velocity
        } else {
            Vec2::zeros()
        };
        let buffer = self.buffer.as_mut();
        let (ring, rest) = buffer.split_at_mut(INPUT_SIZE * l);
        let (window, scratch) = rest.split_at_mut(INPUT_SIZE * l);
        let (ring, _) = ring.as_chunks_mut::<INPUT_SIZE>();
        let (window, _) = window.as_chunks_mut::<INPUT_SIZE>();
        if let Some(slot) = ring.get_mut(self.next) {
            *slot = [bearing.x, bearing.y, velocity.x, velocity.y];
        }
        self.next = if self.next + 1 >= l { 0 } else { self.next + 1 };
        self.filled = self.filled.saturating_add(1);
        if self.filled < l {
            return self.held(&obs.agent_position);
        }

        // Rotate (x' = R x with R = [[c, s], [-s, c]]), then normalise.
        let (c, s) = rotation_to_bearing(self.config.frame, &bearing);
        let norm = &self.config.normalization;
        let (oldest, newest) = ring.split_at(self.next);
        for (dst, src) in window.iter_mut().zip(newest.iter().chain(oldest)) {
            let rotated = [
                c * src[0] + s * src[1],
                -s * src[0] + c * src[1],
                c * src[2] + s * src[3],
                -s * src[2] + c * src[3],
            ];
            for k in 0..INPUT_SIZE {
                dst[k] = (rotated[k] - norm.input_offset[k]) / norm.input_scale[k];
            }
        }
        let Ok(raw) = self.model.forward(window, scratch) else {
            return self.held(&obs.agent_position);
        };
        let mut y = [0.0f32; 4];
        for k in 0..4 {
            y[k] = raw[k] * norm.output_scale[k] + norm.output_offset[k];
        }
        // Back to the world frame with Rᵀ.
        Estimate {
            relative_position: Vec2::new(c * y[0] - s * y[1], s * y[0] + c * y[1]),
            target_velocity: Vec2::new(c * y[2] - s * y[3], s * y[2] + c * y[3]),
        }
    }

    fn reset(&mut self) {
        self.filled = 0;
        self.next = 0;
        self.last_bearing = Vec2::new(1.0, 0.0);
    }
}
