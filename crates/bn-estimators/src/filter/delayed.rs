//! Bearing latency for any filter: [`Delayed`] runs a filter `n` steps
//! behind, on each bearing with the agent position it was taken from, and
//! brings its estimate forward to the present by the constant-velocity
//! model.
//!
//! A sensor whose bearing arrives `n` steps late hands the filter, at step
//! `k`, the bearing of step `k − n`, taken from the agent's position of
//! that step. A filter that corrects with it as if it were taken now, from
//! here, sees a bearing off by the agent's motion over `n` steps: on an
//! orbit of 10 m at 5 m/s, 2 steps of 0.02 s turn the line of sight by
//! about 1°, a bias the filter reads as a wrong range.
//!
//! [`Ekf::with_latency`](super::Ekf::with_latency) and the
//! [`NonholonomicEkf`](super::NonholonomicEkf) model the latency in their
//! measurement (the target retrodicted, the old agent position); every
//! other filter gets it from this wrapper: at step `k ≥ n` the filter steps
//! on `(φ(k), u(k − n − 1), p_A(k − n))`, its estimate is of the target at
//! `k − n`, and the returned estimate is that state predicted `n·dt`
//! forward, `x(k) = F(n·dt) x(k − n)`, `P(k) = F P Fᵀ + Q(n·dt)` with the
//! filter's own white-acceleration density (for the IMM's turning mode this
//! forward prediction is the straight-line one). Before step `n` there is
//! no bearing yet, and the estimate is the prior. The agent's past
//! positions and velocities are kept in fixed rings (no heap).

use super::config::{FilterConfig, Matrix, State};
use super::cv::ConstantVelocity;
use super::gaussian::{check_agent_position, estimate_of};
use crate::error::EstimatorError;
use crate::estimator::Estimator;
use crate::math::{Real, Vec2};
use crate::observation::{Estimate, Observation};

/// The largest latency [`Delayed`] takes (steps).
pub const MAX_DELAY: usize = 31;

/// A filter run `n` steps behind a late sensor (see the module docs).
///
/// ```
/// use bn_estimators::filter::{Delayed, FilterConfig, Ukf, UnscentedParams};
/// use bn_estimators::{Estimator, Observation, math::Vec2};
/// let config = FilterConfig::new(0.02, Vec2::new(5.0, 0.0));
/// let mut f = Delayed::new(Ukf::new(config, UnscentedParams::default())?, &config, 2)?;
/// let e = f.step(&Observation {
///     bearing: Vec2::new(-1.0, 0.0),
///     agent_velocity: Vec2::zeros(),
///     agent_position: Vec2::new(15.0, 0.0),
/// })?;
/// assert!(e.is_finite());
/// # Ok::<(), bn_estimators::EstimatorError>(())
/// ```
#[derive(Debug, Clone, PartialEq)]
pub struct Delayed<F> {
    filter: F,
    latency: usize,
    prior_state: State,
    prior_covariance: Matrix,
    /// `F(n·dt)`.
    forward: Matrix,
    /// `Q(n·dt)`.
    forward_noise: Matrix,
    positions: [Vec2; MAX_DELAY + 1],
    velocities: [Vec2; MAX_DELAY + 1],
    steps_seen: usize,
}

impl<F: Estimator> Delayed<F> {
    /// `filter` (built with `config`, whose prior and motion model this
    /// uses) behind a latency of `latency` steps (at most [`MAX_DELAY`]).
    pub fn new(filter: F, config: &FilterConfig, latency: usize) -> Result<Self, EstimatorError> {
        let config = config.validated()?;
        if latency > MAX_DELAY {
            return Err(EstimatorError::BadGain {
                name: "latency_steps",
                value: latency as Real,
            });
        }
        let model = ConstantVelocity::new(latency as Real * config.dt, config.accel_psd);
        Ok(Self {
            filter,
            latency,
            prior_state: config.initial_state(),
            prior_covariance: config.initial_covariance(),
            forward: model.transition(),
            forward_noise: model.process_noise(),
            positions: [Vec2::zeros(); MAX_DELAY + 1],
            velocities: [Vec2::zeros(); MAX_DELAY + 1],
            steps_seen: 0,
        })
    }

    /// The wrapped filter (its state is `n` steps old).
    pub fn filter(&self) -> &F {
        &self.filter
    }

    /// The latency (steps).
    pub fn latency(&self) -> usize {
        self.latency
    }
}

