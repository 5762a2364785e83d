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
