//! The extended Kalman filter in modified polar coordinates (MP-EKF,
//! Aidala & Hammel 1983): the relative target state as
//! `y = [β, β̇, ṙ/r, 1/r]`, in which the bearing is a linear measurement
//! and the unobservable range decouples from the observable components.

use super::config::{FilterConfig, Matrix, State};
use super::cv::ConstantVelocity;
use super::gaussian::{
    Row, check_agent_position, check_covariance, check_state, innovation, measured_bearing,
    robust_update, symmetrised,
};
use crate::error::EstimatorError;
use crate::estimator::Estimator;
use crate::math::{Real, Vec2, is_finite, wrap_angle};
use crate::observation::{Estimate, Observation};

/// The relative Cartesian state `[d, w]` (agent-to-target vector
/// `d = p_T − p_A` and relative velocity `w = v_T − v_A`) of a modified
/// polar state `y = [β, β̇, ṙ/r, 1/r]`:
///
/// ```text
/// d = (1/s) [cos β, sin β]
/// w = (1/s) [c cos β − b sin β, c sin β + b cos β]     (b = β̇, c = ṙ/r, s = 1/r)
/// ```
///
/// `s` must be positive (see [`check_inverse_range`]).
///
/// ```
/// use bn_estimators::filter::State;
/// use bn_estimators::filter::mp_ekf::{cartesian_to_mp, mp_to_cartesian};
/// let x = State::new(-10.0, 2.0, 1.0, 3.0);
/// let back = mp_to_cartesian(&cartesian_to_mp(&x)?);
/// assert!((back - x).abs().max() < 1e-4);
/// # Ok::<(), bn_estimators::EstimatorError>(())
/// ```
#[inline]
pub fn mp_to_cartesian(y: &State) -> State {
    let (beta, b, c, s) = (y.x, y.y, y.z, y.w);
    let (sn, cs) = (libm::sinf(beta), libm::cosf(beta));
    let r = 1.0 / s;
    State::new(r * cs, r * sn, r * (c * cs - b * sn), r * (c * sn + b * cs))
}

/// The Jacobian `∂[d, w]/∂y` of [`mp_to_cartesian`] (rows `d_x, d_y, w_x,
/// w_y`; columns `β, b = β̇, c = ṙ/r, s = 1/r`):
///
/// ```text
/// ∂d_x = [ −sin β / s,            0,          0,         −cos β / s² ]
/// ∂d_y = [  cos β / s,            0,          0,         −sin β / s² ]
/// ∂w_x = [ −(c sin β + b cos β)/s, −sin β / s, cos β / s, −w_x / s    ]
/// ∂w_y = [  (c cos β − b sin β)/s,  cos β / s, sin β / s, −w_y / s    ]
/// ```
#[inline]
pub fn mp_to_cartesian_jacobian(y: &State) -> Matrix {
    let (beta, b, c, s) = (y.x, y.y, y.z, y.w);
    let (sn, cs) = (libm::sinf(beta), libm::cosf(beta));
    let r = 1.0 / s;
    let r2 = r * r;
    let wx = c * cs - b * sn; // w_x · s
    let wy = c * sn + b * cs; // w_y · s
    #[rustfmt::skip]
    let j = Matrix::new(
        -sn * r, 0.0,     0.0,    -cs * r2,
        cs * r,  0.0,     0.0,    -sn * r2,
        -wy * r, -sn * r, cs * r, -wx * r2,
        wx * r,  cs * r,  sn * r, -wy * r2,
    );
    j
}

/// The modified polar state `y = [β, β̇, ṙ/r, 1/r]` of a relative Cartesian
/// state `[d, w]`:
///
/// ```text
/// β = atan2(d_y, d_x),   β̇ = (d_x w_y − d_y w_x)/r²,
/// ṙ/r = (d_x w_x + d_y w_y)/r²,   1/r = 1/‖d‖
/// ```
///
/// # Errors
/// [`EstimatorError::NumericalFailure`]`("inverse range")` when `d = 0` or
/// the result is not finite.
#[inline]
pub fn cartesian_to_mp(x: &State) -> Result<State, EstimatorError> {
    let (dx, dy, wx, wy) = (x.x, x.y, x.z, x.w);
    let r2 = dx * dx + dy * dy;
    if !(r2 > 0.0 && r2.is_finite()) {
        return Err(EstimatorError::NumericalFailure("inverse range"));
    }
    let y = State::new(
        libm::atan2f(dy, dx),
        (dx * wy - dy * wx) / r2,
        (dx * wx + dy * wy) / r2,
        1.0 / libm::sqrtf(r2),
    );
    check_inverse_range(&y)?;
    Ok(y)
}

