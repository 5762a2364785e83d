//! The LSTM layer and linear head: PyTorch semantics, `f32`, no allocation.

use nalgebra::{DMatrixView, DVectorView};

#[cfg(feature = "alloc")]
use super::kernel::transpose_into;
use super::kernel::{Weights, run_window};
use super::weights_error::WeightsError;

/// Inputs per time step: `[φ_x, φ_y, v_Ax, v_Ay]`.
pub const INPUT_SIZE: usize = 4;
/// Outputs: `[d_x, d_y, v_Tx, v_Ty]`.
pub const OUTPUT_SIZE: usize = 4;
/// Largest hidden size accepted (keeps every size computation far from
/// overflow).
pub const MAX_HIDDEN: usize = 65_536;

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
/// Weights live in any `W: AsRef<[f32]>`: `Vec<f32>` on a host,
/// `&'static [f32]` (compiled-in arrays) on a microcontroller. The biases
/// and the head are stored in PyTorch's layout; the two gate weights are
/// kept **transposed** (`W_ihᵀ`: `[4, 4H]`, `W_hhᵀ`: `[H, 4H]`) so that each
/// step sums contiguous columns, which vectorises.
/// [`from_pytorch`](LstmModel::from_pytorch) and
/// [`LoadedModel`](super::LoadedModel) transpose for you.
#[derive(Debug, Clone, PartialEq)]
pub struct LstmModel<W> {
    hidden: usize,
    weight_ih_t: W,
    weight_hh_t: W,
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

#[cfg(feature = "alloc")]
impl LstmModel<alloc::vec::Vec<f32>> {
    /// Builds an owned model from tensors in PyTorch's layout
    /// (`weight_ih`: `[4H, 4]`, `weight_hh`: `[4H, H]`), transposing the two
    /// gate weights.
    pub fn from_pytorch(
        hidden: usize,
        weight_ih: &[f32],
        weight_hh: &[f32],
        bias_ih: alloc::vec::Vec<f32>,
        bias_hh: alloc::vec::Vec<f32>,
        head_weight: alloc::vec::Vec<f32>,
        head_bias: alloc::vec::Vec<f32>,
    ) -> Result<Self, WeightsError> {
        if hidden == 0 || hidden > MAX_HIDDEN {
            return Err(WeightsError::BadMetadata { key: "hidden_size" });
        }
        let g = 4 * hidden;
        check(
            names::WEIGHT_IH,
            weight_ih,
            g * INPUT_SIZE,
            &[g, INPUT_SIZE],
        )?;
        check(names::WEIGHT_HH, weight_hh, g * hidden, &[g, hidden])?;
        let mut weight_ih_t = alloc::vec![0.0; g * INPUT_SIZE];
        transpose_into(weight_ih, g, INPUT_SIZE, &mut weight_ih_t);
        let mut weight_hh_t = alloc::vec![0.0; g * hidden];
        transpose_into(weight_hh, g, hidden, &mut weight_hh_t);
        Self::from_parts(
            hidden,
            weight_ih_t,
            weight_hh_t,
            bias_ih,
            bias_hh,
            head_weight,
            head_bias,
        )
    }
}

impl<W: AsRef<[f32]>> LstmModel<W> {
    /// Builds a model of hidden size `hidden` from its tensors as stored,
    /// checking every length and that every value is finite:
    ///
    /// | tensor | layout |
    /// |---|---|
    /// | `weight_ih_t` | `[4, 4H]` row-major: PyTorch's `lstm.weight_ih_l0` transposed |
    /// | `weight_hh_t` | `[H, 4H]` row-major: PyTorch's `lstm.weight_hh_l0` transposed |
    /// | `bias_ih`, `bias_hh` | `[4H]` |
    /// | `head_weight` | `[4, H]` (PyTorch's `head.weight`) |
    /// | `head_bias` | `[4]` |
    pub fn from_parts(
        hidden: usize,
        weight_ih_t: W,
        weight_hh_t: W,
        bias_ih: W,
        bias_hh: W,
        head_weight: W,
        head_bias: W,
    ) -> Result<Self, WeightsError> {
        if hidden == 0 || hidden > MAX_HIDDEN {
            return Err(WeightsError::BadMetadata { key: "hidden_size" });
        }
        let g = 4 * hidden;
        check(
            names::WEIGHT_IH,
            weight_ih_t.as_ref(),
            g * INPUT_SIZE,
            &[INPUT_SIZE, g],
        )?;
        check(
            names::WEIGHT_HH,
            weight_hh_t.as_ref(),
            g * hidden,
            &[hidden, g],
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
            weight_ih_t,
            weight_hh_t,
            bias_ih,
            bias_hh,
            head_weight,
            head_bias,
        })
    }

