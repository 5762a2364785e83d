//! The pseudo-linear Kalman filter (PLKF) on the Cartesian
//! constant-velocity state, plain and bias-compensated.
//!
//! # The pseudo-measurement
//! A bearing angle `θ̃ = θ + n` taken from `p_A` makes the row
//! `h = [sin θ̃, −cos θ̃, 0, 0]` orthogonal (noise-free) to the
//! agent-to-target vector, so
//!
//! ```text
//! z = h·[p_A, 0, 0] = sin θ̃ p_Ax − cos θ̃ p_Ay = h x − η,
//! η = h·(x − [p_A, 0, 0]) = r sin n ≈ r n
//! ```
//!
//! is a measurement linear in the state `x = [p_T, v_T]`, with a
//! pseudo-noise `η` of variance `≈ r² σ_β²`, evaluated at the predicted
//! range `r̂ = ‖p̂_T − p_A‖` (Lingren & Gong 1978; Aidala 1979).
//!
//! # Its bias
//! `h` depends on the same noise `n` as `η`:
//! `hᵀ(θ̃) = cos n · hᵀ(θ) + sin n · [cos θ, sin θ, 0, 0]ᵀ`, so
//! `E[hᵀ η] = r E[sin² n] [cos θ, sin θ, 0, 0]ᵀ ≈ σ_β² [d, 0, 0]ᵀ`
//! (`d = p_T − p_A`) is not zero. The update `x̂⁺ = x̂ + K (z − h x̂)`,
//! `K = P hᵀ / s`, therefore adds `−E[K η] ≈ −σ_β² P [d, 0, 0]ᵀ / s` to the
//! error at every step (to first order in `σ_β²`, treating `s` as
//! independent of `n`): the estimate is pulled towards the agent along the
//! line of sight, the range underestimated.
//!
//! # The compensation
//! [`PlkfVariant::BiasCompensated`] adds that first-order bias back,
//! instantaneously, at every correction:
//!
//! ```text
//! x̂_BC = x̂⁺ + σ_β² P⁻ [d̂⁺, 0, 0]ᵀ / s,     d̂⁺ = p̂_T⁺ − p_A
//! ```
//!
//! with `P⁻` the predicted covariance, `s = h P⁻ hᵀ + r̂² σ_β²` the
//! innovation variance and `d̂⁺` taken from the plain update (the bias is
//! evaluated at the uncompensated estimate, as in Doğançay's batch
//! bias-compensated pseudo-linear estimator, "Bias compensation for the
//! bearings-only pseudolinear target track estimator", IEEE TSP 54(1),
//! 2006, online 2005). This is the same recursive idea as the BC-PLKF of
//! Nguyen & Doğançay ("Improved pseudolinear Kalman filter algorithms for
//! bearings-only target tracking", IEEE TSP 65(23)), **derived here, not
//! copied from that paper**: its published recursion may differ in details
//! (which estimate the bias is evaluated at, the exact `E[sin² n]`,
//! corrections to the gain and covariance). The covariance is the plain
//! PLKF's (Joseph form); only the mean is compensated.
//!
//! The bias matters when the target is seen from one side: an agent
//! circling the target has `Σ d_k ≈ 0` over a lap, the first-order bias
//! cancels, and the two variants perform alike (see the tests).

use super::config::{FilterConfig, Matrix, State};
use super::cv::ConstantVelocity;
use super::gaussian::{
    Row, check_agent_position, check_covariance, check_state, estimate_of, robust_update,
    usable_bearing,
};
use crate::error::EstimatorError;
use crate::estimator::Estimator;
use crate::math::Real;
use crate::observation::{Estimate, Observation};

/// Which pseudo-linear Kalman filter a [`Plkf`] runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum PlkfVariant {
    /// The plain PLKF (Lingren & Gong 1978; Aidala 1979): biased.
    #[default]
    Plain,
    /// The PLKF with the first-order instantaneous bias compensation
    /// derived in the [module documentation](self).
    BiasCompensated,
}

