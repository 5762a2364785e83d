//! The interacting multiple model (IMM) filter: a nearly-constant-velocity
//! EKF and a coordinated-turn EKF on the same bearing, mixed through a
//! two-state Markov chain (Blom & Bar-Shalom 1988; Bar-Shalom, Li,
//! Kirubarajan 2001, §11.6–11.7).

use super::config::{FilterConfig, Matrix, State};
use super::cv::ConstantVelocity;
use super::gaussian::{
    bearing_jacobian, check_agent_position, check_covariance, check_state, estimate_of, innovation,
    predicted_bearing, scalar_update, usable_bearing,
};
use crate::error::EstimatorError;
use crate::estimator::Estimator;
use crate::math::Real;
use crate::observation::{Estimate, Observation};

/// The coordinated-turn state `[p_Tx, p_Ty, v_Tx, v_Ty, ω]` (world frame,
/// `ω` the turn rate in rad/s, positive counter-clockwise).
pub type CtState = nalgebra::Vector5<Real>;

/// A 5 × 5 matrix over the coordinated-turn state.
pub type CtMatrix = nalgebra::Matrix5<Real>;

/// A row of the coordinated-turn measurement Jacobian (`1 × 5`).
type CtRow = nalgebra::RowVector5<Real>;

/// The coordinated-turn motion model with unknown turn rate
/// (Bar-Shalom, Li, Kirubarajan 2001, §11.7.1): over one period `T`, with
/// `θ = ωT`,
///
/// ```text
/// p⁺ = p + [sin θ/ω  −(1 − cos θ)/ω; (1 − cos θ)/ω  sin θ/ω] v
/// v⁺ = [cos θ  −sin θ; sin θ  cos θ] v,      ω⁺ = ω
/// ```
///
/// linearised by its Jacobian at the current mean. The process noise is
/// the [`ConstantVelocity`] block of density
/// [`accel_psd`](Self::accel_psd) on the kinematic part plus a random walk
/// of the turn rate with density [`turn_rate_psd`](Self::turn_rate_psd)
/// (`Q_ωω = q_ω T`).
///
/// Near `ω = 0` the coefficients `sin θ/ω`, `(1 − cos θ)/ω` and their
/// derivatives are taken from their Taylor series (below
/// [`SERIES_THRESHOLD`](Self::SERIES_THRESHOLD) in `|θ|`), so the model is
/// exactly the constant-velocity one at `ω = 0` and never divides by zero.
///
/// ```
/// use bn_estimators::filter::{CoordinatedTurn, CtState};
/// let ct = CoordinatedTurn::new(0.02, 0.5, 0.1);
/// // At zero turn rate it moves in a straight line.
/// let x = ct.predict_mean(&CtState::new(0.0, 0.0, 2.0, -2.0, 0.0));
/// assert!((x - CtState::new(0.04, -0.04, 2.0, -2.0, 0.0)).abs().max() < 1e-7);
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CoordinatedTurn {
    /// The period `T` (s).
    pub dt: Real,
    /// The white-acceleration density on each axis (m²/s³).
    pub accel_psd: Real,
    /// The turn-rate random-walk density `q_ω` (rad²/s³).
    pub turn_rate_psd: Real,
}

/// `sin θ/θ`, `(1 − cos θ)/θ`, their derivatives in `θ`, and `sin θ`,
/// `cos θ`.
struct TurnCoefficients {
    sin: Real,
    cos: Real,
    f: Real,
    g: Real,
    df: Real,
    dg: Real,
}

impl CoordinatedTurn {
    /// Below this `|ωT|` the coefficients come from their Taylor series.
    ///
    /// In `f32` the closed forms of the derivatives, `(θ cos θ − sin θ)/θ²`
    /// and `(θ sin θ − 1 + cos θ)/θ²`, lose most of their digits to
    /// cancellation well above `θ = 10⁻³` (about 30 % at `10⁻³`), so the
    /// switch is at `0.1`, where the series (to `θ⁶`) are exact to rounding
    /// and the closed forms keep about five digits.
    pub const SERIES_THRESHOLD: Real = 0.1;

    /// The model for period `dt`, acceleration density `accel_psd` and
    /// turn-rate density `turn_rate_psd`.
    pub const fn new(dt: Real, accel_psd: Real, turn_rate_psd: Real) -> Self {
        Self {
            dt,
            accel_psd,
            turn_rate_psd,
        }
    }

