//! A method on a team: the fusion rule, and one team trial built from the
//! method's entries (one estimator per agent, or one shared filter, and
//! one controller per agent).
//!
//! A team method's name is `FUSION:METHOD`: `central:bearing-nav`,
//! `distributed:ekf+exact-orbit`. A method without a prefix is `alone`:
//! every agent runs the method's estimator on its own bearings, which on a
//! team of one is the single agent's method, bit for bit. The spacing rule
//! is the controller's ([`ControllerEntry::spacing`]): the exact orbit law
//! takes slots, Deghat's law becomes the ring law, the other laws ignore
//! the team.

use alloc::format;
use alloc::vec::Vec;

use super::built::{BuiltController, BuiltEstimator};
use super::entry::{ControllerEntry, EstimatorEntry};
use crate::episode::{Measurement, StepRecorder, drive};
use crate::error::{SimError, invalid};
use crate::fusion::{Central, Distributed, Each, FusedFilter, Intersecting, Refiltering};
use crate::metrics::TrialSummary;
use crate::models::Models;
use crate::scenario::Scenario;

/// How the agents of a team get their estimates (see
/// [`fusion`](crate::fusion)).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub enum Fusion {
    /// Each agent on its own bearings (any estimator).
    #[default]
    Alone,
    /// One filter fed every agent's bearing (perfect network).
    Central,
    /// Each agent's filter fed its own bearing and its neighbours' as they
    /// arrive over `[network]`.
    Distributed,
    /// Each agent's filter on its own bearings, fused with its neighbours'
    /// estimates as they arrive over `[network]` (covariance intersection).
    Ci,
}

impl Fusion {
    /// Every rule, in table order.
    pub const ALL: [Self; 4] = [Self::Alone, Self::Central, Self::Distributed, Self::Ci];

    /// The rule's name, the prefix of `FUSION:METHOD`.
    pub fn name(self) -> &'static str {
        match self {
            Self::Alone => "alone",
            Self::Central => "central",
            Self::Distributed => "distributed",
            Self::Ci => "ci",
        }
    }

    /// One line for help texts.
    pub fn about(self) -> &'static str {
        match self {
            Self::Alone => "each agent on its own bearings (the default; any estimator)",
            Self::Central => {
                "one filter fed every agent's bearing: the perfect-network bound (ekf, nh-ekf)"
            }
            Self::Distributed => {
                "each agent's filter fed its neighbours' bearings as they arrive, late ones re-filtered at their own step (ekf, nh-ekf)"
            }
            Self::Ci => {
                "each agent's filter on its own bearings, fused with its neighbours' estimates as they arrive by covariance intersection (ekf, nh-ekf)"
            }
        }
    }

    /// The rule called `name` (case-insensitive).
    pub fn parse(name: &str) -> Option<Self> {
        Self::ALL
            .into_iter()
            .find(|f| f.name().eq_ignore_ascii_case(name.trim()))
    }

    /// True for the rules that need a fused filter (every rule but
    /// `alone`).
    pub fn fuses(self) -> bool {
        self != Self::Alone
    }

    /// True for the rules that fuse several agents' bearings in one filter
    /// step (`central`, `distributed`): their tracks start triangulated,
    /// so their filters take the team's bearing floor.
    pub fn fuses_bearings(self) -> bool {
        matches!(self, Self::Central | Self::Distributed)
    }

    /// True for the rules that need messages from the other agents.
    pub fn needs_network(self) -> bool {
        matches!(self, Self::Distributed | Self::Ci)
    }
}

/// The estimator of `estimator` as a fused filter, or an error naming the
/// method.
fn fused(
    built: BuiltEstimator<'_>,
    estimator: &'static EstimatorEntry,
    method: &str,
) -> Result<FusedFilter, SimError> {
    built.into_fused().ok_or_else(|| {
        invalid(
            format!("method {method}"),
            format!(
                "the {} estimator cannot fuse a team's bearings or estimates; central, distributed and ci fusion take ekf or nh-ekf",
                estimator.name
            ),
        )
    })
}

