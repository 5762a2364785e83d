//! The training configuration: a TOML file such as `configs/lstm-h64.toml`.
//!
//! ```toml
//! seed = 7
//!
//! [model]
//! hidden_size = 64
//! horizon = 60
//! frame = "latest-bearing"      # or "world"
//! normalization = "gains"       # or "identity"
//! partial_windows = "hold"      # or "zero-pad": estimates from step 0
//!
//! [schedule]
//! iterations = 10               # I; s = 1 − 2i/I at iteration i
//! epochs = 10
//! batch_size = 64
//! learning_rate = 1e-3
//! keep_datasets = 3             # train on the union of the last 3 datasets
//! epoch_size = "newest"         # windows per epoch: the newest dataset's count
//! lr_decay = [{ at = 0.7, factor = 0.3 }, { at = 0.85, factor = 0.1 }]
//! selection = "best-validation" # or "last"
//!
//! [collection]
//! steps = 360
//! first_step = 60
//! controller = "torok"          # the law in the loop (any registry controller)
//! range_jitter = 0.0            # exploration: truth's range scaled by U[1 − j, 1 + j]
//!
//! [[collection.families]]
//! trials = 28
//! scenario = { base = "constant-velocity", target = { speed = { uniform = [0.0, 20.0] } } }
//!
//! [validation]
//! trials = 200
//! seed = 1000
//! scenario = { base = "nonholonomic" }
//! ```
//!
//! Each family's `scenario` is a scenario document, exactly as `bn-cli eval`
//! reads one (layered over its `base` preset); the trainer overrides its
//! `steps`, `trials` and `seed`. Unknown keys are errors.

use alloc::string::{String, ToString};
use alloc::vec::Vec;
use std::path::Path;

use bn_estimators::lstm::{Frame, ModelConfig, Normalization, PartialWindows};
use bn_sim::Scenario;
use bn_sim::method::{Method, Registry};
use serde::{Deserialize, Serialize};

use crate::error::TrainError;

/// A whole training run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrainConfig {
    /// Seed of the initial weights, the collected trials and the shuffles.
    pub seed: u64,
    /// The network and its input encoding.
    pub model: ModelSection,
    /// Iterations, epochs, optimiser.
    pub schedule: Schedule,
    /// Data collection per iteration.
    pub collection: CollectionSection,
    /// Closed-loop validation after each iteration (optional).
    #[serde(default)]
    pub validation: Option<Validation>,
}

/// The network and its input encoding.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ModelSection {
    /// Hidden size `H`.
    pub hidden_size: usize,
    /// Window length `l`.
    pub horizon: usize,
    /// Input/output frame: `"latest-bearing"` (rotate each window so that
    /// its newest bearing is `[1, 0]`) or `"world"`.
    #[serde(default = "default_frame")]
    pub frame: String,
    /// `"gains"` (φ as is, `v_A / k_t` in; `d / d*`, `v_T / 10` out) or
    /// `"identity"`.
    #[serde(default = "default_normalization")]
    pub normalization: String,
    /// `"hold"` (the paper: no estimate until the window is full, `p̂_T(0)`
    /// held) or `"zero-pad"` (trained on left-padded partial windows too,
    /// so the model estimates from step 0; collect with `first_step = 0`).
    /// Written into the weights' metadata.
    #[serde(
        default = "default_partial_windows",
        skip_serializing_if = "is_default_partial_windows"
    )]
    pub partial_windows: String,
}

fn default_partial_windows() -> String {
    "hold".into()
}

fn is_default_partial_windows(name: &String) -> bool {
    *name == default_partial_windows()
}

fn default_frame() -> String {
    "latest-bearing".into()
}

fn default_normalization() -> String {
    "gains".into()
}

/// How many windows an epoch visits.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum EpochSize {
    /// As many windows as the newest dataset holds, drawn without
    /// replacement from the union of the kept datasets. Keeps the cost of
    /// an iteration the same whatever `keep_datasets` is.
    #[default]
    Newest,
    /// Every window of the kept datasets.
    All,
}

