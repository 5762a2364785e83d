//! Whole trials recorded step by step into flat `f32` arrays, for bulk data
//! generation (the Python wheel) and plots.
//!
//! A [`Recording`] holds one row of [`ROW_WIDTH`] numbers per (trial, step),
//! row-major `[trials, steps, ROW_WIDTH]`; [`FIELDS`] names the columns.
//! Trials run in parallel; each depends only on `(seed, index)`, so
//! recording trials `0..n` at once equals recording any split of them and
//! concatenating.
//!
//! ```
//! use bn_sim::record::{field, record_trials};
//! use bn_sim::{Method, Models, Scenario};
//!
//! let mut scenario = Scenario::preset("circle").unwrap();
//! scenario.steps = 100;
//! let rec = record_trials(&scenario, Method::SUI, &Models::default(), None, &[0, 1, 2]).unwrap();
//! let bearing = field("bearing").unwrap();
//! let row = rec.row(1, 10);
//! let phi = &row[bearing.offset..bearing.offset + bearing.width];
//! assert!((phi[0].hypot(phi[1]) - 1.0).abs() < 1e-5);
//! ```

use alloc::string::String;
use alloc::vec::Vec;

use bn_estimators::lstm::{ModelConfig, ObservationWindow};
use bn_estimators::{Estimate, Observation};

use crate::collect::Windows;
use crate::episode::{ScanRecord, StepRecord, StepRecorder};
use crate::error::{SimError, invalid};
use crate::estimator::TrackView;
use crate::limits::{product, try_vec, try_with_capacity};
use crate::math::Vec2;
use crate::method::Method;
use crate::metrics::TrialSummary;
use crate::models::Models;
pub use crate::runner::summarize_trials;
use crate::scenario::Scenario;
use bn_estimators::tracker::{MAX_SCAN, MAX_TRACKS, Scan};

/// One named column group of a recorded row.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Field {
    /// Name (also the Python array's key).
    pub name: &'static str,
    /// First column.
    pub offset: usize,
    /// Number of columns.
    pub width: usize,
    /// What it holds.
    pub doc: &'static str,
}

const fn f(name: &'static str, offset: usize, width: usize, doc: &'static str) -> Field {
    Field {
        name,
        offset,
        width,
        doc,
    }
}

/// First column of `observation` (what [`Recording::windows`] reads).
pub const OBSERVATION: usize = 2;
/// First column of `agent_position`.
pub const AGENT_POSITION: usize = 6;
/// First column of `target_velocity`.
pub const TARGET_VELOCITY: usize = 12;
/// First column of `relative_position` (true `d`).
pub const RELATIVE_POSITION: usize = 14;

/// The columns of a recorded row, in order.
pub const FIELDS: [Field; 13] = [
    f(
        "bearing",
        0,
        2,
        "true bearing phi(k) (unit vector), what the controller sees",
    ),
    f(
        "observation",
        OBSERVATION,
        4,
        "estimator input O(k) = [phi(k), u(k-1)], noisy if the scenario adds noise",
    ),
    f(
        "agent_position",
        AGENT_POSITION,
        2,
        "agent position p_A(k) (m)",
    ),
    f(
        "agent_velocity",
        8,
        2,
        "velocity u(k) the agent applies over step k (m/s)",
    ),
    f("target_position", 10, 2, "true target position p_T(k) (m)"),
    f(
        "target_velocity",
        12,
        2,
        "true target velocity v_T(k) (m/s)",
    ),
    f(
        "relative_position",
        14,
        2,
        "true agent-to-target vector d(k) = p_T - p_A (m)",
    ),
    f(
        "estimate_position",
        16,
        2,
        "estimated target position p_A(k) + d_hat(k) (m)",
    ),
    f(
        "estimate_relative",
        18,
        2,
        "estimated agent-to-target vector d_hat(k) (m)",
    ),
    f(
        "estimate_velocity",
        20,
        2,
        "estimated target velocity v_hat_T(k) (m/s)",
    ),
    f("control_error", 22, 1, "| ||d(k)|| - d* | (m)"),
    f("estimation_error", 23, 1, "||p_T(k) - p_hat_T(k)|| (m)"),
    f(
        "truth_used",
        24,
        1,
        "1 when the controller acted on the ground truth (mixing), else 0",
    ),
];

