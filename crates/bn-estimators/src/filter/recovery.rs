//! Divergence detection and recovery for every filter: [`Recovering`]
//! wraps a filter, checks each estimate it returns, and re-initialises the
//! track on the current bearing when the filter has run away.
//!
//! # The test
//! A step's result is *diverged* when any of these holds
//! ([`RecoveryParams`] holds the thresholds):
//! 1. the filter failed numerically ([`EstimatorError::NumericalFailure`]:
//!    an indefinite covariance, a zero range);
//! 2. the estimated range `‖d̂‖` exceeds [`max_range`](RecoveryParams::max_range)
//!    (default 10⁴ m), the speed `‖v̂_T‖` exceeds
//!    [`max_speed`](RecoveryParams::max_speed) (10³ m/s), or the position
//!    spread `√(P_xx + P_yy)` exceeds [`max_position_std`](RecoveryParams::max_position_std)
//!    (10³ m): estimates no vehicle can act on;
//! 3. the bearings disagree with the estimate: of the last
//!    [`window`](RecoveryParams::window) steps that had a bearing, at least
//!    [`misses`](RecoveryParams::misses) saw it outside the estimate's own
//!    gate, `ψ² / (σ⊥²/r² + σ_β²) > gate`, where `ψ` is the angle between the
//!    measured bearing and `d̂`, `r = ‖d̂‖` and `σ⊥²` the estimate's position
//!    variance across the bearing (a bearing behind the estimate, `ψ > 90°`,
//!    is always a miss). A filter that gates every bearing out, or whose
//!    track sits where no bearing points, fails this test.
//!
//! A non-finite agent position ([`EstimatorError::NonFiniteObservation`])
//! is not a divergence: the error is passed on as it is.
//!
//! # The recovery
//! The filter is restarted on its prior ([`Restart::restart_at`]): the
//! prior's covariance, zero velocity, and the mean position on the
//! measured bearing (or, in a step without one, the last bearing that
//! was measured) at the prior's range at the first step, `‖p̂_T(0) −
//! p_A(0)‖`, the one quantity a bearing does not give. The same
//! observation is then stepped again as the restarted filter's first, so
//! the step returns the new track's estimate. Re-initialisations are
//! counted ([`Estimator::reinitialisations`]). No estimate beyond the
//! bounds of test 2 is ever returned: a step whose restarted estimate
//! still fails them returns [`EstimatorError::NumericalFailure`]`("diverged
//! estimate")` (a caller holds its last good estimate).
//!
//! With an exact sensor the test never fires on the project's scenarios,
//! and a wrapped filter returns bit-identical estimates (`check-numbers`);
//! the cost is a few multiplications a step.

use super::config::Matrix;
use crate::error::EstimatorError;
use crate::estimator::Estimator;
use crate::math::{Real, Vec2, is_finite};
use crate::observation::{Estimate, Observation};

/// The largest latency the test retrodicts over (steps).
const MAX_LATENCY: usize = 31;

/// A filter that can be restarted on a new prior position.
pub trait Restart: Estimator {
    /// The prior mean of the target position `p̂_T(0)` it was built with.
    fn prior_position(&self) -> Vec2;

    /// Restarts the filter on its prior (covariance, zero velocity) with
    /// the mean position at `position` (world frame): its next step is a
    /// first step. Counters the filter keeps itself (its own
    /// re-initialisations) are kept.
    fn restart_at(&mut self, position: Vec2);
}

/// The thresholds of the divergence test (see the module docs).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RecoveryParams {
    /// The largest range `‖d̂‖` returned (m).
    pub max_range: Real,
    /// The largest target speed `‖v̂_T‖` returned (m/s).
    pub max_speed: Real,
    /// The largest position spread `√(P_xx + P_yy)` returned (m).
    pub max_position_std: Real,
    /// Steps with a bearing over which misses are counted (1 to 32).
    pub window: u32,
    /// Misses in the window that make a divergence (1 to `window`).
    pub misses: u32,
    /// The gate on `ψ² / (σ⊥²/r² + σ_β²)` (χ², one degree of freedom).
    pub gate: Real,
    /// The bearing noise `σ_β` the gate assumes (rad): the filter's own.
    pub bearing_std: Real,
    /// The latency of the filter's bearings (steps, at most 31), for a
    /// filter that models it itself ([`Ekf::with_latency`](super::Ekf::with_latency),
    /// the nonholonomic EKF): test 3 then compares each bearing with the
    /// estimate retrodicted by `latency_steps · dt`, seen from where the
    /// agent was. 0 (the default) for a filter without latency or behind
    /// [`Delayed`](super::Delayed).
    pub latency_steps: u32,
    /// The control period `dt` (s), for the retrodiction (unused at zero
    /// latency).
    pub dt: Real,
}

