//! Scenarios: everything that defines an experiment, as a serde struct whose
//! defaults are the paper's protocol.
//!
//! A scenario file (TOML or JSON) is layered over a preset: it must name a
//! `base` preset (one of [`PRESETS`]; there is no default, so that an empty
//! or truncated file is an error rather than the full 1000-trial
//! `nonholonomic` protocol) and overrides any field. Unknown fields, and
//! numbers that are not finite (`nan`, `inf`), are errors.
//!
//! ```toml
//! base = "circle"
//! trials = 5
//! [target]
//! omega = { linspace = [0.1, 0.5] }
//! ```

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::error::{SimError, invalid};
use crate::param::{Param, show};
use crate::target::{CircleSpec, ConstantVelocitySpec, NonholonomicSpec, TargetSpec};

/// The preset names accepted by [`Scenario::preset`].
pub const PRESETS: &[&str] = &[
    "constant-velocity",
    "circle",
    "nonholonomic",
    "fast-constant-velocity",
    "fast-circle",
    "fast-nonholonomic",
];

/// One experiment: target model, trial count and length, initial state,
/// gains, metrics and seed.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Scenario {
    /// A short name, shown in tables and reports.
    pub name: String,
    /// The seed of every random stream; trial `i` depends only on `(seed, i)`.
    /// Any `u64`. TOML integers stop at `i64::MAX` (9223372036854775807), so
    /// a scenario file writes a larger seed as a decimal string,
    /// `seed = "18446744073709551615"` (accepted in JSON too); JSON numbers
    /// and `bn-cli --seed` take every `u64`. Written back as a number.
    #[serde(deserialize_with = "seed_from_number_or_string")]
    pub seed: u64,
    /// Number of trials (the number of swept values for a sweep).
    pub trials: usize,
    /// Steps per trial (`dt` each), in `1..=1e8`.
    pub steps: usize,
    /// Control period (s), in `(0, 10]` ([`MAX_DT`]).
    pub dt: f64,
    /// Target model and parameters.
    pub target: TargetSpec,
    /// Initial positions.
    pub initial: InitialState,
    /// Circumnavigation gains shared by every method.
    pub control: ControlParams,
    /// Window length `l` of the LSTM method: its controller is tangential
    /// only while `k < l`, and its estimate is held at `p̂_T(0)` until then;
    /// also the oracle's default `hold_steps`. In `0..=1e8`.
    ///
    /// It may exceed `steps`, by rule rather than by accident: the law is
    /// "tangential while `k < warmup_steps`", so a `warmup_steps ≥ steps`
    /// means the whole trial (tangential-only throughout, the oracle holding
    /// `p̂_T(0)` throughout), exactly as `warmup_steps = steps` does. Every
    /// shortened run of a preset (preset 60, `--steps 30`, Python
    /// `steps=10`) and the 40-step collection trials of `configs/tiny.toml`
    /// rely on it. The LSTM's own window (its weights' `horizon`) must be
    /// shorter than the trial
    /// ([`Models::check_lstm`](crate::Models::check_lstm)).
    pub warmup_steps: u32,
    /// Parameters of estimators by name (`[estimators.deghat] gain = 12`);
    /// an estimator without a table runs with its defaults. See
    /// [`method::builtin`](crate::method::builtin) for the built-in ones.
    pub estimators: ParamTables,
    /// Parameters of controllers by name (`[controllers.sui-t-pi]`).
    pub controllers: ParamTables,
    /// Input noise on the estimators' observations.
    pub noise: NoiseParams,
    /// The bearing sensor's own imperfections (default: a perfect sensor;
    /// left out of the JSON then).
    #[serde(skip_serializing_if = "SensorSpec::is_perfect")]
    pub sensor: SensorSpec,
    /// The team (default: one agent; left out of the JSON then). See
    /// [`team`](crate::team).
    #[serde(skip_serializing_if = "crate::team::TeamSpec::is_single")]
    pub team: crate::team::TeamSpec,
    /// The team's network (default: every agent hears every other at once,
    /// nothing lost; left out of the JSON then). See
    /// [`network`](crate::network).
    #[serde(skip_serializing_if = "crate::network::NetworkSpec::is_perfect")]
    pub network: crate::network::NetworkSpec,
    /// The targets (default: one; left out of the JSON then). See
    /// [`targets`](crate::targets).
    #[serde(skip_serializing_if = "crate::targets::TargetsSpec::is_single")]
    pub targets: crate::targets::TargetsSpec,
    /// Stand-off tracking's geometry (`[standoff]`; absent by default, and
    /// left out of the JSON then): the stand-off controllers hold it, and
    /// a scenario with it reports the stand-off metrics. See
    /// [`standoff`](crate::standoff).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub standoff: Option<crate::standoff::StandoffSpec>,
    /// Which per-trial average the tables report.
    pub metric: MetricSpec,
    /// Loss-of-track test (spec §5).
    pub track_loss: TrackLossSpec,
}

/// Initial positions of target, agent and target estimate (m).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct InitialState {
    /// `p_T(0)`.
    pub target_position: [f64; 2],
    /// `p_A(0)`.
    pub agent_position: [f64; 2],
    /// `p̂_T(0)`.
    pub estimate_position: [f64; 2],
    /// When set, replaces `agent_position`: the agent starts at a range and
    /// angle from the target drawn per trial (training data uses
    /// `range ~ U[8, 25]` m at a random angle).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub agent_polar: Option<PolarStart>,
}

impl Default for InitialState {
    fn default() -> Self {
        Self {
            target_position: [0.0, 0.0],
            agent_position: [15.0, 0.0],
            estimate_position: [5.0, 0.0],
            agent_polar: None,
        }
    }
}

/// An agent start relative to the target's start:
/// `p_A(0) = p_T(0) + range · [cos angle, sin angle]`, both drawn from the
/// trial's own initial-condition stream.
///
/// ```toml
/// [initial.agent_polar]
/// range = { uniform = [8.0, 25.0] }
/// angle = { uniform = [-3.141592653589793, 3.141592653589793] }
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PolarStart {
    /// Distance from the target (m), `> 0`.
    pub range: Param,
    /// Direction from the target (rad, counter-clockwise from +x).
    pub angle: Param,
}

impl InitialState {
    /// The agent's start in trial `index` of `trials`, given the target's
    /// start `target`.
    pub fn agent_start(
        &self,
        seed: u64,
        index: usize,
        trials: usize,
        target: crate::math::Vec2,
    ) -> crate::math::Vec2 {
        match &self.agent_polar {
            None => crate::math::Vec2::new(self.agent_position[0], self.agent_position[1]),
            Some(polar) => {
                let mut rng =
                    crate::rng::CounterRng::new(seed, index as u64, crate::rng::Stream::Initial);
                let range = polar.range.value(index, trials, &mut rng);
                let angle = polar.angle.value(index, trials, &mut rng);
                target + crate::math::Vec2::new(angle.cos(), angle.sin()) * range
            }
        }
    }
}

