//! `record_mcap`: one trial per method, recorded as an MCAP file for
//! Foxglove.

use bn_sim::{Method, Scenario};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

use crate::errors::{guarded, io_reason, sim_error, value_error};
use crate::scenario::models_for;
use crate::sizes::{checked_output, limit};

/// Records trial `index` of the scenario once per method (comma-separated
/// `methods`) as an MCAP file for Foxglove at `path`; returns the message
/// count per topic. The recorded steps held in memory (`methods × steps ×`
/// the size of a step record) must be at most `max_bytes`; the file is
/// written as it is encoded.
#[pyfunction]
#[pyo3(signature = (scenario, methods, index, path, weights=None, max_bytes=None))]
pub(crate) fn record_mcap(
    py: Python<'_>,
    scenario: &str,
    methods: &str,
    index: usize,
    path: &str,
    weights: Option<String>,
    max_bytes: Option<u64>,
) -> PyResult<alloc::collections::BTreeMap<String, u64>> {
    let scenario: Scenario = serde_json::from_str(scenario).map_err(value_error)?;
    let methods = Method::parse_list(methods).map_err(sim_error)?;
    checked_output(
        "record_mcap",
        methods.len(),
        scenario.steps,
        limit(max_bytes),
    )?;
    let models = py.detach(|| guarded(|| models_for(weights.as_deref(), &scenario)))?;
    // One method at a time, with Ctrl-C checked between them.
    let mut runs = Vec::with_capacity(methods.len());
    for method in &methods {
        py.check_signals()?;
        let run = py.detach(|| {
            guarded(|| {
                bn_sim::mcap_log::record_methods(
                    &scenario,
                    core::slice::from_ref(method),
                    &models,
                    index,
                )
                .map_err(sim_error)
            })
        })?;
        runs.extend(run);
    }
    py.check_signals()?;
    py.detach(|| {
        guarded(|| {
            let cannot = |e: &std::io::Error| {
                PyValueError::new_err(format!("cannot write `{path}`: {}", io_reason(e)))
            };
            let file = std::fs::File::create(path).map_err(|e| cannot(&e))?;
            let mut out = std::io::BufWriter::new(file);
            let written =
                bn_sim::mcap_log::write_mcap(&mut out, &runs, scenario.control.d_star, scenario.dt)
                    .map_err(sim_error)
                    .and_then(|stats| {
                        std::io::Write::flush(&mut out).map_err(|e| cannot(&e))?;
                        Ok(stats.messages)
                    });
            if written.is_err() {
                // No half-written recording left behind.
                drop(out);
                let _ = std::fs::remove_file(path);
            }
            written
        })
    })
}
