//! One step (predict + bearing update) of each Bayesian filter, the
//! per-step cost a vehicle (or a batch replay) pays.
//!
//! `cargo bench --bench filter_step`
//!
//! The agent circles a stationary target at 10 m; the filters run
//! continuously over the looped observations.

use bearing_nav::estimators::filter::{
    Ekf, FilterConfig, Imm, ImmParams, MpEkf, ParticleFilter, ParticleParams, Plkf, Ukf,
    UnscentedParams,
};
use bearing_nav::estimators::math::Vec2;
use bearing_nav::estimators::{Estimator, Observation};
use core::hint::black_box;
use criterion::{Criterion, criterion_group, criterion_main};

fn observations() -> Vec<Observation> {
    (0..1024)
        .map(|k| {
            let a = k as f32 * 0.12;
            let bearing = Vec2::new(-a.cos(), -a.sin());
            Observation {
                bearing,
                agent_velocity: Vec2::new(-bearing.y, bearing.x) * 60.0,
                agent_position: -bearing * 10.0,
            }
        })
        .collect()
}

fn run<E: Estimator>(
    c: &mut criterion::BenchmarkGroup<'_, criterion::measurement::WallTime>,
    name: &str,
    obs: &[Observation],
    est: &mut E,
) {
    let mut k = 0;
    c.bench_function(name, |b| {
        b.iter(|| {
            k = (k + 1) & 1023;
            black_box(est.update(black_box(&obs[k])))
        })
    });
}

fn bench(c: &mut Criterion) {
    let obs = observations();
    let config = FilterConfig::new(0.02, Vec2::new(5.0, 0.0));
    let mut group = c.benchmark_group("filter_step");
    run(
        &mut group,
        "ekf",
        &obs,
        &mut Ekf::new(config).expect("valid"),
    );
    run(
        &mut group,
        "mp-ekf",
        &obs,
        &mut MpEkf::new(config).expect("valid"),
    );
    run(
        &mut group,
        "ukf",
        &obs,
        &mut Ukf::new(config, UnscentedParams::default()).expect("valid"),
    );
    run(
        &mut group,
        "plkf",
        &obs,
        &mut Plkf::plain(config).expect("valid"),
    );
    run(
        &mut group,
        "bc-plkf",
        &obs,
        &mut Plkf::bias_compensated(config).expect("valid"),
    );
    run(
        &mut group,
        "imm",
        &obs,
        &mut Imm::new(config, ImmParams::default()).expect("valid"),
    );
    let mut pf =
        Box::new(ParticleFilter::<1000>::new(config, ParticleParams::default()).expect("valid"));
    run(&mut group, "pf-1000", &obs, &mut *pf);
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
