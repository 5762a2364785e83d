//! Reading safetensors files without allocating.
//!
//! A safetensors file is an 8-byte little-endian header length `n`, an
//! `n`-byte JSON header (tensor name → dtype, shape, byte offsets, plus an
//! optional `__metadata__` table of strings) and the tensor bytes.
//! [`SafeTensors`] borrows the file; tensors are decoded into caller-owned
//! `f32` buffers with [`SafeTensors::read_f32_into`].

use super::json::{self, Value};
use super::weights_error::WeightsError;

/// Largest header accepted (the format's own limit is 100 MB).
pub const MAX_HEADER_LEN: usize = 100_000_000;

/// Most dimensions a tensor may have here.
pub const MAX_RANK: usize = 4;

/// A borrowed view of a safetensors file.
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

impl<'a> SafeTensors<'a> {
    /// Checks the framing and the header's JSON, and borrows the file.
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
        match json::validate(header).map_err(header_error)? {
            Value::Object(_) => {}
            _ => return Err(WeightsError::NotSafetensors),
        }
        Ok(Self { header, data })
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
            return Err(WeightsError::BadHeader {
                expected: "`__metadata__` to be an object",
                offset: 0,
            });
        };
        match json::get(meta, key).map_err(header_error)? {
            None => Ok(None),
            Some(Value::String(s)) => Ok(Some(s)),
            Some(_) => Err(WeightsError::BadMetadata { key }),
        }
    }

    /// Looks up tensor `name` (`'static` so that errors can name it).
    pub fn tensor(&self, name: &'static str) -> Result<TensorInfo<'a>, WeightsError> {
        let t = match json::get(self.header, name).map_err(header_error)? {
            None => return Err(WeightsError::MissingTensor { tensor: name }),
            Some(Value::Object(t)) => t,
            Some(_) => return Err(WeightsError::BadTensorEntry { tensor: name }),
        };
        let bad = WeightsError::BadTensorEntry { tensor: name };
        let Some(Value::String(dtype)) = json::get(t, "dtype").map_err(header_error)? else {
            return Err(bad);
        };
        let Some(Value::Array(shape_text)) = json::get(t, "shape").map_err(header_error)? else {
            return Err(bad);
        };
        let mut shape = [0usize; MAX_RANK];
        let mut rank = 0;
        for dim in json::elements(shape_text) {
            let dim = parse_usize(dim.map_err(header_error)?).ok_or(bad)?;
            if rank == MAX_RANK {
                return Err(bad);
            }
            shape[rank] = dim;
            rank += 1;
        }
        let Some(Value::Array(offsets)) = json::get(t, "data_offsets").map_err(header_error)?
        else {
            return Err(bad);
        };
        let mut ends = [0usize; 2];
        let mut n = 0;
        for off in json::elements(offsets) {
            let off = parse_usize(off.map_err(header_error)?).ok_or(bad)?;
            if n == 2 {
                return Err(bad);
            }
            ends[n] = off;
            n += 1;
        }
        if n != 2 || ends[0] > ends[1] || ends[1] > self.data.len() {
            return Err(bad);
        }
        Ok(TensorInfo {
            dtype,
            shape,
            rank,
            bytes: &self.data[ends[0]..ends[1]],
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
        if t.bytes.len() != count * 4 {
            return Err(WeightsError::BadTensorEntry { tensor: name });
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
