//! `cargo +nightly fuzz run scenario_json`: see `bearing_nav_fuzz::checks::check_scenario_json`.
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    bearing_nav_fuzz::checks::check_scenario_json(data);
});
