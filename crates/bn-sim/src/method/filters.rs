//! The Bayesian filters of `bn_estimators::filter` as registry entries,
//! with their parameter tables and defaults.
//!
//! Every filter shares these fields of its `[estimators.NAME]` table:
//!
//! | field | default | meaning |
//! |---|---|---|
//! | `accel_psd` | 10 m²/s³ | white-acceleration density `q` of the motion model |
//! | `bearing_std` | 0.01 rad | bearing noise the filter assumes |
//! | `position_std` | 5 m | prior spread of each position component around `p̂_T(0)` |
//! | `velocity_std` | 5 m/s | prior spread of each velocity component around 0 |
//! | `innovation_gate` | 30 (`pf`: 10.83) | outlier gate on the normalised innovation `ν²/S` (χ², 1 dof; see `FilterConfig::DEFAULT_INNOVATION_GATE`); the particle filter's is a floor on its likelihood; 1e30 turns it off |
//! | `latency_steps` | the sensor's | steps by which the bearing arrives late, modelled: the EKF and `nh-ekf` retrodict the target in their measurement, the others run that many steps behind and predict forward (`bn_estimators::filter::Delayed`); at most 31 |
//! | `likelihood` | `"gate"` | how a far bearing is weighed: the hard gate, or `"huber"` / `"student-t"`, heavy-tailed likelihoods that keep every bearing and ignore the gate (`BearingLikelihood`; not the particle filter) |
//! | `likelihood_param` | 1.345 / 4 | the Huber threshold on `\|ν\|/√S`, or the Student-t degrees of freedom |
//! | `recovery` | true | divergence detection and re-initialisation on the bearing (`bn_estimators::filter::recovery`); each trial's count is `reinitialisations` in the JSON |
//!
//! `[estimators.ukf]` adds `alpha`, `beta`, `kappa` (0.5, 2, −1: Stone
//! Soup's); `[estimators.pf]` adds `resample_threshold` (0.5) and
//! `regularise` (true); `[estimators.imm]` adds `ct_accel_psd` (0.5),
//! `turn_rate_psd` (0.1 rad²/s³), `turn_rate_std` (0.5 rad/s),
//! `switch_to_turn` and `switch_to_straight` (1/75 per step each), its
//! constant-velocity mode using `accel_psd`. `mp-ekf`, `plkf` and
//! `bc-plkf` take the shared fields only (`nh-ekf`'s own table:
//! [`NonholonomicTable`], with `latency_steps` and `recovery`). The particle filter has 1000 particles and draws
//! from the trial's own stream ([`Setup::random_seed`]).
//!
//! Each filter is paired with `torok-k0`: the paper's LSTM-method law with
//! every term from step 0, since a filter has an estimate from the first
//! bearing on.

use alloc::boxed::Box;

use bn_estimators::filter::{
    BearingLikelihood, Delayed, Ekf, FilterConfig, Imm, ImmParams, MpEkf, NonholonomicEkf,
    NonholonomicParams, ParticleFilter, ParticleParams, Plkf, Recovering, RecoveryParams, Restart,
    Ukf, UnscentedParams,
};
use serde::{Deserialize, Serialize};

use super::built::{BuiltEstimator, Guarded};
use super::entry::{EstimatorEntry, Rgb, Setup};
use crate::error::SimError;

pub use super::built::PARTICLES;

/// `likelihood` in a filter's table: how a far bearing is weighed
/// (`bn_estimators::filter::BearingLikelihood`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum LikelihoodName {
    /// The hard outlier gate `innovation_gate` (the default).
    #[default]
    Gate,
    /// Huber's weight, threshold `likelihood_param` (1.345) on `|ν|/√S`.
    Huber,
    /// A Student-t likelihood, `likelihood_param` (4) degrees of freedom.
    StudentT,
}

/// The likelihood of `name` with its parameter (`None`: the usual one),
/// checked and named in errors.
fn likelihood(
    setup: &Setup<'_>,
    name: LikelihoodName,
    param: Option<f64>,
) -> Result<BearingLikelihood, SimError> {
    let value = |default: f32| match param {
        Some(v) => setup.positive("likelihood_param", v),
        None => Ok(default),
    };
    Ok(match name {
        LikelihoodName::Gate => BearingLikelihood::Gated,
        LikelihoodName::Huber => BearingLikelihood::Huber(value(BearingLikelihood::HUBER_K)?),
        LikelihoodName::StudentT => {
            BearingLikelihood::StudentT(value(BearingLikelihood::STUDENT_DOF)?)
        }
    })
}

