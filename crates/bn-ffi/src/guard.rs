//! No panic crosses the boundary: with `std`, each call runs under
//! `catch_unwind`; without it there is no unwinding (the core stops in the
//! panic handler), and no call is known to panic.

use crate::status::bn_status;

/// Runs `f`, turning a panic into `on_panic` (with `std`).
#[inline]
pub(crate) fn guard<R>(on_panic: R, f: impl FnOnce() -> R) -> R {
    #[cfg(feature = "std")]
    {
        std::panic::catch_unwind(core::panic::AssertUnwindSafe(f)).unwrap_or(on_panic)
    }
    #[cfg(not(feature = "std"))]
    {
        let _ = on_panic;
        f()
    }
}

/// [`guard`] for a call that returns a status.
#[inline]
pub(crate) fn status(f: impl FnOnce() -> Result<(), bn_status>) -> bn_status {
    guard(bn_status::BN_ERR_INTERNAL, || match f() {
        Ok(()) => bn_status::BN_OK,
        Err(e) => e,
    })
}
