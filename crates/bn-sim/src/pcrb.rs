//! The posterior Cramér–Rao bound (PCRB) of target-position estimation
//! along each method's own agent path (`bn-cli eval --pcrb`; see
//! `docs/pcrb.md`).
//!
//! The bound is that of the Gaussian surrogate model of the nonholonomic
//! EKF (`bn_estimators::filter::NonholonomicEkf`): the state
//! `x = [p_x, p_y, v_x, v_y, ω, a, α]`, its Euler motion model with
//! Jacobian `F`, additive Gaussian process noise `Q` (a
//! nearly-constant-velocity block on `[p, v]`, random walks on `a`, `α`,
//! white noise on `ω`), the prior `P0`, and a bearing-angle measurement of
//! Gaussian noise `σ`. For additive Gaussian noise the recursion of
//! Tichavský, Muravchik and Nehorai (1998), evaluated along one true
//! trajectory, is
//!
//! ```text
//! J_0 = P0⁻¹ + H_0ᵀ R⁻¹ H_0
//! J_k = (Q + F_{k−1} J_{k−1}⁻¹ F_{k−1}ᵀ)⁻¹ + H_kᵀ R⁻¹ H_k      (k ≥ 1)
//! ```
//!
//! with `F_{k−1}` the Jacobian at the true state of step `k − 1`,
//! `H_k = [−d_y/r², d_x/r², 0, 0, 0, 0, 0]` for `d = p_T(k) − p_A(k)` (the
//! agent's position in the method's own run, `r = ‖d‖`) and `R = σ²`. A
//! step without a bearing (a dropout, the first steps of a latency) adds no
//! measurement term. For a team (`[team] agents = N`) each agent's bearing
//! of the step adds its own `H_{k,a}ᵀ R⁻¹ H_{k,a}` along the paths the
//! agents flew (the team PCRB: every bearing at the fusion centre), and the
//! error beside it is the mean over agents of each agent's own squared
//! estimation error. [`pcrb`] reports two averages over trials, step by
//! step, each as `sqrt` of a position-block trace (m):
//!
//! - the **per-trial bound** `sqrt(mean_i tr[J_{k,i}⁻¹]_pos)`, each trial's
//!   recursion along its own trajectory, then the bounds averaged;
//! - the **pooled PCRB** `sqrt(tr[J̄_k⁻¹]_pos)`, Tichavský's general
//!   recursion `J̄_k = D22 − D21 (J̄_{k−1} + D11)⁻¹ D12` with its
//!   expectations `D11 = E[Fᵀ Q⁻¹ F]`, `D12 = −E[F]ᵀ Q⁻¹ = D21ᵀ`,
//!   `D22 = Q⁻¹ + E[Hᵀ R⁻¹ H]` replaced by averages over the trials (the
//!   Monte Carlo approximation of Ristic, Arulampalam and Gordon 2004,
//!   ch. 4).
//!
//! The pooled PCRB is the Monte Carlo estimate of the bound proper (on the
//! MSE over random trajectories); it is below the per-trial bound (by
//! Jensen's inequality, and by the spread of `F` over trials, which its
//! `D11 − D21ᵀ Q D21` counts as information). The per-trial bound, a
//! trajectory's own bound averaged, is no bound on the MSE over trials.
//! Both are for the surrogate (random-walk accelerations), not for the
//! simulator's uniform re-draws of the inputs, so they are a reference
//! floor, not strict bounds for the true system: a method can in principle
//! come below them.
//!
//! The true state `x_{k−1}`: position and velocity as the target has them;
//! for the nonholonomic target, its yaw rate as used over the step (0 after
//! a reset) and its inputs `(a, α)`, from a replica of the trial's target
//! ([`trial_target`]) stepped alongside; for the other targets `ω` from the
//! heading change of the velocity over the step, `a` from its speed change,
//! `α = 0`.
//!
//! ```
//! use bn_sim::{Models, Scenario, method::Registry, pcrb};
//!
//! let mut scenario = Scenario::preset("nonholonomic").unwrap();
//! scenario.trials = 2;
//! scenario.steps = 100;
//! let methods = Registry::builtin().methods("bearing-nav").unwrap();
//! let (sigma, _) = pcrb::default_bearing_std(&scenario);
//! let report = pcrb::pcrb(&scenario, &methods, &Models::default(), sigma, &|_| {}).unwrap();
//! let row = &report.methods[0];
//! assert!(row.bound.whole > 0.0 && row.rms_error.whole > 0.0);
//! ```

use alloc::format;
use alloc::string::String;
use alloc::vec::Vec;

use bn_estimators::filter::{FilterConfig, NhState, NonholonomicEkf, NonholonomicParams};
use nalgebra::{SMatrix, SVector};
use serde::{Deserialize, Serialize};

use crate::episode::{StepRecord, StepRecorder, trial_target};
use crate::error::{SimError, invalid};
use crate::math::Vec2;
use crate::method::Method;
use crate::metrics::TrialMeans;
use crate::models::Models;
use crate::runner::{check_request, par_map};
use crate::scenario::{Average, Scenario};
use crate::target::{Target, TargetSpec};

/// The surrogate's state `[p_x, p_y, v_x, v_y, ω, a, α]`, in `f64`.
pub type State7 = SVector<f64, 7>;

/// A 7 × 7 matrix over [`State7`].
pub type Matrix7 = SMatrix<f64, 7, 7>;

/// The estimator table whose model the bound uses.
pub const MODEL: &str = "nh-ekf";

/// The estimator whose model is a white-noise-acceleration target's own
/// (the CV EKF), where the scenario's target is one.
pub const WNA_MODEL: &str = "ekf";

/// The Gaussian surrogate model of [`NonholonomicEkf`]: its Jacobian, its
/// process noise `Q` and its prior covariance `P0`, in `f64`.
#[derive(Debug, Clone)]
pub struct Surrogate {
    ekf: NonholonomicEkf,
    /// A constant `F` where the model is linear (the white-noise-
    /// acceleration target's own model); `None`: the filter's Jacobian.
    linear: Option<Matrix7>,
    /// The estimator whose model this is ([`MODEL`], or
    /// [`WNA_MODEL`] for the white-noise-acceleration target).
    model: &'static str,
    process_noise: Matrix7,
    /// `Q⁻¹`, where `Q` is positive definite (every density above 0).
    process_information: Option<Matrix7>,
    prior: Matrix7,
    prior_information: Matrix7,
}

