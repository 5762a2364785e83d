//! The extended Kalman filter on the bearing angle, Cartesian
//! constant-velocity state.

use super::config::{FilterConfig, Matrix, State};
use super::cv::ConstantVelocity;
use super::gaussian::{
    bearing_jacobian, check_covariance, check_state, estimate_of, gated_update, innovation,
    measured_bearing, predicted_bearing,
};
use crate::error::EstimatorError;
use crate::estimator::Estimator;
use crate::math::Real;
use crate::observation::{Estimate, Observation};

/// The extended Kalman filter (EKF): state `[p_T, v_T]` in the world frame,
/// nearly-constant-velocity motion, the bearing angle
/// `β = atan2(p_Ty − p_Ay, p_Tx − p_Ax)` as its measurement, linearised at
/// the prediction (Bar-Shalom, Li, Kirubarajan 2001, §10.3).
///
/// Each [`step`](Estimator::step) predicts over one period (except at the
/// first step, where the prior applies), then corrects with the bearing of
/// this step: the innovation is wrapped into `(−π, π]`, and the covariance
/// update is in Joseph form. A non-finite bearing means no correction, and
/// so does one whose normalised innovation `ν²/S` exceeds
/// [`FilterConfig::innovation_gate`] (an outlier). The
/// returned [`Estimate`] is the posterior at this step, with its
/// covariance. A step whose innovation variance or covariance is not
/// positive definite fails and leaves the filter as it was.
///
/// ```
/// use bn_estimators::filter::{Ekf, FilterConfig};
/// use bn_estimators::{Estimator, Observation, math::Vec2};
/// let mut ekf = Ekf::new(FilterConfig::new(0.02, Vec2::new(5.0, 0.0)))?;
/// let obs = Observation {
///     bearing: Vec2::new(-1.0, 0.0),
///     agent_velocity: Vec2::zeros(),
///     agent_position: Vec2::new(15.0, 0.0),
/// };
/// let e = ekf.step(&obs)?;
/// assert!(e.covariance.is_some());
/// # Ok::<(), bn_estimators::EstimatorError>(())
/// ```
#[derive(Debug, Clone, PartialEq)]
pub struct Ekf {
    config: FilterConfig,
    model: ConstantVelocity,
    process_noise: Matrix,
    state: State,
    covariance: Matrix,
    started: bool,
}

impl Ekf {
    /// Builds the filter from a validated `config`.
    pub fn new(config: FilterConfig) -> Result<Self, EstimatorError> {
        let config = config.validated()?;
        let model = ConstantVelocity::new(config.dt, config.accel_psd);
        Ok(Self {
            config,
            model,
            process_noise: model.process_noise(),
            state: config.initial_state(),
            covariance: config.initial_covariance(),
            started: false,
        })
    }

    /// The configuration it was built with.
    pub fn config(&self) -> &FilterConfig {
        &self.config
    }

    /// The current state mean `[p_T, v_T]`.
    pub fn state(&self) -> State {
        self.state
    }

    /// The current state covariance.
    pub fn covariance(&self) -> Matrix {
        self.covariance
    }
}

/// One EKF correction of `(x, p)` with the bearing angle `z` seen from
/// `obs.agent_position`, noise variance `r`, behind the outlier gate.
/// Returns the innovation variance, or `None` for a rejected bearing.
#[inline]
pub(crate) fn correct(
    x: &mut State,
    p: &mut Matrix,
    z: Real,
    obs: &Observation,
    r: Real,
    gate: Real,
) -> Result<Option<Real>, EstimatorError> {
    let h = bearing_jacobian(x, &obs.agent_position)?;
    let nu = innovation(z, predicted_bearing(x, &obs.agent_position));
    gated_update(x, p, &h, nu, r, gate)
}