    fn coefficients(&self, omega: Real) -> TurnCoefficients {
        let t = omega * self.dt;
        let (sin, cos) = (libm::sinf(t), libm::cosf(t));
        let (f, g, df, dg) = if t.abs() < Self::SERIES_THRESHOLD {
            let t2 = t * t;
            (
                1.0 - t2 / 6.0 * (1.0 - t2 / 20.0 * (1.0 - t2 / 42.0)),
                0.5 * t * (1.0 - t2 / 12.0 * (1.0 - t2 / 30.0 * (1.0 - t2 / 56.0))),
                -t / 3.0 * (1.0 - t2 / 10.0 * (1.0 - t2 / 28.0)),
                0.5 * (1.0 - t2 / 4.0 * (1.0 - t2 / 18.0 * (1.0 - t2 / 40.0))),
            )
        } else {
            let one_minus_cos = 1.0 - cos;
            (
                sin / t,
                one_minus_cos / t,
                (t * cos - sin) / (t * t),
                (t * sin - one_minus_cos) / (t * t),
            )
        };
        TurnCoefficients {
            sin,
            cos,
            f,
            g,
            df,
            dg,
        }
    }

    /// The predicted mean `f(x)`.
    pub fn predict_mean(&self, x: &CtState) -> CtState {
        let k = self.coefficients(x[4]);
        let (a, b) = (self.dt * k.f, self.dt * k.g);
        let (vx, vy) = (x[2], x[3]);
        CtState::new(
            x[0] + a * vx - b * vy,
            x[1] + b * vx + a * vy,
            k.cos * vx - k.sin * vy,
            k.sin * vx + k.cos * vy,
            x[4],
        )
    }

    /// The Jacobian `∂f/∂x` at `x`.
    pub fn jacobian(&self, x: &CtState) -> CtMatrix {
        let dt = self.dt;
        let k = self.coefficients(x[4]);
        let (a, b) = (dt * k.f, dt * k.g);
        // d(T f(ωT))/dω = T² f'(θ).
        let (da, db) = (dt * dt * k.df, dt * dt * k.dg);
        let (vx, vy) = (x[2], x[3]);
        let mut j = CtMatrix::identity();
        j[(0, 2)] = a;
        j[(0, 3)] = -b;
        j[(0, 4)] = da * vx - db * vy;
        j[(1, 2)] = b;
        j[(1, 3)] = a;
        j[(1, 4)] = db * vx + da * vy;
        j[(2, 2)] = k.cos;
        j[(2, 3)] = -k.sin;
        j[(2, 4)] = -dt * (k.sin * vx + k.cos * vy);
        j[(3, 2)] = k.sin;
        j[(3, 3)] = k.cos;
        j[(3, 4)] = dt * (k.cos * vx - k.sin * vy);
        j
    }

    /// The process noise: the constant-velocity block of
    /// [`accel_psd`](Self::accel_psd) and `q_ω T` on the turn rate.
    pub fn process_noise(&self) -> CtMatrix {
        let cv = ConstantVelocity::new(self.dt, self.accel_psd).process_noise();
        let mut q = CtMatrix::zeros();
        q.fixed_view_mut::<4, 4>(0, 0).copy_from(&cv);
        q[(4, 4)] = self.turn_rate_psd * self.dt;
        q
    }
}

/// The IMM's parameters beyond the shared [`FilterConfig`].
///
/// Defaults, for a 50 Hz filter and targets whose manoeuvres last about
/// 1.5 s:
/// * `switch_to_turn = switch_to_straight = 1/75` per step: a mean sojourn
///   of 75 steps (1.5 s at 50 Hz) in either mode, so the chain's
///   stationary (and initial) mode probabilities are ½, ½;
/// * `ct_accel_psd = 0.5` m²/s³: the turn explains the manoeuvre, so the
///   coordinated-turn model needs little acceleration noise of its own;
/// * `turn_rate_psd = 0.1` rad²/s³: the turn rate wanders by about
///   0.3 rad/s in a second;
/// * `turn_rate_std = 0.5` rad/s: the prior `N(0, σ_ω²)` on the turn rate.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ImmParams {
    /// White-acceleration density of the coordinated-turn model (m²/s³).
    pub ct_accel_psd: Real,
    /// Turn-rate random-walk density `q_ω` (rad²/s³).
    pub turn_rate_psd: Real,
    /// Prior standard deviation of the turn rate `σ_ω` (rad/s), about a
    /// zero mean.
    pub turn_rate_std: Real,
    /// Probability per step of switching from constant velocity to the
    /// coordinated turn, in `(0, 1)`.
    pub switch_to_turn: Real,
    /// Probability per step of switching from the coordinated turn to
    /// constant velocity, in `(0, 1)`.
    pub switch_to_straight: Real,
}

impl Default for ImmParams {
    fn default() -> Self {
        Self {
            ct_accel_psd: 0.5,
            turn_rate_psd: 0.1,
            turn_rate_std: 0.5,
            switch_to_turn: 1.0 / 75.0,
            switch_to_straight: 1.0 / 75.0,
        }
    }
}

