//! Deghat, Shames, Anderson, Yu (IEEE TAC 2014): the bearing-only position
//! observer for a slowly moving target.

use crate::error::{EstimatorError, check_dt, check_gain};
use crate::estimator::Estimator;
use crate::math::{Vec2, is_finite, project_across};
use crate::observation::{Estimate, Observation};

/// Deghat's target position observer (spec §1),
/// `p̂_T' = k Q(φ) (p_A − p̂_T)`, stepped by explicit Euler.
///
/// It estimates position only (`v̂_T = 0`): a moving target is a disturbance,
/// and the estimate lags it by about `‖v_T‖ / (k/2)`. For a stationary target
/// and a rotating bearing it converges exponentially.
///
/// The paper's setting is `k = 12`, `dt = 0.02 s`, `p̂_T(0) = [5, 0]`.
///
/// ```
/// use bn_estimators::{Deghat, Estimator, Observation, math::Vec2};
/// let mut est = Deghat::new(12.0, 0.02, Vec2::new(5.0, 0.0))?;
/// let obs = Observation {
///     bearing: Vec2::new(0.0, 1.0),
///     agent_velocity: Vec2::zeros(),
///     agent_position: Vec2::new(0.0, 0.0),
/// };
/// est.update(&obs);
/// // The correction is across the line of sight only: x moves, y does not.
/// assert!(est.position().x < 5.0 && est.position().y == 0.0);
/// # Ok::<(), bn_estimators::EstimatorError>(())
/// ```
#[derive(Debug, Clone, PartialEq)]
pub struct Deghat {
    gain: f32,
    dt: f32,
    initial_position: Vec2,
    position: Vec2,
}

impl Deghat {
    /// Builds the observer with gain `k`, time step `dt` and initial
    /// target position estimate `p̂_T(0)`.
    pub fn new(gain: f32, dt: f32, initial_position: Vec2) -> Result<Self, EstimatorError> {
        if !is_finite(&initial_position) {
            return Err(EstimatorError::NonFiniteInitialState("target position"));
        }
        Ok(Self {
            gain: check_gain("deghat gain", gain)?,
            dt: check_dt(dt)?,
            initial_position,
            position: initial_position,
        })
    }

    /// The current target position estimate `p̂_T`.
    pub fn position(&self) -> Vec2 {
        self.position
    }
}

impl Estimator for Deghat {
    #[inline]
    fn update(&mut self, obs: &Observation) -> Estimate {
        let prior = self.position;
        if is_finite(&obs.bearing) {
            let correction = project_across(&obs.bearing, &(obs.agent_position - prior));
            self.position = prior + correction * (self.gain * self.dt);
        }
        Estimate {
            relative_position: prior - obs.agent_position,
            target_velocity: Vec2::zeros(),
        }
    }

    fn reset(&mut self) {
        self.position = self.initial_position;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rejects_bad_configuration() {
        assert!(matches!(
            Deghat::new(-1.0, 0.02, Vec2::zeros()),
            Err(EstimatorError::BadGain { .. })
        ));
        assert!(matches!(
            Deghat::new(12.0, 0.0, Vec2::zeros()),
            Err(EstimatorError::BadTimeStep(_))
        ));
        assert!(Deghat::new(12.0, 0.02, Vec2::new(f32::NAN, 0.0)).is_err());
    }

    #[test]
    fn missing_bearing_keeps_the_estimate() {
        let mut est = Deghat::new(12.0, 0.02, Vec2::new(5.0, 0.0)).unwrap();
        let obs = Observation {
            bearing: Vec2::new(f32::NAN, f32::NAN),
            agent_velocity: Vec2::zeros(),
            agent_position: Vec2::new(15.0, 3.0),
        };
        est.update(&obs);
        assert_eq!(est.position(), Vec2::new(5.0, 0.0));
        est.reset();
        assert_eq!(est.position(), Vec2::new(5.0, 0.0));
    }
}
