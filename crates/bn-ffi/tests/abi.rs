//! The C ABI from Rust: each object through the ABI gives the library's
//! numbers bit for bit, the version query, and the error codes. The C++
//! side (`examples/cpp/`) repeats the bad-input cases under ASan and UBSan.

#![allow(clippy::unwrap_used)] // tests may unwrap
#![allow(unsafe_code)] // calling the C ABI

extern crate alloc;

use alloc::alloc::{alloc_zeroed, dealloc};
use core::alloc::Layout;
use core::ffi::CStr;

use bn_control::{ControlInput, Controller, DeghatController, ExactOrbitController, Gains};
use bn_estimators::filter::{Ekf, FilterConfig, NonholonomicEkf, NonholonomicParams};
use bn_estimators::lstm::LoadedModel;
use bn_estimators::math::Vec2;
use bn_estimators::{Deghat, Estimate, Estimator, Observation, Sui, WindowedLstm};
use bn_ffi::*;

/// `size` bytes aligned to `BN_ALIGN`, zeroed, freed on drop.
struct Memory {
    ptr: *mut u8,
    layout: Layout,
}

impl Memory {
    fn new(size: usize) -> Self {
        let layout = Layout::from_size_align(size.max(1), BN_ALIGN).unwrap();
        // SAFETY: the layout has a non-zero size.
        let ptr = unsafe { alloc_zeroed(layout) };
        assert!(!ptr.is_null());
        Self { ptr, layout }
    }
}

impl Drop for Memory {
    fn drop(&mut self) {
        // SAFETY: allocated above with this layout.
        unsafe { dealloc(self.ptr, self.layout) };
    }
}

fn shipped_weights() -> Vec<u8> {
    std::fs::read(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../weights/lstm-h64.safetensors"
    ))
    .unwrap()
}

/// Observations of an agent circling a target that moves in a straight
/// line (with a dropout every 37 steps), for open-loop comparisons.
fn observations(n: u32) -> Vec<Observation> {
    (0..n)
        .map(|k| {
            let t = k as f32 * 0.02;
            let target = Vec2::new(5.0 + t, 3.0 + 0.5 * t);
            let a = 6.0 * t;
            let agent = target + Vec2::new(10.0 * libm::cosf(a), 10.0 * libm::sinf(a));
            let d = target - agent;
            let bearing = if k % 37 == 36 {
                Vec2::new(f32::NAN, f32::NAN)
            } else {
                d / d.norm()
            };
            Observation {
                bearing,
                agent_velocity: Vec2::new(-60.0 * libm::sinf(a), 60.0 * libm::cosf(a)),
                agent_position: agent,
            }
        })
        .collect()
}

fn to_c(o: &Observation) -> bn_observation {
    bn_observation {
        bearing: o.bearing.into(),
        agent_velocity: o.agent_velocity.into(),
        agent_position: o.agent_position.into(),
    }
}

fn bits(e: &bn_estimate) -> Vec<u32> {
    let mut v = vec![
        e.relative_position.x.to_bits(),
        e.relative_position.y.to_bits(),
        e.target_velocity.x.to_bits(),
        e.target_velocity.y.to_bits(),
        u32::from(e.has_covariance),
    ];
    if e.has_covariance == 1 {
        v.extend(e.covariance.iter().map(|c| c.to_bits()));
    }
    v
}

/// Steps `handle` and `rust` over the same observations and asserts equal
/// bits every step.
fn same_as_rust(handle: *mut bn_estimator, rust: &mut dyn Estimator, what: &str) {
    for (k, o) in observations(400).iter().enumerate() {
        let mut out = bn_estimate::UNAVAILABLE;
        // SAFETY: a live handle, valid pointers.
        let s = unsafe { bn_estimator_step(handle, &to_c(o), &mut out) };
        let want = rust.step(o).unwrap();
        assert_eq!(s, bn_status::BN_OK, "{what} step {k}");
        assert_eq!(bits(&out), bits(&(&want).into()), "{what} step {k}");
    }
}

#[test]
fn version_queries() {
    assert_eq!(bn_abi_version(), BN_ABI_VERSION);
    assert_eq!(BN_ABI_VERSION, 1);
    // SAFETY: a static NUL-terminated string.
    let v = unsafe { CStr::from_ptr(bn_version()) };
    assert_eq!(v.to_str().unwrap(), env!("CARGO_PKG_VERSION"));
}

