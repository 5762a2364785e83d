//! One core's f32 multiply-add peak: 24 independent chains of AVX-512 FMAs
//! and nothing else, the yardstick for the LSTM kernels' FLOP rates
//! (`benches/lstm_window.rs`). Prints the median of 7 runs in GFLOP/s
//! (x86-64 with AVX-512F and FMA; says so and exits elsewhere).
//!
//! `cargo bench --bench fma_peak`

#[cfg(target_arch = "x86_64")]
#[allow(unsafe_code)]
mod peak {
    use core::arch::x86_64::{
        _mm512_add_ps, _mm512_fmadd_ps, _mm512_reduce_add_ps, _mm512_set1_ps,
    };

    /// `n` rounds of 24 FMAs on 16 lanes; returns a sum so nothing is
    /// optimised away.
    // An index loop over the array: the form measured to keep the chains in
    // registers.
    #[allow(clippy::needless_range_loop)]
    #[target_feature(enable = "avx512f,fma")]
    fn chains(n: usize, b: f32, c: f32) -> f32 {
        let (b, c) = (_mm512_set1_ps(b), _mm512_set1_ps(c));
        let mut acc = [_mm512_set1_ps(1.0); 24];
        for _ in 0..n {
            for k in 0..24 {
                acc[k] = _mm512_fmadd_ps(acc[k], b, c);
            }
            // An empty asm block per round keeps the compiler from folding
            // the rounds. SAFETY: it contains no instructions.
            unsafe { core::arch::asm!("", options(nomem, nostack, preserves_flags)) };
        }
        let mut sum = _mm512_set1_ps(0.0);
        for a in acc {
            sum = _mm512_add_ps(sum, a);
        }
        _mm512_reduce_add_ps(sum)
    }

    /// GFLOP/s of one timed run, or `None` without AVX-512F and FMA.
    pub fn gflops() -> Option<f64> {
        if !(std::is_x86_feature_detected!("avx512f") && std::is_x86_feature_detected!("fma")) {
            return None;
        }
        let n = 20_000_000;
        let (b, c) = (
            core::hint::black_box(0.999_999_9),
            core::hint::black_box(1e-7),
        );
        let start = std::time::Instant::now();
        // SAFETY: AVX-512F and FMA were detected just above.
        let sum = unsafe { chains(n, b, c) };
        let seconds = start.elapsed().as_secs_f64();
        core::hint::black_box(sum);
        Some((n * 24 * 16 * 2) as f64 / seconds / 1e9)
    }
}

fn main() {
    #[cfg(target_arch = "x86_64")]
    {
        let mut runs: Vec<f64> = (0..7).filter_map(|_| peak::gflops()).collect();
        if runs.is_empty() {
            println!("fma_peak: this CPU has no AVX-512F + FMA; nothing measured");
            return;
        }
        runs.sort_by(f64::total_cmp);
        println!(
            "fma_peak (one core, AVX-512 FMA): median {:.1} GFLOP/s (min {:.1}, max {:.1}, 7 runs)",
            runs[3], runs[0], runs[6]
        );
    }
    #[cfg(not(target_arch = "x86_64"))]
    println!("fma_peak: x86-64 only; nothing measured");
}
