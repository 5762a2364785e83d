//! Closed-loop throughput in trial-steps per second: target, sensor,
//! estimator, controller, agent and metrics, for whole episodes.
//!
//! `cargo bench --bench episode_throughput`
//!
//! The `parallel` cases run trials on every core through
//! [`evaluate`](bearing_nav::sim::eval::evaluate) (the `bn-cli eval` path);
//! the `one-thread` cases run on a single-thread pool, for per-core figures.

use bearing_nav::sim::eval::evaluate;
use bearing_nav::sim::{Method, Models, Scenario};
use core::hint::black_box;
use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};

fn bench(c: &mut Criterion) {
    let mut scenario = Scenario::preset("nonholonomic").expect("preset exists");
    scenario.trials = 256;
    scenario.steps = 1000;
    let trial_steps = (scenario.trials * scenario.steps) as u64;
    let one = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .expect("thread pool");
    let all = rayon::ThreadPoolBuilder::new()
        .build()
        .expect("thread pool");
    let threads = all.current_num_threads();

    let mut group = c.benchmark_group("episode_throughput");
    group.throughput(Throughput::Elements(trial_steps));
    group.sample_size(20);
    for method in [Method::DEGHAT, Method::SUI, Method::ORACLE] {
        for (label, pool) in [
            ("one-thread".to_string(), &one),
            (format!("parallel-{threads}"), &all),
        ] {
            group.bench_with_input(BenchmarkId::new(method.name(), &label), &method, |b, &m| {
                b.iter(|| {
                    pool.install(|| {
                        black_box(
                            evaluate(&scenario, &[m], &Models::default(), &|_| {})
                                .expect("valid scenario"),
                        )
                    })
                })
            });
        }
    }
    group.finish();
}

criterion_group!(benches, bench, bench_deghat_runner, bench_lstm, bench_team);
criterion_main!(benches);

/// Deghat's method on one thread: the per-trial runner against the
/// lock-step groups of `bn_sim::batch` (bit-identical summaries).
fn bench_deghat_runner(c: &mut Criterion) {
    let mut scenario = Scenario::preset("nonholonomic").expect("preset exists");
    scenario.trials = 256;
    scenario.steps = 1000;
    let indices: Vec<usize> = (0..scenario.trials).collect();
    let mut group = c.benchmark_group("deghat_runner");
    group.throughput(Throughput::Elements(
        (scenario.trials * scenario.steps) as u64,
    ));
    group.sample_size(20);
    group.bench_function("per-trial", |b| {
        b.iter(|| {
            for &i in &indices {
                black_box(
                    Method::DEGHAT
                        .run_trial(&scenario, &Models::default(), i, &mut ())
                        .expect("valid scenario"),
                );
            }
        })
    });
    group.bench_function("lock-step", |b| {
        b.iter(|| {
            black_box(bearing_nav::sim::batch::deghat_summaries(
                &scenario, &indices,
            ))
        })
    });
    group.finish();
}

/// The LSTM method (H = 64, l = 60, the random-weight parity fixture) in
/// closed loop: trial by trial (batch-1 kernel) against lock-step chunks
/// (one batched network call per step and chunk, same bits), on both cores.
fn bench_lstm(c: &mut Criterion) {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("crates/bn-estimators/tests/data/lstm_h64_l60.safetensors");
    let base = Models::with_lstm_file(&path).expect("fixture loads");
    let mut scenario = Scenario::preset("nonholonomic").expect("preset exists");
    scenario.trials = 128;
    scenario.steps = 200;
    // Windows run from step l - 1 on.
    let windows = (scenario.trials * (scenario.steps - 59)) as u64;
    let mut group = c.benchmark_group("lstm_closed_loop");
    group.throughput(Throughput::Elements(windows));
    group.sample_size(10);
    for batch in [1usize, 16, 64, 128] {
        let models = Models {
            lockstep_batch: batch,
            ..base.clone()
        };
        let label = if batch == 1 {
            "per-trial".to_string()
        } else {
            format!("lockstep-{batch}")
        };
        group.bench_function(BenchmarkId::new("windows", label), |b| {
            b.iter(|| {
                black_box(evaluate(&scenario, &[Method::LSTM], &models, &|_| {}).expect("runs"))
            })
        });
    }
    group.finish();
}

/// Teams on one thread: a trial of bearing-nav's pair for one agent, and
/// for a team of three under each fusion rule (alone, central,
/// distributed), in agent-steps per second, so that a team of `N` that
/// costs `N` single trials shows the single agent's rate. The issue's
/// budget: a team trial costs at most `N ×` one agent's trial `+ 20 %`.
fn bench_team(c: &mut Criterion) {
    let registry = bearing_nav::sim::method::Registry::builtin();
    let one = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .expect("thread pool");
    let mut group = c.benchmark_group("team_throughput");
    group.sample_size(20);
    for (agents, name) in [
        (1, "bearing-nav"),
        (3, "bearing-nav"),
        (3, "central:bearing-nav"),
        (3, "distributed:bearing-nav"),
        (3, "ci:bearing-nav"),
    ] {
        let mut scenario = Scenario::preset("nonholonomic").expect("preset exists");
        scenario.trials = 64;
        scenario.steps = 1000;
        scenario.team.agents = agents;
        let method = registry.method(name).expect("method exists");
        group.throughput(Throughput::Elements(
            (scenario.trials * scenario.steps * agents) as u64,
        ));
        group.bench_function(BenchmarkId::new(name, format!("{agents}-agents")), |b| {
            b.iter(|| {
                one.install(|| {
                    black_box(
                        evaluate(&scenario, &[method], &Models::default(), &|_| {})
                            .expect("valid scenario"),
                    )
                })
            })
        });
    }
    group.finish();
}
