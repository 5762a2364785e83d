//! The agent: a single integrator `p_A' = u`, stepped by explicit Euler.

use crate::math::Vec2;

/// A single-integrator agent. It remembers the velocity applied over the last
/// step, which is the `v_A` of the next observation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SingleIntegrator {
    /// Position `p_A(k)`.
    pub position: Vec2,
    /// Velocity applied over the previous step, `u(k−1)` (0 at `k = 0`).
    pub last_velocity: Vec2,
}

impl SingleIntegrator {
    /// An agent at rest at `position`.
    pub fn new(position: Vec2) -> Self {
        Self {
            position,
            last_velocity: Vec2::zeros(),
        }
    }

    /// `p_A(k+1) = p_A(k) + dt u(k)`.
    #[inline]
    pub fn step(&mut self, velocity: Vec2, dt: f64) {
        self.position = Vec2::new(
            integrate(self.position.x, velocity.x, dt),
            integrate(self.position.y, velocity.y, dt),
        );
        self.last_velocity = velocity;
    }
}

/// The agent's law on one coordinate, its only home: `p + u dt` (explicit
/// Euler). [`SingleIntegrator::step`] and the lane runner call it.
#[inline(always)]
pub fn integrate(position: f64, velocity: f64, dt: f64) -> f64 {
    position + velocity * dt
}
