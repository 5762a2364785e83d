//! Training data for the LSTM, collected in closed loop with the paper's
//! ground-truth/estimate mixing (seed §II-C, spec §3).
//!
//! At every step a uniform `r` is drawn from the trial's own mixing stream;
//! the controller (by default the paper's, with its `t < l` switch; any
//! registry controller through [`Collection::method`]) acts on the ground
//! truth `[d, v_T]` when `r < s` and on the current model's estimate
//! otherwise. With `s ≥ 1` no model is needed. Windows are cut as the model
//! sees them: rotated into its frame and normalised, with the target
//! `[d, v_T]` encoded the same way, so a trainer feeds them to the network
//! as they are. A model trained on partial windows
//! ([`PartialWindows::ZeroPad`](bn_estimators::lstm::PartialWindows)) gets
//! windows from step 0 on, left-padded with zero rows.

use bn_estimators::lstm::{INPUT_SIZE, ModelConfig, OUTPUT_SIZE, ObservationWindow};

use crate::episode::{Episode, Mixing};
use crate::error::{SimError, invalid};
use crate::limits::product;
use crate::method::Method;
use crate::models::Models;
use crate::scenario::Scenario;

/// How windows are collected.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Collection {
    /// Probability `s` that the controller uses the ground truth at a step
    /// (the paper: `s = 1 − 2i/I` at iteration `i` of `I`; clamped to [0, 1]).
    pub truth_probability: f64,
    /// First step at which a window is cut (its window must be full, so
    /// steps before `l − 1` are skipped anyway).
    pub first_step: usize,
    /// Cut a window every `stride` steps.
    pub stride: usize,
    /// The method in the loop: its controller acts (built from the
    /// scenario's `[controllers.NAME]` table, as in an evaluation) and its
    /// estimator must be the LSTM, the model being trained. Default
    /// [`Method::LSTM`], the paper's controller.
    pub method: Method,
    /// Exploration `j` in `[0, 1)`: while the controller acts on the ground
    /// truth, the range it is given is scaled by a factor drawn uniformly
    /// from `[1 − j, 1 + j]`, redrawn every [`JITTER_PERIOD`] steps, from
    /// the trial's own stream. A law that holds the range exactly (such as
    /// `exact-orbit`) would otherwise put every truth-driven trial on the
    /// orbit within a few steps, and the windows would show one range
    /// only. `0` (the default) draws nothing.
    pub range_jitter: f64,
}

/// Steps between two draws of the range jitter's factor (1.5 s at the
/// presets' `dt`, the nonholonomic target's redraw period).
pub const JITTER_PERIOD: usize = 75;

/// The range jitter of one trial (see [`Collection::range_jitter`]).
#[derive(Debug, Clone)]
struct RangeJitter {
    rng: crate::rng::CounterRng,
    jitter: f64,
    factor: f32,
}

impl RangeJitter {
    fn new(scenario: &Scenario, index: usize, jitter: f64) -> Self {
        Self {
            rng: crate::rng::CounterRng::new(
                scenario.seed,
                index as u64,
                crate::rng::Stream::Exploration,
            ),
            jitter,
            factor: 1.0,
        }
    }

    /// Redraws the factor at every [`JITTER_PERIOD`]-th step (whether or not
    /// the truth is used at it, so the draws do not depend on the mixing).
    fn advance(&mut self, step: usize) {
        if self.jitter > 0.0 && step.is_multiple_of(JITTER_PERIOD) {
            self.factor = self.rng.uniform(1.0 - self.jitter, 1.0 + self.jitter) as f32;
        }
    }

    /// `truth` with its range scaled by the current factor (as is without
    /// jitter).
    fn apply(&self, truth: bn_estimators::Estimate) -> bn_estimators::Estimate {
        if self.jitter <= 0.0 {
            return truth;
        }
        bn_estimators::Estimate::new(truth.relative_position * self.factor, truth.target_velocity)
    }
}

