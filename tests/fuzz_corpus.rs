//! The fuzz corpus, replayed on stable: every committed input under
//! `fuzz/corpus/<target>/` (files named `seed-*` or `regress-*`) goes
//! through the same check as the libFuzzer target of that name
//! (`fuzz/src/checks.rs`, included here as it is), so CI exercises the
//! corpus and every crash once found without a nightly toolchain.
//!
//! `BN_FUZZ_CORPUS_ALL=1 cargo test --test fuzz_corpus` replays every file
//! of the corpus directories instead, the entries a local
//! `cargo +nightly fuzz run` added too (they are not committed).

#![allow(clippy::unwrap_used)] // tests may unwrap

#[path = "../fuzz/src/checks.rs"]
#[allow(dead_code)] // the fuzz crate's helpers the replay does not call
mod checks;

use std::path::{Path, PathBuf};

/// The corpus inputs of `target`, sorted; at least one (a missing corpus
/// is a mistake, not an empty pass).
fn inputs(target: &str) -> Vec<PathBuf> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("fuzz/corpus")
        .join(target);
    let all = std::env::var_os("BN_FUZZ_CORPUS_ALL").is_some_and(|v| v == "1");
    let mut files: Vec<PathBuf> = std::fs::read_dir(&dir)
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
        .map(|entry| entry.unwrap().path())
        .filter(|p| p.is_file())
        .filter(|p| {
            let name = p.file_name().unwrap().to_string_lossy();
            all || name.starts_with("seed-") || name.starts_with("regress-")
        })
        .collect();
    files.sort();
    assert!(!files.is_empty(), "no corpus inputs in {}", dir.display());
    files
}

/// Runs `check` on every input of `target`, naming the input that fails.
fn replay(target: &str, check: fn(&[u8])) -> usize {
    let files = inputs(target);
    for path in &files {
        let bytes = std::fs::read(path).unwrap();
        if std::panic::catch_unwind(|| check(&bytes)).is_err() {
            panic!("fuzz target {target}: input {} fails", path.display());
        }
    }
    files.len()
}

#[test]
fn weights_corpus() {
    replay("weights", checks::check_weights);
}

#[test]
fn scenario_toml_corpus() {
    replay("scenario_toml", checks::check_scenario_toml);
}

#[test]
fn scenario_json_corpus() {
    replay("scenario_json", checks::check_scenario_json);
}

#[test]
fn estimators_corpus() {
    replay("estimators", checks::check_estimators);
}

/// The seeds mean what their names say: a seed weights file loads, a seed
/// scenario parses and validates (apart from the ones named for what makes
/// them fail), so the corpus starts the fuzzer from real inputs.
#[test]
fn seeds_are_what_they_say() {
    use bearing_nav::estimators::lstm::LoadedModel;
    use bearing_nav::sim::Scenario;
    for path in inputs("weights") {
        let name = path.file_name().unwrap().to_string_lossy().into_owned();
        if name.starts_with("seed-") {
            let bytes = std::fs::read(&path).unwrap();
            if let Err(e) = LoadedModel::from_safetensors(&bytes) {
                panic!("{name} does not load: {e}");
            }
        }
    }
    let rejected = ["nan", "not-an-object", "unknown-field"];
    for target in ["scenario_toml", "scenario_json"] {
        for path in inputs(target) {
            let name = path.file_name().unwrap().to_string_lossy().into_owned();
            if !name.starts_with("seed-") {
                continue;
            }
            let parsed = Scenario::from_file(&path);
            let expect_ok = !rejected.iter().any(|r| name.contains(r));
            assert_eq!(
                parsed.is_ok(),
                expect_ok,
                "{target}/{name}: {:?}",
                parsed.err()
            );
        }
    }
    // check_scenario compares the Deghat lanes and the LSTM lock step with
    // the per-trial runs of these two entries of the `all` group.
    let all = bearing_nav::sim::method::Registry::builtin()
        .methods("all")
        .unwrap();
    for m in [
        bearing_nav::sim::Method::DEGHAT,
        bearing_nav::sim::Method::LSTM,
    ] {
        assert!(all.iter().any(|a| a.is(m)), "{m} is not in `all`");
    }
    // The observation seeds are long enough to matter.
    for path in inputs("estimators") {
        let bytes = std::fs::read(&path).unwrap();
        let n = checks::decode_observations(&bytes).len();
        assert!(
            n >= 24,
            "{}: only {n} observations",
            path.file_name().unwrap().to_string_lossy()
        );
    }
}
