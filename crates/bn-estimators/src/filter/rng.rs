//! A small deterministic random stream for the particle filter: the
//! estimator crate depends on nalgebra and libm alone, so it carries its
//! own.

use crate::math::Real;

/// SplitMix64 (Steele, Lea, Flood 2014): 64 bits of state, one multiply-xor
/// chain per draw, every seed a full-period stream. Normal draws by the
/// Box–Muller transform in `f32`.
///
/// ```
/// use bn_estimators::filter::SplitMix64;
/// let mut a = SplitMix64::new(7);
/// let mut b = SplitMix64::new(7);
/// assert_eq!(a.next_u64(), b.next_u64());
/// let u = a.uniform();
/// assert!((0.0..1.0).contains(&u));
/// ```
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SplitMix64 {
    state: u64,
}

impl SplitMix64 {
    /// The stream that starts from `seed`.
    pub const fn new(seed: u64) -> Self {
        Self { state: seed }
    }

    /// The next 64 random bits.
    #[inline]
    pub fn next_u64(&mut self) -> u64 {
        self.state = self.state.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.state;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// A uniform draw in `[0, 1)` with 24 random bits.
    #[inline]
    pub fn uniform(&mut self) -> Real {
        (self.next_u64() >> 40) as Real * (1.0 / (1u64 << 24) as Real)
    }

    /// Two independent standard normal draws (Box–Muller).
    #[inline]
    pub fn normal_pair(&mut self) -> [Real; 2] {
        let bits = self.next_u64();
        // u1 in (0, 1]: never log(0).
        let u1 = ((bits >> 40) as Real + 1.0) * (1.0 / (1u64 << 24) as Real);
        let u2 = ((bits >> 16) & 0xFF_FFFF) as Real * (1.0 / (1u64 << 24) as Real);
        let r = libm::sqrtf(-2.0 * libm::logf(u1));
        let (s, c) = libm::sincosf(core::f32::consts::TAU * u2);
        [r * c, r * s]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn normals_have_unit_variance() {
        let mut rng = SplitMix64::new(1);
        let n = 200_000;
        let (mut sum, mut sq) = (0.0f64, 0.0f64);
        for _ in 0..n / 2 {
            for v in rng.normal_pair() {
                assert!(v.is_finite());
                sum += f64::from(v);
                sq += f64::from(v) * f64::from(v);
            }
        }
        let mean = sum / n as f64;
        let var = sq / n as f64 - mean * mean;
        assert!(mean.abs() < 0.01, "{mean}");
        assert!((var - 1.0).abs() < 0.02, "{var}");
    }
}
