//! The batched hot loop: many independent windows stepped together, with
//! register tiles of `R` windows × `C` gates.
//!
//! At each time step every window needs `gates = b + W_ih x + W_hh h`, a
//! matrix–vector product with the same weights. Computing a tile of `R`
//! windows at once loads each weight column once for `R` windows instead of
//! once per window, so the loop is bound by multiply-adds rather than by
//! loads; the windows are processed in groups (see [`group_len`]) so that
//! each block of weight columns stays in L1 across the whole group, and each
//! weight is fetched from memory once per group and step.
//!
//! **Same bits as the batch-1 kernel.** Every gate of every window is summed
//! in exactly the order [`run_window`](super::kernel::run_window) uses (the
//! two biases, then the four input columns, then the hidden columns forward
//! on even steps and backward on odd steps), with the same choice between
//! fused and separate multiply-adds, and the activations and the head are
//! the same functions. A window's result therefore depends neither on the
//! batch it is in, nor on its position there, nor on the tile shape the CPU
//! gets, nor on the thread count: it equals the batch-1 result bit for bit.

use super::kernel::{CellUpdate, MulAdd, Separate, Weights};
use super::model::{INPUT_SIZE, OUTPUT_SIZE, head_output};

/// Windows stepped together at hidden size `hidden` (a multiple of every
/// tile height used here). Larger models get larger groups: from H = 256 the
/// weights (4 MiB at H = 512) outgrow L2, and a larger group fetches them
/// from memory for more windows at once. Measured with `cargo bench --bench
/// lstm_window` at H = 512 (batch 1000, two threads, before the weights were
/// laid out in panels): 792 ms with groups of 24, 586 ms with 96, 558 ms
/// with 192.
pub(crate) const fn group_len(hidden: usize) -> usize {
    if hidden <= 128 {
        24
    } else if hidden <= 256 {
        48
    } else {
        192
    }
}

/// `f32` scratch elements [`forward_windows`] needs for hidden size `h`.
pub(crate) const fn scratch_len(hidden: usize) -> usize {
    group_len(hidden) * 6 * hidden
}

/// Hidden columns added per pass over a group's windows: a tile's slice of
/// them (96 columns × 64 gates = 24 KiB) stays in L1 while every window of
/// the group uses it. Splitting the sum into passes does not change its
/// order.
const COLUMN_BLOCK: usize = 96;

/// Which part of one step's sums a tile call adds.
#[derive(Debug, Clone, Copy)]
struct Span {
    /// Start from the two biases and add the four input columns (otherwise
    /// continue from the partial sums stored in the gates).
    init: bool,
    /// Hidden columns `start .. end` are added next ...
    start: usize,
    /// ... (exclusive end) ...
    end: usize,
    /// ... from the last to the first if `reverse`.
    reverse: bool,
}

/// A kernel that adds a [`Span`] to the gates `offset .. offset + C` of `R`
/// windows: `x` their inputs at this step, `h` their hidden states (`[R][H]`,
/// window after window), `out` their gate rows (`4H` each, read when
/// continuing, written always). `None` only if a buffer is shorter than the
/// model promised.
trait Tile<const R: usize, const C: usize> {
    /// See the trait.
    fn tile(
        w: &Weights<'_>,
        offset: usize,
        x: [&[f32; INPUT_SIZE]; R],
        h: &[f32],
        span: Span,
        out: [&mut [f32]; R],
    ) -> Option<()>;
}

/// The tile as plain loops, for any multiply-add and any shape.
struct Portable<M>(core::marker::PhantomData<M>);

/// Adds one weight column, scaled by each window's input `z[r]`, to the tile.
#[inline(always)]
fn add_column<M: MulAdd, const R: usize, const C: usize>(
    acc: &mut [[f32; C]; R],
    col: &[f32; C],
    z: [f32; R],
) {
    for r in 0..R {
        for i in 0..C {
            acc[r][i] = M::mul_add(col[i], z[r], acc[r][i]);
        }
    }
}

