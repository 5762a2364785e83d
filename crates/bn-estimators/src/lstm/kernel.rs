//! The batch-1 hot loop: `gates += W_hh h` and the gate nonlinearities.
//!
//! `W_hh` is kept transposed (`[H, 4H]`, row `j` = column `j` of PyTorch's
//! `W_hh`), so the product is a sum of contiguous columns scaled by `h_j`.
//! Blocks of 64 gates stay in registers while every column is added, which
//! vectorises cleanly. On x86-64 with the `std` feature the step is also
//! compiled for AVX2 + FMA and chosen at run time.

use super::activation::{sigmoid_with, tanh_with};

/// Gates accumulated in registers at a time: 64 with 16 vector registers
/// (SSE2, AVX2). On 32-bit Arm (the Cortex-M4F's 32 single-precision
/// registers) 8: the accumulators, `h_j` and the loaded weights then stay in
/// registers. Cycles per H = 64 update by the firmware's cycle model
/// (`examples/firmware/cycle_model.py`): 10.4 M with blocks of 64, 9.2 M
/// (24), 8.3 M (16), 8.4 M (12), 7.6 M (8), 8.3 M (4). The block size
/// changes no sum: each gate is summed over the same columns in the same
/// order.
const BLOCK: usize = if cfg!(target_arch = "arm") { 8 } else { 64 };

/// How `a · b + c` is formed.
pub(crate) trait MulAdd {
    fn mul_add(a: f32, b: f32, c: f32) -> f32;
}

/// Separate multiply and add (any target).
pub(crate) struct Separate;

impl MulAdd for Separate {
    #[inline(always)]
    fn mul_add(a: f32, b: f32, c: f32) -> f32 {
        a * b + c
    }
}

/// `gates = b_ih + b_hh + W_ih x + W_hh h` with both weights transposed
/// (`w_ih_t`: `[4, G]`, `w_hh_t`: `[H, G]`, `G = gates.len()`). Each block of
/// `BLOCK` gates is accumulated in registers over all `4 + H` columns.
///
/// With `reverse`, blocks and columns are visited in the opposite order.
/// Alternating the order from one step to the next (a "snake" traversal)
/// starts each step on the part of `W_hh` the previous step touched last,
/// which is still in L1: a large win once `W_hh` outgrows L1 (H = 64 is
/// 64 KiB). It changes only the order of the sums.
#[inline(always)]
fn gates<M: MulAdd, const BLOCK: usize>(
    gates: &mut [f32],
    w: &Weights<'_>,
    x: &[f32; 4],
    h: &[f32],
    first: bool,
    reverse: bool,
) {
    let (w_ih_t, w_hh_t, bias) = (w.weight_ih_t, w.weight_hh_t, [w.bias_ih, w.bias_hh]);
    let g = gates.len();
    let hidden = if first { 0 } else { h.len() };
    let (blocks, tail) = gates.as_chunks_mut::<BLOCK>();
    let n_blocks = blocks.len();
    let accumulate = |acc: &mut [f32; BLOCK], offset: usize| {
        for (col, &z) in w_ih_t.chunks_exact(g).zip(x) {
            let Some(col) = col.get(offset..offset + BLOCK) else {
                return;
            };
            for i in 0..BLOCK {
                acc[i] = M::mul_add(col[i], z, acc[i]);
            }
        }
        let columns = w_hh_t.chunks_exact(g).zip(&h[..hidden]);
        let mut add = |col: &[f32], z: f32| {
            if let Some(col) = col.get(offset..offset + BLOCK) {
                for i in 0..BLOCK {
                    acc[i] = M::mul_add(col[i], z, acc[i]);
                }
            }
        };
        if reverse {
            columns.rev().for_each(|(col, &z)| add(col, z));
        } else {
            columns.for_each(|(col, &z)| add(col, z));
        }
    };
    for k in 0..n_blocks {
        let b = if reverse { n_blocks - 1 - k } else { k };
        let offset = b * BLOCK;
        let (Some(b0), Some(b1)) = (
            bias[0].get(offset..offset + BLOCK),
            bias[1].get(offset..offset + BLOCK),
        ) else {
            return;
        };
        let mut acc = [0.0f32; BLOCK];
        for i in 0..BLOCK {
            acc[i] = b0[i] + b1[i];
        }
        accumulate(&mut acc, offset);
        blocks[b] = acc;
    }
    let offset = n_blocks * BLOCK;
    for (k, acc) in tail.iter_mut().enumerate() {
        *acc = bias[0][offset + k] + bias[1][offset + k];
    }
    // The tail sums in the same order as the blocks, so that every gate's
    // sum is the same whatever the block size (and so the instruction set).
    let mut add = |col: &[f32], z: f32| {
        for (acc, w) in tail.iter_mut().zip(&col[offset..]) {
            *acc = M::mul_add(*w, z, *acc);
        }
    };
    for (col, &z) in w_ih_t.chunks_exact(g).zip(x) {
        add(col, z);
    }
    let columns = w_hh_t.chunks_exact(g).zip(&h[..hidden]);
    if reverse {
        columns.rev().for_each(|(col, &z)| add(col, z));
    } else {
        columns.for_each(|(col, &z)| add(col, z));
    }
}

