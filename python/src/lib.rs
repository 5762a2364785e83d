//! `bn_sim._native`: the bearing-nav simulator for Python.
//!
//! The pure-Python package `bn_sim` (python/bn_sim/__init__.py) wraps these
//! functions with keyword arguments, argument checks and per-field arrays;
//! use that. Every function runs the simulation with the GIL released, in
//! parallel over trials (rayon), and deterministically per (seed, trial
//! index).
//!
//! Long calls run in chunks of trials (about a quarter of a second each);
//! between chunks they take the GIL back briefly and check for signals, so
//! Ctrl-C raises `KeyboardInterrupt` within about a second. Outputs are checked
//! against a size limit (`max_bytes`, default
//! [`DEFAULT_MAX_OUTPUT_BYTES`]) before anything is allocated, and thread
//! counts against [`MAX_THREADS`]. No Rust panic reaches Python: NumPy's C
//! API is set up at import (where the numpy crate would panic if a pending
//! Ctrl-C interrupted its lazy set-up), and a panic in the simulator (a bug)
//! is a `RuntimeError`.

extern crate alloc;

use alloc::sync::Arc;
use core::ops::Range;
use core::sync::atomic::{AtomicBool, Ordering};
use core::time::Duration;
use std::path::Path;
use std::time::Instant;

use bn_estimators::lstm::{Frame, LoadedModel, ModelConfig, Normalization};
use bn_sim::collect::window_count;
use bn_sim::limits::{
    DEFAULT_MAX_OUTPUT_BYTES, MAX_THREADS, check_output_bytes, check_threads, product,
    try_with_capacity,
};
use bn_sim::method::Registry;
use bn_sim::metrics::TrialSummary;
use bn_sim::record::{
    self, FIELDS, ROW_WIDTH, Recording, method_runs_bytes, record_trials, recording_bytes,
    recording_what, summarize_trials,
};
use bn_sim::runner::{RunnerKind, runner_for};
use bn_sim::{Method, Models, Scenario, SimError};
use numpy::{
    PyArray1, PyArray2, PyArray3, PyArrayMethods, PyReadonlyArray3, PyUntypedArrayMethods,
};
use pyo3::exceptions::{PyKeyboardInterrupt, PyMemoryError, PyRuntimeError, PyValueError};
use pyo3::prelude::*;

/// Wall time a chunk of trials aims at: Ctrl-C is noticed between chunks.
const CHUNK_SECONDS: f64 = 0.25;

/// Bytes per trial that `generate` returns besides the recorded steps:
/// `lost` (bool), `lost_at_step` and `indices` (int64).
const GENERATE_TRIAL_BYTES: usize = 1 + 8 + 8;

/// Bytes per trial that `summarize` returns: five float64 columns, `lost`
/// (bool), `lost_at_step` and `indices` (int64).
const SUMMARY_TRIAL_BYTES: usize = 5 * 8 + 1 + 8 + 8;

/// Bytes per step and trial that `replay` returns: the estimate (4 float32),
/// the covariance (16 float32) and the failed flag (bool).
const REPLAY_STEP_BYTES: usize = 4 * 4 + 16 * 4 + 1;

/// A SIGINT that arrived while NumPy's C API was being set up at import.
static SIGINT_HELD: AtomicBool = AtomicBool::new(false);

/// `why` for an I/O error: `does not exist`, `is a directory`, else the
/// system's message.
fn io_reason(e: &std::io::Error) -> String {
    match e.kind() {
        std::io::ErrorKind::NotFound => "does not exist".into(),
        std::io::ErrorKind::IsADirectory => "is a directory".into(),
        _ => e.to_string(),
    }
}

