//! A model-matched EKF for the nonholonomic (unicycle) target: speed,
//! heading, yaw rate and both accelerations in the state.

use super::config::Matrix;
use super::gaussian::{
    BearingLikelihood, check_agent_position, robust_update, symmetrised, usable_bearing,
};
use crate::error::{EstimatorError, check_gain};
use crate::estimator::Estimator;
use crate::math::{Real, Vec2, is_finite, wrap_angle};
use crate::observation::{Estimate, Observation};

/// The state `[p_Tx, p_Ty, v_Tx, v_Ty, ω, a, α]`: position (m), velocity
/// (m/s, world frame), yaw rate (rad/s), along-track acceleration (m/s²)
/// and angular acceleration (rad/s²).
pub type NhState = nalgebra::SVector<Real, 7>;

/// A 7 × 7 matrix over [`NhState`].
pub type NhMatrix = nalgebra::SMatrix<Real, 7, 7>;

/// A row of the measurement Jacobian (`1 × 7`).
type NhRow = nalgebra::SMatrix<Real, 1, 7>;

/// The parameters of [`NonholonomicEkf`]: prior, noise and gate.
///
/// The motion model is the nonholonomic double integrator (speed `s`,
/// heading `θ`) stepped by explicit Euler at `dt`, as the simulator steps
/// its target, written for a Cartesian velocity `v = s [cos θ, sin θ]`:
///
/// ```text
/// p⁺ = p + v dt,   v⁺ = R(ω dt) (v + a dt v / max(‖v‖, 1 m/s)),   ω⁺ = ω + α dt
/// ```
///
/// (`R` a rotation; above 1 m/s the middle line is exactly
/// `s⁺ = s + a dt`, `θ⁺ = θ + ω dt`; below it the along-track acceleration
/// fades out, so the model stays smooth through a standstill, where a
/// heading is undefined). The accelerations `a`, `α` are random walks
/// (densities [`accel_psd`](Self::accel_psd),
/// [`angular_accel_psd`](Self::angular_accel_psd)); white noise on `ω`
/// and a nearly-constant-velocity block of density
/// [`velocity_psd`](Self::velocity_psd) on `[p, v]` absorb what the model
/// leaves out (clipping at the speed and yaw-rate limits, the reset of
/// `ω`). The velocity being Cartesian, the prior and a standstill need no
/// heading.
///
/// Defaults, from the nonholonomic target's documented statistics (its
/// inputs are redrawn every 1.5 s from `a ~ U[−5, 5]` m/s²,
/// `α ~ U[−π/2, π/2]` rad/s², with `ω` reset to zero): a jump of variance
/// `σ² = w²/12` every 1.5 s is a random walk of density `σ²/1.5`, so
/// `accel_psd = 100/12/1.5 ≈ 5.6`, `angular_accel_psd = π²/12/1.5 ≈ 0.55`
/// and `yaw_rate_psd = 0.7` rad²/s³ (the reset of a yaw rate of about
/// 1 rad/s every 1.5 s); `velocity_psd = 1` m²/s³. The limits are the
/// nonholonomic preset's: 20 m/s, π/2 rad/s, 5 m/s², π/2 rad/s². The prior is the other
/// filters' (`p̂_T(0) ± 5` m, velocity `0 ± 5` m/s per axis), with the yaw
/// rate `0 ± 0.5` rad/s and the accelerations `0 ± 3` m/s² and
/// `0 ± 1` rad/s².
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NonholonomicParams {
    /// Control period `dt` (s).
    pub dt: Real,
    /// Bearing noise standard deviation (rad). Keep it at 0.003 rad or
    /// more even for an exact sensor: smaller values make the first
    /// corrections, while the prior is still far off, overconfident (at
    /// 0.001 rad the unit test's track diverges).
    pub bearing_std: Real,
    /// Outlier gate on `ν²/S` (χ², one degree of freedom), as
    /// [`FilterConfig::innovation_gate`](super::FilterConfig::innovation_gate).
    pub innovation_gate: Real,
    /// How a far bearing is weighed: behind the gate (the default) or by
    /// a heavy-tailed likelihood ([`BearingLikelihood`]).
    pub likelihood: BearingLikelihood,
    /// Prior mean of the target position `p̂_T(0)` (m).
    pub initial_position: Vec2,
    /// Prior spread of each position component (m).
    pub position_std: Real,
    /// Prior spread of each velocity component about zero (m/s).
    pub velocity_std: Real,
    /// Prior yaw-rate spread about zero (rad/s).
    pub yaw_rate_std: Real,
    /// Prior linear-acceleration spread about zero (m/s²).
    pub accel_std: Real,
    /// Prior angular-acceleration spread about zero (rad/s²).
    pub angular_accel_std: Real,
    /// Random-walk density of the linear acceleration (m²/s⁵).
    pub accel_psd: Real,
    /// Random-walk density of the angular acceleration (rad²/s⁵).
    pub angular_accel_psd: Real,
    /// White-noise density on the yaw rate (rad²/s³).
    pub yaw_rate_psd: Real,
    /// White-acceleration density of the nearly-constant-velocity block
    /// on `[p, v]` (m²/s³).
    pub velocity_psd: Real,
    /// The target's largest speed (m/s): the mean's speed is clipped to
    /// it after every step.
    pub max_speed: Real,
    /// The target's largest `|ω|` (rad/s), clipped likewise.
    pub max_yaw_rate: Real,
    /// The target's largest `|a|` (m/s²), clipped likewise.
    pub max_accel: Real,
    /// The target's largest `|α|` (rad/s²), clipped likewise.
    pub max_angular_accel: Real,
    /// Steps by which the bearing arrives late (at most
    /// [`NonholonomicEkf::MAX_LATENCY`]): the bearing seen at step `k` was
    /// taken from the agent's position of step `k − n` to the target
    /// there, retrodicted from the current state as `p − n dt v`, as
    /// [`Ekf::with_latency`](super::Ekf::with_latency) does.
    pub latency_steps: u32,
    /// After this many consecutive bearings rejected by the gate, the track
    /// is re-initialised on the next one: an outlier is a rare, isolated
    /// event (a wrong detection), while a run of "outliers" means the
    /// filter, not the sensor, is wrong. The re-initialised track is the
    /// prior (velocity, yaw rate and accelerations zero, the prior's
    /// covariance) with its position put on the measured bearing at the
    /// current estimate's range, then corrected by that bearing (gated as
    /// any other); see [`NonholonomicEkf`]. 0 never overrides the gate.
    pub gate_patience: u32,
}

