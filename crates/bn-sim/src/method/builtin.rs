//! The project's estimators and controllers, with their parameters and
//! today's defaults (the paper's settings).
//!
//! | table | field | default |
//! |---|---|---|
//! | `[estimators.deghat]` | `gain` | 12 |
//! | `[estimators.sui]` | `position_gain`, `velocity_gain` | 12, 6 |
//! | `[estimators.oracle]` | `hold_steps` | the scenario's `warmup_steps` |
//! | `[controllers.sui-t-pi]` | `integral_rate` | 50 (each step adds `ê`) |
//! | `[estimators.ekf]`, `mp-ekf`, `ukf`, `pf`, `plkf`, `bc-plkf`, `imm` | see [`super::filters`] | |
//! | `[controllers.standoff-weave]` | `amplitude_deg`, `period_s` | 20, 0.5 |
//! | `[controllers.exact-orbit-info]` | `band`, `radii`, `horizon_steps`, `accel_psd`, `bearing_std` | 1 m, 5, 5, 2, the sensor's (0.01 for an exact one) |
//! | `[controllers.enclose]` | `k_t`, `k_r`, `clearance` | the scenario's `[control]` `k_t`, `k_r` and `d_star` |
//! | `[controllers.standoff-info]` | `horizon_steps`, `candidates`, `accel_psd`, `bearing_std`, `sector_use` | 5, 5, 2, the sensor's (0.01 for an exact one), 0.8 |
//!
//! The stand-off controllers hold the scenario's `[standoff]` geometry
//! (its defaults without the table: behind the target, ±30°, ±2 m) at
//! `[control] d_star`.
//!
//! The LSTM takes its weights from [`Models::lstm`](crate::Models::lstm) and
//! its window length from them; `deghat`, `sui-p` and `torok` have no
//! parameters beyond the scenario's `[control]` gains (and `torok` its
//! `warmup_steps`).

use alloc::vec;

use bn_control::{
    DeghatController, EncloseController, ExactOrbitController, InfoSeeking,
    InformativeOrbitController, StandoffController, StandoffLaw, Steering, SuiController,
    SuiVariant, TorokController, Weave,
};
use bn_estimators::{Deghat, Sui, WindowedLstm};
use serde::{Deserialize, Serialize};

use super::built::{BuiltController, BuiltEstimator};
use super::entry::{ControllerEntry, EstimatorEntry, MethodAlias, Rgb, Setup};
use super::filters;
use crate::error::SimError;
use crate::truth::Oracle;

/// `[estimators.deghat]`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct DeghatParams {
    /// Position gain (the paper: 12).
    pub gain: f64,
}

impl Default for DeghatParams {
    fn default() -> Self {
        Self { gain: 12.0 }
    }
}

impl DeghatParams {
    /// The gain `k` of `setup`'s table, checked, in `f32`.
    pub fn gain(setup: &Setup<'_>) -> Result<f32, SimError> {
        let p: Self = setup.documented_params()?;
        setup.positive("gain", p.gain)
    }

    /// `k dt` in `f32`, as the estimator computes it at every step.
    pub fn gain_dt(setup: &Setup<'_>) -> Result<f32, SimError> {
        Ok(Self::gain(setup)? * setup.dt())
    }
}

/// `[estimators.sui]`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SuiParams {
    /// Position gain `k_p` (the paper: 12).
    pub position_gain: f64,
    /// Velocity gain `k_v` (the paper: 6).
    pub velocity_gain: f64,
}

impl Default for SuiParams {
    fn default() -> Self {
        Self {
            position_gain: 12.0,
            velocity_gain: 6.0,
        }
    }
}

/// `[estimators.oracle]`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
#[serde(default, deny_unknown_fields)]
pub struct OracleParams {
    /// Steps for which `p̂_T(0)` is held (default: the scenario's
    /// `warmup_steps`, as the LSTM's window fills).
    pub hold_steps: Option<u32>,
}

/// `[controllers.sui-t-pi]`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SuiTpiParams {
    /// The integral adds `dt · integral_rate · ê` per step (code lineage: 50).
    pub integral_rate: f64,
}

impl Default for SuiTpiParams {
    fn default() -> Self {
        Self {
            integral_rate: 50.0,
        }
    }
}

/// No parameters (an empty table is accepted, anything in it is an error).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
#[serde(default, deny_unknown_fields)]
pub struct NoParams {}

