//! # bn-ffi
//!
//! The C ABI of bearing-nav's estimators and controllers, for C and C++
//! flight stacks (PX4, ArduPilot, vendor SDKs, RTOS projects). The header is
//! `include/bearing_nav.h` in the repository, generated from this crate by
//! cbindgen and checked against a fresh generation by the tests;
//! `docs/c-api.md` is the guide.
//!
//! * **No allocator.** Every handle lives in memory the caller provides: ask
//!   `bn_*_size()` how many bytes, align them to [`BN_ALIGN`], and pass them
//!   to an `*_init` function, which returns the handle (a pointer into that
//!   memory). Nothing is freed: the memory is the caller's to reuse once the
//!   handle is no longer used.
//! * **Error codes, never a crash.** Every function returns a [`bn_status`]
//!   (or a size, 0 for an unknown kind); a null pointer, memory too small or
//!   misaligned, a bad parameter, bad weights, a non-finite input and a
//!   failed step each have their code, and [`bn_status_name`] /
//!   [`bn_status_message`] name it. On an error every output is written as
//!   NaN, so that a caller that ignores the status cannot act on a stale
//!   value. With the `std` feature (the host build) a panic, of which none is
//!   known, is caught and returned as `BN_ERR_INTERNAL`.
//! * **The same numbers as Rust.** Each call runs the `bn-estimators` /
//!   `bn-control` code a Rust caller runs, with the same `f32` arithmetic.
//! * **One handle per thread**: a handle is not synchronised; different
//!   handles may be used from different threads at once.
//!
//! Units are SI (m, m/s, s, rad), in one world frame of the caller's
//! choosing (x, y); the timing convention is the library's (see
//! `bn_estimators::Estimator`): the observation of step `k` carries the
//! bearing measured at step `k`, the agent velocity applied over the previous
//! step and the agent position at step `k`.
#![cfg_attr(not(feature = "std"), no_std)]
// The C ABI dereferences caller pointers and places handles in caller
// memory; every `unsafe` block says why it is sound.
#![allow(unsafe_code)]
// C names: the ABI's types are `bn_*` in C and in Rust alike.
#![allow(non_camel_case_types)]

pub mod controller;
pub mod estimator;
mod guard;
mod handle;
pub mod lstm;
pub mod method;
pub mod status;
pub mod types;
pub mod version;

pub use controller::*;
pub use estimator::*;
pub use handle::BN_ALIGN;
pub use lstm::*;
pub use method::*;
pub use status::*;
pub use types::*;
pub use version::*;

/// Without `std` (on a microcontroller) the library needs a panic handler.
/// No call is known to panic: every input is checked and the estimators and
/// controllers never panic in a step. Should one, the core stops here.
#[cfg(all(not(feature = "std"), target_os = "none"))]
#[panic_handler]
fn panic(_: &core::panic::PanicInfo<'_>) -> ! {
    loop {
        core::hint::spin_loop();
    }
}