impl Surrogate {
    /// The surrogate of the filter built from `params` (checked as the
    /// filter checks them).
    pub fn new(params: NonholonomicParams) -> Result<Self, SimError> {
        let ekf = NonholonomicEkf::new(params)?;
        let p = ekf.params();
        let dt = f64::from(p.dt);
        // The filter's `process_noise`: the nearly-constant-velocity block
        // of density `velocity_psd` on [p, v] (`filter::cv`), `q dt` on ω,
        // a, α.
        let q = f64::from(p.velocity_psd);
        let (q3, q2, q1) = (q * dt * dt * dt / 3.0, q * dt * dt / 2.0, q * dt);
        let mut process_noise = Matrix7::zeros();
        for i in 0..2 {
            process_noise[(i, i)] = q3;
            process_noise[(i, i + 2)] = q2;
            process_noise[(i + 2, i)] = q2;
            process_noise[(i + 2, i + 2)] = q1;
        }
        process_noise[(4, 4)] = f64::from(p.yaw_rate_psd) * dt;
        process_noise[(5, 5)] = f64::from(p.accel_psd) * dt;
        process_noise[(6, 6)] = f64::from(p.angular_accel_psd) * dt;
        let spreads = [
            p.position_std,
            p.position_std,
            p.velocity_std,
            p.velocity_std,
            p.yaw_rate_std,
            p.accel_std,
            p.angular_accel_std,
        ]
        .map(f64::from);
        let variances = State7::from_iterator(spreads.iter().map(|s| s * s));
        Ok(Self {
            ekf,
            linear: None,
            model: MODEL,
            process_information: spd_inverse(&process_noise),
            process_noise,
            prior: Matrix7::from_diagonal(&variances),
            prior_information: Matrix7::from_diagonal(&variances.map(|v| 1.0 / v)),
        })
    }

    /// The surrogate of the nonholonomic EKF with its default parameters
    /// at the scenario's `dt` (`NonholonomicParams::new(dt, p̂_T(0))`; a
    /// scenario's `[estimators.nh-ekf]` table does not change it).
    ///
    /// On a white-noise-acceleration target the bound is that target's own
    /// model instead ([`Surrogate::white_noise_acceleration`]).
    pub fn for_scenario(scenario: &Scenario) -> Result<Self, SimError> {
        match &scenario.target {
            TargetSpec::WhiteNoiseAcceleration(w) => Self::white_noise_acceleration(
                scenario.dt,
                w.accel_psd,
                f64::from(FilterConfig::DEFAULT_POSITION_STD),
                w.velocity_std,
            ),
            _ => Self::new(surrogate_params(scenario)),
        }
    }

    /// The exact model of a white-noise-acceleration target (density `q`,
    /// m²/s³), the CV EKF's: `F` the constant-velocity step on `[p, v]`,
    /// `Q` its nearly-constant-velocity block, and the prior spreads
    /// `position_std` and `velocity_std`. It is embedded in the
    /// surrogate's seven states with `ω`, `a` and `α` decoupled (identity
    /// steps, unit prior, `Q = dt`, never measured), so the position
    /// block of `J⁻¹` is the four-state model's bound exactly.
    pub fn white_noise_acceleration(
        dt: f64,
        q: f64,
        position_std: f64,
        velocity_std: f64,
    ) -> Result<Self, SimError> {
        let spread = |field: &str, v: f64| {
            if v.is_finite() && v > 0.0 {
                Ok(v * v)
            } else {
                Err(invalid(
                    format!("pcrb.{field}"),
                    format!("the bound needs a prior spread above 0, got {v}"),
                ))
            }
        };
        let (pos, vel) = (
            spread("position_std", position_std)?,
            spread("velocity_std (target.velocity_std)", velocity_std)?,
        );
        let mut surrogate = Self::new(NonholonomicParams::new(dt as f32, Default::default()))?;
        let (q3, q2, q1) = (q * dt * dt * dt / 3.0, q * dt * dt / 2.0, q * dt);
        let mut process_noise = Matrix7::zeros();
        let mut f = Matrix7::identity();
        for i in 0..2 {
            process_noise[(i, i)] = q3;
            process_noise[(i, i + 2)] = q2;
            process_noise[(i + 2, i)] = q2;
            process_noise[(i + 2, i + 2)] = q1;
            f[(i, i + 2)] = dt;
        }
        for i in 4..7 {
            process_noise[(i, i)] = dt;
        }
        let variances = State7::from_column_slice(&[pos, pos, vel, vel, 1.0, 1.0, 1.0]);
        surrogate.linear = Some(f);
        surrogate.model = WNA_MODEL;
        surrogate.process_information = spd_inverse(&process_noise);
        surrogate.process_noise = process_noise;
        surrogate.prior = Matrix7::from_diagonal(&variances);
        surrogate.prior_information = Matrix7::from_diagonal(&variances.map(|v| 1.0 / v));
        Ok(surrogate)
    }

    /// The estimator whose model gives the bound: [`MODEL`], or
    /// [`WNA_MODEL`] on a white-noise-acceleration target.
    pub fn model(&self) -> &'static str {
        self.model
    }

    /// The filter parameters it was built from.
    pub fn params(&self) -> &NonholonomicParams {
        self.ekf.params()
    }

    /// The discrete process noise `Q`.
    pub fn process_noise(&self) -> &Matrix7 {
        &self.process_noise
    }

    /// `Q⁻¹`; `None` where a density is 0 (`Q` singular), which leaves
    /// the pooled PCRB undefined.
    pub fn process_information(&self) -> Option<&Matrix7> {
        self.process_information.as_ref()
    }

    /// The prior covariance `P0` (diagonal).
    pub fn prior_covariance(&self) -> &Matrix7 {
        &self.prior
    }

    /// The Jacobian `∂f/∂x` of the filter's motion model at `x`: the
    /// filter's own `jacobian` (in `f32`, as the filter computes it),
    /// widened to `f64`.
    pub fn jacobian(&self, x: &State7) -> Matrix7 {
        if let Some(f) = self.linear {
            return f;
        }
        let x32: NhState = x.map(|v| v as f32);
        self.ekf.jacobian(&x32).map(f64::from)
    }
}

/// The parameters of the surrogate for `scenario`: the filter's defaults
/// at the scenario's `dt`, with the prior centred on `p̂_T(0)` (the bound
/// uses only the prior's spreads, the densities and `dt`).
fn surrogate_params(scenario: &Scenario) -> NonholonomicParams {
    NonholonomicParams::new(scenario.dt as f32, scenario.initial_estimate())
}

/// The bearing noise the filters assume by default (rad):
/// [`FilterConfig::DEFAULT_BEARING_STD`](bn_estimators::filter::FilterConfig::DEFAULT_BEARING_STD),
/// written in `f64` (that constant is an `f32`, 0.009999999776…).
pub const ASSUMED_BEARING_STD: f64 = 0.01;

/// Where the bearing noise `σ` of a bound comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum NoiseSource {
    /// The scenario's `[sensor] bearing_std` (> 0).
    Sensor,
    /// The sensor is exact (the bound would be 0), so the noise the
    /// filters assume by default, [`ASSUMED_BEARING_STD`] = 0.01 rad.
    Filters,
}

impl NoiseSource {
    /// A phrase for the output: `the scenario's [sensor] bearing_std`.
    pub fn describe(self) -> &'static str {
        match self {
            Self::Sensor => "the scenario's [sensor] bearing_std",
            Self::Filters => {
                "the filters' assumed noise, as the sensor is exact ([sensor] bearing_std = 0)"
            }
        }
    }
}