/// An error with every cause in its chain: `invalid weights file `x`:
/// tensor `lstm.weight_ih_l0` must be F32`. A cause whose text the message
/// already holds is not repeated.
fn error_chain(e: &(dyn core::error::Error + 'static)) -> String {
    let mut message = e.to_string();
    let mut cause = e.source();
    while let Some(c) = cause {
        let text = match c.downcast_ref::<std::io::Error>() {
            Some(io) => io_reason(io),
            None => c.to_string(),
        };
        if !text.is_empty() && !message.contains(&text) {
            message.push_str(": ");
            message.push_str(&text);
        }
        cause = c.source();
    }
    message
}

/// A simulator error as a Python exception with its whole chain of causes:
/// `ValueError` (bad input, too large a request), `MemoryError` (the
/// allocator refused).
fn sim_error(e: SimError) -> PyErr {
    match &e {
        SimError::TooLarge { .. } => PyValueError::new_err(format!(
            "{}; pass a larger max_bytes= (or set bn_sim.MAX_BYTES) to allow it, or ask for \
             fewer trials or steps per call (indices= splits a run into calls)",
            error_chain(&e)
        )),
        SimError::AllocationFailed { .. } => PyMemoryError::new_err(error_chain(&e)),
        _ => PyValueError::new_err(error_chain(&e)),
    }
}

/// Any other error (JSON, a name that does not parse) as `ValueError`, with
/// its chain of causes.
fn value_error<E: core::error::Error + 'static>(e: E) -> PyErr {
    PyValueError::new_err(error_chain(&e))
}

/// A scenario error as `ValueError`, saying which input was wrong: the
/// scenario dict, or the overrides (the keyword arguments of the call).
fn scenario_error(e: SimError) -> PyErr {
    match e {
        SimError::Document { message } => {
            PyValueError::new_err(format!("invalid scenario dict: {message}"))
        }
        SimError::Overrides { message } => PyValueError::new_err(format!(
            "invalid scenario overrides (the keyword arguments that override scenario fields): \
             {message}"
        )),
        other => sim_error(other),
    }
}

/// Runs `f`, turning a panic (a bug in the simulator) into `RuntimeError`
/// rather than letting it reach Python as `PanicException`.
fn guarded<T>(f: impl FnOnce() -> PyResult<T>) -> PyResult<T> {
    std::panic::catch_unwind(core::panic::AssertUnwindSafe(f)).unwrap_or_else(|payload| {
        let what = payload
            .downcast_ref::<&str>()
            .map(|s| (*s).to_string())
            .or_else(|| payload.downcast_ref::<String>().cloned())
            .unwrap_or_else(|| "unknown panic".into());
        Err(PyRuntimeError::new_err(format!(
            "internal error in bn_sim (a bug; please report it): {what}"
        )))
    })
}

/// The output limit of a call: `max_bytes`, or [`DEFAULT_MAX_OUTPUT_BYTES`].
fn limit(max_bytes: Option<u64>) -> u64 {
    max_bytes.unwrap_or(DEFAULT_MAX_OUTPUT_BYTES)
}

/// A pool of `threads` workers (0 = one per core), at most [`MAX_THREADS`].
fn pool(threads: usize) -> PyResult<rayon::ThreadPool> {
    check_threads(threads).map_err(sim_error)?;
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .map_err(|e| PyRuntimeError::new_err(format!("cannot start worker threads: {e}")))
}

/// Consecutive chunks of `0..n` sized to take about [`CHUNK_SECONDS`]
/// each, in units of `batch` items per worker (the runner's batch: the lane
/// runner's 8 trials, the lock-step LSTM's 24; 1 trial by trial), so that
/// every worker gets whole batches: the first chunk is one unit, each next
/// one at most four times the last. How a run is chunked never changes its
/// results: each trial depends only on `(seed, index)`, and the batched
/// runners give the bits of the per-trial one.
struct Chunks {
    n: usize,
    done: usize,
    size: usize,
    unit: usize,
    started: Instant,
}

impl Chunks {
    fn new(n: usize, workers: usize, batch: usize) -> Self {
        let unit = workers.max(1).saturating_mul(batch.max(1));
        Self {
            n,
            done: 0,
            size: unit,
            unit,
            started: Instant::now(),
        }
    }

    /// The next chunk, timed from now; `None` when all are done.
    fn next_chunk(&mut self) -> Option<Range<usize>> {
        if self.done >= self.n {
            return None;
        }
        let end = self.done.saturating_add(self.size).min(self.n);
        self.started = Instant::now();
        Some(self.done..end)
    }

