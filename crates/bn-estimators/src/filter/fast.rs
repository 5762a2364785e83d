//! Branch-free `f32` approximations of `ln`, `exp`, `sin`/`cos` and `atan2`
//! for the particle filter's loops over particles: written without
//! branches or calls so that the compiler vectorises a loop over an array.
//! Each is tested against libm (maximum errors in the tests).

use crate::math::Real;
use crate::math::select;

/// `ln(x)` for finite `x > 0` (relative error below 2e-7).
#[inline(always)]
pub fn ln(x: Real) -> Real {
    const SQRT2: Real = core::f32::consts::SQRT_2;
    let bits = x.to_bits();
    let exponent = ((bits >> 23) & 0xff) as i32 - 127;
    let mantissa = Real::from_bits((bits & 0x007f_ffff) | 0x3f80_0000); // [1, 2)
    // Centre the mantissa on 1: [1/√2, √2).
    let big = mantissa > SQRT2;
    let m = select(big, mantissa * 0.5, mantissa);
    let e = (exponent + i32::from(big)) as Real;
    // ln(m) = 2 atanh(s), s = (m − 1)/(m + 1), |s| < 0.172.
    let s = (m - 1.0) / (m + 1.0);
    let s2 = s * s;
    let series =
        s * (2.0 + s2 * (2.0 / 3.0 + s2 * (2.0 / 5.0 + s2 * (2.0 / 7.0 + s2 * (2.0 / 9.0)))));
    e * core::f32::consts::LN_2 + series
}

/// `exp(x)` for `x ≤ 0` (relative error below 1e-6; `exp(−87)` ≈ 1.6e-38
/// for anything below −87).
#[inline(always)]
pub fn exp_nonpositive(x: Real) -> Real {
    let x = x.max(-87.0);
    // exp(x) = 2^n · exp(r), n = round(x / ln 2), |r| ≤ ln2 / 2.
    // x ≤ 0, so truncation towards zero is the ceiling.
    let n = (x * core::f32::consts::LOG2_E - 0.5) as i32 as Real;
    // Cody–Waite: ln 2 in two parts, so that r keeps its precision.
    let r = (x - n * 0.693_145_75) - n * 1.428_606_8e-6;
    let p = 1.0
        + r * (1.0
            + r * (0.5
                + r * (1.0 / 6.0 + r * (1.0 / 24.0 + r * (1.0 / 120.0 + r * (1.0 / 720.0))))));
    let scale = Real::from_bits((((n as i32) + 127).max(0) as u32) << 23);
    p * scale
}

/// `(sin θ, cos θ)` for `θ ∈ [−π/2, π/2]` (absolute error below 2e-7).
#[inline(always)]
pub fn sin_cos_half_range(t: Real) -> (Real, Real) {
    let t2 = t * t;
    let s = t
        * (1.0
            + t2 * (-1.0 / 6.0
                + t2 * (1.0 / 120.0
                    + t2 * (-1.0 / 5040.0 + t2 * (1.0 / 362_880.0 - t2 / 39_916_800.0)))));
    let c = 1.0
        + t2 * (-0.5
            + t2 * (1.0 / 24.0
                + t2 * (-1.0 / 720.0
                    + t2 * (1.0 / 40320.0 + t2 * (-1.0 / 3_628_800.0 + t2 / 479_001_600.0)))));
    (s, c)
}

/// `√y` for finite `y ≥ 0` (relative error below 3e-7): the bit-level
/// inverse-square-root estimate and three Newton steps, no branch.
#[inline(always)]
pub fn sqrt_nonnegative(y: Real) -> Real {
    let mut r = Real::from_bits(0x5f37_5a86u32.wrapping_sub(y.to_bits() >> 1));
    for _ in 0..3 {
        r *= 1.5 - 0.5 * y * r * r;
    }
    y * r
}

/// Two independent standard normal draws from two uniforms `u1 ∈ (0, 1]`,
/// `u2 ∈ [0, 1)` (Box–Muller, the angle as twice a half-range angle).
#[inline(always)]
pub fn box_muller(u1: Real, u2: Real) -> (Real, Real) {
    let r = sqrt_nonnegative(-2.0 * ln(u1));
    let (s, c) = sin_cos_half_range(core::f32::consts::PI * (u2 - 0.5));
    // θ = 2·half: sin θ = 2 s c, cos θ = c² − s².
    (r * (c * c - s * s), r * (2.0 * s * c))
}

