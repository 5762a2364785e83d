//! A small closed loop for the filters' tests: an agent circling a target
//! that moves at constant velocity, with noisy bearings; and the checks
//! against non-finite agent observations every estimator's tests share.

use alloc::vec::Vec;

use super::config::{Matrix, State};
use super::rng::SplitMix64;
use crate::error::EstimatorError;
use crate::estimator::Estimator;
use crate::math::{Real, Vec2, perp_clockwise};
use crate::observation::{Estimate, Observation};

/// What a run measured.
#[derive(Debug, Clone, Copy)]
pub(crate) struct RunStats {
    /// Position error at the last step (m).
    pub final_position_error: Real,
    /// Velocity error at the last step (m/s).
    pub final_velocity_error: Real,
    /// Mean NEES over the steps from `steps / 2` on.
    pub mean_nees: f64,
}

/// Runs `est` for `steps` steps of 0.02 s: target from the origin at
/// `target_velocity`, agent from `[15, 0]` circling at 10 m with the true
/// bearing, bearing noise `bearing_std` (rad) drawn from `seed`.
pub(crate) fn run_cv<E: Estimator>(
    est: &mut E,
    steps: usize,
    target_velocity: Vec2,
    bearing_std: Real,
    seed: u64,
) -> RunStats {
    run_noisy_cv(est, steps, target_velocity, 0.0, bearing_std, seed)
}

/// [`run_cv`] with a target driven by white acceleration of density
/// `accel_psd` (the filters' own motion model, exactly discretised).
pub(crate) fn run_noisy_cv<E: Estimator>(
    est: &mut E,
    steps: usize,
    mut target_velocity: Vec2,
    accel_psd: Real,
    bearing_std: Real,
    seed: u64,
) -> RunStats {
    let dt = 0.02;
    let mut rng = SplitMix64::new(seed);
    let mut target = Vec2::zeros();
    let mut agent = Vec2::new(15.0, 0.0);
    let mut last_u = Vec2::zeros();
    let mut nees_sum = 0.0f64;
    let mut nees_n = 0usize;
    let mut out = RunStats {
        final_position_error: Real::NAN,
        final_velocity_error: Real::NAN,
        mean_nees: f64::NAN,
    };
    for k in 0..steps {
        let d = target - agent;
        let angle = libm::atan2f(d.y, d.x) + bearing_std * rng.normal_pair()[0];
        let obs = Observation {
            bearing: Vec2::new(libm::cosf(angle), libm::sinf(angle)),
            agent_velocity: last_u,
            agent_position: agent,
        };
        let e = est.step(&obs).expect("the filter steps");
        let pos_err = e.target_position(&agent) - target;
        let vel_err = e.target_velocity - target_velocity;
        out.final_position_error = pos_err.norm();
        out.final_velocity_error = vel_err.norm();
        if k >= steps / 2 {
            let p: Matrix = e.covariance.expect("a filter has a covariance");
            let err = State::new(pos_err.x, pos_err.y, vel_err.x, vel_err.y);
            let p64 = p.cast::<f64>();
            let e64 = err.cast::<f64>();
            let nees = e64.dot(&(p64.try_inverse().expect("invertible") * e64));
            nees_sum += nees;
            nees_n += 1;
        }
        let true_phi = d / d.norm();
        let u = perp_clockwise(&true_phi) * 30.0
            + true_phi * (5.0 * (d.norm() - 10.0))
            + target_velocity;
        agent += u * dt;
        last_u = u;
        // Exact discretisation of white acceleration: position and velocity
        // increments with the covariance of `ConstantVelocity::process_noise`.
        let (a, b, c) = (
            accel_psd * dt * dt * dt / 3.0,
            accel_psd * dt * dt / 2.0,
            accel_psd * dt,
        );
        let l11 = libm::sqrtf(a);
        let l21 = if l11 > 0.0 { b / l11 } else { 0.0 };
        let l22 = libm::sqrtf((c - l21 * l21).max(0.0));
        let [n0, n1] = rng.normal_pair();
        let [n2, n3] = rng.normal_pair();
        target += target_velocity * dt + Vec2::new(l11 * n0, l11 * n2);
        target_velocity += Vec2::new(l21 * n0 + l22 * n1, l21 * n2 + l22 * n3);
    }
    out.mean_nees = nees_sum / nees_n as f64;
    out
}

/// What a run on a turning target measured.
#[derive(Debug, Clone, Copy)]
pub(crate) struct TurnStats {
    /// Mean position error over the steps from `steps / 2` on (m).
    pub mean_position_error: Real,
    /// Mean velocity error over the steps from `steps / 2` on (m/s).
    pub mean_velocity_error: Real,
    /// Mean NEES over the steps from `steps / 2` on.
    pub mean_nees: f64,
}