impl ImmParams {
    /// The parameters, checked: densities finite and non-negative,
    /// `turn_rate_std` finite and positive, switch probabilities in
    /// `(0, 1)`.
    pub fn validated(self) -> Result<Self, EstimatorError> {
        let check = |name, value: Real, ok: bool| {
            if value.is_finite() && ok {
                Ok(())
            } else {
                Err(EstimatorError::BadGain { name, value })
            }
        };
        check(
            "imm ct_accel_psd",
            self.ct_accel_psd,
            self.ct_accel_psd >= 0.0,
        )?;
        check(
            "imm turn_rate_psd",
            self.turn_rate_psd,
            self.turn_rate_psd >= 0.0,
        )?;
        check(
            "imm turn_rate_std",
            self.turn_rate_std,
            self.turn_rate_std > 0.0,
        )?;
        let unit = |p: Real| p > 0.0 && p < 1.0;
        check(
            "imm switch_to_turn",
            self.switch_to_turn,
            unit(self.switch_to_turn),
        )?;
        check(
            "imm switch_to_straight",
            self.switch_to_straight,
            unit(self.switch_to_straight),
        )?;
        Ok(self)
    }
}

/// The interacting multiple model filter (IMM; Blom & Bar-Shalom 1988;
/// Bar-Shalom, Li, Kirubarajan 2001, §11.6) over two EKFs on the bearing
/// angle:
///
/// * mode 0, nearly constant velocity: the [`Ekf`](super::Ekf)'s
///   4-state model with the config's `accel_psd`;
/// * mode 1, coordinated turn with unknown turn rate: the 5-state
///   [`CoordinatedTurn`] model of [`ImmParams`], turn-rate prior
///   `N(0, σ_ω²)`.
///
/// Each [`step`](Estimator::step) (after the first, where the prior
/// applies) mixes the two models' posteriors with the Markov chain's
/// mixing weights, predicts each, and corrects each with the bearing
/// (wrapped innovation, Joseph form). The mode probabilities are updated
/// with each model's likelihood `N(ν; 0, S)` and floored at
/// [`MIN_MODE_PROBABILITY`](Self::MIN_MODE_PROBABILITY); without a bearing
/// (non-finite) they only go through the Markov chain.
///
/// Mixing across the two dimensions: the constant-velocity model's state
/// enters the coordinated-turn mixture augmented with the turn-rate
/// model's own turn-rate mean and variance (no cross-covariance), the
/// "unbiased mixing" of Granström, Willett & Bar-Shalom 2015, so a mode
/// switch neither drags the turn rate towards zero nor inflates it; the
/// coordinated-turn model enters the constant-velocity mixture through its
/// 4-state marginal.
///
/// The returned [`Estimate`] is the moment-matched combination of the two
/// posteriors (mean and covariance with the spread-of-means term). A step
/// whose innovation variance or any covariance is not positive definite
/// fails and leaves the filter as it was. A step whose agent position is
/// not finite mixes and predicts as without a bearing, keeps that and fails
/// with [`EstimatorError::NonFiniteObservation`].
///
/// ```
/// use bn_estimators::filter::{FilterConfig, Imm, ImmParams};
/// use bn_estimators::{Estimator, Observation, math::Vec2};
/// let cfg = FilterConfig::new(0.02, Vec2::new(5.0, 0.0));
/// let mut imm = Imm::new(cfg, ImmParams::default())?;
/// let obs = Observation {
///     bearing: Vec2::new(-1.0, 0.0),
///     agent_velocity: Vec2::zeros(),
///     agent_position: Vec2::new(15.0, 0.0),
/// };
/// let e = imm.step(&obs)?;
/// assert!(e.covariance.is_some());
/// let [cv, ct] = imm.mode_probabilities();
/// assert!((cv + ct - 1.0).abs() < 1e-6);
/// # Ok::<(), bn_estimators::EstimatorError>(())
/// ```
#[derive(Debug, Clone, PartialEq)]
pub struct Imm {
    config: FilterConfig,
    params: ImmParams,
    cv: ConstantVelocity,
    cv_noise: Matrix,
    ct: CoordinatedTurn,
    ct_noise: CtMatrix,
    /// `transition[i][j]`: probability of mode `j` at `k` given mode `i`
    /// at `k − 1`.
    transition: [[Real; 2]; 2],
    cv_state: State,
    cv_covariance: Matrix,
    ct_state: CtState,
    ct_covariance: CtMatrix,
    modes: [Real; 2],
    state: State,
    covariance: Matrix,
    started: bool,
}

impl Imm {
    /// The floor of each mode probability, so neither mode dies
    /// numerically.
    pub const MIN_MODE_PROBABILITY: Real = 1e-6;

