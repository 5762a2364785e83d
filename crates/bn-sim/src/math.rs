//! World-frame vector alias and conversions to the estimators' `f32`.

/// A 2-vector in the world frame, in `f64`.
pub type Vec2 = nalgebra::Vector2<f64>;

/// Converts a world vector to the estimators' `f32`.
#[inline]
pub fn to_f32(v: &Vec2) -> bn_estimators::math::Vec2 {
    bn_estimators::math::Vec2::new(v.x as f32, v.y as f32)
}

/// Converts an estimator vector to the world's `f64`.
#[inline]
pub fn to_f64(v: &bn_estimators::math::Vec2) -> Vec2 {
    Vec2::new(f64::from(v.x), f64::from(v.y))
}

/// `if c { a } else { b }` on the bits, without a branch (the `f64` twin of
/// [`bn_estimators::math::select`]), for loops over lanes that vectorise.
#[inline(always)]
pub fn select(c: bool, a: f64, b: f64) -> f64 {
    let m = u64::from(c).wrapping_neg();
    f64::from_bits((a.to_bits() & m) | (b.to_bits() & !m))
}
