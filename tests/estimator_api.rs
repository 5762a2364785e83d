//! The estimator API a Bayesian filter needs: a covariance in the estimate
//! (and NEES in the metrics), a fallible step whose failure names the trial
//! and step, registry entries from outside the crates, and pairs chosen by
//! name.

use bearing_nav::estimators::math::Vec2;
use bearing_nav::estimators::{
    Covariance, Deghat, Estimate, Estimator, EstimatorError, Observation,
};
use bearing_nav::sim::estimator::{Measurement, TrialEstimator};
use bearing_nav::sim::eval::evaluate;
use bearing_nav::sim::method::{BuiltEstimator, EstimatorEntry, Registry, Rgb, Setup};
use bearing_nav::sim::{Method, Models, Scenario, SimError};

/// The truth plus 2 m along x, with covariance 4 I: NEES exactly 1 per step.
struct OffsetTruth;

impl TrialEstimator for OffsetTruth {
    fn estimate(&mut self, m: &Measurement) -> Result<Estimate, EstimatorError> {
        Ok(Estimate::new(
            m.truth.relative_position + Vec2::new(2.0, 0.0),
            m.truth.target_velocity,
        )
        .with_covariance(Covariance::identity() * 4.0))
    }
}

/// Fails at step 5.
struct FailsAtFive(u32);

impl Estimator for FailsAtFive {
    fn step(&mut self, o: &Observation) -> Result<Estimate, EstimatorError> {
        self.0 += 1;
        if self.0 > 5 {
            return Err(EstimatorError::NumericalFailure("innovation covariance"));
        }
        Ok(Estimate::new(-o.agent_position, Vec2::zeros()))
    }

    fn reset(&mut self) {
        self.0 = 0;
    }
}

fn build_offset<'a>(_: &Setup<'a>) -> Result<BuiltEstimator<'a>, SimError> {
    Ok(BuiltEstimator::boxed(OffsetTruth))
}

fn build_failing<'a>(_: &Setup<'a>) -> Result<BuiltEstimator<'a>, SimError> {
    Ok(BuiltEstimator::boxed(FailsAtFive(0)))
}

static OFFSET: EstimatorEntry = EstimatorEntry {
    name: "offset-truth",
    label: "truth + 2 m",
    about: "test",
    colour: Rgb(1, 2, 3),
    needs_weights: false,
    controller: "torok",
    build: build_offset,
};

static FAILING: EstimatorEntry = EstimatorEntry {
    name: "failing",
    label: "fails at step 5",
    about: "test",
    colour: Rgb(1, 2, 3),
    needs_weights: false,
    controller: "deghat",
    build: build_failing,
};

fn small(trials: usize, steps: usize) -> Scenario {
    let mut s = Scenario::preset("nonholonomic").expect("preset");
    s.trials = trials;
    s.steps = steps;
    s
}

#[test]
fn a_covariance_gives_nees_in_the_trial_and_the_summary() {
    let registry = Registry::builtin()
        .with_estimator(&OFFSET)
        .expect("new name");
    let methods = registry
        .methods("offset-truth,deghat")
        .expect("known methods");
    let report = evaluate(&small(3, 100), &methods, &Models::default(), &|_| {}).expect("runs");
    for t in &report.trials {
        let nees = t.results[0].mean_nees.expect("a covariance was given");
        assert!((nees - 1.0).abs() < 1e-6, "{nees}");
        assert!((t.results[0].estimation.whole - 2.0).abs() < 1e-5);
        assert_eq!(t.results[1].mean_nees, None, "Deghat has no covariance");
    }
    let s = &report.summary[0];
    assert!((s.nees.expect("summary NEES").mean - 1.0).abs() < 1e-6);
    assert!(report.summary[1].nees.is_none());
    // Estimators without a covariance write no NEES field at all.
    let json = serde_json::to_value(&report).expect("serialises");
    assert!(json["trials"][0]["results"][1].get("mean_nees").is_none());
    assert!(json["summary"][1].get("nees").is_none());
}