/// Checks that method `name` (its parts given) can run `scenario`'s team.
pub(crate) fn check_team(
    scenario: &Scenario,
    models: &Models,
    name: &str,
    fusion: Fusion,
    estimator: &'static EstimatorEntry,
    controller: &'static ControllerEntry,
) -> Result<(), SimError> {
    if fusion.fuses() {
        let built = (estimator.build)(&super::Setup::for_estimator(scenario, models, estimator))?;
        if !built.is_tracker() {
            fused(built, estimator, name)?;
        } else if fusion != Fusion::Central {
            return Err(invalid(
                format!("method {name}"),
                "a tracker runs alone or central (one tracker fed every agent's scan); distributed tracking is not built yet",
            ));
        }
        if scenario.sensor.latency_steps > 0 {
            return Err(invalid(
                "sensor.latency_steps",
                format!(
                    "method {name}: central and distributed fusion take bearings without sensor latency \
                     (the network's latency_steps models late links); got {}",
                    scenario.sensor.latency_steps
                ),
            ));
        }
    }
    let team = &scenario.team;
    let silent = scenario.network.topology == crate::network::Topology::None;
    if team.is_team() && silent && (controller.spacing || fusion.needs_network()) {
        let why = if fusion.needs_network() {
            format!("{} fusion needs the neighbours' messages", fusion.name())
        } else {
            format!(
                "the {} law's spacing rule needs the position of the agent ahead",
                controller.name
            )
        };
        return Err(invalid(
            "network.topology",
            format!(
                "\"none\" leaves every agent of the team without a route to the others, and method {name}: {why}"
            ),
        ));
    }
    Ok(())
}

/// What one team trial needs.
pub(crate) struct TeamTrial<'a, R: ?Sized> {
    pub scenario: &'a Scenario,
    pub models: &'a Models,
    pub index: usize,
    pub name: &'a str,
    pub fusion: Fusion,
    pub estimator: &'static EstimatorEntry,
    pub controller: &'static ControllerEntry,
    pub control: &'a mut dyn FnMut(&Measurement) -> Option<bn_estimators::Estimate>,
    pub recorder: &'a mut R,
}

impl<R: StepRecorder + ?Sized> TeamTrial<'_, R> {
    /// Builds every agent's estimator (or the shared filter) and
    /// controller, then runs the trial through the episode loop.
    pub fn run(self) -> Result<TrialSummary, SimError> {
        let (scenario, models) = (self.scenario, self.models);
        let n = scenario.team.agents.max(1);
        let build = |a: usize| {
            (self.estimator.build)(
                &super::Setup::for_estimator(scenario, models, self.estimator)
                    .with_trial(self.index)
                    .with_agent(a)
                    .with_fused(self.fusion.fuses_bearings()),
            )
        };
        let mut controllers: Vec<BuiltController> = (0..n)
            .map(|a| {
                (self.controller.build)(
                    &super::Setup::for_controller(scenario, models, self.controller).with_agent(a),
                )
            })
            .collect::<Result<_, _>>()?;
        let mut controllers = Each(&mut controllers[..]);
        let (index, control, recorder) = (self.index, self.control, self.recorder);
        match self.fusion {
            Fusion::Alone => {
                let mut estimators: Vec<BuiltEstimator<'_>> =
                    (0..n).map(build).collect::<Result<_, _>>()?;
                drive(
                    scenario,
                    index,
                    &mut Each(&mut estimators[..]),
                    &mut controllers,
                    control,
                    recorder,
                )
            }
            Fusion::Central => {
                let built = build(0)?;
                if built.is_tracker()
                    && let Some(tracker) = built.into_tracker()
                {
                    return drive(
                        scenario,
                        index,
                        &mut crate::tracker::CentralTracker(tracker),
                        &mut controllers,
                        control,
                        recorder,
                    );
                }
                let filter = fused(build(0)?, self.estimator, self.name)?;
                drive(
                    scenario,
                    index,
                    &mut Central(filter),
                    &mut controllers,
                    control,
                    recorder,
                )
            }
            Fusion::Distributed => {
                let latency = scenario.network.latency_steps;
                let filters: Vec<Refiltering> = (0..n)
                    .map(|a| {
                        Ok(Refiltering::new(
                            fused(build(a)?, self.estimator, self.name)?,
                            latency,
                        ))
                    })
                    .collect::<Result<_, SimError>>()?;
                drive(
                    scenario,
                    index,
                    &mut Distributed(filters),
                    &mut controllers,
                    control,
                    recorder,
                )
            }
            Fusion::Ci => {
                let filters: Vec<FusedFilter> = (0..n)
                    .map(|a| fused(build(a)?, self.estimator, self.name))
                    .collect::<Result<_, SimError>>()?;
                drive(
                    scenario,
                    index,
                    &mut Intersecting::new(filters, scenario.network.latency_steps),
                    &mut controllers,
                    control,
                    recorder,
                )
            }
        }
    }
}