/// The bearing noise `σ` (rad) `bn-cli eval --pcrb` uses: the scenario's
/// `[sensor] bearing_std` where it is above 0, else (an exact sensor,
/// where the bound would be 0) the noise the filters assume by default,
/// 0.01 rad ([`NoiseSource::Filters`]).
pub fn default_bearing_std(scenario: &Scenario) -> (f64, NoiseSource) {
    let sensor = scenario.sensor.bearing_std;
    if sensor > 0.0 {
        (sensor, NoiseSource::Sensor)
    } else {
        (ASSUMED_BEARING_STD, NoiseSource::Filters)
    }
}

/// The inverse of a symmetric positive-definite matrix (symmetrised
/// first), by Cholesky; `None` where it is not positive definite or not
/// finite.
fn spd_inverse(m: &Matrix7) -> Option<Matrix7> {
    let sym = (m + m.transpose()) * 0.5;
    if !sym.iter().all(|v| v.is_finite()) {
        return None;
    }
    let inverse = sym.cholesky()?.inverse();
    inverse.iter().all(|v| v.is_finite()).then_some(inverse)
}

fn not_positive_definite(what: &str) -> SimError {
    invalid(
        "pcrb",
        format!("the {what} is not positive definite (or not finite)"),
    )
}

/// Checks a bearing noise `σ`: finite and positive, at most 1 rad (the
/// sensor's limit).
pub fn check_bearing_std(bearing_std: f64) -> Result<(), SimError> {
    if bearing_std.is_finite() && bearing_std > 0.0 && bearing_std <= 1.0 {
        Ok(())
    } else {
        Err(invalid(
            "pcrb.bearing_std",
            format!("must be finite, in (0, 1] rad, got {bearing_std}"),
        ))
    }
}

/// The information recursion of one trajectory (see the module docs),
/// holding both `J_k` and `P_k = J_k⁻¹`.
#[derive(Debug, Clone)]
pub struct Recursion<'m> {
    model: &'m Surrogate,
    inverse_r: f64,
    information: Matrix7,
    covariance: Matrix7,
}

impl<'m> Recursion<'m> {
    /// `J = P0⁻¹`, before the first measurement, with bearing noise
    /// `bearing_std` (rad; see [`check_bearing_std`]).
    pub fn new(model: &'m Surrogate, bearing_std: f64) -> Result<Self, SimError> {
        check_bearing_std(bearing_std)?;
        Ok(Self {
            model,
            inverse_r: 1.0 / (bearing_std * bearing_std),
            information: model.prior_information,
            covariance: model.prior,
        })
    }

    /// The prediction over one step with the Jacobian `f` at the true
    /// state of the step before: `J ← (Q + F J⁻¹ Fᵀ)⁻¹`.
    pub fn predict(&mut self, f: &Matrix7) -> Result<(), SimError> {
        let predicted = self.model.process_noise + f * self.covariance * f.transpose();
        let predicted = (predicted + predicted.transpose()) * 0.5;
        self.information =
            spd_inverse(&predicted).ok_or_else(|| not_positive_definite("predicted covariance"))?;
        self.covariance = predicted;
        Ok(())
    }

    /// The bearing measurement seen along `d = p_T − p_A`:
    /// `J ← J + Hᵀ R⁻¹ H`; returns `H`'s position part `[−d_y, d_x] / r²`.
    /// A `d` that is not finite or shorter than the sensor's
    /// [`MIN_RANGE`](crate::sensor::MIN_RANGE) carries no bearing and adds
    /// nothing (`None`).
    pub fn measure(&mut self, d: &Vec2) -> Result<Option<[f64; 2]>, SimError> {
        let r2 = d.norm_squared();
        let min = crate::sensor::MIN_RANGE;
        if !(r2.is_finite() && r2 > min * min) {
            return Ok(None);
        }
        let h = [-d.y / r2, d.x / r2];
        for i in 0..2 {
            for j in 0..2 {
                self.information[(i, j)] += h[i] * h[j] * self.inverse_r;
            }
        }
        self.covariance = spd_inverse(&self.information)
            .ok_or_else(|| not_positive_definite("information matrix"))?;
        Ok(Some(h))
    }

    /// The information matrix `J_k`.
    pub fn information(&self) -> &Matrix7 {
        &self.information
    }

    /// The bound on the state's covariance, `J_k⁻¹`.
    pub fn covariance(&self) -> &Matrix7 {
        &self.covariance
    }

    /// `tr([J_k⁻¹]_pos)`: the bound on the mean squared position error (m²).
    pub fn position_trace(&self) -> f64 {
        self.covariance[(0, 0)] + self.covariance[(1, 1)]
    }

    /// `sqrt(tr([J_k⁻¹]_pos))`: the bound on the RMS position error (m).
    pub fn position_bound(&self) -> f64 {
        self.position_trace().sqrt()
    }
}

/// A replica of one trial's target, stepped alongside the recorded run
/// for the true state the Jacobian is taken at.
#[derive(Debug, Clone)]
struct Replica {
    target: Target,
    /// The nonholonomic target's `(resample_every, reset_yaw_rate)`.
    resample: Option<(u32, bool)>,
    dt: f64,
}

impl Replica {
    fn new(scenario: &Scenario, index: usize) -> Self {
        let resample = match &scenario.target {
            TargetSpec::Nonholonomic(s) => Some((s.resample_every, s.reset_yaw_rate)),
            _ => None,
        };
        Self {
            target: trial_target(scenario, index),
            resample,
            dt: scenario.dt,
        }
    }

    /// Advances the target from step `k − 1` (the current) to `k`, and
    /// returns the surrogate's true state at `k − 1`: the one the step's
    /// Jacobian is taken at.
    fn advance(&mut self, k: usize) -> State7 {
        let (p, v) = (self.target.position(), self.target.velocity());
        let (omega, a, alpha) = match (&mut self.target, self.resample) {
            (Target::Nonholonomic(t), Some((every, reset))) => {
                let held = t.yaw_rate();
                t.advance();
                // At a re-draw (step k − 1 a multiple of `every`, counted
                // in a wrapping `u32` as the target counts) the yaw rate
                // used over the step is the reset one.
                let redrawn = ((k - 1) as u32).is_multiple_of(every);
                let (a, alpha) = t.inputs();
                (if reset && redrawn { 0.0 } else { held }, a, alpha)
            }
            (target, _) => {
                target.advance();
                let w = target.velocity();
                let turn = (v.x * w.y - v.y * w.x).atan2(v.dot(&w));
                (turn / self.dt, (w.norm() - v.norm()) / self.dt, 0.0)
            }
        };
        State7::from_column_slice(&[p.x, p.y, v.x, v.y, omega, a, alpha])
    }
}

/// The numbers one run adds up per step (see [`Slot`]).
const PER_STEP: usize = 2 + 28 + 49 + 3;

/// Where each of a step's numbers lies in a run's row of [`PER_STEP`].
struct Slot;