    /// Builds the filter from a validated `config` and `params`.
    pub fn new(config: FilterConfig, params: ImmParams) -> Result<Self, EstimatorError> {
        let config = config.validated()?;
        let params = params.validated()?;
        let cv = ConstantVelocity::new(config.dt, config.accel_psd);
        let ct = CoordinatedTurn::new(config.dt, params.ct_accel_psd, params.turn_rate_psd);
        let (a, b) = (params.switch_to_turn, params.switch_to_straight);
        let mut imm = Self {
            config,
            params,
            cv,
            cv_noise: cv.process_noise(),
            ct,
            ct_noise: ct.process_noise(),
            transition: [[1.0 - a, a], [b, 1.0 - b]],
            cv_state: State::zeros(),
            cv_covariance: Matrix::zeros(),
            ct_state: CtState::zeros(),
            ct_covariance: CtMatrix::zeros(),
            modes: [0.5, 0.5],
            state: State::zeros(),
            covariance: Matrix::zeros(),
            started: false,
        };
        imm.reset();
        Ok(imm)
    }

    /// The configuration it was built with.
    pub fn config(&self) -> &FilterConfig {
        &self.config
    }

    /// The IMM parameters it was built with.
    pub fn params(&self) -> &ImmParams {
        &self.params
    }

    /// The combined state mean `[p_T, v_T]`.
    pub fn state(&self) -> State {
        self.state
    }

    /// The combined state covariance (spread of the means included).
    pub fn covariance(&self) -> Matrix {
        self.covariance
    }

    /// The mode probabilities `[constant velocity, coordinated turn]`.
    pub fn mode_probabilities(&self) -> [Real; 2] {
        self.modes
    }

    /// The coordinated-turn model's turn rate: mean and standard deviation
    /// (rad/s).
    pub fn turn_rate(&self) -> (Real, Real) {
        (
            self.ct_state[4],
            libm::sqrtf(self.ct_covariance[(4, 4)].max(0.0)),
        )
    }

    /// The mixing step: the predicted mode probabilities `c_j` and each
    /// model's mixed initial condition.
    fn mixed(&self) -> ([Real; 2], State, Matrix, CtState, CtMatrix) {
        let pi = &self.transition;
        let mu = &self.modes;
        let c = [
            pi[0][0] * mu[0] + pi[1][0] * mu[1],
            pi[0][1] * mu[0] + pi[1][1] * mu[1],
        ];
        // w[i][j]: probability of mode i at k − 1 given mode j at k.
        let w = |i: usize, j: usize| pi[i][j] * mu[i] / c[j];

        // Into the 4-state CV model: the CT model's marginal.
        let ct_head = head(&self.ct_state);
        let ct_block: Matrix = self.ct_covariance.fixed_view::<4, 4>(0, 0).into_owned();
        let (w0, w1) = (w(0, 0), w(1, 0));
        let x0 = self.cv_state * w0 + ct_head * w1;
        let (d0, d1) = (self.cv_state - x0, ct_head - x0);
        let p0 =
            (self.cv_covariance + d0 * d0.transpose()) * w0 + (ct_block + d1 * d1.transpose()) * w1;

        // Into the 5-state CT model: the CV state augmented with the CT
        // model's own turn rate (mean and variance, no cross-covariance).
        let mut cv_aug = CtState::zeros();
        cv_aug.fixed_rows_mut::<4>(0).copy_from(&self.cv_state);
        cv_aug[4] = self.ct_state[4];
        let mut cv_aug_p = CtMatrix::zeros();
        cv_aug_p
            .fixed_view_mut::<4, 4>(0, 0)
            .copy_from(&self.cv_covariance);
        cv_aug_p[(4, 4)] = self.ct_covariance[(4, 4)];
        let (w0, w1) = (w(0, 1), w(1, 1));
        let x1 = cv_aug * w0 + self.ct_state * w1;
        let (d0, d1) = (cv_aug - x1, self.ct_state - x1);
        let p1 =
            (cv_aug_p + d0 * d0.transpose()) * w0 + (self.ct_covariance + d1 * d1.transpose()) * w1;
        (c, x0, p0, x1, p1)
    }
}

/// The kinematic part `[p_T, v_T]` of a coordinated-turn state.
#[inline]
fn head(x: &CtState) -> State {
    State::new(x[0], x[1], x[2], x[3])
}

/// The Kalman update of the 5-state model for one scalar measurement, in
/// Joseph form; returns the innovation variance.
fn ct_scalar_update(
    x: &mut CtState,
    p: &mut CtMatrix,
    h: &CtRow,
    nu: Real,
    r: Real,
) -> Result<Real, EstimatorError> {
    let ph = *p * h.transpose();
    let s = (h * ph)[0] + r;
    if !(s > 0.0 && s.is_finite()) {
        return Err(EstimatorError::NumericalFailure("innovation variance"));
    }
    let k = ph / s;
    *x += k * nu;
    let a = CtMatrix::identity() - k * h;
    *p = a * *p * a.transpose() + k * (r * k.transpose());
    Ok(s)
}