impl Default for Collection {
    /// Ground truth only; windows from step 60 on, every step; the paper's
    /// controller.
    fn default() -> Self {
        Self {
            truth_probability: 1.0,
            first_step: 60,
            stride: 1,
            method: Method::LSTM,
            range_jitter: 0.0,
        }
    }
}

/// Collected training windows, in trial-index then step order.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Windows {
    /// Window length `l`.
    pub horizon: usize,
    /// Network inputs `[N][l][4]`, flattened to `[N · l][4]`.
    pub inputs: Vec<[f32; INPUT_SIZE]>,
    /// Network targets `[N][4]` (normalised, in the model's frame).
    pub targets: Vec<[f32; OUTPUT_SIZE]>,
    /// Trial index of each window.
    pub trial: Vec<u32>,
    /// Step of each window (its newest observation).
    pub step: Vec<u32>,
}

impl Windows {
    /// Number of windows `N`.
    pub fn len(&self) -> usize {
        self.targets.len()
    }

    /// True when no window was cut.
    pub fn is_empty(&self) -> bool {
        self.targets.is_empty()
    }

    /// The bytes a [`Windows`] of `count` windows of `horizon` steps holds:
    /// `count × (horizon × 16 + 16 + 8)` (inputs, targets, trial and step).
    /// `None` when that overflows `u64`.
    pub fn bytes_for(count: usize, horizon: usize) -> Option<u64> {
        let per_window = product(&[horizon, core::mem::size_of::<[f32; INPUT_SIZE]>()])?
            .checked_add(core::mem::size_of::<[f32; OUTPUT_SIZE]>() as u64 + 8)?;
        product(&[count])?.checked_mul(per_window)
    }

    /// Cuts the window that `window` holds in `ring` (full), with the target
    /// `truth` encoded as the inputs are, for trial `index` at step `step`.
    pub(crate) fn cut(
        &mut self,
        window: &ObservationWindow,
        ring: &[f32],
        truth: &bn_estimators::Estimate,
        index: usize,
        step: usize,
    ) {
        let start = self.inputs.len();
        self.inputs.resize(start + self.horizon, [0.0; INPUT_SIZE]);
        let rotation = window.write_inputs(ring, &mut self.inputs[start..]);
        self.targets.push(window.encode_target(truth, rotation));
        self.trial.push(index as u32);
        self.step.push(step as u32);
    }

    fn append(&mut self, mut other: Windows) {
        self.inputs.append(&mut other.inputs);
        self.targets.append(&mut other.targets);
        self.trial.append(&mut other.trial);
        self.step.append(&mut other.step);
    }
}

/// The number of windows one trial of `steps` steps gives: one per step
/// `k` with `k ≥ first_step`, `k ≥ horizon − 1` (a full window) and
/// `(k − first_step) % stride == 0`, as [`collect_windows`] and
/// [`Recording::windows`](crate::record::Recording::windows) cut them (0
/// for `stride = 0`). For a model trained on partial windows, pass
/// `horizon = 1`: every step is ready.
///
/// ```
/// use bn_sim::collect::window_count;
/// assert_eq!(window_count(200, 30, 50, 10), 15); // steps 50, 60, …, 190
/// assert_eq!(window_count(40, 40, 0, 1), 1); // step 39 only
/// assert_eq!(window_count(40, 60, 0, 1), 0);
/// ```
pub fn window_count(steps: usize, horizon: usize, first_step: usize, stride: usize) -> usize {
    if stride == 0 {
        return 0;
    }
    let start = first_step.max(horizon.saturating_sub(1));
    // The first step at or after `start` on the stride's grid.
    let first =
        first_step.saturating_add((start - first_step).div_ceil(stride).saturating_mul(stride));
    if first >= steps {
        0
    } else {
        (steps - 1 - first) / stride + 1
    }
}

