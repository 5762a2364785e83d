//! How a team's agents get their estimates: the fusion rules, and the
//! per-agent holders the episode loop steps.
//!
//! | rule | what each agent estimates from | type |
//! |---|---|---|
//! | `alone` | its own bearings, with its own estimator (any of the registry) | [`Each`] (a team of one: [`One`]) |
//! | `central` | every agent's bearing of every step, in one shared filter: the bound for a perfect network | [`Central`] |
//! | `distributed` | its own bearing and the neighbours' as they arrive over the network, late ones taken at their own step by re-filtering, in its own filter | [`Distributed`] |
//! | `ci` | its own bearings in its own filter, fused with the neighbours' estimates (mean and covariance) as they arrive, by covariance intersection | [`Intersecting`] |
//!
//! A fused filter ([`FusedEstimator`]: the CV EKF and the nonholonomic EKF)
//! corrects with the bearings of a step in agent order, so with a perfect
//! network (`topology = "all"`, no loss, no latency) every distributed
//! agent's filter sees what the central one sees, in the same order, and
//! they agree bit for bit.

use alloc::vec::Vec;

use bn_control::Controller;
use bn_estimators::filter::{EstimateFusion, FusedEstimator, TeamBearing};
use bn_estimators::{Estimate, EstimatorError};

use crate::estimator::{Measurement, TrialEstimator};
use crate::network::Network;
use crate::team::MAX_AGENTS;

/// One estimator or controller: the single agent's (a team of one).
pub struct One<'a, T: ?Sized>(pub &'a mut T);

/// One estimator or controller per agent, in agent order.
pub struct Each<'a, T>(pub &'a mut [T]);

/// A team's estimation at one step, as the episode loop runs it.
pub trait TeamEstimator {
    /// A team of one's estimate (agent 0 alone).
    fn estimate_one(&mut self, m: &Measurement) -> Result<Estimate, EstimatorError>;

    /// Every agent's estimate at step `k` from the team's measurements
    /// `ms` (agent order) and what the network delivered: `out[a]` for
    /// agent `a`.
    fn estimate_team(
        &mut self,
        ms: &[Measurement],
        network: Option<&Network>,
        k: usize,
        out: &mut [Result<Estimate, EstimatorError>],
    );

    /// Track re-initialisations so far, over every agent's estimator.
    fn reinitialisations(&self) -> u32 {
        0
    }

    /// Every agent's estimate from the team's measurements and each
    /// agent's unlabelled scan (scenarios with scans): trackers read the
    /// scans, single-target estimators target 0's labelled bearing (the
    /// default: [`estimate_team`](Self::estimate_team)).
    fn estimate_scans(
        &mut self,
        ms: &[Measurement],
        scans: &[bn_estimators::tracker::Scan],
        network: Option<&Network>,
        k: usize,
        out: &mut [Result<Estimate, EstimatorError>],
    ) {
        let _ = scans;
        self.estimate_team(ms, network, k, out);
    }

    /// Agent `agent`'s confirmed tracks into `out` (true), or false when
    /// its estimator tracks one target (its estimate is its one track).
    fn tracks(&self, agent: usize, out: &mut Vec<crate::estimator::TrackView>) -> bool {
        let _ = (agent, out);
        false
    }
}

impl<E: TrialEstimator + ?Sized> TeamEstimator for One<'_, E> {
    #[inline(always)]
    fn estimate_one(&mut self, m: &Measurement) -> Result<Estimate, EstimatorError> {
        self.0.estimate(m)
    }

    fn estimate_team(
        &mut self,
        ms: &[Measurement],
        _network: Option<&Network>,
        _k: usize,
        out: &mut [Result<Estimate, EstimatorError>],
    ) {
        out[0] = self.0.estimate(&ms[0]);
    }

    fn reinitialisations(&self) -> u32 {
        self.0.reinitialisations()
    }

    fn estimate_scans(
        &mut self,
        ms: &[Measurement],
        scans: &[bn_estimators::tracker::Scan],
        _network: Option<&Network>,
        _k: usize,
        out: &mut [Result<Estimate, EstimatorError>],
    ) {
        out[0] = self.0.estimate_scan(&ms[0], &scans[0]);
    }

    fn tracks(&self, _agent: usize, out: &mut Vec<crate::estimator::TrackView>) -> bool {
        self.0.tracks(out)
    }
}