impl RecoveryParams {
    /// Default largest range: 10 km.
    pub const DEFAULT_MAX_RANGE: Real = 1.0e4;
    /// Default largest speed: 1 km/s.
    pub const DEFAULT_MAX_SPEED: Real = 1.0e3;
    /// Default largest position spread: 1 km.
    pub const DEFAULT_MAX_POSITION_STD: Real = 1.0e3;
    /// Default window: 20 bearings.
    pub const DEFAULT_WINDOW: u32 = 20;
    /// Default misses: 15 of the window.
    pub const DEFAULT_MISSES: u32 = 15;
    /// Default gate: 30, the filters' own outlier gate.
    pub const DEFAULT_GATE: Real = 30.0;

    /// The defaults above for a filter that assumes bearing noise
    /// `bearing_std`.
    pub const fn new(bearing_std: Real) -> Self {
        Self {
            max_range: Self::DEFAULT_MAX_RANGE,
            max_speed: Self::DEFAULT_MAX_SPEED,
            max_position_std: Self::DEFAULT_MAX_POSITION_STD,
            window: Self::DEFAULT_WINDOW,
            misses: Self::DEFAULT_MISSES,
            gate: Self::DEFAULT_GATE,
            bearing_std,
            latency_steps: 0,
            dt: 0.0,
        }
    }

    /// These thresholds for a filter that models a latency of
    /// `latency_steps` at period `dt` itself.
    pub const fn with_latency(self, latency_steps: u32, dt: Real) -> Self {
        Self {
            latency_steps,
            dt,
            ..self
        }
    }

    /// The parameters, checked: the bounds, the gate and the noise finite
    /// and positive, `1 ≤ misses ≤ window ≤ 32`.
    pub fn validated(self) -> Result<Self, EstimatorError> {
        let positive = |name: &'static str, value: Real| {
            if value.is_finite() && value > 0.0 {
                Ok(())
            } else {
                Err(EstimatorError::BadGain { name, value })
            }
        };
        positive("max_range", self.max_range)?;
        positive("max_speed", self.max_speed)?;
        positive("max_position_std", self.max_position_std)?;
        positive("recovery gate", self.gate)?;
        positive("bearing_std", self.bearing_std)?;
        if !(1..=32).contains(&self.window) {
            return Err(EstimatorError::BadGain {
                name: "recovery window",
                value: self.window as Real,
            });
        }
        if self.latency_steps as usize > MAX_LATENCY {
            return Err(EstimatorError::BadGain {
                name: "latency_steps",
                value: self.latency_steps as Real,
            });
        }
        if self.latency_steps > 0 {
            crate::error::check_dt(self.dt)?;
        }
        if !(1..=self.window).contains(&self.misses) {
            return Err(EstimatorError::BadGain {
                name: "recovery misses",
                value: self.misses as Real,
            });
        }
        Ok(self)
    }
}

/// A filter behind the divergence test, restarted when it runs away (see
/// the module docs).
///
/// ```
/// use bn_estimators::filter::{Ekf, FilterConfig, Recovering, RecoveryParams};
/// use bn_estimators::{Estimator, Observation, math::Vec2};
/// let config = FilterConfig::new(0.02, Vec2::new(5.0, 0.0));
/// let mut f = Recovering::new(Ekf::new(config)?, RecoveryParams::new(0.01))?;
/// let e = f.step(&Observation {
///     bearing: Vec2::new(-1.0, 0.0),
///     agent_velocity: Vec2::zeros(),
///     agent_position: Vec2::new(15.0, 0.0),
/// })?;
/// assert!(e.is_finite());
/// assert_eq!(f.reinitialisations(), 0);
/// # Ok::<(), bn_estimators::EstimatorError>(())
/// ```
#[derive(Debug, Clone, PartialEq)]
pub struct Recovering<F> {
    filter: F,
    params: RecoveryParams,
    /// The range the track restarts at (the prior's at the first step).
    restart_range: Real,
    /// The last measured unit bearing (zero before the first).
    last_bearing: Vec2,
    /// The last `window` bearings' misses, newest in bit 0.
    misses: u32,
    started: bool,
    restarts: u32,
    /// The last `MAX_LATENCY + 1` agent positions (with a latency).
    positions: [Vec2; MAX_LATENCY + 1],
    steps_seen: usize,
    /// `false`: [`off`](Self::off), every step passed through.
    active: bool,
}

