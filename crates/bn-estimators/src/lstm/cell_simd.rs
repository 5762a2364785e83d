//! The cell update ([`update_cell`](super::kernel::update_cell)) written
//! with AVX-512 and with AVX2 intrinsics: the same values, bit for bit, in
//! fewer instructions, with the activation chains of several vectors
//! interleaved.
//!
//! Profiled at H = 64 (batched, AVX-512), the cell update took about a
//! third of the time although it is a small part of the arithmetic: each
//! activation is a chain of about 27 dependent vector operations, and the
//! compiled loops ran one chain after another. Here every step of the
//! activation is applied to several vectors before the next step (the four
//! gates of two blocks of units with AVX-512's 32 registers, of one block
//! with AVX2's 16), and two steps of [`exp`](super::exp) use instructions
//! that give the same bits with fewer operations:
//!
//! - `n = round(a·log2 e)` by `vrndscaleps` / `vroundps` (round to nearest,
//!   ties to even) instead of adding and subtracting `1.5·2^23`: both round
//!   the same `f32` to the nearest integer, ties to even (`|a·log2 e| <
//!   2^22`).
//! - `p · 2^n` by `vscalefps` (AVX-512) instead of building `2^n` from the
//!   integer bits and multiplying: after the clamp `n ∈ [−126, 127]` and
//!   `p ∈ [0.7, 1.42]`, so the product is a normal number and both forms are
//!   exact. AVX2 builds `2^n` from `n` converted to an integer (exact: `n`
//!   is integral) and multiplies, as the portable code does.
//!
//! Everything else is the same operation in the same order as
//! [`sigmoid_with`](super::activation::sigmoid_with) with fused
//! multiply-adds, so the cell and hidden states equal the portable update's
//! (tested in `tests` below for both instruction sets, and over the batched
//! kernel by the batch-1 agreement tests).

#![allow(unsafe_code)]

use super::activation::{EXP_POLY, LN2_HI, LN2_LO, LOG2E};
use super::kernel::{CellUpdate, Fused, update_cell};

/// Defines the element-wise wrappers both instruction sets share, so that
/// the cell-update code below is written once.
macro_rules! vector_ops {
    ($feature:literal, $v:ty, $splat:ident, $load:ident, $store:ident, $add:ident, $sub:ident,
     $mul:ident, $div:ident, $fmadd:ident, $fnmadd:ident, $max:ident, $min:ident) => {
        /// Every lane `x`.
        #[target_feature(enable = $feature)]
        #[inline]
        pub(super) fn splat(x: f32) -> $v {
            $splat(x)
        }
        /// Loads a vector. # Safety: `p` points to `LANES` readable floats.
        #[target_feature(enable = $feature)]
        #[inline]
        pub(super) unsafe fn load(p: *const f32) -> $v {
            // SAFETY: the caller's promise.
            unsafe { $load(p) }
        }
        /// Stores a vector. # Safety: `p` points to `LANES` writable floats.
        #[target_feature(enable = $feature)]
        #[inline]
        pub(super) unsafe fn store(p: *mut f32, v: $v) {
            // SAFETY: the caller's promise.
            unsafe { $store(p, v) }
        }
        /// `a + b`.
        #[target_feature(enable = $feature)]
        #[inline]
        pub(super) fn add(a: $v, b: $v) -> $v {
            $add(a, b)
        }
        /// `a − b`.
        #[target_feature(enable = $feature)]
        #[inline]
        pub(super) fn sub(a: $v, b: $v) -> $v {
            $sub(a, b)
        }
        /// `a · b`.
        #[target_feature(enable = $feature)]
        #[inline]
        pub(super) fn mul(a: $v, b: $v) -> $v {
            $mul(a, b)
        }
        /// `a / b`.
        #[target_feature(enable = $feature)]
        #[inline]
        pub(super) fn div(a: $v, b: $v) -> $v {
            $div(a, b)
        }
        /// `a · b + c`, one rounding.
        #[target_feature(enable = $feature)]
        #[inline]
        pub(super) fn fmadd(a: $v, b: $v, c: $v) -> $v {
            $fmadd(a, b, c)
        }
        /// `c − a · b`, one rounding.
        #[target_feature(enable = $feature)]
        #[inline]
        pub(super) fn fnmadd(a: $v, b: $v, c: $v) -> $v {
            $fnmadd(a, b, c)
        }
        /// `max(a, b)`, `b` if either is NaN.
        #[target_feature(enable = $feature)]
        #[inline]
        pub(super) fn max(a: $v, b: $v) -> $v {
            $max(a, b)
        }
        /// `min(a, b)`, `b` if either is NaN.
        #[target_feature(enable = $feature)]
        #[inline]
        pub(super) fn min(a: $v, b: $v) -> $v {
            $min(a, b)
        }
    };
}

