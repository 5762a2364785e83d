//! The unscented Kalman filter on the bearing angle, Cartesian
//! constant-velocity state.

use super::config::{FilterConfig, Matrix, State};
use super::cv::ConstantVelocity;
use super::gaussian::{
    check_agent_position, check_covariance, check_state, cholesky, estimate_of, innovation,
    symmetrised, usable_bearing,
};
use crate::error::EstimatorError;
use crate::estimator::Estimator;
use crate::math::{Real, wrap_angle};
use crate::observation::{Estimate, Observation};

/// The scaled unscented transform's parameters (van der Merwe 2004).
///
/// The defaults are Stone Soup's: `α = 0.5`, `β = 2`, `κ = 3 − n = −1`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct UnscentedParams {
    /// Spread of the sigma points, `0 < α ≤ 1`.
    pub alpha: Real,
    /// Prior knowledge of the distribution (2 is optimal for a Gaussian).
    pub beta: Real,
    /// Secondary scaling; `n + κ` must stay positive.
    pub kappa: Real,
}

impl Default for UnscentedParams {
    fn default() -> Self {
        Self {
            alpha: 0.5,
            beta: 2.0,
            kappa: -1.0,
        }
    }
}

/// The sigma-point weights and scale for a 4-dimensional state.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Weights {
    /// `√(n + λ)`.
    scale: Real,
    /// Mean weights of the centre point and of each other point.
    mean: [Real; 2],
    /// Covariance weights of the centre point and of each other point.
    covar: [Real; 2],
}

impl Weights {
    fn new(p: &UnscentedParams) -> Result<Self, EstimatorError> {
        const N: Real = 4.0;
        let check = |name, v: Real, ok: bool| {
            if v.is_finite() && ok {
                Ok(())
            } else {
                Err(EstimatorError::BadGain { name, value: v })
            }
        };
        check("ukf alpha", p.alpha, p.alpha > 0.0 && p.alpha <= 1.0)?;
        check("ukf beta", p.beta, true)?;
        check("ukf kappa", p.kappa, N + p.kappa > 0.0)?;
        let lambda = p.alpha * p.alpha * (N + p.kappa) - N;
        let nl = N + lambda;
        let w0 = lambda / nl;
        let wi = 1.0 / (2.0 * nl);
        Ok(Self {
            scale: libm::sqrtf(nl),
            mean: [w0, wi],
            covar: [w0 + 1.0 - p.alpha * p.alpha + p.beta, wi],
        })
    }
}

/// The unscented Kalman filter (UKF, Julier & Uhlmann 1997; scaled sigma
/// points of van der Merwe 2004): the model, noise and prior of the
/// [`Ekf`](super::Ekf), with the bearing's mean and covariance taken
/// through `2n + 1 = 9` sigma points instead of a Jacobian.
///
/// The motion model is linear, so the prediction is the exact Kalman one
/// (the unscented transform of a linear map is exact). The sigma points'
/// bearings are averaged on the circle (the weighted mean of their unit
/// vectors, as Stone Soup does) and their deviations from that mean are
/// wrapped into `(−π, π]`, so a spread across ±π averages correctly.
///
/// As the [`Ekf`](super::Ekf), a step whose agent position is not finite
/// predicts only, keeps the prediction and fails with
/// [`EstimatorError::NonFiniteObservation`].
///
/// ```
/// use bn_estimators::filter::{FilterConfig, Ukf, UnscentedParams};
/// use bn_estimators::{Estimator, Observation, math::Vec2};
/// let cfg = FilterConfig::new(0.02, Vec2::new(5.0, 0.0));
/// let mut ukf = Ukf::new(cfg, UnscentedParams::default())?;
/// let obs = Observation {
///     bearing: Vec2::new(-1.0, 0.0),
///     agent_velocity: Vec2::zeros(),
///     agent_position: Vec2::new(15.0, 0.0),
/// };
/// assert!(ukf.step(&obs)?.covariance.is_some());
/// # Ok::<(), bn_estimators::EstimatorError>(())
/// ```
#[derive(Debug, Clone, PartialEq)]
pub struct Ukf {
    config: FilterConfig,
    model: ConstantVelocity,
    process_noise: Matrix,
    weights: Weights,
    state: State,
    covariance: Matrix,
    started: bool,
}