impl<F: Restart> Recovering<F> {
    /// `filter` behind the test of `params` (checked).
    pub fn new(filter: F, params: RecoveryParams) -> Result<Self, EstimatorError> {
        Ok(Self {
            filter,
            params: params.validated()?,
            restart_range: 0.0,
            last_bearing: Vec2::zeros(),
            misses: 0,
            started: false,
            restarts: 0,
            positions: [Vec2::zeros(); MAX_LATENCY + 1],
            steps_seen: 0,
            active: true,
        })
    }

    /// `filter` with recovery switched off: every step is the filter's own
    /// (one branch a step).
    pub fn off(filter: F) -> Self {
        Self {
            filter,
            params: RecoveryParams::new(1.0),
            restart_range: 0.0,
            last_bearing: Vec2::zeros(),
            misses: 0,
            started: false,
            restarts: 0,
            positions: [Vec2::zeros(); MAX_LATENCY + 1],
            steps_seen: 0,
            active: false,
        }
    }

    /// Whether the divergence test runs.
    pub fn is_active(&self) -> bool {
        self.active
    }

    /// The wrapped filter.
    pub fn filter(&self) -> &F {
        &self.filter
    }

    /// The wrapped filter, by value.
    pub fn into_inner(self) -> F {
        self.filter
    }

    /// The thresholds.
    pub fn params(&self) -> &RecoveryParams {
        &self.params
    }

    /// Whether `e` is outside the bounds of test 2.
    fn out_of_bounds(&self, e: &Estimate) -> bool {
        let p = &self.params;
        let d = e.relative_position;
        let v = e.target_velocity;
        let spread = e.covariance.map_or(0.0, |c| c[(0, 0)] + c[(1, 1)]);
        !(d.x * d.x + d.y * d.y <= p.max_range * p.max_range
            && v.x * v.x + v.y * v.y <= p.max_speed * p.max_speed
            && spread <= p.max_position_std * p.max_position_std)
    }

    /// Whether the unit bearing `b` is outside `e`'s gate (test 3); with a
    /// latency, `e` is retrodicted and seen from where the agent was
    /// (`shift`: that origin's offset from today's agent position).
    fn is_miss(&self, e: &Estimate, b: &Vec2, shift: &Vec2) -> bool {
        let lag = self.params.latency_steps as Real * self.params.dt;
        let d = e.relative_position - e.target_velocity * lag - shift;
        let r2 = d.x * d.x + d.y * d.y;
        let along = b.x * d.x + b.y * d.y;
        if !(along > 0.0 && r2 > 0.0) {
            return true;
        }
        // ψ from its tangent: across / along, both scaled by r.
        let across = b.x * d.y - b.y * d.x;
        let psi = libm::atan2f(across, along);
        let var_across = e.covariance.map_or(0.0, |c| across_variance(&c, &d));
        let s = var_across / r2 + self.params.bearing_std * self.params.bearing_std;
        psi * psi > self.params.gate * s
    }

    /// Counts this step's bearing (`miss` or not) in the window and says
    /// whether the window now holds a divergence.
    fn count(&mut self, miss: bool) -> bool {
        let w = self.params.window;
        let mask = if w == 32 { u32::MAX } else { (1u32 << w) - 1 };
        self.misses = ((self.misses << 1) | u32::from(miss)) & mask;
        self.misses.count_ones() >= self.params.misses
    }

    /// Restarts the filter on `obs` and steps it again.
    fn recover(&mut self, obs: &Observation) -> Result<Estimate, EstimatorError> {
        let direction = if self.last_bearing != Vec2::zeros() {
            self.last_bearing
        } else {
            let d = self.filter.prior_position() - obs.agent_position;
            let n = libm::sqrtf(d.x * d.x + d.y * d.y);
            if n > 0.0 && n.is_finite() {
                d / n
            } else {
                Vec2::new(1.0, 0.0)
            }
        };
        self.filter
            .restart_at(obs.agent_position + direction * self.restart_range);
        self.restarts = self.restarts.saturating_add(1);
        self.misses = 0;
        let e = self.filter.step(obs)?;
        if self.out_of_bounds(&e) {
            return Err(EstimatorError::NumericalFailure("diverged estimate"));
        }
        Ok(e)
    }
}