/// The fields every filter's table shares (see the module docs).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct FilterParams {
    /// White-acceleration density `q` (m²/s³).
    pub accel_psd: f64,
    /// Bearing noise standard deviation the filter assumes (rad).
    pub bearing_std: f64,
    /// Prior position spread (m).
    pub position_std: f64,
    /// Prior velocity spread (m/s).
    pub velocity_std: f64,
    /// Outlier gate on `ν²/S` (χ², one degree of freedom).
    pub innovation_gate: f64,
    /// Steps by which the bearing arrives late, modelled (at most 31);
    /// default: the scenario's `[sensor] latency_steps` (the filter knows
    /// its sensor).
    pub latency_steps: Option<u32>,
    /// Divergence detection and recovery (`bn_estimators::filter::recovery`):
    /// on by default.
    pub recovery: bool,
    /// How a far bearing is weighed: `"gate"` (the default), `"huber"` or
    /// `"student-t"` (which ignore `innovation_gate`; Gaussian filters
    /// only).
    pub likelihood: LikelihoodName,
    /// The Huber threshold (1.345) or the Student-t degrees of freedom
    /// (4).
    pub likelihood_param: Option<f64>,
}

impl Default for FilterParams {
    fn default() -> Self {
        Self {
            accel_psd: f64::from(FilterConfig::DEFAULT_ACCEL_PSD),
            bearing_std: f64::from(FilterConfig::DEFAULT_BEARING_STD),
            position_std: f64::from(FilterConfig::DEFAULT_POSITION_STD),
            velocity_std: f64::from(FilterConfig::DEFAULT_VELOCITY_STD),
            innovation_gate: f64::from(FilterConfig::DEFAULT_INNOVATION_GATE),
            latency_steps: None,
            recovery: true,
            likelihood: LikelihoodName::Gate,
            likelihood_param: None,
        }
    }
}

impl FilterParams {
    /// The filter configuration for `setup`'s scenario, each field checked
    /// and named in errors (`estimators.ekf.bearing_std`).
    pub fn config(&self, setup: &Setup<'_>) -> Result<FilterConfig, SimError> {
        if !(self.accel_psd.is_finite() && self.accel_psd >= 0.0) {
            return Err(crate::error::invalid(
                alloc::format!("{}.accel_psd", setup.table_path()),
                alloc::format!("must be finite and >= 0, got {}", self.accel_psd),
            ));
        }
        Ok(FilterConfig {
            dt: setup.dt(),
            accel_psd: self.accel_psd as f32,
            bearing_std: setup.positive("bearing_std", self.bearing_std)?,
            initial_position: setup.initial_estimate(),
            initial_velocity: bn_estimators::math::Vec2::zeros(),
            position_std: setup.positive("position_std", self.position_std)?,
            velocity_std: setup.positive("velocity_std", self.velocity_std)?,
            innovation_gate: setup.positive("innovation_gate", self.innovation_gate)?,
            likelihood: likelihood(setup, self.likelihood, self.likelihood_param)?,
        })
    }

    /// The latency the filter models: its table's, or the sensor's.
    pub fn latency(&self, setup: &Setup<'_>) -> Result<usize, SimError> {
        latency(setup, self.latency_steps)
    }

    /// `filter` (built from `config`) behind the divergence guard, unless
    /// the table switched it off, and run behind its sensor's latency by
    /// [`Delayed`] where it does not model latency itself.
    fn wrapped<'a, F>(
        &self,
        setup: &Setup<'a>,
        filter: F,
        config: &FilterConfig,
    ) -> Result<Guarded<F>, SimError>
    where
        F: Restart,
    {
        let guarded = guard(filter, self.recovery, config.bearing_std, 0, config.dt)?;
        match self.latency(setup)? {
            0 => Ok(Guarded::Now(guarded)),
            n => Ok(Guarded::Late(Delayed::new(guarded, config, n)?)),
        }
    }
}