impl<E: TrialEstimator> TeamEstimator for Each<'_, E> {
    #[inline(always)]
    fn estimate_one(&mut self, m: &Measurement) -> Result<Estimate, EstimatorError> {
        self.0[0].estimate(m)
    }

    fn estimate_team(
        &mut self,
        ms: &[Measurement],
        _network: Option<&Network>,
        _k: usize,
        out: &mut [Result<Estimate, EstimatorError>],
    ) {
        for ((e, m), o) in self.0.iter_mut().zip(ms).zip(out) {
            *o = e.estimate(m);
        }
    }

    fn reinitialisations(&self) -> u32 {
        self.0
            .iter()
            .map(|e| e.reinitialisations())
            .fold(0, u32::saturating_add)
    }

    fn estimate_scans(
        &mut self,
        ms: &[Measurement],
        scans: &[bn_estimators::tracker::Scan],
        _network: Option<&Network>,
        _k: usize,
        out: &mut [Result<Estimate, EstimatorError>],
    ) {
        for (((e, m), s), o) in self.0.iter_mut().zip(ms).zip(scans).zip(out) {
            *o = e.estimate_scan(m, s);
        }
    }

    fn tracks(&self, agent: usize, out: &mut Vec<crate::estimator::TrackView>) -> bool {
        self.0[agent].tracks(out)
    }
}

/// A fused filter as the team loop holds it (by value, so that the
/// distributed rule can keep a copy to re-filter from).
#[derive(Debug, Clone)]
#[allow(
    clippy::large_enum_variant,
    reason = "one or two per agent and trial, held by value to be cloned cheaply"
)]
pub enum FusedFilter {
    /// The constant-velocity EKF.
    Ekf(bn_estimators::filter::Ekf),
    /// The nonholonomic EKF.
    Nonholonomic(bn_estimators::filter::NonholonomicEkf),
}

impl FusedFilter {
    /// One fused step ([`FusedEstimator::step_fused`]).
    pub fn step_fused(
        &mut self,
        bearings: &[TeamBearing],
        own_position: &bn_estimators::math::Vec2,
    ) -> Result<Estimate, EstimatorError> {
        match self {
            Self::Ekf(f) => f.step_fused(bearings, own_position),
            Self::Nonholonomic(f) => f.step_fused(bearings, own_position),
        }
    }

    /// The posterior seen from `position` ([`FusedEstimator::estimate_from`]).
    pub fn estimate_from(&self, position: &bn_estimators::math::Vec2) -> Estimate {
        match self {
            Self::Ekf(f) => f.estimate_from(position),
            Self::Nonholonomic(f) => f.estimate_from(position),
        }
    }

    /// The posterior as the `ci` rule sends it ([`EstimateFusion::shared`]).
    pub fn shared(&self) -> SharedEstimate {
        match self {
            Self::Ekf(f) => SharedEstimate::Ekf(f.shared()),
            Self::Nonholonomic(f) => SharedEstimate::Nonholonomic(f.shared()),
        }
    }

    /// Fuses a neighbour's estimate of `lag_steps` ago by covariance
    /// intersection ([`EstimateFusion::fuse_shared`]); the weight `ω` of
    /// this filter's own estimate. Another filter's kind is an error.
    pub fn fuse_shared(
        &mut self,
        other: &SharedEstimate,
        lag_steps: u32,
    ) -> Result<bn_estimators::math::Real, EstimatorError> {
        match (self, other) {
            (Self::Ekf(f), SharedEstimate::Ekf(e)) => f.fuse_shared(e, lag_steps),
            (Self::Nonholonomic(f), SharedEstimate::Nonholonomic(e)) => f.fuse_shared(e, lag_steps),
            _ => Err(EstimatorError::NumericalFailure(
                "shared estimate of another filter kind",
            )),
        }
    }
}

/// A filter's posterior as the `ci` rule shares it: mean and covariance.
#[derive(Debug, Clone, Copy, PartialEq)]
#[allow(
    clippy::large_enum_variant,
    reason = "a few per agent and trial, in a ring allocated once"
)]
pub enum SharedEstimate {
    /// The CV EKF's `[p, v]` and its covariance.
    Ekf((bn_estimators::filter::State, bn_estimators::filter::Matrix)),
    /// The nonholonomic EKF's seven states and their covariance.
    Nonholonomic(
        (
            bn_estimators::filter::NhState,
            bn_estimators::filter::NhMatrix,
        ),
    ),
}

