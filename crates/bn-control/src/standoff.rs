//! Stand-off tracking: hold a set distance and angle from the target,
//! relative to its heading, without circling it (see `docs/standoff.md`).
//!
//! An agent that holds a fixed place relative to the target sees a bearing
//! that hardly changes, so the range is unobservable from bearings and an
//! estimate drifts along the line of sight. The three laws here differ only
//! in how they choose the relative angle of the next step:
//!
//! | law | relative angle `α⁺` aimed at |
//! |---|---|
//! | [`StandoffLaw::Pursuit`] | `θ*`: the naive baseline |
//! | [`StandoffLaw::Weave`] | `θ* + A sin(2π t / T)`, inside the sector |
//! | [`StandoffLaw::Info`] | the first step of the angular motion, of a few, that minimises the predicted position covariance over a short horizon |
//!
//! and share one discretisation-exact step ([`StandoffController`]): the
//! range closes on `d*` as `e^(−k_r dt)` per step, exactly as the exact
//! orbit law's does, and the angle moves towards its aim by at most
//! `k_t dt / ‖d̂‖` rad per step (the orbit law's tangential speed `k_t`
//! relative to the target).
//!
//! Angles are about the target, from its estimated heading `ĥ = v̂_T /
//! ‖v̂_T‖` to the agent, counter-clockwise: `θ* = π` is behind it, `0`
//! ahead of it. While the estimated speed is below
//! [`StandoffController::HEADING_SPEED`] the last heading is held (at first,
//! the direction from the agent to the target: the agent starts "behind").

use bn_estimators::Estimate;
use bn_estimators::math::{Vec2, wrap_angle};

use crate::controller::{ControlInput, Controller};
use crate::error::{ControlError, check_positive};
use crate::gains::Gains;
use crate::information::{self, assumed_covariance, horizon_trace, process_noise};

/// Where the agent is to stay, besides the distance `d*` (the gains'
/// `d_star`): the relative angle `θ*`, the sector `|θ − θ*| ≤ θ_max` and
/// the range band `|D − d*| ≤ δ`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StandoffGeometry {
    /// `θ*` (rad) from the target's heading to the agent, counter-clockwise
    /// (`π`: behind).
    pub angle: f32,
    /// The sector's half-width `θ_max` (rad, in `(0, π]`).
    pub sector: f32,
    /// The range band's half-width `δ` (m).
    pub band: f32,
}

impl StandoffGeometry {
    /// Behind the target (`θ* = π`), sector ±30°, band ±2 m.
    pub fn behind() -> Self {
        Self {
            angle: core::f32::consts::PI,
            sector: 30f32.to_radians(),
            band: 2.0,
        }
    }

    /// Checks every field: finite, `sector ∈ (0, π]`, `band > 0`.
    ///
    /// # Errors
    /// [`ControlError::BadParameter`] naming the field.
    pub fn validated(self) -> Result<Self, ControlError> {
        if !self.angle.is_finite() {
            return Err(ControlError::BadParameter {
                name: "angle",
                value: self.angle,
            });
        }
        check_positive("sector", self.sector)?;
        if self.sector > core::f32::consts::PI {
            return Err(ControlError::BadParameter {
                name: "sector",
                value: self.sector,
            });
        }
        check_positive("band", self.band)?;
        Ok(self)
    }
}

/// The weave: a lateral oscillation of the aimed angle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Weave {
    /// Amplitude `A` (rad, in `(0, θ_max]`).
    pub amplitude: f32,
    /// Period `T` (s).
    pub period: f32,
}

