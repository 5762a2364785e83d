//! The gains shared by every circumnavigation law.

use crate::error::{ControlError, check_positive};

/// Tangential gain, radial gain and desired orbit radius.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Gains {
    /// Tangential gain `k_t` (m/s): the orbit speed.
    pub k_t: f32,
    /// Radial gain `k_r` (1/s): how fast the range error closes.
    pub k_r: f32,
    /// Desired orbit radius `d*` (m).
    pub d_star: f32,
}

impl Gains {
    /// The paper's setting: `k_t = 60`, `k_r = 10`, `d* = 10`.
    pub const PAPER: Self = Self {
        k_t: 60.0,
        k_r: 10.0,
        d_star: 10.0,
    };

    /// The paper's fast-target setting: `k_t = 25`, `k_r = 4`, `d* = 10`.
    pub const FAST_TARGET: Self = Self {
        k_t: 25.0,
        k_r: 4.0,
        d_star: 10.0,
    };

    /// Checks that every gain is finite and positive.
    pub fn validated(self) -> Result<Self, ControlError> {
        check_positive("k_t", self.k_t)?;
        check_positive("k_r", self.k_r)?;
        check_positive("d_star", self.d_star)?;
        Ok(self)
    }
}

impl Default for Gains {
    fn default() -> Self {
        Self::PAPER
    }
}