fn build_deghat<'a>(setup: &Setup<'a>) -> Result<BuiltEstimator<'a>, SimError> {
    let gain = DeghatParams::gain(setup)?;
    Ok(BuiltEstimator::from(Deghat::new(
        gain,
        setup.dt(),
        setup.initial_estimate(),
    )?))
}

fn build_sui<'a>(setup: &Setup<'a>) -> Result<BuiltEstimator<'a>, SimError> {
    let p: SuiParams = setup.documented_params()?;
    Ok(BuiltEstimator::from(Sui::new(
        setup.positive("position_gain", p.position_gain)?,
        setup.positive("velocity_gain", p.velocity_gain)?,
        setup.dt(),
        setup.initial_estimate(),
    )?))
}

fn build_oracle<'a>(setup: &Setup<'a>) -> Result<BuiltEstimator<'a>, SimError> {
    let p: OracleParams = setup.documented_params()?;
    let hold = p.hold_steps.unwrap_or(setup.scenario.warmup_steps);
    Ok(BuiltEstimator::from(Oracle::new(
        hold,
        setup.initial_estimate(),
    )?))
}

fn build_lstm<'a>(setup: &Setup<'a>) -> Result<BuiltEstimator<'a>, SimError> {
    let _: NoParams = setup.documented_params()?;
    let loaded = setup.models.check_lstm(setup.scenario)?;
    let c = &loaded.config;
    let buffer =
        vec![
            0.0f32;
            WindowedLstm::<&[f32], alloc::vec::Vec<f32>>::buffer_len(c.hidden_size, c.horizon)
        ];
    Ok(BuiltEstimator::from(WindowedLstm::new(
        loaded.model.view(),
        *c,
        buffer,
        setup.initial_estimate(),
    )?))
}

fn build_deghat_controller(setup: &Setup<'_>) -> Result<BuiltController, SimError> {
    let _: NoParams = setup.documented_params()?;
    Ok(BuiltController::from(DeghatController::new(setup.gains())?))
}

fn build_sui_t_pi(setup: &Setup<'_>) -> Result<BuiltController, SimError> {
    let p: SuiTpiParams = setup.documented_params()?;
    let rate = setup.positive("integral_rate", p.integral_rate)?;
    Ok(BuiltController::from(SuiController::new(
        setup.gains(),
        SuiVariant::TangentialPi,
        setup.dt(),
        rate,
    )?))
}

fn build_sui_p(setup: &Setup<'_>) -> Result<BuiltController, SimError> {
    let _: NoParams = setup.documented_params()?;
    // The plain law has no integral; the rate is only checked.
    let rate = SuiTpiParams::default().integral_rate as f32;
    Ok(BuiltController::from(SuiController::new(
        setup.gains(),
        SuiVariant::PlainP,
        setup.dt(),
        rate,
    )?))
}

fn build_torok_k0(setup: &Setup<'_>) -> Result<BuiltController, SimError> {
    let _: NoParams = setup.documented_params()?;
    Ok(BuiltController::from(TorokController::new(
        setup.gains(),
        0,
    )?))
}

/// `[controllers.exact-orbit]`: which direction the law steers by, and
/// the slots' gain in a team.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ExactOrbitParams {
    /// `"estimate"` (the estimate's direction, default) or `"bearing"`
    /// (the measured bearing).
    pub steer: SteerBy,
    /// In a team, the slots' gain `k_s` (1/s, `≥ 0`; 0 turns spacing
    /// off): the turn rate gains `k_s (β − β*)`, at most half the nominal
    /// rate either way. Unused by a single agent.
    pub slot_gain: f64,
}

impl Default for ExactOrbitParams {
    fn default() -> Self {
        Self {
            steer: SteerBy::Estimate,
            slot_gain: f64::from(ExactOrbitController::DEFAULT_SLOT_GAIN),
        }
    }
}

/// The choices of [`ExactOrbitParams::steer`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum SteerBy {
    /// The measured bearing.
    Bearing,
    /// The estimate's direction.
    #[default]
    Estimate,
}

fn build_exact_orbit(setup: &Setup<'_>) -> Result<BuiltController, SimError> {
    let p: ExactOrbitParams = setup.documented_params()?;
    let steer = match p.steer {
        SteerBy::Bearing => Steering::Bearing,
        SteerBy::Estimate => Steering::Estimate,
    };
    let slot_gain = setup.non_negative("slot_gain", p.slot_gain)?;
    Ok(BuiltController::from(
        ExactOrbitController::new(setup.gains(), setup.dt())?
            .steering(steer)
            .with_slot_gain(slot_gain)?,
    ))
}

