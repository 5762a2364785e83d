//! The observation window of the LSTM method: a ring buffer of the last `l`
//! observations, and the frame rotation and normalisation that turn it into
//! network inputs and the network's outputs back into an estimate.
//!
//! [`WindowedLstm`](super::WindowedLstm) uses it with one network call per
//! update; a simulator stepping many trials in lock step uses it to fill one
//! batch for [`BatchedLstm`](super::batch::BatchedLstm) (feature `alloc`).

use crate::math::{Vec2, is_finite};
use crate::observation::{Estimate, Observation};

use super::config::{Frame, ModelConfig, PartialWindows};
use super::model::{INPUT_SIZE, OUTPUT_SIZE};
use super::weights_error::WeightsError;

/// The rotation `R` applied to a window, as `(cos, sin)` of the latest
/// bearing's angle: `x' = R x` with `R = [[c, s], [−s, c]]` maps that bearing
/// to `[1, 0]`. The identity in the world frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Rotation {
    cos: f32,
    sin: f32,
}

impl Rotation {
    /// No rotation.
    pub const IDENTITY: Self = Self { cos: 1.0, sin: 0.0 };

    /// The rotation for `frame` given the latest bearing (identity for a zero
    /// or non-finite bearing, or in the world frame).
    pub fn for_frame(frame: Frame, bearing: &Vec2) -> Self {
        let n = bearing.norm();
        match frame {
            Frame::LatestBearing if n > 0.0 && n.is_finite() => Self {
                cos: bearing.x / n,
                sin: bearing.y / n,
            },
            _ => Self::IDENTITY,
        }
    }

    #[inline]
    fn apply(&self, x: f32, y: f32) -> (f32, f32) {
        (self.cos * x + self.sin * y, -self.sin * x + self.cos * y)
    }

    #[inline]
    fn apply_inverse(&self, x: f32, y: f32) -> (f32, f32) {
        (self.cos * x - self.sin * y, self.sin * x + self.cos * y)
    }
}

/// The state of the last `l` observations `[φ, v_A]`, kept in a ring buffer
/// of `4 l` floats that the caller owns and passes to every call (the same
/// slice each time), plus what is needed to turn them into network inputs.
///
/// A non-finite bearing (a missed measurement) repeats the last finite
/// bearing, and a non-finite agent velocity the last finite velocity (0
/// before any), so a window never holds a non-finite input. The agent
/// position is not an input: it enters only the estimate [`held`]
/// (`p̂_T(0) − p_A`) until `l` observations have been seen, with
/// `v̂_T = 0`.
///
/// [`held`]: Self::held
#[derive(Debug, Clone)]
pub struct ObservationWindow {
    config: ModelConfig,
    filled: usize,
    next: usize,
    held_position: Vec2,
    last_bearing: Vec2,
    last_velocity: Vec2,
}

impl ObservationWindow {
    /// `f32` elements of ring buffer needed for a window of `horizon`.
    pub const fn ring_len(horizon: usize) -> usize {
        INPUT_SIZE * horizon
    }

    /// A window for `config.horizon` observations; `held_position` is `p̂_T(0)`.
    pub fn new(config: ModelConfig, held_position: Vec2) -> Result<Self, WeightsError> {
        config.validate()?;
        if !is_finite(&held_position) {
            return Err(WeightsError::Mismatch {
                key: "initial_position",
            });
        }
        Ok(Self {
            config,
            filled: 0,
            next: 0,
            held_position,
            last_bearing: Vec2::new(1.0, 0.0),
            last_velocity: Vec2::zeros(),
        })
    }

    /// The model configuration (frame, normalisation, horizon).
    pub fn config(&self) -> &ModelConfig {
        &self.config
    }

    /// True once the window can be run: after `l` observations, or after
    /// the first one for a model trained on partial windows
    /// ([`PartialWindows::ZeroPad`]).
    pub fn is_ready(&self) -> bool {
        let needed = match self.config.partial_windows {
            PartialWindows::Hold => self.config.horizon,
            PartialWindows::ZeroPad => 1,
        };
        self.filled >= needed
    }