/// Tangential gain, radial gain and orbit radius.
///
/// Each is finite and in `(0, limit]`: `k_t ≤ 1e6` m/s ([`MAX_K_T`]),
/// `k_r ≤ 1e6` 1/s ([`MAX_K_R`]), `d* ≤ 1e7` m ([`MAX_POSITION`]). The
/// controllers and estimators compute in `f32`, where a gain like `1e300`
/// becomes infinite (and the run fails); within these limits the agent moves
/// at most about `(k_t + k_r · range) · dt` per step, so with `dt ≤ 10` s and
/// at most `1e8` steps every position of a stable loop stays far inside
/// `f32` and `f64` (a tangential path of at most `1e6 · 10 · 1e8 = 1e15` m
/// against `f32::MAX ≈ 3.4e38`). Only an unstable loop (e.g. `k_r · dt ≥ 2`,
/// where the discrete radial law overshoots more each step) overflows, and
/// such a trial is lost at its first non-finite step (spec §5).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ControlParams {
    /// Tangential gain `k_t` (m/s), in `(0, 1e6]`.
    pub k_t: f64,
    /// Radial gain `k_r` (1/s), in `(0, 1e6]`.
    pub k_r: f64,
    /// Desired orbit radius `d*` (m), in `(0, 1e7]`.
    pub d_star: f64,
}

/// The largest `dt` (s) a scenario may use.
pub const MAX_DT: f64 = 10.0;
/// The largest tangential gain `k_t` (m/s); see [`ControlParams`].
pub const MAX_K_T: f64 = 1e6;
/// The largest radial gain `k_r` (1/s); see [`ControlParams`].
pub const MAX_K_R: f64 = 1e6;
pub use crate::limits::MAX_POSITION;
/// The most trials and steps per trial a scenario may have, and the largest
/// step count any other field (`warmup_steps`, `metric.last_steps`, the
/// loss test's steps) may name. Those fields are not bounded by `steps`:
/// one longer than the trial covers all of it (see each field).
pub const MAX_STEPS: usize = 100_000_000;

impl Default for ControlParams {
    fn default() -> Self {
        Self {
            k_t: 60.0,
            k_r: 10.0,
            d_star: 10.0,
        }
    }
}

/// Parameter tables by entry name, as in `[estimators.NAME]`; each entry
/// reads its own table (see [`Setup::params`](crate::method::Setup::params)).
pub type ParamTables = alloc::collections::BTreeMap<String, serde_json::Value>;

/// I.i.d. Gaussian noise added to each component of the estimators'
/// observation `O = [φ, v_A]` (spec §4d). The controller's `φ` stays clean
/// and `φ` is not renormalised.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
#[serde(default, deny_unknown_fields)]
pub struct NoiseParams {
    /// Standard deviation σ (0 = no noise), in `[0, 1000]` (the inputs are
    /// a unit bearing and a velocity in m/s).
    pub input_std: f64,
}

/// `[sensor]`: what the bearing sensor (and the odometry) get wrong. Unlike
/// [`NoiseParams`] (noise on the LSTM's inputs only), these faults are in
/// the measurement itself: every estimator sees them, and the controller
/// sees the measured bearing (holding the last one through a dropout).
/// Every field defaults to a perfect sensor; each fault draws from its own
/// per-trial stream, so adding one never changes the target's path or
/// another fault's draws.
///
/// Order per step: the true bearing → latency (the bearing of `k − n`) →
/// bias and noise on the angle → outlier (replaced by a uniform random
/// angle) → dropout (no measurement).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SensorSpec {
    /// Standard deviation of Gaussian noise on the bearing angle (rad).
    pub bearing_std: f64,
    /// Constant bias added to the bearing angle (rad).
    pub bias: f64,
    /// Fraction of steps without a measurement, in `[0, 1)`.
    pub dropout: f64,
    /// Mean length of a dropout burst (steps, `≥ 1`): 1 draws dropouts
    /// i.i.d.; above 1 a two-state Markov chain (Gilbert model) leaves a
    /// burst with probability `1 / dropout_burst` per step and enters one
    /// with `dropout / (dropout_burst · (1 − dropout))`, so that the
    /// long-run fraction is `dropout`.
    pub dropout_burst: f64,
    /// Probability that a measured bearing is an outlier: a uniformly
    /// random angle (a wrong detection).
    pub outlier: f64,
    /// The bearing arrives this many steps late (the first `n` steps have
    /// none).
    pub latency_steps: u32,
    /// Standard deviation of Gaussian noise on each component of the agent
    /// velocity the estimators are given (m/s).
    pub velocity_std: f64,
    /// The probability that a target is detected in a scan, in `(0, 1]`
    /// (default 1). A missed target is absent from the scan; for the
    /// single-target estimators, which see target 0's bearing by its label,
    /// a miss of target 0 is a step without a measurement.
    pub detection_probability: f64,
    /// The mean number of false bearings (clutter) per scan, Poisson,
    /// uniform in angle, in `[0, 20]` (default 0). Only the trackers see
    /// them: the single-target estimators see target 0's bearing by its
    /// label.
    pub clutter_rate: f64,
}

impl Default for SensorSpec {
    fn default() -> Self {
        Self {
            bearing_std: 0.0,
            bias: 0.0,
            dropout: 0.0,
            dropout_burst: 1.0,
            outlier: 0.0,
            latency_steps: 0,
            velocity_std: 0.0,
            detection_probability: 1.0,
            clutter_rate: 0.0,
        }
    }
}

impl SensorSpec {
    /// True for the default, perfect sensor.
    pub fn is_perfect(&self) -> bool {
        *self == Self::default()
    }

    /// True when the bearing itself is perfect (no noise, bias, outliers,
    /// dropouts, latency or velocity noise), whatever the detection
    /// probability and clutter.
    pub fn has_no_faults(&self) -> bool {
        Self {
            detection_probability: 1.0,
            clutter_rate: 0.0,
            ..*self
        }
        .is_perfect()
    }

    /// True when scans differ from a single labelled bearing: targets
    /// missed (`detection_probability < 1`) or clutter added.
    pub fn has_detection_model(&self) -> bool {
        self.detection_probability < 1.0 || self.clutter_rate > 0.0
    }

    pub(crate) fn validate(&self) -> Result<(), SimError> {
        let check = |field: &str, v: f64, ok: bool, what: &str| {
            if v.is_finite() && ok {
                Ok(())
            } else {
                Err(invalid(
                    format!("sensor.{field}"),
                    format!("{what}, got {v}"),
                ))
            }
        };
        let b = self.bearing_std;
        check(
            "bearing_std",
            b,
            (0.0..=1.0).contains(&b),
            "must be finite, in [0, 1] rad",
        )?;
        let bias = self.bias;
        check(
            "bias",
            bias,
            bias.abs() <= core::f64::consts::PI,
            "must be finite, in [-pi, pi] rad",
        )?;
        let d = self.dropout;
        check("dropout", d, (0.0..1.0).contains(&d), "must be in [0, 1)")?;
        let l = self.dropout_burst;
        check(
            "dropout_burst",
            l,
            (1.0..=1e6).contains(&l),
            "must be in [1, 1e6] steps",
        )?;
        let o = self.outlier;
        check("outlier", o, (0.0..=1.0).contains(&o), "must be in [0, 1]")?;
        if self.latency_steps > 10_000 {
            return Err(invalid(
                "sensor.latency_steps",
                format!("must be at most 10000, got {}", self.latency_steps),
            ));
        }
        let v = self.velocity_std;
        check(
            "velocity_std",
            v,
            (0.0..=1e3).contains(&v),
            "must be finite, in [0, 1000] m/s",
        )?;
        let pd = self.detection_probability;
        check(
            "detection_probability",
            pd,
            pd > 0.0 && pd <= 1.0,
            "must be in (0, 1]",
        )?;
        let c = self.clutter_rate;
        check(
            "clutter_rate",
            c,
            (0.0..=20.0).contains(&c),
            "must be in [0, 20] false bearings per scan",
        )
    }
}

/// Which per-trial average the tables report.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum Average {
    /// Mean over all steps (Table I, II, histograms, fast target).
    #[default]
    Whole,
    /// Mean over the last `last_steps` steps (the sweeps).
    Last,
}