/// Checks that a 5 × 5 covariance is symmetric positive definite and
/// finite (its LDLᵀ pivots), naming `what` otherwise.
fn check_ct_covariance(p: &CtMatrix, what: &'static str) -> Result<(), EstimatorError> {
    let mut a = *p;
    for j in 0..5 {
        let d = a[(j, j)];
        if !(d > 0.0 && d.is_finite()) {
            return Err(EstimatorError::NumericalFailure(what));
        }
        for i in j + 1..5 {
            let f = a[(i, j)] / d;
            for k in j + 1..=i {
                a[(i, k)] -= f * a[(k, j)];
            }
        }
    }
    Ok(())
}

/// `ln N(ν; 0, S)` up to the constant `−½ ln 2π`.
#[inline]
fn log_likelihood(nu: Real, s: Real) -> Real {
    -0.5 * (nu * nu / s + libm::logf(s))
}

/// Two mode probabilities, each floored at
/// [`Imm::MIN_MODE_PROBABILITY`], summing to one.
#[inline]
fn floored(ct: Real) -> [Real; 2] {
    let lo = Imm::MIN_MODE_PROBABILITY;
    let ct = ct.clamp(lo, 1.0 - lo);
    [1.0 - ct, ct]
}

impl Estimator for Imm {
    fn step(&mut self, obs: &Observation) -> Result<Estimate, EstimatorError> {
        let (c, mut x0, mut p0, mut x1, mut p1) = if self.started {
            let (c, x0, p0, x1, p1) = self.mixed();
            let f1 = self.ct.jacobian(&x1);
            (
                c,
                self.cv.predict_mean(&x0),
                self.cv.predict_covariance(&p0, &self.cv_noise),
                self.ct.predict_mean(&x1),
                f1 * p1 * f1.transpose() + self.ct_noise,
            )
        } else {
            (
                self.modes,
                self.cv_state,
                self.cv_covariance,
                self.ct_state,
                self.ct_covariance,
            )
        };

        let likelihood = self.config.likelihood;
        let measured = usable_bearing(obs).and_then(|z| {
            if !likelihood.is_gated() {
                // A heavy-tailed likelihood keeps every bearing.
                return Some(z);
            }
            // An outlier for both modes (`ν² / S` above the gate in each) is
            // rejected: the step only predicts and mixes.
            let r = self.config.bearing_variance();
            let a = &obs.agent_position;
            let gate = self.config.innovation_gate;
            let outlier_for = |nu: Real, s: Real| nu * nu > gate * s;
            let x1_head = head(&x1);
            match (bearing_jacobian(&x0, a), bearing_jacobian(&x1_head, a)) {
                (Ok(h0), Ok(h)) => {
                    let h1 = CtRow::new(h[0], h[1], 0.0, 0.0, 0.0);
                    let s0 = (h0 * (p0 * h0.transpose()))[0] + r;
                    let s1 = (h1 * (p1 * h1.transpose()))[0] + r;
                    let nu0 = innovation(z, predicted_bearing(&x0, a));
                    let nu1 = innovation(z, predicted_bearing(&x1_head, a));
                    (!(outlier_for(nu0, s0) && outlier_for(nu1, s1))).then_some(z)
                }
                // Let the update below report the degenerate geometry.
                _ => Some(z),
            }
        });
        let modes = if let Some(z) = measured {
            let r = self.config.bearing_variance();
            let a = &obs.agent_position;
            let h0 = bearing_jacobian(&x0, a)?;
            let nu0 = innovation(z, predicted_bearing(&x0, a));
            let x1_head = head(&x1);
            let h = bearing_jacobian(&x1_head, a)?;
            let h1 = CtRow::new(h[0], h[1], 0.0, 0.0, 0.0);
            let nu1 = innovation(z, predicted_bearing(&x1_head, a));
            // Each mode's bearing noise, inflated by a heavy-tailed
            // likelihood (`r` itself behind the gate).
            let (r0, r1) = if likelihood.is_gated() {
                (r, r)
            } else {
                let s0 = (h0 * (p0 * h0.transpose()))[0] + r;
                let s1 = (h1 * (p1 * h1.transpose()))[0] + r;
                (
                    r + (likelihood.inflation(nu0 * nu0 / s0) - 1.0) * s0,
                    r + (likelihood.inflation(nu1 * nu1 / s1) - 1.0) * s1,
                )
            };
            let s0 = scalar_update(&mut x0, &mut p0, &h0, nu0, r0)?;
            let s1 = ct_scalar_update(&mut x1, &mut p1, &h1, nu1, r1)?;
            let (l0, l1) = (log_likelihood(nu0, s0), log_likelihood(nu1, s1));
            let m = l0.max(l1);
            let (w0, w1) = (c[0] * libm::expf(l0 - m), c[1] * libm::expf(l1 - m));
            let ct = w1 / (w0 + w1);
            if !ct.is_finite() {
                return Err(EstimatorError::NumericalFailure("mode probabilities"));
            }
            floored(ct)
        } else {
            floored(c[1] / (c[0] + c[1]))
        };

        check_state(&x0)?;
        check_covariance(&p0, "cv covariance")?;
        if !x1.iter().all(|v| v.is_finite()) {
            return Err(EstimatorError::NumericalFailure("ct state"));
        }
        check_ct_covariance(&p1, "ct covariance")?;

        // Moment-matched combination of the two posteriors.
        let x1_head = head(&x1);
        let p1_block: Matrix = p1.fixed_view::<4, 4>(0, 0).into_owned();
        let x = x0 * modes[0] + x1_head * modes[1];
        let (d0, d1) = (x0 - x, x1_head - x);
        let p = (p0 + d0 * d0.transpose()) * modes[0] + (p1_block + d1 * d1.transpose()) * modes[1];
        check_state(&x)?;
        check_covariance(&p, "covariance")?;

        self.cv_state = x0;
        self.cv_covariance = p0;
        self.ct_state = x1;
        self.ct_covariance = p1;
        self.modes = modes;
        self.state = x;
        self.covariance = p;
        self.started = true;
        check_agent_position(obs)?;
        Ok(estimate_of(&x, &p, &obs.agent_position))
    }