/// Which iteration's model a run outputs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum Selection {
    /// The best validation score (control + estimation error, m) among the
    /// fully on-policy iterations (`s ≤ 0`) and the last one. Needs a
    /// `[validation]` section.
    #[default]
    BestValidation,
    /// The last iteration's model.
    Last,
}

/// One step of the learning-rate schedule.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LrStep {
    /// From iteration `ceil(at · I)` on (a fraction of the iterations).
    pub at: f64,
    /// The base learning rate is multiplied by `factor` (not cumulative).
    pub factor: f64,
}

/// Iterations, epochs and the optimiser (Adam, MSE).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Schedule {
    /// Iterations `I`.
    pub iterations: usize,
    /// Epochs per iteration.
    pub epochs: usize,
    /// Minibatch size.
    pub batch_size: usize,
    /// Adam's base learning rate.
    pub learning_rate: f64,
    /// Datasets trained on at each iteration: the newest and the ones before
    /// it (1 = a fresh dataset each iteration, the paper as written).
    #[serde(default = "one")]
    pub keep_datasets: usize,
    /// Windows per epoch.
    #[serde(default)]
    pub epoch_size: EpochSize,
    /// Learning-rate steps, in increasing `at`.
    #[serde(default)]
    pub lr_decay: Vec<LrStep>,
    /// Which model the run outputs.
    #[serde(default)]
    pub selection: Selection,
}

fn one() -> usize {
    1
}

/// Data collection per iteration.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CollectionSection {
    /// Steps per collected trial.
    pub steps: usize,
    /// First step at which a window is cut.
    #[serde(default = "sixty")]
    pub first_step: usize,
    /// Cut a window every `stride` steps.
    #[serde(default = "one")]
    pub stride: usize,
    /// The controller in the loop, by registry name (default `"torok"`,
    /// the paper's law); the closed-loop validation uses it too. Its
    /// parameters come from each family's `[controllers.NAME]` table.
    #[serde(
        default = "default_controller",
        skip_serializing_if = "is_default_controller"
    )]
    pub controller: String,
    /// Exploration: while the controller acts on the ground truth, the range
    /// it is given is scaled by a factor from `[1 − j, 1 + j]`, redrawn
    /// every 1.5 s (`bn_sim::collect::Collection::range_jitter`). Default 0.
    #[serde(default, skip_serializing_if = "is_zero")]
    pub range_jitter: f64,
    /// Target families; each iteration runs `trials` new trials of each.
    pub families: Vec<Family>,
}

fn sixty() -> usize {
    60
}

fn is_zero(v: &f64) -> bool {
    *v == 0.0
}

fn default_controller() -> String {
    "torok".into()
}

fn is_default_controller(name: &String) -> bool {
    *name == default_controller()
}

/// One family of collected trials.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Family {
    /// New trials per iteration.
    pub trials: usize,
    /// A scenario document (as `bn-cli eval` reads it).
    pub scenario: serde_json::Value,
}

/// Closed-loop validation of each iteration's model.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Validation {
    /// Trials.
    pub trials: usize,
    /// Seed (choose one that no test or evaluation uses).
    pub seed: u64,
    /// Steps per trial (default: the scenario's).
    #[serde(default)]
    pub steps: Option<usize>,
    /// A scenario document (default: the `nonholonomic` preset).
    #[serde(default = "nonholonomic")]
    pub scenario: serde_json::Value,
    /// The method validated, by name (default: the LSTM with the
    /// collection's controller); its estimator must be the LSTM, as in
    /// `lstm+exact-orbit`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub method: Option<String>,
}

fn nonholonomic() -> serde_json::Value {
    serde_json::json!({ "base": "nonholonomic" })
}

