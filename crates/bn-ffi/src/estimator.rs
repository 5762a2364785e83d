//! Estimators: Deghat 2014, Sui 2024, the constant-velocity EKF, the
//! model-matched nonholonomic EKF (bearing-nav's) and, in [`crate::lstm`],
//! the paper's LSTM.

use bn_estimators::filter::{Ekf, FilterConfig, NonholonomicEkf, NonholonomicParams};
use bn_estimators::{Deghat, Estimator, Sui};

use crate::guard;
use crate::handle::{self, Family, read, slot_size};
use crate::lstm::LstmSlot;
use crate::status::bn_status;
use crate::types::{bn_estimate, bn_observation, bn_vec2};

/// Deghat 2014's position observer (`[estimators.deghat]`).
pub const BN_ESTIMATOR_DEGHAT: u32 = 1;
/// Sui 2024's position and velocity observer (`[estimators.sui]`).
pub const BN_ESTIMATOR_SUI: u32 = 2;
/// The extended Kalman filter, constant-velocity model (`[estimators.ekf]`).
pub const BN_ESTIMATOR_EKF: u32 = 3;
/// The model-matched nonholonomic EKF, bearing-nav's estimator
/// (`[estimators.nh-ekf]`).
pub const BN_ESTIMATOR_NH_EKF: u32 = 4;
/// The paper's windowed LSTM: its size depends on the weights, see
/// `bn_lstm_size`.
pub const BN_ESTIMATOR_LSTM: u32 = 5;

/// An estimator handle (opaque), in memory the caller provided.
pub struct bn_estimator {
    _private: [u8; 0],
}

/// Deghat 2014's parameters.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct bn_deghat_config {
    /// Control period (s). Default 0.02.
    pub dt: f32,
    /// Observer gain. Default 12.
    pub gain: f32,
    /// Initial target position estimate `p̂_T(0)` (m). Default (0, 0).
    pub initial_position: bn_vec2,
}

/// Sui 2024's parameters.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct bn_sui_config {
    /// Control period (s). Default 0.02.
    pub dt: f32,
    /// Position gain `k_p`. Default 12.
    pub position_gain: f32,
    /// Velocity gain `k_v`. Default 6.
    pub velocity_gain: f32,
    /// Initial target position estimate `p̂_T(0)` (m); `v̂_T(0) = 0`.
    /// Default (0, 0).
    pub initial_position: bn_vec2,
}

/// The constant-velocity EKF's parameters.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct bn_ekf_config {
    /// Control period (s). Default 0.02.
    pub dt: f32,
    /// White-acceleration density of the target model (m²/s³). Default 10.
    pub accel_psd: f32,
    /// Bearing noise standard deviation (rad). Default 0.01.
    pub bearing_std: f32,
    /// Prior target position (m). Default (0, 0).
    pub initial_position: bn_vec2,
    /// Prior target velocity (m/s). Default (0, 0).
    pub initial_velocity: bn_vec2,
    /// Prior spread of each position component (m). Default 5.
    pub position_std: f32,
    /// Prior spread of each velocity component (m/s). Default 5.
    pub velocity_std: f32,
    /// Outlier gate on the normalised innovation squared. Default 30.
    pub innovation_gate: f32,
    /// Steps by which each bearing arrives late (0 to 31). Default 0.
    pub latency_steps: u32,
}

/// The nonholonomic EKF's parameters (see `NonholonomicParams` in
/// `bn-estimators` for each one's meaning). The defaults are the library's
/// plain defaults; bearing-nav's `nh-ekf` method in the simulator takes
/// the limits and the bearing noise from its scenario instead.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct bn_nh_ekf_config {
    /// Control period (s). Default 0.02.
    pub dt: f32,
    /// Bearing noise standard deviation (rad). Default 0.01.
    pub bearing_std: f32,
    /// Outlier gate on the normalised innovation squared. Default 30.
    pub innovation_gate: f32,
    /// Prior target position (m). Default (0, 0).
    pub initial_position: bn_vec2,
    /// Prior position spread (m). Default 5.
    pub position_std: f32,
    /// Prior velocity spread (m/s). Default 5.
    pub velocity_std: f32,
    /// Prior yaw-rate spread (rad/s). Default 0.5.
    pub yaw_rate_std: f32,
    /// Prior linear-acceleration spread (m/s²). Default 3.
    pub accel_std: f32,
    /// Prior angular-acceleration spread (rad/s²). Default 1.
    pub angular_accel_std: f32,
    /// Random-walk density of the linear acceleration (m²/s⁵). Default 5.6.
    pub accel_psd: f32,
    /// Random-walk density of the angular acceleration (rad²/s⁵). Default 0.55.
    pub angular_accel_psd: f32,
    /// White-noise density on the yaw rate (rad²/s³). Default 0.7.
    pub yaw_rate_psd: f32,
    /// White-acceleration density of the `[p, v]` block (m²/s³). Default 1.
    pub velocity_psd: f32,
    /// The target's largest speed (m/s). Default 20.
    pub max_speed: f32,
    /// The target's largest yaw rate (rad/s). Default π/2.
    pub max_yaw_rate: f32,
    /// The target's largest linear acceleration (m/s²). Default 5.
    pub max_accel: f32,
    /// The target's largest angular acceleration (rad/s²). Default π/2.
    pub max_angular_accel: f32,
    /// Steps by which each bearing arrives late (0 to 31). Default 0.
    pub latency_steps: u32,
    /// Consecutive gated bearings after which the track re-initialises
    /// (0: never). Default 10.
    pub gate_patience: u32,
}