    fn reset(&mut self) {
        let x = self.config.initial_state();
        let p = self.config.initial_covariance();
        self.cv_state = x;
        self.cv_covariance = p;
        self.ct_state = CtState::new(x[0], x[1], x[2], x[3], 0.0);
        self.ct_covariance = CtMatrix::zeros();
        self.ct_covariance
            .fixed_view_mut::<4, 4>(0, 0)
            .copy_from(&p);
        let sw = self.params.turn_rate_std;
        self.ct_covariance[(4, 4)] = sw * sw;
        // The Markov chain's stationary distribution.
        let (a, b) = (self.params.switch_to_turn, self.params.switch_to_straight);
        self.modes = floored(a / (a + b));
        self.state = x;
        self.covariance = p;
        self.started = false;
    }
}

impl super::recovery::Restart for Imm {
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
    use crate::filter::testing::{check_non_finite_agent_position, run_noisy_cv, run_turning};
    use crate::math::Vec2;
    use std::println;

    fn config() -> FilterConfig {
        FilterConfig {
            accel_psd: 0.5,
            bearing_std: 0.01,
            ..FilterConfig::new(0.02, Vec2::new(5.0, 0.0))
        }
    }

    fn first_obs() -> Observation {
        Observation {
            bearing: Vec2::new(-1.0, 0.0),
            agent_velocity: Vec2::zeros(),
            agent_position: Vec2::new(15.0, 0.0),
        }
    }

    /// An [`Imm`] that averages its coordinated-turn probability over the
    /// steps from `from` on.
    struct Recording {
        imm: Imm,
        from: usize,
        k: usize,
        ct_sum: f64,
        n: usize,
    }

    impl Recording {
        fn new(imm: Imm, from: usize) -> Self {
            Self {
                imm,
                from,
                k: 0,
                ct_sum: 0.0,
                n: 0,
            }
        }

        fn mean_ct(&self) -> f64 {
            self.ct_sum / self.n as f64
        }
    }

    impl Estimator for Recording {
        fn step(&mut self, obs: &Observation) -> Result<Estimate, EstimatorError> {
            let e = self.imm.step(obs)?;
            if self.k >= self.from {
                self.ct_sum += f64::from(self.imm.mode_probabilities()[1]);
                self.n += 1;
            }
            self.k += 1;
            Ok(e)
        }

        fn reset(&mut self) {
            self.imm.reset();
        }
    }

