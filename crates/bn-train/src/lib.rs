//! Training-side twin of [`bn_estimators::lstm`] on [Burn](https://burn.dev)
//! 0.22: the paper's LSTM estimator as a Burn module whose parameters map
//! one-to-one onto PyTorch's `nn.LSTM` + `nn.Linear` and onto the project's
//! weights format.
//!
//! "spec §N" in this crate's documentation means section §N of
//! `docs/spec.md` in the bearing-nav repository, the specification the
//! code follows; "seed §II-C" is Section II-C of the paper itself (Torok,
//! Deghat, Song, arXiv 2504.19463).
//!
//! | piece | item |
//! |---|---|
//! | sizes, PyTorch-style random init | [`LstmConfig`] |
//! | the network (fused LSTM layer + head) | [`LstmEstimator`] |
//! | export to the project's format | [`to_loaded_model`] → [`LoadedModel::to_safetensors`](bn_estimators::lstm::LoadedModel::to_safetensors) |
//! | import / resume a checkpoint | [`LoadedModel::from_safetensors`](bn_estimators::lstm::LoadedModel::from_safetensors) → [`from_loaded_model`] |
//! | the training config (TOML) | [`TrainConfig`], [`config`] |
//! | the iterative on-policy training loop | [`train`], [`trainer`] |
//! | per-iteration closed-loop datasets | [`dataset`] |
//! | checkpoints and `--resume` | [`checkpoint`] |
//! | the training log | [`history`] |
//!
//! ## Layout
//!
//! | module path (Burn) | PyTorch name | shape |
//! |---|---|---|
//! | `lstm.weight_ih_l0` | `lstm.weight_ih_l0` | `[4H, 4]`, gates `i, f, g, o` |
//! | `lstm.weight_hh_l0` | `lstm.weight_hh_l0` | `[4H, H]` |
//! | `lstm.bias_ih_l0` | `lstm.bias_ih_l0` | `[4H]` |
//! | `lstm.bias_hh_l0` | `lstm.bias_hh_l0` | `[4H]` |
//! | `head.weight` | `head.weight` | `[4, H]` |
//! | `head.bias` | `head.bias` | `[4]` |
//!
//! No transposes anywhere: the Burn tensors hold PyTorch's row-major data.
//!
//! ## Backend
//!
//! Burn picks its backend at run time through a [`Device`](burn::tensor::Device).
//! This crate enables only `flex`, Burn's pure-Rust CPU backend
//! ([`default_device`]), plus autodiff (`device.autodiff()`) and the
//! optimisers for training.
//!
//! ```
//! use bn_train::{LstmConfig, default_device};
//! use burn::tensor::Tensor;
//!
//! let device = default_device();
//! device.seed(0);
//! let model = LstmConfig { hidden_size: 8, horizon: 5 }.init(&device);
//! let windows = Tensor::<3>::zeros([2, 5, 4], &device);
//! assert_eq!(model.forward(windows).dims(), [2, 4]);
//! ```

extern crate alloc;

pub mod checkpoint;
pub mod config;
pub mod dataset;
mod error;
mod export;
pub mod history;
mod model;
pub mod trainer;

pub use config::TrainConfig;
pub use error::TrainError;
pub use export::{ExportError, from_loaded_model, to_loaded_model};
pub use model::{FusedLstm, Head, LstmConfig, LstmEstimator, PARAM_IDS};
pub use trainer::{TrainEvent, TrainOptions, TrainOutcome, train};

/// Burn's re-exported crate, so that callers use the same version.
pub use burn;

/// The device this crate is built for: Burn's pure-Rust CPU backend `flex`
/// (no autodiff; call `.autodiff()` on it to train).
pub fn default_device() -> burn::tensor::Device {
    burn::tensor::Device::flex()
}