/// Per-trial averaging.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct MetricSpec {
    /// The average the tables report; both are always computed.
    pub average: Average,
    /// Length of the "last N steps" window (the paper: 250 = 5 s), in
    /// `1..=1e8`.
    ///
    /// It may exceed `steps`, by rule: the window is the last
    /// `min(last_steps, steps)` steps, so a trial shorter than it averages
    /// all its steps (the "last" mean is then the whole-trial mean, and the
    /// tables say "mean over the last `steps` steps"). It is not an error,
    /// since every preset carries 250 and a shortened run (`--steps 100`,
    /// Python `steps=90`, a file's `steps = 90` over `base = "circle"`)
    /// would otherwise be refused; and a scenario echoed by a report or by
    /// Python's `scenario()` must read back. The echo keeps the value as
    /// written (250), not the window it gave.
    pub last_steps: usize,
}

impl Default for MetricSpec {
    fn default() -> Self {
        Self {
            average: Average::Whole,
            last_steps: 250,
        }
    }
}

/// A trial is lost when the true range exceeds `max_range` for
/// `consecutive_steps` consecutive steps after step `after_step` (spec §5).
/// A trial too short for that test to fire runs a shortened one at its end
/// (see [`for_trial`](Self::for_trial)), and a trial whose range or errors
/// become non-finite is lost at the first such step, whatever the step.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TrackLossSpec {
    /// Range (m) beyond which a step counts as lost; finite, `> 0`.
    pub max_range: f64,
    /// Consecutive such steps that make the trial lost, in `1..=1e8`.
    pub consecutive_steps: u32,
    /// Only steps `k > after_step` count (the grace period), at most `1e8`.
    pub after_step: u32,
}

impl TrackLossSpec {
    /// The test a trial of `steps` steps runs (spec §5).
    ///
    /// When the test can fire within the trial, i.e. `steps > after_step +
    /// consecutive_steps` (the last step is `steps − 1`; every preset has at
    /// least 500 steps), it is `self`, unchanged. A shorter trial would
    /// otherwise never be lost however far it drifted, so its test moves to
    /// the end of the trial: it is lost at its last step when the range
    /// exceeds `max_range` on each of its last `c = min(consecutive_steps,
    /// ⌊steps / 2⌋)` steps (`after_step = steps − 1 − c`,
    /// `consecutive_steps = c`). With the defaults a 120-step trial is lost
    /// when the range exceeds 40 m on steps 90..=119, a 40-step trial on
    /// steps 20..=39; a one-step trial only by a non-finite value.
    ///
    /// ```
    /// use bn_sim::scenario::TrackLossSpec;
    /// let spec = TrackLossSpec::default();
    /// assert_eq!(spec.for_trial(131), spec);
    /// let short = spec.for_trial(120);
    /// assert_eq!((short.after_step, short.consecutive_steps), (89, 30));
    /// let shorter = spec.for_trial(40);
    /// assert_eq!((shorter.after_step, shorter.consecutive_steps), (19, 20));
    /// ```
    pub fn for_trial(&self, steps: usize) -> Self {
        let steps = u64::try_from(steps).unwrap_or(u64::MAX);
        let (after, need) = (
            u64::from(self.after_step),
            u64::from(self.consecutive_steps),
        );
        if steps > after + need {
            return *self;
        }
        let c = need.min(steps / 2);
        match (c, steps.checked_sub(1 + c)) {
            (1.., Some(start)) => Self {
                // `c <= consecutive_steps` and `start < after_step + 1`
                // or `start < c`: both fit in a u32.
                consecutive_steps: u32::try_from(c).unwrap_or(u32::MAX),
                after_step: u32::try_from(start).unwrap_or(u32::MAX),
                ..*self
            },
            // No step after the first: the range test never runs.
            _ => Self {
                after_step: u32::MAX,
                ..*self
            },
        }
    }
}

impl Default for TrackLossSpec {
    fn default() -> Self {
        Self {
            max_range: 40.0,
            consecutive_steps: 30,
            after_step: 100,
        }
    }
}

impl Default for Scenario {
    /// The paper's nonholonomic protocol (Table I).
    fn default() -> Self {
        Self {
            name: "nonholonomic".into(),
            seed: 0,
            trials: 1000,
            steps: 1000,
            dt: 0.02,
            target: TargetSpec::Nonholonomic(NonholonomicSpec::default()),
            initial: InitialState::default(),
            control: ControlParams::default(),
            warmup_steps: 60,
            estimators: ParamTables::new(),
            controllers: ParamTables::new(),
            noise: NoiseParams::default(),
            sensor: SensorSpec::default(),
            team: crate::team::TeamSpec::default(),
            network: crate::network::NetworkSpec::default(),
            targets: crate::targets::TargetsSpec::default(),
            standoff: None,
            metric: MetricSpec::default(),
            track_loss: TrackLossSpec::default(),
        }
    }
}

impl Scenario {
    /// One of the paper's protocols by name (see [`PRESETS`]):
    ///
    /// | preset | target | trials × steps | metric |
    /// |---|---|---|---|
    /// | `constant-velocity` | v = linspace(1, 15) | 15 × 1000 | last 250 steps |
    /// | `circle` | r = 20, ω = linspace(0.05, 0.4) | 15 × 750 | last 250 steps |
    /// | `nonholonomic` | v0 ~ U[0, 20], θ0 = ω0 = 0 | 1000 × 1000 | whole trial |
    /// | `fast-constant-velocity` | v = linspace(1, 24), k_t = 25, k_r = 4 | 15 × 500 | whole trial |
    /// | `fast-circle` | ω = linspace(0.1, 1.2), k_t = 25, k_r = 4 | 15 × 500 | whole trial |
    /// | `fast-nonholonomic` | a = 0, v = linspace(1, 24), k_t = 25, k_r = 4 | 15 × 500 | whole trial |
    pub fn preset(name: &str) -> Result<Self, SimError> {
        let base = Self::default();
        let sweep_metric = MetricSpec {
            average: Average::Last,
            last_steps: 250,
        };
        let fast = ControlParams {
            k_t: 25.0,
            k_r: 4.0,
            d_star: 10.0,
        };
        let scenario = match name {
            "nonholonomic" => base,
            "constant-velocity" => Self {
                name: name.into(),
                trials: 15,
                steps: 1000,
                target: TargetSpec::ConstantVelocity(ConstantVelocitySpec::default()),
                metric: sweep_metric,
                ..base
            },
            "circle" => Self {
                name: name.into(),
                trials: 15,
                steps: 750,
                target: TargetSpec::Circle(CircleSpec::default()),
                metric: sweep_metric,
                ..base
            },
            "fast-constant-velocity" => Self {
                name: name.into(),
                trials: 15,
                steps: 500,
                control: fast,
                target: TargetSpec::ConstantVelocity(ConstantVelocitySpec {
                    speed: Param::linspace(1.0, 24.0),
                    ..ConstantVelocitySpec::default()
                }),
                ..base
            },
            "fast-circle" => Self {
                name: name.into(),
                trials: 15,
                steps: 500,
                control: fast,
                target: TargetSpec::Circle(CircleSpec {
                    omega: Param::linspace(0.1, 1.2),
                    ..CircleSpec::default()
                }),
                ..base
            },
            "fast-nonholonomic" => Self {
                name: name.into(),
                trials: 15,
                steps: 500,
                control: fast,
                target: TargetSpec::Nonholonomic(NonholonomicSpec {
                    initial_speed: Param::linspace(1.0, 24.0),
                    speed_limits: [0.0, 24.0],
                    accel: [0.0, 0.0],
                    ..NonholonomicSpec::default()
                }),
                ..base
            },
            _ => {
                return Err(SimError::UnknownScenario {
                    name: name.into(),
                    known: PRESETS.join(", "),
                });
            }
        };
        Ok(scenario)
    }