/// Numbers per recorded row.
pub const ROW_WIDTH: usize = 25;

/// The field called `name`.
pub fn field(name: &str) -> Option<Field> {
    FIELDS.iter().copied().find(|f| f.name == name)
}

/// Recorded trials.
#[derive(Debug, Clone, PartialEq)]
pub struct Recording {
    /// Trial indices, in row order.
    pub indices: Vec<usize>,
    /// Steps per trial.
    pub steps: usize,
    /// Agents per step (`[team] agents`, 1 for the single agent).
    pub agents: usize,
    /// `[trials, steps, agents, ROW_WIDTH]`, row-major (for one agent,
    /// `[trials, steps, ROW_WIDTH]`).
    pub rows: Vec<f32>,
    /// Per-trial summaries (errors, loss of track).
    pub summaries: Vec<TrialSummary>,
}

impl Recording {
    /// Number of trials.
    pub fn trials(&self) -> usize {
        self.indices.len()
    }

    /// The row of trial position `t` (not index) at step `k` (agent 0's,
    /// for a team).
    ///
    /// ## Panics
    /// If `t` or `k` is out of range.
    pub fn row(&self, t: usize, k: usize) -> &[f32] {
        self.agent_row(t, k, 0)
    }

    /// The row of agent `a` of trial position `t` at step `k`.
    ///
    /// ## Panics
    /// If `t`, `k` or `a` is out of range.
    pub fn agent_row(&self, t: usize, k: usize, a: usize) -> &[f32] {
        assert!(a < self.agents, "agent {a} of a team of {}", self.agents);
        let start = ((t * self.steps + k) * self.agents + a) * ROW_WIDTH;
        &self.rows[start..start + ROW_WIDTH]
    }

    /// Cuts the network's training windows from the recorded observations,
    /// encoded as [`collect_windows`](crate::collect::collect_windows) does
    /// (rotated into the model's frame and normalised, with the target
    /// `[d, v_T]` encoded the same way): one window per trial and step
    /// `k ≥ first_step` (and `k ≥ l − 1`) with `(k − first_step) % stride == 0`.
    pub fn windows(
        &self,
        encoding: &ModelConfig,
        first_step: usize,
        stride: usize,
    ) -> Result<Windows, SimError> {
        encoding.validate()?;
        if stride == 0 {
            return Err(invalid("stride", "must be >= 1"));
        }
        if self.agents > 1 {
            return Err(invalid(
                "team.agents",
                format!(
                    "training windows take a team of one for now, got {} agents",
                    self.agents
                ),
            ));
        }
        let l = encoding.horizon;
        let mut out = Windows {
            horizon: l,
            ..Windows::default()
        };
        let mut ring = alloc::vec![0.0f32; ObservationWindow::ring_len(l)];
        let at = |row: &[f32], f: usize| Vec2::new(f64::from(row[f]), f64::from(row[f + 1]));
        for (t, &index) in self.indices.iter().enumerate() {
            let mut window = ObservationWindow::new(*encoding, bn_estimators::math::Vec2::zeros())?;
            for k in 0..self.steps {
                let row = self.row(t, k);
                let o = &row[OBSERVATION..OBSERVATION + 4];
                let observation = Observation {
                    bearing: bn_estimators::math::Vec2::new(o[0], o[1]),
                    agent_velocity: bn_estimators::math::Vec2::new(o[2], o[3]),
                    agent_position: crate::math::to_f32(&at(row, AGENT_POSITION)),
                };
                let ready = window.push(&mut ring, &observation);
                if ready && k >= first_step && (k - first_step).is_multiple_of(stride) {
                    let truth = Estimate::new(
                        bn_estimators::math::Vec2::new(
                            row[RELATIVE_POSITION],
                            row[RELATIVE_POSITION + 1],
                        ),
                        bn_estimators::math::Vec2::new(
                            row[TARGET_VELOCITY],
                            row[TARGET_VELOCITY + 1],
                        ),
                    );
                    out.cut(&window, &ring, &truth, index, k);
                }
            }
        }
        Ok(out)
    }
}

