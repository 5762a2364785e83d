//! The paper's network as a Burn module, in PyTorch's fused LSTM layout.

use burn::module::{Module, Param, ParamId};
use burn::tensor::activation::sigmoid;
use burn::tensor::{Device, Distribution, Tensor};

use bn_estimators::lstm::{INPUT_SIZE, OUTPUT_SIZE};

/// Sizes of an [`LstmEstimator`].
///
/// `hidden_size` shapes the tensors. `horizon` (the window length `l`) does
/// not: [`LstmEstimator::forward`] runs windows of any length. It travels with
/// the model so that the exported weights file says which window length the
/// model was trained for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct LstmConfig {
    /// Hidden size `H` (≥ 1).
    pub hidden_size: usize,
    /// Window length `l` the model is trained for (≥ 1).
    pub horizon: usize,
}

impl Default for LstmConfig {
    /// The paper's sizes: `H = 64`, `l = 60`.
    fn default() -> Self {
        Self {
            hidden_size: 64,
            horizon: 60,
        }
    }
}

impl LstmConfig {
    /// A model with PyTorch's default initialisation: every tensor (the LSTM's
    /// and the head's, weights and biases) drawn from `U(−k, k)` with
    /// `k = 1/√H`, as `torch.nn.LSTM` and `torch.nn.Linear(H, 4)` do.
    ///
    /// The draws are eager and in a fixed order (`weight_ih`, `weight_hh`,
    /// `bias_ih`, `bias_hh`, head weight, head bias), so `device.seed(s)`
    /// followed by `init` is reproducible. Burn's seed is global to the
    /// backend (for `flex`, one RNG per process): serialise seeding and
    /// initialisation across threads if reproducibility matters.
    ///
    /// ## Parameters
    /// - `device`: where the parameters live; [`default_device`](crate::default_device)
    ///   for the pure-Rust CPU backend, `device.autodiff()` to train.
    ///
    /// ## Panics
    /// If `hidden_size` or `horizon` is zero.
    pub fn init(&self, device: &Device) -> LstmEstimator {
        let h = self.hidden_size;
        assert!(h > 0, "hidden_size must be at least 1");
        assert!(self.horizon > 0, "horizon must be at least 1");
        let k = 1.0 / (h as f64).sqrt();
        let uniform = Distribution::Uniform(-k, k);
        let g = 4 * h;
        let p1 = |id, t: Tensor<1>| with_id(Param::from_tensor(t), id);
        let p2 = |id, t: Tensor<2>| with_id(Param::from_tensor(t), id);
        let weight_ih_l0 = p2(
            PARAM_IDS[0],
            Tensor::random([g, INPUT_SIZE], uniform, device),
        );
        let weight_hh_l0 = p2(PARAM_IDS[1], Tensor::random([g, h], uniform, device));
        let bias_ih_l0 = p1(PARAM_IDS[2], Tensor::random([g], uniform, device));
        let bias_hh_l0 = p1(PARAM_IDS[3], Tensor::random([g], uniform, device));
        let weight = p2(
            PARAM_IDS[4],
            Tensor::random([OUTPUT_SIZE, h], uniform, device),
        );
        let bias = p1(PARAM_IDS[5], Tensor::random([OUTPUT_SIZE], uniform, device));
        LstmEstimator {
            lstm: FusedLstm {
                weight_ih_l0,
                weight_hh_l0,
                bias_ih_l0,
                bias_hh_l0,
                hidden_size: h,
            },
            head: Head { weight, bias },
            horizon: self.horizon,
        }
    }
}

/// The parameter ids of `weight_ih_l0`, `weight_hh_l0`, `bias_ih_l0`,
/// `bias_hh_l0`, `head.weight` and `head.bias`.
///
/// Fixed rather than random, so that an optimiser state saved with one
/// instance of the model applies to the same model re-imported from a
/// checkpoint ([`from_loaded_model`](crate::from_loaded_model)): Burn keys
/// optimiser state by parameter id.
pub const PARAM_IDS: [u64; 6] = [1, 2, 3, 4, 5, 6];

/// `param` with its id replaced by `id`.
pub(crate) fn with_id<const D: usize>(param: Param<Tensor<D>>, id: u64) -> Param<Tensor<D>> {
    let (_, value, mapper) = param.consume();
    Param::from_mapped_value(ParamId::from(id), value, mapper)
}

/// Serialises seeding and initialisation: Burn's RNG is global to the
/// backend, so two threads initialising at once would interleave draws.
static SEEDED_INIT: std::sync::Mutex<()> = std::sync::Mutex::new(());

impl LstmConfig {
    /// [`init`](Self::init) after `device.seed(seed)`, holding a process-wide
    /// lock so that concurrent seeded initialisations do not share draws:
    /// the same seed always gives the same model.
    ///
    /// ## Panics
    /// If `hidden_size` or `horizon` is zero.
    pub fn init_seeded(&self, seed: u64, device: &Device) -> LstmEstimator {
        let _guard = SEEDED_INIT
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner);
        device.seed(seed);
        self.init(device)
    }
}

/// One LSTM layer (`4 → H`) with PyTorch's fused parameters, the same names,
/// shapes and layouts as `torch.nn.LSTM(4, H, batch_first=True)`.
///
/// Gates are stacked in PyTorch's order `i, f, g, o` along the `4H` axis.
/// The module paths are `lstm.weight_ih_l0`, … — exactly PyTorch's (and the
/// project's weights file's) tensor names.
#[derive(Module, Debug)]
pub struct FusedLstm {
    /// `[4H, 4]` (PyTorch `lstm.weight_ih_l0`, row-major, *not* transposed).
    pub weight_ih_l0: Param<Tensor<2>>,
    /// `[4H, H]` (PyTorch `lstm.weight_hh_l0`).
    pub weight_hh_l0: Param<Tensor<2>>,
    /// `[4H]` (PyTorch `lstm.bias_ih_l0`).
    pub bias_ih_l0: Param<Tensor<1>>,
    /// `[4H]` (PyTorch `lstm.bias_hh_l0`).
    pub bias_hh_l0: Param<Tensor<1>>,
    /// Hidden size `H`.
    pub hidden_size: usize,
}