/// Runs `est` for `steps` steps of 0.02 s on a target that turns at the
/// constant rate `turn_rate` (rad/s, counter-clockwise) on a circle of
/// `radius` (m) from the origin, heading along `+x`; the agent starts at
/// `[15, 0]` and circles the target at 10 m as in [`run_noisy_cv`], with
/// bearing noise `bearing_std` (rad) drawn from `seed`.
pub(crate) fn run_turning<E: Estimator>(
    est: &mut E,
    steps: usize,
    radius: Real,
    turn_rate: Real,
    bearing_std: Real,
    seed: u64,
) -> TurnStats {
    let dt = 0.02;
    let mut rng = SplitMix64::new(seed);
    let mut agent = Vec2::new(15.0, 0.0);
    let mut last_u = Vec2::zeros();
    let (mut pos_sum, mut vel_sum, mut nees_sum, mut n) = (0.0f64, 0.0f64, 0.0f64, 0usize);
    for k in 0..steps {
        let th = turn_rate * dt * k as Real;
        let target = Vec2::new(radius * libm::sinf(th), radius * (1.0 - libm::cosf(th)));
        let target_velocity = Vec2::new(libm::cosf(th), libm::sinf(th)) * (radius * turn_rate);
        let d = target - agent;
        let angle = libm::atan2f(d.y, d.x) + bearing_std * rng.normal_pair()[0];
        let obs = Observation {
            bearing: Vec2::new(libm::cosf(angle), libm::sinf(angle)),
            agent_velocity: last_u,
            agent_position: agent,
        };
        let e = est.step(&obs).expect("the filter steps");
        if k >= steps / 2 {
            let pos_err = e.target_position(&agent) - target;
            let vel_err = e.target_velocity - target_velocity;
            pos_sum += f64::from(pos_err.norm());
            vel_sum += f64::from(vel_err.norm());
            let p: Matrix = e.covariance.expect("a filter has a covariance");
            let err = State::new(pos_err.x, pos_err.y, vel_err.x, vel_err.y).cast::<f64>();
            nees_sum += err.dot(&(p.cast::<f64>().try_inverse().expect("invertible") * err));
            n += 1;
        }
        let true_phi = d / d.norm();
        let u = perp_clockwise(&true_phi) * 30.0
            + true_phi * (5.0 * (d.norm() - 10.0))
            + target_velocity;
        agent += u * dt;
        last_u = u;
    }
    TurnStats {
        mean_position_error: (pos_sum / n as f64) as Real,
        mean_velocity_error: (vel_sum / n as f64) as Real,
        mean_nees: nees_sum / n as f64,
    }
}

/// The non-finite agent positions [`check_non_finite_agent_position`]
/// feeds, one run each.
pub(crate) const NON_FINITE_POSITIONS: [Vec2; 3] = [
    Vec2::new(Real::NAN, Real::NAN),
    Vec2::new(Real::INFINITY, 0.0),
    Vec2::new(15.0, Real::NEG_INFINITY),
];

/// Steps of the runs of [`check_non_finite_agent_position`].
const SPOILED_RUN: usize = 400;

/// The step whose agent position [`check_non_finite_agent_position`]
/// spoils: mid-run, once the filters have converged.
pub(crate) const SPOILED_STEP: usize = 200;

/// The observations of [`run_cv`]'s loop (its truth does not depend on the
/// estimates): a target at `[3, −1]` m/s, bearing noise 0.01 rad from
/// `seed`.
pub(crate) fn cv_observations(steps: usize, seed: u64) -> Vec<Observation> {
    let (dt, target_velocity, bearing_std) = (0.02, Vec2::new(3.0, -1.0), 0.01);
    let mut rng = SplitMix64::new(seed);
    let mut target = Vec2::zeros();
    let mut agent = Vec2::new(15.0, 0.0);
    let mut last_u = Vec2::zeros();
    let mut out = Vec::with_capacity(steps);
    for _ in 0..steps {
        let d = target - agent;
        let angle = libm::atan2f(d.y, d.x) + bearing_std * rng.normal_pair()[0];
        out.push(Observation {
            bearing: Vec2::new(libm::cosf(angle), libm::sinf(angle)),
            agent_velocity: last_u,
            agent_position: agent,
        });
        let true_phi = d / d.norm();
        let u = perp_clockwise(&true_phi) * 30.0
            + true_phi * (5.0 * (d.norm() - 10.0))
            + target_velocity;
        agent += u * dt;
        last_u = u;
        target += target_velocity * dt;
    }
    out
}

/// Every step's outcome of a new estimator fed `observations`.
pub(crate) fn feed<E: Estimator>(
    mut est: E,
    observations: &[Observation],
) -> Vec<Result<Estimate, EstimatorError>> {
    observations.iter().map(|o| est.step(o)).collect()
}