impl Slot {
    /// `tr([J_k⁻¹]_pos)`, the trial's own bound.
    const TRACE: usize = 0;
    /// `e_k²`, the method's squared position error.
    const ERROR: usize = 1;
    /// `F_{k−1}ᵀ Q⁻¹ F_{k−1}`, its upper triangle by rows (28).
    const D11: usize = 2;
    /// `F_{k−1}`, by rows (49).
    const F: usize = 30;
    /// `h_x², h_x h_y, h_y²` of `H_k` (0 without a bearing).
    const HH: usize = 79;
}

/// The 28 `(row, column)` pairs of a 7 × 7 upper triangle, by rows.
fn upper_triangle() -> impl Iterator<Item = (usize, usize)> {
    (0..7).flat_map(|i| (i..7).map(move |j| (i, j)))
}

/// One (trial, method) run's per-step numbers, [`PER_STEP`] a step.
struct TrialBound<'a> {
    model: &'a Surrogate,
    recursion: Recursion<'a>,
    replica: Replica,
    sums: Vec<f64>,
    next_step: usize,
    /// The team's size: a step is `agents` records, in agent order.
    agents: usize,
    failure: Option<SimError>,
}

impl TrialBound<'_> {
    fn step(&mut self, s: &StepRecord) -> Result<(), SimError> {
        let k = s.step as usize;
        let Some(row) = self.sums.get_mut(k * PER_STEP..(k + 1) * PER_STEP) else {
            return Err(invalid(
                "pcrb",
                format!("the run recorded step {k}, past its steps"),
            ));
        };
        if k != self.next_step {
            return Err(invalid(
                "pcrb",
                format!(
                    "the run recorded step {k} where step {} was due",
                    self.next_step
                ),
            ));
        }
        let (agent, agents) = (s.agent as usize, self.agents);
        if agent >= agents {
            return Err(invalid(
                "pcrb",
                format!("the run recorded agent {agent} of a team of {agents}"),
            ));
        }
        // A step's prediction once, with its first agent's record.
        if k > 0 && agent == 0 {
            let x = self.replica.advance(k);
            let f = self.model.jacobian(&x);
            self.recursion.predict(&f)?;
            if let Some(q_inv) = self.model.process_information() {
                let d11 = f.transpose() * q_inv * f;
                for (slot, (i, j)) in row[Slot::D11..Slot::F].iter_mut().zip(upper_triangle()) {
                    *slot = d11[(i, j)];
                }
            }
            for (slot, (i, j)) in row[Slot::F..Slot::HH]
                .iter_mut()
                .zip((0..7).flat_map(|i| (0..7).map(move |j| (i, j))))
            {
                *slot = f[(i, j)];
            }
        }
        let p = self.replica.target.position();
        let gap = (p - s.target_position).norm();
        let on_track = gap <= 1e-9 * (1.0 + p.norm());
        if !on_track {
            return Err(invalid(
                "pcrb",
                format!(
                    "the target replayed for the bound is {gap} m from the recorded one at step {k}"
                ),
            ));
        }
        // Every agent's bearing adds its information (a team's bound).
        let bearing = &s.observation.bearing;
        if bearing.x.is_finite() && bearing.y.is_finite() {
            let d = s.target_position - s.agent_position;
            if let Some(h) = self.recursion.measure(&d)? {
                row[Slot::HH] += h[0] * h[0];
                row[Slot::HH + 1] += h[0] * h[1];
                row[Slot::HH + 2] += h[1] * h[1];
            }
        }
        // The team's error: each agent's own estimate's, averaged.
        row[Slot::ERROR] += s.errors.estimation * s.errors.estimation / agents as f64;
        if agent + 1 == agents {
            row[Slot::TRACE] = self.recursion.position_trace();
            self.next_step += 1;
        }
        Ok(())
    }
}

impl StepRecorder for TrialBound<'_> {
    fn record(&mut self, s: &StepRecord) {
        if self.failure.is_none()
            && let Err(e) = self.step(s)
        {
            self.failure = Some(e);
        }
    }
}

/// Runs trial `index` with `method` and returns its per-step sums.
fn trial_sums(
    scenario: &Scenario,
    method: Method,
    models: &Models,
    index: usize,
    model: &Surrogate,
    bearing_std: f64,
) -> Result<Vec<f64>, SimError> {
    let what = format!("the PCRB terms of one trial of {} steps", scenario.steps);
    let mut trial = TrialBound {
        model,
        recursion: Recursion::new(model, bearing_std)?,
        replica: Replica::new(scenario, index),
        sums: crate::limits::try_vec(PER_STEP * scenario.steps, 0.0, &what)?,
        next_step: 0,
        agents: scenario.team.agents.max(1),
        failure: None,
    };
    method.run_trial(scenario, models, index, &mut trial)?;
    let context = |e: SimError| match e {
        SimError::InvalidScenario { field, problem } if field == "pcrb" => {
            invalid(format!("pcrb (trial {index}, method `{method}`)"), problem)
        }
        other => other,
    };
    if let Some(e) = trial.failure {
        return Err(context(e));
    }
    if trial.next_step != scenario.steps {
        return Err(context(invalid(
            "pcrb",
            format!(
                "the run recorded {} of {} steps",
                trial.next_step, scenario.steps
            ),
        )));
    }
    Ok(trial.sums)
}

/// One method's bounds and error, each over the whole trial and over the
/// metric's last-N window (m).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PcrbRow {
    /// The method.
    pub method: Method,
    /// The per-trial bound: the mean over steps of `sqrt(mean over trials
    /// of tr([J_k⁻¹]_pos))`, each trial's `J_k` along its own trajectory.
    pub bound: TrialMeans,
    /// The pooled PCRB: the mean over steps of `sqrt(tr([J̄_k⁻¹]_pos))`,
    /// `J̄_k` from the information terms averaged over trials (see the
    /// module docs); at most `bound`. NaN (`null`) where the surrogate's
    /// `Q` is singular.
    pub pooled_bound: TrialMeans,
    /// The method's RMS position error on the same steps: the mean over
    /// steps of `sqrt(mean over trials of e_k²)`. Not the tables'
    /// estimation error, a mean of Euclidean errors.
    pub rms_error: TrialMeans,
}

impl PcrbRow {
    /// `rms_error / bound` for `average`.
    pub fn ratio(&self, average: Average) -> f64 {
        self.rms_error.get(average) / self.bound.get(average)
    }

    /// `rms_error / pooled_bound` for `average`.
    pub fn pooled_ratio(&self, average: Average) -> f64 {
        self.rms_error.get(average) / self.pooled_bound.get(average)
    }
}