/// The pseudo-linear Kalman filter (PLKF): state `[p_T, v_T]` in the world
/// frame, the nearly-constant-velocity model of the [`Ekf`](super::Ekf),
/// and the bearing turned into the linear pseudo-measurement
/// `sin θ̃ p_Ax − cos θ̃ p_Ay = [sin θ̃, −cos θ̃, 0, 0] x` of noise variance
/// `r̂² σ_β²` (`r̂` the predicted range, at least
/// [`MIN_RANGE`](Self::MIN_RANGE)). See the [module documentation](self)
/// for the derivation, the bias, and the compensation of
/// [`PlkfVariant::BiasCompensated`].
///
/// The step order is the EKF's: predict (except at the first step),
/// correct if the bearing is finite (Joseph form, innovation not
/// wrapped), check, and return the posterior with its covariance. A step
/// whose innovation variance or covariance is not positive definite
/// fails with [`EstimatorError::NumericalFailure`] and leaves the filter
/// as it was; one whose agent position is not finite predicts only, keeps
/// the prediction and fails with [`EstimatorError::NonFiniteObservation`].
///
/// ```
/// use bn_estimators::filter::{FilterConfig, Plkf};
/// use bn_estimators::{Estimator, Observation, math::Vec2};
/// let mut f = Plkf::bias_compensated(FilterConfig::new(0.02, Vec2::new(5.0, 0.0)))?;
/// let obs = Observation {
///     bearing: Vec2::new(-1.0, 0.0),
///     agent_velocity: Vec2::zeros(),
///     agent_position: Vec2::new(15.0, 0.0),
/// };
/// let e = f.step(&obs)?;
/// assert!(e.covariance.is_some());
/// # Ok::<(), bn_estimators::EstimatorError>(())
/// ```
#[derive(Debug, Clone, PartialEq)]
pub struct Plkf {
    config: FilterConfig,
    variant: PlkfVariant,
    model: ConstantVelocity,
    process_noise: Matrix,
    state: State,
    covariance: Matrix,
    started: bool,
}

impl Plkf {
    /// The floor of the predicted range `r̂` in the pseudo-noise variance
    /// `r̂² σ_β²` (m), so that the variance stays positive.
    pub const MIN_RANGE: Real = 0.01;

    /// Builds the `variant` filter from a validated `config`.
    pub fn new(config: FilterConfig, variant: PlkfVariant) -> Result<Self, EstimatorError> {
        let config = config.validated()?;
        let model = ConstantVelocity::new(config.dt, config.accel_psd);
        Ok(Self {
            config,
            variant,
            model,
            process_noise: model.process_noise(),
            state: config.initial_state(),
            covariance: config.initial_covariance(),
            started: false,
        })
    }

    /// The plain PLKF ([`PlkfVariant::Plain`]).
    pub fn plain(config: FilterConfig) -> Result<Self, EstimatorError> {
        Self::new(config, PlkfVariant::Plain)
    }

    /// The bias-compensated PLKF ([`PlkfVariant::BiasCompensated`]).
    pub fn bias_compensated(config: FilterConfig) -> Result<Self, EstimatorError> {
        Self::new(config, PlkfVariant::BiasCompensated)
    }

    /// The configuration it was built with.
    pub fn config(&self) -> &FilterConfig {
        &self.config
    }

    /// Which PLKF it runs.
    pub fn variant(&self) -> PlkfVariant {
        self.variant
    }

    /// The current state mean `[p_T, v_T]`.
    pub fn state(&self) -> State {
        self.state
    }

    /// The current state covariance.
    pub fn covariance(&self) -> Matrix {
        self.covariance
    }

    /// One pseudo-linear correction of `(x, p)` with the bearing angle
    /// `theta` seen from `obs.agent_position`.
    fn correct(
        &self,
        x: &mut State,
        p: &mut Matrix,
        theta: Real,
        obs: &Observation,
    ) -> Result<(), EstimatorError> {
        let a = obs.agent_position;
        let (sn, cs) = (libm::sinf(theta), libm::cosf(theta));
        let h = Row::new(sn, -cs, 0.0, 0.0);
        let z = sn * a.x - cs * a.y;
        let range = libm::hypotf(x.x - a.x, x.y - a.y).max(Self::MIN_RANGE);
        let sigma2 = self.config.bearing_variance();
        let prior = *p;
        let nu = z - (h * *x).x;
        let gate = self.config.innovation_gate;
        let likelihood = self.config.likelihood;
        let Some(s) = robust_update(x, p, &h, nu, range * range * sigma2, gate, likelihood)? else {
            return Ok(());
        };
        if self.variant == PlkfVariant::BiasCompensated {
            let d = State::new(x.x - a.x, x.y - a.y, 0.0, 0.0);
            *x += prior * d * (sigma2 / s);
        }
        Ok(())
    }
}