impl<M: MulAdd, const R: usize, const C: usize> Tile<R, C> for Portable<M> {
    #[inline(always)]
    fn tile(
        w: &Weights<'_>,
        offset: usize,
        x: [&[f32; INPUT_SIZE]; R],
        h: &[f32],
        span: Span,
        mut out: [&mut [f32]; R],
    ) -> Option<()> {
        let g = 4 * w.hidden;
        fn column<const C: usize>(m: &[f32], start: usize) -> Option<&[f32; C]> {
            m.get(start..start + C)?.try_into().ok()
        }
        let mut acc = [[0.0f32; C]; R];
        if span.init {
            let b0 = column::<C>(w.bias_ih, offset)?;
            let b1 = column::<C>(w.bias_hh, offset)?;
            for row in acc.iter_mut() {
                for i in 0..C {
                    row[i] = b0[i] + b1[i];
                }
            }
            for k in 0..INPUT_SIZE {
                let col = column::<C>(w.weight_ih_t, k * g + offset)?;
                add_column::<M, R, C>(&mut acc, col, core::array::from_fn(|r| x[r][k]));
            }
        } else {
            for (a, row) in acc.iter_mut().zip(&out) {
                a.copy_from_slice(row.get(offset..offset + C)?);
            }
        }
        let hidden = w.hidden;
        let mut rows: [&[f32]; R] = [&[]; R];
        for (r, row) in rows.iter_mut().enumerate() {
            *row = h.get(r * hidden..r * hidden + span.end)?;
        }
        let mut add = |j: usize| -> Option<()> {
            let col = column::<C>(w.weight_hh_t, j * g + offset)?;
            add_column::<M, R, C>(&mut acc, col, core::array::from_fn(|r| rows[r][j]));
            Some(())
        };
        if span.reverse {
            (span.start..span.end).rev().try_for_each(&mut add)?;
        } else {
            (span.start..span.end).try_for_each(&mut add)?;
        }
        for (a, row) in acc.iter().zip(out.iter_mut()) {
            row.get_mut(offset..offset + C)?.copy_from_slice(a);
        }
        Some(())
    }
}

/// One group's buffers: `gates` `[n][4H]`, `h` and `c` `[n][H]`.
struct Group<'a> {
    gates: &'a mut [f32],
    h: &'a mut [f32],
    c: &'a mut [f32],
}

/// Runs tile `T` on windows `r0 .. r0 + R` of the group.
#[inline(always)]
fn tile_rows<T: Tile<R, C>, const R: usize, const C: usize>(
    w: &Weights<'_>,
    inputs: &[[f32; INPUT_SIZE]],
    (steps, t): (usize, usize),
    group: &mut Group<'_>,
    (r0, offset): (usize, usize),
    span: Span,
) -> Option<()> {
    let (hidden, g) = (w.hidden, 4 * w.hidden);
    let inputs = inputs.get(r0 * steps..(r0 + R) * steps)?;
    let x: [&[f32; INPUT_SIZE]; R] = core::array::from_fn(|r| &inputs[r * steps + t]);
    let h = group.h.get(r0 * hidden..(r0 + R) * hidden)?;
    let mut rows = group
        .gates
        .get_mut(r0 * g..(r0 + R) * g)?
        .chunks_exact_mut(g);
    let out: [&mut [f32]; R] = core::array::from_fn(|_| rows.next().unwrap_or_default());
    T::tile(w, offset, x, h, span, out)
}

/// Computes the gates `offset ..` in tiles `C` wide for every window of the
/// group at step `t` (`R` windows at a time, then one at a time) and
/// returns where it stopped.
#[inline(always)]
fn sweep<T: Tile<R, C> + Tile<1, C>, const R: usize, const C: usize>(
    w: &Weights<'_>,
    inputs: &[[f32; INPUT_SIZE]],
    (steps, t): (usize, usize),
    group: &mut Group<'_>,
    mut offset: usize,
) -> Option<usize> {
    let (hidden, g) = (w.hidden, 4 * w.hidden);
    let n = group.h.len() / hidden;
    let reverse = t % 2 == 1;
    // No hidden columns at t = 0 (h = 0): one pass with the inputs alone.
    let columns = if t == 0 { 0 } else { hidden };
    let blocks = columns.div_ceil(COLUMN_BLOCK).max(1);
    while offset + C <= g {
        for b in 0..blocks {
            let block = if reverse { blocks - 1 - b } else { b };
            let span = Span {
                init: b == 0,
                start: (block * COLUMN_BLOCK).min(columns),
                end: ((block + 1) * COLUMN_BLOCK).min(columns),
                reverse,
            };
            let mut r0 = 0;
            while r0 + R <= n {
                tile_rows::<T, R, C>(w, inputs, (steps, t), group, (r0, offset), span)?;
                r0 += R;
            }
            while r0 < n {
                tile_rows::<T, 1, C>(w, inputs, (steps, t), group, (r0, offset), span)?;
                r0 += 1;
            }
        }
        offset += C;
    }
    Some(offset)
}

