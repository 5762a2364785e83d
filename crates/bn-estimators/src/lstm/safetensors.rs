//! Reading safetensors files without allocating.
//!
//! A safetensors file is an 8-byte little-endian header length `n`, an
//! `n`-byte JSON header (tensor name → dtype, shape, byte offsets, plus an
//! optional `__metadata__` table of strings) and the tensor bytes.
//! [`SafeTensors`] borrows the file; tensors are decoded into caller-owned
//! `f32` buffers with [`SafeTensors::read_f32_into`].
//!
//! [`SafeTensors::parse`] is as strict as the format; see [`SafeTensors`].

use super::json::{self, KeyError, Value};
use super::weights_error::{HeaderKey, WeightsError};

/// Largest header accepted (the format's own limit is 100 MB).
pub const MAX_HEADER_LEN: usize = 100_000_000;

/// Most dimensions a tensor may have here.
pub const MAX_RANK: usize = 4;

/// Most keys one object of the header may have (so most tensors a file may
/// hold, with `__metadata__`, and most metadata fields). The project's files
/// have at most 15.
pub const MAX_HEADER_KEYS: usize = json::MAX_KEYS;

/// A borrowed view of a safetensors file, checked on [`parse`](Self::parse).
///
/// [`SafeTensors::parse`] is as strict as the format
/// (<https://github.com/huggingface/safetensors>: "the byte buffer needs to
/// be entirely indexed, and cannot contain holes"), so that a file this
/// reader accepts means the same thing to every reader:
///
/// - the header is one JSON object (trailing spaces allowed), and no object
///   in it has a key twice (keys compared with escapes decoded) or more than
///   [`MAX_HEADER_KEYS`] keys;
/// - `__metadata__`, if present, is an object;
/// - every other member is a tensor entry `{"dtype": string, "shape": [n,
///   ...], "data_offsets": [start, end]}` with `start <= end`;
/// - the tensors' byte ranges lie inside the data section, do not overlap,
///   and cover it exactly: no gap between two tensors and no byte after the
///   last one.
///
/// It does not check that `end - start` fits the dtype and shape of tensors
/// it is not asked for; [`SafeTensors::read_f32_into`] checks that for the
/// tensors it reads.
///
/// Parsing needs no heap: its scratch is fixed stack arrays of
/// [`MAX_HEADER_KEYS`] entries, one at a time (at most 4 KiB on a 64-bit
/// host, 2 KiB on a 32-bit one). Its cost is linear in the header's length
/// times its nesting depth (at most 32), plus a sort of each object's keys.
#[derive(Debug, Clone, Copy)]
pub struct SafeTensors<'a> {
    header: &'a str,
    data: &'a [u8],
}

/// One tensor's description.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct TensorInfo<'a> {
    /// The dtype as written (`"F32"`, `"F64"`, ...).
    pub dtype: &'a str,
    /// Dimensions; only the first `rank` are meaningful.
    pub shape: [usize; MAX_RANK],
    /// Number of dimensions.
    pub rank: usize,
    /// The tensor's bytes.
    pub bytes: &'a [u8],
}

impl TensorInfo<'_> {
    /// The meaningful dimensions.
    pub fn dims(&self) -> &[usize] {
        &self.shape[..self.rank]
    }
}

fn header_error(e: json::JsonError) -> WeightsError {
    WeightsError::BadHeader {
        expected: e.expected,
        offset: e.offset,
    }
}

fn parse_usize(v: Value<'_>) -> Option<usize> {
    match v {
        Value::Number(n) => n.parse().ok(),
        _ => None,
    }
}

fn metadata_not_object() -> WeightsError {
    WeightsError::BadHeader {
        expected: "`__metadata__` to be an object",
        offset: 0,
    }
}

/// A tensor entry's shape: the first `MAX_RANK` dimensions and the rank.
type Shape = ([usize; MAX_RANK], usize);

