//! Errors from reading or checking LSTM weights.

use core::fmt;

use super::json;
use super::safetensors::MAX_RANK;

/// Bytes a [`HeaderKey`] holds.
pub const HEADER_KEY_CAPACITY: usize = 40;

/// A key from a safetensors header (a tensor's name, a metadata field),
/// escapes decoded and held inline, so that an error can name it without
/// allocating: the first [`HEADER_KEY_CAPACITY`] bytes (whole characters),
/// marked as cut (`…` when shown) when the key is longer.
#[derive(Clone, Copy, PartialEq, Eq, Hash)]
pub struct HeaderKey {
    bytes: [u8; HEADER_KEY_CAPACITY],
    len: u8,
    truncated: bool,
}

impl HeaderKey {
    /// The key `name` (cut to [`HEADER_KEY_CAPACITY`] bytes).
    pub fn new(name: &str) -> Self {
        Self::from_chars(name.chars())
    }

    /// The key whose raw JSON text (between the quotes) is `raw`; an invalid
    /// escape ends it.
    pub(crate) fn from_raw(raw: &str) -> Self {
        Self::from_chars(json::decode(raw).map_while(Result::ok))
    }

    fn from_chars(chars: impl Iterator<Item = char>) -> Self {
        let mut key = Self {
            bytes: [0; HEADER_KEY_CAPACITY],
            len: 0,
            truncated: false,
        };
        let mut len = 0;
        for c in chars {
            let n = c.len_utf8();
            if len + n > HEADER_KEY_CAPACITY {
                key.truncated = true;
                break;
            }
            c.encode_utf8(&mut key.bytes[len..len + n]);
            len += n;
        }
        // HEADER_KEY_CAPACITY < 256.
        key.len = len as u8;
        key
    }

    /// The key (its first [`HEADER_KEY_CAPACITY`] bytes).
    pub fn as_str(&self) -> &str {
        core::str::from_utf8(&self.bytes[..usize::from(self.len)]).unwrap_or_default()
    }

    /// Whether the key was longer than [`HEADER_KEY_CAPACITY`] bytes.
    pub fn is_truncated(&self) -> bool {
        self.truncated
    }
}

impl fmt::Display for HeaderKey {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())?;
        if self.truncated {
            f.write_str("…")?;
        }
        Ok(())
    }
}

impl fmt::Debug for HeaderKey {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{:?}", self.as_str())?;
        if self.truncated {
            f.write_str("…")?;
        }
        Ok(())
    }
}

impl From<&str> for HeaderKey {
    fn from(name: &str) -> Self {
        Self::new(name)
    }
}

impl PartialEq<str> for HeaderKey {
    fn eq(&self, other: &str) -> bool {
        !self.truncated && self.as_str() == other
    }
}

impl PartialEq<&str> for HeaderKey {
    fn eq(&self, other: &&str) -> bool {
        *self == **other
    }
}

/// `after` for the layout messages: the tensor before a gap, if any.
struct After<'a>(&'a Option<HeaderKey>);

impl fmt::Display for After<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.0 {
            Some(t) => write!(f, "after tensor `{t}`"),
            None => f.write_str("at the start of the data section"),
        }
    }
}

/// Why a weights file or set of weight slices was rejected. Each variant
/// names the tensor or metadata field at fault.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum WeightsError {
    /// The bytes are not a safetensors file (too short, bad header length,
    /// header not UTF-8 or not a JSON object).
    NotSafetensors,
    /// A key occurs twice in one JSON object of the header (readers differ
    /// on which one wins, so neither is taken).
    DuplicateKey {
        /// The key.
        key: HeaderKey,
        /// Byte offset in the header of its second occurrence.
        offset: usize,
    },
    /// An object of the header has more keys than this reader takes
    /// ([`MAX_HEADER_KEYS`](super::safetensors::MAX_HEADER_KEYS)).
    TooManyKeys {
        /// The limit.
        limit: usize,
        /// Byte offset of the object in the header.
        offset: usize,
    },
    /// A tensor's `data_offsets` end past the data section.
    TensorOutOfBounds {
        /// The tensor's name.
        tensor: HeaderKey,
        /// Its first byte (relative to the data section).
        start: usize,
        /// One past its last byte.
        end: usize,
        /// Bytes in the data section.
        data_len: usize,
    },
    /// Two tensors share bytes of the data section.
    TensorsOverlap {
        /// The tensor that starts first.
        first: HeaderKey,
        /// The tensor that starts inside it.
        second: HeaderKey,
    },
    /// Bytes of the data section between two tensors belong to no tensor.
    DataGap {
        /// First uncovered byte (relative to the data section).
        start: usize,
        /// One past the last uncovered byte (where the next tensor starts).
        end: usize,
        /// The tensor that ends at `start` (none: the gap opens the data
        /// section).
        after: Option<HeaderKey>,
    },
    /// The file goes on after the last tensor's bytes.
    TrailingBytes {
        /// Bytes after the last tensor.
        count: usize,
        /// The tensor that ends last (none: the header names no tensor).
        after: Option<HeaderKey>,
    },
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
    /// A tensor's header entry is malformed (not an object; dtype not a
    /// string; shape not an array of at most [`MAX_RANK`] non-negative
    /// integers; data_offsets not two non-negative integers `[start, end]`
    /// with `start <= end`), or its byte length disagrees with its shape.
    BadTensorEntry {
        /// The tensor's name.
        tensor: HeaderKey,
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
            Self::DuplicateKey { key, offset } => write!(
                f,
                "safetensors header has the key `{key}` more than once (again at byte {offset}); \
                 keys must be unique"
            ),
            Self::TooManyKeys { limit, offset } => write!(
                f,
                "safetensors header has an object with more than {limit} keys (at byte {offset})"
            ),
            Self::TensorOutOfBounds {
                tensor,
                start,
                end,
                data_len,
            } => write!(
                f,
                "tensor `{tensor}` has data_offsets [{start}, {end}], past the end of the \
                 {data_len}-byte data section"
            ),
            Self::TensorsOverlap { first, second } => write!(
                f,
                "tensors `{first}` and `{second}` overlap in the data section \
                 (every byte must belong to exactly one tensor)"
            ),
            Self::DataGap { start, end, after } => write!(
                f,
                "bytes {start}..{end} of the data section ({}) belong to no tensor \
                 (the tensors must cover it without gaps)",
                After(after)
            ),
            Self::TrailingBytes { count, after } => match after {
                Some(t) => write!(
                    f,
                    "{count} trailing bytes after the last tensor `{t}` \
                     (the file must end where the last tensor ends)"
                ),
                None => write!(
                    f,
                    "{count} bytes of tensor data, but the header names no tensor"
                ),
            },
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
