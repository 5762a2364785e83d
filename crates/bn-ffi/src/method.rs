//! Methods: an estimator and a controller stepped together. `bearing-nav`
//! is the nonholonomic EKF with the exact orbit law.

use bn_control::{ControlInput, Controller, ExactOrbitController};
use bn_estimators::filter::NonholonomicEkf;
use bn_estimators::{Estimate, Estimator};

use crate::controller::{bn_exact_orbit_config, control, exact_orbit};
use crate::estimator::{bn_nh_ekf_config, nh_ekf};
use crate::guard;
use crate::handle::{self, Family, read, slot_size};
use crate::status::bn_status;
use crate::types::{bn_estimate, bn_observation, bn_vec2};

/// bearing-nav: the model-matched nonholonomic EKF with the discretisation-
/// exact orbit law.
pub const BN_METHOD_BEARING_NAV: u32 = 1;

/// A method handle (opaque), in memory the caller provided.
pub struct bn_method {
    _private: [u8; 0],
}

/// The bearing-nav pair.
struct BearingNav {
    estimator: NonholonomicEkf,
    controller: ExactOrbitController,
}

/// The bytes of memory (aligned to `BN_ALIGN`) a method of kind `kind`
/// (`BN_METHOD_*`) needs; 0 for an unknown kind.
#[unsafe(no_mangle)]
pub extern "C" fn bn_method_size(kind: u32) -> usize {
    match kind {
        BN_METHOD_BEARING_NAV => slot_size::<BearingNav>(),
        _ => 0,
    }
}

/// Initialises bearing-nav (the nonholonomic EKF of `*estimator`, the exact
/// orbit law of `*controller`) in `mem` (`size` bytes, at least
/// `bn_method_size(BN_METHOD_BEARING_NAV)`, aligned to `BN_ALIGN`) and
/// writes its handle to `*out` (null on an error). The two periods must be
/// equal.
///
/// # Safety
/// `mem` must be valid for `size` writable bytes and stay valid, and not be
/// used otherwise, while the handle is used; `estimator`, `controller` and
/// `out` must be null or valid for one read, one read and one write.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn bn_bearing_nav_init(
    mem: *mut u8,
    size: usize,
    estimator: *const bn_nh_ekf_config,
    controller: *const bn_exact_orbit_config,
    out: *mut *mut bn_method,
) -> bn_status {
    // SAFETY: per the contract (`handle::init`'s and `read`'s).
    unsafe {
        handle::init(
            mem,
            size,
            out,
            Family::Method,
            BN_METHOD_BEARING_NAV,
            || {
                let (e, c) = (read(estimator)?, read(controller)?);
                if e.dt.to_bits() != c.dt.to_bits() {
                    return Err(bn_status::BN_ERR_BAD_PARAMETER);
                }
                Ok(BearingNav {
                    estimator: nh_ekf(&e)?,
                    controller: exact_orbit(&c)?,
                })
            },
        )
    }
}

/// The bearing-nav pair behind `handle`.
///
/// # Safety
/// `handle` null, or a pointer to readable memory (a handle made by an
/// `*_init` function, which nothing else uses for `'a`).
unsafe fn bearing_nav<'a>(handle: *mut bn_method) -> Result<&'a mut BearingNav, bn_status> {
    let h = handle.cast::<u8>();
    // SAFETY: per the contract.
    match unsafe { handle::kind_of(h, Family::Method)? } {
        // SAFETY: the header says `bn_bearing_nav_init` placed it.
        BN_METHOD_BEARING_NAV => Ok(unsafe { handle::value_mut::<BearingNav>(h) }),
        _ => Err(bn_status::BN_ERR_BAD_HANDLE),
    }
}

/// One step of the method `method`: the estimator takes the observation
/// `*observation` of step `step` (0 at the first), the controller turns the
/// estimate into the command. Writes the estimate to `*estimate` and the
/// velocity command `u(k)` (m/s) to `*velocity` (NaN on an error; an
/// estimator error leaves both NaN, a controller error only the command). Apply the command over the
/// next period and pass it back as the next observation's
/// `agent_velocity`.
///
/// # Safety
/// `method` must be null or a handle from `bn_bearing_nav_init` whose
/// memory is still valid, used by no other thread during the call;
/// `observation`, `estimate` and `velocity` null or valid for one read, one
/// (aligned) write and one (aligned) write; the outputs must not overlap
/// each other or the handle's memory.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn bn_method_step(
    method: *mut bn_method,
    step: u32,
    observation: *const bn_observation,
    estimate: *mut bn_estimate,
    velocity: *mut bn_vec2,
) -> bn_status {
    guard::status(|| {
        if estimate.is_null() || velocity.is_null() {
            return Err(bn_status::BN_ERR_NULL_POINTER);
        }
        // SAFETY: both non-null, valid for a write per the contract.
        unsafe {
            estimate.write(bn_estimate::UNAVAILABLE);
            velocity.write(bn_vec2::NAN);
        }
        // SAFETY: per the contract.
        let obs = unsafe { read(observation)? };
        let obs = (&obs).into();
        // Both results are computed before any output is written, while
        // the handle is borrowed.
        let (e, u): (Result<Estimate, bn_status>, Result<bn_vec2, bn_status>) = {
            // SAFETY: per the contract.
            let pair = unsafe { bearing_nav(method)? };
            match pair.estimator.step(&obs) {
                Err(err) => {
                    let status = bn_status::from(err);
                    (Err(status), Err(status))
                }
                Ok(e) => {
                    let input = ControlInput {
                        step,
                        bearing: obs.bearing,
                        estimate: e,
                    };
                    (Ok(e), control(&mut pair.controller, &input))
                }
            }
        };
        let e = e?;
        // SAFETY: as above (the outputs do not overlap the handle).
        unsafe { estimate.write((&e).into()) };
        let u = u?;
        // SAFETY: as above.
        unsafe { velocity.write(u) };
        Ok(())
    })
}

/// Returns the method to its state just after `*_init`.
///
/// # Safety
/// As [`bn_method_step`]'s `method`.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn bn_method_reset(method: *mut bn_method) -> bn_status {
    guard::status(|| {
        // SAFETY: per the contract.
        let pair = unsafe { bearing_nav(method)? };
        pair.estimator.reset();
        pair.controller.reset();
        Ok(())
    })
}