/// Writes rows into one trial's slice of a [`Recording`].
struct RowWriter<'a> {
    rows: &'a mut [f32],
    step: usize,
}

impl StepRecorder for RowWriter<'_> {
    fn record(&mut self, s: &StepRecord) {
        let start = self.step * ROW_WIDTH;
        let Some(row) = self.rows.get_mut(start..start + ROW_WIDTH) else {
            return;
        };
        let d = s.target_position - s.agent_position;
        let v = |p: &Vec2| [p.x as f32, p.y as f32];
        let e = &s.estimate;
        let o = &s.observation;
        let values: [[f32; 2]; 10] = [
            v(&s.bearing),
            [o.bearing.x, o.bearing.y],
            [o.agent_velocity.x, o.agent_velocity.y],
            v(&s.agent_position),
            v(&s.command),
            v(&s.target_position),
            v(&s.target_velocity),
            v(&d),
            v(&s.estimate_position),
            [e.relative_position.x, e.relative_position.y],
        ];
        for (pair, out) in values.iter().zip(row.chunks_exact_mut(2)) {
            out.copy_from_slice(pair);
        }
        row[20] = e.target_velocity.x;
        row[21] = e.target_velocity.y;
        row[22] = s.errors.control as f32;
        row[23] = s.errors.estimation as f32;
        row[24] = if s.truth_used { 1.0 } else { 0.0 };
        self.step += 1;
    }
}

/// The bytes of the rows of a [`Recording`] of `trials` trials of `steps`
/// steps: `trials × steps × ROW_WIDTH × 4` (25 `f32` per step; the
/// per-trial summaries add [`summaries_bytes`](crate::runner::summaries_bytes)).
/// `None` when that overflows `u64`. Check it with
/// [`check_output_bytes`](crate::limits::check_output_bytes) before
/// [`record_trials`].
pub fn recording_bytes(trials: usize, steps: usize) -> Option<u64> {
    product(&[trials, steps, ROW_WIDTH, core::mem::size_of::<f32>()])
}

/// `the recording of 100 trials x 1000 steps`: what [`recording_bytes`]
/// measures, for messages.
pub fn recording_what(trials: usize, steps: usize) -> String {
    alloc::format!("the recording of {trials} trials x {steps} steps")
}

/// The bytes that [`record_methods`] holds for `methods` methods of one
/// trial of `steps` steps: `methods × steps × size_of::<StepRecord>()`
/// (what an MCAP recording is written from, in `bn-cli simulate` and the
/// wheel's `record_mcap`). `None` when that overflows `u64`. A scenario
/// with scans also keeps a [`ScanFrame`] per step and method, allocated
/// fallibly.
pub fn method_runs_bytes(methods: usize, steps: usize) -> Option<u64> {
    product(&[methods, steps, core::mem::size_of::<StepRecord>()])
}

