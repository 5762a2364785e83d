//! `cargo +nightly fuzz run weights`: see `bearing_nav_fuzz::checks::check_weights`.
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    bearing_nav_fuzz::checks::check_weights(data);
});
