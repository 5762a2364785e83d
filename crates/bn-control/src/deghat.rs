//! Deghat's variable-speed circumnavigation law (IEEE TAC 2014).

use bn_estimators::math::{Vec2, perp_clockwise};

use crate::controller::{ControlInput, Controller};
use crate::error::ControlError;
use crate::gains::Gains;

/// Deghat's controller (spec §1): `u = k_r (‖d̂‖ − d*) φ + k_t φ̄`, with no
/// velocity feed-forward and no integral.
///
/// `‖d̂‖` is the range to the prior estimate `p̂(k)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DeghatController {
    gains: Gains,
}

impl DeghatController {
    /// Builds the controller.
    pub fn new(gains: Gains) -> Result<Self, ControlError> {
        Ok(Self {
            gains: gains.validated()?,
        })
    }
}

impl Controller for DeghatController {
    #[inline]
    fn control(&mut self, input: &ControlInput) -> Vec2 {
        let g = &self.gains;
        let range_error = input.estimate.range() - g.d_star;
        input.bearing * (g.k_r * range_error) + perp_clockwise(&input.bearing) * g.k_t
    }

    fn reset(&mut self) {}
}
