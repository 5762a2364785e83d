//! The paper's LSTM estimator: an allocation-free nalgebra forward pass with
//! PyTorch semantics, the windowed [`Estimator`](crate::Estimator), and the
//! project's weights format (safetensors with PyTorch names and metadata).
//!
//! | piece | module | needs |
//! |---|---|---|
//! | network (LSTM layer + linear head) | [`LstmModel`] | nothing |
//! | windowed estimator | [`WindowedLstm`] | a caller-provided `f32` buffer |
//! | reading safetensors into caller buffers | [`SafeTensors`] | nothing |
//! | a whole weights file decoded into one caller buffer | [`decode`] | nothing |
//! | loading / saving whole files | [`LoadedModel`] | `alloc` |
//! | batched forward (many windows at once, same bits as batch 1) | [`batch`] | `alloc` |
//!
//! On a microcontroller, the weights are either compiled in as `static`
//! arrays (`LstmModel<&'static [f32]>`), or decoded once from an
//! `include_bytes!` safetensors file into a static buffer with
//! [`decode::decode_into`] (or tensor by tensor with
//! [`SafeTensors::read_f32_into`]).

// Index loops over fixed-size gate blocks read better than iterator chains here.
#![allow(clippy::needless_range_loop)]

mod activation;
#[cfg(feature = "alloc")]
pub mod batch;
#[cfg(feature = "alloc")]
mod batch_kernel;
#[cfg(all(feature = "std", target_arch = "x86_64"))]
mod cell_simd;
mod config;
pub mod decode;
#[cfg(feature = "alloc")]
mod io;
mod json;
mod kernel;
mod model;
mod safetensors;
mod weights_error;
mod window;
mod windowed;

pub use activation::{exp, sigmoid, tanh};
pub use config::{FORMAT_NAME, FORMAT_VERSION, Frame, ModelConfig, Normalization, PartialWindows};
#[cfg(feature = "alloc")]
pub use io::LoadedModel;
pub use model::{INPUT_SIZE, LstmModel, OUTPUT_SIZE, names};
pub use safetensors::{MAX_HEADER_KEYS, MAX_HEADER_LEN, MAX_RANK, SafeTensors, TensorInfo};
pub use weights_error::{HEADER_KEY_CAPACITY, HeaderKey, WeightsError};
pub use window::{ObservationWindow, Rotation};
pub use windowed::WindowedLstm;
