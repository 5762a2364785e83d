//! Conversion between [`LstmEstimator`] and the project's weights format
//! ([`LoadedModel`]: safetensors with PyTorch's names and metadata).

use alloc::string::String;
use alloc::vec::Vec;

use bn_estimators::lstm::{
    INPUT_SIZE, LoadedModel, LstmModel, ModelConfig, OUTPUT_SIZE, WeightsError, names,
};
use burn::module::Param;
use burn::tensor::{Device, Tensor, TensorData, TensorReadError};

use crate::model::{FusedLstm, Head, LstmEstimator, PARAM_IDS, with_id};

/// Why an [`LstmEstimator`] could not be exported.
#[derive(Debug, thiserror::Error)]
pub enum ExportError {
    /// The [`ModelConfig`] describes another model than the network.
    #[error("the model's {field} is {model}, but the ModelConfig says {config}")]
    ConfigMismatch {
        /// `hidden_size` or `horizon`.
        field: &'static str,
        /// The network's value.
        model: usize,
        /// The config's value.
        config: usize,
    },
    /// Reading a tensor back from the device failed.
    #[error("reading tensor `{tensor}` from the device failed")]
    Read {
        /// The tensor's PyTorch name.
        tensor: &'static str,
        /// Burn's error.
        #[source]
        source: TensorReadError,
    },
    /// A tensor has the wrong shape (a module assembled by hand).
    #[error("tensor `{tensor}` has shape {found:?}, expected {expected:?}")]
    Shape {
        /// The tensor's PyTorch name.
        tensor: &'static str,
        /// PyTorch's shape for this hidden size.
        expected: Vec<usize>,
        /// The tensor's shape.
        found: Vec<usize>,
    },
    /// `bn_estimators` rejected the weights or the config (a NaN or
    /// infinity in a tensor, a bad normalisation, a non-positive gain …).
    #[error("invalid weights or config: {0}")]
    Weights(#[from] WeightsError),
}

/// Reads one parameter as `f32`, row-major, checking its shape.
fn read<const D: usize>(
    param: &Param<Tensor<D>>,
    tensor: &'static str,
    expected: [usize; D],
) -> Result<Vec<f32>, ExportError> {
    let value = param.val();
    let found = value.dims();
    if found != expected {
        return Err(ExportError::Shape {
            tensor,
            expected: expected.to_vec(),
            found: found.to_vec(),
        });
    }
    value
        .try_into_vec_as::<f32>()
        .map_err(|source| ExportError::Read { tensor, source })
}

/// Exports the network to the project's weights format.
///
/// The tensors are read back from the device in PyTorch's layout and handed
/// to [`LstmModel::from_pytorch`], which checks them (shapes, finiteness).
/// [`LoadedModel::to_safetensors`] then writes the file.
///
/// ## Parameters
/// - `model`: the network, on any device (autodiff or not).
/// - `config`: frame, normalisation, gains and `dt` the model was trained
///   for; its `hidden_size` and `horizon` must be the network's. It is
///   checked with [`ModelConfig::validate`].
///
/// ## Returns
/// A [`LoadedModel`] with an empty `training_config` (set the public field
/// before saving to record the training config), or an [`ExportError`].
pub fn to_loaded_model(
    model: &LstmEstimator,
    config: ModelConfig,
) -> Result<LoadedModel, ExportError> {
    let h = model.hidden_size();
    for (field, ours, theirs) in [
        ("hidden_size", h, config.hidden_size),
        ("horizon", model.horizon(), config.horizon),
    ] {
        if ours != theirs {
            return Err(ExportError::ConfigMismatch {
                field,
                model: ours,
                config: theirs,
            });
        }
    }
    config.validate()?;
    let g = 4 * h;
    let FusedLstm {
        weight_ih_l0,
        weight_hh_l0,
        bias_ih_l0,
        bias_hh_l0,
        ..
    } = &model.lstm;
    let w_ih = read(weight_ih_l0, names::WEIGHT_IH, [g, INPUT_SIZE])?;
    let w_hh = read(weight_hh_l0, names::WEIGHT_HH, [g, h])?;
    let b_ih = read(bias_ih_l0, names::BIAS_IH, [g])?;
    let b_hh = read(bias_hh_l0, names::BIAS_HH, [g])?;
    let head_w = read(&model.head.weight, names::HEAD_WEIGHT, [OUTPUT_SIZE, h])?;
    let head_b = read(&model.head.bias, names::HEAD_BIAS, [OUTPUT_SIZE])?;
    let net = LstmModel::from_pytorch(h, &w_ih, &w_hh, b_ih, b_hh, head_w, head_b)?;
    Ok(LoadedModel {
        model: net,
        config,
        training_config: String::new(),
    })
}

/// Builds a parameter from row-major `f32` data.
fn param<const D: usize>(data: Vec<f32>, shape: [usize; D], device: &Device) -> Param<Tensor<D>> {
    Param::from_data(TensorData::new(data, shape), device)
}

/// Imports a model in the project's format (e.g. a checkpoint read with
/// [`LoadedModel::from_safetensors`]) into Burn, to resume training or to
/// compare.
///
/// The sizes come from the tensors (`loaded.model.hidden_size()`), the
/// horizon from `loaded.config`. Normalisation, frame and gains stay in
/// `loaded.config`: pass it back to [`to_loaded_model`] on export.
///
/// ## Parameters
/// - `loaded`: the model; its tensors were checked when it was built.
/// - `device`: where the parameters are created (`device.autodiff()` to
///   train).
///
/// ## Returns
/// The network, whose forward pass equals `loaded.model.forward` up to
/// rounding.
pub fn from_loaded_model(loaded: &LoadedModel, device: &Device) -> LstmEstimator {
    let net = &loaded.model;
    let h = net.hidden_size();
    let g = 4 * h;
    let (w_ih, w_hh) = net.gate_weights_pytorch();
    let [_, _, b_ih, b_hh, head_w, head_b] = net.tensors();
    LstmEstimator {
        lstm: FusedLstm {
            weight_ih_l0: with_id(param(w_ih, [g, INPUT_SIZE], device), PARAM_IDS[0]),
            weight_hh_l0: with_id(param(w_hh, [g, h], device), PARAM_IDS[1]),
            bias_ih_l0: with_id(param(b_ih.to_vec(), [g], device), PARAM_IDS[2]),
            bias_hh_l0: with_id(param(b_hh.to_vec(), [g], device), PARAM_IDS[3]),
            hidden_size: h,
        },
        head: Head {
            weight: with_id(
                param(head_w.to_vec(), [OUTPUT_SIZE, h], device),
                PARAM_IDS[4],
            ),
            bias: with_id(param(head_b.to_vec(), [4], device), PARAM_IDS[5]),
        },
        horizon: loaded.config.horizon,
    }
}