/// The latency of a table (`None`: the sensor's), checked against the
/// filters' largest.
fn latency(setup: &Setup<'_>, steps: Option<u32>) -> Result<usize, SimError> {
    let n = steps.unwrap_or(setup.scenario.sensor.latency_steps);
    if n as usize > bn_estimators::filter::MAX_DELAY {
        return Err(crate::error::invalid(
            alloc::format!("{}.latency_steps", setup.table_path()),
            alloc::format!(
                "must be at most {}, got {n}",
                bn_estimators::filter::MAX_DELAY
            ),
        ));
    }
    Ok(n as usize)
}

/// `filter` behind the divergence test (or with it off), for a filter that
/// models a latency of `latency` steps itself.
fn guard<F: Restart>(
    filter: F,
    on: bool,
    bearing_std: f32,
    latency: usize,
    dt: f32,
) -> Result<Recovering<F>, SimError> {
    if !on {
        return Ok(Recovering::off(filter));
    }
    let params = RecoveryParams::new(bearing_std).with_latency(latency as u32, dt);
    Ok(Recovering::new(filter, params)?)
}

/// `[estimators.ekf]`: the shared fields and the sensor's latency.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct EkfTable {
    /// See [`FilterParams::accel_psd`].
    pub accel_psd: f64,
    /// See [`FilterParams::bearing_std`].
    pub bearing_std: f64,
    /// See [`FilterParams::position_std`].
    pub position_std: f64,
    /// See [`FilterParams::velocity_std`].
    pub velocity_std: f64,
    /// See [`FilterParams::innovation_gate`].
    pub innovation_gate: f64,
    /// Steps by which the bearing arrives late, which the measurement
    /// model then accounts for (`Ekf::with_latency`); at most 31; default:
    /// the scenario's `[sensor] latency_steps`.
    pub latency_steps: Option<u32>,
    /// See [`FilterParams::recovery`].
    pub recovery: bool,
    /// See [`FilterParams::likelihood`].
    pub likelihood: LikelihoodName,
    /// See [`FilterParams::likelihood_param`].
    pub likelihood_param: Option<f64>,
}

impl Default for EkfTable {
    fn default() -> Self {
        let f = FilterParams::default();
        Self {
            accel_psd: f.accel_psd,
            bearing_std: f.bearing_std,
            position_std: f.position_std,
            velocity_std: f.velocity_std,
            innovation_gate: f.innovation_gate,
            latency_steps: None,
            recovery: true,
            likelihood: LikelihoodName::Gate,
            likelihood_param: None,
        }
    }
}

/// `[estimators.ukf]`: the shared fields and the sigma-point parameters.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct UkfTable {
    /// See [`FilterParams::accel_psd`].
    pub accel_psd: f64,
    /// See [`FilterParams::bearing_std`].
    pub bearing_std: f64,
    /// See [`FilterParams::position_std`].
    pub position_std: f64,
    /// See [`FilterParams::velocity_std`].
    pub velocity_std: f64,
    /// See [`FilterParams::innovation_gate`].
    pub innovation_gate: f64,
    /// See [`FilterParams::latency_steps`].
    pub latency_steps: Option<u32>,
    /// See [`FilterParams::recovery`].
    pub recovery: bool,
    /// See [`FilterParams::likelihood`].
    pub likelihood: LikelihoodName,
    /// See [`FilterParams::likelihood_param`].
    pub likelihood_param: Option<f64>,
    /// Sigma-point spread `α`.
    pub alpha: f64,
    /// `β` (2 for a Gaussian).
    pub beta: f64,
    /// `κ` (`3 − n`).
    pub kappa: f64,
}

impl Default for UkfTable {
    fn default() -> Self {
        let f = FilterParams::default();
        let u = UnscentedParams::default();
        Self {
            accel_psd: f.accel_psd,
            bearing_std: f.bearing_std,
            position_std: f.position_std,
            velocity_std: f.velocity_std,
            innovation_gate: f.innovation_gate,
            latency_steps: None,
            recovery: true,
            likelihood: LikelihoodName::Gate,
            likelihood_param: None,
            alpha: f64::from(u.alpha),
            beta: f64::from(u.beta),
            kappa: f64::from(u.kappa),
        }
    }
}