/// Runs a whole window from a zero state; `h` holds the last hidden state
/// on return. `scratch` layout: gates `[4H]`, `h` `[H]`, `c` `[H]`.
#[inline(always)]
fn window<M: MulAdd, U: CellUpdate, const BLOCK: usize>(
    inputs: &[[f32; 4]],
    w: &Weights<'_>,
    scratch: &mut [f32],
) {
    let hidden = w.hidden;
    let (gate_buf, rest) = scratch.split_at_mut(4 * hidden);
    let (h, c) = rest.split_at_mut(hidden);
    h.fill(0.0);
    c.fill(0.0);
    for (t, x) in inputs.iter().enumerate() {
        gates::<M, BLOCK>(gate_buf, w, x, h, t == 0, t % 2 == 1);
        U::update(gate_buf, h, c);
    }
}

/// A cell update: [`update_cell`] as written, or an explicit-SIMD version
/// with the same bits.
pub(crate) trait CellUpdate {
    /// Turns the gates into the new `c` and `h` (see [`update_cell`]).
    fn update(gates: &mut [f32], h: &mut [f32], c: &mut [f32]);
}

/// [`update_cell`] with multiply-add `M`.
pub(crate) struct PortableCell<M>(core::marker::PhantomData<M>);

impl<M: MulAdd> CellUpdate for PortableCell<M> {
    #[inline(always)]
    fn update(gates: &mut [f32], h: &mut [f32], c: &mut [f32]) {
        update_cell::<M>(gates, h, c);
    }
}

/// Turns the pre-activation gates `[i f g o]` (`4H`, overwritten) into the
/// new cell state `c` and hidden state `h` (`H` each), in place.
///
/// Two loops: the first takes each unit's four gates to its new cell state
/// (four independent activation chains per unit), the second its hidden
/// state. Measured on the project's machine (H = 64, AVX-512), this runs
/// 1.2× faster than one loop doing both (whose `tanh c` waits on the gates)
/// and 2.5× faster than a loop per gate. Each value is computed by the same
/// operations either way, so the bits do not depend on the loop structure.
#[inline(always)]
pub(crate) fn update_cell<M: MulAdd>(gates: &mut [f32], h: &mut [f32], c: &mut [f32]) {
    /// Units per block: one AVX-512 vector. Blocks are copied into local
    /// arrays, so the compiler vectorises them without aliasing checks.
    const W: usize = 16;
    let hidden = h.len();
    if gates.len() < 4 * hidden || c.len() < hidden {
        return;
    }
    let (i, rest) = gates.split_at_mut(hidden);
    let (f, rest) = rest.split_at_mut(hidden);
    let (g, o) = rest.split_at_mut(hidden);
    let blocks = hidden / W;
    let (i_b, i_t) = i.as_chunks::<W>();
    let (f_b, f_t) = f.as_chunks::<W>();
    let (g_b, g_t) = g.as_chunks::<W>();
    let (o_b, o_t) = o.as_chunks_mut::<W>();
    let (c_b, c_t) = c[..hidden].as_chunks_mut::<W>();
    let (h_b, h_t) = h.as_chunks_mut::<W>();
    for k in 0..blocks {
        let (iv, fv, gv, ov, cv) = (i_b[k], f_b[k], g_b[k], o_b[k], c_b[k]);
        let mut c_new = [0.0f32; W];
        let mut o_new = [0.0f32; W];
        for l in 0..W {
            c_new[l] = new_cell::<M>(iv[l], fv[l], gv[l], cv[l]);
            o_new[l] = sigmoid_with::<M>(ov[l]);
        }
        c_b[k] = c_new;
        o_b[k] = o_new;
    }
    for k in 0..blocks {
        let (ov, cv) = (o_b[k], c_b[k]);
        let mut h_new = [0.0f32; W];
        for l in 0..W {
            h_new[l] = new_hidden::<M>(ov[l], cv[l]);
        }
        h_b[k] = h_new;
    }
    for l in 0..i_t.len() {
        c_t[l] = new_cell::<M>(i_t[l], f_t[l], g_t[l], c_t[l]);
        h_t[l] = new_hidden::<M>(sigmoid_with::<M>(o_t[l]), c_t[l]);
    }
}

