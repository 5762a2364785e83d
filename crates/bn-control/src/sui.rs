//! Sui's circumnavigation law, as coded in the seed's code lineage.

use bn_estimators::math::{Vec2, perp_clockwise};

use crate::controller::{ControlInput, Controller};
use crate::error::{ControlError, check_positive};
use crate::gains::Gains;

/// Which form of Sui's controller to run (spec §2).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum SuiVariant {
    /// "Sui-T-PI", exactly as coded in the seed's lineage (the default):
    /// `u = k_r (ê + I) φ + (k_t − φ̄ᵀ v̂) φ̄ + v̂`, with the running sum
    /// `I_k = I_{k−1} + (dt · rate) ê_k`. The agent's ground-frame tangential
    /// speed is exactly `k_t`.
    #[default]
    TangentialPi,
    /// "Sui-plain-P": `u = k_r ê φ + k_t φ̄ + v̂`. A sensitivity check.
    PlainP,
}

/// Sui's controller (spec §2).
///
/// `ê = ‖d̂‖ − d*` uses the prior position estimate `p̂(k)` and `v̂` the
/// posterior velocity `v̂(k+1)`, as the estimator returns them.
///
/// ```
/// use bn_control::{Controller, ControlInput, Gains, SuiController, SuiVariant};
/// use bn_estimators::{Estimate, math::Vec2};
/// let mut ctrl = SuiController::new(Gains::PAPER, SuiVariant::TangentialPi, 0.02, 50.0).unwrap();
/// let u = ctrl.control(&ControlInput {
///     step: 0,
///     bearing: Vec2::new(-1.0, 0.0),
///     estimate: Estimate::new(Vec2::new(-10.0, 0.0), Vec2::new(0.0, 5.0)),
/// });
/// // Ground-frame tangential speed stays k_t = 60 whatever v̂ says.
/// assert_eq!(u, Vec2::new(0.0, 60.0));
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SuiController {
    gains: Gains,
    variant: SuiVariant,
    integral_step: f32,
    integral: f32,
}

impl SuiController {
    /// Builds the controller. The integral adds `dt · integral_rate · ê` per
    /// step; the code lineage uses `integral_rate = 50` (so each step adds `ê`).
    pub fn new(
        gains: Gains,
        variant: SuiVariant,
        dt: f32,
        integral_rate: f32,
    ) -> Result<Self, ControlError> {
        check_positive("dt", dt)?;
        check_positive("integral_rate", integral_rate)?;
        Ok(Self {
            gains: gains.validated()?,
            variant,
            integral_step: dt * integral_rate,
            integral: 0.0,
        })
    }

    /// The running sum `I_k` of the range error.
    pub fn integral(&self) -> f32 {
        self.integral
    }
}

impl Controller for SuiController {
    #[inline(always)]
    fn control(&mut self, input: &ControlInput) -> Vec2 {
        let g = &self.gains;
        let phi = &input.bearing;
        let phi_bar = perp_clockwise(phi);
        let v_hat = &input.estimate.target_velocity;
        let range_error = input.estimate.range() - g.d_star;
        match self.variant {
            SuiVariant::TangentialPi => {
                self.integral += self.integral_step * range_error;
                phi * (g.k_r * (range_error + self.integral))
                    + phi_bar * (g.k_t - phi_bar.dot(v_hat))
                    + v_hat
            }
            SuiVariant::PlainP => phi * (g.k_r * range_error) + phi_bar * g.k_t + v_hat,
        }
    }

    fn reset(&mut self) {
        self.integral = 0.0;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use bn_estimators::Estimate;

    #[test]
    fn integral_is_a_running_sum_of_the_range_error() {
        let mut ctrl = SuiController::new(Gains::PAPER, SuiVariant::TangentialPi, 0.02, 50.0)
            .expect("valid gains");
        let input = ControlInput {
            step: 0,
            bearing: Vec2::new(1.0, 0.0),
            estimate: Estimate::new(Vec2::new(12.0, 0.0), Vec2::zeros()),
        };
        ctrl.control(&input);
        let u = ctrl.control(&input);
        assert!((ctrl.integral() - 4.0).abs() < 1e-5);
        // radial part: k_r (e + I) = 10 (2 + 4)
        assert!((u.x - 60.0).abs() < 1e-4);
        ctrl.reset();
        assert_eq!(ctrl.integral(), 0.0);
    }

    #[test]
    fn rejects_bad_parameters() {
        assert!(SuiController::new(Gains::PAPER, SuiVariant::PlainP, 0.0, 50.0).is_err());
        let bad = Gains {
            k_t: f32::NAN,
            ..Gains::PAPER
        };
        assert!(SuiController::new(bad, SuiVariant::PlainP, 0.02, 50.0).is_err());
    }
}
