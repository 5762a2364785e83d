//! Covariance intersection: fusing two estimates of the same target whose
//! errors are correlated by an unknown amount.
//!
//! Two agents that each filter their own bearings, and share their
//! estimates (mean and covariance) instead of the raw bearings, cannot know
//! how much of their information they have in common: earlier exchanges
//! and the shared target motion correlate their errors. A Kalman-style
//! fusion that assumes them independent counts the common part twice and
//! grows overconfident. Covariance intersection (Julier & Uhlmann, 1997)
//!
//! ```text
//! P⁻¹ = ω P_a⁻¹ + (1 − ω) P_b⁻¹
//! x   = P (ω P_a⁻¹ x_a + (1 − ω) P_b⁻¹ x_b)
//! ```
//!
//! is consistent for every `ω ∈ [0, 1]` and every correlation: if `P_a` and
//! `P_b` bound their errors, `P` bounds the fused one. The weight is that
//! of the *improved fast covariance intersection* (Fränken & Hüpper, 2005),
//!
//! ```text
//! ω = (det(P_a⁻¹ + P_b⁻¹) − det P_b⁻¹ + det P_a⁻¹) / (2 det(P_a⁻¹ + P_b⁻¹))
//! ```
//!
//! a closed form close to the weight that minimises `det P`. The
//! determinant, unlike the trace, does not depend on the units of the
//! state (the nonholonomic EKF's holds metres, metres per second, radians
//! per second and more). [`intersect`] computes it from log-determinants
//! (an `f32` determinant of an information matrix overflows) with four
//! Cholesky factorisations in all and no heap, so the fusion runs on the
//! vehicle. A team's `ci` rule runs it on each agent's own filter with
//! every neighbour's estimate that reaches it ([`EstimateFusion`]).
//!
//! ```
//! use bn_estimators::filter::intersection::intersect;
//! use nalgebra::{Matrix2, Vector2};
//! // One estimate is sure of x, the other of y: the intersection keeps
//! // both strengths, at a cost, whatever their correlation.
//! let (xa, pa) = (Vector2::new(0.0, 0.0), Matrix2::new(0.1, 0.0, 0.0, 4.0));
//! let (xb, pb) = (Vector2::new(0.2, 1.0), Matrix2::new(4.0, 0.0, 0.0, 0.1));
//! let fused = intersect(&xa, &pa, &xb, &pb)?;
//! assert!((fused.weight - 0.5).abs() < 1e-6); // symmetric: equal weights
//! assert!(fused.covariance.trace() < pa.trace() && fused.covariance.trace() < pb.trace());
//! # Ok::<(), bn_estimators::EstimatorError>(())
//! ```

use nalgebra::{SMatrix, SVector};

use crate::error::EstimatorError;
use crate::math::Real;

/// The fused estimate of [`intersect`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Intersection<const N: usize> {
    /// The fused mean `x`.
    pub mean: SVector<Real, N>,
    /// The fused covariance `P`, exactly symmetric.
    pub covariance: SMatrix<Real, N, N>,
    /// The weight `ω` of the first estimate, in `[0, 1]`.
    pub weight: Real,
}

/// The inverse of a symmetric positive definite matrix and the log of its
/// determinant (Cholesky), or an error naming `what`.
fn spd_inverse<const N: usize>(
    m: &SMatrix<Real, N, N>,
    what: &'static str,
) -> Result<(SMatrix<Real, N, N>, Real), EstimatorError> {
    let chol = nalgebra::linalg::Cholesky::new(*m).ok_or(EstimatorError::NumericalFailure(what))?;
    let log_det = log_det_of(&chol);
    let inverse = chol.inverse();
    if log_det.is_finite() && inverse.iter().all(|v| v.is_finite()) {
        Ok((inverse, log_det))
    } else {
        Err(EstimatorError::NumericalFailure(what))
    }
}

/// `log det` of the factorised matrix: `2 Σ log L_ii`.
fn log_det_of<const N: usize>(chol: &nalgebra::linalg::Cholesky<Real, nalgebra::Const<N>>) -> Real {
    let l = chol.l_dirty();
    2.0 * (0..N).map(|i| libm::logf(l[(i, i)])).sum::<Real>()
}

/// The weight `ω` of the improved fast covariance intersection from the
/// log-determinants of `P_a`, `P_b` and of `P_a⁻¹ + P_b⁻¹`.
fn fast_weight(log_det_pa: Real, log_det_pb: Real, log_det_sum: Real) -> Real {
    // det P_a⁻¹ / det(P_a⁻¹ + P_b⁻¹) and the same for b, each in [0, 1].
    let ra = libm::expf(-log_det_pa - log_det_sum);
    let rb = libm::expf(-log_det_pb - log_det_sum);
    (0.5 + 0.5 * (ra - rb)).clamp(0.0, 1.0)
}

