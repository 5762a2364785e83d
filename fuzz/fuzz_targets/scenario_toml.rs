//! `cargo +nightly fuzz run scenario_toml`: see `bearing_nav_fuzz::checks::check_scenario_toml`.
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    bearing_nav_fuzz::checks::check_scenario_toml(data);
});
