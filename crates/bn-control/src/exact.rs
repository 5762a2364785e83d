//! A discretisation-exact circumnavigation law: the agent is put, one step
//! ahead, exactly where the continuous law would want it.

use bn_estimators::math::Vec2;

use crate::controller::{ControlInput, Controller};
use crate::error::{ControlError, check_positive};
use crate::gains::Gains;
use crate::team::OrbitGap;

/// The discretisation-exact orbit law (bearing-nav's own; see
/// `docs/bearing-nav-mode.md`).
///
/// The paper's law (eq. 2) is a continuous-time law applied by explicit
/// Euler: at `k_t dt = 1.2 m` per step the agent leaves the circle along
/// its tangent and ends every step about 0.35 m outside it. This law
/// instead solves for the one velocity that, held over the step, puts the
/// agent on the orbit the continuous law describes:
///
/// ```text
/// p̂⁺  = ‖d̂‖ e + v̂_T dt                      predicted target, from the agent
/// r⁺  = d* + (‖d̂‖ − d*) e^(−k_r dt)          the range closes exponentially
/// θ⁺  = k_t dt / d*                          and the agent turns about the target
/// u   = (p̂⁺ + r⁺ R(θ⁺) (−e)) / dt
/// ```
///
/// where `e` is the direction to the target the law steers by
/// ([`Steering`]: the estimate's `d̂ / ‖d̂‖` by default, or the measured
/// bearing `φ`), `‖d̂‖` the estimated range, and `R(θ)` a counter-clockwise
/// rotation (the paper's sense: the tangential term `k_t φ̄` of eq. 2). With a perfect
/// estimate the range at step `k + 1` is exactly `r⁺`: the range error
/// decays as `e^(−k_r k dt)` with no steady offset, where the Euler law
/// keeps ≈0.35 m. The agent's speed on the orbit is `k_t r⁺ / d*` plus the
/// target's, as in the paper's law; nothing is clipped.
///
/// ```
/// use bn_control::{Controller, ControlInput, ExactOrbitController, Gains};
/// use bn_estimators::{Estimate, math::Vec2};
/// let dt = 0.02;
/// let mut ctrl = ExactOrbitController::new(Gains::PAPER, dt).unwrap();
/// // On the orbit, a still target due east: the agent moves 1.2 m along it.
/// let u = ctrl.control(&ControlInput {
///     step: 0,
///     bearing: Vec2::new(1.0, 0.0),
///     estimate: Estimate::new(Vec2::new(10.0, 0.0), Vec2::zeros()),
/// });
/// let next = u * dt; // where the agent goes, relative to where it was
/// let range = (Vec2::new(10.0, 0.0) - next).norm();
/// assert!((range - 10.0).abs() < 1e-5);
/// assert!((next.norm() - 1.2).abs() < 1e-3);
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ExactOrbitController {
    gains: Gains,
    steer: Steering,
    /// `1 / dt`.
    rate: f32,
    dt: f32,
    /// `e^(−k_r dt)`.
    decay: f32,
    /// `cos θ⁺`, `sin θ⁺` with `θ⁺ = k_t dt / d*`.
    cos: f32,
    sin: f32,
    /// The slots' gain `k_s` (1/s): in a team, the turn rate gains
    /// `k_s (β − β*)`, at most half the nominal rate either way.
    slot_gain: f32,
}

/// Which direction to the target the law steers by.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Steering {
    /// The measured bearing `φ` (the paper's law's choice).
    Bearing,
    /// The estimate's direction `d̂ / ‖d̂‖` (the default): through a sensor
    /// that drops, delays or corrupts bearings the controller would
    /// otherwise hold or follow a wrong one, and with an exact sensor it
    /// is as good (0.191 against 0.196 m of control error on 1000 Table I
    /// trials at seed 1000). Falls back to the bearing where `d̂ = 0` or is
    /// not finite.
    #[default]
    Estimate,
}

impl ExactOrbitController {
    /// Builds the law for gains `gains` at period `dt` (s), steering by the
    /// estimate's direction ([`Steering::Estimate`]).
    ///
    /// # Errors
    /// [`ControlError::BadParameter`] for a non-finite or non-positive gain
    /// or `dt`.
    pub fn new(gains: Gains, dt: f32) -> Result<Self, ControlError> {
        let gains = gains.validated()?;
        let dt = check_positive("dt", dt)?;
        let turn = gains.k_t * dt / gains.d_star;
        check_positive("k_t dt / d_star", turn)?;
        Ok(Self {
            gains,
            steer: Steering::Estimate,
            rate: 1.0 / dt,
            dt,
            decay: libm::expf(-gains.k_r * dt),
            cos: libm::cosf(turn),
            sin: libm::sinf(turn),
            slot_gain: Self::DEFAULT_SLOT_GAIN,
        })
    }