/// The information-seeking choice's settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct InfoSeeking {
    /// Steps `H` the criterion looks ahead (`1..=`[`InfoSeeking::MAX_HORIZON`]).
    pub horizon_steps: u32,
    /// Angular motions compared (odd, `3..=`[`InfoSeeking::MAX_CANDIDATES`]):
    /// turn rates evenly spread over `[−ω_max, ω_max]`, `ω_max = k_t / d*`.
    pub candidates: u32,
    /// The criterion's target acceleration PSD `q` (m²/s³) of its
    /// constant-velocity prediction.
    pub accel_psd: f32,
    /// The criterion's bearing noise σ (rad).
    pub bearing_std: f32,
    /// The fraction of the sector the motions may use (`(0, 1]`): a margin
    /// for the error of the estimated heading.
    pub sector_use: f32,
}

impl InfoSeeking {
    /// The longest horizon.
    pub const MAX_HORIZON: u32 = information::MAX_HORIZON;
    /// The most candidate motions.
    pub const MAX_CANDIDATES: u32 = information::MAX_CANDIDATES;
}

impl Default for InfoSeeking {
    /// `H = 5` steps, 5 motions, `q = 2`, σ = 0.01 rad, 80 % of the
    /// sector (the best of `H` ∈ {5, 10, 25} × use ∈ {0.6, 0.8, 1} on
    /// 100 trials at seed 0 that keeps the sector as well as the others;
    /// see `docs/standoff.md`).
    fn default() -> Self {
        Self {
            horizon_steps: 5,
            candidates: 5,
            accel_psd: 2.0,
            bearing_std: 0.01,
            sector_use: 0.8,
        }
    }
}

/// How a [`StandoffController`] chooses the relative angle it aims at.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum StandoffLaw {
    /// `θ*` itself (`standoff-pursuit`).
    Pursuit,
    /// `θ* + A sin(2π k dt / T)` (`standoff-weave`).
    Weave(Weave),
    /// The information-seeking choice (`standoff-info`).
    Info(InfoSeeking),
}

/// A stand-off law: the range closes on `d*` exactly (`e^(−k_r dt)` per
/// step), the relative angle moves towards the law's aim, and the agent is
/// put there one step ahead:
///
/// ```text
/// ĥ    estimated heading;  α = ∠(−d̂) − ∠ĥ   the agent's relative angle
/// r⁺ = d* + (‖d̂‖ − d*) e^(−k_r dt)
/// α⁺ = α + clamp(wrap(α_aim⁺ − α), ±k_t dt / ‖d̂‖)   with α_aim⁺ the law's
/// u  = (d̂ + v̂_T dt + r⁺ [cos(∠ĥ + α⁺), sin(∠ĥ + α⁺)]) / dt
/// ```
///
/// For pursuit and the weave `α_aim⁺` closes on the aimed angle as
/// `e^(−k_r dt)` per step too. No allocation, no panic; the information
/// criterion costs `candidates × horizon_steps` covariance predictions and
/// updates a step.
///
/// ```
/// use bn_control::{Controller, ControlInput, Gains};
/// use bn_control::standoff::{StandoffController, StandoffGeometry, StandoffLaw};
/// use bn_estimators::{Estimate, math::Vec2};
/// let dt = 0.02;
/// let geometry = StandoffGeometry::behind();
/// let mut ctrl =
///     StandoffController::new(Gains::PAPER, geometry, StandoffLaw::Pursuit, dt).unwrap();
/// // 10 m behind a target heading east at 5 m/s: keep pace.
/// let u = ctrl.control(&ControlInput {
///     step: 0,
///     bearing: Vec2::new(1.0, 0.0),
///     estimate: Estimate::new(Vec2::new(10.0, 0.0), Vec2::new(5.0, 0.0)),
/// });
/// assert!((u - Vec2::new(5.0, 0.0)).norm() < 1e-3);
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StandoffController {
    gains: Gains,
    geometry: StandoffGeometry,
    law: StandoffLaw,
    dt: f32,
    /// `e^(−k_r dt)`.
    decay: f32,
    /// The held heading (unit), once the estimated speed was high enough.
    heading: Option<Vec2>,
}

impl StandoffController {
    /// The estimated target speed (m/s) from which its heading is taken
    /// from `v̂_T`; below it the last heading is held.
    pub const HEADING_SPEED: f32 = 0.5;

