//! Pieces every Gaussian filter shares: the bearing measurement and its
//! Jacobian, a wrap-safe innovation, a scalar Kalman update in Joseph form,
//! and the positive-definiteness checks that turn a numerical failure into
//! an error value. The particle filter shares the observation checks
//! ([`usable_bearing`], [`check_agent_position`]).

use super::config::{Matrix, State};
use crate::error::EstimatorError;
use crate::math::{Real, Vec2, is_finite, wrap_angle};
use crate::observation::{Estimate, Observation};

/// A row of the measurement Jacobian (`1 × 4`).
pub type Row = nalgebra::RowVector4<Real>;

/// The bearing angle `atan2(d_y, d_x)` of the state's target seen from
/// `agent_position`.
#[inline]
pub fn predicted_bearing(x: &State, agent_position: &Vec2) -> Real {
    libm::atan2f(x[1] - agent_position.y, x[0] - agent_position.x)
}

/// The measured bearing angle of an observation, or `None` when it carries
/// no measurement (a non-finite bearing).
#[inline]
pub fn measured_bearing(obs: &Observation) -> Option<Real> {
    let b = obs.bearing;
    if b.x.is_finite() && b.y.is_finite() && (b.x != 0.0 || b.y != 0.0) {
        Some(libm::atan2f(b.y, b.x))
    } else {
        None
    }
}

/// The bearing a filter corrects with at this step: the
/// [`measured_bearing`], or `None` (predict only) when the observation's
/// agent position is not finite as well, since a bearing from an unknown
/// origin measures nothing. Such a step then fails with
/// [`check_agent_position`] once it has predicted.
#[inline]
pub fn usable_bearing(obs: &Observation) -> Option<Real> {
    if is_finite(&obs.agent_position) {
        measured_bearing(obs)
    } else {
        None
    }
}

/// Checks that the observation's agent position is finite: a filter's
/// estimate is relative to it (`d̂ = p̂_T − p_A`), so without it there is no
/// estimate to return.
///
/// A filter calls it after it has stored this step's prediction (the step
/// corrected with [`usable_bearing`], which is `None` then): the step
/// returns the error, the filter's state is the one a missing bearing would
/// have left, and the next step with a finite agent position carries on
/// from it.
///
/// # Errors
/// [`EstimatorError::NonFiniteObservation`]`("agent position")` when a
/// component is NaN or infinite.
#[inline]
pub fn check_agent_position(obs: &Observation) -> Result<(), EstimatorError> {
    if is_finite(&obs.agent_position) {
        Ok(())
    } else {
        Err(EstimatorError::NonFiniteObservation("agent position"))
    }
}

/// The Jacobian of the bearing angle with respect to the state,
/// `[−d_y/r², d_x/r², 0, 0]`, or an error when the target estimate sits on
/// the agent (`r = 0`).
#[inline]
pub fn bearing_jacobian(x: &State, agent_position: &Vec2) -> Result<Row, EstimatorError> {
    let dx = x[0] - agent_position.x;
    let dy = x[1] - agent_position.y;
    let r2 = dx * dx + dy * dy;
    if !(r2 > 0.0 && r2.is_finite()) {
        return Err(EstimatorError::NumericalFailure("estimated range"));
    }
    Ok(Row::new(-dy / r2, dx / r2, 0.0, 0.0))
}

/// The Kalman update for one scalar measurement with Jacobian row `h`,
/// innovation `nu` (already wrapped) and noise variance `r`, in Joseph form
/// `P⁺ = (I − K h) P (I − K h)ᵀ + K r Kᵀ` (positive semi-definite whatever
/// the rounding), made exactly symmetric. Returns the innovation variance
/// `S` as well.
///
/// # Errors
/// [`EstimatorError::NumericalFailure`] when `S` is not positive and finite.
#[inline]
pub fn scalar_update(
    x: &mut State,
    p: &mut Matrix,
    h: &Row,
    nu: Real,
    r: Real,
) -> Result<Real, EstimatorError> {
    update(x, p, h, nu, r, Real::INFINITY).map(|s| s.unwrap_or(Real::NAN))
}