    /// Marks `chunk` (from [`Self::next_chunk`]) done and sizes the next one.
    fn finished(&mut self, chunk: &Range<usize>) {
        let elapsed = self.started.elapsed().max(Duration::from_micros(1));
        let len = chunk.len().max(1);
        let fits = (CHUNK_SECONDS * len as f64 / elapsed.as_secs_f64()) as usize;
        let size = fits.min(self.size.saturating_mul(4)).max(self.unit);
        self.size = size / self.unit * self.unit;
        self.done = chunk.end;
    }
}

/// Runs `step` over chunks of `0..n` (see [`Chunks`]; `batch` items per
/// worker and unit) on `pool`, with the GIL released during each chunk and
/// signals checked between chunks: a Ctrl-C raises `KeyboardInterrupt` at
/// the end of the chunk in flight.
fn run_chunked<F>(
    py: Python<'_>,
    pool: &rayon::ThreadPool,
    n: usize,
    batch: usize,
    mut step: F,
) -> PyResult<()>
where
    F: FnMut(Range<usize>) -> PyResult<()> + Send,
{
    py.check_signals()?;
    let mut chunks = Chunks::new(n, pool.current_num_threads(), batch);
    while let Some(chunk) = chunks.next_chunk() {
        let range = chunk.clone();
        py.detach(|| guarded(|| pool.install(|| step(range))))?;
        chunks.finished(&chunk);
        py.check_signals()?;
    }
    Ok(())
}

/// The output size of a call of kind `kind` (`generate`, `summarize`:
/// `count` trials of `steps` steps; `record_mcap`: `count` methods of one
/// trial of `steps` steps), checked against `max_bytes`.
fn checked_output(kind: &str, count: usize, steps: usize, max_bytes: u64) -> PyResult<u64> {
    let (what, bytes) = match kind {
        "generate" => (
            recording_what(count, steps),
            recording_bytes(count, steps)
                .and_then(|b| b.checked_add(product(&[count, GENERATE_TRIAL_BYTES])?)),
        ),
        "summarize" => (
            format!("the summaries of {count} trials"),
            product(&[count, SUMMARY_TRIAL_BYTES]),
        ),
        "record_mcap" => (
            format!("the recording of {count} methods x {steps} steps"),
            method_runs_bytes(count, steps),
        ),
        other => {
            return Err(PyValueError::new_err(format!(
                "unknown kind `{other}` (generate, summarize, record_mcap)"
            )));
        }
    };
    check_output_bytes(&what, bytes, max_bytes).map_err(sim_error)
}

/// The bytes a call of `kind` (`generate`, `summarize`: `count` trials of
/// `steps` steps; `record_mcap`: `count` methods of one trial of `steps`
/// steps) returns or holds; `ValueError` stating that size and the limit
/// when it is over `max_bytes` (default `DEFAULT_MAX_BYTES`) or overflows.
#[pyfunction]
#[pyo3(signature = (kind, count, steps, max_bytes=None))]
fn check_output(kind: &str, count: usize, steps: usize, max_bytes: Option<u64>) -> PyResult<u64> {
    checked_output(kind, count, steps, limit(max_bytes))
}

/// The LSTM weights in `path`, read by bn-sim's bounded reader
/// ([`Models::with_lstm_file`]): a directory, FIFO or device (`/dev/zero`)
/// is refused by name before it is read.
fn load_weights(path: &str) -> Result<LoadedModel, SimError> {
    let models = Models::with_lstm_file(Path::new(path))?;
    let model = models.lstm.ok_or(SimError::MissingWeights)?;
    Ok(Arc::unwrap_or_clone(model))
}