/// A tensor entry's dtype, shape and `[start, end]` offsets; `None` if one
/// is missing or malformed (`start > end` included) or the rank exceeds
/// `max_rank` (dimensions past [`MAX_RANK`] are checked but not kept).
fn entry_fields(
    entry: &str,
    max_rank: usize,
) -> Result<Option<(&str, Shape, usize, usize)>, WeightsError> {
    let Some(Value::String(dtype)) = json::get(entry, "dtype").map_err(header_error)? else {
        return Ok(None);
    };
    let Some(Value::Array(shape_text)) = json::get(entry, "shape").map_err(header_error)? else {
        return Ok(None);
    };
    let mut shape = [0usize; MAX_RANK];
    let mut rank = 0;
    for dim in json::elements(shape_text) {
        let Some(dim) = parse_usize(dim.map_err(header_error)?) else {
            return Ok(None);
        };
        if rank == max_rank {
            return Ok(None);
        }
        if let Some(d) = shape.get_mut(rank) {
            *d = dim;
        }
        rank += 1;
    }
    let Some(Value::Array(offsets)) = json::get(entry, "data_offsets").map_err(header_error)?
    else {
        return Ok(None);
    };
    let mut ends = [0usize; 2];
    let mut n = 0;
    for off in json::elements(offsets) {
        let Some(off) = parse_usize(off.map_err(header_error)?) else {
            return Ok(None);
        };
        if n == 2 {
            return Ok(None);
        }
        ends[n] = off;
        n += 1;
    }
    if n != 2 || ends[0] > ends[1] {
        return Ok(None);
    }
    Ok(Some((dtype, (shape, rank), ends[0], ends[1])))
}

impl<'a> SafeTensors<'a> {
    /// Checks the framing, the header and the layout of the tensor bytes
    /// (see [`SafeTensors`]), and borrows the file.
    ///
    /// ## Errors
    /// [`WeightsError::NotSafetensors`] for bad framing (under 8 bytes, a
    /// header length over [`MAX_HEADER_LEN`] or the file, a header that is
    /// not UTF-8 or not a JSON object), [`WeightsError::BadHeader`] for
    /// invalid JSON, [`WeightsError::DuplicateKey`],
    /// [`WeightsError::TooManyKeys`], [`WeightsError::BadTensorEntry`],
    /// [`WeightsError::TensorOutOfBounds`], [`WeightsError::TensorsOverlap`],
    /// [`WeightsError::DataGap`] and [`WeightsError::TrailingBytes`].
    pub fn parse(file: &'a [u8]) -> Result<Self, WeightsError> {
        let Some((len_bytes, rest)) = file.split_first_chunk::<8>() else {
            return Err(WeightsError::NotSafetensors);
        };
        let len = u64::from_le_bytes(*len_bytes);
        if len > MAX_HEADER_LEN as u64 || len as usize > rest.len() {
            return Err(WeightsError::NotSafetensors);
        }
        let (header, data) = rest.split_at(len as usize);
        let header = core::str::from_utf8(header).map_err(|_| WeightsError::NotSafetensors)?;
        let Value::Object(object) = json::validate(header).map_err(header_error)? else {
            return Err(WeightsError::NotSafetensors);
        };
        json::check_unique_keys(header).map_err(|e| match e {
            KeyError::Duplicate { start, end } => WeightsError::DuplicateKey {
                key: HeaderKey::from_raw(header.get(start..end).unwrap_or_default()),
                offset: start.saturating_sub(1),
            },
            KeyError::TooMany { offset } => WeightsError::TooManyKeys {
                limit: MAX_HEADER_KEYS,
                offset,
            },
            KeyError::Syntax(e) => header_error(e),
        })?;
        let file = Self { header, data };
        file.check_layout(object)?;
        Ok(file)
    }

    /// Checks every entry of the header `object` and that the tensors tile
    /// the data section exactly.
    fn check_layout(&self, object: &'a str) -> Result<(), WeightsError> {
        // (start, end, raw key) of every tensor; `check_unique_keys` bounds
        // the count.
        let mut spans: [(usize, usize, &str); MAX_HEADER_KEYS] = [(0, 0, ""); MAX_HEADER_KEYS];
        let mut n = 0;
        for member in json::members(object) {
            let (key, value) = member.map_err(header_error)?;
            if json::key_eq(key, "__metadata__") {
                if !matches!(value, Value::Object(_)) {
                    return Err(metadata_not_object());
                }
                continue;
            }
            let bad = WeightsError::BadTensorEntry {
                tensor: HeaderKey::from_raw(key),
            };
            let Value::Object(entry) = value else {
                return Err(bad);
            };
            let (_, _, start, end) = entry_fields(entry, usize::MAX)?.ok_or(bad)?;
            if end > self.data.len() {
                return Err(WeightsError::TensorOutOfBounds {
                    tensor: HeaderKey::from_raw(key),
                    start,
                    end,
                    data_len: self.data.len(),
                });
            }
            if n == MAX_HEADER_KEYS {
                return Err(WeightsError::TooManyKeys {
                    limit: MAX_HEADER_KEYS,
                    offset: 0,
                });
            }
            spans[n] = (start, end, key);
            n += 1;
        }
        let spans = &mut spans[..n];
        // Sorted by (start, end) and then name, so that the error is the same
        // whatever the order of the header's entries.
        spans.sort_unstable();
        // Sorted by start, the ranges tile [0, data_len) iff each starts
        // where the one before ended and the last ends at data_len.
        let mut cursor = 0;
        let mut last: Option<&str> = None;
        for &(start, end, key) in spans.iter() {
            if start < cursor {
                return Err(WeightsError::TensorsOverlap {
                    first: HeaderKey::from_raw(last.unwrap_or_default()),
                    second: HeaderKey::from_raw(key),
                });
            }
            if start > cursor {
                return Err(WeightsError::DataGap {
                    start: cursor,
                    end: start,
                    after: last.map(HeaderKey::from_raw),
                });
            }
            cursor = end;
            last = Some(key);
        }
        if cursor < self.data.len() {
            return Err(WeightsError::TrailingBytes {
                count: self.data.len() - cursor,
                after: last.map(HeaderKey::from_raw),
            });
        }
        Ok(())
    }