/// A [`TrainConfig`] with its scenarios built and every value checked.
#[derive(Debug, Clone)]
pub struct Plan {
    /// The configuration as given.
    pub config: TrainConfig,
    /// The model's encoding and the gains it is trained for.
    pub encoding: ModelConfig,
    /// One scenario per family, with `trials = trials × iterations`,
    /// `steps` from the collection and a seed derived from the run's.
    pub families: Vec<Scenario>,
    /// The validation scenario, if any.
    pub validation: Option<Scenario>,
    /// The LSTM with the collection's controller: the method in the loop
    /// while collecting.
    pub method: Method,
    /// The method of the closed-loop validation (`[validation] method`,
    /// default [`method`](Self::method)).
    pub validation_method: Method,
}

impl TrainConfig {
    /// Reads a TOML config file (a regular file of at most
    /// [`MAX_DOCUMENT_BYTES`](bn_sim::input::MAX_DOCUMENT_BYTES), read with
    /// [`bn_sim::input::read_text`]).
    pub fn from_file(path: &Path) -> Result<Self, TrainError> {
        let shown = path.display().to_string();
        let text =
            bn_sim::input::read_text(path, "training config", bn_sim::input::MAX_DOCUMENT_BYTES)
                .map_err(|e| TrainError::Sim(e.into()))?;
        Self::from_toml(&text).map_err(|e| match e {
            TrainError::Config { message, .. } => TrainError::Config {
                path: shown,
                message,
            },
            other => other,
        })
    }

    /// Parses a TOML config.
    pub fn from_toml(text: &str) -> Result<Self, TrainError> {
        let value: serde_json::Value = toml::from_str(text).map_err(|e| TrainError::Config {
            path: "<config>".into(),
            message: e.to_string(),
        })?;
        serde_path_to_error::deserialize(value).map_err(|e| {
            let at = e.path().to_string();
            TrainError::Config {
                path: "<config>".into(),
                message: format!("at `{at}`: {}", e.into_inner()),
            }
        })
    }

    /// The base learning rate times the schedule's factor at `iteration`.
    pub fn learning_rate(&self, iteration: usize) -> f64 {
        let n = self.schedule.iterations as f64;
        let mut lr = self.schedule.learning_rate;
        for step in &self.schedule.lr_decay {
            if iteration as f64 >= (step.at * n).ceil() {
                lr = self.schedule.learning_rate * step.factor;
            }
        }
        lr
    }

    /// The paper's ground-truth probability `s = 1 − 2i/I` at `iteration`,
    /// clamped to `[0, 1]`.
    pub fn truth_probability(&self, iteration: usize) -> f64 {
        let n = self.schedule.iterations as f64;
        (1.0 - 2.0 * iteration as f64 / n).clamp(0.0, 1.0)
    }

    /// Checks every value and builds the scenarios.
    pub fn plan(&self) -> Result<Plan, TrainError> {
        let frame = self.check_model()?;
        self.check_schedule()?;
        let families = self.family_scenarios()?;
        let reference = &families[0];
        let encoding = self.encoding(frame, reference)?;
        let validation = self.validation_scenario(reference)?;
        let method = self.method()?;
        let validation_method = self.validation_method(method)?;
        Ok(Plan {
            config: self.clone(),
            encoding,
            families,
            validation,
            method,
            validation_method,
        })
    }

    /// The model's sizes; returns its frame.
    fn check_model(&self) -> Result<Frame, TrainError> {
        let m = &self.model;
        if m.hidden_size == 0 || m.hidden_size > 4096 {
            return Err(bad(
                "model.hidden_size",
                format!("must be in 1..=4096, got {}", m.hidden_size),
            ));
        }
        if m.horizon == 0 || m.horizon > 10_000 {
            return Err(bad(
                "model.horizon",
                format!("must be in 1..=10000, got {}", m.horizon),
            ));
        }
        Frame::from_name(&m.frame).ok_or_else(|| {
            bad(
                "model.frame",
                format!("`{}` is not `latest-bearing` or `world`", m.frame),
            )
        })
    }

