//! The plain data that crosses the boundary: vectors, observations,
//! estimates.

use bn_estimators::math::Vec2;
use bn_estimators::{Covariance, Estimate, Observation};

/// A 2-D vector (x, y) in the world frame.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct bn_vec2 {
    /// x component.
    pub x: f32,
    /// y component.
    pub y: f32,
}

impl bn_vec2 {
    /// Both components NaN: "no value".
    pub const NAN: Self = Self {
        x: f32::NAN,
        y: f32::NAN,
    };
}

impl From<bn_vec2> for Vec2 {
    fn from(v: bn_vec2) -> Self {
        Vec2::new(v.x, v.y)
    }
}

impl From<Vec2> for bn_vec2 {
    fn from(v: Vec2) -> Self {
        Self { x: v.x, y: v.y }
    }
}

/// One step's measurements (see `Observation` in `bn-estimators`).
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct bn_observation {
    /// Unit vector from the agent to the target, measured at this step
    /// (`bn_bearing_from_angle` makes one from an angle). NaN components
    /// mean "no measurement this step": the estimator predicts only.
    pub bearing: bn_vec2,
    /// The velocity the agent applied over the previous step (m/s; zero at
    /// the first step).
    pub agent_velocity: bn_vec2,
    /// The agent's position at this step (m).
    pub agent_position: bn_vec2,
}

impl From<&bn_observation> for Observation {
    fn from(o: &bn_observation) -> Self {
        Observation {
            bearing: o.bearing.into(),
            agent_velocity: o.agent_velocity.into(),
            agent_position: o.agent_position.into(),
        }
    }
}

/// An estimate of the target relative to the agent.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct bn_estimate {
    /// Estimated agent-to-target vector `p̂_T − p_A` (m).
    pub relative_position: bn_vec2,
    /// Estimated target velocity in the world frame (m/s).
    pub target_velocity: bn_vec2,
    /// 1 if `covariance` holds the estimator's covariance (the Bayesian
    /// filters), 0 if it has none (Deghat, Sui, the LSTM; then
    /// `covariance` is NaN).
    pub has_covariance: u8,
    /// The covariance of `[d̂_x, d̂_y, v̂_x, v̂_y]` (m², m²/s, m²/s²),
    /// row-major 4 × 4 (it is symmetric).
    pub covariance: [f32; 16],
}

impl bn_estimate {
    /// "No estimate": every value NaN, no covariance.
    pub const UNAVAILABLE: Self = Self {
        relative_position: bn_vec2::NAN,
        target_velocity: bn_vec2::NAN,
        has_covariance: 0,
        covariance: [f32::NAN; 16],
    };
}

impl From<&Estimate> for bn_estimate {
    fn from(e: &Estimate) -> Self {
        let mut out = Self {
            relative_position: e.relative_position.into(),
            target_velocity: e.target_velocity.into(),
            ..Self::UNAVAILABLE
        };
        if let Some(c) = &e.covariance {
            out.has_covariance = 1;
            for r in 0..4 {
                for k in 0..4 {
                    out.covariance[4 * r + k] = c[(r, k)];
                }
            }
        }
        out
    }
}

impl From<&bn_estimate> for Estimate {
    fn from(e: &bn_estimate) -> Self {
        let base = Estimate::new(e.relative_position.into(), e.target_velocity.into());
        if e.has_covariance == 0 {
            base
        } else {
            base.with_covariance(Covariance::from_row_slice(&e.covariance))
        }
    }
}

/// The unit bearing `(cos θ, sin θ)` of the angle `angle` (rad, from the
/// world x axis, counter-clockwise); NaN for a non-finite angle (no
/// measurement).
#[unsafe(no_mangle)]
pub extern "C" fn bn_bearing_from_angle(angle: f32) -> bn_vec2 {
    if angle.is_finite() {
        bn_vec2 {
            x: libm::cosf(angle),
            y: libm::sinf(angle),
        }
    } else {
        bn_vec2::NAN
    }
}