    /// An owned copy of this model (the weights copied, no checks: they
    /// passed them when this model was built).
    #[cfg(feature = "alloc")]
    pub fn to_owned_model(&self) -> LstmModel<alloc::vec::Vec<f32>> {
        LstmModel {
            hidden: self.hidden,
            weight_ih_t: self.weight_ih_t.as_ref().to_vec(),
            weight_hh_t: self.weight_hh_t.as_ref().to_vec(),
            bias_ih: self.bias_ih.as_ref().to_vec(),
            bias_hh: self.bias_hh.as_ref().to_vec(),
            head_weight: self.head_weight.as_ref().to_vec(),
            head_bias: self.head_bias.as_ref().to_vec(),
        }
    }

    /// A borrowing copy of this model (no copy of the weights, no checks).
    pub fn view(&self) -> LstmModel<&[f32]> {
        LstmModel {
            hidden: self.hidden,
            weight_ih_t: self.weight_ih_t.as_ref(),
            weight_hh_t: self.weight_hh_t.as_ref(),
            bias_ih: self.bias_ih.as_ref(),
            bias_hh: self.bias_hh.as_ref(),
            head_weight: self.head_weight.as_ref(),
            head_bias: self.head_bias.as_ref(),
        }
    }

    /// PyTorch's `(lstm.weight_ih_l0, lstm.weight_hh_l0)` (`[4H, 4]`,
    /// `[4H, H]`), transposed back.
    #[cfg(feature = "alloc")]
    pub fn gate_weights_pytorch(&self) -> (alloc::vec::Vec<f32>, alloc::vec::Vec<f32>) {
        let h = self.hidden;
        let mut w_ih = alloc::vec![0.0; 4 * h * INPUT_SIZE];
        transpose_into(self.weight_ih_t.as_ref(), INPUT_SIZE, 4 * h, &mut w_ih);
        let mut w_hh = alloc::vec![0.0; 4 * h * h];
        transpose_into(self.weight_hh_t.as_ref(), h, 4 * h, &mut w_hh);
        (w_ih, w_hh)
    }

    /// Hidden size `H`.
    pub fn hidden_size(&self) -> usize {
        self.hidden
    }

    /// `f32` scratch elements [`forward`](Self::forward) needs: `6 H`.
    pub fn scratch_len(&self) -> usize {
        6 * self.hidden
    }

    /// The tensors as stored, in the order and layout
    /// [`from_parts`](Self::from_parts) takes:
    /// `(weight_ih_t, weight_hh_t, bias_ih, bias_hh, head_weight, head_bias)`.
    pub fn tensors(&self) -> [&[f32]; 6] {
        [
            self.weight_ih_t.as_ref(),
            self.weight_hh_t.as_ref(),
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
    /// the head's output. Allocation-free.
    ///
    /// ## Parameters
    /// - `inputs`: `[l][4]`, the (already normalised) inputs in time order.
    /// - `scratch`: at least [`scratch_len`](Self::scratch_len) (`6H`)
    ///   elements, overwritten.
    ///
    /// ## Returns
    /// `[4]`: the raw (normalised) output `W_head h_l + b_head`, or
    /// [`WeightsError::BufferTooSmall`] if `scratch` is too short.
    pub fn forward(
        &self,
        inputs: &[[f32; INPUT_SIZE]],
        scratch: &mut [f32],
    ) -> Result<[f32; OUTPUT_SIZE], WeightsError> {
        let hidden = self.hidden;
        let Some(scratch) = scratch.get_mut(..6 * hidden) else {
            return Err(WeightsError::BufferTooSmall {
                needed: 6 * hidden,
                got: scratch.len(),
            });
        };
        let weights = Weights {
            hidden,
            weight_ih_t: self.weight_ih_t.as_ref(),
            weight_hh_t: self.weight_hh_t.as_ref(),
            weight_hh_panels: &[],
            bias_ih: self.bias_ih.as_ref(),
            bias_hh: self.bias_hh.as_ref(),
        };
        run_window(inputs, &weights, scratch);
        Ok(head_output(
            self.head_weight.as_ref(),
            self.head_bias.as_ref(),
            &scratch[4 * hidden..5 * hidden],
        ))
    }
}

/// The linear head `W_head h + b_head` (`head_weight`: `[4, H]`, `h`: `[H]`),
/// the one formula both the batch-1 and the batched paths use.
#[inline]
pub(crate) fn head_output(head_weight: &[f32], head_bias: &[f32], h: &[f32]) -> [f32; OUTPUT_SIZE] {
    let hidden = h.len();
    let head = DMatrixView::from_slice(head_weight, hidden, OUTPUT_SIZE);
    let hv = DVectorView::from_slice(h, hidden);
    let mut out = [0.0f32; OUTPUT_SIZE];
    for (k, (o, b)) in out.iter_mut().zip(head_bias).enumerate() {
        *o = head.column(k).dot(&hv) + b;
    }
    out
}