/// The models for an optional weights file.
fn models_for(weights: Option<&str>, scenario: &Scenario) -> PyResult<Models> {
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
fn resolve_scenario(py: Python<'_>, source: &str, kind: &str, overrides: &str) -> PyResult<String> {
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

/// The recorded trials: one float32 array per field of [`FIELDS`] (in that
/// order; `[trials, steps, width]`, or `[trials, steps]` for width 1), then
/// [`LostColumns`].
type Generated<'py> = (
    Vec<Bound<'py, PyAny>>,
    Bound<'py, PyArray1<bool>>,
    Bound<'py, PyArray1<i64>>,
);

/// Lost flags `[trials]` and the step each trial was lost at (`-1` if never).
type LostColumns<'py> = (Bound<'py, PyArray1<bool>>, Bound<'py, PyArray1<i64>>);

fn lost_columns<'py>(py: Python<'py>, summaries: &[TrialSummary]) -> LostColumns<'py> {
    (
        PyArray1::from_vec(py, summaries.iter().map(|s| s.lost).collect()),
        PyArray1::from_vec(
            py,
            summaries
                .iter()
                .map(|s| s.lost_at_step.map_or(-1, i64::from))
                .collect(),
        ),
    )
}

/// Runs trials `indices` of the scenario (a JSON document from
/// `resolve_scenario`) with `method` and records every step. The output
/// (`trials × steps × 100 + trials × 17` bytes) must be at most `max_bytes`.
#[pyfunction]
#[pyo3(signature = (scenario, method, indices, weights=None, truth_probability=None, threads=0, max_bytes=None))]
#[allow(clippy::too_many_arguments, reason = "mirrors the Python keyword API")]
fn generate<'py>(
    py: Python<'py>,
    scenario: &str,
    method: &str,
    indices: Vec<usize>,
    weights: Option<String>,
    truth_probability: Option<f64>,
    threads: usize,
    max_bytes: Option<u64>,
) -> PyResult<Generated<'py>> {
    let scenario: Scenario = serde_json::from_str(scenario).map_err(value_error)?;
    let method: Method = method.parse().map_err(sim_error)?;
    let pool = pool(threads)?;
    let trials = indices.len();
    let steps = scenario.steps;
    checked_output("generate", trials, steps, limit(max_bytes))?;
    let models = py.detach(|| guarded(|| models_for(weights.as_deref(), &scenario)))?;
    // One contiguous array per field, filled chunk by chunk in a single pass
    // over each chunk's rows (NumPy's strided copies of the same split are
    // several times slower).
    let mut columns = FIELDS
        .iter()
        .map(|f| {
            // Within the checked size, so it fits in usize.
            let len = trials.saturating_mul(steps).saturating_mul(f.width);
            try_with_capacity::<f32>(len, &format!("the `{}` array", f.name))
        })
        .collect::<Result<Vec<_>, _>>()
        .map_err(sim_error)?;
    let mut summaries: Vec<TrialSummary> = Vec::with_capacity(trials);
    // `record_trials` runs trial by trial: chunks of any size keep every
    // worker busy.
    run_chunked(py, &pool, trials, 1, |chunk| {
        let recording = record_trials(
            &scenario,
            method,
            &models,
            truth_probability,
            &indices[chunk],
        )
        .map_err(sim_error)?;
        append_fields(&recording.rows, &mut columns);
        summaries.extend(recording.summaries);
        Ok(())
    })?;
    let (lost, lost_at) = lost_columns(py, &summaries);
    let mut arrays = Vec::with_capacity(FIELDS.len());
    for (field, column) in FIELDS.iter().zip(columns) {
        let flat = PyArray1::from_vec(py, column);
        let array = if field.width == 1 {
            flat.reshape([trials, steps])?.into_any()
        } else {
            flat.reshape([trials, steps, field.width])?.into_any()
        };
        arrays.push(array);
    }
    Ok((arrays, lost, lost_at))
}

/// Appends `[n, ROW_WIDTH]` rows to one contiguous column block per field.
fn append_fields(rows: &[f32], columns: &mut [Vec<f32>]) {
    for row in rows.chunks_exact(ROW_WIDTH) {
        for (field, column) in FIELDS.iter().zip(columns.iter_mut()) {
            if let Some(values) = row.get(field.offset..field.offset + field.width) {
                column.extend_from_slice(values);
            }
        }
    }
}

/// Per-trial summaries only (no per-step arrays), for trials `indices`:
/// `(control_whole, control_last, estimation_whole, estimation_last,
/// mean_target_speed)` as float64 `[trials]`, then lost flags and the step
/// each trial was lost at (`-1` if never).
type Summaries<'py> = (
    [Bound<'py, PyArray1<f64>>; 5],
    Bound<'py, PyArray1<bool>>,
    Bound<'py, PyArray1<i64>>,
);

