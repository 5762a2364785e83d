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
/// centralised and distributed fusion). At its first step, with two or
/// more bearings that [`triangulate`], the track's prior position is the
/// triangulated point (its spread and velocity stay the prior's). The largest lag it retrodicts is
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

    /// The current posterior seen from `agent_position` (another agent of
    /// the team that shares this filter): `d̂ = p̂_T − agent_position`.
    fn estimate_from(&self, agent_position: &Vec2) -> Estimate;
}

/// The least-squares intersection of the usable bearings of `bearings`
/// taken at this step (lag 0): the point `p` minimising the sum of squared
/// distances to the bearing lines, `Σ (I − φφᵀ) p = Σ (I − φφᵀ) a`. `None`
/// with fewer than two such bearings, when the lines are too close to
/// parallel (the system's determinant below [`MIN_TRIANGULATION_DET`],
/// about 6° between two bearings), or when the point is not in front of
/// every agent (an outlier pointing away).
///
/// A fused filter starts its track here at its first step: two bearings
/// from different angles fix the position at once, where one agent's
/// prior may be metres off.
///
/// ```
/// use bn_estimators::filter::{TeamBearing, fusion::triangulate};
/// use bn_estimators::math::Vec2;
/// let p = triangulate(&[
///     TeamBearing::new(Vec2::new(-1.0, 0.0), Vec2::new(15.0, 2.0), 0),
///     TeamBearing::new(Vec2::new(0.0, -1.0), Vec2::new(3.0, 15.0), 0),
/// ]).unwrap();
/// assert!((p - Vec2::new(3.0, 2.0)).norm() < 1e-4);
/// ```
pub fn triangulate(bearings: &[TeamBearing]) -> Option<Vec2> {
    let (mut a11, mut a12, mut a22, mut b1, mut b2) = (0.0, 0.0, 0.0, 0.0, 0.0);
    let mut used = 0;
    for b in bearings.iter().filter(|b| b.lag_steps == 0) {
        if b.angle().is_none() {
            continue;
        }
        let phi = b.bearing / b.bearing.norm();
        let (m11, m12, m22) = (1.0 - phi.x * phi.x, -phi.x * phi.y, 1.0 - phi.y * phi.y);
        let a = &b.agent_position;
        a11 += m11;
        a12 += m12;
        a22 += m22;
        b1 += m11 * a.x + m12 * a.y;
        b2 += m12 * a.x + m22 * a.y;
        used += 1;
    }
    let det = a11 * a22 - a12 * a12;
    if used < 2 || det.is_nan() || det <= MIN_TRIANGULATION_DET {
        return None;
    }
    let p = Vec2::new((a22 * b1 - a12 * b2) / det, (a11 * b2 - a12 * b1) / det);
    let in_front = bearings
        .iter()
        .filter(|b| b.lag_steps == 0 && b.angle().is_some())
        .all(|b| (p - b.agent_position).dot(&b.bearing) > 0.0);
    (in_front && is_finite(&p)).then_some(p)
}

/// The smallest determinant of [`triangulate`]'s system (`sin²` of the
/// angle between two bearings): 0.01, about 5.7°.
pub const MIN_TRIANGULATION_DET: Real = 0.01;

/// The largest lag (steps) a fused step retrodicts a bearing by.
pub const MAX_FUSED_LAG: u32 = 64;

/// The lag of `b` in seconds at period `dt`, or `None` beyond
/// [`MAX_FUSED_LAG`].
#[inline]
pub(crate) fn lag_seconds(b: &TeamBearing, dt: Real) -> Option<Real> {
    (b.lag_steps <= MAX_FUSED_LAG).then_some(b.lag_steps as Real * dt)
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
    fn the_first_fused_step_starts_at_the_triangulated_point() {
        let target = Vec2::new(1.0, -2.0);
        let agents = [
            Vec2::new(15.0, 0.0),
            Vec2::new(14.0, 4.5),
            Vec2::new(12.0, 8.0),
        ];
        let bearings = agents.map(|a| TeamBearing::new(bearing_from(a, target), a, 0));
        let p = triangulate(&bearings).unwrap();
        assert!((p - target).norm() < 1e-3, "{p:?}");
        let mut ekf = Ekf::new(FilterConfig::new(0.02, Vec2::new(5.0, 0.0))).unwrap();
        let e = ekf.step_fused(&bearings, &agents[0]).unwrap();
        assert!((e.target_position(&agents[0]) - target).norm() < 1e-3);
        // Parallel lines, one bearing, or a point behind an agent: none.
        let parallel = [
            bearings[0],
            TeamBearing::new(bearings[0].bearing, agents[0] + Vec2::new(0.0, 0.1), 0),
        ];
        assert_eq!(triangulate(&parallel), None);
        assert_eq!(triangulate(&bearings[..1]), None);
        let mut away = bearings;
        away[2].bearing = -away[2].bearing;
        assert_eq!(triangulate(&away), None);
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

#[cfg(test)]
mod lag_tests {
    use super::*;
    use crate::filter::{Ekf, FilterConfig};

    /// Three agents circling a constant-velocity target; agent 0 fuses
    /// its own bearing now and the others' `lag` steps late. Returns the
    /// mean position error over the last half.
    fn run(lag: usize) -> Real {
        let dt = 0.02;
        let mut ekf = Ekf::new(FilterConfig::new(dt, Vec2::new(5.0, 0.0))).unwrap();
        let target = |k: usize| Vec2::new(3.0, -1.0) * (k as Real * dt);
        let agent = |a: usize, k: usize| {
            let t = k as Real * dt * 6.0 + a as Real * 2.1;
            target(k) + Vec2::new(libm::cosf(t), libm::sinf(t)) * 10.0
        };
        let mut err = 0.0;
        for k in 0..400 {
            let mut bs = [TeamBearing::new(Vec2::zeros(), Vec2::zeros(), 0); 3];
            for (a, b) in bs.iter_mut().enumerate() {
                let (s, l) = if a == 0 {
                    (k, 0)
                } else if k >= lag {
                    (k - lag, lag)
                } else {
                    (0, 9999)
                };
                let d = target(s) - agent(a, s);
                *b = TeamBearing::new(d / d.norm(), agent(a, s), l as u32);
            }
            let e = ekf.step_fused(&bs, &agent(0, k)).unwrap();
            if k >= 200 {
                err += (e.target_position(&agent(0, k)) - target(k)).norm() / 200.0;
            }
        }
        err
    }

    #[test]
    fn late_bearings_are_almost_as_good_on_a_constant_velocity_target() {
        let (now, late) = (run(0), run(2));
        assert!(late < 2.0 * now + 1e-3, "lag 0: {now}, lag 2: {late}");
    }
}
