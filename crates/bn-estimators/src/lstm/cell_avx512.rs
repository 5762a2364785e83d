//! The cell update ([`update_cell`](super::kernel::update_cell)) written
//! with AVX-512 intrinsics: the same value, bit for bit, in fewer
//! instructions, with the activation chains of four vectors interleaved.
//!
//! Profiled at H = 64 (batched), the cell update took about a third of the
//! time although it is a small part of the arithmetic: each activation is a
//! chain of about 27 dependent vector operations, and the compiled loops ran
//! one chain after another. Here every step of the activation is applied to
//! four vectors before the next step, and two steps of [`exp`](super::exp)
//! use AVX-512 instructions that give the same bits with fewer operations:
//!
//! - `n = round(a·log2 e)` by `vrndscaleps` (round to nearest even) instead
//!   of adding and subtracting `1.5·2^23`: both round the same `f32` to the
//!   nearest integer, ties to even (`|a·log2 e| < 2^22`).
//! - `p · 2^n` by `vscalefps` instead of building `2^n` from the integer
//!   bits and multiplying: after the clamp `n ∈ [−126, 127]` and `p ∈ [0.7,
//!   1.42]`, so the product is a normal number and both forms are exact.
//!
//! Everything else is the same operation in the same order as
//! [`sigmoid_with`](super::activation::sigmoid_with) with fused
//! multiply-adds, so the cell and hidden states equal the portable update's
//! (tested in `tests` below, and over the batched kernel by the batch-1
//! agreement tests).

#![allow(unsafe_code)]

use core::arch::x86_64::{
    __m512, _MM_FROUND_NO_EXC, _MM_FROUND_TO_NEAREST_INT, _mm512_add_ps, _mm512_div_ps,
    _mm512_fmadd_ps, _mm512_fnmadd_ps, _mm512_loadu_ps, _mm512_max_ps, _mm512_min_ps,
    _mm512_mul_ps, _mm512_roundscale_ps, _mm512_scalef_ps, _mm512_set1_ps, _mm512_storeu_ps,
    _mm512_sub_ps,
};

use super::activation::{EXP_POLY, LN2_HI, LN2_LO, LOG2E};
use super::kernel::{CellUpdate, Fused, update_cell};

/// Lanes per vector.
const L: usize = 16;

/// [`update_cell_avx512`] as a [`CellUpdate`], for kernels compiled with
/// AVX-512F (only instantiated inside such functions, after detection).
pub(crate) struct Avx512Cell;

impl CellUpdate for Avx512Cell {
    #[inline(always)]
    fn update(gates: &mut [f32], h: &mut [f32], c: &mut [f32]) {
        // SAFETY: this impl is used only by the `forward_avx512` /
        // `window_avx512` kernels, which run after AVX-512F, AVX2 and FMA
        // were detected.
        unsafe { update_cell_avx512(gates, h, c) }
    }
}

/// `σ(s·x[k])` for four vectors at once, each step applied to all four:
/// `σ(y) = 1 / (1 + e^−y)` exactly as `sigmoid_with::<Fused>`. `s` is 1 or 2
/// (2 for `tanh = 2σ(2x) − 1`); the product `s·x` is rounded as the
/// portable code rounds `2.0 * x`.
#[target_feature(enable = "avx512f,avx2,fma")]
#[inline]
fn sigmoid_n<const N: usize>(x: [__m512; N], two: bool) -> [__m512; N] {
    let one = _mm512_set1_ps(1.0);
    let mut a = x;
    if two {
        let s = _mm512_set1_ps(2.0);
        for v in &mut a {
            *v = _mm512_mul_ps(s, *v);
        }
    }
    // a = clamp(−y, −87, 88); NaN stays NaN (the second operand of
    // max/min is returned when either is NaN, as `f32::clamp` keeps NaN).
    let (lo, hi, neg) = (
        _mm512_set1_ps(-87.0),
        _mm512_set1_ps(88.0),
        _mm512_set1_ps(-1.0),
    );
    for v in &mut a {
        *v = _mm512_min_ps(hi, _mm512_max_ps(lo, _mm512_mul_ps(neg, *v)));
    }
    let mut n = a;
    let log2e = _mm512_set1_ps(LOG2E);
    for (n, a) in n.iter_mut().zip(&a) {
        *n = _mm512_roundscale_ps::<{ _MM_FROUND_TO_NEAREST_INT | _MM_FROUND_NO_EXC }>(
            _mm512_mul_ps(*a, log2e),
        );
    }
    let mut r = a;
    let (hi_c, lo_c) = (_mm512_set1_ps(LN2_HI), _mm512_set1_ps(LN2_LO));
    for k in 0..N {
        r[k] = _mm512_sub_ps(
            _mm512_fnmadd_ps(n[k], hi_c, a[k]),
            _mm512_mul_ps(n[k], lo_c),
        );
    }
    let c0 = _mm512_set1_ps(EXP_POLY[0]);
    let mut p = [c0; N];
    for k in 0..N {
        p[k] = _mm512_add_ps(_mm512_mul_ps(c0, r[k]), _mm512_set1_ps(EXP_POLY[1]));
    }
    for &c in &EXP_POLY[2..] {
        let c = _mm512_set1_ps(c);
        for k in 0..N {
            p[k] = _mm512_add_ps(_mm512_mul_ps(p[k], r[k]), c);
        }
    }
    let mut out = p;
    for k in 0..N {
        let r2 = _mm512_mul_ps(r[k], r[k]);
        let poly = _mm512_add_ps(_mm512_add_ps(_mm512_mul_ps(p[k], r2), r[k]), one);
        let e = _mm512_scalef_ps(poly, n[k]);
        out[k] = _mm512_div_ps(one, _mm512_add_ps(one, e));
    }
    out
}