impl NonholonomicParams {
    /// The defaults (see the type's docs) at period `dt`, with the prior
    /// position at `initial_position`.
    pub const fn new(dt: Real, initial_position: Vec2) -> Self {
        Self {
            dt,
            bearing_std: super::FilterConfig::DEFAULT_BEARING_STD,
            innovation_gate: super::FilterConfig::DEFAULT_INNOVATION_GATE,
            likelihood: BearingLikelihood::Gated,
            initial_position,
            position_std: super::FilterConfig::DEFAULT_POSITION_STD,
            velocity_std: super::FilterConfig::DEFAULT_VELOCITY_STD,
            yaw_rate_std: 0.5,
            accel_std: 3.0,
            angular_accel_std: 1.0,
            accel_psd: 5.6,
            angular_accel_psd: 0.55,
            yaw_rate_psd: 0.7,
            velocity_psd: 1.0,
            max_speed: 20.0,
            max_yaw_rate: core::f32::consts::FRAC_PI_2,
            max_accel: 5.0,
            max_angular_accel: core::f32::consts::FRAC_PI_2,
            latency_steps: 0,
            gate_patience: 10,
        }
    }

    /// The parameters, checked: `dt`, the bearing noise, the gate and the
    /// prior spreads finite and positive; the densities finite and
    /// non-negative; the prior mean finite.
    pub fn validated(self) -> Result<Self, EstimatorError> {
        crate::error::check_dt(self.dt)?;
        check_gain("bearing_std", self.bearing_std)?;
        self.likelihood.validated()?;
        if self.innovation_gate.is_nan() || self.innovation_gate <= 0.0 {
            return Err(EstimatorError::BadGain {
                name: "innovation_gate",
                value: self.innovation_gate,
            });
        }
        check_gain("position_std", self.position_std)?;
        check_gain("velocity_std", self.velocity_std)?;
        check_gain("yaw_rate_std", self.yaw_rate_std)?;
        check_gain("accel_std", self.accel_std)?;
        check_gain("angular_accel_std", self.angular_accel_std)?;
        check_gain("max_speed", self.max_speed)?;
        check_gain("max_yaw_rate", self.max_yaw_rate)?;
        check_gain("max_accel", self.max_accel)?;
        check_gain("max_angular_accel", self.max_angular_accel)?;
        if self.latency_steps as usize > NonholonomicEkf::MAX_LATENCY {
            return Err(EstimatorError::BadGain {
                name: "nh-ekf latency_steps",
                value: self.latency_steps as Real,
            });
        }
        for (name, value) in [
            ("accel_psd", self.accel_psd),
            ("angular_accel_psd", self.angular_accel_psd),
            ("yaw_rate_psd", self.yaw_rate_psd),
            ("velocity_psd", self.velocity_psd),
        ] {
            if !(value.is_finite() && value >= 0.0) {
                return Err(EstimatorError::BadGain { name, value });
            }
        }
        if !is_finite(&self.initial_position) {
            return Err(EstimatorError::NonFiniteInitialState("target position"));
        }
        Ok(self)
    }

