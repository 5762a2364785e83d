//! Fuzz targets of bearing-nav (cargo-fuzz / libFuzzer, nightly).
//!
//! The checks live in [`checks`], a file the stable corpus replay
//! (`tests/fuzz_corpus.rs` in the root package) includes as well; the
//! targets in `fuzz_targets/` are one-line calls into it. See
//! `fuzz/README.md` for the commands.

pub mod checks;