    /// The law `law` for gains `gains` (`k_t`: the agent's largest speed
    /// about the target; `k_r`: the range's rate; `d*`: the distance) at
    /// period `dt`.
    ///
    /// # Errors
    /// [`ControlError::BadParameter`] for a bad gain, geometry, `dt` or law
    /// setting (a weave amplitude above the sector, an even candidate
    /// count, ...), naming it.
    pub fn new(
        gains: Gains,
        geometry: StandoffGeometry,
        law: StandoffLaw,
        dt: f32,
    ) -> Result<Self, ControlError> {
        let gains = gains.validated()?;
        let geometry = geometry.validated()?;
        let dt = check_positive("dt", dt)?;
        match law {
            StandoffLaw::Pursuit => {}
            StandoffLaw::Weave(w) => {
                check_positive("amplitude", w.amplitude)?;
                check_positive("period", w.period)?;
                if w.amplitude > geometry.sector {
                    return Err(ControlError::BadParameter {
                        name: "amplitude",
                        value: w.amplitude,
                    });
                }
            }
            StandoffLaw::Info(i) => {
                information::check_counts(i.horizon_steps, "candidates", i.candidates)?;
                check_positive("accel_psd", i.accel_psd)?;
                check_positive("bearing_std", i.bearing_std)?;
                check_positive("sector_use", i.sector_use)?;
                if i.sector_use > 1.0 {
                    return Err(ControlError::BadParameter {
                        name: "sector_use",
                        value: i.sector_use,
                    });
                }
            }
        }
        Ok(Self {
            gains,
            geometry,
            law,
            dt,
            decay: libm::expf(-gains.k_r * dt),
            heading: None,
        })
    }

    /// The geometry the law holds.
    pub fn geometry(&self) -> StandoffGeometry {
        self.geometry
    }

    /// The law.
    pub fn law(&self) -> StandoffLaw {
        self.law
    }

    /// The heading the law uses for `estimate` (and holds for later steps).
    fn update_heading(&mut self, estimate: &Estimate, towards: Vec2) -> Vec2 {
        let v = estimate.target_velocity;
        let speed = v.norm();
        if speed >= Self::HEADING_SPEED && speed.is_finite() {
            let h = v / speed;
            self.heading = Some(h);
            h
        } else {
            self.heading.unwrap_or(towards)
        }
    }

    /// The angle the law aims at for step `k + 1`, from the agent's
    /// relative angle `alpha` now.
    fn aim(&self, step: u32, alpha: f32, range: f32, estimate: &Estimate, heading: f32) -> f32 {
        let g = &self.geometry;
        let close = |aim: f32| aim + wrap_angle(alpha - aim) * self.decay;
        match self.law {
            StandoffLaw::Pursuit => close(g.angle),
            StandoffLaw::Weave(w) => {
                let t = (step + 1) as f32 * self.dt;
                let phase = core::f32::consts::TAU * t / w.period;
                close(g.angle + w.amplitude * libm::sinf(phase))
            }
            StandoffLaw::Info(info) => self.most_informative(info, alpha, range, estimate, heading),
        }
    }