    fn initial_state(&self) -> NhState {
        let mut x = NhState::zeros();
        x[0] = self.initial_position.x;
        x[1] = self.initial_position.y;
        x
    }

    fn initial_covariance(&self) -> NhMatrix {
        let sq = |s: Real| s * s;
        let mut d = NhState::zeros();
        d[0] = sq(self.position_std);
        d[1] = sq(self.position_std);
        d[2] = sq(self.velocity_std);
        d[3] = sq(self.velocity_std);
        d[4] = sq(self.yaw_rate_std);
        d[5] = sq(self.accel_std);
        d[6] = sq(self.angular_accel_std);
        NhMatrix::from_diagonal(&d)
    }

    /// The discrete process noise: the nearly-constant-velocity block on
    /// `[p, v]`, and `q dt` on `ω`, `a`, `α`.
    fn process_noise(&self) -> NhMatrix {
        let cv = super::cv::ConstantVelocity::new(self.dt, self.velocity_psd).process_noise();
        let mut q = NhMatrix::zeros();
        q.fixed_view_mut::<4, 4>(0, 0).copy_from(&cv);
        q[(4, 4)] = self.yaw_rate_psd * self.dt;
        q[(5, 5)] = self.accel_psd * self.dt;
        q[(6, 6)] = self.angular_accel_psd * self.dt;
        q
    }
}

/// The model-matched EKF for the nonholonomic target
/// ([`NonholonomicParams`] gives the model): the target's own Euler
/// dynamics with speed, heading, yaw rate and both accelerations in the
/// state, the bearing angle as the measurement.
///
/// Each [`step`](Estimator::step) predicts over one period (not at the
/// first step), then corrects with this step's bearing (wrapped
/// innovation, Joseph form, behind the outlier gate). A non-finite
/// bearing means no correction. A non-finite agent position makes the
/// step predict only and return [`EstimatorError::NonFiniteObservation`]
/// (there is no estimate relative to an unknown agent); a step whose
/// innovation variance or covariance is not positive definite fails and
/// leaves the filter as it was. The returned estimate's velocity is
/// `v [cos θ, sin θ]` and its covariance that of `[d̂, v̂_T]`, propagated
/// through the same Jacobian.
///
/// After [`gate_patience`](NonholonomicParams::gate_patience) bearings in
/// a row fail the gate, the track is re-initialised on the next bearing
/// (classical track re-initialisation) rather than updated ungated: a
/// linearised update with an innovation of a radian or more (an estimate
/// on the wrong side of the agent, say) moves the mean along the tangent
/// of the wrong circle, tens of metres at a time, and leaves a velocity
/// and a covariance that no longer mean anything. Instead the state is
/// reset to the prior, the position placed on the measured bearing at the
/// estimated range (the one quantity a bearing does not give), and the
/// usual correction follows.
///
/// ```
/// use bn_estimators::filter::{NonholonomicEkf, NonholonomicParams};
/// use bn_estimators::{Estimator, Observation, math::Vec2};
/// let mut f = NonholonomicEkf::new(NonholonomicParams::new(0.02, Vec2::new(5.0, 0.0)))?;
/// let e = f.step(&Observation {
///     bearing: Vec2::new(-1.0, 0.0),
///     agent_velocity: Vec2::zeros(),
///     agent_position: Vec2::new(15.0, 0.0),
/// })?;
/// assert!(e.covariance.is_some() && e.is_finite());
/// # Ok::<(), bn_estimators::EstimatorError>(())
/// ```
#[derive(Debug, Clone, PartialEq)]
pub struct NonholonomicEkf {
    params: NonholonomicParams,
    process_noise: NhMatrix,
    state: NhState,
    covariance: NhMatrix,
    started: bool,
    /// The last `MAX_LATENCY + 1` agent positions, a ring indexed by step.
    agent_positions: [Vec2; NonholonomicEkf::MAX_LATENCY + 1],
    steps_seen: usize,
    /// Bearings rejected by the gate in a row.
    rejected: u32,
    /// Track re-initialisations so far.
    reinitialisations: u32,
}

