//! Sensor faults in closed loop: the faults recorded in a trial have their
//! parameters' statistics, no method's estimate is ever NaN, and a perfect
//! sensor changes nothing.

#![allow(clippy::unwrap_used)] // tests may unwrap

use std::path::Path;

use bearing_nav::sim::record::{field, record_trials};
use bearing_nav::sim::{Method, Models, Scenario};

fn field_case(trials: usize) -> Scenario {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("configs/eval/faults-field.toml");
    let mut s = Scenario::from_file(&path).unwrap();
    s.trials = trials;
    s
}

/// Dropouts (NaN bearings in the estimator's observation) at 10 % in bursts
/// of about 5, as recorded in closed loop; through them every estimate of
/// every method that still tracks the target, the LSTM included, stays
/// finite. (Sui's observer with its integral controller can lose the
/// target under dropouts and diverge until its f32 state overflows: a lost
/// track, which the fault experiment reports, not a NaN from a dropped
/// bearing.)
#[test]
fn dropouts_have_their_statistics_and_never_give_a_nan_estimate() {
    let mut s = field_case(8);
    s.sensor = bearing_nav::sim::scenario::SensorSpec {
        dropout: 0.1,
        dropout_burst: 5.0,
        ..Default::default()
    };
    let models = Models::with_lstm_file(
        &Path::new(env!("CARGO_MANIFEST_DIR")).join("weights/lstm-h64.safetensors"),
    )
    .unwrap();
    let obs = field("observation").unwrap();
    let est = field("estimate_relative").unwrap();
    let vel = field("estimate_velocity").unwrap();
    let rel = field("relative_position").unwrap();
    let mut methods = vec![Method::DEGHAT, Method::SUI, Method::LSTM, Method::ORACLE];
    methods.extend(Method::FILTERS);
    for method in methods {
        let indices: Vec<usize> = (0..s.trials).collect();
        let rec = record_trials(&s, method, &models, None, &indices).unwrap();
        let (mut dropped, mut bursts, mut total) = (0usize, 0usize, 0usize);
        for t in 0..s.trials {
            let mut previous = false;
            for k in 0..s.steps {
                let row = rec.row(t, k);
                let gone = !row[obs.offset].is_finite();
                total += 1;
                dropped += usize::from(gone);
                bursts += usize::from(gone && !previous);
                previous = gone;
                // A method that has lost the target (range beyond the loss
                // test's 40 m) may diverge until its f32 state overflows (Sui
                // does); a tracked one never gives a NaN.
                let range = row[rel.offset].hypot(row[rel.offset + 1]);
                for c in (est.offset..est.offset + 2).chain(vel.offset..vel.offset + 2) {
                    assert!(
                        row[c].is_finite() || range.is_nan() || range > 40.0,
                        "{}: NaN estimate at trial {t} step {k}, range {range} m",
                        method.name()
                    );
                }
            }
        }
        // The statistics from a method that keeps every track (the faults
        // are the same draws for every method until a trial diverges).
        if method.is(Method::EKF) {
            let rate = dropped as f64 / total as f64;
            let burst = dropped as f64 / bursts.max(1) as f64;
            assert!((rate - 0.1).abs() < 0.03, "dropout rate {rate}");
            assert!((burst - 5.0).abs() < 1.5, "mean burst {burst}");
        }
    }
}

/// Faults come from their own streams: the target's path is the same with
/// and without them.
#[test]
fn faults_never_change_the_target() {
    let faulty = field_case(3);
    let mut clean = faulty.clone();
    clean.sensor = Default::default();
    let tp = field("target_position").unwrap();
    let a = record_trials(&faulty, Method::EKF, &Models::default(), None, &[0, 1, 2]).unwrap();
    let b = record_trials(&clean, Method::EKF, &Models::default(), None, &[0, 1, 2]).unwrap();
    for t in 0..3 {
        for k in 0..faulty.steps {
            assert_eq!(
                a.row(t, k)[tp.offset..tp.offset + 2],
                b.row(t, k)[tp.offset..tp.offset + 2]
            );
        }
    }
}

