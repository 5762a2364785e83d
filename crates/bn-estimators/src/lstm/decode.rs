//! Decoding a weights file into caller memory, without a heap.
//!
//! [`LoadedModel`](super::LoadedModel) (with `alloc`) owns its tensors;
//! [`decode_into`] builds the same network in a caller's `f32` buffer of
//! [`storage_len`] elements, which is what a microcontroller (or the C ABI)
//! has: the safetensors bytes, linked in or read from flash, and one static
//! array. The two gate weights are transposed while they are decoded, so no
//! scratch is needed, and the model is bit for bit the one `LoadedModel`
//! builds from the same file.

use super::config::ModelConfig;
use super::model::{INPUT_SIZE, LstmModel, MAX_HIDDEN, OUTPUT_SIZE, names};
use super::safetensors::{SafeTensors, TensorInfo};
use super::weights_error::{HeaderKey, WeightsError};

/// The tensors' names and shapes for hidden size `h`, in file order: name,
/// dimensions (the first `rank` of them) and rank.
pub(super) fn layout(h: usize) -> [(&'static str, [usize; 2], usize); 6] {
    let g = 4 * h;
    [
        (names::WEIGHT_IH, [g, INPUT_SIZE], 2),
        (names::WEIGHT_HH, [g, h], 2),
        (names::BIAS_IH, [g, 0], 1),
        (names::BIAS_HH, [g, 0], 1),
        (names::HEAD_WEIGHT, [OUTPUT_SIZE, h], 2),
        (names::HEAD_BIAS, [OUTPUT_SIZE, 0], 1),
    ]
}

/// `f32` elements of storage the network of hidden size `hidden` needs:
/// `4H·4 + 4H·H + 4H + 4H + 4·H + 4`. `None` above the largest hidden size
/// a model may have (65,536) or where the count overflows `usize`.
pub const fn storage_len(hidden: usize) -> Option<usize> {
    if hidden == 0 || hidden > MAX_HIDDEN {
        return None;
    }
    let g = match 4usize.checked_mul(hidden) {
        Some(g) => g,
        None => return None,
    };
    // g·4 + g·h + 2g + 4h + 4, each step checked.
    let gh = match g.checked_mul(hidden) {
        Some(v) => v,
        None => return None,
    };
    gh.checked_add(g * (INPUT_SIZE + 2) + OUTPUT_SIZE * hidden + OUTPUT_SIZE)
}

/// Checks one tensor entry's presence, dtype, shape and byte length, as
/// [`LoadedModel::from_safetensors`](super::LoadedModel::from_safetensors)
/// does, before anything is decoded.
pub(super) fn check_entry<'a>(
    file: &SafeTensors<'a>,
    name: &'static str,
    dims: &[usize],
) -> Result<TensorInfo<'a>, WeightsError> {
    let t = file.tensor(name)?;
    if t.dtype != "F32" {
        return Err(WeightsError::WrongDtype { tensor: name });
    }
    if t.dims() != dims {
        // A consistent [4H', H'] recurrent weight means the metadata names
        // the wrong hidden size.
        let looks_like_other_h =
            name == names::WEIGHT_HH && t.rank == 2 && t.shape[0] == 4 * t.shape[1];
        if looks_like_other_h {
            return Err(WeightsError::Mismatch { key: "hidden_size" });
        }
    }
    if t.dims() == dims && Some(t.bytes.len()) != dims.iter().product::<usize>().checked_mul(4) {
        return Err(WeightsError::BadTensorEntry {
            tensor: HeaderKey::new(name),
        });
    }
    Ok(t)
}

/// Decodes the little-endian `f32`s of `t` (already checked: `rows × cols`
/// elements) into `out`, transposed (`out[c·rows + r] = t[r][c]`) when
/// `transpose`, rejecting NaN and infinities.
fn decode(
    name: &'static str,
    t: &TensorInfo<'_>,
    rows: usize,
    cols: usize,
    transpose: bool,
    out: &mut [f32],
) -> Result<(), WeightsError> {
    for (i, b) in t.bytes.chunks_exact(4).enumerate() {
        let v = f32::from_le_bytes([b[0], b[1], b[2], b[3]]);
        if !v.is_finite() {
            return Err(WeightsError::NonFinite {
                tensor: name,
                index: i,
            });
        }
        let at = if transpose {
            (i % cols) * rows + i / cols
        } else {
            i
        };
        // `out` has exactly rows·cols elements (split by the caller).
        if let Some(o) = out.get_mut(at) {
            *o = v;
        }
    }
    Ok(())
}

/// `storage`'s first [`storage_len`]`(h)` elements as the six tensors of a
/// hidden size `h` network, in [`LstmModel::tensors`]' order (the caller
/// checked the length).
fn split(storage: &[f32], h: usize) -> [&[f32]; 6] {
    let g = 4 * h;
    let (w_ih, rest) = storage.split_at(g * INPUT_SIZE);
    let (w_hh, rest) = rest.split_at(g * h);
    let (b_ih, rest) = rest.split_at(g);
    let (b_hh, rest) = rest.split_at(g);
    let (head_w, rest) = rest.split_at(OUTPUT_SIZE * h);
    let (head_b, _) = rest.split_at(OUTPUT_SIZE);
    [w_ih, w_hh, b_ih, b_hh, head_w, head_b]
}