impl NonholonomicEkf {
    /// The largest bearing latency (steps).
    pub const MAX_LATENCY: usize = 31;

    /// Builds the filter from `params` (checked).
    pub fn new(params: NonholonomicParams) -> Result<Self, EstimatorError> {
        let params = params.validated()?;
        Ok(Self {
            params,
            process_noise: params.process_noise(),
            state: params.initial_state(),
            covariance: params.initial_covariance(),
            started: false,
            agent_positions: [Vec2::zeros(); Self::MAX_LATENCY + 1],
            steps_seen: 0,
            rejected: 0,
            reinitialisations: 0,
        })
    }

    /// The parameters it was built with.
    pub fn params(&self) -> &NonholonomicParams {
        &self.params
    }

    /// The current state mean.
    pub fn state(&self) -> NhState {
        self.state
    }

    /// The current state covariance.
    pub fn covariance(&self) -> NhMatrix {
        self.covariance
    }

    /// Below this speed (m/s) the along-track acceleration fades out.
    pub const SLOW_SPEED: Real = 1.0;

    /// The predicted mean `f(x)`.
    pub fn predict_mean(&self, x: &NhState) -> NhState {
        let dt = self.params.dt;
        let (s, c) = (libm::sinf(x[4] * dt), libm::cosf(x[4] * dt));
        let n = libm::sqrtf(x[2] * x[2] + x[3] * x[3]).max(Self::SLOW_SPEED);
        let g = 1.0 + x[5] * dt / n;
        let (wx, wy) = (x[2] * g, x[3] * g);
        let mut y = *x;
        y[0] += x[2] * dt;
        y[1] += x[3] * dt;
        y[2] = c * wx - s * wy;
        y[3] = s * wx + c * wy;
        y[4] += x[6] * dt;
        y
    }

    /// The Jacobian `∂f/∂x` at `x`.
    pub fn jacobian(&self, x: &NhState) -> NhMatrix {
        let dt = self.params.dt;
        let (s, c) = (libm::sinf(x[4] * dt), libm::cosf(x[4] * dt));
        let (vx, vy) = (x[2], x[3]);
        let speed = libm::sqrtf(vx * vx + vy * vy);
        let n = speed.max(Self::SLOW_SPEED);
        let g = 1.0 + x[5] * dt / n;
        // w = g v; ∂w/∂v = g I + v ∂g/∂v, ∂g/∂v = −a dt v / n³ above the
        // slow speed (n = ‖v‖), 0 below it; ∂w/∂a = dt v / n.
        let k = if speed > Self::SLOW_SPEED {
            -x[5] * dt / (n * n * n)
        } else {
            0.0
        };
        let dw = nalgebra::Matrix2::new(g + k * vx * vx, k * vx * vy, k * vy * vx, g + k * vy * vy);
        let r = nalgebra::Matrix2::new(c, -s, s, c);
        let dr = nalgebra::Matrix2::new(-s, -c, c, -s);
        let w = nalgebra::Vector2::new(vx * g, vy * g);
        let dv = r * dw;
        let dv_domega = dr * w * dt;
        let dv_da = r * nalgebra::Vector2::new(vx, vy) * (dt / n);
        let mut f = NhMatrix::identity();
        f[(0, 2)] = dt;
        f[(1, 3)] = dt;
        for i in 0..2 {
            for j in 0..2 {
                f[(2 + i, 2 + j)] = dv[(i, j)];
            }
            f[(2 + i, 4)] = dv_domega[i];
            f[(2 + i, 5)] = dv_da[i];
        }
        f[(4, 6)] = dt;
        f
    }

    /// The prediction of `(state, covariance)` over one period.
    fn predicted(&self) -> (NhState, NhMatrix) {
        if !self.started {
            return (self.state, self.covariance);
        }
        let f = self.jacobian(&self.state);
        let p = f * self.covariance * f.transpose() + self.process_noise;
        (self.predict_mean(&self.state), symmetrised(&p))
    }

