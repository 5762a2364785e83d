//! The paper's windowed LSTM from the bytes of a weights file.
//!
//! The weights (a bearing-nav safetensors file, linked in as a blob or read
//! from flash) are decoded once, at `bn_lstm_init`, into the handle's own
//! memory, with the window and the network's scratch after them: the bytes
//! may be freed afterwards, and a step touches nothing else.

use bn_estimators::WindowedLstm;
use bn_estimators::lstm::{ModelConfig, SafeTensors, decode};

use crate::estimator::{BN_ESTIMATOR_LSTM, bn_estimator};
use crate::guard;
use crate::handle::{self, BN_ALIGN, Family, round_up, slot_size};
use crate::status::bn_status;
use crate::types::bn_vec2;

/// The estimator in an LSTM handle: its weights and buffer are `f32`
/// arrays in the same caller memory, after the slot (see [`layout`]); the
/// `'static` lifetimes stand for "as long as the handle's memory".
pub(crate) struct LstmSlot {
    /// The windowed estimator over the decoded network. Its slices must
    /// never be copied out of the slot: they live only as long as the
    /// handle's memory.
    pub(crate) estimator: WindowedLstm<&'static [f32], &'static mut [f32]>,
}

/// Where the parts of an LSTM handle lie in its memory, in bytes from its
/// start: the slot, the network's `weights` `f32`s from `weights_at`, then
/// the window's `buffer` `f32`s; `total` bytes in all.
struct Layout {
    weights_at: usize,
    weights: usize,
    buffer_at: usize,
    buffer: usize,
    total: usize,
}

/// The layout for a model of `config`, or `None` if it overflows.
fn layout(config: &ModelConfig) -> Option<Layout> {
    let weights = decode::storage_len(config.hidden_size)?;
    let buffer = WindowedLstm::<&[f32], &mut [f32]>::buffer_len(config.hidden_size, config.horizon);
    let weights_at = round_up(slot_size::<LstmSlot>(), BN_ALIGN);
    let buffer_at = weights_at.checked_add(weights.checked_mul(4)?)?;
    let total = buffer_at.checked_add(buffer.checked_mul(4)?)?;
    Some(Layout {
        weights_at,
        weights,
        buffer_at,
        buffer,
        total,
    })
}

/// The weights bytes as a slice.
///
/// # Safety
/// `weights` null, or valid for `len` reads.
unsafe fn bytes<'a>(weights: *const u8, len: usize) -> Result<&'a [u8], bn_status> {
    if weights.is_null() {
        return Err(bn_status::BN_ERR_NULL_POINTER);
    }
    if len > isize::MAX as usize {
        return Err(bn_status::BN_ERR_BAD_PARAMETER);
    }
    // SAFETY: non-null and valid for `len` bytes per the contract; `u8`
    // has no alignment requirement.
    Ok(unsafe { core::slice::from_raw_parts(weights, len) })
}

/// The layout for the weights file `file`.
fn layout_of(file: &[u8]) -> Result<Layout, bn_status> {
    let parsed = SafeTensors::parse(file)?;
    let config = ModelConfig::from_safetensors(&parsed)?;
    layout(&config).ok_or(bn_status::BN_ERR_BAD_WEIGHTS)
}

/// What a weights file says about its model (`bn_lstm_query`); all zeros
/// on an error.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct bn_lstm_info {
    /// Hidden size `H` of the LSTM layer.
    pub hidden_size: u32,
    /// Window length `l` (observations): the network runs once the window
    /// is full (or from the first step for a model trained on partial
    /// windows); until then the estimate is the held initial position.
    pub horizon: u32,
    /// The control period the model was trained for (s): step it at this
    /// period.
    pub dt: f32,
    /// The tangential gain `k_t` the model was trained with (m/s).
    pub k_t: f32,
    /// The radial gain `k_r` the model was trained with (1/s).
    pub k_r: f32,
    /// The orbit radius `d*` the model was trained for (m).
    pub d_star: f32,
}

/// Writes to `*info` what the weights file `weights` (`len` bytes) says
/// about its model: sizes, period and gains (zeros on an error). Only the
/// file's header and metadata are read.
///
/// # Safety
/// `weights` null or valid for `len` reads; `info` null or valid for one
/// write.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn bn_lstm_query(
    weights: *const u8,
    len: usize,
    info: *mut bn_lstm_info,
) -> bn_status {
    guard::status(|| {
        if info.is_null() {
            return Err(bn_status::BN_ERR_NULL_POINTER);
        }
        // SAFETY: non-null, valid for a write per the contract.
        unsafe { info.write(bn_lstm_info::default()) };
        // SAFETY: per the contract.
        let file = unsafe { bytes(weights, len)? };
        let parsed = SafeTensors::parse(file)?;
        let c = ModelConfig::from_safetensors(&parsed)?;
        let count = |n: usize| u32::try_from(n).map_err(|_| bn_status::BN_ERR_BAD_WEIGHTS);
        let out = bn_lstm_info {
            hidden_size: count(c.hidden_size)?,
            horizon: count(c.horizon)?,
            dt: c.dt,
            k_t: c.k_t,
            k_r: c.k_r,
            d_star: c.d_star,
        };
        // SAFETY: as above.
        unsafe { info.write(out) };
        Ok(())
    })
}