    #[test]
    fn converges_on_a_constant_velocity_target_and_is_consistent() {
        let (mut nees, mut pos, mut vel, mut ct) = (0.0, 0.0, 0.0, 0.0);
        for seed in 0..16 {
            let imm = Imm::new(config(), ImmParams::default()).unwrap();
            let mut rec = Recording::new(imm, 0);
            let s = run_noisy_cv(&mut rec, 1500, Vec2::new(3.0, -1.0), 0.5, 0.01, seed);
            pos += s.final_position_error / 16.0;
            vel += s.final_velocity_error / 16.0;
            nees += s.mean_nees / 16.0;
            ct += rec.mean_ct() / 16.0;
        }
        println!("IMM on noisy CV: pos {pos} m, vel {vel} m/s, NEES {nees}, P(CT) {ct}");
        assert!(
            pos < 0.3 && vel < 1.0,
            "mean final errors {pos} m, {vel} m/s"
        );
        assert!((2.5..6.0).contains(&nees), "mean NEES {nees}");
        assert!(ct < 0.5, "mean coordinated-turn probability {ct}");
    }

    #[test]
    fn beats_the_ekf_on_a_turning_target() {
        let (mut imm_err, mut ekf_err, mut ct, mut imm_nees, mut ekf_nees) =
            (0.0, 0.0, 0.0, 0.0, 0.0);
        let (mut imm_vel, mut ekf_vel) = (0.0, 0.0);
        let mut omega = 0.0;
        const SEEDS: u64 = 8;
        let n = SEEDS as Real;
        for seed in 0..SEEDS {
            let imm = Imm::new(config(), ImmParams::default()).unwrap();
            let mut rec = Recording::new(imm, 750);
            let s = run_turning(&mut rec, 1500, 20.0, 0.4, 0.01, seed);
            imm_err += s.mean_position_error / n;
            imm_vel += s.mean_velocity_error / n;
            imm_nees += s.mean_nees / SEEDS as f64;
            ct += rec.mean_ct() / SEEDS as f64;
            omega += rec.imm.turn_rate().0 / n;
            let mut ekf = Ekf::new(config()).unwrap();
            let s = run_turning(&mut ekf, 1500, 20.0, 0.4, 0.01, seed);
            ekf_err += s.mean_position_error / n;
            ekf_vel += s.mean_velocity_error / n;
            ekf_nees += s.mean_nees / SEEDS as f64;
        }
        println!(
            "turning target: IMM pos {imm_err} m vel {imm_vel} m/s NEES {imm_nees} P(CT) {ct} \
             omega {omega}; EKF pos {ekf_err} m vel {ekf_vel} m/s NEES {ekf_nees}"
        );
        assert!(
            imm_err < ekf_err,
            "mean position error IMM {imm_err} m vs EKF {ekf_err} m"
        );
        assert!(ct > 0.5, "mean coordinated-turn probability {ct}");
        assert!((omega - 0.4).abs() < 0.05, "final turn rate {omega}");
    }

    #[test]
    fn a_missing_bearing_predicts_only() {
        let mut imm = Imm::new(config(), ImmParams::default()).unwrap();
        // A bearing off the prior, so that the models move.
        let obs = Observation {
            bearing: Vec2::new(-1.0, 0.2).normalize(),
            ..first_obs()
        };
        imm.step(&obs).unwrap();
        imm.step(&obs).unwrap();
        let mu = imm.mode_probabilities();
        let p_before = imm.covariance();
        let (cv_before, ct_before) = (imm.cv_state, imm.ct_state);
        let (c, x0, _, x1, _) = imm.mixed();
        let e = imm
            .step(&Observation {
                bearing: Vec2::new(Real::NAN, 0.0),
                ..obs
            })
            .unwrap();
        assert!(e.is_finite());
        // The mode probabilities only go through the Markov chain.
        let pi = imm.transition;
        let expected = pi[0][1] * mu[0] + pi[1][1] * mu[1];
        assert!((imm.mode_probabilities()[1] - expected).abs() < 1e-6);
        assert!((c[1] - expected).abs() < 1e-6);
        // Each model is its mixed prediction, nothing more.
        assert_eq!(imm.cv_state, imm.cv.predict_mean(&x0));
        assert_eq!(imm.ct_state, imm.ct.predict_mean(&x1));
        assert_ne!(imm.cv_state, cv_before);
        assert_ne!(imm.ct_state, ct_before);
        assert!(imm.covariance()[(0, 0)] > p_before[(0, 0)]);
        assert!(imm.covariance()[(1, 1)] > p_before[(1, 1)]);
    }