/// Records trials `indices` of `scenario` with `method`.
///
/// With `truth_probability = Some(s)` the controller acts on the ground
/// truth with probability `s` at each step (the training schedule's
/// mixing); errors are always the estimator's. [`Method::LSTM`] needs
/// `models.lstm`, trained for the scenario's gains.
pub fn record_trials(
    scenario: &Scenario,
    method: Method,
    models: &Models,
    truth_probability: Option<f64>,
    indices: &[usize],
) -> Result<Recording, SimError> {
    crate::runner::check_request(scenario, method, models, truth_probability, indices)?;
    let steps = scenario.steps;
    let agents = scenario.team.agents.max(1);
    // A team's records come step by step, each step's in agent order: one
    // row each, so that a trial's rows are `[steps, agents, ROW_WIDTH]`.
    let rows_per_trial = steps * agents;
    let len = rows_per_trial
        .checked_mul(ROW_WIDTH)
        .and_then(|n| n.checked_mul(indices.len()))
        .ok_or_else(|| SimError::TooLarge {
            what: recording_what(indices.len(), steps),
            bytes: recording_bytes(indices.len(), rows_per_trial),
            max: usize::MAX as u64,
        })?;
    let mut rows = try_vec(len, 0.0f32, &recording_what(indices.len(), steps))?;
    let chunks: Vec<(usize, &mut [f32])> = indices
        .iter()
        .copied()
        .zip(rows.chunks_mut((rows_per_trial * ROW_WIDTH).max(1)))
        .collect();
    let summaries = crate::runner::par_map(chunks, |(index, chunk)| {
        let mut writer = RowWriter {
            rows: chunk,
            step: 0,
        };
        method.run_trial_mixed(scenario, models, index, truth_probability, &mut writer)
    })?;
    Ok(Recording {
        indices: indices.to_vec(),
        steps,
        agents,
        rows,
        summaries,
    })
}

/// One method's recorded run.
#[derive(Debug, Clone)]
pub struct MethodRun {
    /// The method.
    pub method: Method,
    /// Every step, in order.
    pub steps: Vec<StepRecord>,
    /// In a scenario with scans, the scan and tracks of every step, in
    /// order (empty otherwise).
    pub scans: Vec<ScanFrame>,
}

/// The agent's scan and its estimator's confirmed tracks at one step, as a
/// recording keeps them (fixed size: the scan, [`MAX_TRACKS`] tracks and
/// [`MAX_TARGETS`](crate::targets::MAX_TARGETS) targets).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ScanFrame {
    /// The scan, as the estimator received it.
    pub scan: Scan,
    origins: [i8; MAX_SCAN],
    tracks: [TrackView; MAX_TRACKS],
    track_count: usize,
    /// True when the estimator reports tracks (a tracker), false for a
    /// single-target estimator.
    pub tracker: bool,
    targets: [Vec2; crate::targets::MAX_TARGETS],
    target_count: usize,
}

impl ScanFrame {
    /// The frame of one [`ScanRecord`].
    pub fn of(record: &ScanRecord<'_>) -> Self {
        let blank = TrackView {
            id: 0,
            position: Vec2::zeros(),
            velocity: Vec2::zeros(),
            position_covariance: [0.0; 4],
            designated: false,
        };
        let mut frame = Self {
            scan: *record.scan,
            origins: [crate::scan::CLUTTER; MAX_SCAN],
            tracks: [blank; MAX_TRACKS],
            track_count: 0,
            tracker: record.tracks.is_some(),
            targets: [Vec2::zeros(); crate::targets::MAX_TARGETS],
            target_count: 0,
        };
        for (o, &r) in frame.origins.iter_mut().zip(record.origins) {
            *o = r;
        }
        for (t, r) in frame.tracks.iter_mut().zip(record.tracks.unwrap_or(&[])) {
            *t = *r;
            frame.track_count += 1;
        }
        for (t, r) in frame.targets.iter_mut().zip(record.targets) {
            *t = *r;
            frame.target_count += 1;
        }
        frame
    }

    /// Where each bearing of the scan came from: the target's index, or
    /// [`CLUTTER`](crate::scan::CLUTTER).
    pub fn origins(&self) -> &[i8] {
        &self.origins[..self.scan.len()]
    }

    /// The confirmed tracks after the step (empty for a single-target
    /// estimator).
    pub fn tracks(&self) -> &[TrackView] {
        &self.tracks[..self.track_count]
    }

