//! The bearing sensor (spec §0) and the estimators' observation `O = [φ, v_A]`.

use bn_estimators::Observation;

use crate::math::{Vec2, to_f32};
use crate::rng::{CounterRng, Stream};
use crate::scenario::Scenario;

/// The unit bearing `φ = d / ‖d‖` from the agent to the target, with
/// `d = p_T − p_A`. Returns `None` when the two coincide (range below 1e-9 m),
/// where the bearing is undefined.
///
/// ```
/// use bn_sim::{math::Vec2, sensor::bearing};
/// let phi = bearing(&Vec2::new(0.0, 0.0), &Vec2::new(15.0, 0.0)).unwrap();
/// assert_eq!(phi, Vec2::new(-1.0, 0.0));
/// ```
#[inline]
pub fn bearing(target: &Vec2, agent: &Vec2) -> Option<Vec2> {
    let d = target - agent;
    let (x, y, range) = bearing_or_last(d.x, d.y, f64::NAN, f64::NAN);
    (range > MIN_RANGE).then(|| Vec2::new(x, y))
}

/// Below this range (m) the bearing is undefined.
pub const MIN_RANGE: f64 = 1e-9;

/// The bearing rule on scalars, its only home: from `d = p_T − p_A`,
/// returns `(φ_x, φ_y, ‖d‖)` with `φ = d / ‖d‖`, or the last bearing where
/// `‖d‖ ≤` [`MIN_RANGE`]. Branch-free, so the lane runner's loop over
/// lanes that calls it vectorises.
#[inline(always)]
pub fn bearing_or_last(dx: f64, dy: f64, last_x: f64, last_y: f64) -> (f64, f64, f64) {
    let range = (dx * dx + dy * dy).sqrt();
    // Both quotients first, then a select (no branch).
    let (qx, qy) = (dx / range, dy / range);
    let valid = range > MIN_RANGE;
    (
        crate::math::select(valid, qx, last_x),
        crate::math::select(valid, qy, last_y),
        range,
    )
}

/// `φ̄`: the bearing rotated clockwise by π/2, `[φ_y, −φ_x]`.
///
/// ```
/// use bn_sim::{math::Vec2, sensor::perp_clockwise};
/// assert_eq!(perp_clockwise(&Vec2::new(-1.0, 0.0)), Vec2::new(0.0, 1.0));
/// ```
#[inline]
pub fn perp_clockwise(v: &Vec2) -> Vec2 {
    Vec2::new(v.y, -v.x)
}

/// Gaussian noise on the bearing angle (`[sensor] bearing_std`): the
/// measured unit bearing is the true one rotated by `σ n`, `n ~ N(0, 1)`
/// from the trial's own stream ([`Stream::BearingNoise`]).
#[derive(Debug, Clone)]
pub struct BearingNoise {
    std: f64,
    rng: CounterRng,
}

impl BearingNoise {
    /// The noise of trial `index`, or `None` for an exact sensor.
    pub fn of(scenario: &Scenario, index: usize) -> Option<Self> {
        let std = scenario.sensor.bearing_std;
        (std > 0.0).then(|| Self {
            std,
            rng: CounterRng::new(scenario.seed, index as u64, Stream::BearingNoise),
        })
    }

    /// `bearing` rotated by one draw of the noise.
    #[inline]
    pub fn corrupt(&mut self, bearing: &Vec2) -> Vec2 {
        let (s, c) = (self.std * self.rng.standard_normal()).sin_cos();
        Vec2::new(c * bearing.x - s * bearing.y, s * bearing.x + c * bearing.y)
    }
}

/// Builds the estimators' observation, with optional i.i.d. Gaussian noise
/// of standard deviation `input_std` on each of `φ_x, φ_y, v_Ax, v_Ay`
/// (spec §4d; `φ` is not renormalised). The agent position is exact.
#[derive(Debug, Clone)]
pub struct BearingSensor {
    input_std: f64,
    rng: CounterRng,
}

impl BearingSensor {
    /// A sensor with noise `input_std` drawing from `rng` (the trial's noise
    /// stream). With `input_std = 0` nothing is drawn.
    pub fn new(input_std: f64, rng: CounterRng) -> Self {
        Self { input_std, rng }
    }

    /// The observation of one step.
    #[inline]
    pub fn observe(
        &mut self,
        bearing: &Vec2,
        agent_velocity: &Vec2,
        agent_position: &Vec2,
    ) -> Observation {
        let (mut phi, mut v) = (*bearing, *agent_velocity);
        if self.input_std > 0.0 {
            let s = self.input_std;
            phi.x += s * self.rng.standard_normal();
            phi.y += s * self.rng.standard_normal();
            v.x += s * self.rng.standard_normal();
            v.y += s * self.rng.standard_normal();
        }
        Observation {
            bearing: to_f32(&phi),
            agent_velocity: to_f32(&v),
            agent_position: to_f32(agent_position),
        }
    }
}
