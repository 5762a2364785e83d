//! Scenarios and models: a scenario resolved to its full JSON document, and
//! the models (LSTM weights) a call runs with.

use alloc::sync::Arc;
use std::path::Path;

use bn_estimators::lstm::LoadedModel;
use bn_sim::method::Registry;
use bn_sim::{Models, Scenario, SimError};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

use crate::errors::{scenario_error, sim_error, value_error};

/// The LSTM weights in `path`, read by bn-sim's bounded reader
/// ([`Models::with_lstm_file`]): a directory, FIFO or device (`/dev/zero`)
/// is refused by name before it is read.
pub(crate) fn load_weights(path: &str) -> Result<LoadedModel, SimError> {
    let models = Models::with_lstm_file(Path::new(path))?;
    let model = models.lstm.ok_or(SimError::MissingWeights)?;
    Ok(Arc::unwrap_or_clone(model))
}

/// The models for an optional weights file.
pub(crate) fn models_for(weights: Option<&str>, scenario: &Scenario) -> PyResult<Models> {
    let models = match weights {
        Some(path) => Models {
            lstm: Some(Arc::new(load_weights(path).map_err(sim_error)?)),
            ..Models::default()
        },
        None => Models::default(),
    };
    // A misspelt `estimators=` / `controllers=` table is an error, as in bn-cli.
    Registry::builtin()
        .check_tables(scenario, &models)
        .map_err(sim_error)?;
    Ok(models)
}

/// Resolves a scenario to its full JSON document.
///
/// `kind` is `"preset"` (source is a preset name), `"path"` (a `.toml` or
/// `.json` file) or `"document"` (source is a JSON scenario document that
/// names its `base` preset). `overrides` is a JSON object merged on top.
#[pyfunction]
pub(crate) fn resolve_scenario(
    py: Python<'_>,
    source: &str,
    kind: &str,
    overrides: &str,
) -> PyResult<String> {
    let overrides: serde_json::Value = serde_json::from_str(overrides).map_err(value_error)?;
    py.detach(|| {
        let base = match kind {
            "preset" => Scenario::preset(source),
            "path" => Scenario::parse_file(Path::new(source)),
            "document" => serde_json::from_str(source)
                .map_err(|e| SimError::Document {
                    message: e.to_string(),
                })
                .and_then(Scenario::parse_value),
            other => {
                return Err(PyValueError::new_err(format!(
                    "unknown scenario kind `{other}` (preset, path, document)"
                )));
            }
        }
        .map_err(scenario_error)?;
        let scenario = base.with_overrides(overrides).map_err(scenario_error)?;
        serde_json::to_string(&scenario).map_err(value_error)
    })
}
