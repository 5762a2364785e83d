//! The paper's nonholonomic protocol (Table I), 1000 trials × 1000 steps.
//!
//! These check the simulator and baselines against the published numbers
//! with the tolerances of the project's acceptance criteria; they take well
//! under a second with the workspace's optimised dev profile.

#![allow(clippy::unwrap_used)] // tests may unwrap

use bearing_nav::sim::eval::evaluate;
use bearing_nav::sim::{Method, Models, Scenario};

#[test]
fn table_one_baselines() {
    let s = Scenario::preset("nonholonomic").unwrap();
    assert_eq!((s.trials, s.steps), (1000, 1000));
    let report = evaluate(
        &s,
        &[Method::DEGHAT, Method::SUI, Method::ORACLE],
        &Models::default(),
        &|_| {},
    )
    .unwrap();
    let [deghat, sui, oracle] = &report.summary[..] else {
        panic!("three methods")
    };
    let within = |got: f64, paper: f64, tol: f64| (got - paper).abs() <= tol * paper;
    // Deghat: within 10% of 2.406 / 2.401, loses nothing.
    assert!(within(deghat.control.mean, 2.406, 0.10), "{deghat:?}");
    assert!(within(deghat.estimation.mean, 2.401, 0.10), "{deghat:?}");
    assert_eq!(deghat.lost, 0);
    // Sui: a few percent lost (the paper shows none; spec §5), and within
    // 20% of 1.658 / 1.531 over the trials it kept.
    assert!(sui.lost > 0 && sui.lost_fraction < 0.15, "{sui:?}");
    assert!(within(sui.control_common.mean, 1.658, 0.20), "{sui:?}");
    assert!(within(sui.estimation_common.mean, 1.531, 0.20), "{sui:?}");
    // The floor of the paper's controller with perfect estimates.
    assert!((oracle.control.mean - 0.79).abs() < 0.03, "{oracle:?}");
    assert!((oracle.estimation.mean - 0.25).abs() < 0.03, "{oracle:?}");
}