/// The `central` rule: one filter fed every agent's bearing at every step.
pub struct Central(pub FusedFilter);

/// The bearing agent `m` measured at this step, as a fused filter takes it.
fn own_bearing(m: &Measurement) -> TeamBearing {
    TeamBearing::new(m.observation.bearing, m.observation.agent_position, 0)
}

impl TeamEstimator for Central {
    fn estimate_one(&mut self, m: &Measurement) -> Result<Estimate, EstimatorError> {
        self.0
            .step_fused(&[own_bearing(m)], &m.observation.agent_position)
    }

    fn estimate_team(
        &mut self,
        ms: &[Measurement],
        _network: Option<&Network>,
        _k: usize,
        out: &mut [Result<Estimate, EstimatorError>],
    ) {
        let mut bearings = [own_bearing(&ms[0]); MAX_AGENTS];
        for (b, m) in bearings.iter_mut().zip(ms) {
            *b = own_bearing(m);
        }
        let own = &ms[0].observation.agent_position;
        match self.0.step_fused(&bearings[..ms.len()], own) {
            Ok(_) => {
                for (o, m) in out.iter_mut().zip(ms) {
                    *o = if bn_estimators::math::is_finite(&m.observation.agent_position) {
                        Ok(self.0.estimate_from(&m.observation.agent_position))
                    } else {
                        Err(EstimatorError::NonFiniteObservation("agent position"))
                    };
                }
            }
            Err(e) => out.iter_mut().for_each(|o| *o = Err(e)),
        }
    }
}

/// One agent's filter under the `distributed` rule, re-filtering for late
/// bearings: `settled` has taken every step up to `k − L − 1` with every
/// bearing that will ever reach this agent for it (`L` the network's
/// latency); at step `k` the neighbours' bearings of step `k − L` arrive,
/// `settled` takes that step with them, and a copy of it replays the
/// agent's own bearings of the `L` steps since to give the estimate at
/// `k`. Each bearing is used at the step it was taken, so nothing is
/// retrodicted, and with no latency it is the one filter step.
#[derive(Debug, Clone)]
pub struct Refiltering {
    settled: FusedFilter,
    /// The agent's own bearings of the last `L + 1` steps, by step.
    own: Vec<TeamBearing>,
}

impl Refiltering {
    /// Agent filter `filter` for a network latency of `latency` steps.
    pub fn new(filter: FusedFilter, latency: u32) -> Self {
        let blank = TeamBearing::new(
            bn_estimators::math::Vec2::zeros(),
            bn_estimators::math::Vec2::zeros(),
            0,
        );
        Self {
            settled: filter,
            own: alloc::vec![blank; latency as usize + 1],
        }
    }
}

/// The `distributed` rule: each agent's own filter, fed its own bearing and
/// every neighbour's that reached it, each at the step it was taken
/// ([`Refiltering`]), in agent order.
pub struct Distributed(pub Vec<Refiltering>);

impl TeamEstimator for Distributed {
    fn estimate_one(&mut self, m: &Measurement) -> Result<Estimate, EstimatorError> {
        self.0[0]
            .settled
            .step_fused(&[own_bearing(m)], &m.observation.agent_position)
    }

    fn estimate_team(
        &mut self,
        ms: &[Measurement],
        network: Option<&Network>,
        k: usize,
        out: &mut [Result<Estimate, EstimatorError>],
    ) {
        let n = ms.len();
        for (a, (agent, o)) in self.0.iter_mut().zip(out.iter_mut()).enumerate() {
            let ring = agent.own.len();
            let latency = ring - 1;
            agent.own[k % ring] = own_bearing(&ms[a]);
            // The step whose bearings are complete now.
            let settled_step = k.checked_sub(latency);
            let mut result = Err(EstimatorError::NonFiniteObservation("no step yet"));
            if let Some(s) = settled_step {
                let mut bearings = [agent.own[s % ring]; MAX_AGENTS];
                let mut used = 0;
                for j in 0..n {
                    let b = if j == a {
                        Some(agent.own[s % ring])
                    } else {
                        network
                            .and_then(|net| net.arrived(k, j, a))
                            .map(|msg| TeamBearing::new(msg.bearing, msg.position, 0))
                    };
                    if let Some(b) = b {
                        bearings[used] = b;
                        used += 1;
                    }
                }
                let own = agent.own[s % ring].agent_position;
                result = agent.settled.step_fused(&bearings[..used], &own);
            }
            if latency > 0 {
                let mut replay = agent.settled.clone();
                let first = settled_step.map_or(0, |s| s + 1);
                for j in first..=k {
                    let b = agent.own[j % ring];
                    result = replay.step_fused(&[b], &b.agent_position);
                }
            }
            *o = result;
        }
    }
}