    /// Every target's true position at the step, target 0 first.
    pub fn targets(&self) -> &[Vec2] {
        &self.targets[..self.target_count]
    }
}

/// What [`record_methods`] keeps of one run.
struct StepsAndScans {
    steps: Vec<StepRecord>,
    scans: Vec<ScanFrame>,
}

impl StepRecorder for StepsAndScans {
    fn record(&mut self, step: &StepRecord) {
        self.steps.push(*step);
    }

    fn record_scan(&mut self, scan: &ScanRecord<'_>) {
        self.scans.push(ScanFrame::of(scan));
    }
}

/// Runs trial `index` of `scenario` once per method, recording every step
/// (and, in a scenario with scans, every scan with the tracks).
pub fn record_methods(
    scenario: &Scenario,
    methods: &[Method],
    models: &Models,
    index: usize,
) -> Result<Vec<MethodRun>, SimError> {
    scenario.validate()?;
    scenario.team.require_single("recording every step")?;
    if methods.is_empty() {
        return Err(SimError::NoMethods);
    }
    if index >= scenario.trials {
        return Err(invalid(
            "trial index",
            alloc::format!("{index} is not below trials = {}", scenario.trials),
        ));
    }
    let scans = if scenario.has_scans() {
        scenario.steps
    } else {
        0
    };
    methods
        .iter()
        .map(|&method| {
            let what = alloc::format!("the recording of {} steps of `{method}`", scenario.steps);
            let mut run = StepsAndScans {
                steps: try_with_capacity(scenario.steps, &what)?,
                scans: try_with_capacity(scans, &what)?,
            };
            method.run_trial(scenario, models, index, &mut run)?;
            Ok(MethodRun {
                method,
                steps: run.steps,
                scans: run.scans,
            })
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::collect::{Windows, window_count};

    /// The sizes the limits check are those of what is built.
    #[test]
    fn request_sizes_match_what_is_built() {
        let mut scenario = Scenario::preset("circle").unwrap();
        scenario.steps = 90;
        let rec = record_trials(&scenario, Method::SUI, &Models::default(), None, &[0, 2]).unwrap();
        assert_eq!(
            recording_bytes(2, 90),
            Some((rec.rows.len() * core::mem::size_of::<f32>()) as u64)
        );
        assert_eq!(recording_bytes(100, 100_000_000), Some(1_000_000_000_000));
        assert_eq!(recording_bytes(usize::MAX, 2), None);
        assert_eq!(method_runs_bytes(usize::MAX, usize::MAX), None);
        let config = ModelConfig {
            hidden_size: 1,
            horizon: 30,
            frame: bn_estimators::lstm::Frame::LatestBearing,
            normalization: bn_estimators::lstm::Normalization::IDENTITY,
            k_t: 60.0,
            k_r: 1.0,
            d_star: 10.0,
            dt: 0.02,
            partial_windows: bn_estimators::lstm::PartialWindows::Hold,
        };
        for (horizon, first_step, stride) in
            [(30, 50, 10), (30, 0, 1), (1, 0, 7), (90, 0, 1), (30, 89, 3)]
        {
            let encoding = ModelConfig { horizon, ..config };
            let cut = rec.windows(&encoding, first_step, stride).unwrap();
            let count = window_count(90, horizon, first_step, stride);
            assert_eq!(
                cut.len(),
                2 * count,
                "l {horizon} first {first_step} stride {stride}"
            );
            let bytes = cut.inputs.len() * 16 + cut.targets.len() * 16 + cut.trial.len() * 8;
            assert_eq!(Windows::bytes_for(2 * count, horizon), Some(bytes as u64));
        }
        assert_eq!(window_count(90, 91, 0, 1), 0);
        assert_eq!(window_count(90, 30, 90, 1), 0);
        assert_eq!(window_count(90, 30, 0, 0), 0);
        assert_eq!(window_count(usize::MAX, 1, 0, usize::MAX), 1);
    }
}