/// The vector operations the cell update needs, for AVX-512F.
mod avx512 {
    pub(super) use core::arch::x86_64::__m512 as V;
    use core::arch::x86_64::{
        _MM_FROUND_NO_EXC, _MM_FROUND_TO_NEAREST_INT, _mm512_add_ps, _mm512_div_ps,
        _mm512_fmadd_ps, _mm512_fnmadd_ps, _mm512_loadu_ps, _mm512_max_ps, _mm512_min_ps,
        _mm512_mul_ps, _mm512_roundscale_ps, _mm512_scalef_ps, _mm512_set1_ps, _mm512_storeu_ps,
        _mm512_sub_ps,
    };

    /// Lanes per vector.
    pub(super) const LANES: usize = 16;

    vector_ops!(
        "avx512f,avx2,fma",
        V,
        _mm512_set1_ps,
        _mm512_loadu_ps,
        _mm512_storeu_ps,
        _mm512_add_ps,
        _mm512_sub_ps,
        _mm512_mul_ps,
        _mm512_div_ps,
        _mm512_fmadd_ps,
        _mm512_fnmadd_ps,
        _mm512_max_ps,
        _mm512_min_ps
    );

    /// `x` rounded to the nearest integer, ties to even.
    #[target_feature(enable = "avx512f,avx2,fma")]
    #[inline]
    pub(super) fn round_even(x: V) -> V {
        _mm512_roundscale_ps::<{ _MM_FROUND_TO_NEAREST_INT | _MM_FROUND_NO_EXC }>(x)
    }

    /// `p · 2^n` for integral `n ∈ [−126, 127]`, exactly.
    #[target_feature(enable = "avx512f,avx2,fma")]
    #[inline]
    pub(super) fn scale2(p: V, n: V) -> V {
        _mm512_scalef_ps(p, n)
    }
}

/// The vector operations the cell update needs, for AVX2 + FMA.
mod avx2 {
    pub(super) use core::arch::x86_64::__m256 as V;
    use core::arch::x86_64::{
        _MM_FROUND_NO_EXC, _MM_FROUND_TO_NEAREST_INT, _mm256_add_epi32, _mm256_add_ps,
        _mm256_castsi256_ps, _mm256_cvtps_epi32, _mm256_div_ps, _mm256_fmadd_ps, _mm256_fnmadd_ps,
        _mm256_loadu_ps, _mm256_max_ps, _mm256_min_ps, _mm256_mul_ps, _mm256_round_ps,
        _mm256_set1_epi32, _mm256_set1_ps, _mm256_slli_epi32, _mm256_storeu_ps, _mm256_sub_ps,
    };

    /// Lanes per vector.
    pub(super) const LANES: usize = 8;

    vector_ops!(
        "avx2,fma",
        V,
        _mm256_set1_ps,
        _mm256_loadu_ps,
        _mm256_storeu_ps,
        _mm256_add_ps,
        _mm256_sub_ps,
        _mm256_mul_ps,
        _mm256_div_ps,
        _mm256_fmadd_ps,
        _mm256_fnmadd_ps,
        _mm256_max_ps,
        _mm256_min_ps
    );

    /// `x` rounded to the nearest integer, ties to even.
    #[target_feature(enable = "avx2,fma")]
    #[inline]
    pub(super) fn round_even(x: V) -> V {
        _mm256_round_ps::<{ _MM_FROUND_TO_NEAREST_INT | _MM_FROUND_NO_EXC }>(x)
    }