/// One unit's new cell state `σ(f) c + σ(i) tanh(g)` from its
/// pre-activation gates.
#[inline(always)]
fn new_cell<M: MulAdd>(i: f32, f: f32, g: f32, c: f32) -> f32 {
    sigmoid_with::<M>(f) * c + sigmoid_with::<M>(i) * tanh_with::<M>(g)
}

/// One unit's new hidden state `o tanh(c)` (`o` already activated).
#[inline(always)]
fn new_hidden<M: MulAdd>(o: f32, c: f32) -> f32 {
    o * tanh_with::<M>(c)
}

/// The tensors the kernel reads, all checked for length by the model.
pub(crate) struct Weights<'a> {
    pub(crate) hidden: usize,
    pub(crate) weight_ih_t: &'a [f32],
    pub(crate) weight_hh_t: &'a [f32],
    /// `W_hhᵀ` again, in panels of [`PANEL`] gates (`[G / PANEL][H][PANEL]`,
    /// full panels only) so that a tile's columns are contiguous; empty
    /// where unused (batch 1). Read by the x86-64 tiles only.
    #[cfg_attr(not(all(feature = "std", target_arch = "x86_64")), allow(dead_code))]
    pub(crate) weight_hh_panels: &'a [f32],
    pub(crate) bias_ih: &'a [f32],
    pub(crate) bias_hh: &'a [f32],
}

/// Gates per panel of [`Weights::weight_hh_panels`].
#[cfg_attr(not(all(feature = "std", target_arch = "x86_64")), allow(dead_code))]
pub(crate) const PANEL: usize = 64;

/// `W_hhᵀ` (`[H, 4H]`) re-laid in panels of [`PANEL`] gates.
#[cfg(feature = "alloc")]
pub(crate) fn panels(weight_hh_t: &[f32], hidden: usize) -> alloc::vec::Vec<f32> {
    let g = 4 * hidden;
    let mut out = alloc::vec::Vec::with_capacity(g / PANEL * PANEL * hidden);
    for p in 0..g / PANEL {
        for col in weight_hh_t.chunks_exact(g) {
            out.extend_from_slice(&col[p * PANEL..(p + 1) * PANEL]);
        }
    }
    out
}

/// Fused multiply-add (a single rounding), used where FMA is available.
#[cfg(all(feature = "std", target_arch = "x86_64"))]
pub(crate) struct Fused;

#[cfg(all(feature = "std", target_arch = "x86_64"))]
impl MulAdd for Fused {
    #[inline(always)]
    fn mul_add(a: f32, b: f32, c: f32) -> f32 {
        a.mul_add(b, c)
    }
}

