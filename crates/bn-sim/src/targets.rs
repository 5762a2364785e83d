//! The targets of a scenario (`[targets]`): how many, and where they start.
//!
//! A scenario without `[targets]` (or with `count = 1`) has the single
//! target of every earlier scenario, bit for bit. Target 0 is that target:
//! it starts at `initial.target_position` and draws from the trial's
//! target stream exactly as before. It is the *designated* target: the
//! agent starts near it, the single-target estimators' prior `p̂_T(0)` is
//! about it, and the control error and loss of track are measured to it.
//! Target `j ≥ 1` comes from the same family (`[target]`) on streams of
//! its own ([`CounterRng::for_target`](crate::rng::CounterRng::for_target)),
//! so adding a target never changes another's path.
//!
//! ```toml
//! [targets]
//! count = 3                  # 1..=8 (the tracker's capacity for targets)
//! spacing = 20.0             # m, from target 0 (the default spread)
//! # positions = [[20.0, 10.0], [20.0, -10.0]]   # targets 1.., else spread
//! ```
//!
//! Without `positions`, target `j ≥ 1` starts `spacing` metres from target
//! 0 on the side away from agent 0, at `±45°`, `±90°`, `±135°`, `0°` and
//! `180°` (in that order) from the agent's line of sight through target 0.

use alloc::format;
use alloc::vec::Vec;

use serde::{Deserialize, Serialize};

use crate::error::{SimError, invalid};
use crate::math::Vec2;

/// The most targets a scenario may have: the tracker's capacity for
/// targets ([`bn_estimators::tracker::MAX_TARGETS`]).
pub const MAX_TARGETS: usize = bn_estimators::tracker::MAX_TARGETS;

/// The default spread's angles (degrees) from agent 0's line of sight
/// through target 0, for targets `1..`.
const SPREAD_DEG: [f64; MAX_TARGETS - 1] = [45.0, -45.0, 90.0, -90.0, 135.0, -135.0, 0.0];

/// `[targets]`: the targets of a scenario.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TargetsSpec {
    /// Number of targets `M`, in `1..=8` ([`MAX_TARGETS`]).
    pub count: usize,
    /// The default spread's distance from target 0 (m), positive.
    pub spacing: f64,
    /// Explicit starts of targets `1..M` (m), one `[x, y]` each; empty for
    /// the default spread. Target 0 starts at `initial.target_position`.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub positions: Vec<[f64; 2]>,
    /// GOSPA's cut-off `c` (m), positive.
    pub gospa_c: f64,
    /// GOSPA's order `p`, in `[1, 10]`.
    pub gospa_p: f64,
    /// GOSPA is averaged over the steps from this time on (s), at least 0.
    pub settle_s: f64,
}

impl Default for TargetsSpec {
    fn default() -> Self {
        Self {
            count: 1,
            spacing: 20.0,
            positions: Vec::new(),
            gospa_c: 10.0,
            gospa_p: 2.0,
            settle_s: 10.0,
        }
    }
}

impl TargetsSpec {
    /// True for one target with default settings (left out of the JSON).
    pub fn is_single(&self) -> bool {
        *self == Self::default()
    }

    /// The start of target `j ≥ 1`, given target 0's start and agent 0's.
    pub fn start(&self, j: usize, target0: Vec2, agent0: Vec2) -> Vec2 {
        if let Some(&[x, y]) = self.positions.get(j.wrapping_sub(1)) {
            return Vec2::new(x, y);
        }
        let away = target0 - agent0;
        let base = if away.norm() > 0.0 {
            away.y.atan2(away.x)
        } else {
            0.0
        };
        let deg = SPREAD_DEG[(j.max(1) - 1) % SPREAD_DEG.len()];
        let a = base + deg.to_radians();
        target0 + Vec2::new(a.cos(), a.sin()) * self.spacing
    }

    /// The first step GOSPA is averaged over, for period `dt`.
    pub fn settle_step(&self, dt: f64) -> usize {
        (self.settle_s / dt).ceil().min(1e15) as usize
    }

    /// Checks the fields (errors name them).
    pub fn validate(&self) -> Result<(), SimError> {
        if self.count == 0 || self.count > MAX_TARGETS {
            return Err(invalid(
                "targets.count",
                format!(
                    "must be in 1..={MAX_TARGETS} (the tracker's capacity for targets), got {}",
                    self.count
                ),
            ));
        }
        let s = self.spacing;
        if !(s.is_finite() && s > 0.0 && s <= 1e6) {
            return Err(invalid(
                "targets.spacing",
                format!("must be finite, in (0, 1e6] m, got {s}"),
            ));
        }
        let c = self.gospa_c;
        if !(c.is_finite() && c > 0.0) {
            return Err(invalid(
                "targets.gospa_c",
                format!("must be finite and positive (m), got {c}"),
            ));
        }
        let p = self.gospa_p;
        if !(1.0..=10.0).contains(&p) {
            return Err(invalid(
                "targets.gospa_p",
                format!("must be in [1, 10], got {p}"),
            ));
        }
        let t = self.settle_s;
        if !(t.is_finite() && t >= 0.0) {
            return Err(invalid(
                "targets.settle_s",
                format!("must be finite and at least 0 (s), got {t}"),
            ));
        }
        if self.positions.is_empty() {
            return Ok(());
        }
        if self.positions.len() != self.count - 1 {
            return Err(invalid(
                "targets.positions",
                format!(
                    "has {} positions for targets 1..{} (give one per target after target 0, or none for the default spread)",
                    self.positions.len(),
                    self.count
                ),
            ));
        }
        for (j, p) in self.positions.iter().enumerate() {
            if p.iter()
                .any(|v| !v.is_finite() || v.abs() > crate::limits::MAX_POSITION)
            {
                return Err(invalid(
                    format!("targets.positions[{j}]"),
                    format!("must be finite (and within 1e7 m), got {p:?}"),
                ));
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_spread_is_away_from_the_agent_and_spacing_apart() {
        let spec = TargetsSpec {
            count: 3,
            ..TargetsSpec::default()
        };
        let (t0, a0) = (Vec2::new(0.0, 0.0), Vec2::new(15.0, 0.0));
        for j in 1..3 {
            let p = spec.start(j, t0, a0);
            assert!(((p - t0).norm() - 20.0).abs() < 1e-9);
            assert!(p.x < 0.0, "target {j} at {p:?} is on the agent's side");
        }
        assert!((spec.start(1, t0, a0) - spec.start(2, t0, a0)).norm() > 20.0);
    }

    #[test]
    fn bad_fields_are_named() {
        let e = |s: TargetsSpec| s.validate().unwrap_err().to_string();
        assert!(
            e(TargetsSpec {
                count: 0,
                ..TargetsSpec::default()
            })
            .contains("targets.count")
        );
        assert!(
            e(TargetsSpec {
                count: 9,
                ..TargetsSpec::default()
            })
            .contains("targets.count")
        );
        assert!(
            e(TargetsSpec {
                spacing: -1.0,
                ..TargetsSpec::default()
            })
            .contains("targets.spacing")
        );
        assert!(
            e(TargetsSpec {
                count: 3,
                positions: alloc::vec![[1.0, 2.0]],
                ..TargetsSpec::default()
            })
            .contains("targets.positions")
        );
    }
}