/// `[controllers.standoff-weave]`: the weave's amplitude and period.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct StandoffWeaveParams {
    /// Amplitude `A` of the aimed angle's oscillation (degrees, in
    /// `(0, standoff.sector_deg]`).
    pub amplitude_deg: f64,
    /// Period `T` (s, > 0).
    pub period_s: f64,
}

impl Default for StandoffWeaveParams {
    fn default() -> Self {
        Self {
            amplitude_deg: 20.0,
            period_s: 0.5,
        }
    }
}

/// `[controllers.standoff-info]`: the information criterion's settings
/// (see [`InfoSeeking`]).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct StandoffInfoParams {
    /// Steps the criterion looks ahead, `1..=50`.
    pub horizon_steps: u32,
    /// Angular motions compared: odd, `3..=9`.
    pub candidates: u32,
    /// The criterion's target acceleration PSD (m²/s³, > 0).
    pub accel_psd: f64,
    /// The criterion's bearing noise (rad, > 0); default: the sensor's
    /// `bearing_std`, or 0.01 for an exact sensor.
    pub bearing_std: Option<f64>,
    /// The fraction of the sector the motions may use, in `(0, 1]`.
    pub sector_use: f64,
}

impl Default for StandoffInfoParams {
    fn default() -> Self {
        let d = InfoSeeking::default();
        Self {
            horizon_steps: d.horizon_steps,
            candidates: d.candidates,
            accel_psd: f64::from(d.accel_psd),
            bearing_std: None,
            sector_use: f64::from(d.sector_use),
        }
    }
}

fn build_standoff(setup: &Setup<'_>, law: StandoffLaw) -> Result<BuiltController, SimError> {
    let spec = setup.scenario.standoff.unwrap_or_default();
    spec.validate()?;
    Ok(BuiltController::boxed(StandoffController::new(
        setup.gains(),
        spec.geometry(),
        law,
        setup.dt(),
    )?))
}

fn build_standoff_pursuit(setup: &Setup<'_>) -> Result<BuiltController, SimError> {
    let _: NoParams = setup.documented_params()?;
    build_standoff(setup, StandoffLaw::Pursuit)
}

fn build_standoff_weave(setup: &Setup<'_>) -> Result<BuiltController, SimError> {
    let p: StandoffWeaveParams = setup.documented_params()?;
    let amplitude = setup.positive("amplitude_deg", p.amplitude_deg)?;
    let sector = setup.scenario.standoff.unwrap_or_default().sector_deg;
    if p.amplitude_deg > sector {
        return Err(crate::error::invalid(
            format!("{}.amplitude_deg", setup.table_path()),
            format!(
                "{} degrees is outside the sector (standoff.sector_deg = {sector})",
                p.amplitude_deg
            ),
        ));
    }
    let weave = Weave {
        amplitude: amplitude.to_radians(),
        period: setup.positive("period_s", p.period_s)?,
    };
    build_standoff(setup, StandoffLaw::Weave(weave))
}

fn build_standoff_info(setup: &Setup<'_>) -> Result<BuiltController, SimError> {
    let p: StandoffInfoParams = setup.documented_params()?;
    let bad = |field: &str, problem: String| {
        crate::error::invalid(format!("{}.{field}", setup.table_path()), problem)
    };
    criterion_counts(setup, p.horizon_steps, "candidates", p.candidates)?;
    if !(p.sector_use > 0.0 && p.sector_use <= 1.0) {
        return Err(bad(
            "sector_use",
            format!("must be in (0, 1], got {}", p.sector_use),
        ));
    }
    let bearing_std = criterion_bearing_std(setup, p.bearing_std)?;
    let info = InfoSeeking {
        horizon_steps: p.horizon_steps,
        candidates: p.candidates,
        accel_psd: setup.positive("accel_psd", p.accel_psd)?,
        bearing_std,
        sector_use: p.sector_use as f32,
    };
    build_standoff(setup, StandoffLaw::Info(info))
}

/// `[controllers.exact-orbit-info]`: the information-seeking orbit's band
/// and criterion (see [`InformativeOrbitController`]).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct OrbitInfoParams {
    /// The band `δ` (m, in `(0, d*)`): radii in `d* ± δ`.
    pub band: f64,
    /// Radii compared: odd, `3..=9`.
    pub radii: u32,
    /// Steps the criterion looks ahead, `1..=50`.
    pub horizon_steps: u32,
    /// The criterion's target acceleration PSD (m²/s³, > 0).
    pub accel_psd: f64,
    /// The criterion's bearing noise (rad, > 0); default: the sensor's
    /// `bearing_std`, or 0.01 for an exact sensor.
    pub bearing_std: Option<f64>,
}