/// Latency: the field case's first two steps carry no bearing, and the
/// third carries the true bearing of step 0 (rotated by the noise).
#[test]
fn latency_delays_the_bearing() {
    let mut s = field_case(1);
    s.sensor.dropout = 0.0;
    s.sensor.outlier = 0.0;
    s.sensor.bearing_std = 0.0;
    let rec = record_trials(&s, Method::EKF, &Models::default(), None, &[0]).unwrap();
    let obs = field("observation").unwrap();
    let rel = field("relative_position").unwrap();
    for k in 0..2 {
        assert!(!rec.row(0, k)[obs.offset].is_finite(), "step {k}");
    }
    for k in 2..s.steps {
        let d = &rec.row(0, k - 2)[rel.offset..rel.offset + 2];
        let n = d[0].hypot(d[1]);
        let o = &rec.row(0, k)[obs.offset..obs.offset + 2];
        assert!(
            (o[0] - d[0] / n).abs() < 1e-5 && (o[1] - d[1] / n).abs() < 1e-5,
            "step {k}"
        );
    }
}

/// The fault regression: on a small field case (50 trials of the field
/// sensor: noise, bursts of dropouts, outliers, two steps of latency) every
/// filter's whole-trial means are finite and at most 10× its exact-sensor
/// means, and the CV EKF, the UKF and the IMM lose at most one trial (2 %).
/// Before divergence recovery and latency in every filter the same case
/// lost 84–91 % of its trials to these three, with IMM means of 10^15 m.
#[test]
fn every_filter_stays_bounded_on_the_field_case() {
    use bearing_nav::sim::eval::evaluate;
    let field = field_case(50);
    let mut exact = field.clone();
    exact.sensor = Default::default();
    let models = Models::default();
    let mut methods = Method::FILTERS.to_vec();
    methods.push(
        bearing_nav::sim::method::Registry::builtin()
            .method("nh-ekf")
            .unwrap(),
    );
    let faulty = evaluate(&field, &methods, &models, &|_| {}).unwrap();
    let clean = evaluate(&exact, &methods, &models, &|_| {}).unwrap();
    for (f, c) in faulty.summary.iter().zip(&clean.summary) {
        let name = f.method.name();
        for (what, got, base) in [
            ("control", f.control.mean, c.control.mean),
            ("estimation", f.estimation.mean, c.estimation.mean),
        ] {
            assert!(got.is_finite(), "{name}: {what} mean {got}");
            // The exact sensor's estimation error can be a few millimetres;
            // 10× of at least 0.1 m.
            assert!(
                got <= 10.0 * base.max(0.1),
                "{name}: {what} {got} vs exact {base}"
            );
        }
        if ["ekf", "ukf", "imm"].contains(&&*name) {
            assert!(f.lost <= 1, "{name}: {} of 50 trials lost", f.lost);
        }
    }
}

/// A heavy-tailed likelihood (`likelihood = "student-t"` or `"huber"` in a
/// filter's table) keeps the CV EKF's estimate where the hard gate lets
/// outliers inside its wide gate pull it metres away; the particle filter,
/// which has its own likelihood floor, refuses it by name.
#[test]
fn a_heavy_tailed_likelihood_beats_the_gate_on_outliers() {
    use bearing_nav::sim::SimError;
    use bearing_nav::sim::eval::evaluate;
    let scenario = |likelihood: &str| {
        let mut s = Scenario::from_value(serde_json::json!({
            "base": "nonholonomic",
            "trials": 20,
            "sensor": {"outlier": 0.1},
            "estimators": {"ekf": {"likelihood": likelihood}},
        }))
        .unwrap();
        s.steps = 1000;
        s
    };
    let estimation = |likelihood: &str| {
        let r = evaluate(
            &scenario(likelihood),
            &[Method::EKF],
            &Models::default(),
            &|_| {},
        )
        .unwrap();
        r.summary[0].estimation.mean
    };
    let (gate, huber, t) = (
        estimation("gate"),
        estimation("huber"),
        estimation("student-t"),
    );
    assert!(t < 1.0 && huber < 1.0, "student-t {t} m, huber {huber} m");
    assert!(gate > 5.0 * t, "gate {gate} m vs student-t {t} m");
    let pf = Scenario::from_value(serde_json::json!({
        "base": "nonholonomic",
        "estimators": {"pf": {"likelihood": "huber"}},
    }))
    .unwrap();
    match Method::PF.check(&pf, &Models::default()) {
        Err(SimError::InvalidScenario { field, .. }) => {
            assert_eq!(field, "estimators.pf.likelihood")
        }
        other => panic!("{other:?}"),
    }
}
