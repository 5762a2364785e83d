//! What an estimator sees each step, and what it returns.

use crate::math::{Real, Vec2};

/// One step's measurements, as the vehicle has them.
///
/// At step `k`: the unit bearing `φ(k)` from the agent to the target, the
/// velocity `u(k−1)` the agent applied over the previous step (`0` at
/// `k = 0`) and the agent's own position `p_A(k)`.
///
/// A non-finite bearing means "no measurement this step": estimators then
/// predict without correcting.
/// A non-finite agent position or velocity is a corrupt observation, not a
/// lost estimator: see [`Estimator`](crate::Estimator)'s errors for what
/// each estimator does with one.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Observation {
    /// Unit vector from the agent to the target, `φ = d / ‖d‖`.
    pub bearing: Vec2,
    /// Agent velocity applied over the previous step, `v_A(k) = u(k−1)`.
    pub agent_velocity: Vec2,
    /// Agent position `p_A(k)` in the world frame.
    pub agent_position: Vec2,
}

/// The covariance of an estimate's state `[d̂_x, d̂_y, v̂_x, v̂_y]` (m², m²/s,
/// m²/s²), for estimators that track one (Bayesian filters).
pub type Covariance = nalgebra::Matrix4<Real>;

/// An estimate of the target's state relative to the agent.
///
/// Build one with [`Estimate::new`] (and [`with_covariance`](Self::with_covariance)
/// for a filter) rather than a struct literal.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Estimate {
    /// Estimated agent-to-target vector `d̂ = p̂_T − p_A`.
    pub relative_position: Vec2,
    /// Estimated target velocity `v̂_T` in the world frame.
    pub target_velocity: Vec2,
    /// The covariance of `[d̂, v̂_T]`, where the estimator has one
    /// (`None` for the deterministic observers and the LSTM).
    pub covariance: Option<Covariance>,
}

impl Estimate {
    /// An estimate without a covariance.
    #[inline]
    pub const fn new(relative_position: Vec2, target_velocity: Vec2) -> Self {
        Self {
            relative_position,
            target_velocity,
            covariance: None,
        }
    }

    /// The same estimate with the covariance `covariance` of `[d̂, v̂_T]`.
    #[inline]
    pub const fn with_covariance(mut self, covariance: Covariance) -> Self {
        self.covariance = Some(covariance);
        self
    }

    /// "No estimate": every component NaN. What
    /// [`Estimator::update`](crate::Estimator::update) returns when the
    /// fallible [`step`](crate::Estimator::step) fails.
    pub const UNAVAILABLE: Self = Self::new(
        Vec2::new(Real::NAN, Real::NAN),
        Vec2::new(Real::NAN, Real::NAN),
    );

    /// True when the position and velocity are finite.
    #[inline]
    pub fn is_finite(&self) -> bool {
        crate::math::is_finite(&self.relative_position)
            && crate::math::is_finite(&self.target_velocity)
    }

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