/// The period of every default configuration (s): the paper's 50 Hz.
const DT: f32 = 0.02;

/// Deghat 2014's defaults (see each field).
#[unsafe(no_mangle)]
pub extern "C" fn bn_deghat_config_default() -> bn_deghat_config {
    bn_deghat_config {
        dt: DT,
        gain: 12.0,
        initial_position: bn_vec2::default(),
    }
}

/// Sui 2024's defaults (see each field).
#[unsafe(no_mangle)]
pub extern "C" fn bn_sui_config_default() -> bn_sui_config {
    bn_sui_config {
        dt: DT,
        position_gain: 12.0,
        velocity_gain: 6.0,
        initial_position: bn_vec2::default(),
    }
}

/// The EKF's defaults (see each field).
#[unsafe(no_mangle)]
pub extern "C" fn bn_ekf_config_default() -> bn_ekf_config {
    let c = FilterConfig::new(DT, bn_estimators::math::Vec2::zeros());
    bn_ekf_config {
        dt: c.dt,
        accel_psd: c.accel_psd,
        bearing_std: c.bearing_std,
        initial_position: c.initial_position.into(),
        initial_velocity: c.initial_velocity.into(),
        position_std: c.position_std,
        velocity_std: c.velocity_std,
        innovation_gate: c.innovation_gate,
        latency_steps: 0,
    }
}

/// The nonholonomic EKF's defaults (see each field).
#[unsafe(no_mangle)]
pub extern "C" fn bn_nh_ekf_config_default() -> bn_nh_ekf_config {
    let p = NonholonomicParams::new(DT, bn_estimators::math::Vec2::zeros());
    bn_nh_ekf_config {
        dt: p.dt,
        bearing_std: p.bearing_std,
        innovation_gate: p.innovation_gate,
        initial_position: p.initial_position.into(),
        position_std: p.position_std,
        velocity_std: p.velocity_std,
        yaw_rate_std: p.yaw_rate_std,
        accel_std: p.accel_std,
        angular_accel_std: p.angular_accel_std,
        accel_psd: p.accel_psd,
        angular_accel_psd: p.angular_accel_psd,
        yaw_rate_psd: p.yaw_rate_psd,
        velocity_psd: p.velocity_psd,
        max_speed: p.max_speed,
        max_yaw_rate: p.max_yaw_rate,
        max_accel: p.max_accel,
        max_angular_accel: p.max_angular_accel,
        latency_steps: p.latency_steps,
        gate_patience: p.gate_patience,
    }
}

impl From<&bn_ekf_config> for FilterConfig {
    fn from(c: &bn_ekf_config) -> Self {
        FilterConfig {
            dt: c.dt,
            accel_psd: c.accel_psd,
            bearing_std: c.bearing_std,
            initial_position: c.initial_position.into(),
            initial_velocity: c.initial_velocity.into(),
            position_std: c.position_std,
            velocity_std: c.velocity_std,
            innovation_gate: c.innovation_gate,
            // The C ABI offers the hard gate only (no heavy-tailed
            // likelihood yet).
            likelihood: bn_estimators::filter::BearingLikelihood::Gated,
        }
    }
}