    /// Loads a TOML (`.toml`) or JSON (any other extension) scenario file,
    /// layered over its `base` preset, and validates it.
    pub fn from_file(path: &Path) -> Result<Self, SimError> {
        let scenario = Self::parse_file(path)?;
        scenario.validate()?;
        Ok(scenario)
    }

    /// Like [`from_file`](Self::from_file) but without the range checks, for
    /// callers that override fields first; call [`validate`](Self::validate)
    /// afterwards.
    pub fn parse_file(path: &Path) -> Result<Self, SimError> {
        let value = read_document(path)?;
        Self::parse_value(value).map_err(|e| in_file(path, e))
    }

    /// Builds a scenario from a parsed document (`base` preset plus
    /// overrides) and validates it.
    pub fn from_value(value: serde_json::Value) -> Result<Self, SimError> {
        let scenario = Self::parse_value(value)?;
        scenario.validate()?;
        Ok(scenario)
    }

    /// Like [`from_value`](Self::from_value) without the range checks.
    ///
    /// The document must name its `base` preset; errors are
    /// [`SimError::Document`] ([`parse_file`](Self::parse_file) turns them
    /// into [`SimError::Parse`] naming the file).
    pub fn parse_value(value: serde_json::Value) -> Result<Self, SimError> {
        let parse_error = |message: String| SimError::Document { message };
        let serde_json::Value::Object(mut overrides) = value else {
            return Err(parse_error("a scenario must be a table/object".into()));
        };
        let base_name = match overrides.remove("base") {
            None => {
                return Err(parse_error(format!(
                    "missing field `base`: a scenario names the preset it starts from, \
                     e.g. `base = \"nonholonomic\"`; one of: {}",
                    PRESETS.join(", ")
                )));
            }
            Some(serde_json::Value::String(s)) => s,
            Some(other) => {
                return Err(parse_error(format!("`base` must be a string, got {other}")));
            }
        };
        for (legacy, now) in [
            ("deghat", "[estimators.deghat] gain"),
            (
                "sui",
                "[estimators.sui] position_gain, velocity_gain and [controllers.sui-t-pi] integral_rate",
            ),
        ] {
            if overrides.contains_key(legacy) {
                return Err(parse_error(format!(
                    "the `[{legacy}]` table has moved: use {now}"
                )));
            }
        }
        if overrides.contains_key("grid") {
            return Err(parse_error(
                "this document has a `[grid]` table, so it is a grid of scenarios (one per \
                 value), not one scenario: run it with `bn-cli eval` (or bn_sim::grid::Grid)"
                    .into(),
            ));
        }
        let base = Self::preset(&base_name)?;
        let mut merged = serde_json::to_value(&base).map_err(|e| parse_error(e.to_string()))?;
        merge(&mut merged, serde_json::Value::Object(overrides));
        deserialize_merged(&merged).map_err(parse_error)
    }

    /// This scenario with `overrides` (a partial scenario document, as in a
    /// scenario file but without `base`) deep-merged on top, validated.
    ///
    /// A malformed document or an unknown field is [`SimError::Overrides`].
    pub fn with_overrides(&self, overrides: serde_json::Value) -> Result<Self, SimError> {
        let parse_error = |message: String| SimError::Overrides { message };
        if !overrides.is_object() {
            return Err(parse_error("overrides must be a table/object".into()));
        }
        let mut merged = serde_json::to_value(self).map_err(|e| parse_error(e.to_string()))?;
        merge(&mut merged, overrides);
        let scenario = deserialize_merged(&merged).map_err(parse_error)?;
        scenario.validate()?;
        Ok(scenario)
    }

    /// Checks every field's range. [`Scenario::from_file`] calls it; call it
    /// yourself after changing fields in code.
    ///
    /// Every number with a physical meaning is finite and within a range the
    /// simulation can run (see each field); errors name the field, the value
    /// and the limit.
    pub fn validate(&self) -> Result<(), SimError> {
        const MAX_TRIALS: usize = MAX_STEPS;
        if self.trials == 0 || self.trials > MAX_TRIALS {
            return Err(invalid(
                "trials",
                format!("must be in 1..={MAX_TRIALS}, got {}", self.trials),
            ));
        }
        if self.steps == 0 || self.steps > MAX_STEPS {
            return Err(invalid(
                "steps",
                format!("must be in 1..={MAX_STEPS}, got {}", self.steps),
            ));
        }
        positive_at_most("dt", self.dt, MAX_DT, "s")?;
        positive_at_most("control.k_t", self.control.k_t, MAX_K_T, "m/s")?;
        positive_at_most("control.k_r", self.control.k_r, MAX_K_R, "1/s")?;
        positive_at_most("control.d_star", self.control.d_star, MAX_POSITION, "m")?;
        steps_at_most("warmup_steps", self.warmup_steps as usize, 0)?;
        for (kind, tables) in [
            ("estimators", &self.estimators),
            ("controllers", &self.controllers),
        ] {
            if let Some((name, _)) = tables.iter().find(|(_, t)| !t.is_object()) {
                return Err(invalid(format!("{kind}.{name}"), "must be a table"));
            }
            let entry_name = |n: &String| {
                !n.is_empty()
                    && n.bytes()
                        .all(|b| matches!(b, b'a'..=b'z' | b'0'..=b'9' | b'-'))
            };
            if let Some(name) = tables.keys().find(|n| !entry_name(n)) {
                return Err(invalid(
                    format!("{kind}.{name}"),
                    "is not an entry name (lowercase letters, digits and `-`)",
                ));
            }
        }
        let sigma = self.noise.input_std;
        if !(sigma.is_finite() && (0.0..=1e3).contains(&sigma)) {
            return Err(invalid(
                "noise.input_std",
                format!("must be finite, in [0, 1000], got {sigma}"),
            ));
        }
        self.sensor.validate()?;
        self.team.validate(self.initial.target_position)?;
        self.targets.validate()?;
        self.network.validate()?;
        if let Some(s) = &self.standoff {
            s.validate()?;
        }
        steps_at_most("metric.last_steps", self.metric.last_steps, 1)?;
        positive("track_loss.max_range", self.track_loss.max_range)?;
        steps_at_most(
            "track_loss.consecutive_steps",
            self.track_loss.consecutive_steps as usize,
            1,
        )?;
        steps_at_most(
            "track_loss.after_step",
            self.track_loss.after_step as usize,
            0,
        )?;
        for (field, p) in [
            ("initial.target_position", self.initial.target_position),
            ("initial.agent_position", self.initial.agent_position),
            ("initial.estimate_position", self.initial.estimate_position),
        ] {
            if p.iter().any(|v| !v.is_finite() || v.abs() > MAX_POSITION) {
                return Err(invalid(
                    field,
                    format!("must be finite (and within 1e7 m), got {p:?}"),
                ));
            }
        }
        if let Some(polar) = &self.initial.agent_polar {
            polar
                .range
                .check_within("initial.agent_polar.range", 1e-3, MAX_POSITION)?;
            polar
                .angle
                .check_within("initial.agent_polar.angle", -1e3, 1e3)?;
        } else if self.initial.target_position == self.initial.agent_position {
            return Err(invalid(
                "initial.agent_position",
                "must differ from initial.target_position (the bearing is undefined)",
            ));
        }
        self.target.validate()
    }