/// A failed step does not stop the run: the loop holds the last good
/// estimate (the target stays where it was last estimated) and counts the
/// step, per trial and per method.
#[test]
fn a_failed_step_is_counted_and_the_last_estimate_held() {
    let registry = Registry::builtin()
        .with_estimator(&FAILING)
        .expect("new name");
    let methods = registry.methods("failing").expect("known");
    let report = evaluate(&small(2, 50), &methods, &Models::default(), &|_| {})
        .expect("failures are not fatal");
    // Steps 5..50 fail (the estimator succeeds five times per trial).
    for t in &report.trials {
        assert_eq!(t.results[0].failed_steps, 45);
        assert!(t.results[0].estimation.whole.is_finite());
    }
    assert_eq!(report.summary[0].failed_steps, 90);
    let json = serde_json::to_value(&report).expect("serialises");
    assert_eq!(json["trials"][0]["results"][0]["failed_steps"], 45);
    // Methods that never fail write no such field.
    let clean = evaluate(
        &small(1, 20),
        &[Method::DEGHAT],
        &Models::default(),
        &|_| {},
    )
    .unwrap();
    let json = serde_json::to_value(&clean).expect("serialises");
    assert!(
        json["trials"][0]["results"][0]
            .get("failed_steps")
            .is_none()
    );
    assert!(json["summary"][0].get("failed_steps").is_none());
}

#[test]
fn update_is_the_convenience_that_never_fails() {
    let mut e = FailsAtFive(5);
    let o = Observation {
        bearing: Vec2::new(1.0, 0.0),
        agent_velocity: Vec2::zeros(),
        agent_position: Vec2::zeros(),
    };
    assert!(e.step(&o).is_err());
    assert!(
        !e.update(&o).is_finite(),
        "a failed step gives a non-finite estimate"
    );
    let mut d = Deghat::new(12.0, 0.02, Vec2::new(5.0, 0.0)).expect("valid");
    assert_eq!(
        d.update(&o),
        d.clone().step(&o).expect("Deghat never fails")
    );
}

#[test]
fn pairs_are_chosen_by_name_and_named_back() {
    let r = Registry::builtin();
    let m = r.method("oracle+sui-t-pi").expect("a pair");
    assert_eq!(m.name(), "oracle+sui-t-pi");
    assert_eq!(
        r.method("sui+sui-p").expect("the named pair"),
        Method::SUI_PLAIN
    );
    assert_eq!(
        r.method("deghat+deghat").expect("own pair").name(),
        "deghat"
    );
    for name in ["kalman", "oracle+pid", "kf+torok"] {
        let e = r.method(name).expect_err("unknown");
        assert!(e.to_string().contains("expected one of"), "{e}");
    }
    // Names are checked when registering.
    assert!(
        Registry::builtin()
            .with_estimator(&OFFSET)
            .expect("ok")
            .with_estimator(&OFFSET)
            .is_err()
    );
    // Every built-in method's name parses back to itself.
    for m in Method::ALL {
        assert_eq!(r.method(&m.name()).expect("parses"), m);
    }
}

#[test]
fn parameter_tables_are_read_and_checked() {
    let registry = Registry::builtin();
    let mut s = small(2, 200);
    let base = evaluate(&s, &[Method::DEGHAT], &Models::default(), &|_| {}).expect("runs");
    s.estimators
        .insert("deghat".into(), serde_json::json!({ "gain": 24.0 }));
    let fast = evaluate(&s, &[Method::DEGHAT], &Models::default(), &|_| {}).expect("runs");
    assert_ne!(
        base.trials[0].results[0], fast.trials[0].results[0],
        "the gain is used"
    );
    s.estimators
        .insert("deghat".into(), serde_json::json!({ "gian": 24.0 }));
    let e = evaluate(&s, &[Method::DEGHAT], &Models::default(), &|_| {}).expect_err("typo");
    assert!(e.to_string().contains("estimators.deghat"), "{e}");
    s.estimators.clear();
    s.estimators.insert("degaht".into(), serde_json::json!({}));
    let e = registry
        .check_tables(&s, &Models::default())
        .expect_err("unknown table");
    assert!(e.to_string().contains("estimators.degaht"), "{e}");
    s.estimators.clear();
    s.controllers.insert(
        "sui-t-pi".into(),
        serde_json::json!({ "integral_rate": -1.0 }),
    );
    let e = evaluate(&s, &[Method::SUI], &Models::default(), &|_| {}).expect_err("negative");
    assert!(
        e.to_string().contains("controllers.sui-t-pi.integral_rate"),
        "{e}"
    );
}
