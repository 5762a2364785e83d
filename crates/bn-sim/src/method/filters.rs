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
//!
//! `[estimators.ukf]` adds `alpha`, `beta`, `kappa` (0.5, 2, −1: Stone
//! Soup's); `[estimators.pf]` adds `resample_threshold` (0.5) and
//! `regularise` (true). The particle filter has 1000 particles and draws
//! from the trial's own stream ([`Setup::random_seed`]).
//!
//! Each filter is paired with `torok-k0`: the paper's LSTM-method law with
//! every term from step 0, since a filter has an estimate from the first
//! bearing on.

use alloc::boxed::Box;

use bn_estimators::filter::{
    Ekf, FilterConfig, ParticleFilter, ParticleParams, Ukf, UnscentedParams,
};
use serde::{Deserialize, Serialize};

use super::built::BuiltEstimator;
use super::registry::{EstimatorEntry, Rgb, Setup};
use crate::error::SimError;

/// The particle count of the `pf` entry.
pub const PARTICLES: usize = 1000;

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
}

impl Default for FilterParams {
    fn default() -> Self {
        Self {
            accel_psd: f64::from(FilterConfig::DEFAULT_ACCEL_PSD),
            bearing_std: f64::from(FilterConfig::DEFAULT_BEARING_STD),
            position_std: f64::from(FilterConfig::DEFAULT_POSITION_STD),
            velocity_std: f64::from(FilterConfig::DEFAULT_VELOCITY_STD),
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
        })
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
            resample_threshold: f64::from(p.resample_threshold),
            regularise: p.regularise,
        }
    }
}

fn shared(accel_psd: f64, bearing_std: f64, position_std: f64, velocity_std: f64) -> FilterParams {
    FilterParams {
        accel_psd,
        bearing_std,
        position_std,
        velocity_std,
    }
}

fn build_ekf<'a>(setup: &Setup<'a>) -> Result<BuiltEstimator<'a>, SimError> {
    let p: FilterParams = setup.params()?;
    Ok(BuiltEstimator::from(Ekf::new(p.config(setup)?)?))
}

fn build_ukf<'a>(setup: &Setup<'a>) -> Result<BuiltEstimator<'a>, SimError> {
    let t: UkfTable = setup.params()?;
    let config =
        shared(t.accel_psd, t.bearing_std, t.position_std, t.velocity_std).config(setup)?;
    let sigma = UnscentedParams {
        alpha: t.alpha as f32,
        beta: t.beta as f32,
        kappa: t.kappa as f32,
    };
    Ok(BuiltEstimator::from(Ukf::new(config, sigma)?))
}

fn build_pf<'a>(setup: &Setup<'a>) -> Result<BuiltEstimator<'a>, SimError> {
    let t: ParticleTable = setup.params()?;
    let config =
        shared(t.accel_psd, t.bearing_std, t.position_std, t.velocity_std).config(setup)?;
    let params = ParticleParams {
        resample_threshold: t.resample_threshold as f32,
        regularise: t.regularise,
        seed: setup.random_seed(),
    };
    let pf = Box::new(ParticleFilter::<PARTICLES>::new(config, params)?);
    Ok(BuiltEstimator::from(pf))
}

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