/// The Jacobian `∂y/∂[d, w]` of [`cartesian_to_mp`] (rows `β, β̇, ṙ/r,
/// 1/r`; columns `d_x, d_y, w_x, w_y`). With `N = d_x w_y − d_y w_x`,
/// `M = d_x w_x + d_y w_y`, `r² = d_x² + d_y²`:
///
/// ```text
/// ∂β    = [ −d_y/r²,                   d_x/r²,                    0,        0      ]
/// ∂β̇    = [ w_y/r² − 2 d_x N/r⁴,     −w_x/r² − 2 d_y N/r⁴,    −d_y/r²,  d_x/r² ]
/// ∂ṙ/r  = [ w_x/r² − 2 d_x M/r⁴,      w_y/r² − 2 d_y M/r⁴,     d_x/r²,  d_y/r² ]
/// ∂1/r  = [ −d_x/r³,                  −d_y/r³,                   0,        0      ]
/// ```
///
/// # Errors
/// [`EstimatorError::NumericalFailure`]`("inverse range")` when `d = 0` or
/// a term is not finite.
#[inline]
pub fn cartesian_to_mp_jacobian(x: &State) -> Result<Matrix, EstimatorError> {
    let (dx, dy, wx, wy) = (x.x, x.y, x.z, x.w);
    let r2 = dx * dx + dy * dy;
    if !(r2 > 0.0 && r2.is_finite()) {
        return Err(EstimatorError::NumericalFailure("inverse range"));
    }
    let i2 = 1.0 / r2;
    let i3 = i2 / libm::sqrtf(r2);
    let n = (dx * wy - dy * wx) * i2; // β̇
    let m = (dx * wx + dy * wy) * i2; // ṙ/r
    #[rustfmt::skip]
    let j = Matrix::new(
        -dy * i2,                 dx * i2,                  0.0,      0.0,
        (wy - 2.0 * dx * n) * i2, (-wx - 2.0 * dy * n) * i2, -dy * i2, dx * i2,
        (wx - 2.0 * dx * m) * i2, (wy - 2.0 * dy * m) * i2,  dx * i2,  dy * i2,
        -dx * i3,                 -dy * i3,                 0.0,      0.0,
    );
    if j.iter().all(|v| v.is_finite()) {
        Ok(j)
    } else {
        Err(EstimatorError::NumericalFailure("inverse range"))
    }
}

/// Checks that a modified polar state's inverse range `1/r` is positive
/// and finite.
///
/// # Errors
/// [`EstimatorError::NumericalFailure`]`("inverse range")` otherwise.
#[inline]
pub fn check_inverse_range(y: &State) -> Result<(), EstimatorError> {
    if y.w > 0.0 && y.w.is_finite() {
        Ok(())
    } else {
        Err(EstimatorError::NumericalFailure("inverse range"))
    }
}

/// The bearing's measurement row in modified polar coordinates: `β` itself.
const H_BEARING: Row = Row::new(1.0, 0.0, 0.0, 0.0);