    /// The information-seeking aim: of `candidates` turn rates `ω` in
    /// `[−ω_max, ω_max]`, each held for `H` steps (the angle clipped to
    /// the used part of the sector, the range closing as the law closes
    /// it), the one whose bearings leave the smallest predicted position
    /// covariance trace after `H` steps; its first step's angle. Ties keep
    /// the smaller turn (candidates are tried from `ω = 0` outwards).
    fn most_informative(
        &self,
        info: InfoSeeking,
        alpha: f32,
        range: f32,
        estimate: &Estimate,
        heading: f32,
    ) -> f32 {
        let g = &self.geometry;
        let dt = self.dt;
        let omega_max = self.gains.k_t / self.gains.d_star;
        let d_star = self.gains.d_star;
        let reach = g.sector * info.sector_use;
        let (lo, hi) = (g.angle - reach, g.angle + reach);
        // The relative angle as an unwrapped offset from θ*.
        let alpha = g.angle + wrap_angle(alpha - g.angle);
        let prior = estimate
            .covariance
            .filter(|p| p.iter().all(|x| x.is_finite()))
            .unwrap_or_else(|| assumed_covariance(estimate, range, info.bearing_std));
        let q = process_noise(info.accel_psd, dt);
        let r2 = info.bearing_std * info.bearing_std;
        let mut best = (f32::INFINITY, alpha.clamp(lo, hi));
        for c in 0..info.candidates {
            let omega = information::spread(omega_max, c, info.candidates);
            let mut r = range;
            let mut a = alpha;
            let mut first = None;
            let score = horizon_trace(&prior, &q, r2, dt, info.horizon_steps, |_| {
                r = d_star + (r - d_star) * self.decay;
                a = (a + omega * dt).clamp(lo, hi);
                first.get_or_insert(a);
                (heading + a, r)
            });
            let first = first.unwrap_or(a);
            if score < best.0 {
                best = (score, first);
            }
        }
        best.1
    }
}

impl Controller for StandoffController {
    fn control(&mut self, input: &ControlInput) -> Vec2 {
        let e = &input.estimate;
        let d = e.relative_position;
        let mut range = e.range();
        let towards = if range > 0.0 && range.is_finite() {
            d / range
        } else {
            range = self.gains.d_star;
            input.bearing
        };
        let h = self.update_heading(e, towards);
        let heading = libm::atan2f(h.y, h.x);
        // The agent's relative angle: from the heading to −d̂.
        let alpha = wrap_angle(libm::atan2f(-towards.y, -towards.x) - heading);
        let aim = self.aim(input.step, alpha, range, e, heading);
        let max_turn = self.gains.k_t * self.dt / range.max(1e-3);
        let next_angle = alpha + wrap_angle(aim - alpha).clamp(-max_turn, max_turn);
        let d_star = self.gains.d_star;
        let next_range = d_star + (range - d_star) * self.decay;
        let (s, c) = libm::sincosf(heading + next_angle);
        let offset = Vec2::new(c, s) * next_range;
        (towards * range + e.target_velocity * self.dt + offset) / self.dt
    }