    /// The schedule: counts, learning rate and its decay, selection.
    fn check_schedule(&self) -> Result<(), TrainError> {
        let s = &self.schedule;
        for (field, v) in [
            ("schedule.iterations", s.iterations),
            ("schedule.epochs", s.epochs),
            ("schedule.batch_size", s.batch_size),
            ("schedule.keep_datasets", s.keep_datasets),
        ] {
            if v == 0 {
                return Err(bad(field, "must be >= 1".into()));
            }
        }
        if !(s.learning_rate.is_finite() && s.learning_rate > 0.0) {
            return Err(bad(
                "schedule.learning_rate",
                format!("must be finite and > 0, got {}", s.learning_rate),
            ));
        }
        let mut last_at = f64::NEG_INFINITY;
        for step in &s.lr_decay {
            if !(step.at.is_finite() && (0.0..=1.0).contains(&step.at) && step.at >= last_at) {
                return Err(bad(
                    "schedule.lr_decay",
                    "each `at` must lie in [0, 1], in increasing order".into(),
                ));
            }
            if !(step.factor.is_finite() && step.factor > 0.0) {
                return Err(bad(
                    "schedule.lr_decay",
                    format!("factor must be finite and > 0, got {}", step.factor),
                ));
            }
            last_at = step.at;
        }
        if s.selection == Selection::BestValidation && self.validation.is_none() {
            return Err(bad(
                "schedule.selection",
                "`best-validation` needs a [validation] section (or use `last`)".into(),
            ));
        }
        Ok(())
    }

    /// One scenario per collection family (trials for every iteration, the
    /// collection's steps, a seed per family), all with the first's gains.
    fn family_scenarios(&self) -> Result<Vec<Scenario>, TrainError> {
        let (c, m, s) = (&self.collection, &self.model, &self.schedule);
        if c.stride == 0 {
            return Err(bad("collection.stride", "must be >= 1".into()));
        }
        if !(0.0..1.0).contains(&c.range_jitter) {
            return Err(bad(
                "collection.range_jitter",
                format!("must be in [0, 1), got {}", c.range_jitter),
            ));
        }
        if c.families.is_empty() {
            return Err(bad(
                "collection.families",
                "needs at least one family".into(),
            ));
        }
        if c.steps < m.horizon || c.steps <= c.first_step {
            return Err(bad(
                "collection.steps",
                format!(
                    "{} steps cut no window (horizon {}, first_step {})",
                    c.steps, m.horizon, c.first_step
                ),
            ));
        }
        let mut families = Vec::with_capacity(c.families.len());
        for (f, family) in c.families.iter().enumerate() {
            let field = format!("collection.families[{f}]");
            if family.trials == 0 {
                return Err(bad(&format!("{field}.trials"), "must be >= 1".into()));
            }
            let mut scenario = Scenario::parse_value(family.scenario.clone())
                .map_err(|e| bad(&format!("{field}.scenario"), e.to_string()))?;
            scenario.trials = family.trials.checked_mul(s.iterations).ok_or_else(|| {
                bad(
                    &format!("{field}.trials"),
                    "trials × iterations overflows".into(),
                )
            })?;
            scenario.steps = c.steps;
            scenario.seed = family_seed(self.seed, f);
            scenario
                .validate()
                .map_err(|e| bad(&format!("{field}.scenario"), e.to_string()))?;
            families.push(scenario);
        }
        let reference = &families[0];
        for (f, scenario) in families.iter().enumerate().skip(1) {
            if scenario.control != reference.control || scenario.dt != reference.dt {
                return Err(bad(
                    &format!("collection.families[{f}].scenario"),
                    "every family needs the same gains (control) and dt as the first".into(),
                ));
            }
        }
        Ok(families)
    }