impl Estimator for Ekf {
    fn step(&mut self, obs: &Observation) -> Result<Estimate, EstimatorError> {
        let (mut x, mut p) = if self.started {
            (
                self.model.predict_mean(&self.state),
                self.model
                    .predict_covariance(&self.covariance, &self.process_noise),
            )
        } else {
            (self.state, self.covariance)
        };
        if let Some(z) = measured_bearing(obs) {
            let c = &self.config;
            correct(
                &mut x,
                &mut p,
                z,
                obs,
                c.bearing_variance(),
                c.innovation_gate,
            )?;
        }
        check_state(&x)?;
        check_covariance(&p, "covariance")?;
        self.state = x;
        self.covariance = p;
        self.started = true;
        Ok(estimate_of(&x, &p, &obs.agent_position))
    }

    fn reset(&mut self) {
        self.state = self.config.initial_state();
        self.covariance = self.config.initial_covariance();
        self.started = false;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::filter::testing::run_noisy_cv;
    use crate::math::Vec2;

    fn config(bearing_std: Real) -> FilterConfig {
        FilterConfig {
            accel_psd: 0.5,
            bearing_std,
            ..FilterConfig::new(0.02, Vec2::new(5.0, 0.0))
        }
    }

    #[test]
    fn converges_on_a_constant_velocity_target_and_is_consistent() {
        let (mut nees, mut pos, mut vel) = (0.0, 0.0, 0.0);
        for seed in 0..16 {
            let mut ekf = Ekf::new(config(0.01)).unwrap();
            let s = run_noisy_cv(&mut ekf, 1500, Vec2::new(3.0, -1.0), 0.5, 0.01, seed);
            pos += s.final_position_error / 16.0;
            vel += s.final_velocity_error / 16.0;
            nees += s.mean_nees / 16.0;
        }
        // From a 5 m, 5 m/s prior to a fraction of a metre.
        assert!(
            pos < 0.3 && vel < 1.0,
            "mean final errors {pos} m, {vel} m/s"
        );
        // 4 degrees of freedom: a consistent filter averages about 4 (the
        // 95 % band of a mean over 16 × 750 correlated steps is wider than
        // the i.i.d. one, so the band here is generous).
        assert!((3.0..5.5).contains(&nees), "mean NEES {nees}");
    }

    #[test]
    fn a_missing_bearing_predicts_only() {
        let mut ekf = Ekf::new(config(0.01)).unwrap();
        let obs = Observation {
            bearing: Vec2::new(-1.0, 0.0),
            agent_velocity: Vec2::zeros(),
            agent_position: Vec2::new(15.0, 0.0),
        };
        ekf.step(&obs).unwrap();
        let before = ekf.state();
        let p_before = ekf.covariance();
        let e = ekf
            .step(&Observation {
                bearing: Vec2::new(Real::NAN, 0.0),
                ..obs
            })
            .unwrap();
        assert_eq!(ekf.state(), ekf.model.predict_mean(&before));
        assert!(ekf.covariance()[(0, 0)] > p_before[(0, 0)]);
        assert!(e.is_finite());
    }

    #[test]
    fn a_degenerate_step_is_an_error_and_keeps_the_state() {
        let mut ekf = Ekf::new(config(0.01)).unwrap();
        // The agent sits on the estimate: no Jacobian.
        let obs = Observation {
            bearing: Vec2::new(-1.0, 0.0),
            agent_velocity: Vec2::zeros(),
            agent_position: Vec2::new(5.0, 0.0),
        };
        assert!(matches!(
            ekf.step(&obs),
            Err(EstimatorError::NumericalFailure(_))
        ));
        assert_eq!(ekf.state(), ekf.config().initial_state());
        // Huge observations never give a NaN estimate.
        let wild = Observation {
            bearing: Vec2::new(1e30, -1e-30),
            agent_velocity: Vec2::new(Real::INFINITY, 0.0),
            agent_position: Vec2::new(1e30, 1e30),
        };
        if let Ok(e) = ekf.step(&wild) {
            assert!(e.is_finite());
        }
        ekf.reset();
        assert_eq!(ekf.state(), ekf.config().initial_state());
    }
}
