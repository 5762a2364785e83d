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
//! `P_b` bound their errors, `P` bounds the fused one. [`intersect`] takes
//! the `ω` that minimises `tr P` (the usual choice) by a golden-section
//! search of [`SEARCH_STEPS`] steps, with no heap, so the fusion runs on
//! the vehicle. A team's `ci` rule runs it on each agent's own filter with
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
//! assert!((fused.weight - 0.5).abs() < 1e-3);
//! assert!(fused.covariance.trace() < pa.trace() && fused.covariance.trace() < pb.trace());
//! # Ok::<(), bn_estimators::EstimatorError>(())
//! ```

use nalgebra::{SMatrix, SVector};

use crate::error::EstimatorError;
use crate::math::Real;

/// Steps of the golden-section search for `ω` (each shrinks the interval
/// by 0.618: `ω` to within 0.618²⁰ ≈ 7·10⁻⁵ of the minimiser).
pub const SEARCH_STEPS: usize = 20;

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

/// The inverse of a symmetric positive definite matrix (Cholesky), or an
/// error naming `what`.
fn spd_inverse<const N: usize>(
    m: &SMatrix<Real, N, N>,
    what: &'static str,
) -> Result<SMatrix<Real, N, N>, EstimatorError> {
    let inverse = nalgebra::linalg::Cholesky::new(*m)
        .ok_or(EstimatorError::NumericalFailure(what))?
        .inverse();
    if inverse.iter().all(|v| v.is_finite()) {
        Ok(inverse)
    } else {
        Err(EstimatorError::NumericalFailure(what))
    }
}

/// The covariance intersection of `(x_a, P_a)` and `(x_b, P_b)` with the
/// trace-minimising weight (see the module docs). Both covariances must be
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
    let ia = spd_inverse(pa, "own covariance")?;
    let ib = spd_inverse(pb, "shared covariance")?;
    let fused_covariance = |w: Real| spd_inverse(&(ia * w + ib * (1.0 - w)), "fused covariance");
    let cost = |w: Real| fused_covariance(w).map_or(Real::INFINITY, |p| p.trace());
    // Golden-section search on [0, 1]; tr P(ω) is convex in ω.
    let ratio: Real = 0.618_034;
    let (mut lo, mut hi) = (0.0 as Real, 1.0 as Real);
    let (mut c, mut d) = (hi - ratio * (hi - lo), lo + ratio * (hi - lo));
    let (mut fc, mut fd) = (cost(c), cost(d));
    for _ in 0..SEARCH_STEPS {
        if fc < fd {
            hi = d;
            (d, fd) = (c, fc);
            c = hi - ratio * (hi - lo);
            fc = cost(c);
        } else {
            lo = c;
            (c, fc) = (d, fd);
            d = lo + ratio * (hi - lo);
            fd = cost(d);
        }
    }
    let weight = 0.5 * (lo + hi);
    let p = fused_covariance(weight)?;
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
    fn the_weight_minimises_the_trace_and_the_result_is_consistent() {
        let (xa, pa) = (Vector2::new(1.0, 0.0), Matrix2::new(1.0, 0.3, 0.3, 2.0));
        let (xb, pb) = (Vector2::new(0.0, 1.0), Matrix2::new(3.0, -0.5, -0.5, 0.5));
        let f = intersect(&xa, &pa, &xb, &pb).unwrap();
        let ia = pa.try_inverse().unwrap();
        let ib = pb.try_inverse().unwrap();
        let trace = |w: Real| (ia * w + ib * (1.0 - w)).try_inverse().unwrap().trace();
        // No weight on a fine grid does better.
        for i in 0..=1000 {
            let w = i as Real / 1000.0;
            assert!(f.covariance.trace() <= trace(w) + 1e-5, "ω {w}");
        }
        // Consistency for every correlation: P − P_a-part is PSD in the
        // information sense, P⁻¹ ≤ P_a⁻¹ + P_b⁻¹ (never more confident
        // than independent fusion would be).
        let independent = ia + ib;
        let gap = independent - f.covariance.try_inverse().unwrap();
        assert!(
            gap.symmetric_eigenvalues().iter().all(|&e| e >= -1e-4),
            "{gap}"
        );
        assert!((0.0..=1.0).contains(&f.weight));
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
