//! Resource limits that a caller (the Python wheel, the CLI) puts on a
//! request before it allocates anything: the largest output it may build
//! and the most worker threads it may start.
//!
//! The size of each kind of request lives with the data it describes:
//! [`record::recording_bytes`](crate::record::recording_bytes) (per-step
//! recordings), [`record::method_runs_bytes`](crate::record::method_runs_bytes)
//! (one trial recorded per method, as MCAP recordings start),
//! [`collect::window_count`](crate::collect::window_count) and
//! [`Windows::bytes_for`](crate::collect::Windows::bytes_for) (training
//! windows), [`runner::summaries_bytes`](crate::runner::summaries_bytes)
//! (per-trial summaries) and [`eval::report_bytes`](crate::eval::report_bytes)
//! (an evaluation report). Each returns `None` when the size overflows
//! `u64`. [`check_output_bytes`] turns such a size and the caller's limit
//! into a [`SimError::TooLarge`] that states both. The limit is the
//! caller's policy, so the runners themselves do not enforce one; they do
//! allocate their large buffers fallibly ([`try_vec`]), so that a request
//! the allocator refuses is a [`SimError::AllocationFailed`], not an abort.
//!
//! ```
//! use bn_sim::limits::{DEFAULT_MAX_OUTPUT_BYTES, check_output_bytes};
//! use bn_sim::record::recording_bytes;
//!
//! // 100 trials of 10^8 steps, 25 float32 per step: 10^12 bytes.
//! let bytes = recording_bytes(100, 100_000_000);
//! assert_eq!(bytes, Some(1_000_000_000_000));
//! let e = check_output_bytes("the recording", bytes, DEFAULT_MAX_OUTPUT_BYTES).unwrap_err();
//! assert!(e.to_string().contains("1000000000000 bytes (931.3 GiB)"), "{e}");
//! assert!(check_output_bytes("the recording", recording_bytes(8, 1000), DEFAULT_MAX_OUTPUT_BYTES).is_ok());
//! ```

use alloc::string::String;
use alloc::vec::Vec;

use crate::error::SimError;

/// The largest `|coordinate|` of a start position and the largest orbit
/// radius `d*` (m).
pub const MAX_POSITION: f64 = 1e7;

/// The default limit on the output of one request: 4 GiB (2³² bytes).
///
/// A request builds its output once and, while it is converted for the
/// caller, about once more, so its peak memory is about twice this. It is
/// 43 million recorded steps (100 bytes each), 10 million training windows
/// of 60 steps, or 75 million trial summaries.
pub const DEFAULT_MAX_OUTPUT_BYTES: u64 = 4 << 30;

/// The most worker threads a request may ask for. Results never depend on
/// the thread count; more threads than cores only cost memory and start-up
/// time, and a million of them stall the machine.
pub const MAX_THREADS: usize = 1024;

/// `bytes` as a checked output size: `Ok(bytes)` when it is at most `max`,
/// else [`SimError::TooLarge`] naming `what`, the size and the limit
/// (`bytes = None`: the size overflows `u64`).
pub fn check_output_bytes(what: &str, bytes: Option<u64>, max: u64) -> Result<u64, SimError> {
    match bytes {
        Some(b) if b <= max => Ok(b),
        _ => Err(SimError::TooLarge {
            what: what.into(),
            bytes,
            max,
        }),
    }
}

/// `threads` (0 = one per core) if it is at most [`MAX_THREADS`], else
/// [`SimError::TooManyThreads`].
pub fn check_threads(threads: usize) -> Result<usize, SimError> {
    if threads > MAX_THREADS {
        return Err(SimError::TooManyThreads {
            threads,
            max: MAX_THREADS,
        });
    }
    Ok(threads)
}

/// `a × b × …` in `u64`, `None` on overflow.
pub fn product(factors: &[usize]) -> Option<u64> {
    factors
        .iter()
        .try_fold(1u64, |acc, &f| acc.checked_mul(u64::try_from(f).ok()?))
}

/// `n` bytes in binary units: `931.3 GiB`, `12.0 MiB`, `512 bytes`.
pub fn human_bytes(n: u64) -> String {
    crate::error::human_bytes(n)
}

/// `vec![value; len]`, but a [`SimError::AllocationFailed`] naming `what`
/// instead of an abort when the allocator refuses (or `len` elements
/// overflow the address space).
pub fn try_vec<T: Clone>(len: usize, value: T, what: &str) -> Result<Vec<T>, SimError> {
    let mut v = try_with_capacity(len, what)?;
    v.resize(len, value);
    Ok(v)
}

/// `Vec::with_capacity(capacity)`, but a [`SimError::AllocationFailed`]
/// naming `what` instead of an abort when the allocator refuses.
pub fn try_with_capacity<T>(capacity: usize, what: &str) -> Result<Vec<T>, SimError> {
    let mut v = Vec::new();
    v.try_reserve_exact(capacity)
        .map_err(|_| SimError::AllocationFailed {
            what: what.into(),
            bytes: product(&[capacity, core::mem::size_of::<T>()]),
        })?;
    Ok(v)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sizes_and_limits() {
        assert_eq!(product(&[100, 100_000_000, 25, 4]), Some(1_000_000_000_000));
        assert_eq!(product(&[usize::MAX, 2]), None);
        assert_eq!(product(&[]), Some(1));
        assert_eq!(human_bytes(512), "512 bytes");
        assert_eq!(human_bytes(4 << 30), "4.0 GiB");
        assert_eq!(human_bytes(1_000_000_000_000), "931.3 GiB");
        assert_eq!(check_output_bytes("x", Some(10), 10).unwrap(), 10);
        let e = check_output_bytes("the output", Some(11), 10).unwrap_err();
        assert_eq!(
            e.to_string(),
            "the output would take 11 bytes, over the limit of 10 bytes"
        );
        let e = check_output_bytes("the output", None, 10).unwrap_err();
        assert!(e.to_string().contains("more bytes than a u64 holds"), "{e}");
        assert_eq!(check_threads(0).unwrap(), 0);
        assert_eq!(check_threads(MAX_THREADS).unwrap(), MAX_THREADS);
        let e = check_threads(1_000_000).unwrap_err();
        assert!(e.to_string().contains("1000000") && e.to_string().contains("1024"));
    }

    #[test]
    fn refused_allocations_are_errors() {
        let e = try_vec(usize::MAX / 2, 0.0f32, "the rows").unwrap_err();
        assert!(matches!(e, SimError::AllocationFailed { .. }), "{e}");
        assert!(e.to_string().starts_with("cannot allocate the rows"), "{e}");
        assert_eq!(try_vec(3, 1u8, "x").unwrap(), [1, 1, 1]);
    }
}