/// The covariance intersection of `(x_a, P_a)` and `(x_b, P_b)` with the
/// improved fast weight (see the module docs). Both covariances must be
/// symmetric positive definite and both means finite; otherwise the error
/// names the one that is not, and nothing is fused.
pub fn intersect<const N: usize>(
    xa: &SVector<Real, N>,
    pa: &SMatrix<Real, N, N>,
    xb: &SVector<Real, N>,
    pb: &SMatrix<Real, N, N>,
) -> Result<Intersection<N>, EstimatorError> {
    if !xa.iter().chain(xb.iter()).all(|v| v.is_finite()) {
        return Err(EstimatorError::NumericalFailure("shared estimate mean"));
    }
    let (ia, log_det_pa) = spd_inverse(pa, "own covariance")?;
    let (ib, log_det_pb) = spd_inverse(pb, "shared covariance")?;
    let sum = nalgebra::linalg::Cholesky::new(ia + ib)
        .ok_or(EstimatorError::NumericalFailure("summed information"))?;
    let weight = fast_weight(log_det_pa, log_det_pb, log_det_of(&sum));
    let (p, _) = spd_inverse(&(ia * weight + ib * (1.0 - weight)), "fused covariance")?;
    let p = (p + p.transpose()) * 0.5;
    let mean = p * (ia * xa * weight + ib * xb * (1.0 - weight));
    if !mean.iter().all(|v| v.is_finite()) {
        return Err(EstimatorError::NumericalFailure("fused mean"));
    }
    Ok(Intersection {
        mean,
        covariance: p,
        weight,
    })
}

/// A filter that shares its estimate and fuses the estimates others share
/// with it by covariance intersection (a team's `ci` rule).
pub trait EstimateFusion {
    /// The estimate as shared: the state mean and covariance.
    type Shared: Copy;

    /// The current posterior, as it would be sent.
    fn shared(&self) -> Self::Shared;

    /// Fuses `other`, an estimate taken `lag_steps` steps ago (predicted
    /// forward by this filter's motion model first), into the current
    /// posterior by [`intersect`], and returns the weight `ω` given to this
    /// filter's own estimate. On an error the filter is left as it was.
    fn fuse_shared(&mut self, other: &Self::Shared, lag_steps: u32)
    -> Result<Real, EstimatorError>;
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Matrix2, Vector2};

    #[test]
    fn the_weight_is_the_improved_fast_one_and_the_result_is_consistent() {
        let (xa, pa) = (Vector2::new(1.0, 0.0), Matrix2::new(1.0, 0.3, 0.3, 2.0));
        let (xb, pb) = (Vector2::new(0.0, 1.0), Matrix2::new(3.0, -0.5, -0.5, 0.5));
        let f = intersect(&xa, &pa, &xb, &pb).unwrap();
        let ia = pa.try_inverse().unwrap();
        let ib = pb.try_inverse().unwrap();
        // Fränken & Hüpper's formula with plain determinants.
        let (da, db, ds) = (ia.determinant(), ib.determinant(), (ia + ib).determinant());
        let want = (ds - db + da) / (2.0 * ds);
        assert!((f.weight - want).abs() < 1e-5, "{} vs {want}", f.weight);
        // It is close to the weight that minimises det P: within 2 % of
        // the best determinant on a fine grid.
        let det = |w: Real| {
            (ia * w + ib * (1.0 - w))
                .try_inverse()
                .unwrap()
                .determinant()
        };
        let best = (0..=1000)
            .map(|i| det(i as Real / 1000.0))
            .fold(Real::INFINITY, Real::min);
        assert!(
            f.covariance.determinant() <= 1.02 * best,
            "{}",
            f.covariance
        );
        // Consistency whatever the correlation: never more confident than
        // independent fusion, P⁻¹ ≤ P_a⁻¹ + P_b⁻¹.
        let gap = ia + ib - f.covariance.try_inverse().unwrap();
        assert!(
            gap.symmetric_eigenvalues().iter().all(|&e| e >= -1e-4),
            "{gap}"
        );
        assert!((0.0..=1.0).contains(&f.weight));
    }

    #[test]
    fn large_information_does_not_overflow() {
        // Information of 1e8 per axis in 7 dimensions: det = 1e56, beyond f32.
        let x = SVector::<Real, 7>::zeros();
        let pa = SMatrix::<Real, 7, 7>::identity() * 1e-8;
        let pb = SMatrix::<Real, 7, 7>::identity() * 2e-8;
        let f = intersect(&x, &pa, &x, &pb).unwrap();
        assert!(f.weight > 0.5 && f.weight <= 1.0, "{}", f.weight);
        assert!(f.covariance.iter().all(|v| v.is_finite()));
    }

    #[test]
    fn an_estimate_fused_with_itself_is_itself() {
        let (x, p) = (Vector2::new(3.0, -1.0), Matrix2::new(2.0, 0.5, 0.5, 1.0));
        let f = intersect(&x, &p, &x, &p).unwrap();
        assert!((f.mean - x).norm() < 1e-5, "{}", f.mean);
        assert!((f.covariance - p).norm() < 1e-4, "{}", f.covariance);
    }

    #[test]
    fn a_far_better_estimate_takes_the_weight() {
        let (xa, pa) = (Vector2::new(0.0, 0.0), Matrix2::identity() * 100.0);
        let (xb, pb) = (Vector2::new(1.0, 1.0), Matrix2::identity() * 0.01);
        let f = intersect(&xa, &pa, &xb, &pb).unwrap();
        assert!(f.weight < 0.01, "{}", f.weight);
        assert!((f.mean - xb).norm() < 1e-2);
    }

    #[test]
    fn bad_inputs_are_errors_that_name_them() {
        let (x, p) = (Vector2::new(0.0, 0.0), Matrix2::identity());
        let singular = Matrix2::new(1.0, 1.0, 1.0, 1.0);
        assert_eq!(
            intersect(&x, &singular, &x, &p),
            Err(EstimatorError::NumericalFailure("own covariance"))
        );
        assert_eq!(
            intersect(&x, &p, &x, &singular),
            Err(EstimatorError::NumericalFailure("shared covariance"))
        );
        let nan = Vector2::new(Real::NAN, 0.0);
        assert_eq!(
            intersect(&x, &p, &nan, &p),
            Err(EstimatorError::NumericalFailure("shared estimate mean"))
        );
    }
}