impl From<&bn_nh_ekf_config> for NonholonomicParams {
    fn from(c: &bn_nh_ekf_config) -> Self {
        NonholonomicParams {
            dt: c.dt,
            bearing_std: c.bearing_std,
            innovation_gate: c.innovation_gate,
            initial_position: c.initial_position.into(),
            position_std: c.position_std,
            velocity_std: c.velocity_std,
            yaw_rate_std: c.yaw_rate_std,
            accel_std: c.accel_std,
            angular_accel_std: c.angular_accel_std,
            accel_psd: c.accel_psd,
            angular_accel_psd: c.angular_accel_psd,
            yaw_rate_psd: c.yaw_rate_psd,
            velocity_psd: c.velocity_psd,
            max_speed: c.max_speed,
            max_yaw_rate: c.max_yaw_rate,
            max_accel: c.max_accel,
            max_angular_accel: c.max_angular_accel,
            latency_steps: c.latency_steps,
            gate_patience: c.gate_patience,
            likelihood: bn_estimators::filter::BearingLikelihood::Gated,
        }
    }
}

/// Builds the nonholonomic EKF of `c` (shared with the bearing-nav method).
pub(crate) fn nh_ekf(c: &bn_nh_ekf_config) -> Result<NonholonomicEkf, bn_status> {
    Ok(NonholonomicEkf::new(c.into())?)
}

/// The bytes of memory (aligned to `BN_ALIGN`) an estimator of kind `kind`
/// (`BN_ESTIMATOR_*`) needs; 0 for an unknown kind and for
/// `BN_ESTIMATOR_LSTM`, whose size depends on its weights (`bn_lstm_size`).
#[unsafe(no_mangle)]
pub extern "C" fn bn_estimator_size(kind: u32) -> usize {
    match kind {
        BN_ESTIMATOR_DEGHAT => slot_size::<Deghat>(),
        BN_ESTIMATOR_SUI => slot_size::<Sui>(),
        BN_ESTIMATOR_EKF => slot_size::<Ekf>(),
        BN_ESTIMATOR_NH_EKF => slot_size::<NonholonomicEkf>(),
        _ => 0,
    }
}

/// Initialises a Deghat 2014 observer in `mem` (`size` bytes, at least
/// `bn_estimator_size(BN_ESTIMATOR_DEGHAT)`, aligned to `BN_ALIGN`) and
/// writes its handle to `*out` (null on an error).
///
/// # Safety
/// `mem` must be valid for `size` writable bytes and stay valid, and not be
/// used otherwise, while the handle is used; `config` and `out` must be null
/// or valid for one read and one write.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn bn_deghat_init(
    mem: *mut u8,
    size: usize,
    config: *const bn_deghat_config,
    out: *mut *mut bn_estimator,
) -> bn_status {
    // SAFETY: the caller's contract is `handle::init`'s and `read`'s.
    unsafe {
        handle::init(
            mem,
            size,
            out,
            Family::Estimator,
            BN_ESTIMATOR_DEGHAT,
            || {
                let c = read(config)?;
                Ok(Deghat::new(c.gain, c.dt, c.initial_position.into())?)
            },
        )
    }
}

/// Initialises a Sui 2024 observer; as [`bn_deghat_init`].
///
/// # Safety
/// As [`bn_deghat_init`].
#[unsafe(no_mangle)]
pub unsafe extern "C" fn bn_sui_init(
    mem: *mut u8,
    size: usize,
    config: *const bn_sui_config,
    out: *mut *mut bn_estimator,
) -> bn_status {
    // SAFETY: the caller's contract is `handle::init`'s and `read`'s.
    unsafe {
        handle::init(mem, size, out, Family::Estimator, BN_ESTIMATOR_SUI, || {
            let c = read(config)?;
            Ok(Sui::new(
                c.position_gain,
                c.velocity_gain,
                c.dt,
                c.initial_position.into(),
            )?)
        })
    }
}

/// Initialises the constant-velocity EKF; as [`bn_deghat_init`].
///
/// # Safety
/// As [`bn_deghat_init`].
#[unsafe(no_mangle)]
pub unsafe extern "C" fn bn_ekf_init(
    mem: *mut u8,
    size: usize,
    config: *const bn_ekf_config,
    out: *mut *mut bn_estimator,
) -> bn_status {
    // SAFETY: the caller's contract is `handle::init`'s and `read`'s.
    unsafe {
        handle::init(mem, size, out, Family::Estimator, BN_ESTIMATOR_EKF, || {
            let c = read(config)?;
            let latency =
                usize::try_from(c.latency_steps).map_err(|_| bn_status::BN_ERR_BAD_PARAMETER)?;
            Ok(Ekf::with_latency((&c).into(), latency)?)
        })
    }
}