/// Runs the windows of one group (`inputs`: `[n][steps][4]`) from a zero
/// state and writes their head outputs: gates in tiles of `C` (kernel `T`),
/// then `C2`, then single gates.
#[inline(always)]
fn run_group<M: MulAdd, U: CellUpdate, T, const R: usize, const C: usize, const C2: usize>(
    w: &Weights<'_>,
    head: (&[f32], &[f32]),
    inputs: &[[f32; INPUT_SIZE]],
    steps: usize,
    group: &mut Group<'_>,
    out: &mut [[f32; OUTPUT_SIZE]],
) -> Option<()>
where
    T: Tile<R, C> + Tile<1, C>,
{
    let (hidden, g) = (w.hidden, 4 * w.hidden);
    group.h.fill(0.0);
    group.c.fill(0.0);
    for t in 0..steps {
        let offset = sweep::<T, R, C>(w, inputs, (steps, t), group, 0)?;
        let offset = sweep::<Portable<M>, R, C2>(w, inputs, (steps, t), group, offset)?;
        sweep::<Portable<M>, R, 1>(w, inputs, (steps, t), group, offset)?;
        let cells = group
            .gates
            .chunks_exact_mut(g)
            .zip(group.h.chunks_exact_mut(hidden))
            .zip(group.c.chunks_exact_mut(hidden));
        for ((gates, h), c) in cells {
            U::update(gates, h, c);
        }
    }
    for (o, h) in out.iter_mut().zip(group.h.chunks_exact(hidden)) {
        *o = head_output(head.0, head.1, h);
    }
    Some(())
}

/// Runs `out.len()` windows of `steps` steps (`inputs`: `[n][steps][4]`,
/// checked by the caller) in groups of [`group_len`]; `scratch` holds at least
/// [`scratch_len`] elements. `None` only if a buffer is shorter than that.
#[inline(always)]
fn forward_generic<M: MulAdd, U: CellUpdate, T, const R: usize, const C: usize, const C2: usize>(
    w: &Weights<'_>,
    head: (&[f32], &[f32]),
    inputs: &[[f32; INPUT_SIZE]],
    steps: usize,
    out: &mut [[f32; OUTPUT_SIZE]],
    scratch: &mut [f32],
) -> Option<()>
where
    T: Tile<R, C> + Tile<1, C>,
{
    let hidden = w.hidden;
    let scratch = scratch.get_mut(..scratch_len(hidden))?;
    let group_len = group_len(hidden);
    let (gates, rest) = scratch.split_at_mut(group_len * 4 * hidden);
    let (h, c) = rest.split_at_mut(group_len * hidden);
    for (k, out) in out.chunks_mut(group_len).enumerate() {
        let n = out.len();
        let start = k * group_len * steps;
        let inputs = inputs.get(start..start + n * steps)?;
        let mut group = Group {
            gates: &mut gates[..n * 4 * hidden],
            h: &mut h[..n * hidden],
            c: &mut c[..n * hidden],
        };
        run_group::<M, U, T, R, C, C2>(w, head, inputs, steps, &mut group, out)?;
    }
    Some(())
}

#[cfg(all(feature = "std", target_arch = "x86_64"))]
#[allow(unsafe_code)]
mod dispatch {
    use core::arch::x86_64::{
        __m256, __m512, _mm256_add_ps, _mm256_fmadd_ps, _mm256_loadu_ps, _mm256_set1_ps,
        _mm256_setzero_ps, _mm256_storeu_ps, _mm512_add_ps, _mm512_fmadd_ps, _mm512_loadu_ps,
        _mm512_set1_ps, _mm512_setzero_ps, _mm512_storeu_ps,
    };

    use super::super::cell_simd::{Avx2Cell, Avx512Cell};
    use super::super::kernel::{Fused, PANEL, PortableCell, Weights, has_avx2_fma};
    use super::{INPUT_SIZE, OUTPUT_SIZE, Portable, Separate, Span, Tile, forward_generic};

    /// Whether every buffer a tile at `offset` reads or writes for `span`
    /// is long enough: both weights, both biases, the hidden states and the
    /// gate rows.
    #[inline(always)]
    fn fits<const R: usize, const C: usize>(
        w: &Weights<'_>,
        offset: usize,
        h: &[f32],
        span: Span,
        out: &[&mut [f32]; R],
    ) -> bool {
        let (hidden, g) = (w.hidden, 4 * w.hidden);
        offset + C <= g
            && offset % PANEL + C <= PANEL
            && span.start <= span.end
            && span.end <= hidden
            && w.weight_ih_t.len() >= INPUT_SIZE * g
            && w.weight_hh_t.len() >= hidden * g
            && w.bias_ih.len() >= g
            && w.bias_hh.len() >= g
            && h.len() >= R * hidden
            && out.iter().all(|row| row.len() >= offset + C)
    }