/// `[estimators.pf]`: the shared fields and the resampling choices.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ParticleTable {
    /// See [`FilterParams::accel_psd`].
    pub accel_psd: f64,
    /// See [`FilterParams::bearing_std`].
    pub bearing_std: f64,
    /// See [`FilterParams::position_std`].
    pub position_std: f64,
    /// See [`FilterParams::velocity_std`].
    pub velocity_std: f64,
    /// See [`FilterParams::innovation_gate`].
    pub innovation_gate: f64,
    /// See [`FilterParams::latency_steps`].
    pub latency_steps: Option<u32>,
    /// See [`FilterParams::recovery`].
    pub recovery: bool,
    /// See [`FilterParams::likelihood`].
    pub likelihood: LikelihoodName,
    /// See [`FilterParams::likelihood_param`].
    pub likelihood_param: Option<f64>,
    /// Resample when the effective sample size is below this fraction.
    pub resample_threshold: f64,
    /// Regularise after resampling.
    pub regularise: bool,
}

impl Default for ParticleTable {
    fn default() -> Self {
        let f = FilterParams::default();
        let p = ParticleParams::default();
        Self {
            accel_psd: f.accel_psd,
            bearing_std: f.bearing_std,
            position_std: f.position_std,
            velocity_std: f.velocity_std,
            innovation_gate: f64::from(FilterConfig::PARTICLE_INNOVATION_GATE),
            latency_steps: None,
            recovery: true,
            likelihood: LikelihoodName::Gate,
            likelihood_param: None,
            resample_threshold: f64::from(p.resample_threshold),
            regularise: p.regularise,
        }
    }
}

/// `[estimators.imm]`: the shared fields and the two-mode parameters.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ImmTable {
    /// See [`FilterParams::accel_psd`] (the constant-velocity mode's).
    pub accel_psd: f64,
    /// See [`FilterParams::bearing_std`].
    pub bearing_std: f64,
    /// See [`FilterParams::position_std`].
    pub position_std: f64,
    /// See [`FilterParams::velocity_std`].
    pub velocity_std: f64,
    /// See [`FilterParams::innovation_gate`].
    pub innovation_gate: f64,
    /// See [`FilterParams::latency_steps`].
    pub latency_steps: Option<u32>,
    /// See [`FilterParams::recovery`].
    pub recovery: bool,
    /// See [`FilterParams::likelihood`].
    pub likelihood: LikelihoodName,
    /// See [`FilterParams::likelihood_param`].
    pub likelihood_param: Option<f64>,
    /// White-acceleration density of the coordinated-turn mode (m²/s³).
    pub ct_accel_psd: f64,
    /// Turn-rate random-walk density (rad²/s³).
    pub turn_rate_psd: f64,
    /// Prior turn-rate spread (rad/s).
    pub turn_rate_std: f64,
    /// Per-step probability of switching from straight to turning.
    pub switch_to_turn: f64,
    /// Per-step probability of switching from turning to straight.
    pub switch_to_straight: f64,
}

impl Default for ImmTable {
    fn default() -> Self {
        let f = FilterParams::default();
        let i = ImmParams::default();
        Self {
            accel_psd: f.accel_psd,
            bearing_std: f.bearing_std,
            position_std: f.position_std,
            velocity_std: f.velocity_std,
            innovation_gate: f.innovation_gate,
            latency_steps: None,
            recovery: true,
            likelihood: LikelihoodName::Gate,
            likelihood_param: None,
            ct_accel_psd: f64::from(i.ct_accel_psd),
            turn_rate_psd: f64::from(i.turn_rate_psd),
            turn_rate_std: f64::from(i.turn_rate_std),
            switch_to_turn: f64::from(i.switch_to_turn),
            switch_to_straight: f64::from(i.switch_to_straight),
        }
    }
}

