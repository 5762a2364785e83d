//! One LSTM window (l = 60) at H = 32, 64, 128, 512: the batch-1 path
//! (`LstmModel::forward`, what a vehicle runs) and the batched path
//! (`BatchedLstm::forward`, 1000 windows at once, on one thread and split
//! over two).
//!
//! `cargo bench --bench lstm_window`
//!
//! Throughput is reported in **FLOPs** ("elem/s" reads as FLOP/s; multiply
//! and add counted separately, activations not counted). Time per window is
//! the iteration time divided by the batch.
//!
//! `cargo bench --bench fma_peak` measures the yardstick for these FLOP
//! rates: one core's f32 multiply-add peak.

#[path = "support/lstm_fixture.rs"]
mod lstm_fixture;

use bearing_nav::estimators::lstm::batch::{BatchWorkspace, BatchedLstm};
use core::hint::black_box;
use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use lstm_fixture::{HORIZON, model, windows};
use rayon::prelude::*;

const BATCH: usize = 1000;

fn bench(c: &mut Criterion) {
    let mut group = c.benchmark_group("lstm_window");
    group.sample_size(20);
    let inputs = windows(BATCH);
    for h in [32usize, 64, 128, 512] {
        let m = model(h);
        let flops = m.flops_per_window(HORIZON) as u64;
        let mut scratch = vec![0.0; m.scratch_len()];
        group.throughput(Throughput::Elements(flops));
        group.bench_with_input(BenchmarkId::new("batch1", h), &h, |b, _| {
            b.iter(|| black_box(m.forward(black_box(&inputs[..HORIZON]), &mut scratch)))
        });

        let batched = BatchedLstm::new(&m);
        let mut out = vec![[0.0f32; 4]; BATCH];
        let mut ws = BatchWorkspace::default();
        group.throughput(Throughput::Elements(flops * BATCH as u64));
        group.bench_with_input(BenchmarkId::new("batch1000-1thread", h), &h, |b, _| {
            b.iter(|| batched.forward(black_box(&inputs), HORIZON, &mut out, &mut ws))
        });
        let mut halves: Vec<(Vec<[f32; 4]>, BatchWorkspace)> = (0..2)
            .map(|_| (vec![[0.0f32; 4]; BATCH / 2], BatchWorkspace::default()))
            .collect();
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(2)
            .build()
            .expect("thread pool");
        group.bench_with_input(BenchmarkId::new("batch1000-2threads", h), &h, |b, _| {
            b.iter(|| {
                pool.install(|| {
                    halves
                        .par_iter_mut()
                        .enumerate()
                        .for_each(|(i, (out, ws))| {
                            let part =
                                &inputs[i * (BATCH / 2) * HORIZON..(i + 1) * (BATCH / 2) * HORIZON];
                            let _ = batched.forward(part, HORIZON, out, ws);
                        })
                })
            })
        });
    }
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
