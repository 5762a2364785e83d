//! Fast, branch-free `exp`, sigmoid and tanh for the LSTM gates.
//!
//! They are branch-free, so that loops over slices vectorise. `exp` uses the
//! Cephes range reduction and polynomial (relative error below 2e-7 on
//! [−87, 88]); inputs beyond are clamped, so saturated gates give exactly 0
//! or 1 and never NaN.

const LOG2E: f32 = core::f32::consts::LOG2_E;
const LN2_HI: f32 = 0.693_359_4;
const LN2_LO: f32 = -2.121_944_4e-4;
/// 1.5 · 2^23: adding it rounds to an integer held in the low mantissa bits.
const ROUND_MAGIC: f32 = 12_582_912.0;
const MAGIC_BITS: u32 = 0x4B40_0000;

/// `e^x`, clamped to the finite, normal range of `f32`.
#[inline(always)]
pub fn exp(x: f32) -> f32 {
    let x = x.clamp(-87.0, 88.0);
    let shifted = x * LOG2E + ROUND_MAGIC;
    let n = shifted - ROUND_MAGIC;
    let r = x - n * LN2_HI - n * LN2_LO;
    let r2 = r * r;
    let p = ((((1.987_569_1e-4 * r + 1.398_199_9e-3) * r + 8.333_452e-3) * r + 4.166_579_6e-2) * r
        + 1.666_666_5e-1)
        * r
        + 0.5;
    let poly = p * r2 + r + 1.0;
    // 2^n from n's integer bits: (n + 127) << 23.
    let n_bits = shifted.to_bits().wrapping_sub(MAGIC_BITS);
    let scale = f32::from_bits(n_bits.wrapping_add(127) << 23);
    poly * scale
}

/// The logistic function `1 / (1 + e^−x)`.
#[inline(always)]
pub fn sigmoid(x: f32) -> f32 {
    1.0 / (1.0 + exp(-x))
}

/// `tanh x = 2 σ(2x) − 1` (absolute error about 1e-7).
#[inline(always)]
pub fn tanh(x: f32) -> f32 {
    2.0 * sigmoid(2.0 * x) - 1.0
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