/// `[estimators.nh-ekf]`: the model-matched nonholonomic EKF's prior,
/// noise and gate (defaults and meaning: `NonholonomicParams`). Its model
/// has no Cartesian velocity, so `accel_psd` and `velocity_std` of the
/// other filters do not apply.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct NonholonomicTable {
    /// The bearing noise the filter assumes (rad). Default: the scenario's
    /// own sensor, `sqrt([sensor] bearing_std² + [noise] input_std²)` (noise
    /// of `input_std` on each component of the unit bearing is about as
    /// much on its angle), and at least 0.01 rad (below about 0.003 rad
    /// a single agent's first corrections are overconfident), or at least
    /// [`FUSED_TEAM_BEARING_STD`] for a filter that fuses a team's bearings.
    pub bearing_std: Option<f64>,
    /// See [`FilterParams::position_std`].
    pub position_std: f64,
    /// See [`FilterParams::innovation_gate`].
    pub innovation_gate: f64,
    /// Prior spread of each velocity component (m/s).
    pub velocity_std: f64,
    /// Prior yaw-rate spread (rad/s).
    pub yaw_rate_std: f64,
    /// Prior linear-acceleration spread (m/s²).
    pub accel_std: f64,
    /// Prior angular-acceleration spread (rad/s²).
    pub angular_accel_std: f64,
    /// Random-walk density of the linear acceleration (m²/s⁵).
    pub accel_psd: f64,
    /// Random-walk density of the angular acceleration (rad²/s⁵).
    pub angular_accel_psd: f64,
    /// White-noise density on the yaw rate (rad²/s³).
    pub yaw_rate_psd: f64,
    /// White-acceleration density on `[p, v]` (m²/s³).
    pub velocity_psd: f64,
    /// The target's largest speed (m/s). Default, from the scenario's
    /// target: a nonholonomic target's `speed_limits[1]`, a straight
    /// line's largest speed, a circle's largest `r ω`.
    pub max_speed: Option<f64>,
    /// The target's largest `|ω|` (rad/s). Default: a nonholonomic
    /// target's `max_yaw_rate`, a circle's largest `ω`, 0 for a line.
    pub max_yaw_rate: Option<f64>,
    /// The target's largest `|a|` (m/s²). Default: the largest `|accel|`
    /// bound of a nonholonomic target, else 0.
    pub max_accel: Option<f64>,
    /// The target's largest `|α|` (rad/s²). Default: the largest
    /// `|angular_accel|` bound of a nonholonomic target, else 0.
    pub max_angular_accel: Option<f64>,
    /// Steps by which the bearing arrives late, modelled (at most 31);
    /// default: the scenario's `[sensor] latency_steps` (the filter knows
    /// its sensor).
    pub latency_steps: Option<u32>,
    /// Consecutive gated bearings after which the track is re-initialised
    /// on the next (0: never).
    pub gate_patience: u32,
    /// See [`FilterParams::recovery`].
    pub recovery: bool,
    /// See [`FilterParams::likelihood`].
    pub likelihood: LikelihoodName,
    /// See [`FilterParams::likelihood_param`].
    pub likelihood_param: Option<f64>,
}

impl Default for NonholonomicTable {
    fn default() -> Self {
        let p = NonholonomicParams::new(0.02, bn_estimators::math::Vec2::zeros());
        Self {
            bearing_std: None,
            position_std: f64::from(p.position_std),
            innovation_gate: f64::from(p.innovation_gate),
            velocity_std: f64::from(p.velocity_std),
            yaw_rate_std: f64::from(p.yaw_rate_std),
            accel_std: f64::from(p.accel_std),
            angular_accel_std: f64::from(p.angular_accel_std),
            accel_psd: f64::from(p.accel_psd),
            angular_accel_psd: f64::from(p.angular_accel_psd),
            yaw_rate_psd: f64::from(p.yaw_rate_psd),
            velocity_psd: f64::from(p.velocity_psd),
            max_speed: None,
            max_yaw_rate: None,
            max_accel: None,
            max_angular_accel: None,
            latency_steps: None,
            gate_patience: p.gate_patience,
            recovery: true,
            likelihood: LikelihoodName::Gate,
            likelihood_param: None,
        }
    }
}

/// The shared fields of a table that adds its own.
macro_rules! shared {
    ($t:expr) => {
        FilterParams {
            accel_psd: $t.accel_psd,
            bearing_std: $t.bearing_std,
            position_std: $t.position_std,
            velocity_std: $t.velocity_std,
            innovation_gate: $t.innovation_gate,
            latency_steps: $t.latency_steps,
            recovery: $t.recovery,
            likelihood: $t.likelihood,
            likelihood_param: $t.likelihood_param,
        }
    };
}

fn build_ekf<'a>(setup: &Setup<'a>) -> Result<BuiltEstimator<'a>, SimError> {
    let t: EkfTable = setup.documented_params()?;
    let p = shared!(t);
    let config = p.config(setup)?;
    let n = p.latency(setup)?;
    let ekf = Ekf::with_latency(config, n)?;
    Ok(BuiltEstimator::Ekf(guard(
        ekf,
        t.recovery,
        config.bearing_std,
        n,
        config.dt,
    )?))
}