/// How a Gaussian filter weighs a bearing far from its prediction: behind
/// the hard outlier gate (the default), or with a heavy-tailed likelihood
/// that keeps every bearing but inflates the innovation variance of a far
/// one (one reweighting step of the iteratively reweighted update; Huber
/// 1964 and, for the filter, Karlgaard & Schaub 2007; the Student-t weight
/// of Roth, Özkan & Gustafsson 2013). With `e² = ν²/S`, the update is the
/// Kalman update with `S` replaced by `f(e²)·S`, that is with the bearing
/// noise `r + (f − 1) S`:
///
/// * [`Gated`](Self::Gated): `f = 1`, and a bearing with `e² > gate` is
///   rejected;
/// * [`Huber`](Self::Huber)`(k)`: `f = max(1, |e| / k)` (the Huber weight
///   `min(1, k/|e|)`), no gate;
/// * [`StudentT`](Self::StudentT)`(ν)`: `f = (ν + e²) / (ν + 1)` (the
///   expected precision of a t likelihood with `ν` degrees of freedom), no
///   gate.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub enum BearingLikelihood {
    /// Gaussian behind the hard gate on `ν²/S`.
    #[default]
    Gated,
    /// Huber, with threshold `k` on `|ν|/√S` (1.345 is the usual).
    Huber(Real),
    /// Student-t with the given degrees of freedom (4 is usual).
    StudentT(Real),
}

impl BearingLikelihood {
    /// The usual Huber threshold, 1.345 (95 % efficiency at the Gaussian).
    pub const HUBER_K: Real = 1.345;
    /// The usual Student-t degrees of freedom, 4.
    pub const STUDENT_DOF: Real = 4.0;

    /// The factor `f(e²) ≥ 1` on the innovation variance (1 for
    /// [`Gated`](Self::Gated)).
    #[inline]
    pub fn inflation(self, e2: Real) -> Real {
        match self {
            Self::Gated => 1.0,
            Self::Huber(k) => {
                let e = libm::sqrtf(e2);
                if e > k { e / k } else { 1.0 }
            }
            Self::StudentT(dof) => ((dof + e2) / (dof + 1.0)).max(1.0),
        }
    }

    /// Whether this is the hard gate.
    #[inline]
    pub fn is_gated(self) -> bool {
        matches!(self, Self::Gated)
    }

    /// Checks the parameter: finite and positive.
    pub fn validated(self) -> Result<Self, EstimatorError> {
        match self {
            Self::Gated => Ok(self),
            Self::Huber(v) | Self::StudentT(v) => {
                if v.is_finite() && v > 0.0 {
                    Ok(self)
                } else {
                    Err(EstimatorError::BadGain {
                        name: "likelihood parameter",
                        value: v,
                    })
                }
            }
        }
    }
}

/// [`gated_update`] with the bearing weighed by `likelihood`: the hard
/// gate as [`gated_update`], or a heavy-tailed reweighting (every bearing
/// used, `Ok(Some(f·S))` returned).
#[inline]
pub fn robust_update<const N: usize>(
    x: &mut nalgebra::SVector<Real, N>,
    p: &mut nalgebra::SMatrix<Real, N, N>,
    h: &nalgebra::SMatrix<Real, 1, N>,
    nu: Real,
    r: Real,
    gate: Real,
    likelihood: BearingLikelihood,
) -> Result<Option<Real>, EstimatorError> {
    if likelihood.is_gated() {
        return update(x, p, h, nu, r, gate);
    }
    let s = (h * (*p * h.transpose()))[0] + r;
    if !(s > 0.0 && s.is_finite()) {
        return Err(EstimatorError::NumericalFailure("innovation variance"));
    }
    let f = likelihood.inflation(nu * nu / s);
    update(x, p, h, nu, r + (f - 1.0) * s, Real::INFINITY)
}

/// [`scalar_update`] behind an outlier gate: when `ν² / S` exceeds `gate`
/// the state is left as it is and `Ok(None)` says the bearing was
/// rejected; otherwise the update is made and its `S` returned. Generic
/// over the state's dimension `N` (4 for the Cartesian filters, 7 for
/// [`NonholonomicEkf`](super::NonholonomicEkf)).
#[inline]
pub fn gated_update<const N: usize>(
    x: &mut nalgebra::SVector<Real, N>,
    p: &mut nalgebra::SMatrix<Real, N, N>,
    h: &nalgebra::SMatrix<Real, 1, N>,
    nu: Real,
    r: Real,
    gate: Real,
) -> Result<Option<Real>, EstimatorError> {
    update(x, p, h, nu, r, gate)
}

