//! The LSTM layer and linear head: PyTorch semantics, `f32`, no allocation.

use nalgebra::{DMatrixView, DVectorView, DVectorViewMut};

use super::activation::{sigmoid_in_place, tanh, tanh_in_place};
use super::weights_error::WeightsError;

/// Inputs per time step: `[φ_x, φ_y, v_Ax, v_Ay]`.
pub const INPUT_SIZE: usize = 4;
/// Outputs: `[d_x, d_y, v_Tx, v_Ty]`.
pub const OUTPUT_SIZE: usize = 4;

/// PyTorch's tensor names for a one-layer `nn.LSTM` named `lstm` and an
/// `nn.Linear` named `head`.
pub mod names {
    /// `[4H, 4]`, gates stacked i, f, g, o.
    pub const WEIGHT_IH: &str = "lstm.weight_ih_l0";
    /// `[4H, H]`.
    pub const WEIGHT_HH: &str = "lstm.weight_hh_l0";
    /// `[4H]`.
    pub const BIAS_IH: &str = "lstm.bias_ih_l0";
    /// `[4H]`.
    pub const BIAS_HH: &str = "lstm.bias_hh_l0";
    /// `[4, H]`.
    pub const HEAD_WEIGHT: &str = "head.weight";
    /// `[4]`.
    pub const HEAD_BIAS: &str = "head.bias";
}

/// One LSTM layer (`4 → H`) followed by a linear head (`H → 4`) applied to
/// the last hidden state, many-to-one, with PyTorch's semantics:
///
/// ```text
/// [i f g o] = W_ih x_t + b_ih + W_hh h_{t−1} + b_hh
/// i, f, o = σ(·),  g = tanh(·)
/// c_t = f ⊙ c_{t−1} + i ⊙ g,   h_t = o ⊙ tanh(c_t)
/// y = W_head h_T + b_head
/// ```
///
/// Weights are stored in PyTorch's row-major layout in any `W: AsRef<[f32]>`:
/// `Vec<f32>` on a host, `&'static [f32]` (compiled-in arrays) on a
/// microcontroller.
#[derive(Debug, Clone, PartialEq)]
pub struct LstmModel<W> {
    hidden: usize,
    weight_ih: W,
    weight_hh: W,
    bias_ih: W,
    bias_hh: W,
    head_weight: W,
    head_bias: W,
}

fn check(name: &'static str, data: &[f32], len: usize, dims: &[usize]) -> Result<(), WeightsError> {
    if data.len() != len {
        let mut expected = [0; 4];
        expected[..dims.len()].copy_from_slice(dims);
        let mut found = [0; 4];
        found[0] = data.len();
        return Err(WeightsError::WrongShape {
            tensor: name,
            expected,
            expected_rank: dims.len(),
            found,
            found_rank: 1,
        });
    }
    match data.iter().position(|v| !v.is_finite()) {
        Some(index) => Err(WeightsError::NonFinite {
            tensor: name,
            index,
        }),
        None => Ok(()),
    }
}

impl<W: AsRef<[f32]>> LstmModel<W> {
    /// Builds a model of hidden size `hidden` from PyTorch-layout tensors,
    /// checking every length and that every value is finite.
    pub fn from_parts(
        hidden: usize,
        weight_ih: W,
        weight_hh: W,
        bias_ih: W,
        bias_hh: W,
        head_weight: W,
        head_bias: W,
    ) -> Result<Self, WeightsError> {
        if hidden == 0 {
            return Err(WeightsError::BadMetadata { key: "hidden_size" });
        }
        let g = 4 * hidden;
        check(
            names::WEIGHT_IH,
            weight_ih.as_ref(),
            g * INPUT_SIZE,
            &[g, INPUT_SIZE],
        )?;
        check(
            names::WEIGHT_HH,
            weight_hh.as_ref(),
            g * hidden,
            &[g, hidden],
        )?;
        check(names::BIAS_IH, bias_ih.as_ref(), g, &[g])?;
        check(names::BIAS_HH, bias_hh.as_ref(), g, &[g])?;
        check(
            names::HEAD_WEIGHT,
            head_weight.as_ref(),
            OUTPUT_SIZE * hidden,
            &[OUTPUT_SIZE, hidden],
        )?;
        check(
            names::HEAD_BIAS,
            head_bias.as_ref(),
            OUTPUT_SIZE,
            &[OUTPUT_SIZE],
        )?;
        Ok(Self {
            hidden,
            weight_ih,
            weight_hh,
            bias_ih,
            bias_hh,
            head_weight,
            head_bias,
        })
    }