fn build_ukf<'a>(setup: &Setup<'a>) -> Result<BuiltEstimator<'a>, SimError> {
    let t: UkfTable = setup.documented_params()?;
    let p = shared!(t);
    let config = p.config(setup)?;
    let sigma = UnscentedParams {
        alpha: t.alpha as f32,
        beta: t.beta as f32,
        kappa: t.kappa as f32,
    };
    Ok(BuiltEstimator::from(p.wrapped(
        setup,
        Ukf::new(config, sigma)?,
        &config,
    )?))
}

fn build_pf<'a>(setup: &Setup<'a>) -> Result<BuiltEstimator<'a>, SimError> {
    let t: ParticleTable = setup.documented_params()?;
    if t.likelihood != LikelihoodName::Gate {
        return Err(crate::error::invalid(
            alloc::format!("{}.likelihood", setup.table_path()),
            "the particle filter has its own likelihood floor (innovation_gate); only \"gate\" applies",
        ));
    }
    let p = shared!(t);
    let config = p.config(setup)?;
    let params = ParticleParams {
        resample_threshold: t.resample_threshold as f32,
        regularise: t.regularise,
        seed: setup.random_seed(),
    };
    let pf = ParticleFilter::<PARTICLES>::new(config, params)?;
    let guarded = guard(pf, p.recovery, config.bearing_std, 0, config.dt)?;
    Ok(match p.latency(setup)? {
        0 => BuiltEstimator::Particle(Box::new(guarded)),
        n => BuiltEstimator::boxed(Delayed::new(guarded, &config, n)?),
    })
}

fn build_mp_ekf<'a>(setup: &Setup<'a>) -> Result<BuiltEstimator<'a>, SimError> {
    let p: FilterParams = setup.documented_params()?;
    let config = p.config(setup)?;
    Ok(BuiltEstimator::from(p.wrapped(
        setup,
        MpEkf::new(config)?,
        &config,
    )?))
}

fn build_plkf<'a>(setup: &Setup<'a>) -> Result<BuiltEstimator<'a>, SimError> {
    let p: FilterParams = setup.documented_params()?;
    let config = p.config(setup)?;
    Ok(BuiltEstimator::from(p.wrapped(
        setup,
        Plkf::plain(config)?,
        &config,
    )?))
}

fn build_bc_plkf<'a>(setup: &Setup<'a>) -> Result<BuiltEstimator<'a>, SimError> {
    let p: FilterParams = setup.documented_params()?;
    let config = p.config(setup)?;
    Ok(BuiltEstimator::from(p.wrapped(
        setup,
        Plkf::bias_compensated(config)?,
        &config,
    )?))
}

fn build_imm<'a>(setup: &Setup<'a>) -> Result<BuiltEstimator<'a>, SimError> {
    let t: ImmTable = setup.documented_params()?;
    let p = shared!(t);
    let config = p.config(setup)?;
    let params = ImmParams {
        ct_accel_psd: t.ct_accel_psd as f32,
        turn_rate_psd: t.turn_rate_psd as f32,
        turn_rate_std: t.turn_rate_std as f32,
        switch_to_turn: t.switch_to_turn as f32,
        switch_to_straight: t.switch_to_straight as f32,
    };
    Ok(BuiltEstimator::from(p.wrapped(
        setup,
        Imm::new(config, params)?,
        &config,
    )?))
}