/// The modified-polar-coordinate extended Kalman filter (MP-EKF, Aidala &
/// Hammel 1983, IEEE TAC 28(3)) on the nearly-constant-velocity model of
/// the [`Ekf`](super::Ekf).
///
/// The state is that of the target relative to the agent,
/// `y = [β, β̇, ṙ/r, 1/r]`, with `d = p_T − p_A(k)` and
/// `w = v_T − v_A(k)`, `v_A(k)` the observation's
/// [`agent_velocity`](Observation::agent_velocity).
///
/// * **Initialisation** (first step): the [`FilterConfig`]'s Cartesian
///   prior, relative to the first observation's agent,
///   `[p̂_T(0) − p_A(0), v̂_T(0) − v_A(0)]`, converted to modified polar
///   coordinates, its covariance mapped with the Jacobian of the map.
/// * **Prediction** (`k − 1 → k`): `y` to `[d, w]`, `v_T = w + v_A(k−1)`;
///   the target moves at constant velocity, `d' = d + dt·v_T − (p_A(k) −
///   p_A(k−1))`, `v_T' = v_T`, `w' = v_T' − v_A(k)`; back to modified
///   polar. The covariance goes through the Jacobian chain
///   `A = J_c→mp(x') F J_mp→c(y)`: `P' = A P Aᵀ + J_c→mp(x') Q J_c→mp(x')ᵀ`
///   with `F`, `Q` those of [`ConstantVelocity`].
/// * **Correction**: `β` is measured directly (`H = [1, 0, 0, 0]`), the
///   innovation wrapped into `(−π, π]`, the update in Joseph form; `β` is
///   wrapped afterwards. A non-finite bearing means no correction.
/// * **Output**: `[d, v_T = w + v_A(k)]` with the covariance
///   `J_mp→c P J_mp→cᵀ` (that of `[d̂, v̂_T]`, as `p_A`, `v_A` are known).
///
/// A step whose inverse range `1/r` is not positive and finite, or whose
/// innovation variance or covariance is not positive definite, fails with
/// [`EstimatorError::NumericalFailure`] and leaves the filter as it was.
///
/// A step whose agent position is not finite fails with
/// [`EstimatorError::NonFiniteObservation`] after predicting without a
/// correction, relative to the last known agent position (the next step's
/// shift is from there); at the first step, where there is nothing to
/// predict, it leaves the filter unstarted.
///
/// ```
/// use bn_estimators::filter::{FilterConfig, MpEkf};
/// use bn_estimators::{Estimator, Observation, math::Vec2};
/// let mut f = MpEkf::new(FilterConfig::new(0.02, Vec2::new(5.0, 0.0)))?;
/// let obs = Observation {
///     bearing: Vec2::new(-1.0, 0.0),
///     agent_velocity: Vec2::zeros(),
///     agent_position: Vec2::new(15.0, 0.0),
/// };
/// let e = f.step(&obs)?;
/// assert!((e.relative_position - Vec2::new(-10.0, 0.0)).norm() < 1e-3);
/// assert!(e.covariance.is_some());
/// # Ok::<(), bn_estimators::EstimatorError>(())
/// ```
#[derive(Debug, Clone, PartialEq)]
pub struct MpEkf {
    config: FilterConfig,
    model: ConstantVelocity,
    process_noise: Matrix,
    /// `[β, β̇, ṙ/r, 1/r]` at the last step.
    state: State,
    covariance: Matrix,
    /// `p_A` of the last step's observation.
    agent_position: Vec2,
    /// `v_A` of the last step's observation.
    agent_velocity: Vec2,
    started: bool,
}

impl MpEkf {
    /// The smallest inverse range the filter keeps after a correction
    /// (1/m): a range of at most 10 km.
    pub const MIN_INVERSE_RANGE: f32 = 1e-4;

    /// Builds the filter from a validated `config`.
    pub fn new(config: FilterConfig) -> Result<Self, EstimatorError> {
        let config = config.validated()?;
        let model = ConstantVelocity::new(config.dt, config.accel_psd);
        Ok(Self {
            config,
            model,
            process_noise: model.process_noise(),
            state: State::zeros(),
            covariance: Matrix::identity(),
            agent_position: Vec2::zeros(),
            agent_velocity: Vec2::zeros(),
            started: false,
        })
    }

    /// The configuration it was built with.
    pub fn config(&self) -> &FilterConfig {
        &self.config
    }

    /// The current modified polar state `[β, β̇, ṙ/r, 1/r]` (zero before the
    /// first step).
    pub fn state(&self) -> State {
        self.state
    }

    /// The current covariance of the modified polar state.
    pub fn covariance(&self) -> Matrix {
        self.covariance
    }

    /// The prior of the first step, relative to its observation.
    fn initial(&self, obs: &Observation) -> Result<(State, Matrix), EstimatorError> {
        let c = &self.config;
        let d = c.initial_position - obs.agent_position;
        let w = c.initial_velocity - obs.agent_velocity;
        let x = State::new(d.x, d.y, w.x, w.y);
        let y = cartesian_to_mp(&x)?;
        let j = cartesian_to_mp_jacobian(&x)?;
        Ok((
            y,
            symmetrised(&(j * c.initial_covariance() * j.transpose())),
        ))
    }