    /// Hidden size `H`.
    pub fn hidden_size(&self) -> usize {
        self.hidden
    }

    /// `f32` scratch elements [`forward`](Self::forward) needs: `6 H`.
    pub fn scratch_len(&self) -> usize {
        6 * self.hidden
    }

    /// The tensors in PyTorch order and layout:
    /// `(weight_ih, weight_hh, bias_ih, bias_hh, head_weight, head_bias)`.
    pub fn tensors(&self) -> [&[f32]; 6] {
        [
            self.weight_ih.as_ref(),
            self.weight_hh.as_ref(),
            self.bias_ih.as_ref(),
            self.bias_hh.as_ref(),
            self.head_weight.as_ref(),
            self.head_bias.as_ref(),
        ]
    }

    /// Floating-point operations of one window of `steps` steps (multiply
    /// and add counted separately; activations not counted).
    pub fn flops_per_window(&self, steps: usize) -> usize {
        let g = 4 * self.hidden;
        steps * 2 * g * (INPUT_SIZE + self.hidden) + 2 * OUTPUT_SIZE * self.hidden
    }

    /// Runs the window `inputs` (oldest first) from a zero state and returns
    /// the head's output. `scratch` must hold at least
    /// [`scratch_len`](Self::scratch_len) elements. Allocation-free.
    ///
    /// ## Parameters
    /// - `inputs`: `[l][4]`, the (already normalised) inputs in time order.
    /// - `scratch`: `≥ 6H` elements, overwritten.
    ///
    /// ## Returns
    /// `[4]`: the raw (normalised) output `W_head h_l + b_head`.
    pub fn forward(
        &self,
        inputs: &[[f32; INPUT_SIZE]],
        scratch: &mut [f32],
    ) -> Result<[f32; OUTPUT_SIZE], WeightsError> {
        let h_len = self.hidden;
        let g_len = 4 * h_len;
        let Some(scratch) = scratch.get_mut(..6 * h_len) else {
            return Err(WeightsError::BufferTooSmall {
                needed: 6 * h_len,
                got: scratch.len(),
            });
        };
        let (gates, rest) = scratch.split_at_mut(g_len);
        let (h, c) = rest.split_at_mut(h_len);
        h.fill(0.0);
        c.fill(0.0);
        let w_ih = self.weight_ih.as_ref();
        let b_ih = self.bias_ih.as_ref();
        let b_hh = self.bias_hh.as_ref();
        // Column-major view of the row-major [4H, H] weight: column r is row r
        // of W_hh, so `gemv_tr` computes W_hh h as 4H contiguous dot products.
        let w_hh = DMatrixView::from_slice(self.weight_hh.as_ref(), h_len, g_len);
        for (t, x) in inputs.iter().enumerate() {
            for (r, gate) in gates.iter_mut().enumerate() {
                let w = &w_ih[r * INPUT_SIZE..r * INPUT_SIZE + INPUT_SIZE];
                *gate =
                    (b_ih[r] + b_hh[r]) + (w[0] * x[0] + w[1] * x[1] + w[2] * x[2] + w[3] * x[3]);
            }
            if t > 0 {
                let mut g = DVectorViewMut::from_slice(gates, g_len);
                g.gemv_tr(1.0, &w_hh, &DVectorView::from_slice(h, h_len), 1.0);
            }
            let (ifg, o) = gates.split_at_mut(3 * h_len);
            let (i_f, g) = ifg.split_at_mut(2 * h_len);
            sigmoid_in_place(i_f);
            tanh_in_place(g);
            sigmoid_in_place(o);
            let (i, f) = i_f.split_at(h_len);
            for j in 0..h_len {
                c[j] = f[j] * c[j] + i[j] * g[j];
                h[j] = o[j] * tanh(c[j]);
            }
        }
        let head = DMatrixView::from_slice(self.head_weight.as_ref(), h_len, OUTPUT_SIZE);
        let hv = DVectorView::from_slice(h, h_len);
        let mut out = [0.0f32; OUTPUT_SIZE];
        for (k, (o, b)) in out.iter_mut().zip(self.head_bias.as_ref()).enumerate() {
            *o = head.column(k).dot(&hv) + b;
        }
        Ok(out)
    }
}
