//! [`Method`]: an estimator paired with a controller, as registry entries.
//!
//! Reading a method's name is the registry's (`Method`'s `FromStr`,
//! `Deserialize` and [`Method::parse_list`] are in [`super::registry`]).

use alloc::borrow::Cow;
use alloc::format;
use alloc::string::String;
use core::fmt;
use core::hash::{Hash, Hasher};

use serde::{Serialize, Serializer};

use super::built::{BuiltController, BuiltEstimator, PairVisitor};
use super::builtin;
use super::entry::{ControllerEntry, EstimatorEntry, MethodAlias, Rgb, Setup};
use super::filters;
use super::team::Fusion;
use crate::episode::{Mixing, StepRecorder, run_episode, run_episode_mixed};
use crate::error::SimError;
use crate::estimator::TrialEstimator;
use crate::metrics::TrialSummary;
use crate::models::Models;
use crate::scenario::Scenario;

/// An estimator + controller pair, with the fusion rule it runs a team by
/// ([`Fusion::Alone`] unless named `FUSION:METHOD`).
#[derive(Clone, Copy)]
pub struct Method {
    estimator: &'static EstimatorEntry,
    controller: &'static ControllerEntry,
    fusion: Fusion,
}

impl Method {
    /// The paper's method: the windowed LSTM with the paper's controller.
    pub const LSTM: Self = Self::new(&builtin::LSTM, &builtin::TOROK_CONTROLLER);
    /// Deghat 2014: estimator and controller.
    pub const DEGHAT: Self = Self::new(&builtin::DEGHAT, &builtin::DEGHAT_CONTROLLER);
    /// Sui 2024: estimator with the Sui-T-PI controller of the code lineage.
    pub const SUI: Self = Self::new(&builtin::SUI, &builtin::SUI_T_PI_CONTROLLER);
    /// Sui's estimator with the plain proportional controller.
    pub const SUI_PLAIN: Self = Self::new(&builtin::SUI, &builtin::SUI_P_CONTROLLER);
    /// Ground truth through the LSTM method's controller, held at `p̂_T(0)`
    /// for `[estimators.oracle] hold_steps` steps (default `warmup_steps`,
    /// like the LSTM).
    pub const ORACLE: Self = Self::new(&builtin::ORACLE, &builtin::TOROK_CONTROLLER);

    /// The extended Kalman filter with the paper's law from step 0.
    pub const EKF: Self = Self::new(&filters::EKF, &builtin::TOROK_K0_CONTROLLER);
    /// The unscented Kalman filter with the paper's law from step 0.
    pub const UKF: Self = Self::new(&filters::UKF, &builtin::TOROK_K0_CONTROLLER);
    /// The particle filter with the paper's law from step 0.
    pub const PF: Self = Self::new(&filters::PF, &builtin::TOROK_K0_CONTROLLER);
    /// The modified-polar EKF with the paper's law from step 0.
    pub const MP_EKF: Self = Self::new(&filters::MP_EKF, &builtin::TOROK_K0_CONTROLLER);
    /// The pseudo-linear KF with the paper's law from step 0.
    pub const PLKF: Self = Self::new(&filters::PLKF, &builtin::TOROK_K0_CONTROLLER);
    /// The bias-compensated pseudo-linear KF with the paper's law from step 0.
    pub const BC_PLKF: Self = Self::new(&filters::BC_PLKF, &builtin::TOROK_K0_CONTROLLER);
    /// The IMM with the paper's law from step 0.
    pub const IMM: Self = Self::new(&filters::IMM, &builtin::TOROK_K0_CONTROLLER);

    /// The Bayesian filters, each with the paper's law from step 0.
    pub const FILTERS: [Self; 7] = [
        Self::EKF,
        Self::MP_EKF,
        Self::UKF,
        Self::PF,
        Self::PLKF,
        Self::BC_PLKF,
        Self::IMM,
    ];

    /// The project's named methods, in table order.
    pub const ALL: [Self; 5] = [
        Self::LSTM,
        Self::DEGHAT,
        Self::SUI,
        Self::SUI_PLAIN,
        Self::ORACLE,
    ];

