//! Deghat, Shames, Anderson, Yu (IEEE TAC 2014): the bearing-only position
//! observer for a slowly moving target.

use crate::error::{EstimatorError, check_dt, check_gain};
use crate::estimator::Estimator;
use crate::math::{Vec2, is_finite, select};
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
/// A non-finite bearing is a missing measurement: the estimate is kept.
/// So is a non-finite agent position (the bearing's origin is unknown):
/// the estimate `p̂_T` stays finite and the next step carries on from it,
/// but that step fails with `EstimatorError::NonFiniteObservation`
/// (there is no agent to be relative to). The agent velocity is not used.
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

/// One Euler step of Deghat's observer on scalars, the law's only home:
/// `p̂ + (k dt) Q(φ) (p_A − p̂)`, or `p̂` unchanged when the bearing or the
/// agent position is not finite (no measurement: a bearing from an unknown
/// origin measures nothing).
///
/// [`Deghat::step`] calls it, and so does the simulator's lane runner
/// (eight trials at a time), which is why it takes scalars and selects
/// without a branch: a loop over lanes that calls it vectorises.
#[inline(always)]
pub fn position_step(
    px: f32,
    py: f32,
    bearing_x: f32,
    bearing_y: f32,
    agent_x: f32,
    agent_y: f32,
    gain_dt: f32,
) -> (f32, f32) {
    let (xx, xy) = (agent_x - px, agent_y - py);
    let dot = bearing_x * xx + bearing_y * xy;
    let (cx, cy) = (xx - bearing_x * dot, xy - bearing_y * dot);
    let finite = bearing_x.is_finite()
        && bearing_y.is_finite()
        && agent_x.is_finite()
        && agent_y.is_finite();
    (
        select(finite, px + cx * gain_dt, px),
        select(finite, py + cy * gain_dt, py),
    )
}

impl Estimator for Deghat {
    #[inline(always)]
    fn step(&mut self, obs: &Observation) -> Result<Estimate, EstimatorError> {
        let prior = self.position;
        let (b, a) = (&obs.bearing, &obs.agent_position);
        let (x, y) = position_step(prior.x, prior.y, b.x, b.y, a.x, a.y, self.gain * self.dt);
        self.position = Vec2::new(x, y);
        crate::filter::gaussian::check_agent_position(obs)?;
        Ok(Estimate::new(prior - obs.agent_position, Vec2::zeros()))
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

    /// A non-finite agent position is a missing bearing: the estimate is
    /// kept (finite), and the run carries on as after a missing bearing.
    #[test]
    fn a_non_finite_agent_is_a_missing_bearing() {
        let make = || Deghat::new(12.0, 0.02, Vec2::new(5.0, 0.0)).unwrap();
        crate::filter::testing::check_observer_non_finite_agent(make, (0.5, 0.0));
        let mut est = make();
        let obs = Observation {
            bearing: Vec2::new(0.0, 1.0),
            agent_velocity: Vec2::zeros(),
            agent_position: Vec2::new(f32::INFINITY, 0.0),
        };
        let e = est.update(&obs);
        assert_eq!(est.position(), Vec2::new(5.0, 0.0));
        assert!(!e.is_finite(), "no agent to be relative to: {e:?}");
    }
}