/// Runs trials `indices` of the scenario with `method` and returns only
/// their summaries (what `bn-cli eval` reports per trial). The output
/// (`trials × 57` bytes) must be at most `max_bytes`.
#[pyfunction]
#[pyo3(signature = (scenario, method, indices, weights=None, truth_probability=None, threads=0, max_bytes=None))]
#[allow(clippy::too_many_arguments, reason = "mirrors the Python keyword API")]
fn summarize<'py>(
    py: Python<'py>,
    scenario: &str,
    method: &str,
    indices: Vec<usize>,
    weights: Option<String>,
    truth_probability: Option<f64>,
    threads: usize,
    max_bytes: Option<u64>,
) -> PyResult<Summaries<'py>> {
    let scenario: Scenario = serde_json::from_str(scenario).map_err(value_error)?;
    let method: Method = method.parse().map_err(sim_error)?;
    let pool = pool(threads)?;
    checked_output("summarize", indices.len(), scenario.steps, limit(max_bytes))?;
    let models = py.detach(|| guarded(|| models_for(weights.as_deref(), &scenario)))?;
    let mut summaries: Vec<TrialSummary> = Vec::with_capacity(indices.len());
    // Whole batches of the runner per worker (Deghat's lanes, the lock-step
    // LSTM): smaller chunks would run a batch on one worker.
    let batch = match runner_for(&scenario, method, &models, truth_probability) {
        RunnerKind::PerTrial => 1,
        RunnerKind::Lanes => bn_sim::batch::LANES,
        RunnerKind::Lockstep(batch) => batch,
    };
    run_chunked(py, &pool, indices.len(), batch, |chunk| {
        let part = summarize_trials(
            &scenario,
            method,
            &models,
            truth_probability,
            &indices[chunk],
            &|_| {},
        )
        .map_err(sim_error)?;
        summaries.extend(part);
        Ok(())
    })?;
    let (lost, lost_at) = lost_columns(py, &summaries);
    let column =
        |f: fn(&TrialSummary) -> f64| PyArray1::from_vec(py, summaries.iter().map(f).collect());
    Ok((
        [
            column(|s| s.control.whole),
            column(|s| s.control.last),
            column(|s| s.estimation.whole),
            column(|s| s.estimation.last),
            column(|s| s.mean_target_speed),
        ],
        lost,
        lost_at,
    ))
}

/// The recorded fields: `(name, offset, width, doc)` per column group.
#[pyfunction]
fn fields() -> Vec<(&'static str, usize, usize, &'static str)> {
    FIELDS
        .iter()
        .map(|f| (f.name, f.offset, f.width, f.doc))
        .collect()
}

/// The preset scenario names.
#[pyfunction]
fn presets() -> Vec<&'static str> {
    bn_sim::scenario::PRESETS.to_vec()
}

/// The named methods of the registry (any `ESTIMATOR+CONTROLLER` pair is
/// accepted too).
#[pyfunction]
fn methods() -> Vec<String> {
    Registry::builtin().method_names()
}

/// Every method, estimator and controller with one line each, from the
/// registry.
#[pyfunction]
fn describe_methods() -> String {
    Registry::builtin().describe()
}

/// `(name, needs_weights)` of method `name` (a named method or
/// `ESTIMATOR+CONTROLLER`); `ValueError` naming the known ones otherwise.
#[pyfunction]
fn method_info(name: &str) -> PyResult<(String, bool)> {
    let m = Registry::builtin().method(name).map_err(sim_error)?;
    Ok((m.name().into_owned(), m.needs_lstm()))
}

/// The encoding (window length, frame, normalisation, gains) stored in a
/// weights file, as a JSON object.
#[pyfunction]
fn weights_config(py: Python<'_>, path: &str) -> PyResult<String> {
    let model = py.detach(|| guarded(|| load_weights(path).map_err(sim_error)))?;
    Ok(encoding_json(&model.config).to_string())
}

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
fn windows<'py>(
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
fn lstm_forward<'py>(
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
fn replay<'py>(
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