    /// The circumnavigation gains in the controllers' `f32`.
    pub fn gains(&self) -> bn_control::Gains {
        bn_control::Gains {
            k_t: self.control.k_t as f32,
            k_r: self.control.k_r as f32,
            d_star: self.control.d_star as f32,
        }
    }

    /// True when an agent's sensor reports unlabelled scans rather than
    /// the single target's bearing: several targets (`[targets] count`),
    /// missed detections or clutter (see [`scan`](crate::scan)).
    pub fn has_scans(&self) -> bool {
        self.targets.count > 1 || self.sensor.has_detection_model()
    }

    /// The initial target estimate `p̂_T(0)` in the estimators' `f32`.
    pub fn initial_estimate(&self) -> bn_estimators::math::Vec2 {
        let [x, y] = self.initial.estimate_position;
        bn_estimators::math::Vec2::new(x as f32, y as f32)
    }

    /// The swept parameter's value in trial `index`, if the scenario is a
    /// sweep.
    pub fn sweep_value(&self, index: usize) -> Option<f64> {
        self.target.sweep(index, self.trials).map(|(_, v)| v)
    }

    /// The label of the swept parameter, if the scenario is a sweep.
    pub fn sweep_label(&self) -> Option<&'static str> {
        self.target.sweep(0, self.trials).map(|(label, _)| label)
    }
}

fn positive(field: &str, v: f64) -> Result<(), SimError> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(invalid(field, format!("must be finite and > 0, got {v}")))
    }
}

/// `v` finite, `> 0` and at most `max` (in `unit`); the error names the
/// limit and the value.
fn positive_at_most(field: &str, v: f64, max: f64, unit: &str) -> Result<(), SimError> {
    if v.is_finite() && v > 0.0 && v <= max {
        Ok(())
    } else {
        Err(invalid(
            field,
            format!(
                "must be finite and > 0, at most {} {unit}, got {}",
                number(max),
                number(v)
            ),
        ))
    }
}

/// A number for a message: `1e6` and `1e300` rather than all their digits.
fn number(v: f64) -> String {
    if v.is_finite() && v.abs() >= 1e4 {
        format!("{v:e}")
    } else {
        show(v)
    }
}

/// A step count in `min..=MAX_STEPS`.
fn steps_at_most(field: &str, n: usize, min: usize) -> Result<(), SimError> {
    if (min..=MAX_STEPS).contains(&n) {
        Ok(())
    } else {
        Err(invalid(
            field,
            format!("must be in {min}..={MAX_STEPS}, got {n}"),
        ))
    }
}

/// Deserialises a merged scenario document; the error names the field
/// ("at `target.radius`: ...").
fn deserialize_merged(merged: &serde_json::Value) -> Result<Scenario, String> {
    serde_path_to_error::deserialize(merged).map_err(|e| {
        let path = e.path().to_string();
        // `target` is tagged by `model`: serde reads it whole and loses the
        // path inside it, so find the field again in the model's own spec.
        if path == "target"
            && let Some(inner) = merged.get("target").and_then(target_error)
        {
            return inner;
        }
        if path == "." {
            // The top level: the message names the key.
            return e.into_inner().to_string();
        }
        format!("at `{path}`: {}", e.into_inner())
    })
}

/// A seed: a `u64` number, or a string of decimal digits for one (TOML
/// integers stop at `i64::MAX`).
fn seed_from_number_or_string<'de, D: serde::Deserializer<'de>>(d: D) -> Result<u64, D::Error> {
    struct Seed;
    impl serde::de::Visitor<'_> for Seed {
        type Value = u64;
        fn expecting(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
            f.write_str(
                "an integer in 0..=18446744073709551615, or one as a string of decimal \
                 digits (`seed = \"18446744073709551615\"`)",
            )
        }
        fn visit_u64<E: serde::de::Error>(self, v: u64) -> Result<u64, E> {
            Ok(v)
        }
        fn visit_i64<E: serde::de::Error>(self, v: i64) -> Result<u64, E> {
            u64::try_from(v).map_err(|_| E::invalid_value(serde::de::Unexpected::Signed(v), &self))
        }
        fn visit_str<E: serde::de::Error>(self, v: &str) -> Result<u64, E> {
            // Digits only: no sign, no `_`, no spaces (what `u64::from_str`
            // would let through besides digits is a leading `+`).
            if !v.is_empty()
                && v.bytes().all(|b| b.is_ascii_digit())
                && let Ok(n) = v.parse()
            {
                return Ok(n);
            }
            Err(E::invalid_value(serde::de::Unexpected::Str(v), &self))
        }
    }
    d.deserialize_any(Seed)
}

/// The TOML parser's message for `e` in `text`, except for an integer
/// literal above `i64::MAX`, which TOML cannot hold (the parser only says
/// "u64 value was too large"): then a message that says so, with the key,
/// and for `seed` how to write it instead.
fn toml_error_message(text: &str, e: &toml::de::Error) -> String {
    let too_large = e.span().and_then(|span| {
        let literal = text.get(span.clone())?.trim();
        let digits = literal
            .strip_prefix('+')
            .unwrap_or(literal)
            .replace('_', "");
        let (radix, digits) = match digits.get(..2) {
            Some("0x") => (16, &digits[2..]),
            Some("0o") => (8, &digits[2..]),
            Some("0b") => (2, &digits[2..]),
            _ => (10, &digits[..]),
        };
        let value = u128::from_str_radix(digits, radix).ok()?;
        if value <= i64::MAX as u128 {
            return None;
        }
        // The key: the last name before the `=` on the literal's line
        // (`seed = …`, `a.seed = …`, `scenario = { seed = … }`).
        let before = &text[..span.start];
        let line_start = before.rfind('\n').map_or(0, |i| i + 1);
        let line = before.matches('\n').count() + 1;
        let key = before[line_start..]
            .trim_end()
            .strip_suffix('=')?
            .trim_end()
            .rsplit(['{', ',', ' ', '\t'])
            .next()?
            .trim_matches('"');
        Some((line, key.to_string(), literal.to_string(), value))
    });
    let Some((line, key, literal, value)) = too_large else {
        return e.to_string();
    };
    let field = key.rsplit('.').next().unwrap_or(&key).trim_matches('"');
    let mut message = format!(
        "at line {line}: `{key} = {literal}`: TOML integers are at most {} (i64::MAX)",
        i64::MAX
    );
    if field == "seed" && u64::try_from(value).is_ok() {
        message.push_str(&format!(
            "; write a larger seed as a string, `{key} = \"{value}\"`, or give it as a \
             number outside the file (`bn-cli --seed {value}`, Python `seed={value}`)"
        ));
    }
    message
}

/// The error in a `target` table, with the path of the field inside it, as
/// its model's spec reports it (`None` if it names no known model or the
/// spec reads it).
fn target_error(target: &serde_json::Value) -> Option<String> {
    fn locate<T: serde::de::DeserializeOwned>(fields: &serde_json::Value) -> Option<String> {
        let e = serde_path_to_error::deserialize::<_, T>(fields).err()?;
        let path = e.path().to_string();
        let at = if path == "." {
            "target".to_string()
        } else {
            format!("target.{path}")
        };
        Some(format!("at `{at}`: {}", e.into_inner()))
    }
    let mut fields = target.as_object()?.clone();
    let model = fields.remove("model")?;
    let fields = serde_json::Value::Object(fields);
    match model.as_str()? {
        "constant-velocity" => locate::<ConstantVelocitySpec>(&fields),
        "circle" => locate::<CircleSpec>(&fields),
        "nonholonomic" => locate::<NonholonomicSpec>(&fields),
        _ => None,
    }
}

