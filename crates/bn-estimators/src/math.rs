//! Scalar and vector aliases plus the small pieces of plane geometry that
//! every estimator and controller shares.

/// The scalar type of every estimator: `f32`, what a Cortex-M4F computes in
/// hardware.
pub type Real = f32;

/// A 2-vector in the world (or a rotated) frame.
pub type Vec2 = nalgebra::Vector2<Real>;

/// Rotates `v` clockwise by π/2: `[v_y, -v_x]`.
///
/// For the bearing `φ` this is the paper's `φ̄`; with `u = k_t φ̄` the agent
/// circles the target counter-clockwise.
///
/// ```
/// use bn_estimators::math::{perp_clockwise, Vec2};
/// assert_eq!(perp_clockwise(&Vec2::new(-1.0, 0.0)), Vec2::new(0.0, 1.0));
/// ```
#[inline]
pub fn perp_clockwise(v: &Vec2) -> Vec2 {
    Vec2::new(v.y, -v.x)
}

/// Applies the projector `Q(φ) = I − φ φᵀ` to `x` without forming the matrix.
///
/// `Q(φ) x` is the part of `x` across the line of sight `φ` (a unit vector).
#[inline]
pub fn project_across(bearing: &Vec2, x: &Vec2) -> Vec2 {
    x - bearing * bearing.dot(x)
}

/// `if c { a } else { b }` on the bits, without a branch: the same result,
/// in a form a loop over lanes vectorises as a blend.
///
/// ```
/// use bn_estimators::math::select;
/// assert_eq!(select(true, 1.0, 2.0), 1.0);
/// assert!(select(false, 1.0, f32::NAN).is_nan());
/// ```
#[inline(always)]
pub fn select(c: bool, a: f32, b: f32) -> f32 {
    let m = u32::from(c).wrapping_neg();
    f32::from_bits((a.to_bits() & m) | (b.to_bits() & !m))
}

/// True when both components are finite (neither NaN nor infinite).
#[inline]
pub fn is_finite(v: &Vec2) -> bool {
    v.x.is_finite() && v.y.is_finite()
}

/// `a` wrapped into `(−π, π]`, for angle differences (innovations).
///
/// ```
/// use bn_estimators::math::wrap_angle;
/// use core::f32::consts::PI;
/// assert!((wrap_angle(3.0 * PI / 2.0) + PI / 2.0).abs() < 1e-6);
/// assert_eq!(wrap_angle(0.25), 0.25);
/// ```
#[inline]
pub fn wrap_angle(a: Real) -> Real {
    use core::f32::consts::{PI, TAU};
    if (-PI..=PI).contains(&a) {
        return if a == -PI { PI } else { a };
    }
    let w = a - TAU * libm::floorf((a + PI) / TAU);
    if w <= -PI {
        w + TAU
    } else if w > PI {
        w - TAU
    } else {
        w
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn projector_kills_the_line_of_sight() {
        let phi = Vec2::new(0.6, 0.8);
        let q = project_across(&phi, &(phi * 3.0));
        assert!(q.norm() < 1e-6);
        let across = perp_clockwise(&phi);
        let q = project_across(&phi, &across);
        assert!((q - across).norm() < 1e-6);
    }

    #[test]
    fn clockwise_perpendicular_is_orthogonal_and_clockwise() {
        let phi = Vec2::new(0.6, 0.8);
        let bar = perp_clockwise(&phi);
        assert!(phi.dot(&bar).abs() < 1e-7);
        // z-component of phi x bar is negative for a clockwise turn.
        assert!(phi.x * bar.y - phi.y * bar.x < 0.0);
    }
}