    #[test]
    fn ct_jacobian_matches_finite_differences() {
        let state = |w| CtState::new(0.0, 0.0, 3.0, -2.0, w);
        for dt in [1.0, 0.1] {
            let ct = CoordinatedTurn::new(dt, 0.5, 0.1);
            // θ = ωT below, at and above the series threshold, and large.
            for th in [0.0, 1e-6, 1e-4, 1e-3, 0.05, 0.0999, 0.1001, 0.4, 1.5, -0.7] {
                let x = state(th / dt);
                let j = ct.jacobian(&x);
                for col in 0..5 {
                    let eps = if col == 4 { 1e-2 / dt } else { 1e-2 };
                    let (mut xp, mut xm) = (x, x);
                    xp[col] += eps;
                    xm[col] -= eps;
                    let fd = (ct.predict_mean(&xp) - ct.predict_mean(&xm)) / (2.0 * eps);
                    for row in 0..5 {
                        let (a, b) = (fd[row], j[(row, col)]);
                        let tol = 2e-3 * (1.0 + b.abs());
                        assert!(
                            (a - b).abs() < tol,
                            "dt {dt} θ {th} ∂{row}/∂{col}: fd {a} vs {b}"
                        );
                    }
                }
            }
        }
        // At ω = 0 the kinematic part is the constant-velocity model, and the
        // series and closed forms meet at the threshold.
        let ct = CoordinatedTurn::new(0.02, 0.5, 0.1);
        let cv = ConstantVelocity::new(0.02, 0.5);
        let x = CtState::new(1.0, 2.0, 3.0, -4.0, 0.0);
        assert_eq!(head(&ct.predict_mean(&x)), cv.predict_mean(&head(&x)));
        let j: Matrix = ct.jacobian(&x).fixed_view::<4, 4>(0, 0).into_owned();
        assert_eq!(j, cv.transition());
        assert_eq!(ct.jacobian(&x)[(0, 4)], 0.02 * 0.02 * 0.5 * 4.0);
        let (below, above) = (
            ct.coefficients(0.0999999 / 0.02),
            ct.coefficients(0.1 / 0.02),
        );
        for (a, b) in [
            (below.f, above.f),
            (below.g, above.g),
            (below.df, above.df),
            (below.dg, above.dg),
        ] {
            assert!((a - b).abs() < 1e-5, "{a} vs {b}");
        }
        let q = ct.process_noise();
        assert_eq!(q.fixed_view::<4, 4>(0, 0).into_owned(), cv.process_noise());
        assert!((q[(4, 4)] - 0.1 * 0.02).abs() < 1e-9);
    }

    #[test]
    fn a_degenerate_step_is_an_error_and_keeps_the_state() {
        let mut imm = Imm::new(config(), ImmParams::default()).unwrap();
        let fresh = imm.clone();
        // The agent sits on the estimate: no Jacobian.
        let obs = Observation {
            agent_position: Vec2::new(5.0, 0.0),
            ..first_obs()
        };
        assert!(matches!(
            imm.step(&obs),
            Err(EstimatorError::NumericalFailure(_))
        ));
        assert_eq!(imm, fresh);
        // The same after some steps.
        imm.step(&first_obs()).unwrap();
        imm.step(&first_obs()).unwrap();
        let before = imm.clone();
        // On the constant-velocity model's prediction this time.
        let (_, x0, _, _, _) = imm.mixed();
        let x = imm.cv.predict_mean(&x0);
        let on_it = Observation {
            agent_position: Vec2::new(x[0], x[1]),
            ..first_obs()
        };
        assert!(matches!(
            imm.step(&on_it),
            Err(EstimatorError::NumericalFailure(_))
        ));
        assert_eq!(imm, before);
        // Huge observations never give a NaN estimate.
        let wild = Observation {
            bearing: Vec2::new(1e30, -1e-30),
            agent_velocity: Vec2::new(Real::INFINITY, 0.0),
            agent_position: Vec2::new(1e30, 1e30),
        };
        if let Ok(e) = imm.step(&wild) {
            assert!(e.is_finite());
        }
        imm.reset();
        assert_eq!(imm, fresh);
    }

    #[test]
    fn rejects_bad_parameters() {
        let ok = ImmParams::default();
        assert!(Imm::new(config(), ok).is_ok());
        for bad in [
            ImmParams {
                ct_accel_psd: -1.0,
                ..ok
            },
            ImmParams {
                turn_rate_psd: Real::NAN,
                ..ok
            },
            ImmParams {
                turn_rate_std: 0.0,
                ..ok
            },
            ImmParams {
                switch_to_turn: 0.0,
                ..ok
            },
            ImmParams {
                switch_to_straight: 1.0,
                ..ok
            },
        ] {
            assert!(matches!(
                Imm::new(config(), bad),
                Err(EstimatorError::BadGain { .. })
            ));
        }
        assert!(
            Imm::new(
                FilterConfig {
                    dt: 0.0,
                    ..config()
                },
                ok
            )
            .is_err()
        );
    }

    /// A non-finite agent position: that step fails after predicting (and
    /// mixing), the rest of the run is that of a missing bearing there.
    #[test]
    fn a_non_finite_agent_position_fails_the_step_after_predicting() {
        let make = || Imm::new(config(), ImmParams::default()).unwrap();
        check_non_finite_agent_position(make, (0.1, 0.25), (1e-3, 1e-3), true);
    }
}
