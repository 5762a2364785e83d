//! Closed-loop training-window collection with the truth/estimate mixing.

#![allow(clippy::unwrap_used)] // tests may unwrap

use bearing_nav::estimators::lstm::{Frame, ModelConfig, Normalization, PartialWindows};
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
        partial_windows: PartialWindows::Hold,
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
        ..Collection::default()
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

/// Recording trials with the LSTM under mixing and cutting windows from the
/// recording gives exactly the windows `collect_windows` cuts: the Python
/// wheel's path and the trainer's path agree.
#[test]
fn recorded_trials_cut_the_same_windows_as_collection() {
    use bearing_nav::sim::Method;
    use bearing_nav::sim::record::{ROW_WIDTH, field, record_trials};
    let s = scenario();
    let models = fixture();
    let enc = models.lstm.as_ref().unwrap().config;
    let c = Collection {
        truth_probability: 0.4,
        first_step: 40,
        stride: 3,
        ..Collection::default()
    };
    let indices = [1, 3, 4];
    let collected = collect_windows(&s, &models, &enc, &c, &indices).unwrap();
    let rec = record_trials(&s, Method::LSTM, &models, Some(0.4), &indices).unwrap();
    assert_eq!(rec.rows.len(), 3 * 200 * ROW_WIDTH);
    let cut = rec.windows(&enc, 40, 3).unwrap();
    assert_eq!(cut, collected);

    // About 40 % of the steps acted on the truth; recorded errors are the
    // model's own, not zero on those steps.
    let used = field("truth_used").unwrap();
    let err = field("estimation_error").unwrap();
    let (mut truth_steps, mut nonzero) = (0, 0);
    for t in 0..3 {
        for k in 60..200 {
            let row = rec.row(t, k);
            truth_steps += usize::from(row[used.offset] == 1.0);
            nonzero += usize::from(row[err.offset] > 0.0);
        }
    }
    let fraction = truth_steps as f64 / (3.0 * 140.0);
    assert!((0.3..0.5).contains(&fraction), "{fraction}");
    assert_eq!(nonzero, 3 * 140);

    // Chunks of trial indices recorded separately concatenate to one call.
    let a = record_trials(&s, Method::LSTM, &models, Some(0.4), &[1]).unwrap();
    let b = record_trials(&s, Method::LSTM, &models, Some(0.4), &[3, 4]).unwrap();
    let joined: Vec<f32> = a.rows.iter().chain(&b.rows).copied().collect();
    assert_eq!(joined, rec.rows);
    // Without mixing the recording agrees with the evaluation's summaries.
    let plain = record_trials(&s, Method::DEGHAT, &Models::default(), None, &[2]).unwrap();
    let summary = Method::DEGHAT
        .run_trial(&s, &Models::default(), 2, &mut ())
        .unwrap();
    assert_eq!(plain.summaries[0], summary);
    let ctrl = field("control_error").unwrap();
    let mean: f64 = (0..200)
        .map(|k| f64::from(plain.row(0, k)[ctrl.offset]))
        .sum::<f64>()
        / 200.0;
    assert!(
        (mean - summary.control.whole).abs() < 1e-4,
        "{mean} vs {summary:?}"
    );
}

/// A zero-pad model gets windows from step 0 (left-padded with zero rows
/// while they fill), and the collection's method puts its controller in the
/// loop: the exact orbit law gives other trajectories than the paper's; a
/// method whose estimator is not the LSTM is refused.
#[test]
fn partial_windows_and_the_method_in_the_loop() {
    use bearing_nav::sim::Method;
    let s = scenario();
    let padded = ModelConfig {
        partial_windows: PartialWindows::ZeroPad,
        ..encoding()
    };
    let c = Collection {
        first_step: 0,
        ..Collection::default()
    };
    let w = collect_windows(&s, &Models::default(), &padded, &c, &[0]).unwrap();
    assert_eq!(w.len(), 200);
    assert_eq!(w.step[0], 0);
    for k in 0..30 {
        let window = &w.inputs[k * 30..(k + 1) * 30];
        let padding = 30 - (k + 1);
        assert!(window[..padding].iter().all(|row| *row == [0.0; 4]), "{k}");
        assert!(window[padding..].iter().all(|row| row[0] != 0.0), "{k}");
    }
    // From step 29 on, the windows are those of the paper's rule.
    let full = collect_windows(&s, &Models::default(), &encoding(), &c, &[0]).unwrap();
    assert_eq!(full.step[0], 29);
    assert_eq!(&w.inputs[29 * 30..], &full.inputs[..]);

    let registry = bearing_nav::sim::method::Registry::builtin();
    let exact = Collection {
        method: registry.method("lstm+exact-orbit").unwrap(),
        ..c
    };
    let orbit = collect_windows(&s, &Models::default(), &padded, &exact, &[0]).unwrap();
    assert_eq!(orbit.len(), 200);
    assert_ne!(orbit.targets, w.targets);
    // Exploration: with the exact law on the truth the agent holds d*;
    // with the range jitter it is driven to other ranges (the targets'
    // |d| spread), and a jitter of 0 is no jitter.
    let spread = |w: &bearing_nav::sim::collect::Windows| {
        let ranges: Vec<f32> = (0..w.len())
            .filter(|&n| w.step[n] >= 50)
            .map(|n| (w.targets[n][0].powi(2) + w.targets[n][1].powi(2)).sqrt())
            .collect();
        let max = ranges.iter().copied().fold(f32::MIN, f32::max);
        let min = ranges.iter().copied().fold(f32::MAX, f32::min);
        max - min
    };
    let trials = [0, 1, 2, 3, 4, 5];
    let jittered = Collection {
        range_jitter: 0.3,
        ..exact
    };
    let held = collect_windows(&s, &Models::default(), &padded, &exact, &trials).unwrap();
    let explored = collect_windows(&s, &Models::default(), &padded, &jittered, &trials).unwrap();
    // Normalised ranges |d| / d*: the law holds d* within a few cm; with
    // the jitter the agent is driven to d* / f for f in [0.7, 1.3].
    assert!(
        spread(&held) < 0.05,
        "the exact law holds d*: {}",
        spread(&held)
    );
    assert!(spread(&explored) > 0.2, "jitter: {}", spread(&explored));
    let none = Collection {
        range_jitter: 0.0,
        ..exact
    };
    let again = collect_windows(&s, &Models::default(), &padded, &none, &[0]).unwrap();
    assert_eq!(again, orbit);
    for bad in [-0.1, 1.0, f64::NAN] {
        let c = Collection {
            range_jitter: bad,
            ..exact
        };
        let e = collect_windows(&s, &Models::default(), &padded, &c, &[0]).unwrap_err();
        assert!(e.to_string().contains("range_jitter"), "{e}");
    }
    let not_lstm = Collection {
        method: Method::DEGHAT,
        ..c
    };
    let e = collect_windows(&s, &Models::default(), &padded, &not_lstm, &[0]).unwrap_err();
    assert!(e.to_string().contains("collection.method"), "{e}");
}