/// The bound for every method of a scenario.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PcrbReport {
    /// The estimator whose model gives the bound: [`MODEL`], or
    /// [`WNA_MODEL`] on a white-noise-acceleration target (its own model).
    pub model: String,
    /// The bearing noise `σ` (rad).
    pub bearing_std: f64,
    /// Where `σ` came from, when [`default_bearing_std`] chose it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub bearing_std_source: Option<NoiseSource>,
    /// Trials averaged over.
    pub trials: usize,
    /// Steps per trial.
    pub steps: usize,
    /// The average the scenario's tables report.
    pub average: Average,
    /// The steps the `last` means cover: `min(metric.last_steps, steps)`.
    pub last_steps: usize,
    /// One row per method, in the order asked.
    pub methods: Vec<PcrbRow>,
}

/// The pooled PCRB `sqrt(tr([J̄_k⁻¹]_pos))` at every step, from one
/// method's per-step sums over `n` trials (rows of [`PER_STEP`]): the
/// general recursion `J̄_k = Q⁻¹ + H̄_k − Q⁻¹ F̄ (J̄_{k−1} + D̄11)⁻¹ F̄ᵀ Q⁻¹`
/// on the trial averages `F̄ = E[F_{k−1}]`, `D̄11 = E[F_{k−1}ᵀ Q⁻¹ F_{k−1}]`,
/// `H̄_k = E[H_kᵀ R⁻¹ H_k]`. NaN everywhere where `Q` is singular.
fn pooled_bounds(
    model: &Surrogate,
    sums: &[f64],
    n: f64,
    bearing_std: f64,
) -> Result<Vec<f64>, SimError> {
    let steps = sums.len() / PER_STEP;
    let Some(q_inv) = model.process_information() else {
        return Ok(alloc::vec![f64::NAN; steps]);
    };
    let inverse_r = 1.0 / (bearing_std * bearing_std);
    let measurement = |row: &[f64]| {
        let mut m = Matrix7::zeros();
        let hh = &row[Slot::HH..Slot::HH + 3];
        m[(0, 0)] = hh[0] / n * inverse_r;
        m[(0, 1)] = hh[1] / n * inverse_r;
        m[(1, 0)] = m[(0, 1)];
        m[(1, 1)] = hh[2] / n * inverse_r;
        m
    };
    let mut j = model.prior_information;
    let mut out = Vec::with_capacity(steps);
    for (k, row) in sums.chunks_exact(PER_STEP).enumerate() {
        if k > 0 {
            let mut d11 = Matrix7::zeros();
            for (&v, (a, b)) in row[Slot::D11..Slot::F].iter().zip(upper_triangle()) {
                d11[(a, b)] = v / n;
                d11[(b, a)] = v / n;
            }
            let f_mean = Matrix7::from_row_slice(&row[Slot::F..Slot::HH]) / n;
            let inner = spd_inverse(&(j + d11))
                .ok_or_else(|| not_positive_definite("pooled information matrix"))?;
            let coupling = q_inv * f_mean;
            j = q_inv - coupling * inner * coupling.transpose();
        }
        j += measurement(row);
        let p =
            spd_inverse(&j).ok_or_else(|| not_positive_definite("pooled information matrix"))?;
        out.push((p[(0, 0)] + p[(1, 1)]).sqrt());
    }
    Ok(out)
}

/// The most bytes of per-step terms [`pcrb`] holds for runs in flight (it
/// runs (trial, method) pairs in chunks of this size, at least one).
pub const CHUNK_BYTES: usize = 32 << 20;

/// The bytes [`pcrb`] holds for `trials` trials of `methods` methods of
/// `steps` steps: the sums of 82 `f64` per step and method (the trace, the
/// error, and the pooled PCRB's `F`, `Fᵀ Q⁻¹ F` and `Hᵀ H`), and the same
/// per run in flight (a chunk of at most [`CHUNK_BYTES`], at least one
/// run). `None` when that overflows `u64`.
pub fn pcrb_bytes(trials: usize, steps: usize, methods: usize) -> Option<u64> {
    let run = crate::limits::product(&[PER_STEP, steps, core::mem::size_of::<f64>()])?;
    let runs = crate::limits::product(&[trials, methods])?;
    let in_flight = (CHUNK_BYTES as u64 / run.max(1)).clamp(1, runs.max(1));
    run.checked_mul(u64::try_from(methods).ok()?.checked_add(in_flight)?)
}