    /// `p · 2^n` for integral `n ∈ [−126, 127]`: `2^n` from its exponent
    /// bits `(n + 127) << 23`, then one (exact) multiplication.
    #[target_feature(enable = "avx2,fma")]
    #[inline]
    pub(super) fn scale2(p: V, n: V) -> V {
        let bits = _mm256_slli_epi32::<23>(_mm256_add_epi32(
            _mm256_cvtps_epi32(n),
            _mm256_set1_epi32(127),
        ));
        _mm256_mul_ps(p, _mm256_castsi256_ps(bits))
    }
}

/// Defines the cell update for one instruction set (`$isa`: the module of
/// vector operations; `$cb`: blocks of units per call of the first loop,
/// `$hb`: per call of the second).
macro_rules! cell_update {
    ($name:ident, $cell:ident, $feature:literal, $isa:ident, $cb:literal, $hb:literal) => {
        mod $name {
            use super::$isa::{
                LANES as L, V, add, div, fmadd, fnmadd, load, max, min, mul, round_even, scale2,
                splat, store, sub,
            };
            use super::{EXP_POLY, Fused, LN2_HI, LN2_LO, LOG2E, update_cell};

            /// `σ(s·x[k])` for `N` vectors at once, each step applied to all
            /// `N` before the next: `σ(y) = 1 / (1 + e^−y)` exactly as
            /// `sigmoid_with::<Fused>`. `s` is 2 if `two` (for `tanh =
            /// 2σ(2x) − 1`), else 1; the product `2·x` is rounded as the
            /// portable code rounds `2.0 * x`.
            #[target_feature(enable = $feature)]
            #[inline]
            pub(super) fn sigmoid_n<const N: usize>(x: [V; N], two: bool) -> [V; N] {
                let one = splat(1.0);
                let mut a = x;
                if two {
                    for v in &mut a {
                        *v = mul(splat(2.0), *v);
                    }
                }
                // a = clamp(−y, −87, 88); NaN stays NaN (max and min return
                // their second operand when either is NaN, as `f32::clamp`
                // keeps NaN).
                for v in &mut a {
                    *v = min(splat(88.0), max(splat(-87.0), mul(splat(-1.0), *v)));
                }
                let mut n = a;
                for k in 0..N {
                    n[k] = round_even(mul(a[k], splat(LOG2E)));
                }
                let mut r = a;
                for k in 0..N {
                    r[k] = sub(fnmadd(n[k], splat(LN2_HI), a[k]), mul(n[k], splat(LN2_LO)));
                }
                let mut p = a;
                for k in 0..N {
                    p[k] = add(mul(splat(EXP_POLY[0]), r[k]), splat(EXP_POLY[1]));
                }
                for &c in &EXP_POLY[2..] {
                    for k in 0..N {
                        p[k] = add(mul(p[k], r[k]), splat(c));
                    }
                }
                let mut out = p;
                for k in 0..N {
                    let r2 = mul(r[k], r[k]);
                    let poly = add(add(mul(p[k], r2), r[k]), one);
                    out[k] = div(one, add(one, scale2(poly, n[k])));
                }
                out
            }

            /// σ and tanh of 64 values through this instruction set (the
            /// activation tests' entry point).
            #[cfg(test)]
            #[target_feature(enable = $feature)]
            pub(super) fn activations_64(xs: &[f32; 64]) -> ([f32; 64], [f32; 64]) {
                const N: usize = 64 / L;
                let mut v = [splat(0.0); N];
                for k in 0..N {
                    // SAFETY: 64 floats.
                    v[k] = unsafe { load(xs.as_ptr().add(k * L)) };
                }
                let (a, b) = (sigmoid_n(v, false), sigmoid_n(v, true));
                let (mut s, mut t) = ([0.0f32; 64], [0.0f32; 64]);
                for k in 0..N {
                    // SAFETY: 64 floats each.
                    unsafe {
                        store(s.as_mut_ptr().add(k * L), a[k]);
                        store(t.as_mut_ptr().add(k * L), tanh_from_sigmoid(b[k]));
                    }
                }
                (s, t)
            }

            /// `2σ − 1` as one fused multiply-add (exact, as in `tanh_with`).
            #[target_feature(enable = $feature)]
            #[inline]
            pub(super) fn tanh_from_sigmoid(s: V) -> V {
                fmadd(splat(2.0), s, splat(-1.0))
            }

            /// Blocks `k .. k + N/4` of `L` units of the first loop: each
            /// block's four gates (`N` activation chains in all) to the new
            /// cell state, stored in `c`, and `σ(o)`, stored over the `o`
            /// gates.
            ///
            /// # Safety
            /// `gates` must hold `4H` and `c` `H` values, `(k + N/4) · L ≤ H`.
            #[target_feature(enable = $feature)]
            #[inline]
            unsafe fn cell_blocks<const N: usize>(
                gates: *mut f32,
                c: *mut f32,
                hidden: usize,
                k: usize,
            ) {
                let mut z = [splat(0.0); N];
                // SAFETY (loads and stores): inside the caller's lengths.
                unsafe {
                    for b in 0..N / 4 {
                        let at = (k + b) * L;
                        z[4 * b] = load(gates.add(at));
                        z[4 * b + 1] = load(gates.add(hidden + at));
                        z[4 * b + 2] = load(gates.add(3 * hidden + at));
                        // σ(2g), for tanh g = 2σ(2g) − 1.
                        z[4 * b + 3] = mul(splat(2.0), load(gates.add(2 * hidden + at)));
                    }
                    let s = sigmoid_n(z, false);
                    for b in 0..N / 4 {
                        let at = (k + b) * L;
                        let tanh_g = tanh_from_sigmoid(s[4 * b + 3]);
                        let c_new = add(mul(s[4 * b + 1], load(c.add(at))), mul(s[4 * b], tanh_g));
                        store(c.add(at), c_new);
                        store(gates.add(3 * hidden + at), s[4 * b + 2]);
                    }
                }
            }

            /// Blocks `k .. k + N` of the second loop: `h = σ(o) tanh c`.
            ///
            /// # Safety
            /// As `cell_blocks`, and `h` must hold `H` values, `(k + N) · L ≤ H`.
            #[target_feature(enable = $feature)]
            #[inline]
            unsafe fn hidden_blocks<const N: usize>(
                gates: *const f32,
                c: *const f32,
                h: *mut f32,
                hidden: usize,
                k: usize,
            ) {
                let mut cv = [splat(0.0); N];
                // SAFETY (loads and stores): inside the caller's lengths.
                unsafe {
                    for b in 0..N {
                        cv[b] = load(c.add((k + b) * L));
                    }
                    let s = sigmoid_n(cv, true);
                    for b in 0..N {
                        let at = (k + b) * L;
                        let o = load(gates.add(3 * hidden + at));
                        store(h.add(at), mul(o, tanh_from_sigmoid(s[b])));
                    }
                }
            }

            /// The cell update of one window (`gates` `[i f g o]`, `4H`;
            /// `h`, `c` `H`), the same bits as `update_cell::<Fused>`; hidden
            /// sizes that are not a multiple of the lane count take that
            /// function itself. The rest of each loop runs as one shorter
            /// call, so that no chain is computed for nothing.
            #[target_feature(enable = $feature)]
            #[inline]
            pub(crate) fn update(gates: &mut [f32], h: &mut [f32], c: &mut [f32]) {
                let hidden = h.len();
                if !hidden.is_multiple_of(L) || gates.len() < 4 * hidden || c.len() < hidden {
                    update_cell::<Fused>(gates, h, c);
                    return;
                }
                let blocks = hidden / L;
                let (gp, cp, hp) = (gates.as_mut_ptr(), c.as_mut_ptr(), h.as_mut_ptr());
                // SAFETY: the lengths were checked above and every call
                // covers blocks `< H / L`; the features are this function's.
                unsafe {
                    let mut k = 0;
                    while k < blocks {
                        let m = (blocks - k).min($cb);
                        match m {
                            2 => cell_blocks::<8>(gp, cp, hidden, k),
                            _ => cell_blocks::<4>(gp, cp, hidden, k),
                        }
                        k += m;
                    }
                    let mut k = 0;
                    while k < blocks {
                        let m = (blocks - k).min($hb);
                        match m {
                            4 => hidden_blocks::<4>(gp, cp, hp, hidden, k),
                            3 => hidden_blocks::<3>(gp, cp, hp, hidden, k),
                            2 => hidden_blocks::<2>(gp, cp, hp, hidden, k),
                            _ => hidden_blocks::<1>(gp, cp, hp, hidden, k),
                        }
                        k += m;
                    }
                }
            }
        }

        /// The cell update as a [`CellUpdate`] for kernels compiled with
        #[doc = concat!("`", $feature, "`")]
        /// (only instantiated inside such functions, after detection).
        pub(crate) struct $cell;

        impl CellUpdate for $cell {
            #[inline(always)]
            fn update(gates: &mut [f32], h: &mut [f32], c: &mut [f32]) {
                // SAFETY: this impl is used only by kernels compiled with
                // these features, which run after detecting them.
                unsafe { $name::update(gates, h, c) }
            }
        }
    };
}