/// Collects windows from trials `indices` of `scenario`.
///
/// `encoding` fixes the window length, frame and normalisation; when the
/// mixing needs estimates (`truth_probability < 1`), `models.lstm` must hold
/// the current model, whose configuration must equal `encoding`. Trials run
/// in parallel (feature `parallel`); each depends only on `(seed, index)`, so
/// any split of `indices` into calls gives the same windows.
pub fn collect_windows(
    scenario: &Scenario,
    models: &Models,
    encoding: &ModelConfig,
    collection: &Collection,
    indices: &[usize],
) -> Result<Windows, SimError> {
    scenario.validate()?;
    scenario
        .team
        .require_single("collecting training windows")?;
    encoding.validate()?;
    if collection.stride == 0 {
        return Err(invalid("collection.stride", "must be >= 1"));
    }
    if !collection.truth_probability.is_finite() {
        return Err(invalid("collection.truth_probability", "must be finite"));
    }
    if !(0.0..1.0).contains(&collection.range_jitter) {
        return Err(invalid(
            "collection.range_jitter",
            format!("must be in [0, 1), got {}", collection.range_jitter),
        ));
    }
    if !collection.method.needs_lstm() {
        return Err(invalid(
            "collection.method",
            format!(
                "`{}` does not run the LSTM being trained (its estimator must need weights)",
                collection.method
            ),
        ));
    }
    // Bad controller parameters fail here, before any trial runs.
    collection.method.build_controller(scenario, models)?;
    if let Some(&bad) = indices.iter().find(|&&i| i >= scenario.trials) {
        return Err(invalid(
            "trial index",
            format!("{bad} is not below trials = {}", scenario.trials),
        ));
    }
    let s = collection.truth_probability.clamp(0.0, 1.0);
    let model = if s < 1.0 {
        let loaded = models.check_lstm(scenario)?;
        if loaded.config != *encoding {
            return Err(SimError::Weights(Box::new(
                bn_estimators::lstm::WeightsError::Mismatch {
                    key: "encoding (model config)",
                },
            )));
        }
        Some(loaded)
    } else {
        None
    };
    let per_trial = crate::runner::par_map(indices.to_vec(), |index| {
        collect_trial(
            scenario,
            models,
            model.map(|m| &m.model),
            encoding,
            collection,
            s,
            index,
        )
    })?;
    let mut out = Windows {
        horizon: encoding.horizon,
        ..Windows::default()
    };
    for w in per_trial {
        out.append(w);
    }
    Ok(out)
}

fn collect_trial(
    scenario: &Scenario,
    models: &Models,
    model: Option<&bn_estimators::LstmModel<Vec<f32>>>,
    encoding: &ModelConfig,
    collection: &Collection,
    s: f64,
    index: usize,
) -> Result<Windows, SimError> {
    let l = encoding.horizon;
    let mut episode = Episode::new(scenario, index);
    let mut window = ObservationWindow::new(*encoding, scenario.initial_estimate())?;
    let mut ring = vec![0.0f32; ObservationWindow::ring_len(l)];
    let mut controller = collection.method.build_controller(scenario, models)?;
    let mut mixing = Mixing::new(scenario, index, s);
    let mut jitter = RangeJitter::new(scenario, index, collection.range_jitter);
    let mut network_inputs = vec![[0.0f32; INPUT_SIZE]; l];
    let mut scratch = vec![0.0f32; model.map_or(0, |m| m.scratch_len())];
    let mut out = Windows {
        horizon: l,
        ..Windows::default()
    };
    while !episode.is_done() {
        let k = episode.step();
        let m = episode.measure();
        let ready = window.push(&mut ring, &m.observation);
        if ready
            && k >= collection.first_step
            && (k - collection.first_step).is_multiple_of(collection.stride)
        {
            out.cut(&window, &ring, &m.truth, index, k);
        }
        jitter.advance(k);
        let use_truth = mixing.use_truth();
        let estimate = match (use_truth, model, ready) {
            (true, _, _) => jitter.apply(m.truth),
            (false, Some(model), true) => {
                let rotation = window.write_inputs(&ring, &mut network_inputs);
                let raw = model.forward(&network_inputs, &mut scratch)?;
                window.finish(&raw, rotation)
            }
            (false, _, _) => window.held(&m.observation.agent_position),
        };
        episode.act(&m, estimate, &mut controller, &mut ());
    }
    Ok(out)
}
