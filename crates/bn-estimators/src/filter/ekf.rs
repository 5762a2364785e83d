//! The extended Kalman filter on the bearing angle, Cartesian
//! constant-velocity state.

use super::config::{FilterConfig, Matrix, State};
use super::cv::ConstantVelocity;
use super::gaussian::{
    Row, bearing_jacobian, check_agent_position, check_covariance, check_state, estimate_of,
    innovation, measured_bearing, predicted_bearing, robust_update, usable_bearing,
};
use crate::error::EstimatorError;
use crate::estimator::Estimator;
use crate::math::{Real, Vec2, is_finite};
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
/// positive definite fails and leaves the filter as it was. A step whose
/// agent position is not finite predicts without correcting (as for a
/// missing bearing), keeps that prediction and fails with
/// [`EstimatorError::NonFiniteObservation`], so the next step carries on;
/// with a latency, the bearing taken from that position `n` steps later is
/// not used either.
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
    /// Bearing latency `n` (steps) the measurement model accounts for.
    latency: usize,
    /// The last `MAX_LATENCY + 1` agent positions, a ring indexed by step.
    agent_positions: [Vec2; Ekf::MAX_LATENCY + 1],
    steps_seen: usize,
}

impl Ekf {
    /// The largest bearing latency [`with_latency`](Self::with_latency)
    /// takes (steps).
    pub const MAX_LATENCY: usize = 31;

    /// Builds the filter from a validated `config`.
    pub fn new(config: FilterConfig) -> Result<Self, EstimatorError> {
        Self::with_latency(config, 0)
    }

    /// The filter for a sensor whose bearing arrives `latency` steps late:
    /// the bearing seen at step `k` was taken from the agent's position of
    /// step `k − n` (kept in a fixed ring) to the target there, retrodicted
    /// from the current state by the motion model (`p_T − n·dt·v_T`).
    pub fn with_latency(config: FilterConfig, latency: usize) -> Result<Self, EstimatorError> {
        let config = config.validated()?;
        if latency > Self::MAX_LATENCY {
            return Err(EstimatorError::BadGain {
                name: "ekf latency_steps",
                value: latency as Real,
            });
        }
        let model = ConstantVelocity::new(config.dt, config.accel_psd);
        Ok(Self {
            config,
            model,
            process_noise: model.process_noise(),
            state: config.initial_state(),
            covariance: config.initial_covariance(),
            started: false,
            latency,
            agent_positions: [Vec2::zeros(); Self::MAX_LATENCY + 1],
            steps_seen: 0,
        })
    }

