//! `replay`: an estimator open loop on recorded observations.

use bn_sim::Scenario;
use bn_sim::limits::{check_output_bytes, product, try_with_capacity};
use numpy::{
    PyArray1, PyArray2, PyArray3, PyArrayMethods, PyReadonlyArray3, PyUntypedArrayMethods,
};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

use crate::chunks::{pool, run_chunked};
use crate::errors::{guarded, sim_error, value_error};
use crate::scenario::models_for;
use crate::sizes::limit;

/// Bytes per step and trial that `replay` returns: the estimate (4 float32),
/// the covariance (16 float32) and the failed flag (bool).
const REPLAY_STEP_BYTES: usize = 4 * 4 + 16 * 4 + 1;

/// Replay arrays: estimates `[N, T, 4]`, covariances `[N, T, 4, 4]` and
/// failed-step flags `[N, T]`.
type ReplayArrays<'py> = (
    Bound<'py, PyArray3<f32>>,
    Bound<'py, PyAny>,
    Bound<'py, PyArray2<bool>>,
);

/// Runs `estimator` open loop on recorded observations: `bearing`,
/// `agent_velocity` and `agent_position` are float32 `[N, T, 2]` (C order),
/// the scenario gives the time step, the prior and the estimator's table.
/// The output (`N × T × 81` bytes) must be at most `max_bytes`.
#[pyfunction]
#[pyo3(signature = (scenario, estimator, bearing, agent_velocity, agent_position, weights=None, threads=0, max_bytes=None))]
#[allow(clippy::too_many_arguments, reason = "mirrors the Python keyword API")]
pub(crate) fn replay<'py>(
    py: Python<'py>,
    scenario: &str,
    estimator: &str,
    bearing: PyReadonlyArray3<'py, f32>,
    agent_velocity: PyReadonlyArray3<'py, f32>,
    agent_position: PyReadonlyArray3<'py, f32>,
    weights: Option<String>,
    threads: usize,
    max_bytes: Option<u64>,
) -> PyResult<ReplayArrays<'py>> {
    let scenario: Scenario = serde_json::from_str(scenario).map_err(value_error)?;
    let shape = bearing.shape().to_vec();
    let [n, t, 2] = shape[..] else {
        return Err(PyValueError::new_err(format!(
            "bearing must be [N, T, 2], got {shape:?}"
        )));
    };
    for (name, a) in [
        ("agent_velocity", &agent_velocity),
        ("agent_position", &agent_position),
    ] {
        if a.shape() != [n, t, 2] {
            return Err(PyValueError::new_err(format!(
                "{name} must have the shape of bearing {:?}, got {:?}",
                [n, t, 2],
                a.shape()
            )));
        }
    }
    let pool = pool(threads)?;
    check_output_bytes(
        &format!("the replay of {n} trials x {t} steps"),
        product(&[n, t, REPLAY_STEP_BYTES]),
        limit(max_bytes),
    )
    .map_err(sim_error)?;
    let pairs = |a: &PyReadonlyArray3<'py, f32>, name: &str| -> PyResult<Vec<[f32; 2]>> {
        Ok(a.as_slice()
            .map_err(|_| PyValueError::new_err(format!("{name} must be C-contiguous")))?
            .chunks_exact(2)
            .map(|c| [c[0], c[1]])
            .collect())
    };
    let (b, v, p) = (
        pairs(&bearing, "bearing")?,
        pairs(&agent_velocity, "agent_velocity")?,
        pairs(&agent_position, "agent_position")?,
    );
    let estimator = estimator.to_string();
    let models = py.detach(|| guarded(|| models_for(weights.as_deref(), &scenario)))?;
    let size = n.saturating_mul(t);
    let mut est: Vec<f32> =
        try_with_capacity(size.saturating_mul(4), "the estimates").map_err(sim_error)?;
    let mut cov: Vec<f32> =
        try_with_capacity(size.saturating_mul(16), "the covariances").map_err(sim_error)?;
    let mut failed: Vec<bool> = try_with_capacity(size, "the failed flags").map_err(sim_error)?;
    let trial = |x: &[[f32; 2]], i: usize| x.get(i * t..(i + 1) * t).unwrap_or_default().to_vec();
    run_chunked(py, &pool, n, 1, |chunk| {
        let recorded: Vec<bn_sim::replay::Recorded> = chunk
            .clone()
            .map(|i| bn_sim::replay::Recorded {
                bearing: trial(&b, i),
                agent_velocity: trial(&v, i),
                agent_position: trial(&p, i),
            })
            .collect();
        let out =
            bn_sim::replay::replay_from(&scenario, &models, &estimator, &recorded, chunk.start)
                .map_err(sim_error)?;
        for r in &out {
            est.extend(r.estimates.iter().flatten());
            cov.extend(r.covariances.iter().flatten());
            failed.extend_from_slice(&r.failed);
        }
        Ok(())
    })?;
    Ok((
        PyArray1::from_vec(py, est).reshape([n, t, 4])?,
        PyArray1::from_vec(py, cov)
            .reshape([n, t, 4, 4])?
            .into_any(),
        PyArray1::from_vec(py, failed).reshape([n, t])?,
    ))
}