cell_update!(cell512, Avx512Cell, "avx512f,avx2,fma", avx512, 2, 4);
cell_update!(cell256, Avx2Cell, "avx2,fma", avx2, 1, 2);

#[cfg(all(test, feature = "std"))]
mod tests {
    use super::*;
    use crate::lstm::activation::{sigmoid_with, tanh_with};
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

    fn same(a: f32, b: f32) -> bool {
        a.to_bits() == b.to_bits() || (a.is_nan() && b.is_nan())
    }

    fn has_avx512() -> bool {
        std::is_x86_feature_detected!("avx512f")
            && std::is_x86_feature_detected!("avx2")
            && std::is_x86_feature_detected!("fma")
    }

    fn has_avx2() -> bool {
        std::is_x86_feature_detected!("avx2") && std::is_x86_feature_detected!("fma")
    }

    /// The whole cell update against the portable one, for hidden sizes
    /// with one to eight blocks of either lane count and with tails.
    #[test]
    fn the_simd_cell_updates_equal_the_portable_one_bit_for_bit() {
        type Update = fn(&mut [f32], &mut [f32], &mut [f32]);
        let kernels: [(&str, bool, Update); 2] = [
            ("avx512", has_avx512(), Avx512Cell::update),
            ("avx2", has_avx2(), Avx2Cell::update),
        ];
        for (name, present, kernel) in kernels {
            if !present {
                continue;
            }
            for hidden in [8usize, 16, 24, 32, 48, 64, 80, 128, 20, 3] {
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
                    kernel(&mut g2, &mut h2, &mut c2);
                    for (a, b) in c1.iter().zip(&c2).chain(h1.iter().zip(&h2)) {
                        assert!(
                            same(*a, *b),
                            "{name} H {hidden} seed {seed}: {a:e} vs {b:e}"
                        );
                    }
                }
            }
        }
    }

    /// Checks `xs` (64 values) through both instruction sets' sigmoid and
    /// tanh against the portable ones.
    fn check_activations(xs: &[f32; 64]) {
        let mut runs = Vec::new();
        if has_avx512() {
            // SAFETY: detected.
            let (s, t) = unsafe { cell512::activations_64(xs) };
            runs.push(("avx512", s, t));
        }
        if has_avx2() {
            // SAFETY: detected.
            let (s, t) = unsafe { cell256::activations_64(xs) };
            runs.push(("avx2", s, t));
        }
        for (name, s, t) in runs {
            for l in 0..64 {
                let (want_s, want_t) = (sigmoid_with::<Fused>(xs[l]), tanh_with::<Fused>(xs[l]));
                assert!(same(s[l], want_s), "{name} sigmoid({:e})", xs[l]);
                assert!(same(t[l], want_t), "{name} tanh({:e})", xs[l]);
            }
        }
    }

    /// The activations over every 997th `f32` bit pattern (every pattern
    /// with `BN_EXHAUSTIVE_ACTIVATIONS=1`, a few minutes in release) agree
    /// with the portable sigmoid and tanh.
    #[test]
    fn the_simd_activations_equal_the_portable_ones_bit_for_bit() {
        if !has_avx2() {
            return;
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
                check_activations(&xs);
                filled = 0;
            }
            bits += stride;
        }
    }
}
