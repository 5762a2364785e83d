//! Sui & Deghat (2024): the "unbiased" position and velocity observer for a
//! target with unknown constant velocity.

use crate::error::{EstimatorError, check_dt, check_gain};
use crate::estimator::Estimator;
use crate::math::{Vec2, is_finite, project_across};
use crate::observation::{Estimate, Observation};

/// Sui's observer (spec §2), stepped by explicit Euler:
///
/// ```text
/// p̂_T' = k_p Q(φ)(p_A − p̂_T) + v̂_T
/// v̂_T' = k_v Q(φ)(p_A − p̂_T)
/// ```
///
/// For a constant target velocity and a persistently exciting bearing, both
/// errors go to zero. The paper's setting is `k_p = 12`, `k_v = 6`,
/// `v̂_T(0) = 0`.
///
/// [`update`](Estimator::update) returns the prior position `p̂(k)` and the
/// posterior velocity `v̂(k+1)`, which is what the Sui-T-PI controller of the
/// code lineage uses (spec §6).
///
/// A non-finite bearing is a missing measurement: no correction, so the
/// position moves with `v̂_T` and `v̂_T` is kept. So is a non-finite agent
/// position (the bearing's origin is unknown): the state stays finite and
/// the next step carries on from it, but that step fails with
/// `EstimatorError::NonFiniteObservation` (there is no agent to be
/// relative to). The agent velocity is not used.
///
/// ```
/// use bn_estimators::{Sui, Estimator, Observation, math::Vec2};
/// let mut est = Sui::new(12.0, 6.0, 0.02, Vec2::new(5.0, 0.0))?;
/// let obs = Observation {
///     bearing: Vec2::new(0.0, 1.0),
///     agent_velocity: Vec2::zeros(),
///     agent_position: Vec2::new(0.0, 0.0),
/// };
/// let e = est.update(&obs);
/// assert!(e.target_velocity.x < 0.0); // pulled towards the line of sight
/// # Ok::<(), bn_estimators::EstimatorError>(())
/// ```
#[derive(Debug, Clone, PartialEq)]
pub struct Sui {
    position_gain: f32,
    velocity_gain: f32,
    dt: f32,
    initial_position: Vec2,
    position: Vec2,
    velocity: Vec2,
}

impl Sui {
    /// Builds the observer with gains `k_p`, `k_v`, time step `dt` and initial
    /// position estimate `p̂_T(0)` (`v̂_T(0) = 0`).
    pub fn new(
        position_gain: f32,
        velocity_gain: f32,
        dt: f32,
        initial_position: Vec2,
    ) -> Result<Self, EstimatorError> {
        if !is_finite(&initial_position) {
            return Err(EstimatorError::NonFiniteInitialState("target position"));
        }
        Ok(Self {
            position_gain: check_gain("sui position gain", position_gain)?,
            velocity_gain: check_gain("sui velocity gain", velocity_gain)?,
            dt: check_dt(dt)?,
            initial_position,
            position: initial_position,
            velocity: Vec2::zeros(),
        })
    }

    /// The current target position estimate `p̂_T`.
    pub fn position(&self) -> Vec2 {
        self.position
    }

    /// The current target velocity estimate `v̂_T`.
    pub fn velocity(&self) -> Vec2 {
        self.velocity
    }
}

impl Estimator for Sui {
    #[inline(always)]
    fn step(&mut self, obs: &Observation) -> Result<Estimate, EstimatorError> {
        let prior = self.position;
        // A bearing from an unknown agent position measures nothing.
        let correction = if is_finite(&obs.bearing) && is_finite(&obs.agent_position) {
            project_across(&obs.bearing, &(obs.agent_position - prior))
        } else {
            Vec2::zeros()
        };
        self.position = prior + (correction * self.position_gain + self.velocity) * self.dt;
        self.velocity += correction * (self.velocity_gain * self.dt);
        crate::filter::gaussian::check_agent_position(obs)?;
        Ok(Estimate::new(prior - obs.agent_position, self.velocity))
    }

    fn reset(&mut self) {
        self.position = self.initial_position;
        self.velocity = Vec2::zeros();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rejects_bad_configuration() {
        assert!(Sui::new(12.0, f32::INFINITY, 0.02, Vec2::zeros()).is_err());
        assert!(Sui::new(0.0, 6.0, 0.02, Vec2::zeros()).is_err());
        assert!(Sui::new(12.0, 6.0, f32::NAN, Vec2::zeros()).is_err());
    }

    #[test]
    fn missing_bearing_predicts_with_the_velocity() {
        let mut est = Sui::new(12.0, 6.0, 0.5, Vec2::zeros()).unwrap();
        est.velocity = Vec2::new(2.0, 0.0);
        let obs = Observation {
            bearing: Vec2::new(f32::NAN, 0.0),
            agent_velocity: Vec2::zeros(),
            agent_position: Vec2::new(15.0, 3.0),
        };
        est.update(&obs);
        assert_eq!(est.position(), Vec2::new(1.0, 0.0));
        assert_eq!(est.velocity(), Vec2::new(2.0, 0.0));
    }

    /// A non-finite agent position is a missing bearing: the position is
    /// predicted with the velocity, the velocity kept, and the run carries
    /// on as after a missing bearing.
    #[test]
    fn a_non_finite_agent_is_a_missing_bearing() {
        let make = || Sui::new(12.0, 6.0, 0.02, Vec2::new(5.0, 0.0)).unwrap();
        crate::filter::testing::check_observer_non_finite_agent(make, (0.5, 0.5));
        let mut est = Sui::new(12.0, 6.0, 0.5, Vec2::zeros()).unwrap();
        est.velocity = Vec2::new(2.0, 0.0);
        let obs = Observation {
            bearing: Vec2::new(0.0, 1.0),
            agent_velocity: Vec2::zeros(),
            agent_position: Vec2::new(f32::NAN, 3.0),
        };
        assert_eq!(
            est.step(&obs),
            Err(EstimatorError::NonFiniteObservation("agent position"))
        );
        assert_eq!(est.position(), Vec2::new(1.0, 0.0));
        assert_eq!(est.velocity(), Vec2::new(2.0, 0.0));
    }
}