/// The `ci` rule: each agent's own filter on its own bearings, fused with
/// every neighbour's estimate (mean and covariance) that reached it by
/// covariance intersection ([`intersect`](bn_estimators::filter::intersection::intersect)).
///
/// At step `k` every agent first takes its own bearing; the posteriors
/// after that step are what the agents send (kept in a ring of the last
/// `L + 1` steps, `L` the network's latency). Then each agent fuses, in
/// agent order, the estimate of every neighbour whose message of step
/// `k − L` reached it, predicted `L` steps forward by its own motion model.
/// Covariance intersection is consistent whatever the unknown correlation
/// between two agents' errors (their earlier exchanges, the common target),
/// so an agent may fuse the same neighbour again and again without growing
/// overconfident; it is not the centralised filter's optimum.
pub struct Intersecting {
    filters: Vec<FusedFilter>,
    /// `sent[(k % (L + 1)) · N + a]`: agent `a`'s posterior after its own
    /// bearing of step `k`.
    sent: Vec<SharedEstimate>,
    latency: u32,
}

impl Intersecting {
    /// The rule over the agents' `filters` for a network latency of
    /// `latency` steps (every buffer is allocated here, none in a step).
    pub fn new(filters: Vec<FusedFilter>, latency: u32) -> Self {
        let slots = filters.len() * (latency as usize + 1);
        let sent = filters
            .first()
            .map_or_else(Vec::new, |f| alloc::vec![f.shared(); slots]);
        Self {
            filters,
            sent,
            latency,
        }
    }
}

impl TeamEstimator for Intersecting {
    fn estimate_one(&mut self, m: &Measurement) -> Result<Estimate, EstimatorError> {
        self.filters[0].step_fused(&[own_bearing(m)], &m.observation.agent_position)
    }

    fn estimate_team(
        &mut self,
        ms: &[Measurement],
        network: Option<&Network>,
        k: usize,
        out: &mut [Result<Estimate, EstimatorError>],
    ) {
        let n = ms.len();
        let ring = self.latency as usize + 1;
        for (a, ((filter, m), o)) in self
            .filters
            .iter_mut()
            .zip(ms)
            .zip(out.iter_mut())
            .enumerate()
        {
            *o = filter.step_fused(&[own_bearing(m)], &m.observation.agent_position);
            self.sent[(k % ring) * n + a] = filter.shared();
        }
        let Some(net) = network else { return };
        let Some(from) = k.checked_sub(self.latency as usize) else {
            return;
        };
        for (a, (filter, o)) in self.filters.iter_mut().zip(out.iter_mut()).enumerate() {
            if o.is_err() {
                continue;
            }
            for j in (0..n).filter(|&j| j != a) {
                if net.arrived(k, j, a).is_some() {
                    // A failed intersection leaves the filter as it was:
                    // the neighbour's estimate is skipped.
                    let _ = filter.fuse_shared(&self.sent[(from % ring) * n + j], self.latency);
                }
            }
            *o = Ok(filter.estimate_from(&ms[a].observation.agent_position));
        }
    }
}

/// A team's controllers as the episode loop steps them.
pub trait TeamControllers {
    /// The controller type.
    type Controller: Controller + ?Sized;
    /// Agent `a`'s controller.
    fn agent(&mut self, a: usize) -> &mut Self::Controller;
}

impl<C: Controller + ?Sized> TeamControllers for One<'_, C> {
    type Controller = C;
    #[inline(always)]
    fn agent(&mut self, _a: usize) -> &mut C {
        self.0
    }
}

impl<C: Controller> TeamControllers for Each<'_, C> {
    type Controller = C;
    #[inline(always)]
    fn agent(&mut self, a: usize) -> &mut C {
        &mut self.0[a]
    }
}