    /// The pair `estimator + controller`.
    pub const fn new(
        estimator: &'static EstimatorEntry,
        controller: &'static ControllerEntry,
    ) -> Self {
        Self {
            estimator,
            controller,
            fusion: Fusion::Alone,
        }
    }

    /// The same pair under fusion rule `fusion` (a team's `FUSION:METHOD`).
    pub const fn with_fusion(self, fusion: Fusion) -> Self {
        Self { fusion, ..self }
    }

    /// The fusion rule.
    pub fn fusion(self) -> Fusion {
        self.fusion
    }

    /// The estimator's registry entry.
    pub fn estimator(self) -> &'static EstimatorEntry {
        self.estimator
    }

    /// The controller's registry entry.
    pub fn controller(self) -> &'static ControllerEntry {
        self.controller
    }

    fn alias(self) -> Option<&'static MethodAlias> {
        builtin::ALIASES
            .iter()
            .copied()
            .find(|a| a.estimator == self.estimator.name && a.controller == self.controller.name)
    }

    fn is_own_pair(self) -> bool {
        self.estimator.controller == self.controller.name
    }

    /// True when both halves are the very same registry entries as
    /// `other`'s (equality compares names only).
    pub fn is(self, other: Self) -> bool {
        core::ptr::eq(self.estimator, other.estimator)
            && core::ptr::eq(self.controller, other.controller)
            && self.fusion == other.fusion
    }

    /// True if the method needs [`Models::lstm`].
    pub fn needs_lstm(self) -> bool {
        self.estimator.needs_weights
    }

    /// The name used on the command line and in outputs: the estimator's
    /// name with its own controller, a named pair's name, else
    /// `ESTIMATOR+CONTROLLER`; prefixed by `FUSION:` for a fusion rule
    /// other than `alone`.
    pub fn name(self) -> Cow<'static, str> {
        let pair = self.pair_name();
        match self.fusion {
            Fusion::Alone => pair,
            f => Cow::Owned(format!("{}:{pair}", f.name())),
        }
    }

    fn pair_name(self) -> Cow<'static, str> {
        let named = if self.is_own_pair() {
            Some(self.estimator.name)
        } else {
            self.alias().map(|a| a.name)
        };
        owned_or(named, || {
            format!("{}+{}", self.estimator.name, self.controller.name)
        })
    }

    /// A label for tables.
    pub fn label(self) -> Cow<'static, str> {
        let pair = self.pair_label();
        match self.fusion {
            Fusion::Alone => pair,
            f => Cow::Owned(format!("{}: {pair}", f.name())),
        }
    }

    fn pair_label(self) -> Cow<'static, str> {
        let named = if self.is_own_pair() {
            Some(self.estimator.label)
        } else {
            self.alias().map(|a| a.label)
        };
        owned_or(named, || {
            format!("{} + {}", self.estimator.name, self.controller.label)
        })
    }

    /// The colour in figures and MCAP scenes (a named pair's own, else the
    /// estimator's).
    pub fn colour(self) -> Rgb {
        match (self.is_own_pair(), self.alias()) {
            (false, Some(a)) => a.colour,
            _ => self.estimator.colour,
        }
    }

    /// The method's estimator for one trial, built from the scenario's
    /// `[estimators.NAME]` table.
    pub fn build_estimator<'a>(
        self,
        scenario: &'a Scenario,
        models: &'a Models,
    ) -> Result<BuiltEstimator<'a>, SimError> {
        self.build_estimator_for(scenario, models, 0)
    }

    /// The method's estimator for trial `index` (an estimator with its own
    /// random stream seeds it from the scenario's seed and `index`).
    pub fn build_estimator_for<'a>(
        self,
        scenario: &'a Scenario,
        models: &'a Models,
        index: usize,
    ) -> Result<BuiltEstimator<'a>, SimError> {
        (self.estimator.build)(
            &Setup::for_estimator(scenario, models, self.estimator).with_trial(index),
        )
    }

    /// The method's controller for one trial, built from the scenario's
    /// `[controllers.NAME]` table.
    pub fn build_controller(
        self,
        scenario: &Scenario,
        models: &Models,
    ) -> Result<BuiltController, SimError> {
        (self.controller.build)(&Setup::for_controller(scenario, models, self.controller))
    }

    /// Builds the estimator and controller once, so that bad parameters or
    /// missing weights fail before any trial runs.
    pub fn check(self, scenario: &Scenario, models: &Models) -> Result<(), SimError> {
        self.build_estimator(scenario, models)?;
        self.build_controller(scenario, models)?;
        super::team::check_team(
            scenario,
            models,
            &self.name(),
            self.fusion,
            self.estimator,
            self.controller,
        )
    }

    /// True when trials of `scenario` run on the team path: a team of two
    /// or more, or a fusion rule (a fused filter even for one agent).
    pub fn runs_as_team(self, scenario: &Scenario) -> bool {
        scenario.team.is_team() || self.fusion.fuses()
    }

    /// Runs trial `index` of `scenario` with this method, feeding every step
    /// to `recorder`. `models` supplies the LSTM weights.
    pub fn run_trial<R: StepRecorder + ?Sized>(
        self,
        scenario: &Scenario,
        models: &Models,
        index: usize,
        recorder: &mut R,
    ) -> Result<TrialSummary, SimError> {
        self.run_trial_mixed(scenario, models, index, None, recorder)
    }

    /// [`run_trial`](Self::run_trial) where, with `truth_probability =
    /// Some(s)`, the controller acts on the ground truth with probability
    /// `s` at each step (the training schedule's mixing, see
    /// [`run_episode_mixed`]).
    pub fn run_trial_mixed<R: StepRecorder + ?Sized>(
        self,
        scenario: &Scenario,
        models: &Models,
        index: usize,
        truth_probability: Option<f64>,
        recorder: &mut R,
    ) -> Result<TrialSummary, SimError> {
        if self.runs_as_team(scenario) {
            let mut mixing = truth_probability.map(|s| Mixing::new(scenario, index, s));
            let mut control = |m: &crate::estimator::Measurement| {
                mixing
                    .as_mut()
                    .and_then(|mix| mix.use_truth().then_some(m.truth))
            };
            return super::team::TeamTrial {
                scenario,
                models,
                index,
                name: &self.name(),
                fusion: self.fusion,
                estimator: self.estimator,
                controller: self.controller,
                control: &mut control,
                recorder,
            }
            .run();
        }
        let mut estimator = self.build_estimator_for(scenario, models, index)?;
        let mut controller = self.build_controller(scenario, models)?;
        estimator.visit_pair(
            &mut controller,
            Episode {
                scenario,
                index,
                truth_probability,
                recorder,
            },
        )
    }
}