    /// The bearing correction of `(x, p)` seen from `agent`, `lag` seconds
    /// late; counts rejections for [`NonholonomicParams::gate_patience`]
    /// and, once they reach it, re-initialises the track on `z` first. The
    /// counters change only when the correction succeeds.
    fn correct(
        &mut self,
        x: &mut NhState,
        p: &mut NhMatrix,
        z: Real,
        agent: &Vec2,
        lag: Real,
    ) -> Result<(), EstimatorError> {
        let patience = self.params.gate_patience;
        let reinitialise = patience > 0 && self.rejected >= patience;
        if reinitialise {
            let (_, _, r2) = Self::lagged_offset(x, agent, lag)?;
            self.reinitialised(x, p, z, agent, libm::sqrtf(r2));
        }
        let (dx, dy, r2) = Self::lagged_offset(x, agent, lag)?;
        let mut h = NhRow::zeros();
        h[0] = -dy / r2;
        h[1] = dx / r2;
        h[2] = lag * dy / r2;
        h[3] = -lag * dx / r2;
        let nu = wrap_angle(z - libm::atan2f(dy, dx));
        let r = self.params.bearing_std * self.params.bearing_std;
        let gate = self.params.innovation_gate;
        let likelihood = self.params.likelihood;
        // Behind the gate a rejected bearing counts towards the patience;
        // with a heavy-tailed likelihood, one that the gate would have
        // rejected (it is used, down-weighted).
        let outside = if likelihood.is_gated() {
            false
        } else {
            let s = (h * (*p * h.transpose()))[0] + r;
            nu * nu > gate * s
        };
        match robust_update(x, p, &h, nu, r, gate, likelihood)? {
            Some(_) if !outside => self.rejected = 0,
            _ => self.rejected = self.rejected.saturating_add(1),
        }
        if reinitialise {
            self.rejected = 0;
            self.reinitialisations = self.reinitialisations.saturating_add(1);
        }
        Ok(())
    }

    /// The offset `(dx, dy)` from `agent` to the target of `x` retrodicted
    /// `lag` seconds (`p − lag v − agent`) and its squared norm; fails on a
    /// zero or non-finite range.
    fn lagged_offset(
        x: &NhState,
        agent: &Vec2,
        lag: Real,
    ) -> Result<(Real, Real, Real), EstimatorError> {
        let dx = x[0] - lag * x[2] - agent.x;
        let dy = x[1] - lag * x[3] - agent.y;
        let r2 = dx * dx + dy * dy;
        if !(r2 > 0.0 && r2.is_finite()) {
            return Err(EstimatorError::NumericalFailure("estimated range"));
        }
        Ok((dx, dy, r2))
    }

    /// Track re-initialisation on bearing `z` seen from `agent`: the
    /// prior (zero velocity, yaw rate and accelerations, the prior's
    /// covariance), with the position on the bearing at `range`. The
    /// velocity being zero, the retrodicted position is the position
    /// itself, so the innovation of `z` is zero and the correction that
    /// follows only narrows the spread across the bearing.
    fn reinitialised(&self, x: &mut NhState, p: &mut NhMatrix, z: Real, agent: &Vec2, range: Real) {
        let mut y = NhState::zeros();
        y[0] = agent.x + range * libm::cosf(z);
        y[1] = agent.y + range * libm::sinf(z);
        *x = y;
        *p = self.params.initial_covariance();
    }

    /// How many times the track has been re-initialised (see
    /// [`NonholonomicParams::gate_patience`]) since it was built or reset.
    pub fn reinitialisations(&self) -> u32 {
        self.reinitialisations
    }

    /// The estimate of `x` with covariance `p` seen from `agent`.
    fn estimate(x: &NhState, p: &NhMatrix, agent: &Vec2) -> Estimate {
        let cov: Matrix = p.fixed_view::<4, 4>(0, 0).into_owned();
        Estimate::new(
            Vec2::new(x[0] - agent.x, x[1] - agent.y),
            Vec2::new(x[2], x[3]),
        )
        .with_covariance(cov)
    }
}

