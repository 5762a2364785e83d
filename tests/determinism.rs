//! Same seed, same bits: for any thread count and any chunking of trials.

#![allow(clippy::unwrap_used)] // tests may unwrap

use bearing_nav::sim::eval::{evaluate, run_trial};
use bearing_nav::sim::{Method, Models, Scenario};

/// The random-weight H = 16, l = 30 parity fixture: any weights do for
/// determinism.
fn models() -> Models {
    Models::with_lstm_file(
        &std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("crates/bn-estimators/tests/data/lstm_h16_l30.safetensors"),
    )
    .unwrap()
}

fn scenario() -> Scenario {
    let mut s = Scenario::preset("nonholonomic").unwrap();
    s.trials = 24;
    s.steps = 400;
    s.noise.input_std = 0.1;
    s
}

fn report_json(threads: usize, s: &Scenario) -> String {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap();
    let report = pool
        .install(|| evaluate(s, &Method::ALL, &models(), &|_| {}))
        .unwrap();
    serde_json::to_string(&report).unwrap()
}

#[test]
fn one_and_two_threads_give_identical_reports() {
    let s = scenario();
    assert_eq!(report_json(1, &s), report_json(2, &s));
}

#[test]
fn a_trial_does_not_depend_on_the_others() {
    let s = scenario();
    let models = models();
    let full = evaluate(&s, &Method::ALL, &models, &|_| {}).unwrap();
    for index in [0, 7, 23] {
        assert_eq!(
            run_trial(&s, &Method::ALL, &models, index).unwrap(),
            full.trials[index]
        );
    }
    // A different trial count leaves the first trials unchanged (no sweep).
    let mut longer = s.clone();
    longer.trials = 40;
    let more = evaluate(&longer, &Method::ALL, &models, &|_| {}).unwrap();
    assert_eq!(&more.trials[..24], &full.trials[..]);
}

#[test]
fn seeds_change_the_results() {
    let s = scenario();
    let mut other = s.clone();
    other.seed = 1;
    assert_ne!(report_json(2, &s), report_json(2, &other));
}

#[test]
fn lockstep_lstm_does_not_depend_on_threads() {
    let s = scenario();
    let lockstep = Models {
        lockstep_batch: 5,
        ..models()
    };
    let run = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| evaluate(&s, &[Method::LSTM, Method::DEGHAT], &lockstep, &|_| {}))
            .unwrap()
    };
    let one = run(1);
    assert_eq!(
        serde_json::to_string(&one).unwrap(),
        serde_json::to_string(&run(2)).unwrap()
    );
    // Running one chunk on its own reproduces it, and so does any other
    // chunking: the batched kernel gives every window the batch-1 bits.
    let loaded = lockstep.lstm.as_deref().unwrap();
    let runner = bearing_nav::sim::lockstep::LstmLockstep::new(loaded);
    let chunk = [5usize, 6, 7, 8, 9];
    let got = runner.run::<()>(&s, &chunk, None).unwrap();
    for (summary, &index) in got.iter().zip(&chunk) {
        assert_eq!(summary, &one.trials[index].results[0], "trial {index}");
    }
    let other = [9usize, 2, 6];
    let got = runner.run::<()>(&s, &other, None).unwrap();
    for (summary, &index) in got.iter().zip(&other) {
        assert_eq!(summary, &one.trials[index].results[0], "trial {index}");
    }
}

#[test]
fn a_team_gives_identical_reports_on_one_and_two_threads() {
    let mut s = scenario();
    s.trials = 8;
    s.team.agents = 3;
    s.sensor.bearing_std = 0.01;
    s.sensor.dropout = 0.1;
    s.network.loss = 0.3;
    s.network.latency_steps = 2;
    let methods = bearing_nav::sim::method::Registry::builtin()
        .methods("deghat,bearing-nav,central:bearing-nav,distributed:bearing-nav")
        .unwrap();
    let json = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        let report = pool
            .install(|| evaluate(&s, &methods, &Models::default(), &|_| {}))
            .unwrap();
        serde_json::to_string(&report).unwrap()
    };
    let one = json(1);
    assert_eq!(one, json(2));
    assert!(
        one.contains("\"spacing_deg\""),
        "the team's metrics are in the report"
    );
}
