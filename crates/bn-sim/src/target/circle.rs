use serde::{Deserialize, Serialize};

use crate::error::SimError;
use crate::math::Vec2;
use crate::param::Param;
use crate::rng::CounterRng;

/// Parameters of the circle target (spec §4b):
/// `p_T(t) = c + r [cos(ω t + φ0), sin(ω t + φ0)]`, with the centre `c`
/// placed so that `p_T(0)` is the scenario's target start.
///
/// The paper's case is `r = 20`, `φ0 = −π/2` (centre `[0, r]`, starting with
/// velocity `[r ω, 0]`, counter-clockwise) and `ω = linspace(0.05, 0.4, 15)`.
/// A negative `ω` goes clockwise.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CircleSpec {
    /// Radius `r` (m), `> 0`.
    pub radius: Param,
    /// Angular rate `ω` (rad/s).
    pub omega: Param,
    /// Initial phase `φ0` (rad) of the target on its circle.
    pub phase: Param,
}

impl Default for CircleSpec {
    fn default() -> Self {
        Self {
            radius: Param::Fixed(20.0),
            omega: Param::linspace(0.05, 0.4),
            phase: Param::Fixed(-core::f64::consts::FRAC_PI_2),
        }
    }
}

impl CircleSpec {
    pub(crate) fn validate(&self) -> Result<(), SimError> {
        self.radius.check_within("target.radius", 1e-6, 1e6)?;
        self.omega.check_within("target.omega", -1e3, 1e3)?;
        self.phase.check_within("target.phase", -1e3, 1e3)
    }

    pub(crate) fn build(
        &self,
        index: usize,
        trials: usize,
        start: Vec2,
        dt: f64,
        mut rng: CounterRng,
    ) -> Circle {
        let radius = self.radius.value(index, trials, &mut rng);
        let omega = self.omega.value(index, trials, &mut rng);
        let phase = self.phase.value(index, trials, &mut rng);
        Circle {
            centre: start - Vec2::new(phase.cos(), phase.sin()) * radius,
            radius,
            omega,
            phase,
            dt,
            step: 0,
        }
    }
}

/// A target on a circle at constant angular rate, sampled exactly at `t = k dt`.
#[derive(Debug, Clone, PartialEq)]
pub struct Circle {
    centre: Vec2,
    radius: f64,
    omega: f64,
    phase: f64,
    dt: f64,
    step: u64,
}

impl Circle {
    #[inline]
    fn angle(&self) -> f64 {
        self.omega * (self.step as f64 * self.dt) + self.phase
    }

    /// Position at the current step.
    #[inline]
    pub fn position(&self) -> Vec2 {
        let (s, c) = self.angle().sin_cos();
        self.centre + Vec2::new(c, s) * self.radius
    }

    /// Velocity at the current step; its norm is `r |ω|`.
    #[inline]
    pub fn velocity(&self) -> Vec2 {
        let (s, c) = self.angle().sin_cos();
        Vec2::new(-s, c) * (self.radius * self.omega)
    }

    /// Moves to the next step.
    #[inline]
    pub fn advance(&mut self) {
        self.step += 1;
    }
}