impl Ukf {
    /// Builds the filter from a validated `config` and sigma-point `params`.
    pub fn new(config: FilterConfig, params: UnscentedParams) -> Result<Self, EstimatorError> {
        let config = config.validated()?;
        let model = ConstantVelocity::new(config.dt, config.accel_psd);
        Ok(Self {
            config,
            model,
            process_noise: model.process_noise(),
            weights: Weights::new(&params)?,
            state: config.initial_state(),
            covariance: config.initial_covariance(),
            started: false,
        })
    }

    /// The current state mean `[p_T, v_T]`.
    pub fn state(&self) -> State {
        self.state
    }

    /// The current state covariance.
    pub fn covariance(&self) -> Matrix {
        self.covariance
    }

    /// The unscented correction of `(x, p)` with bearing angle `z`.
    fn correct(
        &self,
        x: &mut State,
        p: &mut Matrix,
        z: Real,
        obs: &Observation,
    ) -> Result<(), EstimatorError> {
        let w = &self.weights;
        let l = cholesky(p).ok_or(EstimatorError::NumericalFailure("covariance"))? * w.scale;
        let a = &obs.agent_position;
        // Sigma points x, x + L_i, x − L_i and their bearings. The mean
        // bearing is the circular mean (the weighted mean of the unit
        // bearings' components, as Stone Soup's `Angle.average`); the
        // deviations are wrapped into (−π, π].
        let unit = |p: &State| {
            let (dx, dy) = (p[0] - a.x, p[1] - a.y);
            let r = libm::sqrtf(dx * dx + dy * dy);
            (dx / r, dy / r, libm::atan2f(dy, dx))
        };
        let (c0, s0, z0) = unit(x);
        let mut angles = [0.0; 8];
        let (mut sum_c, mut sum_s) = (0.0, 0.0);
        for i in 0..4 {
            let col = l.column(i);
            let (cp, sp, zp) = unit(&(*x + col));
            let (cm, sm, zm) = unit(&(*x - col));
            angles[2 * i] = zp;
            angles[2 * i + 1] = zm;
            sum_c += cp + cm;
            sum_s += sp + sm;
        }
        let z_mean = libm::atan2f(
            w.mean[0] * s0 + w.mean[1] * sum_s,
            w.mean[0] * c0 + w.mean[1] * sum_c,
        );
        let mut offsets = [0.0; 8];
        for (o, z) in offsets.iter_mut().zip(angles) {
            *o = wrap_angle(z - z_mean);
        }
        let c0 = wrap_angle(z0 - z_mean);
        // Innovation variance and cross-covariance.
        let mut s = w.covar[0] * c0 * c0 + self.config.bearing_variance();
        let mut cross = State::zeros();
        for i in 0..4 {
            let col = l.column(i);
            let (dp, dm) = (offsets[2 * i], offsets[2 * i + 1]);
            s += w.covar[1] * (dp * dp + dm * dm);
            cross += col * (w.covar[1] * (dp - dm));
        }
        // The centre point's own deviation from the mean state is zero.
        if !(s > 0.0 && s.is_finite()) {
            return Err(EstimatorError::NumericalFailure("innovation variance"));
        }
        let nu = innovation(z, z_mean);
        let likelihood = self.config.likelihood;
        if likelihood.is_gated() && nu * nu > self.config.innovation_gate * s {
            // An outlier: predict only.
            return Ok(());
        }
        // A heavy-tailed likelihood inflates `S` (1 for the gate).
        let s = s * likelihood.inflation(nu * nu / s);
        let k = cross / s;
        *x += k * nu;
        *p = symmetrised(&(*p - k * (s * k.transpose())));
        Ok(())
    }
}