    /// Defines an explicit-SIMD tile of `R` windows × `$v` vectors of
    /// `$lanes` gates that sums exactly like [`Portable`] with [`Fused`]
    /// (the accumulators are named registers, which the plain loops do not
    /// guarantee).
    macro_rules! simd_tile {
        ($name:ident, $feature:literal, $v:literal, $lanes:literal, $vec:ty,
         $zero:ident, $load:ident, $store:ident, $add:ident, $fma:ident, $splat:ident) => {
            /// Explicit-SIMD tile kernel.
            pub(super) struct $name;

            impl $name {
                #[target_feature(enable = $feature)]
                #[inline]
                fn run<const R: usize>(
                    w: &Weights<'_>,
                    offset: usize,
                    x: [&[f32; INPUT_SIZE]; R],
                    h: &[f32],
                    span: Span,
                    out: [&mut [f32]; R],
                ) -> Option<()> {
                    if !fits::<R, { $v * $lanes }>(w, offset, h, span, &out) {
                        return None;
                    }
                    let g = 4 * w.hidden;
                    let mut acc: [[$vec; $v]; R] = [[$zero(); $v]; R];
                    // SAFETY (every load and store below): `fits` checked
                    // that each column `j · g + offset .. + C` lies inside
                    // its weight (j < 4 for `W_ihᵀ`, j < H for `W_hhᵀ`), that
                    // both biases hold `offset + C` values, that `h` holds
                    // `R · H` values and that every gate row holds
                    // `offset + C`; and that the tile lies inside one panel,
                    // whose `H` columns are read only if the panels hold it.
                    unsafe {
                        if span.init {
                            let b0 = w.bias_ih.as_ptr().add(offset);
                            let b1 = w.bias_hh.as_ptr().add(offset);
                            for v in 0..$v {
                                let b = $add($load(b0.add(v * $lanes)), $load(b1.add(v * $lanes)));
                                for row in acc.iter_mut() {
                                    row[v] = b;
                                }
                            }
                        } else {
                            for (a, row) in acc.iter_mut().zip(&out) {
                                for v in 0..$v {
                                    a[v] = $load(row.as_ptr().add(offset + v * $lanes));
                                }
                            }
                        }
                        // `z(r)` is window r's factor for the column.
                        let mut add = |col: *const f32, z: &dyn Fn(usize) -> f32| {
                            let mut wv: [$vec; $v] = [$zero(); $v];
                            for v in 0..$v {
                                wv[v] = $load(col.add(v * $lanes));
                            }
                            for r in 0..R {
                                let zr = $splat(z(r));
                                for v in 0..$v {
                                    acc[r][v] = $fma(wv[v], zr, acc[r][v]);
                                }
                            }
                        };
                        if span.init {
                            let w_ih = w.weight_ih_t.as_ptr().add(offset);
                            for k in 0..INPUT_SIZE {
                                add(w_ih.add(k * g), &|r| x[r][k]);
                            }
                        }
                        // The panel holding this tile, if there is one.
                        let (panel, within) = (offset / PANEL, offset % PANEL);
                        let (w_hh, stride) =
                            if w.weight_hh_panels.len() >= (panel + 1) * PANEL * w.hidden {
                                (
                                    w.weight_hh_panels
                                        .as_ptr()
                                        .add(panel * PANEL * w.hidden + within),
                                    PANEL,
                                )
                            } else {
                                (w.weight_hh_t.as_ptr().add(offset), g)
                            };
                        let rows: [*const f32; R] =
                            core::array::from_fn(|r| h.as_ptr().add(r * w.hidden));
                        if span.reverse {
                            for j in (span.start..span.end).rev() {
                                add(w_hh.add(j * stride), &|r| *rows[r].add(j));
                            }
                        } else {
                            for j in span.start..span.end {
                                add(w_hh.add(j * stride), &|r| *rows[r].add(j));
                            }
                        }
                        for (a, row) in acc.iter().zip(out) {
                            for v in 0..$v {
                                $store(row.as_mut_ptr().add(offset + v * $lanes), a[v]);
                            }
                        }
                    }
                    Some(())
                }
            }

            impl<const R: usize> Tile<R, { $v * $lanes }> for $name {
                #[inline(always)]
                fn tile(
                    w: &Weights<'_>,
                    offset: usize,
                    x: [&[f32; INPUT_SIZE]; R],
                    h: &[f32],
                    span: Span,
                    out: [&mut [f32]; R],
                ) -> Option<()> {
                    // SAFETY: this kernel is only instantiated inside the
                    // `forward_*` function with the same target features,
                    // which `forward` calls after detecting them.
                    unsafe { Self::run::<R>(w, offset, x, h, span, out) }
                }
            }
        };
    }

