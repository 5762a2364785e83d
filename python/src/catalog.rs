//! What the simulator offers: the recorded fields, the presets and the
//! methods of the registry.

use bn_sim::method::Registry;
use bn_sim::record::FIELDS;
use pyo3::prelude::*;

use crate::errors::sim_error;

/// The recorded fields: `(name, offset, width, doc)` per column group.
#[pyfunction]
pub(crate) fn fields() -> Vec<(&'static str, usize, usize, &'static str)> {
    FIELDS
        .iter()
        .map(|f| (f.name, f.offset, f.width, f.doc))
        .collect()
}

/// The preset scenario names.
#[pyfunction]
pub(crate) fn presets() -> Vec<&'static str> {
    bn_sim::scenario::PRESETS.to_vec()
}

/// The named methods of the registry (any `ESTIMATOR+CONTROLLER` pair is
/// accepted too).
#[pyfunction]
pub(crate) fn methods() -> Vec<String> {
    Registry::builtin().method_names()
}

/// Every method, estimator and controller with one line each, from the
/// registry.
#[pyfunction]
pub(crate) fn describe_methods() -> String {
    Registry::builtin().describe()
}

/// `(name, needs_weights)` of method `name` (a named method or
/// `ESTIMATOR+CONTROLLER`); `ValueError` naming the known ones otherwise.
#[pyfunction]
pub(crate) fn method_info(name: &str) -> PyResult<(String, bool)> {
    let m = Registry::builtin().method(name).map_err(sim_error)?;
    Ok((m.name().into_owned(), m.needs_lstm()))
}
