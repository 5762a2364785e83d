//! Adding an estimator in one file: a variant of Deghat's observer with its
//! own gain, defined here (outside the workspace's crates), registered
//! through the public API, and evaluated by the code `bn-cli eval` runs.
//!
//! `cargo run --release --example custom_estimator [TRIALS] [GAIN]`
//!
//! 1. Write the estimator: any type implementing
//!    [`bn_estimators::Estimator`] (vehicle-side: it sees only the
//!    observation). Here it delegates to the library's `Deghat`.
//! 2. Declare its parameters, read from the scenario's
//!    `[estimators.NAME]` table over their defaults.
//! 3. Declare one `static` registry entry: name, label, colour, default
//!    controller and constructor.
//! 4. Register it and choose methods by name: `deghat-k24` alone pairs it
//!    with its default controller; `deghat-k24+torok` pairs it with
//!    another.

use bearing_nav::estimators::{Deghat, Estimate, Estimator, EstimatorError, Observation};
use bearing_nav::sim::eval::evaluate;
use bearing_nav::sim::method::{BuiltEstimator, EstimatorEntry, Registry, Rgb, Setup};
use bearing_nav::sim::{Models, Scenario, SimError};
use serde::Deserialize;

/// Deghat's observer with a gain of our choosing (the paper uses 12).
struct DeghatWithGain {
    inner: Deghat,
}

impl Estimator for DeghatWithGain {
    fn step(&mut self, observation: &Observation) -> Result<Estimate, EstimatorError> {
        self.inner.step(observation)
    }

    fn reset(&mut self) {
        self.inner.reset();
    }
}

/// `[estimators.deghat-k24]`: the gain, 24 unless the scenario says otherwise.
#[derive(Debug, Deserialize)]
#[serde(default, deny_unknown_fields)]
struct Params {
    gain: f64,
}

impl Default for Params {
    fn default() -> Self {
        Self { gain: 24.0 }
    }
}

fn build<'a>(setup: &Setup<'a>) -> Result<BuiltEstimator<'a>, SimError> {
    let p: Params = setup.params()?;
    let gain = setup.positive("gain", p.gain)?;
    let inner = Deghat::new(gain, setup.dt(), setup.initial_estimate())?;
    Ok(BuiltEstimator::boxed(DeghatWithGain { inner }))
}

/// The registry entry: everything the front ends need to know.
static DEGHAT_K24: EstimatorEntry = EstimatorEntry {
    name: "deghat-k24",
    label: "Deghat, gain 24",
    about: "Deghat's observer with gain `gain` (default 24)",
    colour: Rgb(170, 60, 160),
    needs_weights: false,
    controller: "deghat",
    build,
};

fn main() -> Result<(), Box<dyn core::error::Error>> {
    let mut args = std::env::args().skip(1);
    let trials: usize = args.next().map_or(Ok(1000), |a| a.parse())?;
    let gain: Option<f64> = args.next().map(|a| a.parse()).transpose()?;

    let registry = Registry::builtin().with_estimator(&DEGHAT_K24)?;
    let mut scenario = Scenario::preset("nonholonomic")?;
    scenario.trials = trials;
    if let Some(gain) = gain {
        scenario
            .estimators
            .insert("deghat-k24".into(), serde_json::json!({ "gain": gain }));
    }
    scenario.validate()?;
    registry.check_tables(&scenario, &Models::default())?;

    let methods = registry.methods("deghat,deghat-k24,deghat-k24+torok")?;
    let report = evaluate(&scenario, &methods, &Models::default(), &|_| {})?;

    println!(
        "Table I protocol, {} trials x {} steps (whole-trial means, m)",
        scenario.trials, scenario.steps
    );
    println!(
        "{:<26} | {:>17} | {:>17} | lost",
        "method", "control", "estimation"
    );
    for m in &report.summary {
        println!(
            "{:<26} | {:>7.3} ± {:<7.3} | {:>7.3} ± {:<7.3} | {}",
            m.method.label(),
            m.control.mean,
            m.control.std,
            m.estimation.mean,
            m.estimation.std,
            m.lost
        );
    }
    Ok(())
}