    simd_tile!(
        Avx512,
        "avx512f,avx2,fma",
        4,
        16,
        __m512,
        _mm512_setzero_ps,
        _mm512_loadu_ps,
        _mm512_storeu_ps,
        _mm512_add_ps,
        _mm512_fmadd_ps,
        _mm512_set1_ps
    );
    simd_tile!(
        Avx2,
        "avx2,fma",
        2,
        8,
        __m256,
        _mm256_setzero_ps,
        _mm256_loadu_ps,
        _mm256_storeu_ps,
        _mm256_add_ps,
        _mm256_fmadd_ps,
        _mm256_set1_ps
    );

    /// Tiles of 6 windows × 64 gates: 24 of the 32 vector registers.
    #[target_feature(enable = "avx512f,avx2,fma")]
    fn forward_avx512(
        w: &Weights<'_>,
        head: (&[f32], &[f32]),
        inputs: &[[f32; INPUT_SIZE]],
        steps: usize,
        out: &mut [[f32; OUTPUT_SIZE]],
        scratch: &mut [f32],
    ) -> Option<()> {
        forward_generic::<Fused, Avx512Cell, Avx512, 6, 64, 16>(
            w, head, inputs, steps, out, scratch,
        )
    }

    /// Tiles of 6 windows × 16 gates: 12 of the 16 vector registers.
    #[target_feature(enable = "avx2,fma")]
    fn forward_avx2(
        w: &Weights<'_>,
        head: (&[f32], &[f32]),
        inputs: &[[f32; INPUT_SIZE]],
        steps: usize,
        out: &mut [[f32; OUTPUT_SIZE]],
        scratch: &mut [f32],
    ) -> Option<()> {
        forward_generic::<Fused, Avx2Cell, Avx2, 6, 16, 8>(w, head, inputs, steps, out, scratch)
    }

    pub(super) fn forward(
        w: &Weights<'_>,
        head: (&[f32], &[f32]),
        inputs: &[[f32; INPUT_SIZE]],
        steps: usize,
        out: &mut [[f32; OUTPUT_SIZE]],
        scratch: &mut [f32],
    ) -> Option<()> {
        let avx2 = has_avx2_fma();
        if avx2 && std::is_x86_feature_detected!("avx512f") {
            // SAFETY: `forward_avx512` needs AVX-512F, AVX2 and FMA, which
            // the CPU was just checked to support.
            unsafe { forward_avx512(w, head, inputs, steps, out, scratch) }
        } else if avx2 {
            // SAFETY: `forward_avx2` needs AVX2 and FMA, checked just above.
            unsafe { forward_avx2(w, head, inputs, steps, out, scratch) }
        } else {
            forward_generic::<Separate, PortableCell<Separate>, Portable<Separate>, 2, 16, 4>(
                w, head, inputs, steps, out, scratch,
            )
        }
    }
}

/// Runs `out.len()` windows (`inputs`: `[n][steps][4]`, window `b` at
/// `inputs[b · steps ..]`) from a zero state on the fastest instruction set
/// available and writes each head output. `None` if `inputs` or `scratch`
/// (see [`scratch_len`]) is too short.
pub(crate) fn forward_windows(
    w: &Weights<'_>,
    head: (&[f32], &[f32]),
    inputs: &[[f32; INPUT_SIZE]],
    steps: usize,
    out: &mut [[f32; OUTPUT_SIZE]],
    scratch: &mut [f32],
) -> Option<()> {
    #[cfg(all(feature = "std", target_arch = "x86_64"))]
    return dispatch::forward(w, head, inputs, steps, out, scratch);
    #[cfg(not(all(feature = "std", target_arch = "x86_64")))]
    forward_generic::<Separate, super::kernel::PortableCell<Separate>, Portable<Separate>, 2, 16, 4>(
        w, head, inputs, steps, out, scratch,
    )
}