    /// The model's encoding for the gains and period of `reference`.
    fn encoding(&self, frame: Frame, reference: &Scenario) -> Result<ModelConfig, TrainError> {
        let m = &self.model;
        let gains = reference.gains();
        let normalization = match m.normalization.as_str() {
            "gains" => Normalization::for_gains(gains.k_t, gains.d_star),
            "identity" => Normalization::IDENTITY,
            other => {
                return Err(bad(
                    "model.normalization",
                    format!("`{other}` is not `gains` or `identity`"),
                ));
            }
        };
        let encoding = ModelConfig {
            hidden_size: m.hidden_size,
            horizon: m.horizon,
            frame,
            normalization,
            k_t: gains.k_t,
            k_r: gains.k_r,
            d_star: gains.d_star,
            dt: reference.dt as f32,
            partial_windows: PartialWindows::from_name(&m.partial_windows).ok_or_else(|| {
                bad(
                    "model.partial_windows",
                    format!("`{}` is not `hold` or `zero-pad`", m.partial_windows),
                )
            })?,
        };
        encoding
            .validate()
            .map_err(|e| bad("model", e.to_string()))?;
        Ok(encoding)
    }

    /// The LSTM with the collection's controller.
    fn method(&self) -> Result<Method, TrainError> {
        let registry = Registry::builtin();
        let controller = registry
            .controller(&self.collection.controller)
            .map_err(|e| bad("collection.controller", e.to_string()))?;
        Ok(Method::new(Method::LSTM.estimator(), controller))
    }

    /// `[validation] method`, checked to run the LSTM; `collection` without one.
    fn validation_method(&self, collection: Method) -> Result<Method, TrainError> {
        let Some(name) = self.validation.as_ref().and_then(|v| v.method.as_deref()) else {
            return Ok(collection);
        };
        let method = Registry::builtin()
            .method(name)
            .map_err(|e| bad("validation.method", e.to_string()))?;
        if !method.needs_lstm() {
            return Err(bad(
                "validation.method",
                format!("`{name}` does not run the LSTM being trained"),
            ));
        }
        Ok(method)
    }

    /// The validation scenario, if any, with the gains and period of
    /// `reference`.
    fn validation_scenario(&self, reference: &Scenario) -> Result<Option<Scenario>, TrainError> {
        let Some(v) = &self.validation else {
            return Ok(None);
        };
        let mut scenario = Scenario::parse_value(v.scenario.clone())
            .map_err(|e| bad("validation.scenario", e.to_string()))?;
        if v.trials == 0 {
            return Err(bad("validation.trials", "must be >= 1".into()));
        }
        scenario.trials = v.trials;
        scenario.seed = v.seed;
        if let Some(steps) = v.steps {
            scenario.steps = steps;
        }
        scenario
            .validate()
            .map_err(|e| bad("validation.scenario", e.to_string()))?;
        if scenario.control != reference.control || scenario.dt != reference.dt {
            return Err(bad(
                "validation.scenario",
                "needs the same gains (control) and dt as the collection".into(),
            ));
        }
        Ok(Some(scenario))
    }
}

/// The seed of family `f`'s trials: distinct per family, so that families
/// do not share initial conditions or mixing draws.
fn family_seed(seed: u64, f: usize) -> u64 {
    seed.wrapping_mul(0x9E37_79B9_7F4A_7C15)
        .wrapping_add(0x2545_F491_4F6C_DD1D_u64.wrapping_mul(f as u64 + 1))
}

