//! Fusing the bearings of a team: one filter step with several bearings of
//! the same target, taken from different positions and possibly late.
//!
//! A team of agents that share bearings can triangulate: two bearings from
//! different angles fix the range at once, which one agent's bearings only
//! reveal as it moves. [`FusedEstimator::step_fused`] predicts once over the
//! period, then corrects with each [`TeamBearing`] in the order given, each
//! seen from its own agent position and retrodicted by its lag (the target
//! of `lag` steps ago is `p_T − lag·dt·v_T`, as `Ekf::with_latency` does for
//! one late sensor). A centralised filter is this step fed every agent's
//! bearing at lag 0; a distributed one runs the step on each agent with its
//! own bearing and the neighbours' as they arrive. With the same bearings in
//! the same order the two are the same filter, bit for bit.
//!
//! ```
//! use bn_estimators::filter::{Ekf, FilterConfig, FusedEstimator, TeamBearing};
//! use bn_estimators::math::Vec2;
//! let mut ekf = Ekf::new(FilterConfig::new(0.02, Vec2::new(5.0, 0.0)))?;
//! // Two agents see a target at the origin, from the east and from the north.
//! let bearings = [
//!     TeamBearing::new(Vec2::new(-1.0, 0.0), Vec2::new(15.0, 0.0), 0),
//!     TeamBearing::new(Vec2::new(0.0, -1.0), Vec2::new(0.0, 15.0), 0),
//! ];
//! let e = ekf.step_fused(&bearings, &Vec2::new(15.0, 0.0))?;
//! let p = e.target_position(&Vec2::new(15.0, 0.0));
//! assert!(p.norm() < 4.0, "{p:?}"); // from a prior 5 m off, in one step
//! # Ok::<(), bn_estimators::EstimatorError>(())
//! ```

use crate::error::EstimatorError;
use crate::estimator::Estimator;
use crate::math::{Real, Vec2, is_finite};
use crate::observation::Estimate;

/// One bearing of a team's step: the unit bearing `φ` (non-finite for "no
/// measurement"), the position it was taken from, and how many steps late
/// it is (0: taken at this step).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TeamBearing {
    /// The measured unit bearing from `agent_position` to the target; a
    /// non-finite one is skipped.
    pub bearing: Vec2,
    /// Where the agent was when it took the bearing.
    pub agent_position: Vec2,
    /// Steps between the bearing's step and the filter's current step.
    pub lag_steps: u32,
}

impl TeamBearing {
    /// The bearing `bearing` taken from `agent_position`, `lag_steps` late.
    pub const fn new(bearing: Vec2, agent_position: Vec2, lag_steps: u32) -> Self {
        Self {
            bearing,
            agent_position,
            lag_steps,
        }
    }

    /// The bearing angle `atan2(φ_y, φ_x)` when the bearing and its origin
    /// are usable (finite, non-zero), else `None`.
    #[inline]
    pub fn angle(&self) -> Option<Real> {
        let b = &self.bearing;
        let usable = is_finite(b) && (b.x != 0.0 || b.y != 0.0) && is_finite(&self.agent_position);
        usable.then(|| libm::atan2f(b.y, b.x))
    }
}

/// A filter that can fuse several bearings in one step (the team's
/// centralised and distributed fusion). The largest lag it retrodicts is
/// [`MAX_FUSED_LAG`]; a later bearing is skipped.
pub trait FusedEstimator: Estimator {
    /// One step: predict over the period (not at the first step), correct
    /// with each usable bearing of `bearings` in order, and return the
    /// posterior seen from `own_position`. A bearing the gate rejects is
    /// left out, as in [`Estimator::step`]. A step whose update fails
    /// leaves the filter as it was.
    fn step_fused(
        &mut self,
        bearings: &[TeamBearing],
        own_position: &Vec2,
    ) -> Result<Estimate, EstimatorError>;
}

/// The largest lag (steps) a fused step retrodicts a bearing by.
pub const MAX_FUSED_LAG: u32 = 64;

/// The lag of `b` in seconds at period `dt`, or `None` beyond
/// [`MAX_FUSED_LAG`].
#[inline]
pub(crate) fn lag_seconds(b: &TeamBearing, dt: Real) -> Option<Real> {
    (b.lag_steps <= MAX_FUSED_LAG).then(|| b.lag_steps as Real * dt)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::filter::{Ekf, FilterConfig, NonholonomicEkf, NonholonomicParams};

    fn bearing_from(agent: Vec2, target: Vec2) -> Vec2 {
        let d = target - agent;
        d / d.norm()
    }

    #[test]
    fn one_bearing_at_lag_zero_is_the_plain_step() {
        let config = FilterConfig::new(0.02, Vec2::new(5.0, 0.0));
        let (mut a, mut b) = (Ekf::new(config).unwrap(), Ekf::new(config).unwrap());
        let (mut na, mut nb) = (
            NonholonomicEkf::new(NonholonomicParams::new(0.02, Vec2::new(5.0, 0.0))).unwrap(),
            NonholonomicEkf::new(NonholonomicParams::new(0.02, Vec2::new(5.0, 0.0))).unwrap(),
        );
        let target = Vec2::new(0.5, -0.3);
        for k in 0..50 {
            let t = k as Real * 0.02;
            let agent = Vec2::new(15.0 * libm::cosf(t), 15.0 * libm::sinf(t));
            let obs = crate::Observation {
                bearing: bearing_from(agent, target),
                agent_velocity: Vec2::zeros(),
                agent_position: agent,
            };
            let one = [TeamBearing::new(obs.bearing, agent, 0)];
            assert_eq!(a.step(&obs).unwrap(), b.step_fused(&one, &agent).unwrap());
            assert_eq!(na.step(&obs).unwrap(), nb.step_fused(&one, &agent).unwrap());
        }
    }

    #[test]
    fn two_bearings_triangulate_where_one_cannot() {
        let config = FilterConfig::new(0.02, Vec2::new(5.0, 0.0));
        let target = Vec2::new(0.0, 0.0);
        let (east, north) = (Vec2::new(15.0, 0.0), Vec2::new(0.0, 15.0));
        let mut one = Ekf::new(config).unwrap();
        let mut two = Ekf::new(config).unwrap();
        for _ in 0..20 {
            let b_east = TeamBearing::new(bearing_from(east, target), east, 0);
            let b_north = TeamBearing::new(bearing_from(north, target), north, 0);
            one.step_fused(&[b_east], &east).unwrap();
            two.step_fused(&[b_east, b_north], &east).unwrap();
        }
        let err = |f: &Ekf| Vec2::new(f.state()[0], f.state()[1]).norm();
        // One still agent cannot see the range; two agents 90° apart can.
        assert!(err(&one) > 2.0, "one agent: {}", err(&one));
        assert!(err(&two) < 0.05, "two agents: {}", err(&two));
    }

    #[test]
    fn unusable_and_too_late_bearings_are_skipped() {
        let config = FilterConfig::new(0.02, Vec2::new(5.0, 0.0));
        let mut a = Ekf::new(config).unwrap();
        let mut b = Ekf::new(config).unwrap();
        let agent = Vec2::new(15.0, 0.0);
        let nan = Vec2::new(Real::NAN, Real::NAN);
        let skipped = [
            TeamBearing::new(nan, agent, 0),
            TeamBearing::new(Vec2::new(-1.0, 0.0), nan, 0),
            TeamBearing::new(Vec2::new(-1.0, 0.0), agent, MAX_FUSED_LAG + 1),
        ];
        assert_eq!(
            a.step_fused(&skipped, &agent).unwrap(),
            b.step_fused(&[], &agent).unwrap()
        );
    }
}