/// One trial's episode as a [`PairVisitor`], so that each built-in pair
/// runs its own monomorphic loop.
struct Episode<'a, R: ?Sized> {
    scenario: &'a Scenario,
    index: usize,
    truth_probability: Option<f64>,
    recorder: &'a mut R,
}

impl<R: StepRecorder + ?Sized> PairVisitor for Episode<'_, R> {
    type Output = Result<TrialSummary, SimError>;

    fn visit<E, C>(self, estimator: &mut E, controller: &mut C) -> Self::Output
    where
        E: TrialEstimator + ?Sized,
        C: bn_control::Controller + ?Sized,
    {
        let (scenario, index, recorder) = (self.scenario, self.index, self.recorder);
        match self.truth_probability {
            None => run_episode(scenario, index, estimator, controller, recorder),
            Some(s) => run_episode_mixed(scenario, index, estimator, controller, s, recorder),
        }
    }
}

impl PartialEq for Method {
    fn eq(&self, other: &Self) -> bool {
        self.estimator.name == other.estimator.name
            && self.controller.name == other.controller.name
            && self.fusion == other.fusion
    }
}

impl Eq for Method {}

impl Hash for Method {
    fn hash<H: Hasher>(&self, state: &mut H) {
        self.estimator.name.hash(state);
        self.controller.name.hash(state);
        self.fusion.hash(state);
    }
}

impl fmt::Debug for Method {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "Method({})", self.name())
    }
}

impl fmt::Display for Method {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.name())
    }
}

impl Serialize for Method {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(&self.name())
    }
}

/// `Cow` for a name that is static for named methods.
fn owned_or(name: Option<&'static str>, f: impl FnOnce() -> String) -> Cow<'static, str> {
    match name {
        Some(n) => Cow::Borrowed(n),
        None => Cow::Owned(f()),
    }
}