/// The first number in `value` that is not finite, with its dotted path
/// (`target.omega.uniform[1]`); `path` is scratch space.
fn non_finite(value: &toml::Value, path: &mut Vec<String>) -> Option<(String, f64)> {
    match value {
        toml::Value::Float(v) if !v.is_finite() => Some((path.concat(), *v)),
        toml::Value::Table(t) => t.iter().find_map(|(key, v)| {
            path.push(if path.is_empty() {
                key.clone()
            } else {
                format!(".{key}")
            });
            let found = non_finite(v, path);
            path.pop();
            found
        }),
        toml::Value::Array(a) => a.iter().enumerate().find_map(|(i, v)| {
            path.push(format!("[{i}]"));
            let found = non_finite(v, path);
            path.pop();
            found
        }),
        _ => None,
    }
}

/// Reads a TOML (`.toml`) or JSON (any other extension) scenario document
/// from a regular file of at most 64 MiB (`bn_sim::input`: a FIFO, a device
/// or a huge file is refused before it is read), without interpreting it.
/// TOML's NaN and infinities are refused (JSON has none: converted, they
/// would become `null` and fail later with a message that hides them).
pub fn read_document(path: &Path) -> Result<serde_json::Value, SimError> {
    let shown = path.display().to_string();
    let text = crate::input::read_text(path, "scenario file", crate::input::MAX_DOCUMENT_BYTES)?;
    let is_toml = path
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("toml"));
    if is_toml {
        let table: toml::Table = toml::from_str(&text).map_err(|e| SimError::Parse {
            path: shown.clone(),
            message: toml_error_message(&text, &e),
        })?;
        let document = toml::Value::Table(table);
        if let Some((at, v)) = non_finite(&document, &mut Vec::new()) {
            return Err(SimError::Parse {
                path: shown,
                message: format!("at `{at}`: must be a finite number, found {}", show(v)),
            });
        }
        serde_json::to_value(document).map_err(|e| SimError::Parse {
            path: shown,
            message: e.to_string(),
        })
    } else {
        serde_json::from_str(&text).map_err(|e| SimError::Parse {
            path: shown,
            message: e.to_string(),
        })
    }
}

/// A [`SimError::Document`] about the document read from `path`, as the
/// [`SimError::Parse`] that names the file; other errors unchanged.
pub(crate) fn in_file(path: &Path, e: SimError) -> SimError {
    match e {
        SimError::Document { message } => SimError::Parse {
            path: path.display().to_string(),
            message,
        },
        other => other,
    }
}

