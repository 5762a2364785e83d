//! Scenarios at the limits `Scenario::validate` allows run, the LSTM's
//! window is checked against the trial on every path that runs it, and
//! short trials that diverge are lost (spec §5). Integration tests, since
//! they run whole evaluations (`scenario` sits below `eval` in the layers).

#![allow(clippy::unwrap_used)] // tests may unwrap

use std::path::Path;

use bn_sim::eval::evaluate;
use bn_sim::method::Registry;
use bn_sim::param::Param;
use bn_sim::scenario::{ControlParams, MAX_DT, MAX_K_R, MAX_K_T, MAX_POSITION, Scenario};
use bn_sim::target::{ConstantVelocitySpec, TargetSpec};
use bn_sim::{Models, SimError};

fn run(
    scenario: &Scenario,
    methods: &str,
    models: &Models,
) -> Result<bn_sim::eval::EvalReport, SimError> {
    let methods = Registry::builtin().methods(methods).unwrap();
    evaluate(scenario, &methods, models, &|_| {})
}

/// At the largest gains, orbit radius and period the checks allow, a run
/// completes (`k_t = 1e300` used to pass validation and fail here), and
/// every trial either stays finite or is lost (`k_r · dt = 2e4` makes the
/// radial law diverge).
#[test]
fn scenarios_at_the_limits_run() {
    let mut s = Scenario::preset("nonholonomic").unwrap();
    s.control = ControlParams {
        k_t: MAX_K_T,
        k_r: MAX_K_R,
        d_star: MAX_POSITION,
    };
    s.trials = 2;
    s.steps = 200;
    for dt in [0.02, MAX_DT] {
        s.dt = dt;
        s.validate().unwrap();
        let report = run(&s, "deghat,sui,oracle,ekf", &Models::default()).unwrap();
        for r in report.trials.iter().flat_map(|t| &t.results) {
            let finite = r.control.whole.is_finite() && r.estimation.whole.is_finite();
            assert!(finite || r.lost, "dt {dt}: {r:?}");
        }
    }
}

/// `lstm` on a trial no longer than its 60-step window is refused by
/// `evaluate` too, naming both numbers.
#[test]
fn evaluate_refuses_an_lstm_window_as_long_as_the_trial() {
    let weights = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../weights/lstm-h64.safetensors");
    let models = Models::with_lstm_file(&weights).unwrap();
    let mut s = Scenario::preset("nonholonomic").unwrap();
    s.trials = 1;
    for steps in [30, 60] {
        s.steps = steps;
        let e = run(&s, "lstm", &models).unwrap_err().to_string();
        assert!(
            e.contains("horizon of 60 steps") && e.contains(&format!("got {steps}:")),
            "{e}"
        );
    }
    s.steps = 61;
    run(&s, "lstm", &models).unwrap();
}

/// A short trial that diverges is lost, so it leaves the common set:
/// before, 120 steps gave the loss test (30 steps after step 100) no chance
/// to fire and such trials showed "0.0 % lost".
#[test]
fn short_diverging_trials_are_lost() {
    // k_r · dt = 4: the discrete radial law overshoots three times further
    // each step and overflows within the trial: lost at the first
    // non-finite step.
    let mut unstable = Scenario::preset("nonholonomic").unwrap();
    unstable.trials = 3;
    unstable.steps = 120;
    unstable.control.k_r = 200.0;
    // An oracle that holds `p̂_T(0)` for the whole trial (warmup longer than
    // the trial) while a 100 m/s target drives away: the range passes 40 m
    // within half a second and never comes back: lost at the last step,
    // by the test run at the end of a short trial.
    let mut outrun = Scenario::preset("constant-velocity").unwrap();
    outrun.trials = 3;
    outrun.steps = 120;
    outrun.warmup_steps = 1000;
    outrun.target = TargetSpec::ConstantVelocity(ConstantVelocitySpec {
        speed: Param::Fixed(100.0),
        ..ConstantVelocitySpec::default()
    });
    for (what, s, methods, non_finite) in [
        ("unstable", &unstable, "deghat,sui", true),
        ("outrun", &outrun, "oracle,oracle+sui-t-pi", false),
    ] {
        s.validate().unwrap();
        let report = run(s, methods, &Models::default()).unwrap();
        for t in &report.trials {
            for r in &t.results {
                assert!(r.lost, "{what}: trial {} kept: {r:?}", t.index);
                let at = r.lost_at_step.unwrap();
                if non_finite {
                    assert!(at < 119, "{what}: {r:?}");
                    assert!(!r.control.whole.is_finite(), "{what}: {r:?}");
                } else {
                    assert_eq!(at, 119, "{what}: {r:?}");
                }
            }
        }
        for m in &report.summary {
            assert_eq!(m.lost, 3, "{what}: {m:?}");
        }
        assert_eq!(report.common_trials, 0, "{what}");
    }
}

/// `warmup_steps` and `metric.last_steps` longer than the trial are valid
/// and mean the whole trial (the rule in their docs and spec §5), which
/// every shortened run of a preset relies on: the results are bit for bit
/// those of windows of exactly `steps`, and the last-N mean is the
/// whole-trial mean.
#[test]
fn windows_longer_than_the_trial_cover_all_of_it() {
    let mut long = Scenario::preset("circle").unwrap();
    long.trials = 2;
    long.steps = 100;
    long.warmup_steps = 1000;
    assert_eq!(long.metric.last_steps, 250);
    long.validate().unwrap();
    let mut exact = long.clone();
    exact.warmup_steps = 100;
    exact.metric.last_steps = 100;
    let methods = "deghat,sui,oracle,oracle+sui-t-pi,ekf";
    let a = run(&long, methods, &Models::default()).unwrap();
    let b = run(&exact, methods, &Models::default()).unwrap();
    let bits = |r: &bn_sim::eval::EvalReport| {
        serde_json::to_string(&(&r.trials, &r.summary, r.common_trials)).unwrap()
    };
    assert_eq!(bits(&a), bits(&b));
    for r in a.trials.iter().flat_map(|t| &t.results) {
        assert_eq!(r.control.last, r.control.whole, "{r:?}");
        assert_eq!(r.estimation.last, r.estimation.whole, "{r:?}");
    }
    // A window inside the trial is another matter: one step shorter than
    // the trial, the warmup ends at its last step and the means differ.
    exact.warmup_steps = 99;
    exact.metric.last_steps = 99;
    let c = run(&exact, "oracle", &Models::default()).unwrap();
    let r = &c.trials[0].results[0];
    assert_ne!(r.control.last, r.control.whole, "{r:?}");
}
