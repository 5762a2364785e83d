//! How a team's agents get their estimates: the fusion rules, and the
//! per-agent holders the episode loop steps.
//!
//! | rule | what each agent estimates from | type |
//! |---|---|---|
//! | `alone` | its own bearings, with its own estimator (any of the registry) | [`Each`] (a team of one: [`One`]) |
//! | `central` | every agent's bearing of every step, in one shared filter: the bound for a perfect network | [`Central`] |
//! | `distributed` | its own bearing and the neighbours' as they arrive over the network, late ones retrodicted, in its own filter | [`Distributed`] |
//!
//! A fused filter ([`FusedEstimator`]: the CV EKF and the nonholonomic EKF)
//! corrects with the bearings of a step in agent order, so with a perfect
//! network (`topology = "all"`, no loss, no latency) every distributed
//! agent's filter sees what the central one sees, in the same order, and
//! they agree bit for bit.

use alloc::boxed::Box;
use alloc::vec::Vec;

use bn_control::Controller;
use bn_estimators::filter::{FusedEstimator, TeamBearing};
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
}

/// A fused filter as the team loop holds it.
pub type FusedBox<'a> = Box<dyn FusedEstimator + 'a>;

/// The `central` rule: one filter fed every agent's bearing at every step.
pub struct Central<'a>(pub FusedBox<'a>);

/// The bearing agent `m` measured at this step, as a fused filter takes it.
fn own_bearing(m: &Measurement) -> TeamBearing {
    TeamBearing::new(m.observation.bearing, m.observation.agent_position, 0)
}

impl TeamEstimator for Central<'_> {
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
            Err(e) => out.iter_mut().for_each(|o| *o = Err(e.clone())),
        }
    }
}

/// The `distributed` rule: each agent's own filter, fed its own bearing and
/// every neighbour's that reached it at this step (sent `latency_steps`
/// earlier, retrodicted by that lag), in agent order.
pub struct Distributed<'a>(pub Vec<FusedBox<'a>>);

impl TeamEstimator for Distributed<'_> {
    fn estimate_one(&mut self, m: &Measurement) -> Result<Estimate, EstimatorError> {
        self.0[0].step_fused(&[own_bearing(m)], &m.observation.agent_position)
    }

    fn estimate_team(
        &mut self,
        ms: &[Measurement],
        network: Option<&Network>,
        k: usize,
        out: &mut [Result<Estimate, EstimatorError>],
    ) {
        let n = ms.len();
        for (a, (filter, o)) in self.0.iter_mut().zip(out.iter_mut()).enumerate() {
            let mut bearings = [own_bearing(&ms[a]); MAX_AGENTS];
            let mut used = 0;
            for j in 0..n {
                let b = if j == a {
                    Some(own_bearing(&ms[a]))
                } else {
                    network.and_then(|net| net.arrived(k, j, a)).map(|msg| {
                        let lag = (k as u32).saturating_sub(msg.step);
                        TeamBearing::new(msg.bearing, msg.position, lag)
                    })
                };
                if let Some(b) = b {
                    bearings[used] = b;
                    used += 1;
                }
            }
            *o = filter.step_fused(&bearings[..used], &ms[a].observation.agent_position);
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
