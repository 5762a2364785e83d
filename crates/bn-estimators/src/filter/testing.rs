//! A small closed loop for the filters' tests: an agent circling a target
//! that moves at constant velocity, with noisy bearings.

use super::config::{Matrix, State};
use super::rng::SplitMix64;
use crate::estimator::Estimator;
use crate::math::{Real, Vec2, perp_clockwise};
use crate::observation::Observation;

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