impl Default for OrbitInfoParams {
    fn default() -> Self {
        Self {
            band: 1.0,
            radii: 5,
            horizon_steps: 5,
            accel_psd: 2.0,
            bearing_std: None,
        }
    }
}

/// Checks an information criterion's `horizon_steps` and its candidate
/// count (field `count_field`), naming the table's field.
fn criterion_counts(
    setup: &Setup<'_>,
    horizon_steps: u32,
    count_field: &str,
    count: u32,
) -> Result<(), SimError> {
    let field = |name: &str| format!("{}.{name}", setup.table_path());
    if !(1..=InfoSeeking::MAX_HORIZON).contains(&horizon_steps) {
        return Err(crate::error::invalid(
            field("horizon_steps"),
            format!(
                "must be in 1..={}, got {horizon_steps}",
                InfoSeeking::MAX_HORIZON
            ),
        ));
    }
    if !(3..=InfoSeeking::MAX_CANDIDATES).contains(&count) || count.is_multiple_of(2) {
        return Err(crate::error::invalid(
            field(count_field),
            format!(
                "must be odd, in 3..={}, got {count}",
                InfoSeeking::MAX_CANDIDATES
            ),
        ));
    }
    Ok(())
}

/// The criterion's bearing noise: the table's, else the sensor's, else 0.01.
fn criterion_bearing_std(setup: &Setup<'_>, given: Option<f64>) -> Result<f32, SimError> {
    let sensor = setup.scenario.sensor.bearing_std;
    match given {
        Some(s) => setup.positive("bearing_std", s),
        None if sensor > 0.0 => Ok(sensor as f32),
        None => Ok(0.01),
    }
}

fn build_exact_orbit_info(setup: &Setup<'_>) -> Result<BuiltController, SimError> {
    let p: OrbitInfoParams = setup.documented_params()?;
    let bad = |field: &str, problem: String| {
        crate::error::invalid(format!("{}.{field}", setup.table_path()), problem)
    };
    let d_star = setup.scenario.control.d_star;
    if !(p.band > 0.0 && p.band < d_star) {
        return Err(bad(
            "band",
            format!("must be in (0, d* = {d_star}), got {}", p.band),
        ));
    }
    criterion_counts(setup, p.horizon_steps, "radii", p.radii)?;
    Ok(BuiltController::boxed(InformativeOrbitController::new(
        setup.gains(),
        setup.dt(),
        p.band as f32,
        p.radii,
        p.horizon_steps,
        setup.positive("accel_psd", p.accel_psd)?,
        criterion_bearing_std(setup, p.bearing_std)?,
    )?))
}

/// `[controllers.enclose]`: the enclosing law's gains and clearance (see
/// [`EncloseController`]); each defaults to the scenario's `[control]`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
#[serde(default, deny_unknown_fields)]
pub struct EncloseParams {
    /// The tangential gain `k_t` (m/s, > 0): the speed about the centroid.
    /// Default: `[control] k_t`.
    pub k_t: Option<f64>,
    /// The radial gain `k_r` (1/s, > 0). Default: `[control] k_r`.
    pub k_r: Option<f64>,
    /// The clearance `d*` (m, > 0) every track keeps from the agent: the
    /// orbit's radius is `max_i ‖p̂_i − c‖ + clearance`. Default:
    /// `[control] d_star`.
    pub clearance: Option<f64>,
}

fn build_enclose(setup: &Setup<'_>) -> Result<BuiltController, SimError> {
    let p: EncloseParams = setup.documented_params()?;
    let g = setup.gains();
    let or = |field: &str, given: Option<f64>, default: f32| match given {
        Some(v) => setup.positive(field, v),
        None => Ok(default),
    };
    let gains = bn_control::Gains {
        k_t: or("k_t", p.k_t, g.k_t)?,
        k_r: or("k_r", p.k_r, g.k_r)?,
        d_star: or("clearance", p.clearance, g.d_star)?,
    };
    Ok(BuiltController::boxed(EncloseController::new(
        gains,
        setup.dt(),
    )?))
}

