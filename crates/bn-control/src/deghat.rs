//! Deghat's variable-speed circumnavigation law (IEEE TAC 2014).

use bn_estimators::math::Vec2;

use crate::controller::{ControlInput, Controller};
use crate::error::ControlError;
use crate::gains::Gains;
use crate::team::OrbitGap;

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

/// Deghat's law on scalars, the law's only home:
/// `k_r (‖d̂‖ − d*) φ + k_t φ̄` from the bearing `φ` and the estimate
/// `d̂`. [`DeghatController`] calls it, and so does the simulator's lane
/// runner (a loop over lanes that calls it vectorises).
#[inline(always)]
pub fn command(
    bearing_x: f32,
    bearing_y: f32,
    estimate_x: f32,
    estimate_y: f32,
    gains: &Gains,
) -> (f32, f32) {
    // ‖d̂‖ as `Estimate::range` computes it (nalgebra's norm, `libm` in no_std).
    let range_error = Vec2::new(estimate_x, estimate_y).norm() - gains.d_star;
    let radial = gains.k_r * range_error;
    // `φ · radial + φ̄ · k_t` with `φ̄ = [φ_y, −φ_x]`.
    (
        bearing_x * radial + bearing_y * gains.k_t,
        bearing_y * radial + -bearing_x * gains.k_t,
    )
}

impl Controller for DeghatController {
    #[inline(always)]
    fn control(&mut self, input: &ControlInput) -> Vec2 {
        let (b, d) = (&input.bearing, &input.estimate.relative_position);
        let (x, y) = command(b.x, b.y, d.x, d.y, &self.gains);
        Vec2::new(x, y)
    }

    /// Deghat's ring law for a team of `N` (Deghat et al.):
    /// `u = k_r (‖d̂‖ − d*) φ + k_φ ‖d̂‖ φ̄ (α + β − β* + 2π/N)`, with
    /// `α = 2π/N` and `k_φ d* (α + 2π/N) = k_t`, so that an agent on the
    /// orbit at its target gap moves at `k_t`. With even spacing
    /// (`β* = 2π/N`) it is the published law; the `− β* + 2π/N` shift lets
    /// it hold an uneven rule's gaps.
    fn control_in_team(&mut self, input: &ControlInput, gap: &OrbitGap) -> Vec2 {
        let (b, d) = (&input.bearing, &input.estimate.relative_position);
        let even = gap.even();
        let alpha = even;
        let range = d.norm();
        let k_phi = self.gains.k_t / (self.gains.d_star * (alpha + even));
        let radial = self.gains.k_r * (range - self.gains.d_star);
        let tangential = k_phi * range * (alpha + gap.gap - gap.target + even);
        Vec2::new(
            b.x * radial + b.y * tangential,
            b.y * radial - b.x * tangential,
        )
    }

    fn reset(&mut self) {}
}
