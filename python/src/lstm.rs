//! The LSTM: a weights file's encoding, training windows cut as the model
//! sees them, and the raw network forward.

use bn_estimators::lstm::{Frame, ModelConfig, Normalization};
use bn_sim::SimError;
use bn_sim::collect::window_count;
use bn_sim::limits::{check_output_bytes, product, try_with_capacity};
use bn_sim::record::{self, ROW_WIDTH, Recording};
use numpy::{
    PyArray1, PyArray2, PyArray3, PyArrayMethods, PyReadonlyArray3, PyUntypedArrayMethods,
};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

use crate::chunks::Chunks;
use crate::errors::{error_chain, guarded, sim_error};
use crate::scenario::load_weights;
use crate::sizes::limit;

/// The encoding (window length, frame, normalisation, gains) stored in a
/// weights file, as a JSON object.
#[pyfunction]
pub(crate) fn weights_config(py: Python<'_>, path: &str) -> PyResult<String> {
    let model = py.detach(|| guarded(|| load_weights(path).map_err(sim_error)))?;
    Ok(encoding_json(&model.config).to_string())
}

/// A model's encoding as the JSON object `weights_config` returns.
fn encoding_json(c: &ModelConfig) -> serde_json::Value {
    serde_json::json!({
        "hidden_size": c.hidden_size,
        "horizon": c.horizon,
        "frame": c.frame.name(),
        "partial_windows": c.partial_windows.name(),
        "input_offset": c.normalization.input_offset,
        "input_scale": c.normalization.input_scale,
        "output_offset": c.normalization.output_offset,
        "output_scale": c.normalization.output_scale,
        "k_t": c.k_t, "k_r": c.k_r, "d_star": c.d_star, "dt": c.dt,
    })
}

/// Cut training windows: `(X [N, l, 4], Y [N, 4], trial position [N], step [N])`.
type Cut<'py> = (
    Bound<'py, PyArray3<f32>>,
    Bound<'py, PyArray2<f32>>,
    Bound<'py, PyArray1<i64>>,
    Bound<'py, PyArray1<i64>>,
);