/// `2σ − 1` as one fused multiply-add (exact, as in `tanh_with`).
#[target_feature(enable = "avx512f,avx2,fma")]
#[inline]
fn tanh_from_sigmoid(s: __m512) -> __m512 {
    _mm512_fmadd_ps(_mm512_set1_ps(2.0), s, _mm512_set1_ps(-1.0))
}

/// The cell update of one window (`gates` `[i f g o]`, `4H`; `h`, `c` `H`),
/// the same bits as `update_cell::<Fused>`; hidden sizes that are not a
/// multiple of 16 take that function itself.
///
#[target_feature(enable = "avx512f,avx2,fma")]
#[inline]
pub(crate) fn update_cell_avx512(gates: &mut [f32], h: &mut [f32], c: &mut [f32]) {
    let hidden = h.len();
    if !hidden.is_multiple_of(L) || gates.len() < 4 * hidden || c.len() < hidden {
        update_cell::<Fused>(gates, h, c);
        return;
    }
    let blocks = hidden / L;
    let gp = gates.as_mut_ptr();
    let (cp, hp) = (c.as_mut_ptr(), h.as_mut_ptr());
    // SAFETY: every offset below is `< 4H` in `gates` and `< H` in `c`, `h`
    // (blocks of 16 inside lengths checked above); AVX-512F is the caller's.
    unsafe {
        let mut k = 0;
        while k < blocks {
            // Two blocks at a time (the second repeats the first at the end).
            let at = [k * L, (k + 1).min(blocks - 1) * L];
            let mut z = [_mm512_set1_ps(0.0); 8];
            for b in 0..2 {
                z[4 * b] = _mm512_loadu_ps(gp.add(at[b]));
                z[4 * b + 1] = _mm512_loadu_ps(gp.add(hidden + at[b]));
                z[4 * b + 2] = _mm512_loadu_ps(gp.add(3 * hidden + at[b]));
                z[4 * b + 3] = _mm512_mul_ps(
                    _mm512_set1_ps(2.0),
                    _mm512_loadu_ps(gp.add(2 * hidden + at[b])),
                );
            }
            let s = sigmoid_n(z, false);
            for b in 0..2.min(blocks - k) {
                let s = &s[4 * b..4 * b + 4];
                let tanh_g = tanh_from_sigmoid(s[3]);
                let c_old = _mm512_loadu_ps(cp.add(at[b]));
                let c_new = _mm512_add_ps(_mm512_mul_ps(s[1], c_old), _mm512_mul_ps(s[0], tanh_g));
                _mm512_storeu_ps(cp.add(at[b]), c_new);
                _mm512_storeu_ps(gp.add(3 * hidden + at[b]), s[2]);
            }
            k += 2;
        }
        let mut k = 0;
        while k < blocks {
            // Four blocks of tanh c at a time (fewer at the end: the spare
            // lanes repeat the last block and are not stored).
            let mut idx = [0usize; 4];
            let mut cv = [_mm512_set1_ps(0.0); 4];
            for b in 0..4 {
                idx[b] = (k + b).min(blocks - 1) * L;
                cv[b] = _mm512_loadu_ps(cp.add(idx[b]));
            }
            let s = sigmoid_n(cv, true);
            for b in 0..4.min(blocks - k) {
                let o = _mm512_loadu_ps(gp.add(3 * hidden + idx[b]));
                _mm512_storeu_ps(hp.add(idx[b]), _mm512_mul_ps(o, tanh_from_sigmoid(s[b])));
            }
            k += 4;
        }
    }
}

#[cfg(all(test, feature = "std"))]
mod tests {
    use super::*;
    use alloc::vec;
    use alloc::vec::Vec;

