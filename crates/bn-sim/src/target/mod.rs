//! Target motion models (spec §4). The target never reacts to the agent.
//!
//! Each model has a serde *spec* (its parameters, possibly random or swept
//! per trial, see [`Param`](crate::param::Param)) and a runtime state built
//! from the spec for one trial by [`TargetSpec::build`].

mod circle;
mod constant_velocity;
mod lanes;
mod nonholonomic;
mod white_noise_acceleration;

pub use circle::{Circle, CircleSpec};
pub use constant_velocity::{ConstantVelocity, ConstantVelocitySpec};
pub(crate) use lanes::TargetLanes;
pub(crate) use nonholonomic::NonholonomicLanes;
pub use nonholonomic::{Nonholonomic, NonholonomicSpec};
pub use white_noise_acceleration::{WhiteNoiseAcceleration, WhiteNoiseAccelerationSpec};

use serde::{Deserialize, Serialize};

use crate::error::SimError;
use crate::math::Vec2;
use crate::rng::CounterRng;

/// Which target model a scenario uses, with its parameters.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "model", rename_all = "kebab-case")]
pub enum TargetSpec {
    /// Straight line at constant velocity (spec §4a).
    ConstantVelocity(ConstantVelocitySpec),
    /// Circle at constant angular rate, sampled analytically (spec §4b).
    Circle(CircleSpec),
    /// Double-integrator unicycle with inputs redrawn periodically (spec §4c).
    Nonholonomic(NonholonomicSpec),
    /// Nearly constant velocity driven by white acceleration noise, the CV
    /// filters' own model, sampled exactly.
    WhiteNoiseAcceleration(WhiteNoiseAccelerationSpec),
}

impl TargetSpec {
    /// The model's name as used in scenario files.
    pub fn model_name(&self) -> &'static str {
        match self {
            Self::ConstantVelocity(_) => "constant-velocity",
            Self::Circle(_) => "circle",
            Self::Nonholonomic(_) => "nonholonomic",
            Self::WhiteNoiseAcceleration(_) => "white-noise-acceleration",
        }
    }

    /// The swept parameter's label and value for trial `index`, if the
    /// scenario sweeps one.
    pub fn sweep(&self, index: usize, trials: usize) -> Option<(&'static str, f64)> {
        let mut unused = CounterRng::new(0, 0, crate::rng::Stream::Target);
        let (label, param) = match self {
            Self::ConstantVelocity(s) => ("speed (m/s)", &s.speed),
            Self::Circle(s) if s.omega.is_sweep() => ("omega (rad/s)", &s.omega),
            Self::Circle(s) => ("radius (m)", &s.radius),
            Self::Nonholonomic(s) => ("initial speed (m/s)", &s.initial_speed),
            Self::WhiteNoiseAcceleration(s) => ("initial speed (m/s)", &s.speed),
        };
        param
            .is_sweep()
            .then(|| (label, param.value(index, trials, &mut unused)))
    }

    /// Checks every parameter's range.
    pub fn validate(&self) -> Result<(), SimError> {
        match self {
            Self::ConstantVelocity(s) => s.validate(),
            Self::Circle(s) => s.validate(),
            Self::Nonholonomic(s) => s.validate(),
            Self::WhiteNoiseAcceleration(s) => s.validate(),
        }
    }

    /// Builds the target for trial `index` of `trials`, starting at `start`.
    /// Random parameters are drawn from `rng` (the trial's target stream).
    pub fn build(
        &self,
        index: usize,
        trials: usize,
        start: Vec2,
        dt: f64,
        rng: CounterRng,
    ) -> Target {
        match self {
            Self::ConstantVelocity(s) => {
                Target::ConstantVelocity(s.build(index, trials, start, dt, rng))
            }
            Self::Circle(s) => Target::Circle(s.build(index, trials, start, dt, rng)),
            Self::Nonholonomic(s) => Target::Nonholonomic(s.build(index, trials, start, dt, rng)),
            Self::WhiteNoiseAcceleration(s) => {
                Target::WhiteNoiseAcceleration(s.build(index, trials, start, dt, rng))
            }
        }
    }
}

/// A target's runtime state for one trial.
#[derive(Debug, Clone, PartialEq)]
pub enum Target {
    /// See [`ConstantVelocity`].
    ConstantVelocity(ConstantVelocity),
    /// See [`Circle`].
    Circle(Circle),
    /// See [`Nonholonomic`].
    Nonholonomic(Nonholonomic),
    /// See [`WhiteNoiseAcceleration`].
    WhiteNoiseAcceleration(WhiteNoiseAcceleration),
}

impl Target {
    /// Position `p_T(k)` at the current step.
    #[inline]
    pub fn position(&self) -> Vec2 {
        match self {
            Self::ConstantVelocity(t) => t.position(),
            Self::Circle(t) => t.position(),
            Self::Nonholonomic(t) => t.position(),
            Self::WhiteNoiseAcceleration(t) => t.position(),
        }
    }

    /// Velocity `v_T(k)` at the current step.
    #[inline]
    pub fn velocity(&self) -> Vec2 {
        match self {
            Self::ConstantVelocity(t) => t.velocity(),
            Self::Circle(t) => t.velocity(),
            Self::Nonholonomic(t) => t.velocity(),
            Self::WhiteNoiseAcceleration(t) => t.velocity(),
        }
    }

    /// Advances the target from step `k` to `k + 1`.
    #[inline]
    pub fn advance(&mut self) {
        match self {
            Self::ConstantVelocity(t) => t.advance(),
            Self::Circle(t) => t.advance(),
            Self::Nonholonomic(t) => t.advance(),
            Self::WhiteNoiseAcceleration(t) => t.advance(),
        }
    }
}