/// Cuts LSTM training windows from recorded arrays, encoded as the model
/// sees them (frame and normalisation), exactly as `bn-cli train` collects
/// them.
///
/// `observation` is `[T, S, 4]`; `agent_position`, `relative_position` and
/// `target_velocity` are `[T, S, 2]`. The encoding comes from `weights` if
/// given, else from `horizon`, `frame` (`latest-bearing` or `world`),
/// `normalization` (`gains` or `identity`), `k_t` and `d_star`. The output
/// (`N × (16 l + 32)` bytes for `N` windows of `l` steps) must be at most
/// `max_bytes`.
#[pyfunction]
#[pyo3(signature = (observation, agent_position, relative_position, target_velocity, horizon, first_step, stride, frame, normalization, k_t, d_star, weights=None, max_bytes=None))]
#[allow(clippy::too_many_arguments)] // mirrors the Python keyword arguments
pub(crate) fn windows<'py>(
    py: Python<'py>,
    observation: PyReadonlyArray3<'py, f32>,
    agent_position: PyReadonlyArray3<'py, f32>,
    relative_position: PyReadonlyArray3<'py, f32>,
    target_velocity: PyReadonlyArray3<'py, f32>,
    horizon: usize,
    first_step: usize,
    stride: usize,
    frame: &str,
    normalization: &str,
    k_t: f32,
    d_star: f32,
    weights: Option<String>,
    max_bytes: Option<u64>,
) -> PyResult<Cut<'py>> {
    let shape = observation.shape().to_vec();
    let [trials, steps, 4] = shape[..] else {
        return Err(PyValueError::new_err(format!(
            "observation must be [trials, steps, 4], got {shape:?}"
        )));
    };
    for (name, a) in [
        ("agent_position", &agent_position),
        ("relative_position", &relative_position),
        ("target_velocity", &target_velocity),
    ] {
        if a.shape() != [trials, steps, 2] {
            return Err(PyValueError::new_err(format!(
                "{name} must be [{trials}, {steps}, 2] like observation, got {:?}",
                a.shape()
            )));
        }
    }
    let from_file = weights.is_some();
    let encoding = py
        .detach(|| -> Result<ModelConfig, String> {
            match &weights {
                Some(path) => Ok(load_weights(path).map_err(|e| error_chain(&e))?.config),
                None => {
                    let frame = Frame::from_name(frame).ok_or_else(|| {
                        format!("frame `{frame}` is not `latest-bearing` or `world`")
                    })?;
                    let normalization = match normalization {
                        "gains" => Normalization::for_gains(k_t, d_star),
                        "identity" => Normalization::IDENTITY,
                        other => {
                            return Err(format!(
                                "normalization `{other}` is not `gains` or `identity`"
                            ));
                        }
                    };
                    Ok(ModelConfig {
                        hidden_size: 1,
                        horizon,
                        frame,
                        normalization,
                        k_t,
                        k_r: 1.0,
                        d_star,
                        dt: 0.02,
                        partial_windows: bn_estimators::lstm::PartialWindows::Hold,
                    })
                }
            }
        })
        .map_err(PyValueError::new_err)?;
    // Too short a trial has no window at all: say so rather than return
    // empty arrays.
    let horizon = encoding.horizon;
    if horizon > steps {
        let whose = if from_file {
            " (the weights file's)"
        } else {
            ""
        };
        return Err(PyValueError::new_err(format!(
            "horizon = {horizon}{whose} is longer than the trials, which have \
             {steps} steps: a window needs {horizon} steps, so there is none; \
             use horizon <= {steps} or generate trials of at least {horizon} steps"
        )));
    }
    if first_step >= steps {
        return Err(PyValueError::new_err(format!(
            "first_step = {first_step} is not below the number of steps ({steps}): \
             there is no window; use first_step < {steps}"
        )));
    }
    encoding
        .validate()
        .map_err(|e| sim_error(SimError::from(e)))?;
    if stride == 0 {
        return Err(PyValueError::new_err("stride must be >= 1"));
    }
    let per_trial = window_count(steps, horizon, first_step, stride);
    let n = trials.saturating_mul(per_trial);
    let bytes = product(&[trials, per_trial, horizon, 16])
        .and_then(|b| b.checked_add(product(&[trials, per_trial, 32])?));
    check_output_bytes(
        &format!("{n} windows of {horizon} steps ({per_trial} from each of {trials} trials)"),
        bytes,
        limit(max_bytes),
    )
    .map_err(sim_error)?;
    let alloc = |len: usize, what: &str| try_with_capacity::<f32>(len, what).map_err(sim_error);
    let mut x = alloc(n.saturating_mul(horizon).saturating_mul(4), "the windows")?;
    let mut y = alloc(n.saturating_mul(4), "the window targets")?;
    let mut trial_of: Vec<i64> = Vec::with_capacity(n);
    let mut step_of: Vec<i64> = Vec::with_capacity(n);
    let arrays = [
        (observation.as_array(), record::OBSERVATION),
        (agent_position.as_array(), record::AGENT_POSITION),
        (relative_position.as_array(), record::RELATIVE_POSITION),
        (target_velocity.as_array(), record::TARGET_VELOCITY),
    ];
    // Chunks of trials: each copied into recorded rows (with the GIL, from
    // the arrays), then cut without it.
    let mut chunks = Chunks::new(trials, 1, 1);
    while let Some(chunk) = chunks.next_chunk() {
        let len = chunk.len().saturating_mul(steps).saturating_mul(ROW_WIDTH);
        let mut rows =
            bn_sim::limits::try_vec(len, 0.0f32, "the recorded rows").map_err(sim_error)?;
        for (array, offset) in &arrays {
            let trials_of_chunk = array.outer_iter().skip(chunk.start).take(chunk.len());
            for (t, trial) in trials_of_chunk.enumerate() {
                for ((k, c), v) in trial.indexed_iter() {
                    if let Some(slot) = rows.get_mut((t * steps + k) * ROW_WIDTH + offset + c) {
                        *slot = *v;
                    }
                }
            }
        }
        let recording = Recording {
            indices: chunk.clone().collect(),
            steps,
            agents: 1,
            rows,
            summaries: Vec::new(),
        };
        let cut = py.detach(|| {
            guarded(|| {
                recording
                    .windows(&encoding, first_step, stride)
                    .map_err(sim_error)
            })
        })?;
        x.extend(cut.inputs.iter().flatten());
        y.extend(cut.targets.iter().flatten());
        trial_of.extend(cut.trial.iter().map(|&t| i64::from(t)));
        step_of.extend(cut.step.iter().map(|&k| i64::from(k)));
        chunks.finished(&chunk);
        py.check_signals()?;
    }
    let n = y.len() / 4;
    Ok((
        PyArray1::from_vec(py, x).reshape([n, horizon, 4])?,
        PyArray1::from_vec(py, y).reshape([n, 4])?,
        PyArray1::from_vec(py, trial_of),
        PyArray1::from_vec(py, step_of),
    ))
}

/// The raw network forward of a weights file (no frame, no normalisation):
/// `inputs [N, l, 4]` → `[N, 4]`, as the Rust loader computes it.
#[pyfunction]
pub(crate) fn lstm_forward<'py>(
    py: Python<'py>,
    weights: &str,
    inputs: PyReadonlyArray3<'py, f32>,
) -> PyResult<Bound<'py, PyArray2<f32>>> {
    let shape = inputs.shape().to_vec();
    let [n, l, 4] = shape[..] else {
        return Err(PyValueError::new_err(format!(
            "inputs must be [N, l, 4], got {shape:?}"
        )));
    };
    // The Python wrapper passes a C-contiguous array.
    let flat: Vec<[f32; 4]> = inputs
        .as_slice()
        .map_err(|_| PyValueError::new_err("inputs must be C-contiguous"))?
        .chunks_exact(4)
        .map(|s| [s[0], s[1], s[2], s[3]])
        .collect();
    let model = py.detach(|| guarded(|| load_weights(weights).map_err(sim_error)))?;
    let mut scratch = vec![0.0f32; model.model.scratch_len()];
    let mut out = Vec::with_capacity(n.saturating_mul(4));
    if l > 0 {
        // Windows in chunks, with Ctrl-C checked between them.
        let mut chunks = Chunks::new(n, 1, 1);
        while let Some(chunk) = chunks.next_chunk() {
            let windows = flat.get(chunk.start * l..chunk.end * l).unwrap_or_default();
            py.detach(|| {
                guarded(|| {
                    for w in windows.chunks(l) {
                        let y = model
                            .model
                            .forward(w, &mut scratch)
                            .map_err(|e| sim_error(e.into()))?;
                        out.extend_from_slice(&y);
                    }
                    Ok(())
                })
            })?;
            chunks.finished(&chunk);
            py.check_signals()?;
        }
    }
    PyArray1::from_vec(py, out).reshape([n, 4])
}