/// The one home of the scalar update: `P hᵀ` and `S` computed once, the
/// gate checked on them, then the Joseph-form correction.
#[inline(always)]
fn update<const N: usize>(
    x: &mut nalgebra::SVector<Real, N>,
    p: &mut nalgebra::SMatrix<Real, N, N>,
    h: &nalgebra::SMatrix<Real, 1, N>,
    nu: Real,
    r: Real,
    gate: Real,
) -> Result<Option<Real>, EstimatorError> {
    let ph = *p * h.transpose();
    let s = (h * ph)[0] + r;
    if !(s > 0.0 && s.is_finite()) {
        return Err(EstimatorError::NumericalFailure("innovation variance"));
    }
    if nu * nu > gate * s {
        return Ok(None);
    }
    let k = ph / s;
    *x += k * nu;
    let a = nalgebra::SMatrix::<Real, N, N>::identity() - k * h;
    *p = symmetrised(&(a * *p * a.transpose() + k * (r * k.transpose())));
    Ok(Some(s))
}

/// The wrapped innovation `z − ẑ` in `(−π, π]`.
#[inline]
pub fn innovation(measured: Real, predicted: Real) -> Real {
    wrap_angle(measured - predicted)
}

/// `(P + Pᵀ) / 2`, for a covariance of any dimension.
#[inline]
pub fn symmetrised<const N: usize>(
    p: &nalgebra::SMatrix<Real, N, N>,
) -> nalgebra::SMatrix<Real, N, N> {
    (p + p.transpose()) * 0.5
}

/// The lower Cholesky factor `L` (`P = L Lᵀ`) of a symmetric 4 × 4 matrix,
/// or `None` when it is not positive definite (or not finite).
pub fn cholesky(p: &Matrix) -> Option<Matrix> {
    let mut l = Matrix::zeros();
    for j in 0..4 {
        let mut d = p[(j, j)];
        for k in 0..j {
            d -= l[(j, k)] * l[(j, k)];
        }
        if !(d > 0.0 && d.is_finite()) {
            return None;
        }
        let d = libm::sqrtf(d);
        l[(j, j)] = d;
        for i in j + 1..4 {
            let mut s = p[(i, j)];
            for k in 0..j {
                s -= l[(i, k)] * l[(j, k)];
            }
            l[(i, j)] = s / d;
        }
    }
    Some(l)
}

/// Checks that `p` is a usable covariance (symmetric positive definite,
/// finite), naming `what` otherwise.
#[inline]
pub fn check_covariance(p: &Matrix, what: &'static str) -> Result<(), EstimatorError> {
    // LDLᵀ pivots of the (symmetric) matrix, cheaper than a full factor.
    let mut a = *p;
    for j in 0..4 {
        let d = a[(j, j)];
        if !(d > 0.0 && d.is_finite()) {
            return Err(EstimatorError::NumericalFailure(what));
        }
        for i in j + 1..4 {
            let f = a[(i, j)] / d;
            for k in j + 1..=i {
                a[(i, k)] -= f * a[(k, j)];
            }
        }
    }
    Ok(())
}

/// The estimate of a world-frame state `[p_T, v_T]` with covariance `p`,
/// seen from `agent_position` (the agent position is known, so the
/// covariance of `d̂ = p̂_T − p_A` is that of `p̂_T`).
#[inline]
pub fn estimate_of(x: &State, p: &Matrix, agent_position: &Vec2) -> Estimate {
    Estimate::new(
        Vec2::new(x[0] - agent_position.x, x[1] - agent_position.y),
        Vec2::new(x[2], x[3]),
    )
    .with_covariance(*p)
}