/// Writes to `*size` the bytes of memory (aligned to `BN_ALIGN`) an LSTM
/// estimator for the weights file `weights` (`len` bytes) needs: the
/// decoded network, its window and scratch. For the shipped
/// `weights/lstm-h64.safetensors` (H = 64, l = 60) that is 76,368 bytes on
/// the Cortex-M4F (a little more on a 64-bit host).
/// Only the file's header and metadata are read; `bn_lstm_init` checks the
/// tensors.
///
/// # Safety
/// `weights` null or valid for `len` reads; `size` null or valid for one
/// write.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn bn_lstm_size(
    weights: *const u8,
    len: usize,
    size: *mut usize,
) -> bn_status {
    guard::status(|| {
        if size.is_null() {
            return Err(bn_status::BN_ERR_NULL_POINTER);
        }
        // SAFETY: non-null, valid for a write per the contract.
        unsafe { size.write(0) };
        // SAFETY: per the contract.
        let file = unsafe { bytes(weights, len)? };
        let l = layout_of(file)?;
        // SAFETY: as above.
        unsafe { size.write(l.total) };
        Ok(())
    })
}

/// Initialises the paper's windowed LSTM from the weights file `weights`
/// (`len` bytes; decoded into `mem`, so the bytes may be freed afterwards)
/// in `mem` (`size` bytes, at least what `bn_lstm_size` says, aligned to
/// `BN_ALIGN`), with the initial target position estimate
/// `initial_position` (held until the window is full), and writes its
/// handle to `*out` (null on an error). The period, gains, window and
/// normalisation are the file's.
///
/// # Safety
/// `mem` must be valid for `size` writable bytes and stay valid, and not be
/// used otherwise, while the handle is used; `weights` null or valid for
/// `len` reads; `out` null or valid for one write.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn bn_lstm_init(
    mem: *mut u8,
    size: usize,
    weights: *const u8,
    len: usize,
    initial_position: bn_vec2,
    out: *mut *mut bn_estimator,
) -> bn_status {
    guard::status(|| {
        if out.is_null() {
            return Err(bn_status::BN_ERR_NULL_POINTER);
        }
        // SAFETY: non-null, valid for a write per the contract.
        unsafe { out.write(core::ptr::null_mut()) };
        // SAFETY: per the contract.
        let file = unsafe { bytes(weights, len)? };
        if mem.is_null() {
            return Err(bn_status::BN_ERR_NULL_POINTER);
        }
        if !(initial_position.x.is_finite() && initial_position.y.is_finite()) {
            return Err(bn_status::BN_ERR_BAD_PARAMETER);
        }
        let l = layout_of(file)?;
        handle::check_memory(mem, size, l.total)?;
        // SAFETY: `mem` passed `check_memory`; the header is cleared before
        // the memory is zeroed and decoded into, so no earlier handle there
        // survives a failure half way.
        unsafe { handle::invalidate(mem) };
        // SAFETY: `mem` holds `l.total` writable bytes (checked), aligned to
        // BN_ALIGN; `weights_at` and `buffer_at` are multiples of 4 inside
        // it, so the two ranges are aligned `f32` arrays that do not overlap
        // each other or the slot (which ends before `weights_at`). They are
        // zeroed before the slices are made, and live as long as `mem`,
        // which the caller keeps for the handle's lifetime.
        let (storage, buffer): (&'static mut [f32], &'static mut [f32]) = unsafe {
            let w = mem.add(l.weights_at).cast::<f32>();
            let b = mem.add(l.buffer_at).cast::<f32>();
            w.write_bytes(0, l.weights);
            b.write_bytes(0, l.buffer);
            (
                core::slice::from_raw_parts_mut(w, l.weights),
                core::slice::from_raw_parts_mut(b, l.buffer),
            )
        };
        let (config, model) = decode::decode_into(file, storage)?;
        let estimator = WindowedLstm::new(model, config, buffer, initial_position.into())?;
        // SAFETY: `mem` passed `check_memory` for `l.total` ≥ the slot's size.
        let slot = unsafe {
            handle::place(
                mem,
                Family::Estimator,
                BN_ESTIMATOR_LSTM,
                LstmSlot { estimator },
            )
        };
        // SAFETY: as above.
        unsafe { out.write(slot.cast()) };
        Ok(())
    })
}
