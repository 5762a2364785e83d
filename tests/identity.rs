//! The reproduction's numbers do not move: per-trial results of every eval
//! preset at its default seed, the nonholonomic set at seed 7 and the four
//! Table II configs, for every method, equal bit for bit those recorded in
//! `tests/fixtures/identity.json` before the methods became estimator ×
//! controller pairs of a registry (commit 04ec8b4).
//!
//! Each run takes a few trials of the full scenario (trial `i` depends only
//! on `(seed, i)`), through `summarize_trials`, the runner `bn-cli eval`
//! and the wheel use. Whole `eval --json` outputs are compared with
//! `scripts/compare_eval.py BEFORE.json AFTER.json`.

use std::path::Path;

use bearing_nav::sim::metrics::TrialSummary;
use bearing_nav::sim::runner::summarize_trials;
use bearing_nav::sim::{Method, Models, Scenario};
use serde::Deserialize;

#[derive(Deserialize)]
struct Fixture {
    runs: Vec<Run>,
}

#[derive(Deserialize)]
struct Run {
    scenario: String,
    seed: Option<u64>,
    weights: String,
    methods: Vec<String>,
    trials: Vec<Trial>,
}

#[derive(Deserialize)]
struct Trial {
    index: usize,
    results: Vec<Recorded>,
}

/// A trial summary as recorded: the bits of its five means in hex (JSON
/// decimals would need an exactly rounding parser).
#[derive(Deserialize)]
struct Recorded {
    bits: [String; 5],
    lost: bool,
    lost_at_step: Option<u32>,
}

impl Recorded {
    fn key(&self) -> ([u64; 5], bool, Option<u32>) {
        let b = |s: &String| {
            if s == "nan" {
                u64::MAX
            } else {
                u64::from_str_radix(s, 16).expect("hex bits")
            }
        };
        (
            [
                b(&self.bits[0]),
                b(&self.bits[1]),
                b(&self.bits[2]),
                b(&self.bits[3]),
                b(&self.bits[4]),
            ],
            self.lost,
            self.lost_at_step,
        )
    }
}

fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

fn bits(t: &TrialSummary) -> ([u64; 5], bool, Option<u32>) {
    // NaN (a diverged trial, `null` in JSON) compares equal to NaN.
    let b = |v: f64| if v.is_nan() { u64::MAX } else { v.to_bits() };
    (
        [
            b(t.control.whole),
            b(t.control.last),
            b(t.estimation.whole),
            b(t.estimation.last),
            b(t.mean_target_speed),
        ],
        t.lost,
        t.lost_at_step,
    )
}

#[test]
fn every_preset_seed_and_table2_config_gives_the_recorded_bits() {
    let text = std::fs::read_to_string(root().join("tests/fixtures/identity.json"))
        .expect("fixture exists");
    let fixture: Fixture = serde_json::from_str(&text).expect("fixture parses");
    let mut compared = 0;
    for run in &fixture.runs {
        let mut scenario = if run.scenario.ends_with(".toml") {
            Scenario::from_file(&root().join(&run.scenario)).expect("scenario file")
        } else {
            Scenario::preset(&run.scenario).expect("preset")
        };
        if let Some(seed) = run.seed {
            scenario.seed = seed;
        }
        let models = Models::with_lstm_file(&root().join(&run.weights)).expect("weights");
        let indices: Vec<usize> = run.trials.iter().map(|t| t.index).collect();
        for (m, name) in run.methods.iter().enumerate() {
            let method: Method = name.parse().expect("method");
            let got = summarize_trials(&scenario, method, &models, None, &indices, &|_| {})
                .expect("runs");
            for (trial, got) in run.trials.iter().zip(&got) {
                assert_eq!(
                    bits(got),
                    trial.results[m].key(),
                    "{} seed {:?}, {name}, trial {}",
                    run.scenario,
                    run.seed,
                    trial.index
                );
                compared += 1;
            }
        }
    }
    assert!(compared > 150, "only {compared} trial results compared");
}
