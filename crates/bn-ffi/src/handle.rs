//! Handles in caller memory: placing an object there and finding it again.
//!
//! A handle points at a [`Slot`]: a [`Header`] (a magic number per family of
//! object and the kind) followed by the object. `repr(C)` puts the header
//! first for every object type, so a handle can be checked before its type
//! is known.

use core::mem::{align_of, size_of};

use crate::guard;
use crate::status::bn_status;

/// The alignment, in bytes, of the memory every `*_init` function takes
/// (and so of every handle).
pub const BN_ALIGN: usize = 16;

/// What starts every handle.
#[repr(C)]
#[derive(Debug, Clone, Copy)]
pub(crate) struct Header {
    /// Which family made it ([`Family`]), so that a stray pointer or an
    /// estimator passed as a controller is refused.
    magic: u32,
    /// The `BN_ESTIMATOR_*`, `BN_CONTROLLER_*` or `BN_METHOD_*` kind.
    pub(crate) kind: u32,
}

/// A handle's memory: the header, then the object.
#[repr(C)]
pub(crate) struct Slot<T> {
    header: Header,
    /// The object.
    pub(crate) value: T,
}

/// The families of handle, each with its magic number.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u32)]
pub(crate) enum Family {
    /// `bn_estimator`: "BNes".
    Estimator = 0x424e_6573,
    /// `bn_controller`: "BNct".
    Controller = 0x424e_6374,
    /// `bn_method`: "BNmt".
    Method = 0x424e_6d74,
}

/// Bytes a handle holding a `T` takes.
pub(crate) const fn slot_size<T>() -> usize {
    size_of::<Slot<T>>()
}

/// `size` rounded up to a multiple of `align` (a power of two).
pub(crate) const fn round_up(size: usize, align: usize) -> usize {
    (size + align - 1) & !(align - 1)
}

/// Checks that `mem` (of `size` bytes) can hold `needed` bytes aligned to
/// [`BN_ALIGN`].
pub(crate) fn check_memory(mem: *mut u8, size: usize, needed: usize) -> Result<(), bn_status> {
    let needed = needed.max(size_of::<Header>());
    if mem.is_null() {
        return Err(bn_status::BN_ERR_NULL_POINTER);
    }
    if !(mem as usize).is_multiple_of(BN_ALIGN) {
        return Err(bn_status::BN_ERR_MISALIGNED);
    }
    if size < needed {
        return Err(bn_status::BN_ERR_MEMORY_TOO_SMALL);
    }
    Ok(())
}

/// Clears the header at `mem`, so that a handle that was there before no
/// longer passes [`kind_of`] while `mem` is rebuilt (or after a failed
/// init).
///
/// # Safety
/// `mem` must pass [`check_memory`] for at least `size_of::<Header>()`
/// bytes.
pub(crate) unsafe fn invalidate(mem: *mut u8) {
    // SAFETY: aligned (BN_ALIGN ≥ align_of::<Header>()) and writable for
    // the header's bytes per the contract.
    unsafe {
        mem.cast::<Header>().write(Header { magic: 0, kind: 0 });
    }
}

/// Writes `value` as a handle of `family` and `kind` at the start of `mem`
/// and returns the handle.
///
/// # Safety
/// `mem` must pass [`check_memory`] for [`slot_size::<T>()`] bytes and be
/// valid for writes of that many bytes; the object is not dropped (every
/// object placed here has no destructor that matters: no heap, no
/// resources).
pub(crate) unsafe fn place<T>(mem: *mut u8, family: Family, kind: u32, value: T) -> *mut Slot<T> {
    const { assert!(align_of::<Slot<T>>() <= BN_ALIGN) };
    let slot = mem.cast::<Slot<T>>();
    // SAFETY: the caller checked that `mem` is non-null, aligned to
    // `BN_ALIGN` (≥ the slot's alignment, asserted above) and holds at least
    // `size_of::<Slot<T>>()` writable bytes.
    unsafe {
        slot.write(Slot {
            header: Header {
                magic: family as u32,
                kind,
            },
            value,
        });
    }
    slot
}

/// The kind of the handle `handle` of `family`, after checking it is one.
///
/// # Safety
/// `handle`, if non-null and aligned, must point to readable memory of at
/// least `size_of::<Header>()` bytes (a handle, or memory the caller owns).
pub(crate) unsafe fn kind_of(handle: *const u8, family: Family) -> Result<u32, bn_status> {
    if handle.is_null() {
        return Err(bn_status::BN_ERR_NULL_POINTER);
    }
    if !(handle as usize).is_multiple_of(BN_ALIGN) {
        return Err(bn_status::BN_ERR_MISALIGNED);
    }
    // SAFETY: non-null, aligned (BN_ALIGN ≥ align_of::<Header>()), and
    // readable per the caller's contract; `Header` is two `u32`s, valid for
    // any bit pattern.
    let header = unsafe { handle.cast::<Header>().read() };
    if header.magic != family as u32 {
        return Err(bn_status::BN_ERR_BAD_HANDLE);
    }
    Ok(header.kind)
}

/// The object of type `T` in the handle `handle`.
///
/// # Safety
/// `handle` must be a handle that [`place`] made with a `T` (checked by the
/// caller through [`kind_of`]), not used elsewhere for the lifetime `'a`.
pub(crate) unsafe fn value_mut<'a, T>(handle: *mut u8) -> &'a mut T {
    // SAFETY: per the contract, `handle` points to a live, initialised
    // `Slot<T>` that nothing else borrows.
    unsafe { &mut (*handle.cast::<Slot<T>>()).value }
}

/// The body of every `*_init` function whose handle holds one `T`: writes
/// a null handle to `out`, checks `mem` for a `T`'s slot, clears any
/// earlier header there, builds the object with `build` and places it as a
/// handle of `family` and `kind`, whose pointer goes to `out`.
///
/// # Safety
/// `mem` must be valid for `size` writable bytes; `out` null or valid for
/// one write.
pub(crate) unsafe fn init<T, H>(
    mem: *mut u8,
    size: usize,
    out: *mut *mut H,
    family: Family,
    kind: u32,
    build: impl FnOnce() -> Result<T, bn_status>,
) -> bn_status {
    guard::status(|| {
        if out.is_null() {
            return Err(bn_status::BN_ERR_NULL_POINTER);
        }
        // SAFETY: `out` is non-null and, per the contract, valid for a write.
        unsafe { out.write(core::ptr::null_mut()) };
        check_memory(mem, size, slot_size::<T>())?;
        // SAFETY: `mem` passed `check_memory`.
        unsafe { invalidate(mem) };
        let value = build()?;
        // SAFETY: `mem` passed `check_memory` for the slot's size and is
        // writable per the contract.
        let slot = unsafe { place(mem, family, kind, value) };
        // SAFETY: as above.
        unsafe { out.write(slot.cast()) };
        Ok(())
    })
}

/// Reads `*input` (a configuration or an observation), or fails with
/// `BN_ERR_NULL_POINTER`.
///
/// # Safety
/// `input` null or valid for one read.
pub(crate) unsafe fn read<C: Copy>(input: *const C) -> Result<C, bn_status> {
    if input.is_null() {
        return Err(bn_status::BN_ERR_NULL_POINTER);
    }
    // SAFETY: non-null and valid for a read per the contract; the inputs
    // are plain `f32`/`u32`/`u8` structs, valid for any bit pattern.
    Ok(unsafe { input.read_unaligned() })
}
