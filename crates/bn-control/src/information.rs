//! The information criterion the information-seeking laws share: the
//! position covariance a constant-velocity filter would have after the
//! bearings of a short planned path (A-optimality), predicted from the
//! estimate's covariance.
//!
//! A bearing `β` of the target from an agent at offset `r (cos ψ, sin ψ)`
//! from it has the gradient `(−sin ψ, cos ψ) / r` in the target's position:
//! it informs only across the line of sight, and less with range. Planned
//! paths are compared by `tr P_pos` after `H` predict-and-update steps (the
//! Kalman covariance recursion, which needs no measurement values).

use bn_estimators::Estimate;
use bn_estimators::math::Vec2;
use bn_estimators::observation::Covariance;

use crate::error::ControlError;

/// The longest horizon a criterion looks ahead (steps).
pub(crate) const MAX_HORIZON: u32 = 50;
/// The most candidates a criterion compares.
pub(crate) const MAX_CANDIDATES: u32 = 9;

/// Checks a criterion's horizon (`1..=`[`MAX_HORIZON`]) and its candidate
/// count `count` (odd, `3..=`[`MAX_CANDIDATES`]), naming `count_name`.
pub(crate) fn check_counts(
    horizon_steps: u32,
    count_name: &'static str,
    count: u32,
) -> Result<(), ControlError> {
    let bad = |name, value: u32| ControlError::BadParameter {
        name,
        value: value as f32,
    };
    if !(1..=MAX_HORIZON).contains(&horizon_steps) {
        return Err(bad("horizon_steps", horizon_steps));
    }
    if !(3..=MAX_CANDIDATES).contains(&count) || count.is_multiple_of(2) {
        return Err(bad(count_name, count));
    }
    Ok(())
}

/// Candidate `c` of `count` (odd) spread over `[−scale, scale]`, in the
/// order `0, +1, −1, +2, −2, …` (in steps of `scale / ((count − 1) / 2)`),
/// so that a tie, kept by the first, keeps the candidate nearest 0.
pub(crate) fn spread(scale: f32, c: u32, count: u32) -> f32 {
    let half = (count / 2) as i32;
    let c = c as i32;
    let i = if c % 2 == 1 { (c + 1) / 2 } else { -(c / 2) };
    scale * i as f32 / half as f32
}

/// Where an estimate has no covariance: an uncertainty of 30 % of the range
/// along the line of sight, `r σ` across it and 5 m/s on each velocity
/// component.
pub(crate) fn assumed_covariance(estimate: &Estimate, range: f32, bearing_std: f32) -> Covariance {
    let e = if range > 0.0 {
        estimate.relative_position / range
    } else {
        Vec2::new(1.0, 0.0)
    };
    let along = (0.3 * range) * (0.3 * range);
    let across = (range * bearing_std) * (range * bearing_std);
    let mut p = Covariance::zeros();
    p[(0, 0)] = along * e.x * e.x + across * e.y * e.y;
    p[(1, 1)] = along * e.y * e.y + across * e.x * e.x;
    p[(0, 1)] = (along - across) * e.x * e.y;
    p[(1, 0)] = p[(0, 1)];
    p[(2, 2)] = 25.0;
    p[(3, 3)] = 25.0;
    p
}

/// The constant-velocity model's process noise over `dt` for PSD `q`
/// (state `[p_x, p_y, v_x, v_y]`).
pub(crate) fn process_noise(q: f32, dt: f32) -> Covariance {
    let (a, b, c) = (q * dt * dt * dt / 3.0, q * dt * dt / 2.0, q * dt);
    let mut m = Covariance::zeros();
    for i in 0..2 {
        m[(i, i)] = a;
        m[(i, i + 2)] = b;
        m[(i + 2, i)] = b;
        m[(i + 2, i + 2)] = c;
    }
    m
}

/// `P ← F P Fᵀ + Q` for the constant-velocity `F = [I, dt I; 0, I]`.
pub(crate) fn predict(p: &mut Covariance, q: &Covariance, dt: f32) {
    // Rows then columns: position rows gain dt × velocity rows.
    for i in 0..2 {
        for j in 0..4 {
            p[(i, j)] += dt * p[(i + 2, j)];
        }
    }
    for j in 0..2 {
        for i in 0..4 {
            p[(i, j)] += dt * p[(i, j + 2)];
        }
    }
    *p += q;
}

/// The Kalman update of `P` by one bearing with position gradient `h`
/// and noise variance `r2`: `P ← P − (P hᵀ)(h P) / (h P hᵀ + r2)`.
pub(crate) fn update(p: &mut Covariance, h: [f32; 2], r2: f32) {
    let mut ph = [0.0f32; 4];
    for (i, v) in ph.iter_mut().enumerate() {
        *v = p[(i, 0)] * h[0] + p[(i, 1)] * h[1];
    }
    let s = h[0] * ph[0] + h[1] * ph[1] + r2;
    if !(s > 0.0 && s.is_finite()) {
        return;
    }
    for i in 0..4 {
        for j in 0..4 {
            p[(i, j)] -= ph[i] * ph[j] / s;
        }
    }
}

/// The position-covariance trace after `steps` predict-and-update steps of
/// period `dt` from `prior`, with process noise `q` and bearing variance
/// `r2`; `path(j)` gives step `j`'s agent offset from the target as a
/// world angle `ψ` and a range `r`.
pub(crate) fn horizon_trace(
    prior: &Covariance,
    q: &Covariance,
    r2: f32,
    dt: f32,
    steps: u32,
    mut path: impl FnMut(u32) -> (f32, f32),
) -> f32 {
    let mut p = *prior;
    for j in 0..steps {
        let (psi, r) = path(j);
        predict(&mut p, q, dt);
        let (s, c) = libm::sincosf(psi);
        let r = r.max(1e-3);
        update(&mut p, [-s / r, c / r], r2);
    }
    p[(0, 0)] + p[(1, 1)]
}