impl NonholonomicEkf {
    /// Projects the mean onto the target's limits: speed at most
    /// `max_speed`, `|ω|`, `|a|`, `|α|` at most theirs (a clipped mean,
    /// the covariance as it is).
    fn clip(&self, x: &mut NhState) {
        let p = &self.params;
        let speed = libm::sqrtf(x[2] * x[2] + x[3] * x[3]);
        if speed > p.max_speed {
            let f = p.max_speed / speed;
            x[2] *= f;
            x[3] *= f;
        }
        x[4] = x[4].clamp(-p.max_yaw_rate, p.max_yaw_rate);
        x[5] = x[5].clamp(-p.max_accel, p.max_accel);
        x[6] = x[6].clamp(-p.max_angular_accel, p.max_angular_accel);
    }
}

impl super::intersection::EstimateFusion for NonholonomicEkf {
    type Shared = (NhState, NhMatrix);

    fn shared(&self) -> (NhState, NhMatrix) {
        (self.state, self.covariance)
    }

    fn fuse_shared(
        &mut self,
        other: &(NhState, NhMatrix),
        lag_steps: u32,
    ) -> Result<Real, EstimatorError> {
        let (mut x, mut p) = *other;
        for _ in 0..lag_steps.min(Self::MAX_LATENCY as u32 + 1) {
            let f = self.jacobian(&x);
            p = symmetrised(&(f * p * f.transpose() + self.process_noise));
            x = self.predict_mean(&x);
        }
        let fused = super::intersection::intersect(&self.state, &self.covariance, &x, &p)?;
        let mut mean = fused.mean;
        check(&mean, &fused.covariance)?;
        self.clip(&mut mean);
        self.state = mean;
        self.covariance = fused.covariance;
        Ok(fused.weight)
    }
}

/// Checks the covariance's diagonal and the state (a cheap test of a
/// usable covariance: a failed update shows first on the diagonal).
fn check(x: &NhState, p: &NhMatrix) -> Result<(), EstimatorError> {
    if !x.iter().all(|v| v.is_finite()) {
        return Err(EstimatorError::NumericalFailure("state"));
    }
    if !(0..7).all(|i| p[(i, i)] > 0.0 && p[(i, i)].is_finite()) {
        return Err(EstimatorError::NumericalFailure("covariance"));
    }
    Ok(())
}

impl Estimator for NonholonomicEkf {
    fn step(&mut self, obs: &Observation) -> Result<Estimate, EstimatorError> {
        let (mut x, mut p) = self.predicted();
        let ring = Self::MAX_LATENCY + 1;
        let mut positions = self.agent_positions;
        positions[self.steps_seen % ring] = obs.agent_position;
        let n = self.params.latency_steps as usize;
        if self.steps_seen >= n
            && let Some(z) = usable_bearing(obs)
        {
            let origin = positions[(self.steps_seen - n) % ring];
            if is_finite(&origin) {
                let lag = n as Real * self.params.dt;
                self.correct(&mut x, &mut p, z, &origin, lag)?;
            }
        }
        check(&x, &p)?;
        self.clip(&mut x);
        self.state = x;
        self.covariance = p;
        self.started = true;
        self.agent_positions = positions;
        self.steps_seen = self.steps_seen.saturating_add(1);
        check_agent_position(obs)?;
        Ok(Self::estimate(&x, &p, &obs.agent_position))
    }

    fn reset(&mut self) {
        self.state = self.params.initial_state();
        self.covariance = self.params.initial_covariance();
        self.started = false;
        self.steps_seen = 0;
        self.rejected = 0;
        self.reinitialisations = 0;
    }

    fn reinitialisations(&self) -> u32 {
        self.reinitialisations
    }
}

impl super::recovery::Restart for NonholonomicEkf {
    fn prior_position(&self) -> crate::math::Vec2 {
        self.params.initial_position
    }

    /// The prior at `position`; the ring of past agent positions (latency)
    /// and the re-initialisation count are kept.
    fn restart_at(&mut self, position: crate::math::Vec2) {
        let mut p = self.params;
        p.initial_position = position;
        self.state = p.initial_state();
        self.covariance = p.initial_covariance();
        self.started = false;
        self.rejected = 0;
    }
}