    /// Adds the observation of this step to `ring` (at least
    /// [`ring_len`](Self::ring_len) floats; a shorter ring stores nothing and
    /// never becomes ready). Returns [`is_ready`](Self::is_ready).
    #[inline]
    pub fn push(&mut self, ring: &mut [f32], obs: &Observation) -> bool {
        let l = self.config.horizon;
        if ring.len() < Self::ring_len(l) {
            return false;
        }
        let bearing = if is_finite(&obs.bearing) {
            obs.bearing
        } else {
            self.last_bearing
        };
        self.last_bearing = bearing;
        let velocity = if is_finite(&obs.agent_velocity) {
            obs.agent_velocity
        } else {
            self.last_velocity
        };
        self.last_velocity = velocity;
        let (ring, _) = ring.as_chunks_mut::<INPUT_SIZE>();
        if let Some(slot) = ring.get_mut(self.next) {
            *slot = [bearing.x, bearing.y, velocity.x, velocity.y];
        }
        self.next = if self.next + 1 >= l { 0 } else { self.next + 1 };
        self.filled = self.filled.saturating_add(1);
        self.is_ready()
    }

    /// The estimate held while the window fills: `p̂_T(0) − p_A`, `v̂_T = 0`.
    #[inline]
    pub fn held(&self, agent_position: &Vec2) -> Estimate {
        Estimate::new(self.held_position - agent_position, Vec2::zeros())
    }

    /// Writes the window held in `ring`, oldest first, rotated into the
    /// model's frame and normalised, into `inputs`, and returns the rotation
    /// used. A window of `n < l` observations (only with
    /// [`PartialWindows::ZeroPad`]) fills the last `n` rows; the first
    /// `l − n` are zero.
    ///
    /// ## Parameters
    /// - `ring`: the ring passed to [`push`](Self::push).
    /// - `inputs`: `[l][4]`, overwritten (extra rows are left alone).
    #[inline]
    pub fn write_inputs(&self, ring: &[f32], inputs: &mut [[f32; INPUT_SIZE]]) -> Rotation {
        let rotation = Rotation::for_frame(self.config.frame, &self.last_bearing);
        let norm = &self.config.normalization;
        let l = self.config.horizon;
        let (ring, _) = ring.as_chunks::<INPUT_SIZE>();
        let ring = &ring[..l.min(ring.len())];
        let (oldest, newest) = ring.split_at(self.next.min(ring.len()));
        // Until the ring has wrapped, `newest` (the slots at and after
        // `next`) holds no observation yet: zero rows.
        let missing = l.saturating_sub(self.filled);
        let (padding, inputs) = inputs.split_at_mut(missing.min(inputs.len()));
        padding.fill([0.0; INPUT_SIZE]);
        let newest = newest.get(missing..).unwrap_or(&[]);
        for (dst, src) in inputs.iter_mut().zip(newest.iter().chain(oldest)) {
            let (a, b) = rotation.apply(src[0], src[1]);
            let (c, d) = rotation.apply(src[2], src[3]);
            let rotated = [a, b, c, d];
            for k in 0..INPUT_SIZE {
                dst[k] = (rotated[k] - norm.input_offset[k]) / norm.input_scale[k];
            }
        }
        rotation
    }

    /// Turns the network's raw output into an estimate: de-normalise, then
    /// rotate back to the world frame with `Rᵀ`.
    #[inline]
    pub fn finish(&self, raw: &[f32; OUTPUT_SIZE], rotation: Rotation) -> Estimate {
        let norm = &self.config.normalization;
        let mut y = [0.0f32; OUTPUT_SIZE];
        for k in 0..OUTPUT_SIZE {
            y[k] = raw[k] * norm.output_scale[k] + norm.output_offset[k];
        }
        let (dx, dy) = rotation.apply_inverse(y[0], y[1]);
        let (vx, vy) = rotation.apply_inverse(y[2], y[3]);
        Estimate::new(Vec2::new(dx, dy), Vec2::new(vx, vy))
    }

    /// The training target for `truth` (`d`, `v_T` in the world frame) as the
    /// network should output it for a window written with `rotation`: rotated
    /// into the model's frame and normalised. The inverse of
    /// [`finish`](Self::finish).
    #[inline]
    pub fn encode_target(&self, truth: &Estimate, rotation: Rotation) -> [f32; OUTPUT_SIZE] {
        let norm = &self.config.normalization;
        let (dx, dy) = rotation.apply(truth.relative_position.x, truth.relative_position.y);
        let (vx, vy) = rotation.apply(truth.target_velocity.x, truth.target_velocity.y);
        let y = [dx, dy, vx, vy];
        let mut out = [0.0f32; OUTPUT_SIZE];
        for k in 0..OUTPUT_SIZE {
            out[k] = (y[k] - norm.output_offset[k]) / norm.output_scale[k];
        }
        out
    }