fn build_truth<'a>(setup: &Setup<'a>) -> Result<BuiltEstimator<'a>, SimError> {
    let _: NoParams = setup.documented_params()?;
    Ok(BuiltEstimator::from(Oracle::new(
        0,
        setup.initial_estimate(),
    )?))
}

fn build_torok(setup: &Setup<'_>) -> Result<BuiltController, SimError> {
    let _: NoParams = setup.documented_params()?;
    Ok(BuiltController::from(TorokController::new(
        setup.gains(),
        setup.scenario.warmup_steps,
    )?))
}

/// The paper's windowed LSTM estimator (Torok, Deghat, Song).
pub static LSTM: EstimatorEntry = EstimatorEntry {
    name: "lstm",
    label: "LSTM (Torok et al.)",
    about: "the paper's windowed LSTM estimator (needs weights)",
    colour: Rgb(38, 160, 77),
    needs_weights: true,
    controller: "torok",
    build: build_lstm,
};

/// Deghat, Shames, Anderson, Yu 2014: the position observer.
pub static DEGHAT: EstimatorEntry = EstimatorEntry {
    name: "deghat",
    label: "Deghat 2014",
    about: "Deghat 2014 position observer, gain `gain`",
    colour: Rgb(230, 102, 25),
    needs_weights: false,
    controller: "deghat",
    build: build_deghat,
};

/// Sui & Deghat 2024: position and velocity observer.
pub static SUI: EstimatorEntry = EstimatorEntry {
    name: "sui",
    label: "Sui 2024 (T-PI)",
    about: "Sui 2024 position and velocity observer",
    colour: Rgb(51, 115, 230),
    needs_weights: false,
    controller: "sui-t-pi",
    build: build_sui,
};

/// Ground truth, held at `p̂_T(0)` while the LSTM's window fills.
pub static ORACLE: EstimatorEntry = EstimatorEntry {
    name: "oracle",
    label: "Oracle + LSTM ctrl",
    about: "ground truth (held for `hold_steps`), the floor of a controller",
    colour: Rgb(120, 120, 120),
    needs_weights: false,
    controller: "torok",
    build: build_oracle,
};

/// Ground truth from step 0: the floor of a controller that acts from the
/// first step (`truth+exact-orbit`, `truth+torok-k0`).
pub static TRUTH: EstimatorEntry = EstimatorEntry {
    name: "truth",
    label: "Truth + exact orbit",
    about: "ground truth from step 0, the floor of the exact orbit law",
    colour: Rgb(60, 60, 60),
    needs_weights: false,
    controller: "exact-orbit",
    build: build_truth,
};

/// Deghat's variable-speed law.
pub static DEGHAT_CONTROLLER: ControllerEntry = ControllerEntry {
    name: "deghat",
    label: "Deghat ctrl",
    about: "Deghat 2014: k_r (|d|-d*) phi + k_t phi_bar; in a team, the ring law",
    spacing: true,
    build: build_deghat_controller,
};

/// Sui's law with the tangential PI correction of the code lineage.
pub static SUI_T_PI_CONTROLLER: ControllerEntry = ControllerEntry {
    name: "sui-t-pi",
    label: "Sui T-PI ctrl",
    about: "Sui 2024 with integral and tangential-speed correction",
    spacing: false,
    build: build_sui_t_pi,
};

/// Sui's plain proportional law.
pub static SUI_P_CONTROLLER: ControllerEntry = ControllerEntry {
    name: "sui-p",
    label: "Sui plain-P ctrl",
    about: "Sui 2024 plain proportional law with velocity feed-forward",
    spacing: false,
    build: build_sui_p,
};

/// The paper's law: tangential only for the first `warmup_steps`.
pub static TOROK_CONTROLLER: ControllerEntry = ControllerEntry {
    name: "torok",
    label: "LSTM ctrl",
    about: "the paper's law (tangential only while k < warmup_steps)",
    spacing: false,
    build: build_torok,
};

/// The paper's law with every term from step 0 (for estimators that have
/// an estimate from the first bearing on, such as the filters).
pub static TOROK_K0_CONTROLLER: ControllerEntry = ControllerEntry {
    name: "torok-k0",
    label: "LSTM ctrl from k=0",
    about: "the paper's law with the radial and feed-forward terms from step 0",
    spacing: false,
    build: build_torok_k0,
};