    /// The default slot gain `k_s` (1/s): `k_s dt = 0.2` at 50 Hz. The
    /// gaps then settle within about a second from a clustered start, and
    /// the loop stays stable with messages 2 steps late (at 20/s it halves
    /// the spacing error of a perfect network but rings at 2 steps of
    /// latency; see `docs/teams.md`).
    pub const DEFAULT_SLOT_GAIN: f32 = 10.0;

    /// The same law with slot gain `k_s` (1/s, finite and `≥ 0`; 0 turns
    /// the slots off).
    ///
    /// # Errors
    /// [`ControlError::BadParameter`] for a negative or non-finite gain.
    pub fn with_slot_gain(self, slot_gain: f32) -> Result<Self, ControlError> {
        if !(slot_gain.is_finite() && slot_gain >= 0.0) {
            return Err(ControlError::BadParameter {
                name: "slot_gain",
                value: slot_gain,
            });
        }
        Ok(Self { slot_gain, ..self })
    }

    /// The turn `θ⁺` (rad per step) of an agent with gap `gap` in a team
    /// (the slots): the nominal `k_t dt / d*` corrected by
    /// `k_s (β − β*) dt`, clipped to half the nominal turn either way.
    pub fn slot_turn(&self, gap: &OrbitGap) -> f32 {
        let nominal = self.gains.k_t * self.dt / self.gains.d_star;
        let correction =
            (self.slot_gain * gap.error() * self.dt).clamp(-0.5 * nominal, 0.5 * nominal);
        nominal + correction
    }

    /// The same law steering by `steer`.
    pub fn steering(self, steer: Steering) -> Self {
        Self { steer, ..self }
    }

    /// The gains the law was built with.
    pub fn gains(&self) -> Gains {
        self.gains
    }
}

/// The law on scalars, its only home: the command from the bearing
/// `(bx, by)`, the estimated range `range = ‖d̂‖`, the estimated target
/// velocity `(vx, vy)` and the turn `(cos θ⁺, sin θ⁺)`.
#[inline(always)]
#[allow(clippy::too_many_arguments, reason = "the law's scalars, inlined")]
fn command(
    law: &ExactOrbitController,
    bx: f32,
    by: f32,
    range: f32,
    vx: f32,
    vy: f32,
    (cos, sin): (f32, f32),
) -> Vec2 {
    let next_range = law.gains.d_star + (range - law.gains.d_star) * law.decay;
    // The agent's direction from the target, −φ, turned by θ⁺.
    let (ax, ay) = (-bx, -by);
    let (rx, ry) = (cos * ax - sin * ay, sin * ax + cos * ay);
    Vec2::new(
        (bx * range + vx * law.dt + rx * next_range) * law.rate,
        (by * range + vy * law.dt + ry * next_range) * law.rate,
    )
}

impl ExactOrbitController {
    /// The law with turn `(cos θ⁺, sin θ⁺)`.
    #[inline(always)]
    fn command_turning(&self, input: &ControlInput, turn: (f32, f32)) -> Vec2 {
        let v = &input.estimate.target_velocity;
        let range = input.estimate.range();
        let b = match self.steer {
            Steering::Bearing => input.bearing,
            Steering::Estimate => {
                let d = input.estimate.relative_position;
                if range > 0.0 && range.is_finite() {
                    d / range
                } else {
                    input.bearing
                }
            }
        };
        command(self, b.x, b.y, range, v.x, v.y, turn)
    }
}

impl Controller for ExactOrbitController {
    #[inline(always)]
    fn control(&mut self, input: &ControlInput) -> Vec2 {
        self.command_turning(input, (self.cos, self.sin))
    }

    /// The slots: each agent places itself exactly one step ahead on the
    /// orbit, turning by [`slot_turn`](Self::slot_turn) instead of the
    /// nominal `θ⁺`, so that its gap to the agent ahead closes on the
    /// spacing rule's.
    fn control_in_team(&mut self, input: &ControlInput, gap: &OrbitGap) -> Vec2 {
        let turn = self.slot_turn(gap);
        self.command_turning(input, (libm::cosf(turn), libm::sinf(turn)))
    }