/// A config field that is out of range.
fn bad(field: &str, message: String) -> TrainError {
    TrainError::Invalid {
        field: field.to_string(),
        message,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const TINY: &str = r#"
seed = 1
[model]
hidden_size = 4
horizon = 5
[schedule]
iterations = 4
epochs = 1
batch_size = 8
learning_rate = 1e-3
lr_decay = [{ at = 0.5, factor = 0.3 }, { at = 0.75, factor = 0.1 }]
selection = "last"
[collection]
steps = 20
first_step = 10
[[collection.families]]
trials = 2
scenario = { base = "circle" }
"#;

    const VALIDATION: &str = "[validation]\ntrials = 2\nseed = 5\n";

    /// `partial_windows` and `controller` reach the plan; their defaults
    /// are not serialised (a paper-style config's stored text is unchanged);
    /// bad names are errors naming the field.
    #[test]
    fn partial_windows_and_the_controller_in_the_loop() {
        let plain = TrainConfig::from_toml(TINY).unwrap();
        let plan = plain.plan().unwrap();
        assert_eq!(plan.encoding.partial_windows, PartialWindows::Hold);
        assert_eq!(plan.method, Method::LSTM);
        let json = serde_json::to_string(&plain).unwrap();
        assert!(!json.contains("partial_windows") && !json.contains("controller"));

        let text = TINY
            .replace("horizon = 5", "horizon = 5\npartial_windows = \"zero-pad\"")
            .replace(
                "first_step = 10",
                "first_step = 0\ncontroller = \"exact-orbit\"",
            );
        let k0 = TrainConfig::from_toml(&text).unwrap();
        let plan = k0.plan().unwrap();
        assert_eq!(plan.encoding.partial_windows, PartialWindows::ZeroPad);
        assert_eq!(plan.method.name(), "lstm+exact-orbit");
        let back: TrainConfig = serde_json::from_str(&serde_json::to_string(&k0).unwrap()).unwrap();
        assert_eq!(back, k0);

        assert_eq!(plan.validation_method, plan.method);
        let jitter = text.replace("first_step = 0", "first_step = 0\nrange_jitter = 1.5");
        let e = TrainConfig::from_toml(&jitter)
            .unwrap()
            .plan()
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("collection.range_jitter") && e.contains("1.5"),
            "{e}"
        );
        let validated = format!("{TINY}{VALIDATION}method = \"lstm+torok-k0\"\n");
        let plan = TrainConfig::from_toml(&validated).unwrap().plan().unwrap();
        assert_eq!(plan.method, Method::LSTM);
        assert_eq!(plan.validation_method.name(), "lstm+torok-k0");
        for (method, why) in [("deghat", "does not run the LSTM"), ("lstm+nope", "nope")] {
            let text = format!("{TINY}{VALIDATION}method = \"{method}\"\n");
            let e = TrainConfig::from_toml(&text)
                .unwrap()
                .plan()
                .unwrap_err()
                .to_string();
            assert!(e.contains("validation.method") && e.contains(why), "{e}");
        }

        for (from, to, field) in [
            ("zero-pad", "zero", "model.partial_windows"),
            ("exact-orbit", "exact", "collection.controller"),
        ] {
            let e = TrainConfig::from_toml(&text.replace(from, to))
                .unwrap()
                .plan()
                .unwrap_err()
                .to_string();
            assert!(e.contains(field) && e.contains(to), "{e}");
        }
    }

    #[test]
    fn schedule_values() {
        let c = TrainConfig::from_toml(TINY).unwrap();
        c.plan().unwrap();
        assert_eq!(c.truth_probability(0), 1.0);
        assert_eq!(c.truth_probability(1), 0.5);
        assert_eq!(c.truth_probability(2), 0.0);
        assert_eq!(c.truth_probability(3), 0.0);
        let lr: Vec<f64> = (0..4).map(|i| c.learning_rate(i)).collect();
        assert_eq!(lr[0], 1e-3);
        assert_eq!(lr[1], 1e-3);
        assert!((lr[2] - 3e-4).abs() < 1e-12);
        assert!((lr[3] - 1e-4).abs() < 1e-12);
    }

    #[test]
    fn errors_name_the_field() {
        let err = |text: String| match TrainConfig::from_toml(&text) {
            Err(e) => e.to_string(),
            Ok(c) => c.plan().unwrap_err().to_string(),
        };
        assert!(err(TINY.replace("hidden_size = 4", "hidden_size = 0")).contains("hidden_size"));
        assert!(err(TINY.replace("epochs = 1", "epochz = 1")).contains("epochz"));
        assert!(err(TINY.replace("\"circle\"", "\"spiral\"")).contains("families[0]"));
        assert!(err(TINY.replace("selection = \"last\"", "")).contains("validation"));
        assert!(err(TINY.replace("steps = 20", "steps = 3")).contains("collection.steps"));
        assert!(
            err(TINY.replace("learning_rate = 1e-3", "learning_rate = -1.0"))
                .contains("learning_rate")
        );
    }
}