    fn reset(&mut self) {
        self.heading = None;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use bn_estimators::observation::Covariance;

    const DT: f32 = 0.02;

    fn controller(law: StandoffLaw) -> StandoffController {
        StandoffController::new(Gains::PAPER, StandoffGeometry::behind(), law, DT).unwrap()
    }

    /// Runs a law in closed loop with perfect estimates of a target moving
    /// east at 5 m/s; returns the final range and relative angle (rad),
    /// and the largest |angle − π| after step `settle`.
    fn run(law: StandoffLaw, start: Vec2, steps: u32, settle: u32) -> (f32, f32, f32) {
        let mut ctrl = controller(law);
        let v = Vec2::new(5.0, 0.0);
        let mut target = Vec2::zeros();
        let mut agent = start;
        let mut worst: f32 = 0.0;
        let mut angle = 0.0;
        for k in 0..steps {
            let d = target - agent;
            let p = Covariance::identity() * 4.0;
            let u = ctrl.control(&ControlInput {
                step: k,
                bearing: d / d.norm(),
                estimate: Estimate::new(d, v).with_covariance(p),
            });
            agent += u * DT;
            target += v * DT;
            let q = agent - target;
            angle = wrap_angle(libm::atan2f(q.y, q.x));
            if k >= settle {
                worst = worst.max((wrap_angle(angle - core::f32::consts::PI)).abs());
            }
        }
        ((target - agent).norm(), angle, worst)
    }

    #[test]
    fn pursuit_settles_behind_the_target_at_the_distance() {
        // From ahead and to the side of the target: it goes round to behind.
        let (range, angle, worst) = run(StandoffLaw::Pursuit, Vec2::new(12.0, 6.0), 300, 100);
        assert!((range - 10.0).abs() < 1e-3, "{range}");
        assert!(
            (wrap_angle(angle - core::f32::consts::PI)).abs() < 1e-3,
            "{angle}"
        );
        assert!(worst < 1e-2, "{worst}");
    }

    #[test]
    fn the_weave_stays_inside_its_amplitude() {
        let weave = StandoffLaw::Weave(Weave {
            amplitude: 20f32.to_radians(),
            period: 2.0,
        });
        let (range, _, worst) = run(weave, Vec2::new(-10.0, 0.0), 500, 100);
        assert!((range - 10.0).abs() < 1e-3, "{range}");
        assert!(worst <= 20.5f32.to_radians(), "{}", worst.to_degrees());
        assert!(worst > 15f32.to_radians(), "{}", worst.to_degrees());
    }

    #[test]
    fn the_information_law_moves_across_the_line_of_sight_inside_the_sector() {
        let info = StandoffLaw::Info(InfoSeeking::default());
        let (range, _, worst) = run(info, Vec2::new(-10.0, 0.0), 500, 50);
        assert!((range - 10.0).abs() < 1e-2, "{range}");
        // It uses the sector (an elongated covariance rewards a lateral
        // move) and keeps within 80 % of it.
        assert!(worst <= 24.1f32.to_radians(), "{}", worst.to_degrees());
        let mut ctrl = controller(info);
        // A covariance long along the line of sight (east): the law turns.
        let mut p = Covariance::zeros();
        p[(0, 0)] = 100.0;
        p[(1, 1)] = 0.01;
        p[(2, 2)] = 1.0;
        p[(3, 3)] = 1.0;
        let u = ctrl.control(&ControlInput {
            step: 0,
            bearing: Vec2::new(1.0, 0.0),
            estimate: Estimate::new(Vec2::new(10.0, 0.0), Vec2::new(5.0, 0.0)).with_covariance(p),
        });
        assert!(u.y.abs() > 10.0, "{u:?}");
    }

    #[test]
    fn a_still_target_keeps_the_first_heading() {
        let mut ctrl = controller(StandoffLaw::Pursuit);
        let u = ctrl.control(&ControlInput {
            step: 0,
            bearing: Vec2::new(0.0, 1.0),
            estimate: Estimate::new(Vec2::new(0.0, 10.0), Vec2::zeros()),
        });
        assert!(u.norm() < 1e-3, "{u:?}");
        assert!(u.iter().all(|x| x.is_finite()));
        // A degenerate estimate (on the agent) still gives a finite command.
        let u = ctrl.control(&ControlInput {
            step: 1,
            bearing: Vec2::new(0.0, 1.0),
            estimate: Estimate::new(Vec2::zeros(), Vec2::zeros()),
        });
        assert!(u.iter().all(|x| x.is_finite()), "{u:?}");
    }

    #[test]
    fn rejects_bad_settings() {
        let g = StandoffGeometry::behind();
        let new = |g, law| StandoffController::new(Gains::PAPER, g, law, DT);
        let wide = StandoffLaw::Weave(Weave {
            amplitude: 1.0,
            period: 2.0,
        });
        assert!(new(g, wide).is_err());
        let even = StandoffLaw::Info(InfoSeeking {
            candidates: 4,
            ..InfoSeeking::default()
        });
        assert!(new(g, even).is_err());
        let long = StandoffLaw::Info(InfoSeeking {
            horizon_steps: 0,
            ..InfoSeeking::default()
        });
        assert!(new(g, long).is_err());
        let bad = StandoffGeometry { sector: 4.0, ..g };
        assert!(new(bad, StandoffLaw::Pursuit).is_err());
        let bad = StandoffGeometry {
            angle: f32::NAN,
            ..g
        };
        assert!(new(bad, StandoffLaw::Pursuit).is_err());
        assert!(StandoffController::new(Gains::PAPER, g, StandoffLaw::Pursuit, 0.0).is_err());
    }
}