impl Estimator for Ukf {
    fn step(&mut self, obs: &Observation) -> Result<Estimate, EstimatorError> {
        let (mut x, mut p) = self.model.prior(
            self.started,
            &self.state,
            &self.covariance,
            &self.process_noise,
        );
        if let Some(z) = usable_bearing(obs) {
            self.correct(&mut x, &mut p, z, obs)?;
        }
        check_state(&x)?;
        check_covariance(&p, "covariance")?;
        self.state = x;
        self.covariance = p;
        self.started = true;
        check_agent_position(obs)?;
        Ok(estimate_of(&x, &p, &obs.agent_position))
    }

    fn reset(&mut self) {
        self.state = self.config.initial_state();
        self.covariance = self.config.initial_covariance();
        self.started = false;
    }
}

impl super::recovery::Restart for Ukf {
    fn prior_position(&self) -> crate::math::Vec2 {
        self.config.initial_position
    }

    fn restart_at(&mut self, position: crate::math::Vec2) {
        let built = self.config;
        self.config.initial_position = position;
        self.reset();
        self.config = built;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::filter::Ekf;
    use crate::filter::testing::{check_non_finite_agent_position, run_noisy_cv};
    use crate::math::Vec2;

    fn config() -> FilterConfig {
        FilterConfig {
            accel_psd: 0.5,
            bearing_std: 0.01,
            ..FilterConfig::new(0.02, Vec2::new(5.0, 0.0))
        }
    }

    #[test]
    fn converges_on_a_constant_velocity_target_and_is_consistent() {
        let (mut nees, mut pos, mut vel) = (0.0, 0.0, 0.0);
        for seed in 0..16 {
            let mut ukf = Ukf::new(config(), UnscentedParams::default()).unwrap();
            let s = run_noisy_cv(&mut ukf, 1500, Vec2::new(3.0, -1.0), 0.5, 0.01, seed);
            pos += s.final_position_error / 16.0;
            vel += s.final_velocity_error / 16.0;
            nees += s.mean_nees / 16.0;
        }
        // From a 5 m, 5 m/s prior to a fraction of a metre.
        assert!(
            pos < 0.3 && vel < 1.0,
            "mean final errors {pos} m, {vel} m/s"
        );
        assert!((3.0..5.5).contains(&nees), "mean NEES {nees}");
    }

    #[test]
    fn agrees_with_the_ekf_once_the_spread_is_small() {
        // With a tight prior the bearing is nearly linear over the sigma
        // points, and the two filters give nearly the same correction.
        let cfg = FilterConfig {
            position_std: 0.05,
            velocity_std: 0.05,
            ..config()
        };
        let mut ukf = Ukf::new(cfg, UnscentedParams::default()).unwrap();
        let mut ekf = Ekf::new(cfg).unwrap();
        let obs = Observation {
            bearing: Vec2::new(-0.995, 0.0998).normalize(),
            agent_velocity: Vec2::zeros(),
            agent_position: Vec2::new(15.0, 0.0),
        };
        let a = ukf.step(&obs).unwrap();
        let b = ekf.step(&obs).unwrap();
        assert!((a.relative_position - b.relative_position).norm() < 1e-3);
    }

    #[test]
    fn rejects_bad_sigma_point_parameters() {
        for p in [
            UnscentedParams {
                alpha: 0.0,
                ..Default::default()
            },
            UnscentedParams {
                kappa: -4.0,
                ..Default::default()
            },
            UnscentedParams {
                beta: Real::NAN,
                ..Default::default()
            },
        ] {
            assert!(Ukf::new(config(), p).is_err());
        }
    }

    /// A non-finite agent position: that step fails after predicting, the
    /// rest of the run is that of a missing bearing there.
    #[test]
    fn a_non_finite_agent_position_fails_the_step_after_predicting() {
        let make = || Ukf::new(config(), UnscentedParams::default()).unwrap();
        check_non_finite_agent_position(make, (0.1, 0.25), (1e-3, 1e-3), true);
    }
}