    /// The predicted mean of `y` (the last step's state) at `obs`, with
    /// the chain Jacobian `A` and `J_c→mp(x')`.
    fn propagate(
        &self,
        y: &State,
        obs: &Observation,
    ) -> Result<(State, Matrix, Matrix), EstimatorError> {
        check_inverse_range(y)?;
        let x = mp_to_cartesian(y);
        // `[d, v_T]`: relative position, absolute target velocity.
        let target = State::new(
            x.x,
            x.y,
            x.z + self.agent_velocity.x,
            x.w + self.agent_velocity.y,
        );
        let moved = self.model.predict_mean(&target);
        let shift = obs.agent_position - self.agent_position;
        let x_next = State::new(
            moved.x - shift.x,
            moved.y - shift.y,
            moved.z - obs.agent_velocity.x,
            moved.w - obs.agent_velocity.y,
        );
        let y_next = cartesian_to_mp(&x_next)?;
        let jc = cartesian_to_mp_jacobian(&x_next)?;
        let a = jc * self.model.transition() * mp_to_cartesian_jacobian(y);
        Ok((y_next, a, jc))
    }
}

impl Estimator for MpEkf {
    fn step(&mut self, observed: &Observation) -> Result<Estimate, EstimatorError> {
        let agent_known = check_agent_position(observed);
        let frame = match agent_known {
            Ok(()) => *observed,
            // Nothing to predict from: the prior waits for a known agent.
            Err(e) if !self.started => return Err(e),
            // No agent position: predict only, in the frame of the last one
            // (the relative state stays relative to it, so the next step's
            // shift is from there), with this step's agent velocity where it
            // is finite.
            Err(_) => Observation {
                bearing: Vec2::new(Real::NAN, Real::NAN),
                agent_velocity: if is_finite(&observed.agent_velocity) {
                    observed.agent_velocity
                } else {
                    self.agent_velocity
                },
                agent_position: self.agent_position,
            },
        };
        let obs = &frame;
        let (mut y, mut p) = if self.started {
            let (y, a, jc) = self.propagate(&self.state, obs)?;
            let p = a * self.covariance * a.transpose() + jc * self.process_noise * jc.transpose();
            (y, symmetrised(&p))
        } else {
            self.initial(obs)?
        };
        if let Some(z) = measured_bearing(obs) {
            let nu = innovation(z, y.x);
            robust_update(
                &mut y,
                &mut p,
                &H_BEARING,
                nu,
                self.config.bearing_variance(),
                self.config.innovation_gate,
                self.config.likelihood,
            )?;
            y.x = wrap_angle(y.x);
            // A correction can push 1/r through zero (a target "beyond
            // infinity"): hold it at the largest range the filter admits.
            if y.w.is_finite() && y.w < Self::MIN_INVERSE_RANGE {
                y.w = Self::MIN_INVERSE_RANGE;
            }
        }
        check_state(&y)?;
        check_inverse_range(&y)?;
        check_covariance(&p, "covariance")?;
        let x = mp_to_cartesian(&y);
        let j = mp_to_cartesian_jacobian(&y);
        let p_cart = symmetrised(&(j * p * j.transpose()));
        let estimate = Estimate::new(
            Vec2::new(x.x, x.y),
            Vec2::new(x.z, x.w) + obs.agent_velocity,
        )
        .with_covariance(p_cart);
        if !estimate.is_finite() {
            return Err(EstimatorError::NumericalFailure("state"));
        }
        check_covariance(&p_cart, "cartesian covariance")?;
        self.state = y;
        self.covariance = p;
        self.agent_position = obs.agent_position;
        self.agent_velocity = obs.agent_velocity;
        self.started = true;
        agent_known?;
        Ok(estimate)
    }

    fn reset(&mut self) {
        self.state = State::zeros();
        self.covariance = Matrix::identity();
        self.agent_position = Vec2::zeros();
        self.agent_velocity = Vec2::zeros();
        self.started = false;
    }
}

impl super::recovery::Restart for MpEkf {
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
    use crate::math::Real;

    fn config(bearing_std: Real) -> FilterConfig {
        FilterConfig {
            accel_psd: 0.5,
            bearing_std,
            ..FilterConfig::new(0.02, Vec2::new(5.0, 0.0))
        }
    }

    /// Central differences of `f` at `x`, column by column, in f64 (the
    /// maps evaluated in f64 by casting through f32 would lose too much).
    fn assert_jacobian(
        f: impl Fn(&nalgebra::Vector4<f64>) -> nalgebra::Vector4<f64>,
        x: &State,
        j: &Matrix,
    ) {
        let x = x.cast::<f64>();
        for col in 0..4 {
            let eps = 1e-6 * (1.0 + x[col].abs());
            let mut xp = x;
            xp[col] += eps;
            let mut xm = x;
            xm[col] -= eps;
            let fd = (f(&xp) - f(&xm)) / (2.0 * eps);
            for row in 0..4 {
                let a = f64::from(j[(row, col)]);
                assert!(
                    (fd[row] - a).abs() < 1e-4 * (1.0 + a.abs()),
                    "({row}, {col}): finite difference {} vs analytic {a}",
                    fd[row]
                );
            }
        }
    }