/// Parses a weights file and decodes its network into `storage` (at least
/// [`storage_len`]`(hidden_size)` elements; the rest is left alone).
/// Returns the file's configuration and the network, which borrows
/// `storage`. Every check of
/// [`LoadedModel::from_safetensors`](super::LoadedModel::from_safetensors)
/// applies (framing, metadata, each tensor's presence, dtype, shape and
/// finiteness); a storage too small is
/// [`WeightsError::BufferTooSmall`].
pub fn decode_into<'s>(
    bytes: &[u8],
    storage: &'s mut [f32],
) -> Result<(ModelConfig, LstmModel<&'s [f32]>), WeightsError> {
    let file = SafeTensors::parse(bytes)?;
    let config = ModelConfig::from_safetensors(&file)?;
    let h = config.hidden_size;
    let needed = storage_len(h).ok_or(WeightsError::BadMetadata { key: "hidden_size" })?;
    if storage.len() < needed {
        return Err(WeightsError::BufferTooSmall {
            needed,
            got: storage.len(),
        });
    }
    // Check every entry before decoding any.
    let layout = layout(h);
    for (name, dims, rank) in layout {
        let t = check_entry(&file, name, &dims[..rank])?;
        if t.dims() != &dims[..rank] {
            // Reports the shape error, naming the tensor.
            file.read_f32_into(name, &dims[..rank], &mut [])?;
        }
    }
    let g = 4 * h;
    let (w_ih, rest) = storage.split_at_mut(g * INPUT_SIZE);
    let (w_hh, rest) = rest.split_at_mut(g * h);
    let (b_ih, rest) = rest.split_at_mut(g);
    let (b_hh, rest) = rest.split_at_mut(g);
    let (head_w, rest) = rest.split_at_mut(OUTPUT_SIZE * h);
    let (head_b, _) = rest.split_at_mut(OUTPUT_SIZE);
    let outs: [&mut [f32]; 6] = [w_ih, w_hh, b_ih, b_hh, head_w, head_b];
    for (k, ((name, dims, rank), out)) in layout.into_iter().zip(outs).enumerate() {
        let t = file.tensor(name)?;
        let (rows, cols) = if rank == 2 {
            (dims[0], dims[1])
        } else {
            (1, dims[0])
        };
        // PyTorch's [4H, 4] and [4H, H] gate weights are stored transposed.
        decode(name, &t, rows, cols, k < 2, out)?;
    }
    let storage: &'s [f32] = storage;
    let [w_ih, w_hh, b_ih, b_hh, head_w, head_b] = split(storage, h);
    let model = LstmModel::from_parts(h, w_ih, w_hh, b_ih, b_hh, head_w, head_b)?;
    Ok((config, model))
}

#[cfg(all(test, feature = "std"))]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;
    use crate::lstm::LoadedModel;
    use alloc::vec;
    use alloc::vec::Vec;

    fn shipped() -> Vec<u8> {
        let path = concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../../weights/lstm-h64.safetensors"
        );
        std::fs::read(path).unwrap()
    }

    #[test]
    fn storage_len_counts_every_tensor() {
        assert_eq!(
            storage_len(64),
            Some(4 * 64 * 4 + 4 * 64 * 64 + 2 * 4 * 64 + 4 * 64 + 4)
        );
        assert_eq!(storage_len(0), None);
        assert_eq!(storage_len(MAX_HIDDEN + 1), None);
        assert!(storage_len(MAX_HIDDEN).is_some());
    }

    #[test]
    fn decoded_model_is_the_loaded_model_bit_for_bit() {
        let bytes = shipped();
        let loaded = LoadedModel::from_safetensors(&bytes).unwrap();
        let mut storage = vec![f32::NAN; storage_len(64).unwrap() + 3];
        let (config, model) = decode_into(&bytes, &mut storage).unwrap();
        assert_eq!(config, loaded.config);
        for (a, b) in model.tensors().iter().zip(loaded.model.tensors()) {
            let (a, b): (Vec<u32>, Vec<u32>) = (
                a.iter().map(|v| v.to_bits()).collect(),
                b.iter().map(|v| v.to_bits()).collect(),
            );
            assert_eq!(a, b);
        }
        // The storage beyond the network is left alone.
        assert!(storage[storage.len() - 3..].iter().all(|v| v.is_nan()));
    }

    #[test]
    fn bad_files_and_small_storage_are_errors() {
        let bytes = shipped();
        let need = storage_len(64).unwrap();
        let mut small = vec![0.0; need - 1];
        assert_eq!(
            decode_into(&bytes, &mut small).unwrap_err(),
            WeightsError::BufferTooSmall {
                needed: need,
                got: need - 1
            }
        );
        let mut storage = vec![0.0; need];
        for len in (0..bytes.len()).step_by(997).chain([bytes.len() - 1]) {
            assert!(decode_into(&bytes[..len], &mut storage).is_err(), "{len}");
        }
        // A NaN weight is named.
        let mut corrupt = bytes.clone();
        let at = corrupt.len() - 4;
        corrupt[at..].copy_from_slice(&f32::NAN.to_le_bytes());
        assert!(matches!(
            decode_into(&corrupt, &mut storage),
            Err(WeightsError::NonFinite { .. })
        ));
    }
}