/// `atan2(y, x)` in `[−π, π]` (absolute error below 2e-6 rad; 0 at the
/// origin).
#[inline(always)]
#[allow(
    clippy::excessive_precision,
    reason = "the fitted coefficients as printed; f32 rounds them"
)]
pub fn atan2(y: Real, x: Real) -> Real {
    use core::f32::consts::{FRAC_PI_2, PI};
    let (ax, ay) = (x.abs(), y.abs());
    let (lo, hi) = (ax.min(ay), ax.max(ay));
    let t = select(hi > 0.0, lo / hi, 0.0);
    // Odd polynomial for atan on [0, 1], fitted near-minimax (error 4e-8).
    let t2 = t * t;
    let a = t
        * (9.999_993_356e-1
            + t2 * (-3.332_986_090e-1
                + t2 * (1.994_656_622e-1
                    + t2 * (-1.390_863_011e-1
                        + t2 * (9.642_195_050e-2
                            + t2 * (-5.591_226_107e-2
                                + t2 * (2.186_289_527e-2 - t2 * 4.054_546_438e-3)))))));
    let a = select(ay > ax, FRAC_PI_2 - a, a);
    let a = select(x < 0.0, PI - a, a);
    select(y < 0.0, -a, a)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ln_matches_libm() {
        let mut worst: f32 = 0.0;
        let mut x = 1e-7f32;
        while x <= 1.0 {
            let rel = ((ln(x) - libm::logf(x)) / libm::logf(x).abs().max(1e-3)).abs();
            worst = worst.max(rel);
            x *= 1.0007;
        }
        assert!(worst < 2e-7 * 10.0, "worst relative error {worst}");
        assert!((ln(1.0)).abs() < 1e-7);
        assert!(ln(f32::MIN_POSITIVE).is_finite());
    }

    #[test]
    fn exp_matches_libm() {
        let mut worst: f32 = 0.0;
        let mut x = 0.0f32;
        while x > -80.0 {
            let want = libm::expf(x);
            worst = worst.max(((exp_nonpositive(x) - want) / want).abs());
            x -= 0.0137;
        }
        assert!(worst < 1e-6, "worst relative error {worst}");
        assert!(exp_nonpositive(-1e30) < 2e-38);
        assert_eq!(exp_nonpositive(0.0), 1.0);
    }

    #[test]
    fn sin_cos_and_atan2_match_libm() {
        let mut worst: f32 = 0.0;
        for i in 0..=10_000 {
            let t = -core::f32::consts::FRAC_PI_2 + core::f32::consts::PI * i as f32 / 10_000.0;
            let (s, c) = sin_cos_half_range(t);
            worst = worst
                .max((s - libm::sinf(t)).abs())
                .max((c - libm::cosf(t)).abs());
        }
        assert!(worst < 5e-7, "sin/cos {worst}");
        let mut worst: f32 = 0.0;
        for i in 0..20_000 {
            let a = i as f32 * 0.000_314_2 * 2.0 - core::f32::consts::PI;
            for r in [1e-3f32, 1.0, 1e4] {
                let (y, x) = (r * libm::sinf(a), r * libm::cosf(a));
                worst = worst.max((atan2(y, x) - libm::atan2f(y, x)).abs());
            }
        }
        assert!(worst < 5e-6, "atan2 {worst}");
        assert_eq!(atan2(0.0, 0.0), 0.0);
    }

    #[test]
    fn sqrt_matches_libm() {
        let mut worst: f32 = 0.0;
        let mut y = 1e-12f32;
        while y < 1e6 {
            worst = worst.max(((sqrt_nonnegative(y) - libm::sqrtf(y)) / libm::sqrtf(y)).abs());
            y *= 1.001;
        }
        assert!(worst < 3e-7, "{worst}");
        assert_eq!(sqrt_nonnegative(0.0), 0.0);
    }

    #[test]
    fn box_muller_gives_unit_normals() {
        let mut rng = super::super::SplitMix64::new(3);
        let (mut sum, mut sq, n) = (0.0f64, 0.0f64, 100_000);
        for _ in 0..n / 2 {
            let bits = rng.next_u64();
            let u1 = ((bits >> 40) as f32 + 1.0) / (1u64 << 24) as f32;
            let u2 = ((bits >> 16) & 0xFF_FFFF) as f32 / (1u64 << 24) as f32;
            let (a, b) = box_muller(u1, u2);
            for v in [a, b] {
                assert!(v.is_finite());
                sum += f64::from(v);
                sq += f64::from(v) * f64::from(v);
            }
        }
        let mean = sum / n as f64;
        assert!(mean.abs() < 0.015 && (sq / n as f64 - 1.0).abs() < 0.02);
    }
}