    fn reset(&mut self) {}
}

#[cfg(test)]
mod tests {
    use super::*;
    use bn_estimators::Estimate;

    /// Simulates the law in closed loop with perfect estimates of a target
    /// moving at constant velocity; returns the range after every step.
    fn ranges(start: Vec2, target_velocity: Vec2, steps: usize) -> [f32; 64] {
        let dt = 0.02;
        let mut ctrl = ExactOrbitController::new(Gains::PAPER, dt).unwrap();
        let mut agent = start;
        let mut target = Vec2::zeros();
        let mut out = [0.0; 64];
        for (k, r) in out.iter_mut().enumerate().take(steps) {
            let d = target - agent;
            let u = ctrl.control(&ControlInput {
                step: k as u32,
                bearing: d / d.norm(),
                estimate: Estimate::new(d, target_velocity),
            });
            agent += u * dt;
            target += target_velocity * dt;
            *r = (target - agent).norm();
        }
        out
    }

    #[test]
    fn range_error_decays_exponentially_with_no_offset() {
        let r = ranges(Vec2::new(-30.0, 5.0), Vec2::new(7.0, -3.0), 64);
        let d0 = Vec2::new(-30.0f32, 5.0).norm() - 10.0;
        let decay = libm::expf(-10.0 * 0.02);
        let mut expected = d0;
        for (k, &range) in r.iter().enumerate() {
            expected *= decay;
            assert!(
                (range - 10.0 - expected).abs() < 1e-3,
                "step {k}: range {range}, expected {}",
                10.0 + expected
            );
        }
        assert!((r[63] - 10.0).abs() < 1e-3);
    }

    #[test]
    fn turns_counter_clockwise_at_the_tangential_gain() {
        // Agent due west of a still target on the orbit: the paper's φ̄
        // points south (φ = east, φ̄ = [φ_y, −φ_x]), so it moves south.
        let mut ctrl = ExactOrbitController::new(Gains::PAPER, 0.02).unwrap();
        let u = ctrl.control(&ControlInput {
            step: 0,
            bearing: Vec2::new(1.0, 0.0),
            estimate: Estimate::new(Vec2::new(10.0, 0.0), Vec2::zeros()),
        });
        assert!(u.y < -59.0 && u.y > -61.0, "{u:?}");
        // Chord of the 0.12 rad turn: a small inward component.
        assert!(u.x > 0.0 && u.x < 4.0, "{u:?}");
    }

    #[test]
    fn slots_turn_faster_behind_a_wide_gap_and_slower_behind_a_narrow_one() {
        let mut ctrl = ExactOrbitController::new(Gains::PAPER, 0.02).unwrap();
        let input = ControlInput {
            step: 0,
            bearing: Vec2::new(1.0, 0.0),
            estimate: Estimate::new(Vec2::new(10.0, 0.0), Vec2::zeros()),
        };
        let gap = |gap| OrbitGap {
            gap,
            target: 2.0,
            team_size: 3,
        };
        let speed =
            |c: &mut ExactOrbitController, g: f32| c.control_in_team(&input, &gap(g)).norm();
        let nominal = ctrl.control(&input).norm();
        assert!((speed(&mut ctrl, 2.0) - nominal).abs() < 1e-3);
        assert!(speed(&mut ctrl, 2.5) > nominal * 1.05);
        assert!(speed(&mut ctrl, 1.5) < nominal * 0.95);
        // Clipped at half the nominal turn either way.
        assert!(speed(&mut ctrl, 5.0) < nominal * 1.51);
        assert!(speed(&mut ctrl, 0.0) > nominal * 0.49);
        let off = ctrl.with_slot_gain(0.0).unwrap();
        assert_eq!(off.slot_turn(&gap(0.0)), off.slot_turn(&gap(2.0)));
        assert!(ctrl.with_slot_gain(-1.0).is_err());
    }

    #[test]
    fn rejects_bad_parameters() {
        assert!(ExactOrbitController::new(Gains::PAPER, 0.0).is_err());
        assert!(ExactOrbitController::new(Gains::PAPER, f32::NAN).is_err());
        let bad = Gains {
            k_r: -1.0,
            ..Gains::PAPER
        };
        assert!(ExactOrbitController::new(bad, 0.02).is_err());
    }
}