/// Records trial `index` of the scenario once per method (comma-separated
/// `methods`) as an MCAP file for Foxglove at `path`; returns the message
/// count per topic. The recorded steps held in memory (`methods × steps ×`
/// the size of a step record) must be at most `max_bytes`; the file is
/// written as it is encoded.
#[pyfunction]
#[pyo3(signature = (scenario, methods, index, path, weights=None, max_bytes=None))]
fn record_mcap(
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

/// Called for a SIGINT that arrives while NumPy's C API is set up at
/// import: notes it, to raise `KeyboardInterrupt` once that is done.
#[pyfunction]
fn _hold_sigint(_signum: &Bound<'_, PyAny>, _frame: &Bound<'_, PyAny>) {
    SIGINT_HELD.store(true, Ordering::SeqCst);
}

/// Sets up what the numpy crate otherwise sets up lazily, on the first
/// array a call returns, and panics over if that fails: the NumPy C API,
/// the dtypes and the shared borrow checking. A Ctrl-C pending at that
/// point made its Python calls raise `KeyboardInterrupt`, which reached
/// Python as `PanicException`; here, at import, a SIGINT is held back
/// meanwhile and raised as `KeyboardInterrupt` after.
fn init_numpy(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    py.check_signals()?;
    let signal = py.import("signal")?;
    let sigint = signal.getattr("SIGINT")?;
    let previous = signal.call_method1("getsignal", (&sigint,))?;
    let hold = wrap_pyfunction!(_hold_sigint, m)?;
    // Only the main thread may set a handler, and only it runs them: in
    // another thread no KeyboardInterrupt can arise here. A handler set
    // from C (`getsignal` gives None) could not be put back: leave it.
    let held = !previous.is_none() && signal.call_method1("signal", (&sigint, &hold)).is_ok();
    let touched = guarded(|| {
        let a = PyArray1::<f32>::from_vec(py, vec![0.0]);
        a.reshape([1, 1])?;
        a.try_readonly()
            .map_err(|e| PyRuntimeError::new_err(e.to_string()))?;
        PyArray1::<f64>::from_vec(py, vec![0.0]);
        PyArray1::<bool>::from_vec(py, vec![false]);
        PyArray1::<i64>::from_vec(py, vec![0]);
        Ok(())
    });
    if held {
        signal.call_method1("signal", (&sigint, &previous))?;
    }
    touched?;
    if SIGINT_HELD.swap(false, Ordering::SeqCst) {
        return Err(PyKeyboardInterrupt::new_err(()));
    }
    py.check_signals()
}

/// The native half of the `bn_sim` package.
#[pymodule]
fn _native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    init_numpy(m)?;
    m.add_function(wrap_pyfunction!(resolve_scenario, m)?)?;
    m.add_function(wrap_pyfunction!(generate, m)?)?;
    m.add_function(wrap_pyfunction!(summarize, m)?)?;
    m.add_function(wrap_pyfunction!(record_mcap, m)?)?;
    m.add_function(wrap_pyfunction!(replay, m)?)?;
    m.add_function(wrap_pyfunction!(fields, m)?)?;
    m.add_function(wrap_pyfunction!(presets, m)?)?;
    m.add_function(wrap_pyfunction!(methods, m)?)?;
    m.add_function(wrap_pyfunction!(describe_methods, m)?)?;
    m.add_function(wrap_pyfunction!(method_info, m)?)?;
    m.add_function(wrap_pyfunction!(weights_config, m)?)?;
    m.add_function(wrap_pyfunction!(windows, m)?)?;
    m.add_function(wrap_pyfunction!(lstm_forward, m)?)?;
    m.add_function(wrap_pyfunction!(check_output, m)?)?;
    m.add("ROW_WIDTH", ROW_WIDTH)?;
    // The output limit a call takes without `max_bytes`, and the most
    // worker threads a call may ask for.
    m.add("DEFAULT_MAX_BYTES", DEFAULT_MAX_OUTPUT_BYTES)?;
    m.add("MAX_THREADS", MAX_THREADS)?;
    // The crate's version, which is also the wheel's (maturin reads it).
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
