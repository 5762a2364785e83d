//! What an estimator sees each step, and what it returns.

use crate::math::Vec2;

/// One step's measurements, as the vehicle has them.
///
/// At step `k`: the unit bearing `φ(k)` from the agent to the target, the
/// velocity `u(k−1)` the agent applied over the previous step (`0` at
/// `k = 0`) and the agent's own position `p_A(k)`.
///
/// A non-finite bearing means "no measurement this step": estimators then
/// predict without correcting.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Observation {
    /// Unit vector from the agent to the target, `φ = d / ‖d‖`.
    pub bearing: Vec2,
    /// Agent velocity applied over the previous step, `v_A(k) = u(k−1)`.
    pub agent_velocity: Vec2,
    /// Agent position `p_A(k)` in the world frame.
    pub agent_position: Vec2,
}

/// An estimate of the target's state relative to the agent.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Estimate {
    /// Estimated agent-to-target vector `d̂ = p̂_T − p_A`.
    pub relative_position: Vec2,
    /// Estimated target velocity `v̂_T` in the world frame.
    pub target_velocity: Vec2,
}

impl Estimate {
    /// The estimated target position `p̂_T = p_A + d̂`.
    #[inline]
    pub fn target_position(&self, agent_position: &Vec2) -> Vec2 {
        agent_position + self.relative_position
    }

    /// The estimated range `‖d̂‖`.
    #[inline]
    pub fn range(&self) -> f32 {
        self.relative_position.norm()
    }
}
