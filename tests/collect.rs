//! Closed-loop training-window collection with the truth/estimate mixing.

#![allow(clippy::unwrap_used)] // tests may unwrap

use bearing_nav::estimators::lstm::{Frame, ModelConfig, Normalization};
use bearing_nav::sim::collect::{Collection, collect_windows};
use bearing_nav::sim::{Models, Scenario, SimError};

fn scenario() -> Scenario {
    let mut s = Scenario::preset("nonholonomic").unwrap();
    s.trials = 6;
    s.steps = 200;
    s
}

fn fixture() -> Models {
    Models::with_lstm_file(
        &std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("crates/bn-estimators/tests/data/lstm_h16_l30.safetensors"),
    )
    .unwrap()
}

fn encoding() -> ModelConfig {
    ModelConfig {
        hidden_size: 16,
        horizon: 30,
        frame: Frame::LatestBearing,
        normalization: Normalization::for_gains(60.0, 10.0),
        k_t: 60.0,
        k_r: 10.0,
        d_star: 10.0,
        dt: 0.02,
    }
}

#[test]
fn ground_truth_windows_have_the_model_view() {
    let s = scenario();
    let c = Collection::default();
    let w = collect_windows(&s, &Models::default(), &encoding(), &c, &[0, 1, 2]).unwrap();
    assert_eq!(w.len(), 3 * (200 - 60));
    assert_eq!(w.inputs.len(), w.len() * 30);
    assert_eq!(w.trial[0], 0);
    assert_eq!(w.step[0], 60);
    assert!(
        w.inputs
            .iter()
            .flatten()
            .chain(w.targets.iter().flatten())
            .all(|v| v.is_finite())
    );
    // In the latest-bearing frame, the newest bearing of each window is [1, 0].
    for n in 0..w.len() {
        let newest = w.inputs[n * 30 + 29];
        assert!(
            (newest[0] - 1.0).abs() < 1e-5 && newest[1].abs() < 1e-5,
            "{newest:?}"
        );
    }
    // With perfect estimates the agent holds the orbit: |d| / d* ≈ 1 late on.
    let last = w.targets[w.len() - 1];
    let range = (last[0] * last[0] + last[1] * last[1]).sqrt();
    assert!((range - 1.0).abs() < 0.1, "{range}");
}

#[test]
fn any_split_of_the_trials_gives_the_same_windows() {
    let s = scenario();
    let models = fixture();
    let c = Collection {
        truth_probability: 0.5,
        first_step: 40,
        stride: 3,
    };
    let enc = models.lstm.as_ref().unwrap().config;
    let all = collect_windows(&s, &models, &enc, &c, &[0, 1, 2, 3, 4, 5]).unwrap();
    let a = collect_windows(&s, &models, &enc, &c, &[0, 1]).unwrap();
    let b = collect_windows(&s, &models, &enc, &c, &[2, 3, 4, 5]).unwrap();
    let n = a.len();
    assert_eq!(&all.inputs[..n * 30], &a.inputs[..]);
    assert_eq!(&all.inputs[n * 30..], &b.inputs[..]);
    assert_eq!(&all.targets[..n], &a.targets[..]);
    assert_eq!(&all.targets[n..], &b.targets[..]);
    // Mixing with the (random-weight) model changes the trajectories.
    let truth = collect_windows(
        &s,
        &models,
        &enc,
        &Collection {
            truth_probability: 1.0,
            ..c
        },
        &[0, 1],
    )
    .unwrap();
    assert_ne!(truth.targets, a.targets);
}

#[test]
fn bad_requests_are_errors() {
    let s = scenario();
    let c = Collection {
        truth_probability: 0.2,
        ..Collection::default()
    };
    assert!(matches!(
        collect_windows(&s, &Models::default(), &encoding(), &c, &[0]),
        Err(SimError::MissingWeights)
    ));
    let models = fixture();
    let mut other = encoding();
    other.horizon = 20;
    assert!(
        collect_windows(&s, &models, &other, &c, &[0]).is_err(),
        "encoding must match the model"
    );
    let zero_stride = Collection {
        stride: 0,
        ..Collection::default()
    };
    assert!(collect_windows(&s, &Models::default(), &encoding(), &zero_stride, &[0]).is_err());
    assert!(
        collect_windows(
            &s,
            &Models::default(),
            &encoding(),
            &Collection::default(),
            &[6]
        )
        .is_err()
    );
}