/// `uᵀ P_pos u · r²` for the unit `u` across `d` (`u = (−d_y, d_x)/r`).
#[inline]
fn across_variance(c: &Matrix, d: &Vec2) -> Real {
    c[(0, 0)] * d.y * d.y - 2.0 * c[(0, 1)] * d.x * d.y + c[(1, 1)] * d.x * d.x
}

impl<F: Restart> Estimator for Recovering<F> {
    fn step(&mut self, obs: &Observation) -> Result<Estimate, EstimatorError> {
        if !self.active {
            return self.filter.step(obs);
        }
        if !self.started {
            let d = self.filter.prior_position() - obs.agent_position;
            let r = libm::sqrtf(d.x * d.x + d.y * d.y);
            if r.is_finite() && r > 0.0 {
                self.restart_range = r.min(self.params.max_range);
                self.started = true;
            }
        }
        let n = self.params.latency_steps as usize;
        let k = self.steps_seen;
        self.steps_seen = k.saturating_add(1);
        let mut shift = Vec2::zeros();
        let mut bearing = unit_bearing(obs);
        if n > 0 {
            self.positions[k % (MAX_LATENCY + 1)] = obs.agent_position;
            let origin = self.positions[k.wrapping_sub(n) % (MAX_LATENCY + 1)];
            shift = origin - obs.agent_position;
            if k < n || !is_finite(&shift) {
                bearing = None;
            }
        }
        if let Some(b) = bearing {
            self.last_bearing = b;
        }
        let result = self.filter.step(obs);
        // The bounds are tested once: a step beyond them has diverged, and
        // is never returned.
        let mut beyond = false;
        let diverged = match &result {
            Err(EstimatorError::NumericalFailure(_)) => true,
            Err(_) => false,
            Ok(e) => {
                beyond = self.out_of_bounds(e);
                beyond
                    || match bearing {
                        Some(b) => {
                            let miss = self.is_miss(e, &b, &shift);
                            self.count(miss)
                        }
                        None => false,
                    }
            }
        };
        if diverged && self.started {
            return self.recover(obs);
        }
        if beyond {
            return Err(EstimatorError::NumericalFailure("diverged estimate"));
        }
        result
    }

    fn reset(&mut self) {
        self.filter.reset();
        self.restart_range = 0.0;
        self.last_bearing = Vec2::zeros();
        self.misses = 0;
        self.started = false;
        self.restarts = 0;
        self.positions = [Vec2::zeros(); MAX_LATENCY + 1];
        self.steps_seen = 0;
    }

    fn reinitialisations(&self) -> u32 {
        self.restarts
            .saturating_add(self.filter.reinitialisations())
    }
}

