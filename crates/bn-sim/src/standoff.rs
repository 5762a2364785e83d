//! Stand-off tracking (`[standoff]`): where the stand-off laws keep the
//! agent, and the metrics of how well they did (see `docs/standoff.md`).
//!
//! ```toml
//! [standoff]
//! angle_deg = 180.0    # θ*: from the target's heading to the agent (180: behind)
//! sector_deg = 30.0    # θ_max: the sector |θ − θ*| ≤ θ_max
//! band = 2.0           # δ (m): the range band |D − d*| ≤ δ
//! settle_s = 5.0       # the metrics' window starts here
//! ```
//!
//! The distance `d*` is `[control] d_star`. The stand-off controllers
//! (`standoff-pursuit`, `standoff-weave`, `standoff-info`) read this
//! table (its defaults without one); a scenario with the table also gets
//! the stand-off metrics ([`StandoffSummary`]) for every method, so that an
//! orbiting method can be compared on the same terms.

use serde::{Deserialize, Serialize};

use crate::error::{SimError, invalid};
use crate::math::Vec2;

/// The true target speed (m/s) below which its heading, and so the
/// agent's relative angle, is undefined: such steps are not counted in the
/// sector metric.
pub const HEADING_SPEED: f64 = 0.5;

/// `[standoff]`: the stand-off geometry and the metrics' window.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct StandoffSpec {
    /// `θ*` (degrees, finite): from the target's heading to the agent,
    /// counter-clockwise; 180 is behind the target.
    pub angle_deg: f64,
    /// `θ_max` (degrees, in `(0, 180]`): the sector's half-width.
    pub sector_deg: f64,
    /// `δ` (m, > 0): the range band's half-width.
    pub band: f64,
    /// When the metrics' window starts (s, ≥ 0): the laws first have to
    /// reach the stand-off point.
    pub settle_s: f64,
}

impl Default for StandoffSpec {
    /// Behind the target, ±30°, ±2 m, from 5 s on.
    fn default() -> Self {
        Self {
            angle_deg: 180.0,
            sector_deg: 30.0,
            band: 2.0,
            settle_s: 5.0,
        }
    }
}

impl StandoffSpec {
    /// Checks every field, naming it (`standoff.sector_deg`).
    pub fn validate(&self) -> Result<(), SimError> {
        if !self.angle_deg.is_finite() {
            return Err(invalid(
                "standoff.angle_deg",
                format!("must be finite, got {}", self.angle_deg),
            ));
        }
        if !(self.sector_deg > 0.0 && self.sector_deg <= 180.0) {
            return Err(invalid(
                "standoff.sector_deg",
                format!("must be in (0, 180], got {}", self.sector_deg),
            ));
        }
        if !(self.band.is_finite() && self.band > 0.0) {
            return Err(invalid(
                "standoff.band",
                format!("must be finite and > 0, got {}", self.band),
            ));
        }
        if !(self.settle_s.is_finite() && self.settle_s >= 0.0) {
            return Err(invalid(
                "standoff.settle_s",
                format!("must be finite and >= 0, got {}", self.settle_s),
            ));
        }
        Ok(())
    }

    /// The geometry the controllers hold, in radians and `f32`.
    pub fn geometry(&self) -> bn_control::StandoffGeometry {
        bn_control::StandoffGeometry {
            angle: self.angle_deg.to_radians() as f32,
            sector: self.sector_deg.to_radians() as f32,
            band: self.band as f32,
        }
    }
}

/// One trial's stand-off metrics, over the steps from `settle_s` on.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct StandoffSummary {
    /// The fraction of the window's steps (those with a defined heading,
    /// true speed ≥ [`HEADING_SPEED`]) inside the sector, about the true
    /// target and its true heading.
    #[serde(with = "crate::metrics::non_finite_as_null")]
    pub sector_kept: f64,
    /// Steps outside the sector.
    pub sector_violations: u32,
    /// The window's steps with a defined heading (the sector's steps).
    pub sector_steps: u32,
    /// The RMS range error `sqrt(mean (D − d*)²)` over the window (m).
    #[serde(with = "crate::metrics::non_finite_as_null")]
    pub range_rms: f64,
    /// Steps outside the range band.
    pub band_violations: u32,
    /// The RMS of the relative angle's error `θ − θ*` over the sector's
    /// steps (degrees).
    #[serde(with = "crate::metrics::non_finite_as_null")]
    pub angle_rms_deg: f64,
}

/// Accumulates [`StandoffSummary`] over a trial.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StandoffAccumulator {
    angle: f64,
    sector: f64,
    band: f64,
    d_star: f64,
    from_step: usize,
    step: usize,
    range_squares: f64,
    range_steps: u32,
    band_violations: u32,
    angle_squares: f64,
    angle_steps: u32,
    sector_violations: u32,
}

impl StandoffAccumulator {
    /// For `spec`, distance `d_star` (m) and period `dt` (s).
    pub fn new(spec: &StandoffSpec, d_star: f64, dt: f64) -> Self {
        let from = spec.settle_s / dt;
        Self {
            angle: spec.angle_deg.to_radians(),
            sector: spec.sector_deg.to_radians(),
            band: spec.band,
            d_star,
            from_step: if from.is_finite() {
                from.ceil() as usize
            } else {
                usize::MAX
            },
            step: 0,
            range_squares: 0.0,
            range_steps: 0,
            band_violations: 0,
            angle_squares: 0.0,
            angle_steps: 0,
            sector_violations: 0,
        }
    }