/// The discretisation-exact orbit law (bearing-nav mode).
pub static EXACT_ORBIT_CONTROLLER: ControllerEntry = ControllerEntry {
    name: "exact-orbit",
    label: "exact orbit ctrl",
    about: "the velocity that puts the agent on the paper's orbit one step ahead, from step 0; in a team, with slots",
    spacing: true,
    build: build_exact_orbit,
};

/// The information-seeking orbit: the exact orbit law at the radius in
/// `d* ± δ` that minimises the predicted position covariance.
pub static EXACT_ORBIT_INFO_CONTROLLER: ControllerEntry = ControllerEntry {
    name: "exact-orbit-info",
    label: "exact orbit, info radius",
    about: "the exact orbit law at the radius in d* +- band that minimises the predicted position covariance, chosen each step",
    spacing: false,
    build: build_exact_orbit_info,
};

/// Enclosing the group: the exact orbit law about the confirmed tracks'
/// centroid at a radius that keeps every track at least `d*` away.
pub static ENCLOSE_CONTROLLER: ControllerEntry = ControllerEntry {
    name: "enclose",
    label: "enclose ctrl",
    about: "the exact orbit law about the confirmed tracks' centroid, at R = max_i |p_i - c| + d* (every track at least d* away); without tracks, about the estimate at d*",
    spacing: false,
    build: build_enclose,
};

/// Stand-off pursuit: hold `d*` at `θ*` to the target's estimated
/// heading, the naive baseline.
pub static STANDOFF_PURSUIT_CONTROLLER: ControllerEntry = ControllerEntry {
    name: "standoff-pursuit",
    label: "stand-off pursuit",
    about: "hold d* at the [standoff] angle to the target's heading, without orbiting (the naive baseline)",
    spacing: false,
    build: build_standoff_pursuit,
};

/// Stand-off with a lateral weave inside the sector.
pub static STANDOFF_WEAVE_CONTROLLER: ControllerEntry = ControllerEntry {
    name: "standoff-weave",
    label: "stand-off weave",
    about: "stand-off pursuit of an angle weaving A sin(2 pi t / T) inside the sector",
    spacing: false,
    build: build_standoff_weave,
};

/// Stand-off steering for information.
pub static STANDOFF_INFO_CONTROLLER: ControllerEntry = ControllerEntry {
    name: "standoff-info",
    label: "stand-off info",
    about: "stand-off that picks, each step, the lateral motion inside the sector that minimises the predicted position covariance",
    spacing: false,
    build: build_standoff_info,
};

/// `sui-plain` = Sui's estimator with the plain proportional controller.
pub static SUI_PLAIN: MethodAlias = MethodAlias {
    name: "sui-plain",
    label: "Sui 2024 (plain P)",
    colour: Rgb(115, 166, 242),
    estimator: "sui",
    controller: "sui-p",
};

/// The built-in estimators, in table order.
pub static ESTIMATORS: [&EstimatorEntry; 15] = [
    &LSTM,
    &DEGHAT,
    &SUI,
    &ORACLE,
    &TRUTH,
    filters::ALL[0],
    filters::ALL[1],
    filters::ALL[2],
    filters::ALL[3],
    filters::ALL[4],
    filters::ALL[5],
    filters::ALL[6],
    filters::ALL[7],
    &super::tracker::GNN_EKF,
    &super::tracker::JPDA_EKF,
];
/// The built-in controllers.
pub static CONTROLLERS: [&ControllerEntry; 11] = [
    &TOROK_CONTROLLER,
    &EXACT_ORBIT_CONTROLLER,
    &TOROK_K0_CONTROLLER,
    &DEGHAT_CONTROLLER,
    &SUI_T_PI_CONTROLLER,
    &SUI_P_CONTROLLER,
    &STANDOFF_PURSUIT_CONTROLLER,
    &STANDOFF_WEAVE_CONTROLLER,
    &STANDOFF_INFO_CONTROLLER,
    &EXACT_ORBIT_INFO_CONTROLLER,
    &ENCLOSE_CONTROLLER,
];
/// `bearing-nav`: the project's own method, the model-matched
/// nonholonomic EKF with the discretisation-exact orbit law (see
/// `docs/bearing-nav-mode.md` for how the pair was chosen).
pub static BEARING_NAV: MethodAlias = MethodAlias {
    name: "bearing-nav",
    label: "bearing-nav",
    colour: Rgb(0, 0, 0),
    estimator: "nh-ekf",
    controller: "exact-orbit",
};

/// The built-in named pairs.
pub static ALIASES: [&MethodAlias; 2] = [&SUI_PLAIN, &BEARING_NAV];