/// The observation's unit bearing, when it has a usable one (finite,
/// non-zero, from a finite agent position).
#[inline]
fn unit_bearing(obs: &Observation) -> Option<Vec2> {
    let b = obs.bearing;
    let n2 = b.x * b.x + b.y * b.y;
    (is_finite(&obs.agent_position) && n2 > 0.0 && n2.is_finite()).then(|| b / libm::sqrtf(n2))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::filter::{Ekf, FilterConfig};

    fn config() -> FilterConfig {
        FilterConfig::new(0.02, Vec2::new(5.0, 0.0))
    }

    /// An agent circling a still target at the origin, radius 10.
    fn orbit(k: usize, bearing_error: Real) -> Observation {
        let a = k as Real * 0.02 * 0.5;
        let agent = Vec2::new(10.0 * libm::cosf(a), 10.0 * libm::sinf(a));
        let b = (-agent).normalize();
        let (s, c) = libm::sincosf(bearing_error);
        Observation {
            bearing: Vec2::new(c * b.x - s * b.y, s * b.x + c * b.y),
            agent_velocity: Vec2::zeros(),
            agent_position: agent,
        }
    }

    #[test]
    fn a_healthy_filter_is_untouched_bit_for_bit() {
        let mut plain = Ekf::new(config()).unwrap();
        let mut guarded =
            Recovering::new(Ekf::new(config()).unwrap(), RecoveryParams::new(0.01)).unwrap();
        for k in 0..500 {
            let obs = orbit(k, 0.0);
            assert_eq!(plain.step(&obs), guarded.step(&obs), "step {k}");
        }
        assert_eq!(guarded.reinitialisations(), 0);
    }

    #[test]
    fn a_track_the_bearings_deny_is_reinitialised_on_the_bearing() {
        // A filter sure of itself (no process noise, a tight prior on the
        // true target) that then sees bearings to a target 90° away: it
        // gates every one of them out and would predict alone for ever.
        let sure = FilterConfig {
            accel_psd: 0.0,
            position_std: 0.01,
            velocity_std: 0.01,
            initial_position: Vec2::zeros(),
            ..config()
        };
        let mut plain = Ekf::new(sure).unwrap();
        let mut f = Recovering::new(Ekf::new(sure).unwrap(), RecoveryParams::new(0.01)).unwrap();
        for k in 0..100 {
            f.step(&orbit(k, 0.0)).unwrap();
            plain.step(&orbit(k, 0.0)).unwrap();
        }
        let mut restarted_at = None;
        for k in 100..200 {
            let obs = orbit(k, 1.5);
            let e = f.step(&obs).unwrap();
            let stuck = plain.step(&obs).unwrap();
            if restarted_at.is_none() && f.reinitialisations() == 0 {
                assert_eq!(
                    e, stuck,
                    "step {k}: before the restart the filter is as it was"
                );
            }
            if f.reinitialisations() > 0 && restarted_at.is_none() {
                restarted_at = Some(k);
                // The new track lies on the measured bearing, at the
                // prior's first range (10 m).
                let b = obs.bearing;
                let d = e.relative_position;
                assert!(
                    (b.x * d.y - b.y * d.x).abs() / d.norm() < 1e-3,
                    "{d:?} vs {b:?}"
                );
                assert!((d.norm() - 10.0).abs() < 0.1, "{}", d.norm());
            }
        }
        // 15 misses of a window of 20: the 15th step after the turn.
        assert_eq!(restarted_at, Some(114));
        // The turned bearings meet in no one point, so the sure filter
        // keeps losing them: a restart at most every 15 bearings.
        assert!((1..=86 / 15 + 1).contains(&f.reinitialisations()));
    }

    /// A filter that runs away after a few steps.
    #[derive(Debug, Clone, PartialEq)]
    struct Runaway {
        prior: Vec2,
        position: Vec2,
        steps: u32,
    }

    impl Estimator for Runaway {
        fn step(&mut self, obs: &Observation) -> Result<Estimate, EstimatorError> {
            self.steps += 1;
            if self.steps > 3 {
                self.position *= 1.0e6;
            }
            Ok(Estimate::new(
                self.position - obs.agent_position,
                Vec2::zeros(),
            ))
        }
        fn reset(&mut self) {
            self.position = self.prior;
            self.steps = 0;
        }
    }

    impl Restart for Runaway {
        fn prior_position(&self) -> Vec2 {
            self.prior
        }
        fn restart_at(&mut self, position: Vec2) {
            self.position = position;
            self.steps = 0;
        }
    }

    #[test]
    fn an_estimate_beyond_the_bounds_is_never_returned() {
        let prior = Vec2::new(5.0, 1.0);
        let filter = Runaway {
            prior,
            position: prior,
            steps: 0,
        };
        let mut f = Recovering::new(filter, RecoveryParams::new(0.01)).unwrap();
        for k in 0..100 {
            let obs = orbit(k, 0.0);
            if let Ok(e) = f.step(&obs) {
                assert!(e.relative_position.norm() <= RecoveryParams::DEFAULT_MAX_RANGE);
            }
        }
        assert!(f.reinitialisations() >= 20, "{}", f.reinitialisations());
        f.reset();
        assert_eq!(f.reinitialisations(), 0);
    }

    #[test]
    fn bad_thresholds_are_named() {
        let p = RecoveryParams::new(0.01);
        for (bad, name) in [
            (
                RecoveryParams {
                    max_range: 0.0,
                    ..p
                },
                "max_range",
            ),
            (RecoveryParams { window: 33, ..p }, "recovery window"),
            (RecoveryParams { misses: 0, ..p }, "recovery misses"),
            (RecoveryParams { misses: 21, ..p }, "recovery misses"),
            (
                RecoveryParams {
                    bearing_std: Real::NAN,
                    ..p
                },
                "bearing_std",
            ),
        ] {
            match bad.validated() {
                Err(EstimatorError::BadGain { name: got, .. }) => assert_eq!(got, name),
                other => panic!("{other:?}"),
            }
        }
    }
}