#[test]
fn every_status_has_a_name_and_a_message() {
    for code in 0..=9 {
        // SAFETY: static NUL-terminated strings.
        let (name, message) = unsafe {
            (
                CStr::from_ptr(bn_status_name(code)).to_str().unwrap(),
                CStr::from_ptr(bn_status_message(code)).to_str().unwrap(),
            )
        };
        let status = bn_status::from_code(code).unwrap();
        assert_eq!(name, format!("{status:?}"));
        assert!(message.len() > 5);
    }
    for code in [-1, 10, i32::MAX, i32::MIN] {
        assert!(bn_status::from_code(code).is_none());
        // SAFETY: as above.
        let name = unsafe { CStr::from_ptr(bn_status_name(code)) };
        assert_eq!(name.to_str().unwrap(), "BN_UNKNOWN_STATUS");
    }
}

#[test]
fn estimators_through_the_abi_are_the_library_bit_for_bit() {
    let prior = bn_vec2 { x: 7.0, y: 2.0 };
    let mut h: *mut bn_estimator = core::ptr::null_mut();

    let mut c = bn_deghat_config_default();
    c.initial_position = prior;
    let m = Memory::new(bn_estimator_size(BN_ESTIMATOR_DEGHAT));
    // SAFETY: memory of the queried size, aligned; valid pointers.
    assert_eq!(
        unsafe { bn_deghat_init(m.ptr, m.layout.size(), &c, &mut h) },
        bn_status::BN_OK
    );
    same_as_rust(
        h,
        &mut Deghat::new(12.0, 0.02, prior.into()).unwrap(),
        "deghat",
    );

    let mut c = bn_sui_config_default();
    c.initial_position = prior;
    let m = Memory::new(bn_estimator_size(BN_ESTIMATOR_SUI));
    // SAFETY: as above.
    assert_eq!(
        unsafe { bn_sui_init(m.ptr, m.layout.size(), &c, &mut h) },
        bn_status::BN_OK
    );
    same_as_rust(
        h,
        &mut Sui::new(12.0, 6.0, 0.02, prior.into()).unwrap(),
        "sui",
    );

    let mut c = bn_ekf_config_default();
    c.initial_position = prior;
    c.latency_steps = 2;
    let m = Memory::new(bn_estimator_size(BN_ESTIMATOR_EKF));
    // SAFETY: as above.
    assert_eq!(
        unsafe { bn_ekf_init(m.ptr, m.layout.size(), &c, &mut h) },
        bn_status::BN_OK
    );
    let mut ekf = Ekf::with_latency(FilterConfig::new(0.02, prior.into()), 2).unwrap();
    same_as_rust(h, &mut ekf, "ekf");

    let mut c = bn_nh_ekf_config_default();
    c.initial_position = prior;
    let m = Memory::new(bn_estimator_size(BN_ESTIMATOR_NH_EKF));
    // SAFETY: as above.
    assert_eq!(
        unsafe { bn_nh_ekf_init(m.ptr, m.layout.size(), &c, &mut h) },
        bn_status::BN_OK
    );
    let mut nh = NonholonomicEkf::new(NonholonomicParams::new(0.02, prior.into())).unwrap();
    same_as_rust(h, &mut nh, "nh-ekf");

    // The LSTM, from the bytes of the shipped file, which are dropped
    // before the first step.
    let bytes = shipped_weights();
    let mut size = 0;
    // SAFETY: valid pointers.
    assert_eq!(
        unsafe { bn_lstm_size(bytes.as_ptr(), bytes.len(), &mut size) },
        bn_status::BN_OK
    );
    let m = Memory::new(size);
    {
        let copy = bytes.clone();
        // SAFETY: as above.
        let s = unsafe { bn_lstm_init(m.ptr, size, copy.as_ptr(), copy.len(), prior, &mut h) };
        assert_eq!(s, bn_status::BN_OK);
    }
    let loaded = LoadedModel::from_safetensors(&bytes).unwrap();
    let mut info = bn_lstm_info::default();
    // SAFETY: valid pointers.
    assert_eq!(
        unsafe { bn_lstm_query(bytes.as_ptr(), bytes.len(), &mut info) },
        bn_status::BN_OK
    );
    assert_eq!(info.hidden_size as usize, loaded.config.hidden_size);
    assert_eq!(info.horizon as usize, loaded.config.horizon);
    assert_eq!(
        (info.dt, info.k_t, info.d_star),
        (loaded.config.dt, loaded.config.k_t, loaded.config.d_star)
    );
    // SAFETY: valid pointers; a truncated file.
    assert_eq!(
        unsafe { bn_lstm_query(bytes.as_ptr(), 20, &mut info) },
        bn_status::BN_ERR_BAD_WEIGHTS
    );
    assert_eq!(info.horizon, 0);
    let mut buffer =
        vec![0.0; WindowedLstm::<&[f32], &mut [f32]>::buffer_len(64, loaded.config.horizon)];
    let mut lstm = WindowedLstm::new(
        loaded.model.view(),
        loaded.config,
        &mut buffer[..],
        prior.into(),
    )
    .unwrap();
    same_as_rust(h, &mut lstm, "lstm");
    // SAFETY: a live handle.
    assert_eq!(unsafe { bn_estimator_reset(h) }, bn_status::BN_OK);
    lstm.reset();
    same_as_rust(h, &mut lstm, "lstm after reset");
    let mut kind = 0;
    // SAFETY: a live handle, valid pointer.
    assert_eq!(unsafe { bn_estimator_kind(h, &mut kind) }, bn_status::BN_OK);
    assert_eq!(kind, BN_ESTIMATOR_LSTM);
}

