//! Many windows at once: the fast path for evaluating many trials stepped in
//! lock step, and for bulk inference.
//!
//! [`BatchedLstm::forward`] steps groups of windows together with register
//! tiles of several windows × 64 gates (AVX-512, AVX2 + FMA or portable,
//! chosen at run time), so each weight is loaded once for several windows.
//! Each window's output is **bit-identical** to
//! [`LstmModel::forward`] (the batch-1, firmware path) on the same machine:
//! the sums are formed in the same order with the same kind of multiply-add.
//! A result therefore never depends on the batch size, the window's place in
//! the batch, or the thread count.

use alloc::vec;
use alloc::vec::Vec;

use super::batch_kernel::{forward_windows, scratch_len};
use super::kernel::{Weights, panels};
use super::model::{INPUT_SIZE, LstmModel, OUTPUT_SIZE};
use super::weights_error::WeightsError;

/// A model ready for batched evaluation (an owned copy of its weights).
#[derive(Debug, Clone)]
pub struct BatchedLstm {
    model: LstmModel<Vec<f32>>,
    /// `W_hhᵀ` in panels for the kernel's tiles.
    panels: Vec<f32>,
}

/// Reusable scratch for [`BatchedLstm::forward`]; sized on first use, then
/// never allocates again for the same model.
#[derive(Debug, Clone, Default)]
pub struct BatchWorkspace {
    scratch: Vec<f32>,
}

impl BatchedLstm {
    /// Copies `model`'s weights.
    pub fn new<W: AsRef<[f32]>>(model: &LstmModel<W>) -> Self {
        Self {
            panels: panels(model.tensors()[1], model.hidden_size()),
            model: model.to_owned_model(),
        }
    }

    /// Hidden size `H`.
    pub fn hidden_size(&self) -> usize {
        self.model.hidden_size()
    }

    /// [`preferred_batch`] for this model.
    pub fn preferred_batch(&self) -> usize {
        preferred_batch(self.model.hidden_size())
    }

    /// Runs `batch = out.len()` windows of `steps` steps each from a zero
    /// state.
    ///
    /// ## Parameters
    /// - `windows`: `[batch][steps][4]` flattened as `[batch · steps][4]`,
    ///   window `b` at `windows[b · steps .. (b + 1) · steps]`, oldest first.
    /// - `out`: `[batch][4]`, the raw (normalised) head outputs.
    ///
    /// ## Errors
    /// [`WeightsError::BufferTooSmall`] if `windows` does not hold exactly
    /// `batch · steps` inputs.
    pub fn forward(
        &self,
        windows: &[[f32; INPUT_SIZE]],
        steps: usize,
        out: &mut [[f32; OUTPUT_SIZE]],
        ws: &mut BatchWorkspace,
    ) -> Result<(), WeightsError> {
        let batch = out.len();
        let needed = batch.saturating_mul(steps);
        if windows.len() != needed {
            return Err(WeightsError::BufferTooSmall {
                needed,
                got: windows.len(),
            });
        }
        let hidden = self.model.hidden_size();
        let scratch = scratch_len(hidden);
        if ws.scratch.len() < scratch {
            ws.scratch = vec![0.0; scratch];
        }
        let [weight_ih_t, weight_hh_t, bias_ih, bias_hh, head_w, head_b] = self.model.tensors();
        let weights = Weights {
            hidden,
            weight_ih_t,
            weight_hh_t,
            weight_hh_panels: &self.panels,
            bias_ih,
            bias_hh,
        };
        forward_windows(
            &weights,
            (head_w, head_b),
            windows,
            steps,
            out,
            &mut ws.scratch,
        )
        .ok_or(WeightsError::BufferTooSmall {
            needed: scratch,
            got: ws.scratch.len(),
        })
    }
}

/// Windows per [`BatchedLstm::forward`] call that use the kernel best at
/// hidden size `hidden`: the group it steps together (24 up to H = 128, 48
/// up to H = 256, 96 above). Any batch gives the same bits.
pub fn preferred_batch(hidden: usize) -> usize {
    super::batch_kernel::group_len(hidden)
}

