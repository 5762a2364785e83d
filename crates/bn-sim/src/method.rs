//! The methods a scenario can evaluate: each is an estimator paired with the
//! controller it was published with.

use core::fmt;
use core::str::FromStr;

use bn_control::{Controller, DeghatController, SuiController, SuiVariant, TorokController};
use bn_estimators::{Deghat, Estimator, Oracle, Sui, WindowedLstm};
use serde::{Deserialize, Serialize};

use crate::episode::{StepRecorder, run_episode, run_episode_mixed};
use crate::error::SimError;
use crate::metrics::TrialSummary;
use crate::models::Models;
use crate::scenario::Scenario;

/// An estimator + controller pair.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Method {
    /// Deghat 2014 estimator with Deghat's controller (spec §1).
    Deghat,
    /// Sui 2024 estimator with the Sui-T-PI controller of the code lineage (spec §2).
    Sui,
    /// Sui 2024 estimator with the plain proportional controller (sensitivity check).
    SuiPlain,
    /// Ground truth through the LSTM method's controller, held at `p̂_T(0)`
    /// for the first `warmup_steps` steps like the LSTM: the floor of the
    /// paper's method.
    Oracle,
    /// The paper's method: the windowed LSTM estimator (weights from
    /// [`Models::lstm`]) with the paper's controller (spec §3).
    Lstm,
}

impl Method {
    /// Every method, in table order.
    pub const ALL: [Self; 5] = [
        Self::Lstm,
        Self::Deghat,
        Self::Sui,
        Self::SuiPlain,
        Self::Oracle,
    ];

    /// True if the method needs [`Models::lstm`].
    pub fn needs_lstm(self) -> bool {
        self == Self::Lstm
    }

    /// The name used on the command line and in outputs.
    pub fn name(self) -> &'static str {
        match self {
            Self::Deghat => "deghat",
            Self::Sui => "sui",
            Self::SuiPlain => "sui-plain",
            Self::Oracle => "oracle",
            Self::Lstm => "lstm",
        }
    }

    /// A label for tables.
    pub fn label(self) -> &'static str {
        match self {
            Self::Deghat => "Deghat 2014",
            Self::Sui => "Sui 2024 (T-PI)",
            Self::SuiPlain => "Sui 2024 (plain P)",
            Self::Oracle => "Oracle + LSTM ctrl",
            Self::Lstm => "LSTM (Torok et al.)",
        }
    }

    /// Parses a comma-separated list such as `deghat,sui`.
    pub fn parse_list(list: &str) -> Result<Vec<Self>, SimError> {
        let mut methods = Vec::new();
        for name in list.split(',').map(str::trim).filter(|s| !s.is_empty()) {
            let m: Self = name.parse()?;
            if !methods.contains(&m) {
                methods.push(m);
            }
        }
        if methods.is_empty() {
            return Err(SimError::NoMethods);
        }
        Ok(methods)
    }

    /// Runs trial `index` of `scenario` with this method, feeding every step
    /// to `recorder`. `models` supplies the LSTM weights for
    /// [`Method::Lstm`].
    pub fn run_trial<R: StepRecorder>(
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
    pub fn run_trial_mixed<R: StepRecorder>(
        self,
        scenario: &Scenario,
        models: &Models,
        index: usize,
        truth_probability: Option<f64>,
        recorder: &mut R,
    ) -> Result<TrialSummary, SimError> {
        let dt = scenario.dt as f32;
        let p_hat0 = scenario.initial_estimate();
        let gains = scenario.gains();
        let sui = &scenario.sui;
        let summary = match self {
            Self::Deghat => drive(
                scenario,
                index,
                truth_probability,
                &mut Deghat::new(scenario.deghat.gain as f32, dt, p_hat0)?,
                &mut DeghatController::new(gains)?,
                recorder,
            ),
            Self::Sui | Self::SuiPlain => {
                let variant = if self == Self::Sui {
                    SuiVariant::TangentialPi
                } else {
                    SuiVariant::PlainP
                };
                drive(
                    scenario,
                    index,
                    truth_probability,
                    &mut Sui::new(
                        sui.position_gain as f32,
                        sui.velocity_gain as f32,
                        dt,
                        p_hat0,
                    )?,
                    &mut SuiController::new(gains, variant, dt, sui.integral_rate as f32)?,
                    recorder,
                )
            }
            Self::Oracle => drive(
                scenario,
                index,
                truth_probability,
                &mut Oracle::new(scenario.warmup_steps, p_hat0)?,
                &mut TorokController::new(gains, scenario.warmup_steps)?,
                recorder,
            ),
            Self::Lstm => {
                let loaded = models.check_lstm(scenario)?;
                let c = &loaded.config;
                let buffer =
                    vec![
                        0.0f32;
                        WindowedLstm::<&[f32], Vec<f32>>::buffer_len(c.hidden_size, c.horizon)
                    ];
                drive(
                    scenario,
                    index,
                    truth_probability,
                    &mut WindowedLstm::new(loaded.model.view(), *c, buffer, p_hat0)?,
                    &mut TorokController::new(gains, scenario.warmup_steps)?,
                    recorder,
                )
            }
        };
        Ok(summary)
    }
}

/// One episode, mixed or not (generic, so the hot loop stays monomorphic).
fn drive<E, C, R>(
    scenario: &Scenario,
    index: usize,
    truth_probability: Option<f64>,
    estimator: &mut E,
    controller: &mut C,
    recorder: &mut R,
) -> TrialSummary
where
    E: Estimator + ?Sized,
    C: Controller + ?Sized,
    R: StepRecorder + ?Sized,
{
    match truth_probability {
        None => run_episode(scenario, index, estimator, controller, recorder),
        Some(s) => run_episode_mixed(scenario, index, estimator, controller, s, recorder),
    }
}

impl fmt::Display for Method {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for Method {
    type Err = SimError;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Self::ALL
            .into_iter()
            .find(|m| m.name().eq_ignore_ascii_case(s))
            .ok_or_else(|| SimError::UnknownMethod {
                name: s.into(),
                known: Self::ALL.map(Self::name).join(", "),
            })
    }
}