impl super::fusion::FusedEstimator for NonholonomicEkf {
    fn step_fused(
        &mut self,
        bearings: &[super::fusion::TeamBearing],
        own_position: &Vec2,
    ) -> Result<Estimate, EstimatorError> {
        let before = (self.rejected, self.reinitialisations);
        let (mut x, mut p) = self.predicted();
        if !self.started
            && let Some(at) = super::fusion::triangulate(bearings)
        {
            x[0] = at.x;
            x[1] = at.y;
        }
        for b in bearings {
            let (Some(z), Some(lag)) = (b.angle(), super::fusion::lag_seconds(b, self.params.dt))
            else {
                continue;
            };
            if let Err(e) = self.correct(&mut x, &mut p, z, &b.agent_position, lag) {
                (self.rejected, self.reinitialisations) = before;
                return Err(e);
            }
        }
        if let Err(e) = check(&x, &p) {
            (self.rejected, self.reinitialisations) = before;
            return Err(e);
        }
        self.clip(&mut x);
        let ring = Self::MAX_LATENCY + 1;
        self.agent_positions[self.steps_seen % ring] = *own_position;
        self.state = x;
        self.covariance = p;
        self.started = true;
        self.steps_seen = self.steps_seen.saturating_add(1);
        if !is_finite(own_position) {
            return Err(EstimatorError::NonFiniteObservation("agent position"));
        }
        Ok(Self::estimate(&x, &p, own_position))
    }