/// The linear head `H → 4` in PyTorch's layout (`torch.nn.Linear(H, 4)`).
///
/// Not Burn's [`nn::Linear`](burn::nn::Linear): that stores its weight as
/// `[d_input, d_output]`, transposed relative to PyTorch.
#[derive(Module, Debug)]
pub struct Head {
    /// `[4, H]` (PyTorch `head.weight`).
    pub weight: Param<Tensor<2>>,
    /// `[4]` (PyTorch `head.bias`).
    pub bias: Param<Tensor<1>>,
}

/// The paper's estimator network: one LSTM layer and a linear head on the last
/// hidden state, many-to-one, from a zero state, with PyTorch's semantics:
///
/// ```text
/// [i f g o] = W_ih x_t + b_ih + W_hh h_{t−1} + b_hh
/// i, f, o = σ(·),  g = tanh(·)
/// c_t = f ⊙ c_{t−1} + i ⊙ g,   h_t = o ⊙ tanh(c_t)
/// y = W_head h_l + b_head
/// ```
///
/// It is the Burn twin of [`bn_estimators::lstm::LstmModel`]: the same
/// tensors under the same names (module paths `lstm.weight_ih_l0`,
/// `lstm.weight_hh_l0`, `lstm.bias_ih_l0`, `lstm.bias_hh_l0`, `head.weight`,
/// `head.bias`) in PyTorch's layouts. Convert with
/// [`to_loaded_model`](crate::to_loaded_model) and
/// [`from_loaded_model`](crate::from_loaded_model).
///
/// Normalisation and the latest-bearing frame are not part of the network:
/// the inputs are already normalised (and rotated), and so are the outputs.
#[derive(Module, Debug)]
pub struct LstmEstimator {
    /// The LSTM layer (PyTorch `lstm`).
    pub lstm: FusedLstm,
    /// The linear head (PyTorch `head`).
    pub head: Head,
    /// Window length `l` the model is trained for (metadata only).
    pub horizon: usize,
}

impl LstmEstimator {
    /// Hidden size `H`.
    pub fn hidden_size(&self) -> usize {
        self.lstm.hidden_size
    }

    /// Window length `l` the model is trained for.
    pub fn horizon(&self) -> usize {
        self.horizon
    }

    /// The model's sizes.
    pub fn config(&self) -> LstmConfig {
        LstmConfig {
            hidden_size: self.hidden_size(),
            horizon: self.horizon,
        }
    }

    /// Runs a batch of windows, each from a zero state, and applies the head
    /// to the last hidden state.
    ///
    /// Each step computes `x_t W_ihᵀ + h W_hhᵀ + (b_ih + b_hh)`: the input
    /// projection is done per step rather than for the whole sequence at
    /// once, so that autodiff never slices a tracked `[l·B, 4H]` tensor
    /// (Burn's slice backward allocates a zero tensor of the full shape per
    /// slice).
    ///
    /// ## Parameters
    /// - `inputs`: `[batch, steps, 4]`, the normalised inputs `[φ_x, φ_y,
    ///   v_Ax, v_Ay]` of each window, oldest first (PyTorch's
    ///   `batch_first = True`). Any `steps ≥ 0`; with `steps = 0` the output
    ///   is the head's bias.
    ///
    /// ## Returns
    /// `[batch, 4]`: the raw (normalised) outputs `[d_x, d_y, v_Tx, v_Ty]`,
    /// `W_head h_l + b_head`.
    ///
    /// ## Panics
    /// If the last axis of `inputs` is not 4.
    pub fn forward(&self, inputs: Tensor<3>) -> Tensor<2> {
        let [batch, steps, features] = inputs.dims();
        assert_eq!(
            features,
            INPUT_SIZE,
            "LstmEstimator::forward: inputs must be [batch, steps, {INPUT_SIZE}], got {:?}",
            [batch, steps, features]
        );
        let h = self.hidden_size();
        let device = inputs.device();
        // [4, 4H], [H, 4H] and [1, 4H]: row vectors times transposed weights.
        let w_ih_t = self.lstm.weight_ih_l0.val().transpose();
        let w_hh_t = self.lstm.weight_hh_l0.val().transpose();
        let bias = (self.lstm.bias_ih_l0.val() + self.lstm.bias_hh_l0.val()).unsqueeze_dim::<2>(0);
        let mut hidden = Tensor::<2>::zeros([batch, h], &device);
        let mut cell = Tensor::<2>::zeros([batch, h], &device);
        for t in 0..steps {
            let x_t = inputs.clone().narrow(1, t, 1).reshape([batch, INPUT_SIZE]);
            let gates = x_t.matmul(w_ih_t.clone()) + hidden.matmul(w_hh_t.clone()) + bias.clone();
            let i = sigmoid(gates.clone().narrow(1, 0, h));
            let f = sigmoid(gates.clone().narrow(1, h, h));
            let g = gates.clone().narrow(1, 2 * h, h).tanh();
            let o = sigmoid(gates.narrow(1, 3 * h, h));
            cell = f * cell + i * g;
            hidden = o * cell.clone().tanh();
        }
        hidden.matmul(self.head.weight.val().transpose())
            + self.head.bias.val().unsqueeze_dim::<2>(0)
    }
}