/// Deep-merges `over` into `base`. A `target` table naming another `model`
/// replaces the base's target wholesale (its fields would not fit), and a
/// [`Param`] written as a table (`{ uniform = [..] }`) is a value, replaced
/// whole.
fn merge(base: &mut serde_json::Value, over: serde_json::Value) {
    use serde_json::Value;
    let is_param = |v: &Value| {
        matches!(v, Value::Object(m) if m.len() == 1
            && m.keys().all(|k| matches!(k.as_str(), "uniform" | "uniform_abs" | "linspace")))
    };
    match (base, over) {
        (b, o) if is_param(b) || is_param(&o) => *b = o,
        (Value::Object(b), Value::Object(o)) => {
            for (key, value) in o {
                let replace = key == "target"
                    && value.get("model").is_some()
                    && value.get("model") != b.get("target").and_then(|t| t.get("model"));
                match b.get_mut(&key) {
                    Some(slot) if !replace => merge(slot, value),
                    _ => {
                        b.insert(key, value);
                    }
                }
            }
        }
        (slot, value) => *slot = value,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_preset_is_valid_and_round_trips() {
        for name in PRESETS {
            let s = Scenario::preset(name).unwrap();
            s.validate().unwrap();
            let mut json = serde_json::to_value(&s).unwrap();
            json["base"] = (*name).into();
            assert_eq!(Scenario::from_value(json).unwrap(), s, "{name}");
            let text = toml::to_string(&s).unwrap();
            let back: Scenario = toml::from_str(&text).unwrap();
            assert_eq!(back, s, "{name} via TOML");
        }
    }

    #[test]
    fn overrides_layer_on_the_base() {
        let v: serde_json::Value =
            toml::from_str("base = \"circle\"\ntrials = 3\n[target]\nradius = 25.0").unwrap();
        let s = Scenario::from_value(v).unwrap();
        assert_eq!(s.trials, 3);
        assert_eq!(s.steps, 750);
        let TargetSpec::Circle(c) = &s.target else {
            panic!("not a circle")
        };
        assert_eq!(c.radius, Param::Fixed(25.0));
    }

    #[test]
    fn switching_model_replaces_the_target() {
        let v: serde_json::Value =
            toml::from_str("base = \"nonholonomic\"\n[target]\nmodel = \"circle\"").unwrap();
        let s = Scenario::from_value(v).unwrap();
        assert_eq!(s.target, TargetSpec::Circle(CircleSpec::default()));
    }

    #[test]
    fn polar_agent_start_is_drawn_per_trial_within_its_range() {
        let v: serde_json::Value = toml::from_str(
            "base = \"nonholonomic\"\n[initial.agent_polar]\nrange = { uniform = [8.0, 25.0] }\nangle = { uniform = [-3.14159, 3.14159] }",
        )
        .unwrap();
        let s = Scenario::from_value(v).unwrap();
        let target = crate::math::Vec2::new(1.0, -2.0);
        let starts: Vec<_> = (0..200)
            .map(|i| s.initial.agent_start(s.seed, i, s.trials, target))
            .collect();
        for p in &starts {
            let r = (p - target).norm();
            assert!((8.0..25.0).contains(&r), "range {r}");
        }
        let (mut quadrants, mut near, mut far) = ([0; 4], 0, 0);
        for p in &starts {
            let d = p - target;
            quadrants[usize::from(d.x < 0.0) * 2 + usize::from(d.y < 0.0)] += 1;
            let r = d.norm();
            near += usize::from(r < 12.0);
            far += usize::from(r > 21.0);
        }
        assert!(quadrants.iter().all(|&q| q > 25), "{quadrants:?}");
        assert!(near > 20 && far > 20, "{near} {far}");
        assert_eq!(
            starts[5],
            s.initial.agent_start(s.seed, 5, s.trials, target)
        );
        // Without it the fixed start is used.
        let fixed = Scenario::default();
        assert_eq!(
            fixed.initial.agent_start(0, 3, 10, target),
            crate::math::Vec2::new(15.0, 0.0)
        );
        let bad: serde_json::Value =
            toml::from_str(
                "base = \"nonholonomic\"\n[initial.agent_polar]\nrange = { uniform = [0.0, 25.0] }\nangle = 0.0",
            )
            .unwrap();
        assert!(
            Scenario::from_value(bad)
                .unwrap_err()
                .to_string()
                .contains("agent_polar.range")
        );
    }

    #[test]
    fn bad_documents_name_the_problem() {
        let bad = |text: &str| {
            let v: serde_json::Value =
                toml::from_str(&format!("base = \"nonholonomic\"\n{text}")).unwrap();
            Scenario::from_value(v).unwrap_err().to_string()
        };
        assert!(bad("trialz = 3").contains("trialz"));
        assert!(bad("trials = 0").contains("trials"));
        assert!(bad("dt = -0.1").contains("dt"));
        assert!(bad("[target]\nspeed_limits = [5.0, 1.0]").contains("speed_limits"));
        assert!(
            bad("[target]\ninitial_speed = { uniform = [0.0, 50.0] }").contains("initial_speed")
        );
        let v: serde_json::Value = toml::from_str("base = \"nope\"").unwrap();
        let e = Scenario::from_value(v).unwrap_err().to_string();
        assert!(e.contains("unknown scenario"), "{e}");
        assert!(bad("[target]\nmodel = \"spiral\"").contains("target"));
        assert!(bad("[metric]\nlast_steps = 0").contains("last_steps"));
    }

    /// Writes `text` to a fresh temporary file `name` and parses it.
    fn parse_text(name: &str, text: &str) -> Result<Scenario, SimError> {
        let dir = std::env::temp_dir().join(format!(
            "bn-sim-scenario-test-{}-{name}",
            std::process::id()
        ));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join(name);
        std::fs::write(&path, text).unwrap();
        let parsed = Scenario::parse_file(&path);
        std::fs::remove_dir_all(&dir).unwrap();
        parsed
    }

    #[test]
    fn a_scenario_without_base_is_an_error_naming_base_and_the_presets() {
        let missing = |e: &SimError| {
            let text = e.to_string();
            assert!(text.contains("missing field `base`"), "{text}");
            for name in PRESETS {
                assert!(text.contains(name), "{text} lacks {name}");
            }
        };
        for doc in [serde_json::json!({}), serde_json::json!({ "trials": 3 })] {
            let e = Scenario::from_value(doc).unwrap_err();
            assert!(matches!(e, SimError::Document { .. }), "{e:?}");
            missing(&e);
        }
        // An empty file, TOML or JSON, and one with fields but no `base`:
        // errors that name the file, not the 1000-trial nonholonomic run.
        for (name, text) in [
            ("empty.toml", ""),
            ("comments.toml", "# nothing yet\n"),
            ("no-base.toml", "trials = 3\n[target]\nradius = 12.0\n"),
            ("empty.json", "{}"),
        ] {
            let e = parse_text(name, text).unwrap_err();
            let SimError::Parse { path, .. } = &e else {
                panic!("{name}: {e:?}")
            };
            assert!(path.ends_with(name), "{path}");
            assert!(e.to_string().contains(name), "{e}");
            missing(&e);
        }
        let s = parse_text("circle.toml", "base = \"circle\"\ntrials = 3\n").unwrap();
        assert_eq!(
            s,
            Scenario {
                trials: 3,
                ..Scenario::preset("circle").unwrap()
            }
        );
    }

    #[test]
    fn non_finite_numbers_in_a_file_name_the_field() {
        let circle = "base = \"circle\"\n[target]\n";
        for (text, field, found) in [
            ("radius = nan", "`target.radius`", "found nan"),
            ("radius = inf", "`target.radius`", "found inf"),
            (
                "radius = { uniform = [0, nan] }",
                "`target.radius.uniform[1]`",
                "found nan",
            ),
            (
                "omega = { linspace = [-inf, 0.4] }",
                "`target.omega.linspace[0]`",
                "found -inf",
            ),
        ] {
            let e = parse_text("nan.toml", &format!("{circle}{text}\n")).unwrap_err();
            let msg = e.to_string();
            assert!(msg.contains("nan.toml"), "{msg}");
            assert!(msg.contains(field), "{text}: {msg}");
            assert!(msg.contains("must be a finite number"), "{text}: {msg}");
            assert!(msg.contains(found), "{text}: {msg}");
            assert!(!msg.contains("untagged"), "{msg}");
        }
        // Any field, not only parameters.
        let e = parse_text("dt.toml", "base = \"circle\"\ndt = nan\n").unwrap_err();
        assert!(
            e.to_string()
                .contains("at `dt`: must be a finite number, found nan"),
            "{e}"
        );
    }

    #[test]
    fn a_parameter_of_the_wrong_form_names_the_field_and_the_forms() {
        let bad = |target: serde_json::Value| {
            let doc = serde_json::json!({ "base": "circle", "target": target });
            Scenario::from_value(doc).unwrap_err().to_string()
        };
        for (target, needle) in [
            (serde_json::json!({ "radius": null }), "invalid type: null"),
            (
                serde_json::json!({ "radius": "big" }),
                "invalid type: string",
            ),
            (
                serde_json::json!({ "radius": { "unifrom": [0.0, 1.0] } }),
                "unknown form `unifrom`",
            ),
            (serde_json::json!({ "radius": {} }), "empty table"),
            (
                serde_json::json!({ "radius": { "uniform": [1.0] } }),
                "invalid length 1",
            ),
        ] {
            let e = bad(target.clone());
            assert!(e.contains("target.radius"), "{target}: {e}");
            assert!(e.contains(needle), "{target}: {e}");
            assert!(!e.contains("untagged"), "{target}: {e}");
        }
        // Read by serde directly from TOML (not through `parse_file`, which
        // names the field), a NaN is still called one.
        let e = toml::from_str::<Scenario>("[target]\nmodel = \"circle\"\nradius = nan\n")
            .unwrap_err()
            .to_string();
        assert!(e.contains("must be a finite number, found nan"), "{e}");
    }

    #[test]
    fn bad_overrides_are_called_overrides_and_name_the_key() {
        let base = Scenario::preset("circle").unwrap();
        let e = base
            .with_overrides(serde_json::json!({ "trialz": 3 }))
            .unwrap_err();
        assert!(matches!(e, SimError::Overrides { .. }), "{e:?}");
        let msg = e.to_string();
        assert!(msg.starts_with("invalid scenario overrides"), "{msg}");
        assert!(msg.contains("unknown field `trialz`"), "{msg}");
        assert!(!msg.contains("scenario file"), "{msg}");
        let e = base
            .with_overrides(serde_json::json!({ "target": { "omegaa": 0.3 } }))
            .unwrap_err()
            .to_string();
        assert!(e.contains("omegaa") && e.contains("overrides"), "{e}");
        assert_eq!(
            base.with_overrides(serde_json::json!({ "trials": 3 }))
                .unwrap()
                .trials,
            3
        );
    }

    #[test]
    fn physical_fields_have_limits_that_name_the_field_the_value_and_the_limit() {
        let bad = |fields: serde_json::Value| {
            let mut doc = fields;
            doc["base"] = "nonholonomic".into();
            Scenario::from_value(doc).unwrap_err().to_string()
        };
        for (fields, needles) in [
            (
                serde_json::json!({ "control": { "k_t": 1e300 } }),
                &["`control.k_t`", "at most 1e6 m/s", "got 1e300"][..],
            ),
            (
                serde_json::json!({ "control": { "k_r": 2e6 } }),
                &["`control.k_r`", "at most 1e6 1/s", "got 2e6"],
            ),
            (
                serde_json::json!({ "control": { "d_star": 1e8 } }),
                &["`control.d_star`", "at most 1e7 m", "got 1e8"],
            ),
            (
                serde_json::json!({ "dt": 11.0 }),
                &["`dt`", "must be finite and > 0, at most 10 s", "got 11"],
            ),
            (
                serde_json::json!({ "noise": { "input_std": 1e4 } }),
                &["`noise.input_std`", "[0, 1000]", "got 10000"],
            ),
            (
                serde_json::json!({ "target": { "speed_limits": [0.0, 1e5] } }),
                &["`target.speed_limits`", "within [-1e4, 1e4]", "100000"],
            ),
            (
                serde_json::json!({ "target": { "accel": [-1e5, 0.0] } }),
                &["`target.accel`", "within [-1e4, 1e4]", "-100000"],
            ),
            (
                serde_json::json!({ "target": { "angular_accel": [0.0, 2e4] } }),
                &["`target.angular_accel`", "within [-1e4, 1e4]", "20000"],
            ),
            (
                serde_json::json!({ "target": { "max_yaw_rate": 1e4 } }),
                &["`target.max_yaw_rate`", "at most 1e3 rad/s", "got 10000"],
            ),
            (
                serde_json::json!({ "warmup_steps": 200_000_000 }),
                &["`warmup_steps`", "0..=100000000", "got 200000000"],
            ),
            (
                serde_json::json!({ "metric": { "last_steps": 200_000_000 } }),
                &["`metric.last_steps`", "1..=100000000", "got 200000000"],
            ),
            (
                serde_json::json!({ "metric": { "last_steps": 0 } }),
                &["`metric.last_steps`", "1..=100000000", "got 0"],
            ),
            (
                serde_json::json!({ "track_loss": { "consecutive_steps": 0 } }),
                &["`track_loss.consecutive_steps`", "1..=100000000", "got 0"],
            ),
            (
                serde_json::json!({ "track_loss": { "after_step": 200_000_000 } }),
                &["`track_loss.after_step`", "0..=100000000", "got 200000000"],
            ),
        ] {
            let e = bad(fields.clone());
            for needle in needles {
                assert!(e.contains(needle), "{fields}: `{needle}` not in: {e}");
            }
        }
        // The limits themselves are valid (that the simulation runs there
        // is `crates/bn-sim/tests/limits_and_short_trials.rs`).
        let mut s = Scenario::preset("nonholonomic").unwrap();
        s.control = ControlParams {
            k_t: MAX_K_T,
            k_r: MAX_K_R,
            d_star: MAX_POSITION,
        };
        s.dt = MAX_DT;
        s.warmup_steps = MAX_STEPS as u32;
        s.metric.last_steps = MAX_STEPS;
        s.validate().unwrap();
    }

    #[test]
    fn an_lstm_window_as_long_as_the_trial_is_an_error_naming_both_numbers() {
        let weights =
            Path::new(env!("CARGO_MANIFEST_DIR")).join("../../weights/lstm-h64.safetensors");
        let models = crate::Models::with_lstm_file(&weights).unwrap();
        let horizon = models.lstm.as_ref().unwrap().config.horizon;
        assert_eq!(horizon, 60);
        let mut s = Scenario::preset("nonholonomic").unwrap();
        s.trials = 1;
        for steps in [1, 59, 60] {
            s.steps = steps;
            let e = models.check_lstm(&s).unwrap_err().to_string();
            for needle in [
                "`steps`",
                "above the LSTM weights' horizon of 60 steps",
                &format!("got {steps}:"),
                "use steps > 60",
            ] {
                assert!(e.contains(needle), "{steps}: `{needle}` not in: {e}");
            }
        }
        s.steps = 61;
        models.check_lstm(&s).unwrap();
    }

    /// The repository's scenario files and the training configs' embedded
    /// scenarios all name their `base` and parse.
    #[test]
    fn committed_scenarios_name_their_base_and_parse() {
        let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
        let files_in = |dir: &str| {
            let mut files: Vec<_> = std::fs::read_dir(root.join(dir))
                .unwrap()
                .map(|e| e.unwrap().path())
                .filter(|p| p.extension().is_some_and(|e| e == "toml" || e == "json"))
                .collect();
            files.sort();
            files
        };
        let mut scenario_files = files_in("configs/eval");
        scenario_files.extend(files_in("examples/scenarios"));
        assert!(scenario_files.len() >= 8, "{scenario_files:?}");
        for path in &scenario_files {
            // Grids (a `[grid]` table) are checked in `grid`'s tests.
            let document = read_document(path).unwrap();
            if document.get("grid").is_some() {
                continue;
            }
            if let Err(e) = Scenario::from_file(path) {
                panic!("{}: {e}", path.display());
            }
        }
        // configs/*.toml: training configs, each with scenario documents in
        // `[[collection.families]]` and `[validation]`.
        let mut documents = 0;
        for path in files_in("configs") {
            let text = std::fs::read_to_string(&path).unwrap();
            let config: serde_json::Value = toml::from_str(&text).unwrap();
            let families = config["collection"]["families"].as_array();
            let embedded = families
                .into_iter()
                .flatten()
                .map(|f| &f["scenario"])
                .chain(config.get("validation").map(|v| &v["scenario"]))
                .filter(|s| !s.is_null());
            for doc in embedded {
                documents += 1;
                if let Err(e) = Scenario::from_value(doc.clone()) {
                    panic!("{}: {doc}: {e}", path.display());
                }
            }
        }
        assert!(documents >= 20, "{documents} embedded scenarios");
    }

    /// TOML integers stop at `i64::MAX`: a larger seed in a TOML file is
    /// an error that says so and how to write it; as a string it loads, in
    /// TOML and JSON, as does a JSON number; written back it is a number.
    #[test]
    fn seeds_above_i64_max_are_written_as_strings() {
        let max = u64::MAX;
        for (name, text) in [
            (
                "big.toml",
                format!("base = \"nonholonomic\"\nseed = {max}\n"),
            ),
            (
                "hex.toml",
                "base = \"nonholonomic\"\nseed = 0xFFFF_FFFF_FFFF_FFFF\n".into(),
            ),
        ] {
            let e = parse_text(name, &text).unwrap_err().to_string();
            for needle in [
                name,
                "at line 2",
                "TOML integers are at most 9223372036854775807",
                &format!("`seed = \"{max}\"`"),
                &format!("--seed {max}"),
            ] {
                assert!(e.contains(needle), "{name}: `{needle}` not in: {e}");
            }
        }
        // Another integer field, nested: the key, without seed advice.
        let e = parse_text(
            "nested.toml",
            "base = \"nonholonomic\"\ntrack_loss = { after_step = 9223372036854775808 }\n",
        )
        .unwrap_err()
        .to_string();
        assert!(
            e.contains("`after_step = 9223372036854775808`: TOML integers are at most")
                && !e.contains("--seed"),
            "{e}"
        );
        // At i64::MAX it is an integer still.
        let at_limit = parse_text(
            "max.toml",
            "base = \"nonholonomic\"\nseed = 9223372036854775807\n",
        );
        assert_eq!(at_limit.unwrap().seed, i64::MAX as u64);

        let quoted = format!("base = \"nonholonomic\"\nseed = \"{max}\"\n");
        let s = parse_text("quoted.toml", &quoted).unwrap();
        assert_eq!(s.seed, max);
        let json = format!("{{\"base\": \"nonholonomic\", \"seed\": \"{max}\"}}");
        assert_eq!(parse_text("quoted.json", &json).unwrap().seed, max);
        let json = format!("{{\"base\": \"nonholonomic\", \"seed\": {max}}}");
        assert_eq!(parse_text("number.json", &json).unwrap().seed, max);
        assert_eq!(
            serde_json::to_value(&s).unwrap()["seed"],
            serde_json::json!(max)
        );
        // Not a decimal u64: an error naming the field and the forms taken.
        for bad in [
            "\"-1\"",
            "\"+5\"",
            "\"1_000\"",
            "\"\"",
            "\"0x10\"",
            "\"18446744073709551616\"",
            "-1",
            "1.5",
        ] {
            let e = parse_text(
                "bad.toml",
                &format!("base = \"nonholonomic\"\nseed = {bad}\n"),
            )
            .unwrap_err()
            .to_string();
            assert!(
                e.contains("at `seed`") && e.contains("as a string of decimal digits"),
                "{bad}: {e}"
            );
        }
    }
}
