use serde::{Deserialize, Serialize};

use crate::error::SimError;
use crate::math::Vec2;
use crate::param::Param;
use crate::rng::CounterRng;

/// Parameters of the constant-velocity target (spec §4a): `p_T' = v [cos ψ, sin ψ]`.
///
/// The paper's sweep is `speed = linspace(1, 15, 15)`, heading `ψ = 0` (+x,
/// straight at the agent's start).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ConstantVelocitySpec {
    /// Speed `v` (m/s), `>= 0`.
    pub speed: Param,
    /// Heading `ψ` (rad) from +x.
    pub heading: Param,
}

impl Default for ConstantVelocitySpec {
    fn default() -> Self {
        Self {
            speed: Param::linspace(1.0, 15.0),
            heading: Param::Fixed(0.0),
        }
    }
}

impl ConstantVelocitySpec {
    pub(crate) fn validate(&self) -> Result<(), SimError> {
        self.speed.check_within("target.speed", 0.0, 1e4)?;
        self.heading.check_within("target.heading", -1e3, 1e3)
    }

    pub(crate) fn build(
        &self,
        index: usize,
        trials: usize,
        start: Vec2,
        dt: f64,
        mut rng: CounterRng,
    ) -> ConstantVelocity {
        let speed = self.speed.value(index, trials, &mut rng);
        let heading = self.heading.value(index, trials, &mut rng);
        ConstantVelocity {
            start,
            velocity: Vec2::new(heading.cos(), heading.sin()) * speed,
            dt,
            step: 0,
        }
    }
}

/// A target moving in a straight line, sampled exactly at `t = k dt`.
#[derive(Debug, Clone, PartialEq)]
pub struct ConstantVelocity {
    start: Vec2,
    velocity: Vec2,
    dt: f64,
    step: u64,
}

impl ConstantVelocity {
    /// Position at the current step.
    #[inline]
    pub fn position(&self) -> Vec2 {
        self.start + self.velocity * (self.step as f64 * self.dt)
    }

    /// The (constant) velocity.
    #[inline]
    pub fn velocity(&self) -> Vec2 {
        self.velocity
    }

    /// Moves to the next step.
    #[inline]
    pub fn advance(&mut self) {
        self.step += 1;
    }
}
