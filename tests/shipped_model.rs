//! The shipped LSTM (`weights/lstm-h64.safetensors`): it loads, it says how it
//! was trained, and on a short nonholonomic run it beats both baselines.

#![allow(clippy::unwrap_used)] // tests may unwrap

use std::path::Path;

use bearing_nav::sim::eval::evaluate;
use bearing_nav::sim::{Method, Models, Scenario};

fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

#[test]
fn shipped_model_carries_its_config_and_fits_the_paper_gains() {
    let models = Models::with_lstm_file(&root().join("weights/lstm-h64.safetensors")).unwrap();
    let model = models.lstm.as_deref().unwrap();
    assert_eq!(model.config.hidden_size, 64);
    assert_eq!(model.config.horizon, 60);
    for preset in ["nonholonomic", "circle", "constant-velocity"] {
        models
            .check_lstm(&Scenario::preset(preset).unwrap())
            .unwrap();
    }
    assert!(
        models
            .check_lstm(&Scenario::preset("fast-circle").unwrap())
            .is_err()
    );
    // The metadata is the committed config with its seed.
    let committed: toml::Value =
        toml::from_str(&std::fs::read_to_string(root().join("configs/lstm-h64.toml")).unwrap())
            .unwrap();
    let stored: toml::Value = toml::from_str(&model.training_config).unwrap();
    assert_eq!(stored["seed"], committed["seed"]);
    assert_eq!(stored["model"], committed["model"]);
    assert_eq!(
        stored["schedule"]["iterations"],
        committed["schedule"]["iterations"]
    );
}

#[test]
fn shipped_model_beats_both_baselines_on_nonholonomic_trials() {
    let models = Models::with_lstm_file(&root().join("weights/lstm-h64.safetensors")).unwrap();
    let mut scenario = Scenario::preset("nonholonomic").unwrap();
    scenario.trials = 24;
    scenario.seed = 5;
    let methods = [Method::DEGHAT, Method::SUI, Method::LSTM, Method::ORACLE];
    let report = evaluate(&scenario, &methods, &models, &|_| {}).unwrap();
    let [deghat, sui, lstm, oracle] = [0, 1, 2, 3].map(|i| &report.summary[i]);
    assert_eq!(lstm.lost, 0);
    // Over the trials every method kept (Sui loses a few).
    for base in [deghat, sui] {
        assert!(lstm.control_common.mean < base.control_common.mean);
        assert!(lstm.estimation_common.mean < base.estimation_common.mean);
    }
    // Near the perfect-estimator floor of the same controller.
    assert!(lstm.control.mean < 0.9, "{:?}", lstm.control);
    assert!(lstm.estimation.mean < 0.5, "{:?}", lstm.estimation);
    assert!(lstm.estimation.mean > oracle.estimation.mean);
}

/// The firmware model (`weights/lstm-h32.safetensors`, the configuration
/// that fits a 50 Hz loop on a 168 MHz Cortex-M4F): H = 32, l = 60, trained
/// by `configs/lstm-h32.toml` for the paper's gains, and in closed loop it
/// beats both baselines like the shipped model.
#[test]
fn firmware_model_carries_its_config_and_beats_both_baselines() {
    let models = Models::with_lstm_file(&root().join("weights/lstm-h32.safetensors")).unwrap();
    let model = models.lstm.as_deref().unwrap();
    assert_eq!(model.config.hidden_size, 32);
    assert_eq!(model.config.horizon, 60);
    let committed: toml::Value =
        toml::from_str(&std::fs::read_to_string(root().join("configs/lstm-h32.toml")).unwrap())
            .unwrap();
    let stored: toml::Value = toml::from_str(&model.training_config).unwrap();
    assert_eq!(stored["model"], committed["model"]);
    assert_eq!(stored["schedule"], committed["schedule"]);

    let mut scenario = Scenario::preset("nonholonomic").unwrap();
    scenario.trials = 24;
    scenario.seed = 5;
    let methods = [Method::DEGHAT, Method::SUI, Method::LSTM];
    let report = evaluate(&scenario, &methods, &models, &|_| {}).unwrap();
    let [deghat, sui, lstm] = [0, 1, 2].map(|i| &report.summary[i]);
    assert_eq!(lstm.lost, 0);
    for base in [deghat, sui] {
        assert!(lstm.control_common.mean < base.control_common.mean);
        assert!(lstm.estimation_common.mean < base.estimation_common.mean);
    }
    assert!(lstm.control.mean < 1.0, "{:?}", lstm.control);
    assert!(lstm.estimation.mean < 0.5, "{:?}", lstm.estimation);
}
