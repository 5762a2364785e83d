//! Errors from reading or checking LSTM weights.

use core::fmt;

use super::safetensors::MAX_RANK;

/// Why a weights file or set of weight slices was rejected. Each variant
/// names the tensor or metadata field at fault.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum WeightsError {
    /// The bytes are not a safetensors file (too short, bad header length,
    /// header not UTF-8 or not a JSON object).
    NotSafetensors,
    /// The header is not valid JSON.
    BadHeader {
        /// What the scanner expected.
        expected: &'static str,
        /// Byte offset in the header.
        offset: usize,
    },
    /// A required tensor is missing.
    MissingTensor {
        /// The tensor's name.
        tensor: &'static str,
    },
    /// A tensor's header entry is malformed (dtype, shape or offsets).
    BadTensorEntry {
        /// The tensor's name.
        tensor: &'static str,
    },
    /// A tensor is not `F32`.
    WrongDtype {
        /// The tensor's name.
        tensor: &'static str,
    },
    /// A tensor has the wrong shape.
    WrongShape {
        /// The tensor's name.
        tensor: &'static str,
        /// Expected dimensions (first `expected_rank`).
        expected: [usize; MAX_RANK],
        /// Expected rank.
        expected_rank: usize,
        /// Dimensions found (first `found_rank`).
        found: [usize; MAX_RANK],
        /// Rank found.
        found_rank: usize,
    },
    /// A tensor holds a NaN or an infinity.
    NonFinite {
        /// The tensor's name.
        tensor: &'static str,
        /// Flat index of the first bad element.
        index: usize,
    },
    /// A required metadata field is missing.
    MissingMetadata {
        /// The field.
        key: &'static str,
    },
    /// A metadata field cannot be parsed or is out of range.
    BadMetadata {
        /// The field.
        key: &'static str,
    },
    /// The file's format version is not one this build reads.
    UnsupportedVersion {
        /// The version found.
        found: u32,
    },
    /// A metadata field disagrees with the tensors or with what the caller
    /// asked for.
    Mismatch {
        /// The field.
        key: &'static str,
    },
    /// A caller-provided buffer is too small.
    BufferTooSmall {
        /// Elements needed.
        needed: usize,
        /// Elements provided.
        got: usize,
    },
}

impl fmt::Display for WeightsError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::NotSafetensors => f.write_str("not a safetensors file (bad framing or header)"),
            Self::BadHeader { expected, offset } => {
                write!(
                    f,
                    "safetensors header is not valid JSON: expected {expected} at byte {offset}"
                )
            }
            Self::MissingTensor { tensor } => write!(f, "tensor `{tensor}` is missing"),
            Self::BadTensorEntry { tensor } => {
                write!(
                    f,
                    "tensor `{tensor}` has a malformed header entry (dtype, shape or offsets)"
                )
            }
            Self::WrongDtype { tensor } => write!(f, "tensor `{tensor}` must be F32"),
            Self::WrongShape {
                tensor,
                expected,
                expected_rank,
                found,
                found_rank,
            } => write!(
                f,
                "tensor `{tensor}` has shape {:?}, expected {:?}",
                &found[..*found_rank],
                &expected[..*expected_rank]
            ),
            Self::NonFinite { tensor, index } => {
                write!(
                    f,
                    "tensor `{tensor}` holds a NaN or infinity at flat index {index}"
                )
            }
            Self::MissingMetadata { key } => write!(f, "metadata field `{key}` is missing"),
            Self::BadMetadata { key } => write!(
                f,
                "metadata field `{key}` cannot be parsed or is out of range"
            ),
            Self::UnsupportedVersion { found } => {
                write!(
                    f,
                    "weights format version {found} is not supported (this build reads version 1)"
                )
            }
            Self::Mismatch { key } => write!(
                f,
                "metadata field `{key}` does not match the tensors or the request"
            ),
            Self::BufferTooSmall { needed, got } => {
                write!(f, "buffer holds {got} elements, {needed} needed")
            }
        }
    }
}

impl core::error::Error for WeightsError {}