/// The PCRB of target position along each method's own path, for
/// `scenario` and bearing noise `bearing_std` (rad; see
/// [`default_bearing_std`]), with the model of [`Surrogate::for_scenario`].
///
/// Every (trial, method) pair is run once more, recorded step by step (as
/// [`evaluate`](crate::eval::evaluate) runs it, so its errors are those of
/// the tables); the pairs run in parallel on the current rayon pool and
/// are summed in trial order, so the result is the same for any thread
/// count. `on_progress(n)` is called as `n` more pairs finish; they add up
/// to `trials × methods.len()`.
pub fn pcrb(
    scenario: &Scenario,
    methods: &[Method],
    models: &Models,
    bearing_std: f64,
    on_progress: &(dyn Fn(usize) + Sync),
) -> Result<PcrbReport, SimError> {
    scenario.validate()?;
    if methods.is_empty() {
        return Err(SimError::NoMethods);
    }
    check_bearing_std(bearing_std)?;
    let model = Surrogate::for_scenario(scenario)?;
    for &method in methods {
        check_request(scenario, method, models, None, &[])?;
    }
    let (steps, trials, n_methods) = (scenario.steps, scenario.trials, methods.len());
    let too_large = || SimError::TooLarge {
        what: format!("the PCRB of {trials} trials × {n_methods} methods × {steps} steps"),
        bytes: pcrb_bytes(trials, steps, n_methods),
        max: usize::MAX as u64,
    };
    let width = steps.checked_mul(PER_STEP).ok_or_else(too_large)?;
    let pairs = trials.checked_mul(n_methods).ok_or_else(too_large)?;
    let mut sums = methods
        .iter()
        .map(|m| crate::limits::try_vec(width, 0.0, &format!("the PCRB terms of `{m}`")))
        .collect::<Result<Vec<_>, _>>()?;
    let chunk = (CHUNK_BYTES / (width * core::mem::size_of::<f64>()).max(1)).max(1);
    let mut start = 0;
    while start < pairs {
        let end = start.saturating_add(chunk).min(pairs);
        let runs = par_map((start..end).collect(), |pair| {
            let (index, method) = (pair / n_methods, methods[pair % n_methods]);
            let run = trial_sums(scenario, method, models, index, &model, bearing_std)?;
            on_progress(1);
            Ok(run)
        })?;
        for (pair, run) in (start..end).zip(runs) {
            for (total, value) in sums[pair % n_methods].iter_mut().zip(&run) {
                *total += value;
            }
        }
        start = end;
    }
    let last_steps = scenario.metric.last_steps.min(steps);
    let last_from = steps - last_steps;
    let n = trials as f64;
    let means = |per_step: &[f64]| TrialMeans {
        whole: per_step.iter().sum::<f64>() / steps.max(1) as f64,
        last: per_step[last_from..].iter().sum::<f64>() / last_steps.max(1) as f64,
    };
    let rows = methods
        .iter()
        .zip(&sums)
        .map(|(&method, sums)| {
            let root_mean = |slot: usize| -> Vec<f64> {
                sums.chunks_exact(PER_STEP)
                    .map(|row| (row[slot] / n).sqrt())
                    .collect()
            };
            let pooled = pooled_bounds(&model, sums, n, bearing_std).map_err(|e| match e {
                SimError::InvalidScenario { problem, .. } => {
                    invalid(format!("pcrb (pooled, method `{method}`)"), problem)
                }
                other => other,
            })?;
            Ok(PcrbRow {
                method,
                bound: means(&root_mean(Slot::TRACE)),
                pooled_bound: means(&pooled),
                rms_error: means(&root_mean(Slot::ERROR)),
            })
        })
        .collect::<Result<Vec<_>, SimError>>()?;
    Ok(PcrbReport {
        model: model.model().into(),
        bearing_std,
        bearing_std_source: None,
        trials,
        steps,
        average: scenario.metric.average,
        last_steps,
        methods: rows,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::DMatrix;

    fn default_model() -> Surrogate {
        Surrogate::new(NonholonomicParams::new(
            0.02,
            bn_estimators::math::Vec2::zeros(),
        ))
        .unwrap()
    }

    /// The agent's position at time `t` on a circle of radius 10 about the
    /// origin, at 1 rad/s.
    fn circling(t: f64) -> Vec2 {
        Vec2::new(10.0 * t.cos(), 10.0 * t.sin())
    }

    /// The position bound at each step for a target at rest at the origin,
    /// watched from the circle.
    fn static_bounds(model: &Surrogate, sigma: f64, steps: usize) -> Vec<f64> {
        let mut r = Recursion::new(model, sigma).unwrap();
        let f = model.jacobian(&State7::zeros());
        (0..steps)
            .map(|k| {
                if k > 0 {
                    r.predict(&f).unwrap();
                }
                r.measure(&(Vec2::zeros() - circling(k as f64 * 0.02)))
                    .unwrap();
                r.position_bound()
            })
            .collect()
    }

    #[test]
    fn the_white_noise_model_is_the_four_state_kalman_covariance() {
        // The embedded model's position bound is the 4-state CV Kalman
        // filter's covariance, computed here on its own, for a target
        // moving at 2 m/s along x, watched from the circle.
        let (dt, q, sigma) = (0.02, 1.5, 0.01);
        let model = Surrogate::white_noise_acceleration(dt, q, 5.0, 4.0).unwrap();
        assert_eq!(model.model(), WNA_MODEL);
        let mut r = Recursion::new(&model, sigma).unwrap();
        type M4 = SMatrix<f64, 4, 4>;
        let mut f = M4::identity();
        f[(0, 2)] = dt;
        f[(1, 3)] = dt;
        let mut qm = M4::zeros();
        for i in 0..2 {
            qm[(i, i)] = q * dt * dt * dt / 3.0;
            qm[(i, i + 2)] = q * dt * dt / 2.0;
            qm[(i + 2, i)] = q * dt * dt / 2.0;
            qm[(i + 2, i + 2)] = q * dt;
        }
        let mut p = M4::from_diagonal(&SVector::<f64, 4>::new(25.0, 25.0, 16.0, 16.0));
        for k in 0..400 {
            let t = k as f64 * dt;
            if k > 0 {
                r.predict(&model.jacobian(&State7::zeros())).unwrap();
                p = f * p * f.transpose() + qm;
            }
            let d = Vec2::new(2.0 * t, 0.0) - circling(t);
            r.measure(&d).unwrap();
            let r2 = d.norm_squared();
            let h = SMatrix::<f64, 1, 4>::new(-d.y / r2, d.x / r2, 0.0, 0.0);
            let s_inv = 1.0 / (h * p * h.transpose())[(0, 0)].mul_add(1.0, sigma * sigma);
            p -= p * h.transpose() * h * p * s_inv;
            let want = p[(0, 0)] + p[(1, 1)];
            let got = r.position_trace();
            assert!(
                (got - want).abs() <= 1e-6 * want,
                "step {k}: {got} vs {want}"
            );
        }
        // Bad prior spreads are errors naming the field.
        let e = Surrogate::white_noise_acceleration(dt, q, 0.0, 4.0).unwrap_err();
        assert!(e.to_string().contains("position_std"), "{e}");
    }

    #[test]
    fn the_bound_falls_with_steps_and_scales_with_sigma() {
        let b = static_bounds(&default_model(), 0.01, 1000);
        assert!(b[0] > b[10] && b[10] > b[50] && b[50] > b[200], "{b:?}");
        assert!(b[999] < b[50] && b.iter().all(|v| v.is_finite() && *v > 0.0));
        // Scaling σ, the prior spreads and the process noise by c scales the
        // bound by c exactly.
        let p = NonholonomicParams::new(0.02, bn_estimators::math::Vec2::zeros());
        let c: f32 = 3.0;
        let scaled = Surrogate::new(NonholonomicParams {
            position_std: p.position_std * c,
            velocity_std: p.velocity_std * c,
            yaw_rate_std: p.yaw_rate_std * c,
            accel_std: p.accel_std * c,
            angular_accel_std: p.angular_accel_std * c,
            accel_psd: p.accel_psd * c * c,
            angular_accel_psd: p.angular_accel_psd * c * c,
            yaw_rate_psd: p.yaw_rate_psd * c * c,
            velocity_psd: p.velocity_psd * c * c,
            ..p
        })
        .unwrap();
        let three = static_bounds(&scaled, 0.03, 300);
        let one = static_bounds(&default_model(), 0.01, 300);
        for k in [0, 20, 299] {
            let ratio = three[k] / one[k];
            assert!((ratio - 3.0).abs() < 1e-9, "step {k}: ratio {ratio}");
        }
        // With no process noise and a flat prior the bound is the
        // measurements' alone, and in proportion to σ.
        let flat = Surrogate::new(NonholonomicParams {
            position_std: 1e4,
            velocity_std: 1e4,
            accel_psd: 0.0,
            angular_accel_psd: 0.0,
            yaw_rate_psd: 0.0,
            velocity_psd: 0.0,
            ..p
        })
        .unwrap();
        let one = static_bounds(&flat, 0.01, 300);
        let three = static_bounds(&flat, 0.03, 300);
        for k in [20, 100, 299] {
            let ratio = three[k] / one[k];
            assert!((ratio - 3.0).abs() < 1e-3, "step {k}: ratio {ratio}");
        }
        assert!(one[299] < one[100] && one[100] < one[20]);
    }

    /// A moving, turning target's true states every `dt`, for a
    /// time-varying `F`.
    fn turning_states(steps: usize, dt: f64) -> Vec<State7> {
        (0..steps)
            .map(|k| {
                let t = k as f64 * dt;
                let (speed, heading) = (6.0 + 0.5 * t, 0.3 + 0.4 * t);
                State7::from_column_slice(&[
                    speed * heading.cos() * t,
                    speed * heading.sin() * t,
                    speed * heading.cos(),
                    speed * heading.sin(),
                    0.4,
                    0.5,
                    0.1,
                ])
            })
            .collect()
    }

    /// The recursion equals the last block of the inverse of the whole
    /// trajectory's Fisher information (a linear Gaussian model with the
    /// same `F_k`, `H_k`, `Q`, `P0`).
    #[test]
    fn the_recursion_matches_the_batch_information() {
        // dt = 0.1 s: at 0.02 s the batch matrix (Q⁻¹ ~ 1e6 on position)
        // is conditioned badly enough for its own inverse to be off by
        // ~1e-8.
        let dt = 0.1;
        let model = Surrogate::new(NonholonomicParams::new(
            dt as f32,
            bn_estimators::math::Vec2::zeros(),
        ))
        .unwrap();
        let dt = f64::from(dt as f32);
        let sigma = 0.02;
        let steps = 40;
        let states = turning_states(steps, dt);
        let fs: Vec<Matrix7> = states.iter().map(|x| model.jacobian(x)).collect();
        let h_of = |k: usize| {
            let d = Vec2::new(states[k][0], states[k][1]) - circling(k as f64 * dt);
            let r2 = d.norm_squared();
            SMatrix::<f64, 1, 7>::from_row_slice(&[-d.y / r2, d.x / r2, 0.0, 0.0, 0.0, 0.0, 0.0])
        };
        let mut r = Recursion::new(&model, sigma).unwrap();
        for k in 0..steps {
            if k > 0 {
                r.predict(&fs[k - 1]).unwrap();
            }
            let d = Vec2::new(states[k][0], states[k][1]) - circling(k as f64 * dt);
            r.measure(&d).unwrap();
        }
        let n = 7 * steps;
        let mut j = DMatrix::<f64>::zeros(n, n);
        let q_inv = spd_inverse(model.process_noise()).unwrap();
        let mut add = |i: usize, jj: usize, m: &Matrix7| {
            let mut view = j.view_mut((7 * i, 7 * jj), (7, 7));
            view += m;
        };
        add(0, 0, &spd_inverse(model.prior_covariance()).unwrap());
        for k in 0..steps {
            let h = h_of(k);
            add(k, k, &(h.transpose() * h / (sigma * sigma)));
            if k > 0 {
                let f = &fs[k - 1];
                add(k - 1, k - 1, &(f.transpose() * q_inv * f));
                add(k - 1, k, &(-f.transpose() * q_inv));
                add(k, k - 1, &(-q_inv * f));
                add(k, k, &q_inv);
            }
        }
        let batch = j.cholesky().unwrap().inverse();
        let last = Matrix7::from_fn(|r, c| batch[(n - 7 + r, n - 7 + c)]);
        let scale = last.abs().max();
        let diff = (r.covariance() - last).abs().max();

        assert!(diff <= 1e-9 * scale, "max difference {diff} of {scale}");
        let trace = last[(0, 0)] + last[(1, 1)];
        assert!((r.position_trace() - trace).abs() <= 1e-9 * trace);
    }

    /// With no process noise the state is deterministic, `x_k = Φ_k x_0`:
    /// the bound is `Φ_K (P0⁻¹ + Σ Φ_kᵀ H_kᵀ H_k Φ_k / σ²)⁻¹ Φ_Kᵀ`.
    #[test]
    fn without_process_noise_it_is_the_batch_bound_of_the_initial_state() {
        let model = Surrogate::new(NonholonomicParams {
            accel_psd: 0.0,
            angular_accel_psd: 0.0,
            yaw_rate_psd: 0.0,
            velocity_psd: 0.0,
            ..NonholonomicParams::new(0.02, bn_estimators::math::Vec2::zeros())
        })
        .unwrap();
        let sigma = 0.01;
        let steps = 100;
        let states = turning_states(steps, 0.02);
        let mut r = Recursion::new(&model, sigma).unwrap();
        let mut phi = Matrix7::identity();
        let mut info = spd_inverse(model.prior_covariance()).unwrap();
        for k in 0..steps {
            if k > 0 {
                let f = model.jacobian(&states[k - 1]);
                r.predict(&f).unwrap();
                phi = f * phi;
            }
            let d = Vec2::new(states[k][0], states[k][1]) - circling(k as f64 * 0.02);
            r.measure(&d).unwrap();
            let r2 = d.norm_squared();
            let h = SMatrix::<f64, 1, 7>::from_row_slice(&[
                -d.y / r2,
                d.x / r2,
                0.0,
                0.0,
                0.0,
                0.0,
                0.0,
            ]) * phi;
            info += h.transpose() * h / (sigma * sigma);
        }
        let batch = phi * spd_inverse(&info).unwrap() * phi.transpose();
        let trace = batch[(0, 0)] + batch[(1, 1)];
        let rel = (r.position_trace() - trace).abs() / trace;
        assert!(rel < 1e-9, "relative difference {rel}");
    }

    /// For additive Gaussian noise the information recursion is the
    /// Kalman filter's covariance (Joseph form) evaluated along the true
    /// trajectory.
    #[test]
    fn the_information_form_is_the_kalman_covariance() {
        let model = default_model();
        let sigma = 0.01;
        let steps = 1000;
        let states = turning_states(steps, 0.02);
        let mut r = Recursion::new(&model, sigma).unwrap();
        let mut p = *model.prior_covariance();
        let mut worst: f64 = 0.0;
        for k in 0..steps {
            if k > 0 {
                let f = model.jacobian(&states[k - 1]);
                r.predict(&f).unwrap();
                p = f * p * f.transpose() + model.process_noise();
            }
            let d = Vec2::new(states[k][0], states[k][1]) - circling(k as f64 * 0.02);
            r.measure(&d).unwrap();
            let r2 = d.norm_squared();
            let h = SMatrix::<f64, 1, 7>::from_row_slice(&[
                -d.y / r2,
                d.x / r2,
                0.0,
                0.0,
                0.0,
                0.0,
                0.0,
            ]);
            let s = (h * p * h.transpose())[0] + sigma * sigma;
            let gain = p * h.transpose() / s;
            let a = Matrix7::identity() - gain * h;
            p = a * p * a.transpose() + gain * gain.transpose() * (sigma * sigma);
            let trace = p[(0, 0)] + p[(1, 1)];
            let rel = (r.position_trace() - trace).abs() / trace;
            worst = worst.max(rel);
        }
        // Both forms lose a few digits to the conditioning of P (the
        // position is known far better than the accelerations): 1.5e-9 at
        // worst here.
        assert!(worst < 1e-8, "largest relative difference {worst}");
    }

    #[test]
    fn the_model_is_the_filters() {
        // The filter's covariance after one prediction without a bearing
        // is F P0 Fᵀ + Q at its initial state.
        let params = NonholonomicParams::new(0.02, bn_estimators::math::Vec2::new(3.0, 1.0));
        let model = Surrogate::new(params).unwrap();
        let mut ekf = NonholonomicEkf::new(params).unwrap();
        let obs = bn_estimators::Observation {
            bearing: bn_estimators::math::Vec2::new(f32::NAN, f32::NAN),
            agent_velocity: bn_estimators::math::Vec2::zeros(),
            agent_position: bn_estimators::math::Vec2::new(10.0, 0.0),
        };
        use bn_estimators::Estimator;
        ekf.step(&obs).unwrap();
        let p0 = ekf.covariance().map(f64::from);
        assert!((p0 - model.prior_covariance()).abs().max() < 1e-6);
        let x0 = ekf.state().map(f64::from);
        ekf.step(&obs).unwrap();
        let f = model.jacobian(&x0);
        let expected = f * model.prior_covariance() * f.transpose() + model.process_noise();
        let got = ekf.covariance().map(f64::from);
        assert!((got - expected).abs().max() < 1e-5, "{got} vs {expected}");
    }

    #[test]
    fn bad_sigmas_are_errors() {
        let model = default_model();
        for sigma in [0.0, -0.01, f64::NAN, f64::INFINITY, 1.5] {
            assert!(Recursion::new(&model, sigma).is_err(), "σ = {sigma}");
            assert!(check_bearing_std(sigma).is_err());
        }
        let mut scenario = Scenario::preset("nonholonomic").unwrap();
        scenario.trials = 1;
        scenario.steps = 10;
        let methods = crate::method::Registry::builtin()
            .methods("bearing-nav")
            .unwrap();
        let e = pcrb(&scenario, &methods, &Models::default(), 0.0, &|_| {}).unwrap_err();
        assert!(e.to_string().contains("pcrb.bearing_std"), "{e}");
        assert!(matches!(
            pcrb(&scenario, &[], &Models::default(), 0.01, &|_| {}),
            Err(SimError::NoMethods)
        ));
    }

    #[test]
    fn sigma_comes_from_the_sensor_else_the_filters() {
        let mut scenario = Scenario::preset("nonholonomic").unwrap();
        let (sigma, source) = default_bearing_std(&scenario);
        assert_eq!(source, NoiseSource::Filters);
        assert_eq!(sigma, 0.01);
        assert_eq!(
            sigma as f32,
            bn_estimators::filter::FilterConfig::DEFAULT_BEARING_STD
        );
        scenario.sensor.bearing_std = 0.02;
        assert_eq!(default_bearing_std(&scenario), (0.02, NoiseSource::Sensor));
    }

    /// The replica's state: the yaw rate as used over the step and the
    /// inputs of the step, which the next position and speed show.
    #[test]
    fn the_replica_gives_the_state_that_drives_each_step() {
        let scenario = Scenario::preset("nonholonomic").unwrap();
        let mut replica = Replica::new(&scenario, 3);
        let dt = scenario.dt;
        let mut turned = false;
        for k in 1..400 {
            let x = replica.advance(k);
            let v = replica.target.velocity();
            let speed = Vec2::new(x[2], x[3]).norm();
            let turn = (x[2] * v.y - x[3] * v.x).atan2(x[2] * v.x + x[3] * v.y);
            if speed > 1.0 && v.norm() > 1.0 {
                assert!((turn - x[4] * dt).abs() < 1e-9, "step {k}");
                turned |= x[4] != 0.0;
            }
            if (speed + x[5] * dt) > 0.0 && (speed + x[5] * dt) < 20.0 {
                assert!((v.norm() - (speed + x[5] * dt)).abs() < 1e-9, "step {k}");
            }
        }
        assert!(turned);
    }

    #[cfg(feature = "parallel")]
    #[test]
    fn bounds_are_finite_deterministic_and_thread_independent() {
        for preset in ["nonholonomic", "circle", "constant-velocity"] {
            let mut scenario = Scenario::preset(preset).unwrap();
            scenario.trials = 3;
            scenario.steps = 120;
            scenario.metric.last_steps = 50;
            let methods = crate::method::Registry::builtin()
                .methods("bearing-nav,ekf")
                .unwrap();
            let run = |threads: usize| {
                let pool = rayon::ThreadPoolBuilder::new()
                    .num_threads(threads)
                    .build()
                    .unwrap();
                pool.install(|| pcrb(&scenario, &methods, &Models::default(), 0.01, &|_| {}))
                    .unwrap()
            };
            let one = run(1);
            assert_eq!(one, run(3), "{preset}");
            assert_eq!(one.last_steps, 50);
            for row in &one.methods {
                for v in [row.bound.whole, row.bound.last, row.rms_error.whole] {
                    assert!(v.is_finite() && v > 0.0, "{preset} {}: {row:?}", row.method);
                }
                // The bound falls over the trial: its last window is below
                // its whole-trial mean.
                assert!(row.bound.last < row.bound.whole, "{preset}: {row:?}");
                // Jensen: the pooled PCRB is below the per-trial bound.
                for average in [Average::Whole, Average::Last] {
                    let pooled = row.pooled_bound.get(average);
                    assert!(
                        pooled > 0.0 && pooled <= row.bound.get(average) * (1.0 + 1e-9),
                        "{preset}: {row:?}"
                    );
                }
            }
        }
    }

    /// Over one trial the averages are that trial's terms, and the general
    /// recursion is the per-trial one (by the matrix inversion lemma).
    #[test]
    fn over_one_trial_the_pooled_pcrb_is_the_per_trial_bound() {
        let mut scenario = Scenario::preset("nonholonomic").unwrap();
        scenario.trials = 1;
        scenario.steps = 600;
        scenario.sensor.bearing_std = 0.01;
        scenario.sensor.dropout = 0.3;
        let methods = crate::method::Registry::builtin()
            .methods("bearing-nav")
            .unwrap();
        let report = pcrb(&scenario, &methods, &Models::default(), 0.01, &|_| {}).unwrap();
        let row = &report.methods[0];
        for average in [Average::Whole, Average::Last] {
            let (a, b) = (row.bound.get(average), row.pooled_bound.get(average));
            assert!((a - b).abs() <= 1e-7 * a, "{average:?}: {a} vs {b}");
        }
    }

    #[test]
    fn progress_adds_up_to_the_runs() {
        use core::sync::atomic::{AtomicUsize, Ordering};
        let mut scenario = Scenario::preset("nonholonomic").unwrap();
        scenario.trials = 5;
        scenario.steps = 20;
        let methods = crate::method::Registry::builtin()
            .methods("bearing-nav,imm")
            .unwrap();
        let done = AtomicUsize::new(0);
        pcrb(&scenario, &methods, &Models::default(), 0.01, &|n| {
            done.fetch_add(n, Ordering::Relaxed);
        })
        .unwrap();
        assert_eq!(done.into_inner(), 10);
        assert_eq!(pcrb_bytes(1, usize::MAX, 2), None);
        // 82 numbers a step: the sums of 2 methods and 10 runs in flight.
        assert_eq!(pcrb_bytes(5, 20, 2), Some(82 * 20 * 8 * 12));
    }
}