    /// The header's JSON text.
    pub fn header(&self) -> &'a str {
        self.header
    }

    /// The raw text of a metadata value (escapes not decoded), if present.
    pub fn metadata(&self, key: &'static str) -> Result<Option<&'a str>, WeightsError> {
        let Some(meta) = json::get(self.header, "__metadata__").map_err(header_error)? else {
            return Ok(None);
        };
        let Value::Object(meta) = meta else {
            return Err(metadata_not_object());
        };
        match json::get(meta, key).map_err(header_error)? {
            None => Ok(None),
            Some(Value::String(s)) => Ok(Some(s)),
            Some(_) => Err(WeightsError::BadMetadata { key }),
        }
    }

    /// Looks up tensor `name` (`'static` so that errors can name it).
    pub fn tensor(&self, name: &'static str) -> Result<TensorInfo<'a>, WeightsError> {
        let bad = WeightsError::BadTensorEntry {
            tensor: HeaderKey::new(name),
        };
        let t = match json::get(self.header, name).map_err(header_error)? {
            None => return Err(WeightsError::MissingTensor { tensor: name }),
            Some(Value::Object(t)) => t,
            Some(_) => return Err(bad),
        };
        let (dtype, (shape, rank), start, end) = entry_fields(t, MAX_RANK)?.ok_or(bad)?;
        // `parse` checked the offsets against the data section.
        let bytes = self.data.get(start..end).ok_or(bad)?;
        Ok(TensorInfo {
            dtype,
            shape,
            rank,
            bytes,
        })
    }

    /// Decodes tensor `name`, which must be `F32` with dimensions `dims`, into
    /// `out` (exactly its element count), rejecting NaN and infinities.
    pub fn read_f32_into(
        &self,
        name: &'static str,
        dims: &[usize],
        out: &mut [f32],
    ) -> Result<(), WeightsError> {
        let t = self.tensor(name)?;
        if t.dtype != "F32" {
            return Err(WeightsError::WrongDtype { tensor: name });
        }
        if t.dims() != dims {
            let mut expected = [0usize; MAX_RANK];
            let mut found = [0usize; MAX_RANK];
            expected[..dims.len().min(MAX_RANK)].copy_from_slice(&dims[..dims.len().min(MAX_RANK)]);
            found[..t.rank].copy_from_slice(t.dims());
            return Err(WeightsError::WrongShape {
                tensor: name,
                expected,
                expected_rank: dims.len().min(MAX_RANK),
                found,
                found_rank: t.rank,
            });
        }
        let count: usize = dims.iter().product();
        if Some(t.bytes.len()) != count.checked_mul(4) {
            return Err(WeightsError::BadTensorEntry {
                tensor: HeaderKey::new(name),
            });
        }
        if out.len() != count {
            return Err(WeightsError::BufferTooSmall {
                needed: count,
                got: out.len(),
            });
        }
        for (i, (o, b)) in out.iter_mut().zip(t.bytes.chunks_exact(4)).enumerate() {
            let v = f32::from_le_bytes([b[0], b[1], b[2], b[3]]);
            if !v.is_finite() {
                return Err(WeightsError::NonFinite {
                    tensor: name,
                    index: i,
                });
            }
            *o = v;
        }
        Ok(())
    }

    /// Decodes tensor `name` (any shape, `F32`, finite) into a new vector,
    /// returned with its dimensions.
    #[cfg(feature = "alloc")]
    pub fn read_f32_vec(
        &self,
        name: &'static str,
    ) -> Result<(alloc::vec::Vec<f32>, alloc::vec::Vec<usize>), WeightsError> {
        let dims = self.tensor(name)?.dims().to_vec();
        let mut out = alloc::vec![0.0; dims.iter().product()];
        self.read_f32_into(name, &dims, &mut out)?;
        Ok((out, dims))
    }
}