/// Checks that every component of `x` is finite.
#[inline]
pub fn check_state(x: &State) -> Result<(), EstimatorError> {
    if x.iter().all(|v| v.is_finite()) {
        Ok(())
    } else {
        Err(EstimatorError::NumericalFailure("state"))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cholesky_and_check_agree() {
        let good = Matrix::new(
            4.0, 0.5, 0.1, 0.2, 0.5, 3.0, 0.3, 0.1, 0.1, 0.3, 2.0, 0.4, 0.2, 0.1, 0.4, 1.0,
        );
        let l = cholesky(&good).unwrap();
        assert!((l * l.transpose() - good).abs().max() < 1e-6);
        assert!(check_covariance(&good, "p").is_ok());
        let mut bad = good;
        bad[(3, 3)] = -1.0;
        assert!(cholesky(&bad).is_none());
        assert!(check_covariance(&bad, "p").is_err());
        let mut indefinite = good;
        indefinite[(0, 1)] = 10.0;
        indefinite[(1, 0)] = 10.0;
        assert!(cholesky(&indefinite).is_none());
        assert!(check_covariance(&indefinite, "p").is_err());
        let mut nan = good;
        nan[(2, 1)] = f32::NAN;
        nan[(1, 2)] = f32::NAN;
        assert!(check_covariance(&nan, "p").is_err());
    }

    #[test]
    fn jacobian_matches_finite_differences() {
        let x = State::new(3.0, 4.0, 1.0, -1.0);
        let a = Vec2::new(-1.0, 0.5);
        let h = bearing_jacobian(&x, &a).unwrap();
        let eps = 1e-3;
        for i in 0..2 {
            let mut xp = x;
            xp[i] += eps;
            let mut xm = x;
            xm[i] -= eps;
            let fd = (predicted_bearing(&xp, &a) - predicted_bearing(&xm, &a)) / (2.0 * eps);
            assert!((fd - h[i]).abs() < 1e-3, "{i}: {fd} vs {}", h[i]);
        }
        assert!(bearing_jacobian(&State::new(-1.0, 0.5, 0.0, 0.0), &a).is_err());
    }

    #[test]
    fn heavy_tailed_likelihoods_down_weigh_far_bearings_and_keep_near_ones() {
        let x0 = State::new(5.0, 0.0, 0.0, 0.0);
        let p0 = Matrix::identity();
        let a = Vec2::new(15.0, 0.0);
        let h = bearing_jacobian(&x0, &a).unwrap();
        let r = 1e-4;
        let s = (h * (p0 * h.transpose()))[0] + r;
        let run = |nu: Real, l: BearingLikelihood| {
            let (mut x, mut p) = (x0, p0);
            let out = robust_update(&mut x, &mut p, &h, nu, r, 30.0, l).unwrap();
            (x, p, out)
        };
        // A near bearing (|ν|/√S below Huber's k): Huber is the plain
        // update bit for bit.
        let near = 0.5 * libm::sqrtf(s);
        let (xg, pg, _) = run(near, BearingLikelihood::Gated);
        let (xh, ph, _) = run(near, BearingLikelihood::Huber(BearingLikelihood::HUBER_K));
        assert_eq!((xg, pg), (xh, ph));
        // A far one (20 σ): the gate rejects it; Huber moves the state by
        // k/20 of the plain step, the t likelihood by (ν+1)/(ν+400).
        let far = 20.0 * libm::sqrtf(s);
        let (xg, _, out) = run(far, BearingLikelihood::Gated);
        assert_eq!((xg, out), (x0, None));
        let (mut xp, mut pp) = (x0, p0);
        update(&mut xp, &mut pp, &h, far, r, Real::INFINITY).unwrap();
        let plain = (xp - x0).norm();
        let (xh, _, out) = run(far, BearingLikelihood::Huber(1.345));
        assert!(((xh - x0).norm() / plain - 1.345 / 20.0).abs() < 1e-3);
        assert!((out.unwrap() / s - 20.0 / 1.345).abs() < 1e-2);
        let (xt, _, _) = run(far, BearingLikelihood::StudentT(4.0));
        assert!(((xt - x0).norm() / plain - 5.0 / 404.0).abs() < 1e-3);
        assert!(BearingLikelihood::StudentT(0.0).validated().is_err());
        assert!(BearingLikelihood::Huber(Real::NAN).validated().is_err());
        assert_eq!(BearingLikelihood::Gated.inflation(1e6), 1.0);
    }

    #[test]
    fn innovation_wraps_across_pi() {
        let nu = innovation(3.1, -3.1);
        assert!((nu - (6.2 - 2.0 * core::f32::consts::PI)).abs() < 1e-5);
    }
}
