//! The batch-1 hot loop: `gates += W_hh h` and the gate nonlinearities.
//!
//! `W_hh` is kept transposed (`[H, 4H]`, row `j` = column `j` of PyTorch's
//! `W_hh`), so the product is a sum of contiguous columns scaled by `h_j`.
//! Blocks of 64 gates stay in registers while every column is added, which
//! vectorises cleanly. On x86-64 with the `std` feature the step is also
//! compiled for AVX2 + FMA and chosen at run time.

use super::activation::{sigmoid_in_place, tanh, tanh_in_place};

/// Gates accumulated in registers at a time.
const BLOCK: usize = 64;

/// How `a · b + c` is formed.
trait MulAdd {
    fn mul_add(a: f32, b: f32, c: f32) -> f32;
}

/// Separate multiply and add (any target).
struct Separate;

impl MulAdd for Separate {
    #[inline(always)]
    fn mul_add(a: f32, b: f32, c: f32) -> f32 {
        a * b + c
    }
}

/// `gates += W_hhᵀᵀ h`: `gates[r] += Σ_j w_t[j · G + r] h[j]`, `G = gates.len()`.
#[inline(always)]
fn matvec_t_add<M: MulAdd>(gates: &mut [f32], w_t: &[f32], h: &[f32]) {
    let g = gates.len();
    let (blocks, tail) = gates.as_chunks_mut::<BLOCK>();
    for (b, block) in blocks.iter_mut().enumerate() {
        let mut acc = *block;
        let offset = b * BLOCK;
        for (col, &hj) in w_t.chunks_exact(g).zip(h) {
            let Some(col) = col.get(offset..offset + BLOCK) else {
                return;
            };
            for i in 0..BLOCK {
                acc[i] = M::mul_add(col[i], hj, acc[i]);
            }
        }
        *block = acc;
    }
    let offset = blocks.len() * BLOCK;
    for (col, &hj) in w_t.chunks_exact(g).zip(h) {
        for (acc, w) in tail.iter_mut().zip(&col[offset..]) {
            *acc = M::mul_add(*w, hj, *acc);
        }
    }
}

/// One LSTM step after the input projection: `gates += W_hh h` (unless
/// `first`, where `h = 0`), the nonlinearities, and the cell/hidden update.
#[inline(always)]
fn step<M: MulAdd>(gates: &mut [f32], w_hh_t: &[f32], h: &mut [f32], c: &mut [f32], first: bool) {
    let hidden = h.len();
    if !first {
        matvec_t_add::<M>(gates, w_hh_t, h);
    }
    let (ifg, o) = gates.split_at_mut(3 * hidden);
    let (i_f, g) = ifg.split_at_mut(2 * hidden);
    sigmoid_in_place(i_f);
    tanh_in_place(g);
    sigmoid_in_place(o);
    let (i, f) = i_f.split_at(hidden);
    for j in 0..hidden {
        c[j] = f[j] * c[j] + i[j] * g[j];
        h[j] = o[j] * tanh(c[j]);
    }
}

#[cfg(all(feature = "std", target_arch = "x86_64"))]
#[allow(unsafe_code)]
mod dispatch {
    use super::{MulAdd, Separate};

    /// Fused multiply-add (a single rounding), used where FMA is available.
    struct Fused;

    impl MulAdd for Fused {
        #[inline(always)]
        fn mul_add(a: f32, b: f32, c: f32) -> f32 {
            a.mul_add(b, c)
        }
    }

    /// The same step compiled for AVX2 + FMA.
    #[target_feature(enable = "avx2,fma")]
    fn step_avx2(gates: &mut [f32], w_hh_t: &[f32], h: &mut [f32], c: &mut [f32], first: bool) {
        super::step::<Fused>(gates, w_hh_t, h, c, first);
    }

    #[inline]
    pub(super) fn lstm_step(
        gates: &mut [f32],
        w_hh_t: &[f32],
        h: &mut [f32],
        c: &mut [f32],
        first: bool,
    ) {
        if std::is_x86_feature_detected!("avx2") && std::is_x86_feature_detected!("fma") {
            // SAFETY: `step_avx2` only needs AVX2 and FMA, which the CPU was
            // just checked to support.
            unsafe { step_avx2(gates, w_hh_t, h, c, first) }
        } else {
            super::step::<Separate>(gates, w_hh_t, h, c, first);
        }
    }
}

/// One LSTM step (see [`step`]) on the fastest instruction set available.
#[inline]
pub(crate) fn lstm_step(
    gates: &mut [f32],
    w_hh_t: &[f32],
    h: &mut [f32],
    c: &mut [f32],
    first: bool,
) {
    #[cfg(all(feature = "std", target_arch = "x86_64"))]
    dispatch::lstm_step(gates, w_hh_t, h, c, first);
    #[cfg(not(all(feature = "std", target_arch = "x86_64")))]
    step::<Separate>(gates, w_hh_t, h, c, first);
}

/// Transposes the row-major `rows × cols` matrix `src` into `dst`
/// (`dst[c · rows + r] = src[r · cols + c]`).
pub(crate) fn transpose_into(src: &[f32], rows: usize, cols: usize, dst: &mut [f32]) {
    for r in 0..rows {
        for c in 0..cols {
            dst[c * rows + r] = src[r * cols + c];
        }
    }
}

#[cfg(all(test, feature = "alloc"))]
mod tests {
    use super::*;
    use alloc::vec;
    use alloc::vec::Vec;

    #[test]
    fn matvec_matches_naive_for_odd_sizes() {
        for (g, n) in [(4, 1), (64, 16), (68, 17), (256, 64), (200, 50), (8, 3)] {
            let w: Vec<f32> = (0..g * n)
                .map(|i| ((i * 37 % 101) as f32 - 50.0) / 50.0)
                .collect();
            let x: Vec<f32> = (0..n)
                .map(|i| ((i * 13 % 29) as f32 - 14.0) / 14.0)
                .collect();
            let mut w_t = vec![0.0; g * n];
            transpose_into(&w, g, n, &mut w_t);
            let mut out: Vec<f32> = (0..g).map(|r| r as f32 * 0.01).collect();
            matvec_t_add::<Separate>(&mut out, &w_t, &x);
            for r in 0..g {
                let want = r as f32 * 0.01 + (0..n).map(|j| w[r * n + j] * x[j]).sum::<f32>();
                assert!((out[r] - want).abs() < 1e-4, "g {g} n {n} r {r}");
            }
        }
    }
}