/// Convenience: a fresh workspace and output vector, for one call.
pub fn forward_batch<W: AsRef<[f32]>>(
    model: &LstmModel<W>,
    windows: &[[f32; INPUT_SIZE]],
    steps: usize,
) -> Result<Vec<[f32; OUTPUT_SIZE]>, WeightsError> {
    let batch = windows.len().checked_div(steps).unwrap_or(0);
    let mut out = vec![[0.0; OUTPUT_SIZE]; batch];
    BatchedLstm::new(model).forward(windows, steps, &mut out, &mut BatchWorkspace::default())?;
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Deterministic values in [-scale, scale].
    fn values(n: usize, seed: u32, scale: f32) -> Vec<f32> {
        let mut s = seed.wrapping_mul(2_654_435_761).wrapping_add(1);
        (0..n)
            .map(|_| {
                s ^= s << 13;
                s ^= s >> 17;
                s ^= s << 5;
                ((s >> 8) as f32 / (1u32 << 24) as f32 * 2.0 - 1.0) * scale
            })
            .collect()
    }

    fn model(h: usize) -> LstmModel<Vec<f32>> {
        let k = 1.0 / (h as f32).sqrt();
        LstmModel::from_parts(
            h,
            values(16 * h, 1, k),
            values(4 * h * h, 2, k),
            values(4 * h, 3, k),
            values(4 * h, 4, k),
            values(4 * h, 5, k),
            values(4, 6, k),
        )
        .unwrap()
    }

    /// Every window of every batch size equals the batch-1 path bit for bit,
    /// for hidden sizes that exercise the full tiles and both tails.
    #[test]
    fn batched_equals_batch1_bit_for_bit() {
        for (h, steps) in [
            (1, 3),
            (3, 5),
            (5, 2),
            (8, 7),
            (16, 9),
            (20, 4),
            (64, 13),
            (80, 6),
            (100, 4),
            (197, 3),
            (300, 2),
        ] {
            let m = model(h);
            let batched = BatchedLstm::new(&m);
            let mut ws = BatchWorkspace::default();
            let mut scratch = vec![0.0; m.scratch_len()];
            for batch in [1usize, 2, 5, 7, 24, 25, 50, 97] {
                let inputs: Vec<[f32; 4]> = values(4 * batch * steps, 7 + batch as u32, 2.0)
                    .chunks_exact(4)
                    .map(|c| [c[0], c[1], c[2], c[3]])
                    .collect();
                let mut out = vec![[0.0; 4]; batch];
                batched.forward(&inputs, steps, &mut out, &mut ws).unwrap();
                for (b, got) in out.iter().enumerate() {
                    let window = &inputs[b * steps..(b + 1) * steps];
                    let want = m.forward(window, &mut scratch).unwrap();
                    assert_eq!(
                        got.map(f32::to_bits),
                        want.map(f32::to_bits),
                        "H {h} steps {steps} batch {batch} window {b}"
                    );
                }
            }
        }
    }

    #[test]
    fn wrong_input_length_is_an_error() {
        let m = model(4);
        let batched = BatchedLstm::new(&m);
        let mut out = vec![[0.0; 4]; 3];
        let inputs = vec![[0.0f32; 4]; 10];
        let err = batched
            .forward(&inputs, 4, &mut out, &mut BatchWorkspace::default())
            .unwrap_err();
        assert!(matches!(
            err,
            WeightsError::BufferTooSmall {
                needed: 12,
                got: 10
            }
        ));
    }

    #[test]
    fn zero_steps_give_the_head_bias() {
        let m = model(8);
        let out = forward_batch(&m, &[], 0).unwrap();
        assert!(out.is_empty());
        let batched = BatchedLstm::new(&m);
        let mut out = vec![[0.0; 4]; 2];
        batched
            .forward(&[], 0, &mut out, &mut BatchWorkspace::default())
            .unwrap();
        let bias = m.tensors()[5];
        for o in &out {
            assert_eq!(o.as_slice(), bias);
        }
    }
}
