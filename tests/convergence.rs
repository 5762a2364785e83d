//! Convergence of the classical observers in closed loop (spec §1, §2).

#![allow(clippy::unwrap_used)] // tests may unwrap

use bearing_nav::sim::episode::StepRecord;
use bearing_nav::sim::eval::evaluate;
use bearing_nav::sim::param::Param;
use bearing_nav::sim::target::{ConstantVelocitySpec, TargetSpec};
use bearing_nav::sim::{Method, Models, Scenario};

fn constant_velocity(speed: f64, heading: f64, steps: usize) -> Scenario {
    let mut s = Scenario::preset("constant-velocity").unwrap();
    s.trials = 1;
    s.steps = steps;
    s.target = TargetSpec::ConstantVelocity(ConstantVelocitySpec {
        speed: Param::Fixed(speed),
        heading: Param::Fixed(heading),
    });
    s
}

fn estimation_errors(method: Method, s: &Scenario) -> Vec<f64> {
    let mut trace: Vec<StepRecord> = Vec::new();
    method
        .run_trial(s, &Models::default(), 0, &mut trace)
        .unwrap();
    trace.iter().map(|r| r.errors.estimation).collect()
}

#[test]
fn deghat_converges_for_a_static_target() {
    let e = estimation_errors(Method::DEGHAT, &constant_velocity(0.0, 0.0, 1500));
    assert!((e[0] - 5.0).abs() < 1e-6, "starts 5 m off");
    assert!(e[500] < 1e-2, "after 10 s: {}", e[500]);
    assert!(e[1499] < 1e-4, "after 30 s: {}", e[1499]);
}

#[test]
fn deghat_does_not_converge_for_a_moving_target() {
    let e = estimation_errors(Method::DEGHAT, &constant_velocity(5.0, 0.0, 1000));
    let tail = e[750..].iter().sum::<f64>() / 250.0;
    assert!(tail > 0.5, "a moving target leaves a lag: {tail}");
}

#[test]
fn sui_converges_for_constant_velocity_targets() {
    for (speed, heading) in [(0.0, 0.0), (5.0, 0.0), (12.0, 2.0), (15.0, -1.0)] {
        let e = estimation_errors(Method::SUI, &constant_velocity(speed, heading, 1500));
        assert!(
            e[1499] < 1e-3,
            "v = {speed}, heading {heading}: {}",
            e[1499]
        );
    }
}

#[test]
fn sweep_shows_sui_exact_and_deghat_growing_with_speed() {
    let s = Scenario::preset("constant-velocity").unwrap();
    let report = evaluate(
        &s,
        &[Method::DEGHAT, Method::SUI],
        &Models::default(),
        &|_| {},
    )
    .unwrap();
    let deghat: Vec<f64> = report
        .trials
        .iter()
        .map(|t| t.results[0].estimation.last)
        .collect();
    let sui: Vec<f64> = report
        .trials
        .iter()
        .map(|t| t.results[1].estimation.last)
        .collect();
    assert!(
        sui.iter().all(|&e| e < 1e-3),
        "Sui ≈ 0 at every speed: {sui:?}"
    );
    assert!(
        deghat.windows(2).all(|w| w[1] > w[0]),
        "Deghat grows with speed: {deghat:?}"
    );
    assert!(deghat[14] > 2.0);
}

#[test]
fn oracle_floor_carries_the_euler_offset() {
    // With perfect estimates the paper's controller (no integral) settles
    // about 0.35 m outside the orbit: the explicit-Euler offset of spec §2.
    let s = constant_velocity(3.0, 0.0, 1000);
    let mut trace: Vec<StepRecord> = Vec::new();
    Method::ORACLE
        .run_trial(&s, &Models::default(), 0, &mut trace)
        .unwrap();
    let tail = trace[750..].iter().map(|r| r.errors.control).sum::<f64>() / 250.0;
    assert!((tail - 0.35).abs() < 0.02, "{tail}");
    assert!(trace[750..].iter().all(|r| r.errors.estimation < 1e-4));
}