/// The hardening check of a filter against a non-finite agent position:
/// runs `make()` on [`cv_observations`], then again with the agent position
/// of step [`SPOILED_STEP`] replaced by each of [`NON_FINITE_POSITIONS`],
/// and checks that
///
/// * the steps before it are those of the unspoiled run;
/// * that step fails with
///   [`EstimatorError::NonFiniteObservation`]`("agent position")`;
/// * every later step is `Ok` and finite (covariance included), its target
///   position and velocity within `every` (m, m/s) of the unspoiled run's,
///   and the last step's within `last` (the filter carries on from its
///   prediction: the one lost bearing is forgotten);
/// * where `like_missing_bearing`, every later step is bit for bit that of
///   a run whose bearing is missing at that step instead (the spoiled step
///   predicted, and only predicted).
pub(crate) fn check_non_finite_agent_position<E: Estimator>(
    mut make: impl FnMut() -> E,
    every: (Real, Real),
    last: (Real, Real),
    like_missing_bearing: bool,
) {
    let observations = cv_observations(SPOILED_RUN, 7);
    let reference = feed(make(), &observations);
    for bad in NON_FINITE_POSITIONS {
        let mut spoiled = observations.clone();
        spoiled[SPOILED_STEP].agent_position = bad;
        let out = feed(make(), &spoiled);
        assert_eq!(out[..SPOILED_STEP], reference[..SPOILED_STEP]);
        assert_eq!(
            out[SPOILED_STEP],
            Err(EstimatorError::NonFiniteObservation("agent position")),
            "agent position {bad:?}"
        );
        for k in SPOILED_STEP + 1..SPOILED_RUN {
            let a = &observations[k].agent_position;
            let e = out[k].unwrap_or_else(|err| panic!("step {k} after {bad:?}: {err:?}"));
            let r = reference[k].expect("the unspoiled run steps");
            assert!(e.is_finite(), "step {k} after {bad:?}: {e:?}");
            let p = e.covariance.expect("a filter has a covariance");
            assert!(p.iter().all(|v| v.is_finite()), "step {k}: {p}");
            let dp = (e.target_position(a) - r.target_position(a)).norm();
            let dv = (e.target_velocity - r.target_velocity).norm();
            let (tp, tv) = if k + 1 == SPOILED_RUN { last } else { every };
            assert!(
                dp <= tp && dv <= tv,
                "step {k} after {bad:?}: {dp} m, {dv} m/s from the unspoiled run"
            );
        }
        if like_missing_bearing {
            let mut missing = observations.clone();
            missing[SPOILED_STEP].bearing = Vec2::new(Real::NAN, Real::NAN);
            let m = feed(make(), &missing);
            assert_eq!(
                out[SPOILED_STEP + 1..],
                m[SPOILED_STEP + 1..],
                "after {bad:?}"
            );
        }
    }
}

/// The hardening check of an observer that never fails (Deghat, Sui)
/// against a non-finite agent position or velocity, on the runs of
/// [`check_non_finite_agent_position`]: the spoiled step is `Ok`; with a
/// spoiled agent position, every later step is bit for bit that of a run
/// whose bearing is missing at that step instead, finite, and within
/// `every` (m, m/s) of the unspoiled run's target position and velocity;
/// with a spoiled agent velocity (which these observers do not use), the
/// whole run is the unspoiled one.
pub(crate) fn check_observer_non_finite_agent<E: Estimator>(
    mut make: impl FnMut() -> E,
    every: (Real, Real),
) {
    let observations = cv_observations(SPOILED_RUN, 7);
    let reference = feed(make(), &observations);
    let mut missing = observations.clone();
    missing[SPOILED_STEP].bearing = Vec2::new(Real::NAN, Real::NAN);
    let missing = feed(make(), &missing);
    for bad in NON_FINITE_POSITIONS {
        let mut spoiled = observations.clone();
        spoiled[SPOILED_STEP].agent_position = bad;
        let out = feed(make(), &spoiled);
        assert_eq!(out[..SPOILED_STEP], reference[..SPOILED_STEP]);
        assert_eq!(
            out[SPOILED_STEP],
            Err(EstimatorError::NonFiniteObservation("agent position")),
            "agent position {bad:?}"
        );
        assert_eq!(
            out[SPOILED_STEP + 1..],
            missing[SPOILED_STEP + 1..],
            "after {bad:?}"
        );
        for k in SPOILED_STEP + 1..SPOILED_RUN {
            let a = &observations[k].agent_position;
            let e = out[k].unwrap_or_else(|err| panic!("step {k} after {bad:?}: {err:?}"));
            let r = reference[k].expect("the unspoiled run steps");
            assert!(e.is_finite(), "step {k} after {bad:?}: {e:?}");
            let dp = (e.target_position(a) - r.target_position(a)).norm();
            let dv = (e.target_velocity - r.target_velocity).norm();
            assert!(
                dp <= every.0 && dv <= every.1,
                "step {k} after {bad:?}: {dp} m, {dv} m/s from the unspoiled run"
            );
        }
        let mut spoiled = observations.clone();
        spoiled[SPOILED_STEP].agent_velocity = bad;
        assert_eq!(feed(make(), &spoiled), reference, "agent velocity {bad:?}");
    }
}