impl<F: Estimator> Estimator for Delayed<F> {
    fn step(&mut self, obs: &Observation) -> Result<Estimate, EstimatorError> {
        if self.latency == 0 {
            return self.filter.step(obs);
        }
        let ring = MAX_DELAY + 1;
        let k = self.steps_seen;
        self.positions[k % ring] = obs.agent_position;
        self.velocities[k % ring] = obs.agent_velocity;
        self.steps_seen = k.saturating_add(1);
        if k < self.latency {
            check_agent_position(obs)?;
            return Ok(estimate_of(
                &self.prior_state,
                &self.prior_covariance,
                &obs.agent_position,
            ));
        }
        let then = (k - self.latency) % ring;
        let past = Observation {
            bearing: obs.bearing,
            agent_velocity: self.velocities[then],
            agent_position: self.positions[then],
        };
        let e = self.filter.step(&past)?;
        check_agent_position(obs)?;
        let p = e.target_position(&past.agent_position);
        let x = State::new(p.x, p.y, e.target_velocity.x, e.target_velocity.y);
        let x = self.forward * x;
        let forward = match e.covariance {
            Some(c) => {
                let c = self.forward * c * self.forward.transpose() + self.forward_noise;
                Some(super::gaussian::symmetrised(&c))
            }
            None => None,
        };
        let d = Vec2::new(x[0] - obs.agent_position.x, x[1] - obs.agent_position.y);
        let out = Estimate::new(d, Vec2::new(x[2], x[3]));
        Ok(match forward {
            Some(c) => out.with_covariance(c),
            None => out,
        })
    }

    fn reset(&mut self) {
        self.filter.reset();
        self.positions = [Vec2::zeros(); MAX_DELAY + 1];
        self.velocities = [Vec2::zeros(); MAX_DELAY + 1];
        self.steps_seen = 0;
    }

    fn reinitialisations(&self) -> u32 {
        self.filter.reinitialisations()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::filter::{Ekf, Ukf, UnscentedParams};

    /// An agent circling a target moving at (0.5, 0.2) m/s; the bearing of
    /// step `k` arrives `n` steps late.
    fn late(k: usize, n: usize) -> Observation {
        let at = |k: usize| {
            let t = k as Real * 0.02;
            let target = Vec2::new(0.5 * t, 0.2 * t);
            let agent = target + Vec2::new(10.0 * libm::cosf(t), 10.0 * libm::sinf(t));
            (target, agent)
        };
        let (_, agent) = at(k);
        let bearing = if k >= n {
            let (target, then) = at(k - n);
            (target - then).normalize()
        } else {
            Vec2::new(Real::NAN, Real::NAN)
        };
        Observation {
            bearing,
            agent_velocity: Vec2::zeros(),
            agent_position: agent,
        }
    }

    fn config() -> FilterConfig {
        FilterConfig::new(0.02, Vec2::new(3.0, 1.0))
    }

    #[test]
    fn zero_latency_is_the_filter_itself_bit_for_bit() {
        let mut plain = Ukf::new(config(), UnscentedParams::default()).unwrap();
        let mut delayed = Delayed::new(
            Ukf::new(config(), UnscentedParams::default()).unwrap(),
            &config(),
            0,
        )
        .unwrap();
        for k in 0..300 {
            let obs = late(k, 0);
            assert_eq!(plain.step(&obs), delayed.step(&obs), "step {k}");
        }
    }

    /// The final position error of `f` on `n` steps of latency.
    fn final_error(f: &mut impl Estimator, n: usize) -> Real {
        let mut e = Estimate::UNAVAILABLE;
        let steps = 1500;
        for k in 0..steps {
            e = f.step(&late(k, n)).unwrap();
        }
        let t = (steps - 1) as Real * 0.02;
        let target = Vec2::new(0.5 * t, 0.2 * t);
        (e.target_position(&late(steps - 1, n).agent_position) - target).norm()
    }

    #[test]
    fn a_late_bearing_is_used_from_where_it_was_taken() {
        let n = 5;
        let ukf = || Ukf::new(config(), UnscentedParams::default()).unwrap();
        let unaware = final_error(&mut ukf(), n);
        let delayed = final_error(&mut Delayed::new(ukf(), &config(), n).unwrap(), n);
        let retrodicted = final_error(&mut Ekf::with_latency(config(), n).unwrap(), n);
        assert!(delayed < 0.05, "delayed {delayed}");
        assert!(
            unaware > 5.0 * delayed,
            "unaware {unaware} vs delayed {delayed}"
        );
        // As good as the EKF's own retrodiction, to a few centimetres.
        assert!(
            (delayed - retrodicted).abs() < 0.05,
            "{delayed} vs {retrodicted}"
        );
    }

    #[test]
    fn before_the_first_late_bearing_the_estimate_is_the_prior() {
        let mut f = Delayed::new(
            Ukf::new(config(), UnscentedParams::default()).unwrap(),
            &config(),
            3,
        )
        .unwrap();
        for k in 0..3 {
            let obs = late(k, 3);
            let e = f.step(&obs).unwrap();
            assert_eq!(e.target_position(&obs.agent_position), Vec2::new(3.0, 1.0));
        }
        assert!(
            Delayed::new(
                Ukf::new(config(), UnscentedParams::default()).unwrap(),
                &config(),
                MAX_DELAY + 1
            )
            .is_err()
        );
    }
}
