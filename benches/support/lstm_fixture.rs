//! The LSTM benchmarks' fixture: a model with deterministic pseudo-random
//! weights (PyTorch's initialisation range) and windows of inputs, shared by
//! `lstm_window.rs` and `fma_peak.rs` (included with `#[path]`).

use bearing_nav::estimators::lstm::LstmModel;

/// Steps per window (the paper's l).
pub const HORIZON: usize = 60;

/// Deterministic pseudo-random values in [-scale, scale].
pub fn values(n: usize, seed: u64, scale: f32) -> Vec<f32> {
    let mut state = seed
        .wrapping_mul(6364136223846793005)
        .wrapping_add(1442695040888963407);
    (0..n)
        .map(|_| {
            state = state
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((state >> 40) as f32 / (1u64 << 24) as f32 * 2.0 - 1.0) * scale
        })
        .collect()
}

/// An H-unit model with weights in PyTorch's range ±1/√H.
pub fn model(h: usize) -> LstmModel<Vec<f32>> {
    let k = 1.0 / (h as f32).sqrt();
    LstmModel::from_parts(
        h,
        values(16 * h, 1, k),
        values(4 * h * h, 2, k),
        values(4 * h, 3, k),
        values(4 * h, 4, k),
        values(4 * h, 5, k),
        values(4, 6, k),
    )
    .expect("consistent shapes")
}

/// `n` windows of [`HORIZON`] inputs in [-1, 1], window after window.
pub fn windows(n: usize) -> Vec<[f32; 4]> {
    values(4 * n * HORIZON, 7, 1.0)
        .chunks_exact(4)
        .map(|c| [c[0], c[1], c[2], c[3]])
        .collect()
}