#[test]
fn controllers_and_bearing_nav_are_the_library_bit_for_bit() {
    let obs = observations(300);
    let m = Memory::new(bn_method_size(BN_METHOD_BEARING_NAV));
    let mut h: *mut bn_method = core::ptr::null_mut();
    let (e, c) = (bn_nh_ekf_config_default(), bn_exact_orbit_config_default());
    // SAFETY: memory of the queried size, aligned; valid pointers.
    let s = unsafe { bn_bearing_nav_init(m.ptr, m.layout.size(), &e, &c, &mut h) };
    assert_eq!(s, bn_status::BN_OK);
    let mut nh = NonholonomicEkf::new(NonholonomicParams::new(0.02, Vec2::zeros())).unwrap();
    let mut law = ExactOrbitController::new(Gains::PAPER, 0.02).unwrap();

    let mc = Memory::new(bn_controller_size(BN_CONTROLLER_DEGHAT));
    let mut hc: *mut bn_controller = core::ptr::null_mut();
    let g = bn_gains_default();
    // SAFETY: as above.
    let s = unsafe { bn_deghat_controller_init(mc.ptr, mc.layout.size(), &g, &mut hc) };
    assert_eq!(s, bn_status::BN_OK);
    let mut deghat_law = DeghatController::new(Gains::PAPER).unwrap();

    for (k, o) in obs.iter().enumerate() {
        let (mut est, mut u) = (bn_estimate::UNAVAILABLE, bn_vec2::NAN);
        // SAFETY: a live handle, valid pointers.
        let s = unsafe { bn_method_step(h, k as u32, &to_c(o), &mut est, &mut u) };
        assert_eq!(s, bn_status::BN_OK, "step {k}");
        let want: Estimate = nh.step(o).unwrap();
        let input = ControlInput {
            step: k as u32,
            bearing: o.bearing,
            estimate: want,
        };
        let want_u = law.control(&input);
        assert_eq!(bits(&est), bits(&(&want).into()), "estimate, step {k}");
        assert_eq!(
            (u.x.to_bits(), u.y.to_bits()),
            (want_u.x.to_bits(), want_u.y.to_bits())
        );

        let mut v = bn_vec2::NAN;
        // SAFETY: as above.
        let s = unsafe { bn_controller_step(hc, k as u32, o.bearing.into(), &est, &mut v) };
        if o.bearing.x.is_nan() {
            // Deghat's law steers by the bearing: a missing one is an input
            // it cannot use.
            assert_eq!(s, bn_status::BN_ERR_NON_FINITE_INPUT);
            assert!(v.x.is_nan() && v.y.is_nan());
            continue;
        }
        assert_eq!(s, bn_status::BN_OK);
        let want_v = deghat_law.control(&input);
        assert_eq!(
            (v.x.to_bits(), v.y.to_bits()),
            (want_v.x.to_bits(), want_v.y.to_bits())
        );
    }
}

