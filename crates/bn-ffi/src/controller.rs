//! Controllers: the discretisation-exact orbit law (bearing-nav's) and
//! Deghat 2014's law.

use bn_control::{
    ControlInput, Controller, DeghatController, ExactOrbitController, Gains, Steering,
};
use bn_estimators::math::is_finite;

use crate::guard;
use crate::handle::{self, Family, read, slot_size};
use crate::status::bn_status;
use crate::types::{bn_estimate, bn_vec2};

/// The discretisation-exact orbit law (`[controllers.exact-orbit]`).
pub const BN_CONTROLLER_EXACT_ORBIT: u32 = 1;
/// Deghat 2014's law `k_r (‖d̂‖ − d*) φ + k_t φ̄` (`[controllers.deghat]`).
pub const BN_CONTROLLER_DEGHAT: u32 = 2;

/// `bn_exact_orbit_config.steer`: steer by the estimate's direction
/// `d̂ / ‖d̂‖` (the default), falling back to the bearing where `d̂` is zero.
/// A missing (NaN) bearing is then no problem.
pub const BN_STEER_ESTIMATE: u32 = 0;
/// `bn_exact_orbit_config.steer`: steer by the measured bearing.
pub const BN_STEER_BEARING: u32 = 1;

/// A controller handle (opaque), in memory the caller provided.
pub struct bn_controller {
    _private: [u8; 0],
}

/// The circumnavigation gains.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct bn_gains {
    /// Tangential gain `k_t` (m/s): the orbit speed. Default 60.
    pub k_t: f32,
    /// Radial gain `k_r` (1/s). Default 10.
    pub k_r: f32,
    /// Desired orbit radius `d*` (m). Default 10.
    pub d_star: f32,
}

/// The exact orbit law's parameters.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct bn_exact_orbit_config {
    /// The gains. Default the paper's (60, 10, 10).
    pub gains: bn_gains,
    /// Control period (s). Default 0.02.
    pub dt: f32,
    /// `BN_STEER_ESTIMATE` (default) or `BN_STEER_BEARING`.
    pub steer: u32,
}

impl From<bn_gains> for Gains {
    fn from(g: bn_gains) -> Self {
        Gains {
            k_t: g.k_t,
            k_r: g.k_r,
            d_star: g.d_star,
        }
    }
}

/// The paper's gains: `k_t = 60`, `k_r = 10`, `d* = 10`.
#[unsafe(no_mangle)]
pub extern "C" fn bn_gains_default() -> bn_gains {
    let g = Gains::PAPER;
    bn_gains {
        k_t: g.k_t,
        k_r: g.k_r,
        d_star: g.d_star,
    }
}

/// The exact orbit law's defaults (see each field).
#[unsafe(no_mangle)]
pub extern "C" fn bn_exact_orbit_config_default() -> bn_exact_orbit_config {
    bn_exact_orbit_config {
        gains: bn_gains_default(),
        dt: 0.02,
        steer: BN_STEER_ESTIMATE,
    }
}

/// Builds the exact orbit law of `c` (shared with the bearing-nav method).
pub(crate) fn exact_orbit(c: &bn_exact_orbit_config) -> Result<ExactOrbitController, bn_status> {
    let steer = match c.steer {
        BN_STEER_ESTIMATE => Steering::Estimate,
        BN_STEER_BEARING => Steering::Bearing,
        _ => return Err(bn_status::BN_ERR_BAD_PARAMETER),
    };
    Ok(ExactOrbitController::new(c.gains.into(), c.dt)?.steering(steer))
}

/// The bytes of memory (aligned to `BN_ALIGN`) a controller of kind `kind`
/// (`BN_CONTROLLER_*`) needs; 0 for an unknown kind.
#[unsafe(no_mangle)]
pub extern "C" fn bn_controller_size(kind: u32) -> usize {
    match kind {
        BN_CONTROLLER_EXACT_ORBIT => slot_size::<ExactOrbitController>(),
        BN_CONTROLLER_DEGHAT => slot_size::<DeghatController>(),
        _ => 0,
    }
}

/// Initialises the exact orbit law in `mem` (`size` bytes, at least
/// `bn_controller_size(BN_CONTROLLER_EXACT_ORBIT)`, aligned to `BN_ALIGN`)
/// and writes its handle to `*out` (null on an error).
///
/// # Safety
/// `mem` must be valid for `size` writable bytes and stay valid, and not be
/// used otherwise, while the handle is used; `config` and `out` must be null
/// or valid for one read and one write.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn bn_exact_orbit_init(
    mem: *mut u8,
    size: usize,
    config: *const bn_exact_orbit_config,
    out: *mut *mut bn_controller,
) -> bn_status {
    // SAFETY: the caller's contract is `handle::init`'s and `read`'s.
    unsafe {
        handle::init(
            mem,
            size,
            out,
            Family::Controller,
            BN_CONTROLLER_EXACT_ORBIT,
            || exact_orbit(&read(config)?),
        )
    }
}