    /// Adds the next step: the true agent and target positions, the
    /// target's true velocity and the true range.
    pub fn push(&mut self, agent: &Vec2, target: &Vec2, target_velocity: &Vec2, range: f64) {
        let k = self.step;
        self.step += 1;
        if k < self.from_step {
            return;
        }
        let e = range - self.d_star;
        self.range_squares += e * e;
        self.range_steps += 1;
        let in_band = e.abs() <= self.band; // false for NaN
        self.band_violations += u32::from(!in_band);
        let speed = target_velocity.norm();
        let heading_known = speed >= HEADING_SPEED; // false for NaN
        if !heading_known {
            return;
        }
        let q = agent - target;
        let theta = q.y.atan2(q.x) - target_velocity.y.atan2(target_velocity.x);
        let off = wrap(theta - self.angle);
        self.angle_squares += off * off;
        self.angle_steps += 1;
        let inside = off.abs() <= self.sector; // false for NaN
        self.sector_violations += u32::from(!inside);
    }

    /// The trial's metrics (NaN fractions and RMS where the window is
    /// empty).
    pub fn finish(&self) -> StandoffSummary {
        let mean = |sum: f64, n: u32| {
            if n == 0 { f64::NAN } else { sum / f64::from(n) }
        };
        StandoffSummary {
            sector_kept: if self.angle_steps == 0 {
                f64::NAN
            } else {
                1.0 - f64::from(self.sector_violations) / f64::from(self.angle_steps)
            },
            sector_violations: self.sector_violations,
            sector_steps: self.angle_steps,
            range_rms: mean(self.range_squares, self.range_steps).sqrt(),
            band_violations: self.band_violations,
            angle_rms_deg: mean(self.angle_squares, self.angle_steps)
                .sqrt()
                .to_degrees(),
        }
    }
}

/// `x` wrapped to `(−π, π]`.
fn wrap(x: f64) -> f64 {
    let tau = core::f64::consts::TAU;
    let w = x - tau * ((x + core::f64::consts::PI) / tau).floor();
    if w <= -core::f64::consts::PI {
        w + tau
    } else {
        w
    }
}

/// The mean over agents of a team's stand-off metrics (counts added up).
pub fn team_standoff(each: &[StandoffSummary]) -> Option<StandoffSummary> {
    let n = each.len();
    if n == 0 {
        return None;
    }
    let mean = |f: &dyn Fn(&StandoffSummary) -> f64| each.iter().map(f).sum::<f64>() / n as f64;
    Some(StandoffSummary {
        sector_kept: mean(&|s| s.sector_kept),
        sector_violations: each.iter().map(|s| s.sector_violations).sum(),
        sector_steps: each.iter().map(|s| s.sector_steps).sum(),
        range_rms: mean(&|s| s.range_rms * s.range_rms).sqrt(),
        band_violations: each.iter().map(|s| s.band_violations).sum(),
        angle_rms_deg: mean(&|s| s.angle_rms_deg * s.angle_rms_deg).sqrt(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_agent_behind_the_target_keeps_the_sector() {
        let spec = StandoffSpec {
            settle_s: 0.0,
            ..StandoffSpec::default()
        };
        let mut acc = StandoffAccumulator::new(&spec, 10.0, 0.02);
        let v = Vec2::new(3.0, 0.0);
        // Behind, 20° off, 11 m: inside the sector and the band.
        let a = 20f64.to_radians();
        let target = Vec2::new(5.0, 1.0);
        let agent = target + Vec2::new(-a.cos(), a.sin()) * 11.0;
        acc.push(&agent, &target, &v, 11.0);
        // Ahead of it: outside; 13 m: outside the band.
        acc.push(&(target + Vec2::new(13.0, 0.0)), &target, &v, 13.0);
        // A still target: no heading, the angle is not counted.
        acc.push(&agent, &target, &Vec2::zeros(), 10.0);
        let s = acc.finish();
        assert_eq!(s.sector_violations, 1);
        assert_eq!(s.sector_kept, 0.5);
        assert_eq!(s.band_violations, 1);
        assert!((s.range_rms - ((1.0 + 9.0) / 3.0f64).sqrt()).abs() < 1e-12);
        assert!((s.angle_rms_deg - ((400.0 + 180.0 * 180.0) / 2.0f64).sqrt()).abs() < 1e-9);
    }

    #[test]
    fn the_window_starts_at_settle() {
        let spec = StandoffSpec::default(); // 5 s = 250 steps of 0.02 s
        let mut acc = StandoffAccumulator::new(&spec, 10.0, 0.02);
        let v = Vec2::new(1.0, 0.0);
        for _ in 0..250 {
            acc.push(&Vec2::new(100.0, 0.0), &Vec2::zeros(), &v, 100.0);
        }
        assert!(acc.finish().range_rms.is_nan());
        acc.push(&Vec2::new(-10.0, 0.0), &Vec2::zeros(), &v, 10.0);
        let s = acc.finish();
        assert_eq!(
            (s.range_rms, s.sector_kept, s.sector_violations),
            (0.0, 1.0, 0)
        );
    }

    #[test]
    fn bad_fields_are_named() {
        let bad = |s: StandoffSpec| s.validate().unwrap_err().to_string();
        let d = StandoffSpec::default();
        assert!(
            bad(StandoffSpec {
                sector_deg: 0.0,
                ..d
            })
            .contains("standoff.sector_deg")
        );
        assert!(bad(StandoffSpec { band: -1.0, ..d }).contains("standoff.band"));
        assert!(
            bad(StandoffSpec {
                angle_deg: f64::NAN,
                ..d
            })
            .contains("standoff.angle_deg")
        );
        assert!(
            bad(StandoffSpec {
                settle_s: f64::INFINITY,
                ..d
            })
            .contains("standoff.settle_s")
        );
        assert!(d.validate().is_ok());
    }
}