    /// Deterministic values spread over the activations' whole range,
    /// saturation, signed zeros and the clamp's edges included.
    fn values(n: usize, seed: u32) -> Vec<f32> {
        let mut s = seed.wrapping_mul(2_654_435_761).wrapping_add(1);
        let edges = [
            0.0, -0.0, 87.0, -87.0, 88.0, -88.0, 44.0, -44.0, 1e-30, -1e-30, 200.0,
        ];
        (0..n)
            .map(|i| {
                s ^= s << 13;
                s ^= s >> 17;
                s ^= s << 5;
                match i % 7 {
                    0 => edges[(s as usize) % edges.len()],
                    1 => f32::from_bits(s & 0x7fff_ffff) * if s & 1 == 0 { 1.0 } else { -1.0 },
                    _ => (s as f32 / u32::MAX as f32 - 0.5) * 40.0,
                }
            })
            .filter(|v| v.is_finite())
            .collect()
    }

    #[test]
    fn the_avx512_cell_update_equals_the_portable_one_bit_for_bit() {
        if !(std::is_x86_feature_detected!("avx512f") && std::is_x86_feature_detected!("fma")) {
            return;
        }
        for hidden in [16usize, 32, 48, 64, 80, 128, 20, 3] {
            for seed in 0..200u32 {
                let g = values(4 * hidden + 8, seed);
                let cv = values(hidden + 8, seed + 1000);
                let (mut g1, mut c1, mut h1) = (
                    g[..4 * hidden].to_vec(),
                    cv[..hidden].to_vec(),
                    vec![0.0; hidden],
                );
                let (mut g2, mut c2, mut h2) = (g1.clone(), c1.clone(), h1.clone());
                update_cell::<Fused>(&mut g1, &mut h1, &mut c1);
                // SAFETY: AVX-512F and FMA detected above.
                unsafe { update_cell_avx512(&mut g2, &mut h2, &mut c2) };
                for (a, b) in c1.iter().zip(&c2).chain(h1.iter().zip(&h2)) {
                    assert!(
                        a.to_bits() == b.to_bits() || (a.is_nan() && b.is_nan()),
                        "H {hidden} seed {seed}: {a:e} vs {b:e}"
                    );
                }
            }
        }
    }

    /// The two replaced steps of `exp` over every 997th `f32` bit pattern
    /// (every pattern with `BN_EXHAUSTIVE_ACTIVATIONS=1`, about a minute in
    /// release): the whole activation agrees with the portable sigmoid and
    /// tanh.
    #[test]
    fn the_avx512_activations_equal_the_portable_ones_bit_for_bit() {
        use crate::lstm::activation::{sigmoid_with, tanh_with};
        if !(std::is_x86_feature_detected!("avx512f") && std::is_x86_feature_detected!("fma")) {
            return;
        }
        #[target_feature(enable = "avx512f,avx2,fma")]
        fn check(xs: &[f32; 64]) {
            let mut v = [_mm512_set1_ps(0.0); 4];
            for k in 0..4 {
                // SAFETY: 64 floats.
                v[k] = unsafe { _mm512_loadu_ps(xs.as_ptr().add(k * L)) };
            }
            let (mut s1, mut s2) = ([0.0f32; 64], [0.0f32; 64]);
            let (a, b) = (sigmoid_n(v, false), sigmoid_n(v, true));
            for k in 0..4 {
                // SAFETY: 64 floats each.
                unsafe {
                    _mm512_storeu_ps(s1.as_mut_ptr().add(k * L), a[k]);
                    _mm512_storeu_ps(s2.as_mut_ptr().add(k * L), tanh_from_sigmoid(b[k]));
                }
            }
            for l in 0..64 {
                let (want_s, want_t) = (sigmoid_with::<Fused>(xs[l]), tanh_with::<Fused>(xs[l]));
                for (got, want) in [(s1[l], want_s), (s2[l], want_t)] {
                    assert!(
                        got.to_bits() == want.to_bits() || (got.is_nan() && want.is_nan()),
                        "x {:e}: {got:e} vs {want:e}",
                        xs[l]
                    );
                }
            }
        }
        let stride = if std::env::var_os("BN_EXHAUSTIVE_ACTIVATIONS").is_some() {
            1
        } else {
            997
        };
        let mut xs = [0.0f32; 64];
        let mut filled = 0;
        let mut bits = 0u64;
        while bits <= u64::from(u32::MAX) {
            xs[filled] = f32::from_bits(bits as u32);
            filled += 1;
            if filled == 64 {
                // SAFETY: AVX-512F and FMA detected above.
                unsafe { check(&xs) };
                filled = 0;
            }
            bits += stride;
        }
    }
}