#[test]
fn bad_inputs_get_their_codes() {
    let n = bn_estimator_size(BN_ESTIMATOR_NH_EKF);
    let m = Memory::new(n + BN_ALIGN);
    let c = bn_nh_ekf_config_default();
    let mut h: *mut bn_estimator = 8 as *mut bn_estimator;
    // SAFETY (every call below): pointers are null, or valid for what the
    // header says, or deliberately point into memory the test owns.
    unsafe {
        assert_eq!(
            bn_nh_ekf_init(core::ptr::null_mut(), n, &c, &mut h),
            bn_status::BN_ERR_NULL_POINTER
        );
        assert!(h.is_null());
        assert_eq!(
            bn_nh_ekf_init(m.ptr, n - 1, &c, &mut h),
            bn_status::BN_ERR_MEMORY_TOO_SMALL
        );
        assert_eq!(
            bn_nh_ekf_init(m.ptr.add(4), n, &c, &mut h),
            bn_status::BN_ERR_MISALIGNED
        );
        assert_eq!(
            bn_nh_ekf_init(m.ptr, n, core::ptr::null(), &mut h),
            bn_status::BN_ERR_NULL_POINTER
        );
        let mut bad = c;
        bad.dt = f32::NAN;
        assert_eq!(
            bn_nh_ekf_init(m.ptr, n, &bad, &mut h),
            bn_status::BN_ERR_BAD_PARAMETER
        );
        bad = c;
        bad.latency_steps = 32;
        assert_eq!(
            bn_nh_ekf_init(m.ptr, n, &bad, &mut h),
            bn_status::BN_ERR_BAD_PARAMETER
        );
        // Zeroed memory is not a handle.
        let mut e = bn_estimate::UNAVAILABLE;
        let o = to_c(&observations(1)[0]);
        assert_eq!(
            bn_estimator_step(m.ptr.cast(), &o, &mut e),
            bn_status::BN_ERR_BAD_HANDLE
        );
        assert_eq!(bn_nh_ekf_init(m.ptr, n, &c, &mut h), bn_status::BN_OK);
        assert_eq!(bn_estimator_step(h, &o, &mut e), bn_status::BN_OK);
        // A failed init in the same memory leaves no handle behind.
        let old = h;
        assert_eq!(
            bn_nh_ekf_init(m.ptr, n, &bad, &mut h),
            bn_status::BN_ERR_BAD_PARAMETER
        );
        assert_eq!(
            bn_estimator_step(old, &o, &mut e),
            bn_status::BN_ERR_BAD_HANDLE
        );
        assert_eq!(bn_nh_ekf_init(m.ptr, n, &c, &mut h), bn_status::BN_OK);
        assert_eq!(bn_estimator_step(h, &o, &mut e), bn_status::BN_OK);
        // A non-finite agent position: NaN out, then it carries on.
        let mut nan = o;
        nan.agent_position.x = f32::NAN;
        assert_eq!(
            bn_estimator_step(h, &nan, &mut e),
            bn_status::BN_ERR_NON_FINITE_INPUT
        );
        assert!(e.relative_position.x.is_nan() && e.target_velocity.y.is_nan());
        assert_eq!(bn_estimator_step(h, &o, &mut e), bn_status::BN_OK);
        // The estimator handle is not a controller.
        let mut u = bn_vec2::default();
        assert_eq!(
            bn_controller_step(h.cast(), 0, o.bearing, &e, &mut u),
            bn_status::BN_ERR_BAD_HANDLE
        );
        assert!(u.x.is_nan());
        // Truncated and corrupt weights.
        let bytes = shipped_weights();
        let mut size = 0;
        for len in (0..bytes.len()).step_by(1013) {
            assert_eq!(
                bn_lstm_size(bytes.as_ptr(), len, &mut size),
                bn_status::BN_ERR_BAD_WEIGHTS,
                "{len}"
            );
            assert_eq!(size, 0);
        }
        assert_eq!(
            bn_lstm_size(bytes.as_ptr(), bytes.len(), &mut size),
            bn_status::BN_OK
        );
        let lm = Memory::new(size);
        let cut = &bytes[..bytes.len() - 1];
        assert_eq!(
            bn_lstm_init(
                lm.ptr,
                size,
                cut.as_ptr(),
                cut.len(),
                bn_vec2::default(),
                &mut h
            ),
            bn_status::BN_ERR_BAD_WEIGHTS
        );
        assert!(h.is_null());
    }
    assert_eq!(bn_estimator_size(0), 0);
    assert_eq!(bn_estimator_size(BN_ESTIMATOR_LSTM), 0);
    assert_eq!(bn_controller_size(99), 0);
    assert_eq!(bn_method_size(0), 0);
}