    fn mp_to_cart_f64(y: &nalgebra::Vector4<f64>) -> nalgebra::Vector4<f64> {
        let (beta, b, c, s) = (y[0], y[1], y[2], y[3]);
        let (sn, cs) = beta.sin_cos();
        nalgebra::Vector4::new(cs / s, sn / s, (c * cs - b * sn) / s, (c * sn + b * cs) / s)
    }

    fn cart_to_mp_f64(x: &nalgebra::Vector4<f64>) -> nalgebra::Vector4<f64> {
        let (dx, dy, wx, wy) = (x[0], x[1], x[2], x[3]);
        let r2 = dx * dx + dy * dy;
        nalgebra::Vector4::new(
            dy.atan2(dx),
            (dx * wy - dy * wx) / r2,
            (dx * wx + dy * wy) / r2,
            1.0 / r2.sqrt(),
        )
    }

    #[test]
    fn jacobians_match_finite_differences() {
        for x in [
            State::new(-10.0, 2.0, 1.0, 3.0),
            State::new(3.0, -4.0, -2.5, 0.5),
            State::new(0.5, 7.0, 30.0, -1.0),
        ] {
            let j = cartesian_to_mp_jacobian(&x).unwrap();
            assert_jacobian(cart_to_mp_f64, &x, &j);
            let y = cartesian_to_mp(&x).unwrap();
            assert_jacobian(mp_to_cart_f64, &y, &mp_to_cartesian_jacobian(&y));
            // The two maps are inverse, and so are their Jacobians.
            assert!((mp_to_cartesian(&y) - x).abs().max() < 1e-4);
            let id = j * mp_to_cartesian_jacobian(&y);
            assert!((id - Matrix::identity()).abs().max() < 1e-4, "{id}");
        }
        assert!(cartesian_to_mp(&State::new(0.0, 0.0, 1.0, 1.0)).is_err());
        assert!(cartesian_to_mp_jacobian(&State::new(0.0, 0.0, 1.0, 1.0)).is_err());
    }

    #[test]
    fn prediction_jacobian_matches_finite_differences() {
        let mut f = MpEkf::new(config(0.01)).unwrap();
        f.agent_position = Vec2::new(15.0, 0.0);
        f.agent_velocity = Vec2::new(1.0, 30.0);
        let obs = Observation {
            bearing: Vec2::new(-1.0, 0.0),
            agent_velocity: Vec2::new(-2.0, 29.0),
            agent_position: Vec2::new(15.02, 0.6),
        };
        let y = cartesian_to_mp(&State::new(-12.0, 1.0, 2.0, -28.0)).unwrap();
        let (_, a, _) = f.propagate(&y, &obs).unwrap();
        // The same map in f64.
        let dt = f64::from(f.config.dt);
        let va = f.agent_velocity.cast::<f64>();
        let vb = obs.agent_velocity.cast::<f64>();
        let shift = (obs.agent_position - f.agent_position).cast::<f64>();
        let map = |y: &nalgebra::Vector4<f64>| {
            let x = mp_to_cart_f64(y);
            let (vx, vy) = (x[2] + va.x, x[3] + va.y);
            cart_to_mp_f64(&nalgebra::Vector4::new(
                x[0] + dt * vx - shift.x,
                x[1] + dt * vy - shift.y,
                vx - vb.x,
                vy - vb.y,
            ))
        };
        assert_jacobian(map, &y, &a);
    }

    #[test]
    fn converges_on_a_constant_velocity_target_and_is_consistent() {
        let (mut nees, mut pos, mut vel) = (0.0, 0.0, 0.0);
        for seed in 0..16 {
            let mut f = MpEkf::new(config(0.01)).unwrap();
            let s = run_noisy_cv(&mut f, 1500, Vec2::new(3.0, -1.0), 0.5, 0.01, seed);
            pos += s.final_position_error / 16.0;
            vel += s.final_velocity_error / 16.0;
            nees += s.mean_nees / 16.0;
        }
        #[cfg(feature = "std")]
        std::println!("MP-EKF: mean final errors {pos} m, {vel} m/s, mean NEES {nees}");
        assert!(
            pos < 0.3 && vel < 1.0,
            "mean final errors {pos} m, {vel} m/s"
        );
        assert!((3.0..5.5).contains(&nees), "mean NEES {nees}");
    }

