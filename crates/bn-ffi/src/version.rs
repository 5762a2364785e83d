//! The ABI and crate versions.

use core::ffi::c_char;

/// The ABI version this header describes. It changes whenever a function's
/// signature, a struct's layout or a constant's meaning changes; compare it
/// with [`bn_abi_version`] at start-up.
pub const BN_ABI_VERSION: u32 = 1;

/// The crate version, NUL-terminated.
const VERSION: &str = concat!(env!("CARGO_PKG_VERSION"), "\0");

/// The ABI version of the linked library (`BN_ABI_VERSION` of the header it
/// was built with). A program built against another header must not call
/// the library.
#[unsafe(no_mangle)]
pub extern "C" fn bn_abi_version() -> u32 {
    BN_ABI_VERSION
}

/// The library's version (`"0.1.0"`), a static NUL-terminated string.
#[unsafe(no_mangle)]
pub extern "C" fn bn_version() -> *const c_char {
    VERSION.as_ptr().cast()
}
