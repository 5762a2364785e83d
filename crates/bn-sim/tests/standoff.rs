//! Stand-off tracking: the laws hold the distance and the sector, the
//! information-seeking law estimates far better than pursuit, the metrics
//! tell a stand-off from an orbit, and bad settings name their field.

#![allow(clippy::unwrap_used)]

use bn_sim::eval::{EvalReport, MethodSummary, evaluate};
use bn_sim::method::Registry;
use bn_sim::standoff::StandoffSpec;
use bn_sim::{Models, Scenario, SimError};

/// Table I's nonholonomic targets with a 0.01 rad sensor and `[standoff]`
/// at its defaults (behind, ±30°, ±2 m, from 5 s on).
fn scenario(trials: usize, steps: usize) -> Scenario {
    let mut s = Scenario::from_value(serde_json::json!({
        "base": "nonholonomic",
        "sensor": { "bearing_std": 0.01 },
        "standoff": {},
    }))
    .unwrap();
    s.trials = trials;
    s.steps = steps;
    s
}

fn eval(s: &Scenario, methods: &str) -> EvalReport {
    let methods = Registry::builtin().methods(methods).unwrap();
    evaluate(s, &methods, &Models::default(), &|_| {}).unwrap()
}

fn row<'a>(report: &'a EvalReport, name: &str) -> &'a MethodSummary {
    report
        .summary
        .iter()
        .find(|m| m.method.name() == name)
        .unwrap()
}

#[test]
fn information_seeking_holds_the_stand_off_and_beats_pursuit() {
    // 40 trials × 15 s: the metrics' window is the last 10 s.
    let s = scenario(40, 750);
    let report = eval(
        &s,
        "nh-ekf+standoff-pursuit,nh-ekf+standoff-weave,nh-ekf+standoff-info",
    );
    let pursuit = row(&report, "nh-ekf+standoff-pursuit");
    let info = row(&report, "nh-ekf+standoff-info");
    let weave = row(&report, "nh-ekf+standoff-weave");
    for m in [pursuit, info, weave] {
        assert_eq!(m.lost, 0, "{}", m.method);
    }
    let (p, i) = (
        pursuit.standoff.as_ref().unwrap(),
        info.standoff.as_ref().unwrap(),
    );
    // Pursuit holds the place but not the range: the range is unobservable
    // from a constant bearing, so the estimate, and the range with it, drift.
    assert!(p.range_rms.mean > 1.0, "{p:?}");
    assert!(pursuit.estimation.mean > 0.7, "{pursuit:?}");
    // The information law keeps the range, keeps the sector and estimates
    // at least three times better.
    assert!(i.range_rms.mean < 0.5, "{i:?}");
    assert!(i.sector_kept_pooled > 0.97, "{i:?}");
    assert!(
        info.estimation.mean * 3.0 < pursuit.estimation.mean,
        "info {} pursuit {}",
        info.estimation.mean,
        pursuit.estimation.mean
    );
    // The weave is between them.
    assert!(weave.estimation.mean < pursuit.estimation.mean);
}

#[test]
fn the_metrics_tell_an_orbit_from_a_stand_off() {
    let s = scenario(6, 500);
    // Deghat's pair runs through the per-trial runner here, so that it has
    // the stand-off metrics too.
    let report = eval(&s, "bearing-nav,nh-ekf+standoff-pursuit,deghat");
    let orbit = row(&report, "bearing-nav").standoff.as_ref().unwrap();
    let stand = row(&report, "nh-ekf+standoff-pursuit")
        .standoff
        .as_ref()
        .unwrap();
    assert!(row(&report, "deghat").standoff.is_some());
    // An orbit sweeps every angle: about a sixth of it is in a ±30° sector.
    assert!(orbit.sector_kept_pooled < 0.4, "{orbit:?}");
    assert!(stand.sector_kept_pooled > 0.9, "{stand:?}");
    // 250 steps of 6 trials are counted (the first 5 s are not), less
    // those of a target slower than 0.5 m/s.
    let pursuit = report
        .methods
        .iter()
        .position(|m| m.name() == "nh-ekf+standoff-pursuit");
    let counted: u32 = report
        .trials
        .iter()
        .map(|t| t.results[pursuit.unwrap()].standoff.unwrap().sector_steps)
        .sum();
    assert!(counted > 1000 && counted <= 1500, "{counted}");
    // Without `[standoff]` there are no stand-off metrics, and the laws
    // use the default geometry.
    let mut plain = s.clone();
    plain.standoff = None;
    let report = eval(&plain, "nh-ekf+standoff-info");
    assert!(report.summary[0].standoff.is_none());
    assert_eq!(report.summary[0].lost, 0);
}

#[test]
fn bad_settings_name_their_field() {
    let field = |s: &Scenario, method: &str| {
        let m = Registry::builtin().method(method).unwrap();
        match m.check(s, &Models::default()) {
            Err(SimError::InvalidScenario { field, .. }) => field,
            other => panic!("expected an invalid scenario, got {other:?}"),
        }
    };
    let mut s = scenario(1, 10);
    s.controllers.insert(
        "standoff-weave".into(),
        serde_json::json!({ "amplitude_deg": 45.0 }),
    );
    assert_eq!(
        field(&s, "nh-ekf+standoff-weave"),
        "controllers.standoff-weave.amplitude_deg"
    );
    s.controllers.insert(
        "standoff-info".into(),
        serde_json::json!({ "candidates": 4 }),
    );
    assert_eq!(
        field(&s, "nh-ekf+standoff-info"),
        "controllers.standoff-info.candidates"
    );
    s.controllers
        .insert("standoff-info".into(), serde_json::json!({ "horizon": 4 }));
    assert_eq!(
        field(&s, "nh-ekf+standoff-info"),
        "controllers.standoff-info.horizon"
    );
    let mut s = scenario(1, 10);
    s.standoff = Some(StandoffSpec {
        sector_deg: 200.0,
        ..StandoffSpec::default()
    });
    assert!(matches!(
        s.validate(),
        Err(SimError::InvalidScenario { ref field, .. }) if field == "standoff.sector_deg"
    ));
    let err = Scenario::from_value(serde_json::json!({
        "base": "nonholonomic",
        "standoff": { "angle": 180.0 },
    }))
    .unwrap_err();
    assert!(err.to_string().contains("angle"), "{err}");
}

#[test]
fn the_information_seeking_orbit_is_the_inner_edge_of_its_band() {
    // The criterion (the predicted position covariance after 5 bearings)
    // always prefers the closest orbit: the estimates are those of the
    // plain exact orbit at d* − δ, and the range error is δ.
    let s = scenario(8, 400);
    let info = eval(&s, "nh-ekf+exact-orbit-info");
    let mut inner = s.clone();
    inner.control.d_star -= 1.0;
    let plain = eval(&inner, "bearing-nav");
    for (a, b) in info.trials.iter().zip(&plain.trials) {
        assert_eq!(a.results[0].estimation, b.results[0].estimation);
    }
    let control = info.summary[0].control.mean;
    assert!((control - 1.0).abs() < 0.1, "{control}");
    let mut bad = s.clone();
    bad.controllers.insert(
        "exact-orbit-info".into(),
        serde_json::json!({ "band": 10.0 }),
    );
    let m = Registry::builtin()
        .method("nh-ekf+exact-orbit-info")
        .unwrap();
    assert!(matches!(
        m.check(&bad, &Models::default()),
        Err(SimError::InvalidScenario { ref field, .. }) if field == "controllers.exact-orbit-info.band"
    ));
}