    /// The delayed bearing's correction: origin `a` (the agent `n` steps
    /// ago), target retrodicted by `lag = n·dt`.
    fn correct_delayed(
        &self,
        x: &mut State,
        p: &mut Matrix,
        z: Real,
        a: &Vec2,
        lag: Real,
    ) -> Result<(), EstimatorError> {
        let dx = x[0] - lag * x[2] - a.x;
        let dy = x[1] - lag * x[3] - a.y;
        let r2 = dx * dx + dy * dy;
        if !(r2 > 0.0 && r2.is_finite()) {
            return Err(EstimatorError::NumericalFailure("estimated range"));
        }
        let h = Row::new(-dy / r2, dx / r2, lag * dy / r2, -lag * dx / r2);
        let nu = innovation(z, libm::atan2f(dy, dx));
        let c = &self.config;
        robust_update(
            x,
            p,
            &h,
            nu,
            c.bearing_variance(),
            c.innovation_gate,
            c.likelihood,
        )?;
        Ok(())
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
/// `obs.agent_position`, with `config`'s noise, gate and likelihood.
/// Returns the innovation variance, or `None` for a rejected bearing.
#[inline]
pub(crate) fn correct(
    x: &mut State,
    p: &mut Matrix,
    z: Real,
    obs: &Observation,
    config: &FilterConfig,
) -> Result<Option<Real>, EstimatorError> {
    let h = bearing_jacobian(x, &obs.agent_position)?;
    let nu = innovation(z, predicted_bearing(x, &obs.agent_position));
    robust_update(
        x,
        p,
        &h,
        nu,
        config.bearing_variance(),
        config.innovation_gate,
        config.likelihood,
    )
}

impl Estimator for Ekf {
    fn step(&mut self, obs: &Observation) -> Result<Estimate, EstimatorError> {
        let (mut x, mut p) = self.model.prior(
            self.started,
            &self.state,
            &self.covariance,
            &self.process_noise,
        );
        let ring = Self::MAX_LATENCY + 1;
        let mut positions = self.agent_positions;
        positions[self.steps_seen % ring] = obs.agent_position;
        let c = &self.config;
        if self.latency == 0 {
            if let Some(z) = usable_bearing(obs) {
                correct(&mut x, &mut p, z, obs, c)?;
            }
        } else if let Some(z) = measured_bearing(obs)
            && self.steps_seen >= self.latency
        {
            // The bearing's origin is the agent of `n` steps ago: one that
            // was not finite leaves nothing to correct with.
            let a = positions[(self.steps_seen - self.latency) % ring];
            if is_finite(&a) {
                let lag = self.latency as Real * c.dt;
                self.correct_delayed(&mut x, &mut p, z, &a, lag)?;
            }
        }
        check_state(&x)?;
        check_covariance(&p, "covariance")?;
        self.state = x;
        self.covariance = p;
        self.started = true;
        self.agent_positions = positions;
        self.steps_seen = self.steps_seen.saturating_add(1);
        check_agent_position(obs)?;
        Ok(estimate_of(&x, &p, &obs.agent_position))
    }

    fn reset(&mut self) {
        self.state = self.config.initial_state();
        self.covariance = self.config.initial_covariance();
        self.started = false;
        self.steps_seen = 0;
    }
}

impl super::recovery::Restart for Ekf {
    fn prior_position(&self) -> crate::math::Vec2 {
        self.config.initial_position
    }

    /// The prior at `position`; the ring of past agent positions (latency)
    /// is kept.
    fn restart_at(&mut self, position: crate::math::Vec2) {
        let mut c = self.config;
        c.initial_position = position;
        self.state = c.initial_state();
        self.covariance = c.initial_covariance();
        self.started = false;
    }
}

impl super::fusion::FusedEstimator for Ekf {
    fn step_fused(
        &mut self,
        bearings: &[super::fusion::TeamBearing],
        own_position: &Vec2,
    ) -> Result<Estimate, EstimatorError> {
        let (mut x, mut p) = self.model.prior(
            self.started,
            &self.state,
            &self.covariance,
            &self.process_noise,
        );
        if !self.started
            && let Some(at) = super::fusion::triangulate(bearings)
        {
            x[0] = at.x;
            x[1] = at.y;
        }
        let c = self.config;
        for b in bearings {
            let (Some(z), Some(lag)) = (b.angle(), super::fusion::lag_seconds(b, c.dt)) else {
                continue;
            };
            if b.lag_steps == 0 {
                // The plain step's correction, bit for bit.
                let obs = Observation {
                    bearing: b.bearing,
                    agent_velocity: Vec2::zeros(),
                    agent_position: b.agent_position,
                };
                correct(&mut x, &mut p, z, &obs, &c)?;
            } else {
                self.correct_delayed(&mut x, &mut p, z, &b.agent_position, lag)?;
            }
        }
        check_state(&x)?;
        check_covariance(&p, "covariance")?;
        let ring = Self::MAX_LATENCY + 1;
        self.agent_positions[self.steps_seen % ring] = *own_position;
        self.state = x;
        self.covariance = p;
        self.started = true;
        self.steps_seen = self.steps_seen.saturating_add(1);
        if !is_finite(own_position) {
            return Err(EstimatorError::NonFiniteObservation("agent position"));
        }
        Ok(estimate_of(&x, &p, own_position))
    }

    fn estimate_from(&self, agent_position: &Vec2) -> Estimate {
        estimate_of(&self.state, &self.covariance, agent_position)
    }
}

impl super::intersection::EstimateFusion for Ekf {
    type Shared = (State, Matrix);

    fn shared(&self) -> (State, Matrix) {
        (self.state, self.covariance)
    }

    fn fuse_shared(
        &mut self,
        other: &(State, Matrix),
        lag_steps: u32,
    ) -> Result<Real, EstimatorError> {
        let (mut x, mut p) = *other;
        for _ in 0..lag_steps.min(Self::MAX_LATENCY as u32 + 1) {
            (x, p) = (
                self.model.predict_mean(&x),
                self.model.predict_covariance(&p, &self.process_noise),
            );
        }
        let fused = super::intersection::intersect(&self.state, &self.covariance, &x, &p)?;
        check_state(&fused.mean)?;
        check_covariance(&fused.covariance, "fused covariance")?;
        self.state = fused.mean;
        self.covariance = fused.covariance;
        Ok(fused.weight)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::filter::testing::{check_non_finite_agent_position, run_noisy_cv};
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

    /// A bearing that arrives three steps late, from a moving target: the
    /// filter that models the latency converges; the one that does not is
    /// biased by the agent's motion over those steps.
    #[test]
    fn the_latency_model_removes_the_delay_bias() {
        let run = |latency: usize| {
            let cfg = FilterConfig {
                accel_psd: 0.01,
                ..config(0.01)
            };
            let mut ekf = Ekf::with_latency(cfg, latency).unwrap();
            let (dt, lag) = (0.02f32, 3usize);
            let target = |k: usize| Vec2::new(1.0, 0.5) * (k as f32 * dt);
            let agent = |k: usize| {
                let a = k as f32 * dt * 3.0;
                target(k) + Vec2::new(libm::cosf(a), libm::sinf(a)) * 10.0
            };
            let mut err = 0.0;
            for k in 0..1500 {
                let bearing = if k >= lag {
                    let d = target(k - lag) - agent(k - lag);
                    d / d.norm()
                } else {
                    Vec2::new(Real::NAN, Real::NAN)
                };
                let obs = Observation {
                    bearing,
                    agent_velocity: Vec2::zeros(),
                    agent_position: agent(k),
                };
                let e = ekf.step(&obs).unwrap();
                err = (e.target_position(&agent(k)) - target(k)).norm();
            }
            err
        };
        let (aware, unaware) = (run(3), run(0));
        assert!(aware < 0.05, "latency-aware error {aware} m");
        assert!(
            unaware > 5.0 * aware,
            "unaware {unaware} m vs aware {aware} m"
        );
        assert!(Ekf::with_latency(config(0.01), Ekf::MAX_LATENCY + 1).is_err());
    }

    /// A non-finite agent position: that step fails after predicting, the
    /// rest of the run is that of a missing bearing there.
    #[test]
    fn a_non_finite_agent_position_fails_the_step_after_predicting() {
        let make = || Ekf::new(config(0.01)).unwrap();
        check_non_finite_agent_position(make, (0.1, 0.25), (1e-3, 1e-3), true);
        // With a latency the bearing of the spoiled step is still used (its
        // origin is the agent of three steps ago); the one taken from the
        // spoiled position, three steps later, is not.
        let make = || Ekf::with_latency(config(0.01), 3).unwrap();
        check_non_finite_agent_position(make, (0.3, 0.6), (1e-3, 1e-3), false);
    }
}