/// Initialises the nonholonomic EKF (bearing-nav's estimator); as
/// [`bn_deghat_init`].
///
/// # Safety
/// As [`bn_deghat_init`].
#[unsafe(no_mangle)]
pub unsafe extern "C" fn bn_nh_ekf_init(
    mem: *mut u8,
    size: usize,
    config: *const bn_nh_ekf_config,
    out: *mut *mut bn_estimator,
) -> bn_status {
    // SAFETY: the caller's contract is `handle::init`'s and `read`'s.
    unsafe {
        handle::init(
            mem,
            size,
            out,
            Family::Estimator,
            BN_ESTIMATOR_NH_EKF,
            || nh_ekf(&read(config)?),
        )
    }
}

/// Runs `f` on the estimator behind `handle`.
///
/// # Safety
/// `handle` null, or a pointer to readable memory (a handle made by an
/// `*_init` function, which nothing else uses during the call).
unsafe fn with_estimator<R>(
    handle: *mut bn_estimator,
    f: impl FnOnce(&mut dyn Estimator) -> R,
) -> Result<R, bn_status> {
    let h = handle.cast::<u8>();
    // SAFETY: per the contract.
    let kind = unsafe { handle::kind_of(h, Family::Estimator)? };
    // SAFETY (each arm): the header says the slot holds that kind's type,
    // as `init` (or `bn_lstm_init`) placed it.
    unsafe {
        Ok(match kind {
            BN_ESTIMATOR_DEGHAT => f(handle::value_mut::<Deghat>(h)),
            BN_ESTIMATOR_SUI => f(handle::value_mut::<Sui>(h)),
            BN_ESTIMATOR_EKF => f(handle::value_mut::<Ekf>(h)),
            BN_ESTIMATOR_NH_EKF => f(handle::value_mut::<NonholonomicEkf>(h)),
            BN_ESTIMATOR_LSTM => f(&mut handle::value_mut::<LstmSlot>(h).estimator),
            _ => return Err(bn_status::BN_ERR_BAD_HANDLE),
        })
    }
}

/// Steps the estimator `estimator` with the observation `*observation` of
/// this step and writes the estimate that applies at this step to
/// `*estimate` (all NaN on an error). A non-finite bearing means "no
/// measurement": the estimator predicts (`BN_OK`). A non-finite agent
/// position gives `BN_ERR_NON_FINITE_INPUT`; the estimator carries on at the
/// next finite one.
///
/// # Safety
/// `estimator` must be null or a handle from an `*_init` function whose
/// memory is still valid, used by no other thread during the call;
/// `observation` and `estimate` null or valid for one read and one
/// (aligned) write; `estimate` must not overlap the handle's memory.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn bn_estimator_step(
    estimator: *mut bn_estimator,
    observation: *const bn_observation,
    estimate: *mut bn_estimate,
) -> bn_status {
    guard::status(|| {
        if estimate.is_null() {
            return Err(bn_status::BN_ERR_NULL_POINTER);
        }
        // SAFETY: non-null, valid for a write per the contract.
        unsafe { estimate.write(bn_estimate::UNAVAILABLE) };
        // SAFETY: per the contract.
        let obs = unsafe { read(observation)? };
        let obs = (&obs).into();
        // SAFETY: per the contract.
        let result = unsafe { with_estimator(estimator, |e| e.step(&obs))? };
        let e = result?;
        // SAFETY: as above.
        unsafe { estimate.write((&e).into()) };
        Ok(())
    })
}

/// Returns the estimator to its state just after `*_init`.
///
/// # Safety
/// As [`bn_estimator_step`]'s `estimator`.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn bn_estimator_reset(estimator: *mut bn_estimator) -> bn_status {
    // SAFETY: per the contract.
    guard::status(|| unsafe { with_estimator(estimator, |e| e.reset()) })
}

/// The kind (`BN_ESTIMATOR_*`) of the estimator `estimator`, written to
/// `*kind`.
///
/// # Safety
/// As [`bn_estimator_step`]'s `estimator`; `kind` null or valid for one
/// write.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn bn_estimator_kind(
    estimator: *const bn_estimator,
    kind: *mut u32,
) -> bn_status {
    guard::status(|| {
        if kind.is_null() {
            return Err(bn_status::BN_ERR_NULL_POINTER);
        }
        // SAFETY: non-null, valid for a write per the contract.
        unsafe { kind.write(0) };
        // SAFETY: per the contract.
        let k = unsafe { handle::kind_of(estimator.cast(), Family::Estimator)? };
        // SAFETY: non-null, valid for a write per the contract.
        unsafe { kind.write(k) };
        Ok(())
    })
}
