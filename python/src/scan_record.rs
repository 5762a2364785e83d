//! `record_scans`: one trial of a scenario with scans, scan by scan.

use alloc::collections::BTreeMap;

use bn_estimators::tracker::{MAX_SCAN, MAX_TRACKS};
use bn_sim::limits::check_output_bytes;
use bn_sim::scan_record::{record_scans as record, scan_recording_bytes};
use bn_sim::{Method, Scenario};
use numpy::{PyArray1, PyArrayMethods};
use pyo3::prelude::*;

use crate::errors::{guarded, sim_error, value_error};
use crate::scenario::models_for;
use crate::sizes::limit;

/// Runs trial `index` of `scenario` (a JSON document) with `method` and
/// returns its arrays by name (see `bn_sim::scan_record`) and its summary
/// as a JSON document. The arrays (`steps × agents × 1393 + steps ×
/// targets × 16` bytes) must fit in `max_bytes`.
#[pyfunction]
#[pyo3(signature = (scenario, method, index, weights=None, max_bytes=None))]
pub(crate) fn record_scans<'py>(
    py: Python<'py>,
    scenario: &str,
    method: &str,
    index: usize,
    weights: Option<String>,
    max_bytes: Option<u64>,
) -> PyResult<(BTreeMap<&'static str, Bound<'py, PyAny>>, String)> {
    let scenario: Scenario = serde_json::from_str(scenario).map_err(value_error)?;
    let method: Method = method.parse().map_err(sim_error)?;
    let (s, n, m) = (
        scenario.steps,
        scenario.team.agents.max(1),
        scenario.targets.count,
    );
    check_output_bytes(
        &format!("the scan recording of {s} steps x {n} agents"),
        scan_recording_bytes(s, n, m),
        limit(max_bytes),
    )
    .map_err(sim_error)?;
    let models = py.detach(|| guarded(|| models_for(weights.as_deref(), &scenario)))?;
    let rec =
        py.detach(|| guarded(|| record(&scenario, method, &models, index).map_err(sim_error)))?;
    let summary = serde_json::to_string(&rec.summary).map_err(value_error)?;
    let t = rec.tables;
    let mut out = BTreeMap::new();
    out.insert(
        "agent_position",
        PyArray1::from_vec(py, t.agent_position)
            .reshape([s, n, 2])?
            .into_any(),
    );
    out.insert(
        "scan_bearing",
        PyArray1::from_vec(py, t.scan_bearing)
            .reshape([s, n, MAX_SCAN, 2])?
            .into_any(),
    );
    out.insert(
        "scan_count",
        PyArray1::from_vec(py, t.scan_count)
            .reshape([s, n])?
            .into_any(),
    );
    out.insert(
        "scan_origin",
        PyArray1::from_vec(py, t.scan_origin)
            .reshape([s, n, MAX_SCAN])?
            .into_any(),
    );
    out.insert(
        "target_position",
        PyArray1::from_vec(py, t.target_position)
            .reshape([s, m, 2])?
            .into_any(),
    );
    out.insert(
        "track_id",
        PyArray1::from_vec(py, t.track_id)
            .reshape([s, n, MAX_TRACKS])?
            .into_any(),
    );
    out.insert(
        "track_position",
        PyArray1::from_vec(py, t.track_position)
            .reshape([s, n, MAX_TRACKS, 2])?
            .into_any(),
    );
    out.insert(
        "track_velocity",
        PyArray1::from_vec(py, t.track_velocity)
            .reshape([s, n, MAX_TRACKS, 2])?
            .into_any(),
    );
    out.insert(
        "track_covariance",
        PyArray1::from_vec(py, t.track_covariance)
            .reshape([s, n, MAX_TRACKS, 2, 2])?
            .into_any(),
    );
    out.insert(
        "track_designated",
        PyArray1::from_vec(py, t.track_designated)
            .reshape([s, n, MAX_TRACKS])?
            .into_any(),
    );
    Ok((out, summary))
}