/// Initialises Deghat 2014's law with the gains `*gains`; as
/// [`bn_exact_orbit_init`].
///
/// # Safety
/// As [`bn_exact_orbit_init`].
#[unsafe(no_mangle)]
pub unsafe extern "C" fn bn_deghat_controller_init(
    mem: *mut u8,
    size: usize,
    gains: *const bn_gains,
    out: *mut *mut bn_controller,
) -> bn_status {
    // SAFETY: the caller's contract is `handle::init`'s and `read`'s.
    unsafe {
        handle::init(
            mem,
            size,
            out,
            Family::Controller,
            BN_CONTROLLER_DEGHAT,
            || Ok(DeghatController::new(read(gains)?.into())?),
        )
    }
}

/// Runs `f` on the controller behind `handle`.
///
/// # Safety
/// `handle` null, or a pointer to readable memory (a handle made by an
/// `*_init` function, which nothing else uses during the call).
unsafe fn with_controller<R>(
    handle: *mut bn_controller,
    f: impl FnOnce(&mut dyn Controller) -> R,
) -> Result<R, bn_status> {
    let h = handle.cast::<u8>();
    // SAFETY: per the contract.
    let kind = unsafe { handle::kind_of(h, Family::Controller)? };
    // SAFETY (each arm): the header says which type `init` placed.
    unsafe {
        Ok(match kind {
            BN_CONTROLLER_EXACT_ORBIT => f(handle::value_mut::<ExactOrbitController>(h)),
            BN_CONTROLLER_DEGHAT => f(handle::value_mut::<DeghatController>(h)),
            _ => return Err(bn_status::BN_ERR_BAD_HANDLE),
        })
    }
}

/// The command for step `step` from the input, checked: a non-finite
/// estimate is `BN_ERR_NON_FINITE_INPUT`; a non-finite command is
/// `BN_ERR_NON_FINITE_INPUT` where the bearing was not finite (a law that
/// steers by it) and `BN_ERR_STEP_FAILED` otherwise (an overflow).
pub(crate) fn control(
    law: &mut dyn Controller,
    input: &ControlInput,
) -> Result<bn_vec2, bn_status> {
    if !input.estimate.is_finite() {
        return Err(bn_status::BN_ERR_NON_FINITE_INPUT);
    }
    let u = law.control(input);
    if is_finite(&u) {
        Ok(u.into())
    } else if !is_finite(&input.bearing) {
        Err(bn_status::BN_ERR_NON_FINITE_INPUT)
    } else {
        Err(bn_status::BN_ERR_STEP_FAILED)
    }
}

/// Writes to `*velocity` the velocity command `u(k)` (m/s) of the
/// controller `controller` for step `step` (0 at the first), the bearing
/// `bearing` measured at that step and the estimate `*estimate` that
/// applies at it (NaN on an error). A non-finite estimate gives
/// `BN_ERR_NON_FINITE_INPUT`; so does a non-finite bearing for a law that
/// steers by it (it is fine for the exact orbit law steering by the
/// estimate, the default). `velocity` must not overlap `estimate` or the
/// handle's memory.
///
/// # Safety
/// `controller` must be null or a handle from an `*_init` function whose
/// memory is still valid, used by no other thread during the call;
/// `estimate` and `velocity` null or valid for one read and one write.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn bn_controller_step(
    controller: *mut bn_controller,
    step: u32,
    bearing: bn_vec2,
    estimate: *const bn_estimate,
    velocity: *mut bn_vec2,
) -> bn_status {
    guard::status(|| {
        if velocity.is_null() {
            return Err(bn_status::BN_ERR_NULL_POINTER);
        }
        // SAFETY: non-null, valid for a write per the contract.
        unsafe { velocity.write(bn_vec2::NAN) };
        // SAFETY: per the contract.
        let e = unsafe { read(estimate)? };
        let input = ControlInput {
            step,
            bearing: bearing.into(),
            estimate: (&e).into(),
        };
        // SAFETY: per the contract.
        let u = unsafe { with_controller(controller, |law| control(law, &input))? }?;
        // SAFETY: as above.
        unsafe { velocity.write(u) };
        Ok(())
    })
}

/// Returns the controller to its state just after `*_init`.
///
/// # Safety
/// As [`bn_controller_step`]'s `controller`.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn bn_controller_reset(controller: *mut bn_controller) -> bn_status {
    // SAFETY: per the contract.
    guard::status(|| unsafe { with_controller(controller, |c| c.reset()) })
}
