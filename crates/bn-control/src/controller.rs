//! The trait every circumnavigation controller implements.

use bn_estimators::Estimate;
use bn_estimators::math::Vec2;

/// What a controller sees at step `k`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ControlInput {
    /// The step index `k` (time `k · dt`).
    pub step: u32,
    /// The measured unit bearing `φ(k)` from the agent to the target.
    pub bearing: Vec2,
    /// The estimate that applies at step `k` (see
    /// [`Estimator::step`](bn_estimators::Estimator::step)).
    pub estimate: Estimate,
}

/// A circumnavigation controller: bearing and estimate in, velocity out.
///
/// Implementations never allocate and never panic in
/// [`control`](Self::control).
pub trait Controller {
    /// Returns the velocity command `u(k)` for step `k`.
    fn control(&mut self, input: &ControlInput) -> Vec2;

    /// Returns the controller to its initial state (clears integrators).
    fn reset(&mut self);
}
