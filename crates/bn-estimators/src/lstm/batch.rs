//! Many windows at once: the LSTM's per-step work becomes one
//! matrix–matrix product per time step (needs `std`, which lets nalgebra
//! use the `matrixmultiply` GEMM kernels with runtime CPU dispatch).
//!
//! This is the fast path for evaluating many trials stepped in lock step;
//! [`LstmModel::forward`] stays the batch-1 path (firmware, controller).

use alloc::vec;
use alloc::vec::Vec;

use nalgebra::{DMatrix, DMatrixView};

use super::activation::{sigmoid_in_place, tanh, tanh_in_place};
use super::model::{INPUT_SIZE, LstmModel, OUTPUT_SIZE};
use super::weights_error::WeightsError;

/// A model re-laid out for batched evaluation: `[W_ih | W_hh]` fused into one
/// column-major `4H × (4 + H)` matrix, the two biases summed.
#[derive(Debug, Clone)]
pub struct BatchedLstm {
    hidden: usize,
    weights: DMatrix<f32>,
    bias: Vec<f32>,
    head: DMatrix<f32>,
    head_bias: [f32; OUTPUT_SIZE],
}

/// Reusable buffers for [`BatchedLstm::forward`]; grows to the largest batch
/// seen, then never allocates again.
#[derive(Debug, Clone, Default)]
pub struct BatchWorkspace {
    z: DMatrix<f32>,
    gates: DMatrix<f32>,
    cell: Vec<f32>,
    out: DMatrix<f32>,
}

impl BatchedLstm {
    /// Copies and re-lays out `model`'s weights.
    pub fn new<W: AsRef<[f32]>>(model: &LstmModel<W>) -> Self {
        let h = model.hidden_size();
        let g = 4 * h;
        let [w_ih_t, w_hh_t, b_ih, b_hh, head_w, head_b] = model.tensors();
        let weights = DMatrix::from_fn(g, INPUT_SIZE + h, |r, c| {
            if c < INPUT_SIZE {
                w_ih_t[c * g + r]
            } else {
                w_hh_t[(c - INPUT_SIZE) * g + r]
            }
        });
        let bias = b_ih.iter().zip(b_hh).map(|(a, b)| a + b).collect();
        let head = DMatrix::from_fn(OUTPUT_SIZE, h, |r, c| head_w[r * h + c]);
        let mut head_bias = [0.0; OUTPUT_SIZE];
        head_bias.copy_from_slice(head_b);
        Self {
            hidden: h,
            weights,
            bias,
            head,
            head_bias,
        }
    }

    /// Hidden size `H`.
    pub fn hidden_size(&self) -> usize {
        self.hidden
    }

    /// Runs `batch = out.len()` windows of `steps` steps each from a zero
    /// state.
    ///
    /// ## Parameters
    /// - `windows`: `[batch][steps][4]` flattened as `[batch · steps][4]`,
    ///   window `b` at `windows[b · steps .. (b + 1) · steps]`, oldest first.
    /// - `out`: `[batch][4]`, the raw (normalised) head outputs.
    pub fn forward(
        &self,
        windows: &[[f32; INPUT_SIZE]],
        steps: usize,
        out: &mut [[f32; OUTPUT_SIZE]],
        ws: &mut BatchWorkspace,
    ) -> Result<(), WeightsError> {
        let batch = out.len();
        if windows.len() != batch * steps {
            return Err(WeightsError::BufferTooSmall {
                needed: batch * steps,
                got: windows.len(),
            });
        }
        let h = self.hidden;
        let g = 4 * h;
        if ws.z.shape() != (INPUT_SIZE + h, batch) {
            ws.z = DMatrix::zeros(INPUT_SIZE + h, batch);
            ws.gates = DMatrix::zeros(g, batch);
            ws.out = DMatrix::zeros(OUTPUT_SIZE, batch);
        }
        ws.cell.clear();
        ws.cell.resize(h * batch, 0.0);
        ws.z.fill(0.0);
        for t in 0..steps {
            for b in 0..batch {
                let x = &windows[b * steps + t];
                ws.z.column_mut(b).as_mut_slice()[..INPUT_SIZE].copy_from_slice(x);
                ws.gates
                    .column_mut(b)
                    .as_mut_slice()
                    .copy_from_slice(&self.bias);
            }
            if t == 0 {
                // h = 0: only the input columns contribute.
                let w_in = self.weights.columns(0, INPUT_SIZE);
                let z_in = ws.z.rows(0, INPUT_SIZE);
                ws.gates.gemm(1.0, &w_in, &z_in, 1.0);
            } else {
                ws.gates.gemm(1.0, &self.weights, &ws.z, 1.0);
            }
            for b in 0..batch {
                let gates = ws.gates.column_mut(b);
                let gates = gates.data.into_slice_mut();
                let (ifg, o) = gates.split_at_mut(3 * h);
                let (i_f, gg) = ifg.split_at_mut(2 * h);
                sigmoid_in_place(i_f);
                tanh_in_place(gg);
                sigmoid_in_place(o);
                let (i, f) = i_f.split_at(h);
                let cell = &mut ws.cell[b * h..(b + 1) * h];
                let mut zc = ws.z.column_mut(b);
                let hidden = &mut zc.as_mut_slice()[INPUT_SIZE..];
                for j in 0..h {
                    cell[j] = f[j] * cell[j] + i[j] * gg[j];
                    hidden[j] = o[j] * tanh(cell[j]);
                }
            }
        }
        let hidden: DMatrixView<'_, f32> = ws.z.rows(INPUT_SIZE, h);
        ws.out.gemm(1.0, &self.head, &hidden, 0.0);
        for (b, o) in out.iter_mut().enumerate() {
            for k in 0..OUTPUT_SIZE {
                o[k] = ws.out[(k, b)] + self.head_bias[k];
            }
        }
        Ok(())
    }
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