fn build_nh_ekf<'a>(setup: &Setup<'a>) -> Result<BuiltEstimator<'a>, SimError> {
    let t: NonholonomicTable = setup.documented_params()?;
    let non_negative = |name: &str, value: f64| {
        if value.is_finite() && value >= 0.0 {
            Ok(value as f32)
        } else {
            Err(crate::error::invalid(
                alloc::format!("{}.{name}", setup.table_path()),
                alloc::format!("must be finite and >= 0, got {value}"),
            ))
        }
    };
    // The limits default to the scenario's own target (the model-matched
    // filter knows its target's model): a nonholonomic target's speed,
    // yaw-rate and input bounds; a straight line's speed (it never turns
    // or accelerates); a circle's largest `r ω` and `ω`.
    let limits = match &setup.scenario.target {
        crate::target::TargetSpec::Nonholonomic(n) => [
            n.speed_limits[1],
            n.max_yaw_rate,
            n.accel[0].abs().max(n.accel[1].abs()),
            n.angular_accel[0].abs().max(n.angular_accel[1].abs()),
        ],
        crate::target::TargetSpec::ConstantVelocity(c) => {
            let (lo, hi) = c.speed.bounds();
            [lo.abs().max(hi.abs()), 0.0, 0.0, 0.0]
        }
        crate::target::TargetSpec::Circle(c) => {
            let (r0, r1) = c.radius.bounds();
            let (w0, w1) = c.omega.bounds();
            let (r, w) = (r0.abs().max(r1.abs()), w0.abs().max(w1.abs()));
            [r * w, w, 0.0, 0.0]
        }
        // White acceleration has no bounds: 5σ of the speed at the end
        // (the initial spread plus `q T`), a yaw rate of π/s, and 5σ of
        // one step's mean acceleration `sqrt(q / dt)`.
        crate::target::TargetSpec::WhiteNoiseAcceleration(w) => {
            let (_, hi) = w.speed.bounds();
            let horizon = setup.scenario.steps as f64 * setup.scenario.dt;
            let spread = (w.velocity_std * w.velocity_std + w.accel_psd * horizon).sqrt();
            let accel = 5.0 * (w.accel_psd / setup.scenario.dt).sqrt();
            [hi.abs() + 5.0 * spread, core::f64::consts::PI, accel, 0.0]
        }
    };
    // A zero limit (a target that never turns, say) is kept just above 0.
    let limit = |name: &str, value: Option<f64>, default: f64| match value {
        Some(v) => setup.positive(name, v),
        None => Ok((default as f32).max(1e-6)),
    };
    let params = NonholonomicParams {
        max_speed: limit("max_speed", t.max_speed, limits[0])?,
        max_yaw_rate: limit("max_yaw_rate", t.max_yaw_rate, limits[1])?,
        max_accel: limit("max_accel", t.max_accel, limits[2])?,
        max_angular_accel: limit("max_angular_accel", t.max_angular_accel, limits[3])?,
        latency_steps: {
            let n = t
                .latency_steps
                .unwrap_or(setup.scenario.sensor.latency_steps);
            if n as usize > NonholonomicEkf::MAX_LATENCY {
                return Err(crate::error::invalid(
                    alloc::format!("{}.latency_steps", setup.table_path()),
                    alloc::format!("must be at most {}, got {n}", NonholonomicEkf::MAX_LATENCY),
                ));
            }
            n
        },
        gate_patience: t.gate_patience,
        dt: setup.dt(),
        bearing_std: match t.bearing_std {
            Some(b) => setup.positive("bearing_std", b)?,
            None => {
                let (sensor, input) = (
                    setup.scenario.sensor.bearing_std,
                    setup.scenario.noise.input_std,
                );
                let floor = if setup.fuses_a_team() {
                    FUSED_TEAM_BEARING_STD
                } else {
                    f64::from(FilterConfig::DEFAULT_BEARING_STD)
                };
                (sensor * sensor + input * input).sqrt().max(floor) as f32
            }
        },
        innovation_gate: setup.positive("innovation_gate", t.innovation_gate)?,
        likelihood: likelihood(setup, t.likelihood, t.likelihood_param)?,
        initial_position: setup.initial_estimate(),
        position_std: setup.positive("position_std", t.position_std)?,
        velocity_std: setup.positive("velocity_std", t.velocity_std)?,
        yaw_rate_std: setup.positive("yaw_rate_std", t.yaw_rate_std)?,
        accel_std: setup.positive("accel_std", t.accel_std)?,
        angular_accel_std: setup.positive("angular_accel_std", t.angular_accel_std)?,
        accel_psd: non_negative("accel_psd", t.accel_psd)?,
        angular_accel_psd: non_negative("angular_accel_psd", t.angular_accel_psd)?,
        yaw_rate_psd: non_negative("yaw_rate_psd", t.yaw_rate_psd)?,
        velocity_psd: non_negative("velocity_psd", t.velocity_psd)?,
    };
    Ok(BuiltEstimator::Nonholonomic(guard(
        NonholonomicEkf::new(params)?,
        t.recovery,
        params.bearing_std,
        params.latency_steps as usize,
        params.dt,
    )?))
}

