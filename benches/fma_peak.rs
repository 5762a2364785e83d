//! One core's f32 multiply-add peak: 24 independent chains of AVX-512 FMAs
//! and nothing else, the yardstick for the LSTM kernels' FLOP rates
//! (`benches/lstm_window.rs`); and the batched LSTM kernel's share of it.
//!
//! The project's machines are shared: the peak itself moves by 20 % or more
//! between runs (measured 197–264 GFLOP/s on one VM within an hour). So each
//! of 7 rounds times the peak and then the batched kernel (1000 windows of
//! l = 60, one thread) at H = 32, 64 and 128, and the efficiency quoted is
//! the median over rounds of the kernel's rate over the same round's peak.
//! Prints medians in GFLOP/s (x86-64 with AVX-512F and FMA; says so and
//! exits elsewhere). FLOPs count each multiply-add as two and leave the
//! activations out (`LstmModel::flops_per_window`).
//!
//! `cargo bench --bench fma_peak`

#[path = "support/lstm_fixture.rs"]
mod lstm_fixture;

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

/// GFLOP/s of the batched kernel on `windows` at hidden size `h`, one
/// thread: the fastest of three passes after one warm-up pass.
fn kernel_gflops(h: usize, windows: &[[f32; 4]]) -> f64 {
    use bearing_nav::estimators::lstm::batch::{BatchWorkspace, BatchedLstm};
    let model = lstm_fixture::model(h);
    let batched = BatchedLstm::new(&model);
    let n = windows.len() / lstm_fixture::HORIZON;
    let mut out = vec![[0.0f32; 4]; n];
    let mut ws = BatchWorkspace::default();
    let mut best = f64::INFINITY;
    for pass in 0..4 {
        let start = std::time::Instant::now();
        let _ = batched.forward(
            core::hint::black_box(windows),
            lstm_fixture::HORIZON,
            &mut out,
            &mut ws,
        );
        let seconds = start.elapsed().as_secs_f64();
        core::hint::black_box(&out);
        if pass > 0 {
            best = best.min(seconds);
        }
    }
    model.flops_per_window(lstm_fixture::HORIZON) as f64 * n as f64 / best / 1e9
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn main() {
    #[cfg(target_arch = "x86_64")]
    {
        const ROUNDS: usize = 7;
        const HIDDEN: [usize; 3] = [32, 64, 128];
        let windows = lstm_fixture::windows(1000);
        let mut peaks = Vec::new();
        let mut rates: Vec<Vec<f64>> = vec![Vec::new(); HIDDEN.len()];
        let mut shares: Vec<Vec<f64>> = vec![Vec::new(); HIDDEN.len()];
        for _ in 0..ROUNDS {
            let Some(peak) = peak::gflops() else {
                println!("fma_peak: this CPU has no AVX-512F + FMA; nothing measured");
                return;
            };
            peaks.push(peak);
            for (k, &h) in HIDDEN.iter().enumerate() {
                let rate = kernel_gflops(h, &windows);
                rates[k].push(rate);
                shares[k].push(rate / peak);
            }
        }
        let (lo, hi) = (
            peaks.iter().copied().fold(f64::INFINITY, f64::min),
            peaks.iter().copied().fold(0.0, f64::max),
        );
        println!(
            "fma_peak (one core, AVX-512 FMA): median {:.1} GFLOP/s (min {lo:.1}, max {hi:.1}, {ROUNDS} rounds)",
            median(peaks.clone())
        );
        for (k, h) in HIDDEN.iter().enumerate() {
            println!(
                "batched LSTM H = {h:3} (1000 windows, one thread): median {:.1} GFLOP/s, {:.1} % of the same round's peak (median of {ROUNDS})",
                median(rates[k].clone()),
                100.0 * median(shares[k].clone())
            );
        }
    }
    #[cfg(not(target_arch = "x86_64"))]
    println!("fma_peak: x86-64 only; nothing measured");
}
