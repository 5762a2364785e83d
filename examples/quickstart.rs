//! Quick start: evaluate the baselines on a small nonholonomic run, then
//! record one trial step by step.
//!
//! `cargo run --release --example quickstart`

use bearing_nav::sim::episode::StepRecord;
use bearing_nav::sim::eval::evaluate;
use bearing_nav::sim::{Method, Models, Scenario, SimError};

fn main() -> Result<(), SimError> {
    // The paper's Table I protocol, shortened.
    let mut scenario = Scenario::preset("nonholonomic")?;
    scenario.trials = 100;
    scenario.validate()?;

    let methods = [Method::DEGHAT, Method::SUI, Method::ORACLE];
    let report = evaluate(&scenario, &methods, &Models::default(), &|_| {})?;
    println!("{} trials of {} steps", scenario.trials, scenario.steps);
    for m in &report.summary {
        println!(
            "{:<20} control {:.3} ± {:.3} m   estimation {:.3} ± {:.3} m   lost {}",
            m.method.label(),
            m.control.mean,
            m.control.std,
            m.estimation.mean,
            m.estimation.std,
            m.lost
        );
    }

    // One trial, every step: positions, estimate and errors.
    let mut trace: Vec<StepRecord> = Vec::new();
    Method::SUI.run_trial(&scenario, &Models::default(), 0, &mut trace)?;
    println!(
        "\nstep  target (m)          agent (m)           estimate (m)        ctrl err  est err"
    );
    for r in trace.iter().step_by(100) {
        println!(
            "{:>4}  [{:7.2}, {:7.2}]  [{:7.2}, {:7.2}]  [{:7.2}, {:7.2}]  {:8.3}  {:7.3}",
            r.step,
            r.target_position.x,
            r.target_position.y,
            r.agent_position.x,
            r.agent_position.y,
            r.estimate_position.x,
            r.estimate_position.y,
            r.errors.control,
            r.errors.estimation
        );
    }
    Ok(())
}
