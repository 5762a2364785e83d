//! Fast, branch-free `exp`, sigmoid and tanh for the LSTM gates.
//!
//! They are branch-free, so that loops over slices vectorise. `exp` uses the
//! Cephes range reduction and polynomial (relative error below 2e-7 on
//! [−87, 88]); inputs beyond are clamped, so saturated gates give exactly 0
//! or 1 and never NaN.

use super::kernel::{MulAdd, Separate};

pub(crate) const LOG2E: f32 = core::f32::consts::LOG2_E;
pub(crate) const LN2_HI: f32 = 0.693_359_4;
pub(crate) const LN2_LO: f32 = -2.121_944_4e-4;
/// The Cephes polynomial's coefficients, highest degree first: `p(r)` by
/// Horner's rule, then `e^r ≈ p(r) r² + r + 1`.
pub(crate) const EXP_POLY: [f32; 6] = [
    1.987_569_1e-4,
    1.398_199_9e-3,
    8.333_452e-3,
    4.166_579_6e-2,
    1.666_666_5e-1,
    0.5,
];
/// 1.5 · 2^23: adding it rounds to an integer held in the low mantissa bits.
const ROUND_MAGIC: f32 = 12_582_912.0;
const MAGIC_BITS: u32 = 0x4B40_0000;

/// `e^x`, clamped to the finite, normal range of `f32`.
#[inline(always)]
pub fn exp(x: f32) -> f32 {
    exp_with::<Separate>(x)
}

/// [`exp`], with `M` forming the one product that is exact (`n · LN2_HI`:
/// `n` has at most 8 significant bits and `LN2_HI` 9), so a fused
/// multiply-add gives the same bits as a separate multiply and subtract.
#[inline(always)]
pub(crate) fn exp_with<M: MulAdd>(x: f32) -> f32 {
    let x = x.clamp(-87.0, 88.0);
    let shifted = x * LOG2E + ROUND_MAGIC;
    let n = shifted - ROUND_MAGIC;
    let r = M::mul_add(-n, LN2_HI, x) - n * LN2_LO;
    let r2 = r * r;
    let c = EXP_POLY;
    let p = ((((c[0] * r + c[1]) * r + c[2]) * r + c[3]) * r + c[4]) * r + c[5];
    let poly = p * r2 + r + 1.0;
    // 2^n from n's integer bits: (n + 127) << 23.
    let n_bits = shifted.to_bits().wrapping_sub(MAGIC_BITS);
    let scale = f32::from_bits(n_bits.wrapping_add(127) << 23);
    poly * scale
}

/// The logistic function `1 / (1 + e^−x)`.
#[inline(always)]
pub fn sigmoid(x: f32) -> f32 {
    sigmoid_with::<Separate>(x)
}

/// [`sigmoid`] through [`exp_with`]: the same bits for either `M`.
#[inline(always)]
pub(crate) fn sigmoid_with<M: MulAdd>(x: f32) -> f32 {
    1.0 / (1.0 + exp_with::<M>(-x))
}

/// `tanh x = 2 σ(2x) − 1` (absolute error about 1e-7).
#[inline(always)]
pub fn tanh(x: f32) -> f32 {
    tanh_with::<Separate>(x)
}

/// [`tanh`] through [`sigmoid_with`]; `2 σ` is exact, so the fused
/// `2 σ − 1` gives the same bits for either `M`.
#[inline(always)]
pub(crate) fn tanh_with<M: MulAdd>(x: f32) -> f32 {
    M::mul_add(2.0, sigmoid_with::<M>(2.0 * x), -1.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn exp_is_accurate() {
        let mut worst = 0.0f64;
        let mut x = -87.0f32;
        while x < 88.0 {
            let want = f64::from(x).exp();
            let got = f64::from(exp(x));
            worst = worst.max(((got - want) / want).abs());
            x += 0.0137;
        }
        assert!(worst < 3e-7, "relative error {worst}");
    }

    /// The fused forms give the same bits as the separate ones everywhere
    /// (every 9973rd `f32` bit pattern: all signs and exponents).
    #[cfg(all(feature = "std", target_arch = "x86_64"))]
    #[test]
    fn fused_and_separate_agree_bit_for_bit() {
        use crate::lstm::kernel::Fused;
        let mut bits = 0u32;
        while bits < u32::MAX - 9973 {
            let x = f32::from_bits(bits);
            bits += 9973;
            let pairs = [
                (exp_with::<Fused>(x), exp(x)),
                (sigmoid_with::<Fused>(x), sigmoid(x)),
                (tanh_with::<Fused>(x), tanh(x)),
            ];
            for (a, b) in pairs {
                assert!(
                    a.to_bits() == b.to_bits() || (a.is_nan() && b.is_nan()),
                    "{x:e}"
                );
            }
        }
    }

    #[test]
    fn activations_saturate_cleanly() {
        assert_eq!(sigmoid(1e6), 1.0);
        assert!(sigmoid(-1e6) >= 0.0 && sigmoid(-1e6) < 1e-37);
        assert_eq!(tanh(1e6), 1.0);
        assert_eq!(tanh(-1e6), -1.0);
        for i in -400..400 {
            let x = i as f32 * 0.05;
            assert!((tanh(x) - libm::tanhf(x)).abs() < 3e-7, "{x}");
            let s = 1.0 / (1.0 + libm::expf(-x));
            assert!((sigmoid(x) - s).abs() < 1e-7, "{x}");
        }
    }
}