    /// Forgets every observation.
    pub fn reset(&mut self) {
        self.filled = 0;
        self.next = 0;
        self.last_bearing = Vec2::new(1.0, 0.0);
        self.last_velocity = Vec2::zeros();
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::lstm::config::Normalization;

    #[test]
    fn encode_target_inverts_finish() {
        let config = ModelConfig {
            hidden_size: 4,
            horizon: 3,
            frame: Frame::LatestBearing,
            normalization: Normalization {
                input_offset: [0.0; 4],
                input_scale: [1.0, 1.0, 60.0, 60.0],
                output_offset: [0.5, -0.5, 0.0, 1.0],
                output_scale: [10.0, 10.0, 10.0, 10.0],
            },
            k_t: 60.0,
            k_r: 10.0,
            d_star: 10.0,
            dt: 0.02,
            partial_windows: PartialWindows::Hold,
        };
        let window = ObservationWindow::new(config, Vec2::zeros()).unwrap();
        let rotation = Rotation::for_frame(Frame::LatestBearing, &Vec2::new(0.6, -0.8));
        let truth = Estimate::new(Vec2::new(-3.0, 7.5), Vec2::new(12.0, -1.0));
        let back = window.finish(&window.encode_target(&truth, rotation), rotation);
        assert!((back.relative_position - truth.relative_position).norm() < 1e-5);
        assert!((back.target_velocity - truth.target_velocity).norm() < 1e-5);
    }

    fn padded_config(horizon: usize) -> ModelConfig {
        ModelConfig {
            hidden_size: 4,
            horizon,
            frame: Frame::LatestBearing,
            normalization: Normalization::for_gains(60.0, 10.0),
            k_t: 60.0,
            k_r: 10.0,
            d_star: 10.0,
            dt: 0.02,
            partial_windows: PartialWindows::ZeroPad,
        }
    }

    fn observation(k: usize) -> Observation {
        let angle = 0.1 * k as f32;
        Observation {
            bearing: Vec2::new(libm::cosf(angle), libm::sinf(angle)),
            agent_position: Vec2::new(15.0, k as f32),
            agent_velocity: Vec2::new(k as f32, -(k as f32)),
        }
    }

    /// A zero-padded window is ready from the first observation; while it
    /// fills, its oldest rows are zero and the rest are the observations so
    /// far, oldest first, exactly the rows the full window will hold at
    /// the same positions once more observations arrive; from `l` on it is
    /// the paper's window.
    #[test]
    fn partial_windows_are_left_padded_with_zero_rows() {
        let l = 4;
        let mut padded = ObservationWindow::new(padded_config(l), Vec2::zeros()).unwrap();
        let hold_config = ModelConfig {
            partial_windows: PartialWindows::Hold,
            ..padded_config(l)
        };
        let mut hold = ObservationWindow::new(hold_config, Vec2::zeros()).unwrap();
        let mut ring = [0.0f32; 16];
        let mut hold_ring = [0.0f32; 16];
        for k in 0..2 * l {
            let obs = observation(k);
            assert!(padded.push(&mut ring, &obs), "ready at step {k}");
            assert_eq!(hold.push(&mut hold_ring, &obs), k + 1 >= l);
            let mut inputs = [[f32::NAN; INPUT_SIZE]; 4];
            let rotation = padded.write_inputs(&ring, &mut inputs);
            let seen = (k + 1).min(l);
            for row in &inputs[..l - seen] {
                assert_eq!(*row, [0.0; INPUT_SIZE], "step {k}");
            }
            // The real rows: the newest observation last, rotated onto [1, 0].
            let newest = inputs[l - 1];
            assert!((newest[0] - 1.0).abs() < 1e-6 && newest[1].abs() < 1e-6);
            assert!(inputs.iter().flatten().all(|v| v.is_finite()));
            assert_eq!(
                rotation,
                Rotation::for_frame(Frame::LatestBearing, &obs.bearing)
            );
            if k + 1 >= l {
                let mut full = [[f32::NAN; INPUT_SIZE]; 4];
                hold.write_inputs(&hold_ring, &mut full);
                assert_eq!(inputs, full, "step {k}: a full window is the paper's");
            }
        }
        padded.reset();
        assert!(!padded.is_ready());
    }
}
