//! The LSTM method's controller (Torok, Deghat, Song, eq. 2).

use bn_estimators::math::{Vec2, perp_clockwise};

use crate::controller::{ControlInput, Controller};
use crate::error::ControlError;
use crate::gains::Gains;

/// The paper's circumnavigation controller for the LSTM method (spec §3):
///
/// ```text
/// u(k) = k_t φ̄                                   if k < l
/// u(k) = k_t φ̄ + k_r (‖d̂‖ − d*) φ + v̂_T          if k ≥ l
/// ```
///
/// While the estimator's window is filling (`k < l`) only the tangential
/// term acts. There is no integral term, so under explicit Euler at
/// `k_t dt = 1.2 m` per step it keeps a ≈0.35 m outward offset.
///
/// ```
/// use bn_control::{Controller, ControlInput, Gains, TorokController};
/// use bn_estimators::{Estimate, math::Vec2};
/// let mut ctrl = TorokController::new(Gains::PAPER, 60).unwrap();
/// let input = |step| ControlInput {
///     step,
///     bearing: Vec2::new(-1.0, 0.0),
///     estimate: Estimate::new(Vec2::new(-15.0, 0.0), Vec2::zeros()),
/// };
/// assert_eq!(ctrl.control(&input(59)), Vec2::new(0.0, 60.0));
/// assert_eq!(ctrl.control(&input(60)), Vec2::new(-50.0, 60.0));
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TorokController {
    gains: Gains,
    warmup_steps: u32,
}

impl TorokController {
    /// Builds the controller; the radial and feed-forward terms start at step
    /// `warmup_steps` (the LSTM window length `l`).
    pub fn new(gains: Gains, warmup_steps: u32) -> Result<Self, ControlError> {
        Ok(Self {
            gains: gains.validated()?,
            warmup_steps,
        })
    }
}

impl Controller for TorokController {
    #[inline(always)]
    fn control(&mut self, input: &ControlInput) -> Vec2 {
        let g = &self.gains;
        let tangential = perp_clockwise(&input.bearing) * g.k_t;
        if input.step < self.warmup_steps {
            return tangential;
        }
        let range_error = input.estimate.range() - g.d_star;
        tangential + input.bearing * (g.k_r * range_error) + input.estimate.target_velocity
    }

    fn reset(&mut self) {}
}