/// Whether [`run_window`] uses fused multiply-adds on this CPU; the batched
/// kernel makes the same choice so that both give the same bits.
#[cfg(all(feature = "std", target_arch = "x86_64"))]
#[inline]
pub(crate) fn has_avx2_fma() -> bool {
    std::is_x86_feature_detected!("avx2") && std::is_x86_feature_detected!("fma")
}

#[cfg(all(feature = "std", target_arch = "x86_64"))]
#[allow(unsafe_code)]
mod dispatch {
    use super::super::cell_simd::{Avx2Cell, Avx512Cell};
    use super::{Fused, PortableCell, Separate};

    /// The window compiled for AVX2 + FMA.
    #[target_feature(enable = "avx2,fma")]
    fn window_avx2(inputs: &[[f32; 4]], w: &super::Weights<'_>, scratch: &mut [f32]) {
        super::window::<Fused, Avx2Cell, { super::BLOCK }>(inputs, w, scratch);
    }

    /// The window compiled for AVX-512: 32 vector registers hold 256 gates,
    /// so for H ≤ 64 each step streams the weights once, in order.
    #[target_feature(enable = "avx512f,avx2,fma")]
    fn window_avx512(inputs: &[[f32; 4]], w: &super::Weights<'_>, scratch: &mut [f32]) {
        super::window::<Fused, Avx512Cell, 256>(inputs, w, scratch);
    }

    #[inline]
    pub(super) fn run_window(inputs: &[[f32; 4]], w: &super::Weights<'_>, scratch: &mut [f32]) {
        let avx2 = super::has_avx2_fma();
        if avx2 && 4 * w.hidden >= 256 && std::is_x86_feature_detected!("avx512f") {
            // SAFETY: `window_avx512` needs AVX-512F, AVX2 and FMA, which the
            // CPU was just checked to support.
            unsafe { window_avx512(inputs, w, scratch) }
        } else if avx2 {
            // SAFETY: `window_avx2` needs AVX2 and FMA, checked just above.
            unsafe { window_avx2(inputs, w, scratch) }
        } else {
            super::window::<Separate, PortableCell<Separate>, { super::BLOCK }>(inputs, w, scratch);
        }
    }
}

/// Runs one window (see [`window`]) on the fastest instruction set available.
#[inline]
pub(crate) fn run_window(inputs: &[[f32; 4]], w: &Weights<'_>, scratch: &mut [f32]) {
    #[cfg(all(feature = "std", target_arch = "x86_64"))]
    dispatch::run_window(inputs, w, scratch);
    #[cfg(not(all(feature = "std", target_arch = "x86_64")))]
    window::<Separate, PortableCell<Separate>, BLOCK>(inputs, w, scratch);
}

/// Transposes the row-major `rows × cols` matrix `src` into `dst`
/// (`dst[c · rows + r] = src[r · cols + c]`).
#[cfg(feature = "alloc")]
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
            // gates() takes 4 input columns and n hidden columns.
            let mut w_in = vec![0.0; g * 4];
            for r in 0..g {
                for k in 0..4 {
                    w_in[k * g + r] = (r + k) as f32 * 0.001;
                }
            }
            let x4 = [0.5, -0.25, 1.0, 2.0];
            let b0: Vec<f32> = (0..g).map(|r| r as f32 * 0.01).collect();
            let b1 = vec![0.5; g];
            let mut out = vec![0.0; g];
            for reverse in [false, true] {
                let weights = Weights {
                    hidden: n,
                    weight_ih_t: &w_in,
                    weight_hh_t: &w_t,
                    weight_hh_panels: &[],
                    bias_ih: &b0,
                    bias_hh: &b1,
                };
                gates::<Separate, BLOCK>(&mut out, &weights, &x4, &x, false, reverse);
                for r in 0..g {
                    let input: f32 = (0..4).map(|k| (r + k) as f32 * 0.001 * x4[k]).sum();
                    let want =
                        b0[r] + b1[r] + input + (0..n).map(|j| w[r * n + j] * x[j]).sum::<f32>();
                    assert!(
                        (out[r] - want).abs() < 1e-4,
                        "g {g} n {n} r {r} reverse {reverse}"
                    );
                }
            }
        }
    }
}