    fn estimate_from(&self, agent_position: &Vec2) -> Estimate {
        Self::estimate(&self.state, &self.covariance, agent_position)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A unicycle target (the filter's own model, with a turn and an
    /// acceleration) watched by an agent that circles, at 10 m, where the
    /// target was 0.2 s earlier: returns the final position and velocity
    /// errors.
    /// The filter assumes 0.01 rad of bearing noise (its default) whatever
    /// the actual noise.
    fn track(bearing_std: Real) -> (Real, Real) {
        let dt = 0.02;
        let mut f = NonholonomicEkf::new(NonholonomicParams {
            ..NonholonomicParams::new(dt, Vec2::new(3.0, 2.0))
        })
        .unwrap();
        let (mut px, mut py, mut th, mut v, mut w) = (0.0f32, 0.0f32, 0.3f32, 8.0f32, 0.0f32);
        let (a, alpha) = (0.5f32, 0.4f32);
        let mut err = (0.0, 0.0);
        let mut past = [Vec2::zeros(); 10];
        for k in 0..1000 {
            let t = k as Real * dt;
            let agent = past[k % 10] + Vec2::new(libm::cosf(6.0 * t), libm::sinf(6.0 * t)) * 10.0;
            past[k % 10] = Vec2::new(px, py);
            let d = Vec2::new(px, py) - agent;
            let b = libm::atan2f(d.y, d.x) + bearing_std * libm::sinf(37.0 * t);
            let e = f
                .step(&Observation {
                    bearing: Vec2::new(libm::cosf(b), libm::sinf(b)),
                    agent_velocity: Vec2::zeros(),
                    agent_position: agent,
                })
                .unwrap();
            let truth_v = Vec2::new(v * libm::cosf(th), v * libm::sinf(th));
            err = (
                (e.target_position(&agent) - Vec2::new(px, py)).norm(),
                (e.target_velocity - truth_v).norm(),
            );
            px += v * libm::cosf(th) * dt;
            py += v * libm::sinf(th) * dt;
            th += w * dt;
            v += a * dt;
            w = (w + alpha * dt).min(1.0);
        }
        err
    }

    #[test]
    fn tracks_a_manoeuvring_unicycle() {
        let (p, v) = track(0.0);
        assert!(p < 1e-3 && v < 1e-2, "final errors {p} m, {v} m/s");
        let (p, v) = track(0.005);
        assert!(p < 0.3 && v < 1.5, "noisy final errors {p} m, {v} m/s");
    }

    #[test]
    fn a_missing_bearing_or_agent_position_predicts_only() {
        let mut f =
            NonholonomicEkf::new(NonholonomicParams::new(0.02, Vec2::new(5.0, 0.0))).unwrap();
        let obs = Observation {
            bearing: Vec2::new(-1.0, 0.0),
            agent_velocity: Vec2::zeros(),
            agent_position: Vec2::new(15.0, 0.0),
        };
        f.step(&obs).unwrap();
        let before = f.state();
        let e = f
            .step(&Observation {
                bearing: Vec2::new(Real::NAN, 0.0),
                ..obs
            })
            .unwrap();
        assert_eq!(f.state(), f.predict_mean(&before));
        assert!(e.is_finite());
        let before = f.state();
        let lost = f.step(&Observation {
            agent_position: Vec2::new(Real::NAN, 0.0),
            ..obs
        });
        assert_eq!(
            lost,
            Err(EstimatorError::NonFiniteObservation("agent position"))
        );
        assert_eq!(f.state(), f.predict_mean(&before));
        assert!(f.step(&obs).unwrap().is_finite());
    }

    /// A still target 10 m east of a still agent, tracked, then bearings
    /// from due north: the first `gate_patience` fail the gate (predict
    /// only), the next re-initialises the track on it, at the range it had.
    fn reinitialised_track(patience: u32) -> (NonholonomicEkf, Vec2, Real) {
        let mut f = NonholonomicEkf::new(NonholonomicParams {
            gate_patience: patience,
            ..NonholonomicParams::new(0.02, Vec2::new(10.0, 0.0))
        })
        .unwrap();
        let east = Observation {
            bearing: Vec2::new(1.0, 0.0),
            agent_velocity: Vec2::zeros(),
            agent_position: Vec2::zeros(),
        };
        let north = Observation {
            bearing: Vec2::new(0.0, 1.0),
            ..east
        };
        for _ in 0..50 {
            f.step(&east).unwrap();
        }
        let tracked = f.state();
        let range = libm::sqrtf(tracked[0] * tracked[0] + tracked[1] * tracked[1]);
        for _ in 0..10 {
            let before = f.state();
            f.step(&north).unwrap();
            assert_eq!(
                f.state(),
                f.predict_mean(&before),
                "a gated bearing predicts only"
            );
        }
        assert_eq!(f.reinitialisations(), 0);
        let e = f.step(&north).unwrap();
        (f, e.relative_position, range)
    }

    #[test]
    fn a_run_of_gated_bearings_reinitialises_the_track_on_the_next() {
        let (f, d, range) = reinitialised_track(10);
        assert_eq!(f.reinitialisations(), 1);
        // On the new bearing, at the old range, with the prior's velocity,
        // yaw rate and accelerations.
        assert!(
            d.x.abs() < 1e-3 && (d.y - range).abs() < 1e-3,
            "{d:?}, range {range}"
        );
        let x = f.state();
        assert!((2..7).all(|i| x[i].abs() < 1e-3), "{x:?}");
        // The prior's spread along the bearing (the range is unobserved),
        // a bearing's across it.
        let p = f.covariance();
        let prior = NonholonomicParams::new(0.02, Vec2::zeros()).position_std;
        assert!((p[(1, 1)] - prior * prior).abs() < 1e-3, "{p}");
        assert!(p[(0, 0)] < 0.05, "{p}");
        assert!((2..7).all(|i| p[(i, i)] > 0.1), "{p}");
        // Patience 0: every such bearing stays gated, the track where it was.
        let (f, d, range) = reinitialised_track(0);
        assert_eq!(f.reinitialisations(), 0);
        assert!((d.x - range).abs() < 1e-2 && d.y.abs() < 1e-2, "{d:?}");
    }

    #[test]
    fn the_jacobian_matches_finite_differences() {
        let f = NonholonomicEkf::new(NonholonomicParams::new(0.02, Vec2::zeros())).unwrap();
        let x = NhState::from_column_slice(&[1.0, 2.0, 7.0, -5.0, 0.8, -2.0, 0.5]);
        let j = f.jacobian(&x);
        let eps = 1e-2;
        for i in 0..7 {
            let mut xp = x;
            xp[i] += eps;
            let mut xm = x;
            xm[i] -= eps;
            let fd = (f.predict_mean(&xp) - f.predict_mean(&xm)) / (2.0 * eps);
            for r in 0..7 {
                assert!(
                    (fd[r] - j[(r, i)]).abs() < 1e-3,
                    "({r}, {i}): {} vs {}",
                    fd[r],
                    j[(r, i)]
                );
            }
        }
    }

    #[test]
    fn rejects_bad_parameters() {
        let p = NonholonomicParams::new(0.02, Vec2::zeros());
        assert!(NonholonomicEkf::new(NonholonomicParams { dt: 0.0, ..p }).is_err());
        assert!(
            NonholonomicEkf::new(NonholonomicParams {
                velocity_std: -1.0,
                ..p
            })
            .is_err()
        );
        assert!(
            NonholonomicEkf::new(NonholonomicParams {
                accel_psd: Real::NAN,
                ..p
            })
            .is_err()
        );
        assert!(
            NonholonomicEkf::new(NonholonomicParams {
                initial_position: Vec2::new(Real::INFINITY, 0.0),
                ..p
            })
            .is_err()
        );
    }
}