    #[test]
    fn a_missing_bearing_predicts_only() {
        let mut f = MpEkf::new(config(0.01)).unwrap();
        let obs = Observation {
            bearing: Vec2::new(-1.0, 0.0),
            agent_velocity: Vec2::zeros(),
            agent_position: Vec2::new(15.0, 0.0),
        };
        f.step(&obs).unwrap();
        let (before, p_before) = (f.state(), f.covariance());
        let next = Observation {
            bearing: Vec2::new(Real::NAN, 0.0),
            agent_velocity: Vec2::new(0.0, 30.0),
            agent_position: Vec2::new(15.0, 0.6),
        };
        let (predicted, _, _) = f.propagate(&before, &next).unwrap();
        let e = f.step(&next).unwrap();
        assert_eq!(f.state(), predicted);
        assert!(f.covariance()[(0, 0)] > p_before[(0, 0)]);
        assert!(e.is_finite());
        // The target, at rest in the prior, stays where it was.
        assert!((e.target_position(&next.agent_position) - Vec2::new(5.0, 0.0)).norm() < 1e-4);
        assert!(e.target_velocity.norm() < 1e-4);
    }

    #[test]
    fn a_degenerate_step_is_an_error_and_keeps_the_state() {
        let mut f = MpEkf::new(config(0.01)).unwrap();
        // The agent sits on the prior mean: no modified polar state.
        let on_prior = Observation {
            bearing: Vec2::new(-1.0, 0.0),
            agent_velocity: Vec2::zeros(),
            agent_position: Vec2::new(5.0, 0.0),
        };
        assert_eq!(
            f.step(&on_prior),
            Err(EstimatorError::NumericalFailure("inverse range"))
        );
        assert!(!f.started);
        let obs = Observation {
            agent_position: Vec2::new(15.0, 0.0),
            ..on_prior
        };
        f.step(&obs).unwrap();
        let kept = f.clone();
        // A non-positive inverse range is refused, and nothing changes.
        f.state.w = 0.0;
        let broken = f.clone();
        assert_eq!(
            f.step(&obs),
            Err(EstimatorError::NumericalFailure("inverse range"))
        );
        assert_eq!(f, broken);
        f = kept.clone();
        // Huge observations never give a NaN estimate.
        let wild = Observation {
            bearing: Vec2::new(1e30, -1e-30),
            agent_velocity: Vec2::new(Real::INFINITY, 0.0),
            agent_position: Vec2::new(1e30, 1e30),
        };
        match f.step(&wild) {
            Ok(e) => assert!(e.is_finite()),
            Err(_) => assert_eq!(f, kept),
        }
        f.reset();
        assert!(!f.started);
        assert!(f.step(&obs).is_ok());
    }

    /// A non-finite agent position: that step fails after predicting in the
    /// last agent's frame, and the run carries on (not bit for bit that of
    /// a missing bearing: the Jacobians are taken in another frame); at the
    /// first step the filter waits for a known agent.
    #[test]
    fn a_non_finite_agent_position_fails_the_step_after_predicting() {
        let make = || MpEkf::new(config(0.01)).unwrap();
        check_non_finite_agent_position(make, (0.1, 0.25), (1e-3, 1e-3), false);

        let mut f = make();
        let obs = Observation {
            bearing: Vec2::new(-1.0, 0.0),
            agent_velocity: Vec2::zeros(),
            agent_position: Vec2::new(15.0, 0.0),
        };
        let unknown = Observation {
            agent_position: Vec2::new(Real::NAN, 0.0),
            agent_velocity: Vec2::new(Real::INFINITY, 0.0),
            ..obs
        };
        assert_eq!(
            f.step(&unknown),
            Err(EstimatorError::NonFiniteObservation("agent position"))
        );
        assert_eq!(f, make());
        assert_eq!(f.step(&obs), make().step(&obs));
        // Started: the prediction is kept, relative to the last agent, and
        // a non-finite agent velocity is the last one.
        let before = f.clone();
        assert!(f.step(&unknown).is_err());
        assert!(f.started);
        assert_eq!(f.agent_position, before.agent_position);
        assert_eq!(f.agent_velocity, before.agent_velocity);
        let (predicted, _, _) = before.propagate(&before.state, &obs).unwrap();
        assert_eq!(f.state(), predicted);
        assert!(f.step(&obs).unwrap().is_finite());
    }
}