impl Estimator for Plkf {
    fn step(&mut self, obs: &Observation) -> Result<Estimate, EstimatorError> {
        let (mut x, mut p) = self.model.prior(
            self.started,
            &self.state,
            &self.covariance,
            &self.process_noise,
        );
        if let Some(theta) = usable_bearing(obs) {
            self.correct(&mut x, &mut p, theta, obs)?;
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

impl super::recovery::Restart for Plkf {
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
    use crate::filter::testing::{check_non_finite_agent_position, run_noisy_cv};
    use crate::math::Vec2;

    fn config(bearing_std: Real) -> FilterConfig {
        FilterConfig {
            accel_psd: 0.5,
            bearing_std,
            ..FilterConfig::new(0.02, Vec2::new(5.0, 0.0))
        }
    }

    /// Mean final position and velocity errors and mean NEES over 16 seeds.
    fn run(variant: PlkfVariant, bearing_std: Real) -> (Real, Real, f64) {
        let (mut nees, mut pos, mut vel) = (0.0, 0.0, 0.0);
        for seed in 0..16 {
            let mut f = Plkf::new(config(bearing_std), variant).unwrap();
            let s = run_noisy_cv(&mut f, 1500, Vec2::new(3.0, -1.0), 0.5, bearing_std, seed);
            pos += s.final_position_error / 16.0;
            vel += s.final_velocity_error / 16.0;
            nees += s.mean_nees / 16.0;
        }
        #[cfg(feature = "std")]
        std::println!(
            "PLKF {variant:?}, σ_β = {bearing_std}: mean final errors {pos} m, {vel} m/s, \
             mean NEES {nees}"
        );
        (pos, vel, nees)
    }

    /// The classic setting where the PLKF's bias shows: the agent circles
    /// (radius 10 m, 10 m/s) a point 40 m from a target moving at constant
    /// velocity, so it sees the target from one side only. Returns the
    /// final signed range error `‖d̂‖ − ‖d‖` and position error (m).
    fn run_one_sided(
        variant: PlkfVariant,
        bearing_std: Real,
        steps: usize,
        seed: u64,
    ) -> (Real, Real) {
        use crate::filter::rng::SplitMix64;
        let dt = 0.02;
        let mut rng = SplitMix64::new(seed);
        let v_t = Vec2::new(0.5, 0.0);
        let mut target = Vec2::zeros();
        let centre = Vec2::new(40.0, 0.0);
        // No outlier gate: the plain filter's bias is what is measured, and
        // a biased filter behind a gate rejects the bearings that would
        // pull it back.
        let cfg = FilterConfig {
            accel_psd: 0.01,
            bearing_std,
            position_std: 20.0,
            velocity_std: 2.0,
            innovation_gate: 1e30,
            ..FilterConfig::new(dt, Vec2::new(25.0, 5.0))
        };
        let mut f = Plkf::new(cfg, variant).unwrap();
        let mut last_u = Vec2::zeros();
        let mut out = (0.0, 0.0);
        for k in 0..steps {
            let phase = k as Real * dt;
            let agent =
                centre + v_t * phase + Vec2::new(libm::cosf(phase), libm::sinf(phase)) * 10.0;
            let d = target - agent;
            let angle = libm::atan2f(d.y, d.x) + bearing_std * rng.normal_pair()[0];
            let obs = Observation {
                bearing: Vec2::new(libm::cosf(angle), libm::sinf(angle)),
                agent_velocity: last_u,
                agent_position: agent,
            };
            let e = f.step(&obs).unwrap();
            out = (
                e.range() - d.norm(),
                (e.target_position(&agent) - target).norm(),
            );
            last_u = v_t + Vec2::new(-libm::sinf(phase), libm::cosf(phase)) * 10.0;
            target += v_t * dt;
        }
        out
    }

    /// Mean final signed range error and position error of
    /// [`run_one_sided`] over 16 seeds.
    fn one_sided(variant: PlkfVariant, bearing_std: Real) -> (Real, Real) {
        let (mut bias, mut err) = (0.0, 0.0);
        for seed in 0..16 {
            let (b, e) = run_one_sided(variant, bearing_std, 3000, seed);
            bias += b / 16.0;
            err += e / 16.0;
        }
        #[cfg(feature = "std")]
        std::println!(
            "PLKF {variant:?}, one-sided, σ_β = {bearing_std}: mean final range error {bias} m, \
             mean final position error {err} m"
        );
        (bias, err)
    }

    #[test]
    fn bias_compensation_removes_the_range_bias_seen_from_one_side() {
        // Measured (16 seeds, 3000 steps, σ_β = 0.05): plain about −4.9 m
        // of range (the known short-range bias), compensated about −0.2 m.
        let (plain_bias, plain_err) = one_sided(PlkfVariant::Plain, 0.05);
        let (bc_bias, bc_err) = one_sided(PlkfVariant::BiasCompensated, 0.05);
        assert!(plain_bias < -2.0, "plain PLKF range error {plain_bias} m");
        assert!(bc_bias.abs() < 1.0, "BC-PLKF range error {bc_bias} m");
        assert!(bc_err < plain_err, "BC {bc_err} m vs plain {plain_err} m");
    }

    #[test]
    fn pseudo_measurement_is_zero_without_noise() {
        let x = State::new(3.0, 4.0, 1.0, -1.0);
        let a = Vec2::new(-1.0, 0.5);
        let theta = libm::atan2f(x.y - a.y, x.x - a.x);
        let (sn, cs) = (libm::sinf(theta), libm::cosf(theta));
        let h = Row::new(sn, -cs, 0.0, 0.0);
        assert!(((h * x).x - (sn * a.x - cs * a.y)).abs() < 1e-5);
    }

    #[test]
    fn both_variants_converge_on_a_constant_velocity_target() {
        for variant in [PlkfVariant::Plain, PlkfVariant::BiasCompensated] {
            let (pos, vel, nees) = run(variant, 0.01);
            assert!(
                pos < 0.3 && vel < 1.0,
                "{variant:?}: mean final errors {pos} m, {vel} m/s"
            );
            assert!(nees.is_finite());
        }
    }

    #[test]
    fn bias_compensation_costs_little_while_circling() {
        // Circling the target, `Σ d_k ≈ 0`: the plain PLKF's first-order
        // bias cancels over a lap, and the compensation has little to
        // remove. Measured (16 seeds, σ_β = 0.05): plain 0.319 m, BC
        // 0.333 m mean final position error, so BC is *not* better here;
        // the test only bounds the cost.
        let (plain, _, _) = run(PlkfVariant::Plain, 0.05);
        let (bc, _, _) = run(PlkfVariant::BiasCompensated, 0.05);
        assert!(bc < 1.15 * plain, "BC-PLKF {bc} m vs PLKF {plain} m");
    }

    #[test]
    fn a_missing_bearing_predicts_only() {
        let mut f = Plkf::bias_compensated(config(0.01)).unwrap();
        let obs = Observation {
            bearing: Vec2::new(-1.0, 0.0),
            agent_velocity: Vec2::zeros(),
            agent_position: Vec2::new(15.0, 0.0),
        };
        f.step(&obs).unwrap();
        let before = f.state();
        let p_before = f.covariance();
        let e = f
            .step(&Observation {
                bearing: Vec2::new(Real::NAN, 0.0),
                ..obs
            })
            .unwrap();
        assert_eq!(f.state(), f.model.predict_mean(&before));
        assert!(f.covariance()[(0, 0)] > p_before[(0, 0)]);
        assert!(e.is_finite());
    }

    #[test]
    fn a_degenerate_step_is_an_error_and_keeps_the_state() {
        for variant in [PlkfVariant::Plain, PlkfVariant::BiasCompensated] {
            let mut f = Plkf::new(config(0.01), variant).unwrap();
            // An agent at 1e30 m: the pseudo-noise variance overflows.
            let far = Observation {
                bearing: Vec2::new(-1.0, 0.0),
                agent_velocity: Vec2::zeros(),
                agent_position: Vec2::new(1e30, 1e30),
            };
            assert_eq!(
                f.step(&far),
                Err(EstimatorError::NumericalFailure("innovation variance"))
            );
            assert_eq!(f.state(), f.config().initial_state());
            assert_eq!(f.covariance(), f.config().initial_covariance());
            // An agent on the estimate is not degenerate: the range floor.
            let on = Observation {
                agent_position: Vec2::new(5.0, 0.0),
                ..far
            };
            assert!(f.step(&on).unwrap().is_finite());
            f.reset();
            assert_eq!(f.state(), f.config().initial_state());
        }
    }

    /// A non-finite agent position: that step fails after predicting, the
    /// rest of the run is that of a missing bearing there.
    #[test]
    fn a_non_finite_agent_position_fails_the_step_after_predicting() {
        for variant in [PlkfVariant::Plain, PlkfVariant::BiasCompensated] {
            let make = || Plkf::new(config(0.01), variant).unwrap();
            check_non_finite_agent_position(make, (0.1, 0.25), (1e-3, 1e-3), true);
        }
    }
}