/// The nonholonomic EKF's default floor on its assumed bearing noise when
/// it fuses the bearings of a team of two or more (`central:`,
/// `distributed:`): 0.001 rad. The single agent's 0.01 rad floor guards
/// its first corrections, made while the range is still unobservable
/// (an overconfident filter then locks onto a wrong range); a fused
/// team's track starts at the triangulated point, so the filter can trust
/// an exact sensor. On three agents with exact bearings it takes the
/// estimation error from 0.014 to 0.001 m; each agent alone with 0.001
/// rad gets worse (0.160 to 0.223 m), which is why the single agent keeps
/// its floor (`docs/teams.md`).
pub const FUSED_TEAM_BEARING_STD: f64 = 0.001;

/// The extended Kalman filter.
pub static EKF: EstimatorEntry = EstimatorEntry {
    name: "ekf",
    label: "EKF (CV)",
    about: "extended Kalman filter, constant-velocity model, bearing angle",
    colour: Rgb(148, 52, 168),
    needs_weights: false,
    controller: "torok-k0",
    build: build_ekf,
};

/// The unscented Kalman filter.
pub static UKF: EstimatorEntry = EstimatorEntry {
    name: "ukf",
    label: "UKF (CV)",
    about: "unscented Kalman filter, constant-velocity model, bearing angle",
    colour: Rgb(204, 51, 128),
    needs_weights: false,
    controller: "torok-k0",
    build: build_ukf,
};

/// The regularised bootstrap particle filter, 1000 particles.
pub static PF: EstimatorEntry = EstimatorEntry {
    name: "pf",
    label: "PF (1000, CV)",
    about: "regularised SIR particle filter, 1000 particles, constant-velocity model",
    colour: Rgb(140, 100, 40),
    needs_weights: false,
    controller: "torok-k0",
    build: build_pf,
};

/// The modified-polar-coordinate EKF.
pub static MP_EKF: EstimatorEntry = EstimatorEntry {
    name: "mp-ekf",
    label: "MP-EKF (CV)",
    about: "modified-polar-coordinate EKF (Aidala & Hammel 1983), constant velocity",
    colour: Rgb(90, 60, 200),
    needs_weights: false,
    controller: "torok-k0",
    build: build_mp_ekf,
};

/// The pseudo-linear Kalman filter.
pub static PLKF: EstimatorEntry = EstimatorEntry {
    name: "plkf",
    label: "PLKF (CV)",
    about: "pseudo-linear Kalman filter, constant velocity",
    colour: Rgb(20, 150, 150),
    needs_weights: false,
    controller: "torok-k0",
    build: build_plkf,
};

/// The bias-compensated pseudo-linear Kalman filter.
pub static BC_PLKF: EstimatorEntry = EstimatorEntry {
    name: "bc-plkf",
    label: "BC-PLKF (CV)",
    about: "bias-compensated pseudo-linear Kalman filter, constant velocity",
    colour: Rgb(60, 190, 170),
    needs_weights: false,
    controller: "torok-k0",
    build: build_bc_plkf,
};

/// The IMM over constant velocity and coordinated turn.
pub static IMM: EstimatorEntry = EstimatorEntry {
    name: "imm",
    label: "IMM (CV+CT)",
    about: "interacting multiple models: constant velocity + coordinated turn EKFs",
    colour: Rgb(200, 40, 40),
    needs_weights: false,
    controller: "torok-k0",
    build: build_imm,
};

/// The model-matched EKF for the nonholonomic target.
pub static NH_EKF: EstimatorEntry = EstimatorEntry {
    name: "nh-ekf",
    label: "EKF (nonholonomic)",
    about: "model-matched EKF: speed, heading, yaw rate and both accelerations",
    colour: Rgb(230, 170, 0),
    needs_weights: false,
    controller: "torok-k0",
    build: build_nh_ekf,
};

/// Every filter entry, in table order (the `filters` group of
/// [`Registry::methods`](super::Registry::methods)).
pub static ALL: [&EstimatorEntry; 8] = [&EKF, &MP_EKF, &UKF, &PF, &PLKF, &BC_PLKF, &IMM, &NH_EKF];
