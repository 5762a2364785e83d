//! `cargo +nightly fuzz run estimators`: see `bearing_nav_fuzz::checks::check_estimators`.
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    bearing_nav_fuzz::checks::check_estimators(data);
});
