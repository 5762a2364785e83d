//! One estimator step (and one controller step), the per-step cost a vehicle pays.
//!
//! `cargo bench --bench estimator_step`

use bearing_nav::control::{
    ControlInput, Controller, DeghatController, Gains, SuiController, SuiVariant,
};
use bearing_nav::estimators::math::Vec2;
use bearing_nav::estimators::{Deghat, Estimator, Observation, Sui};
use core::hint::black_box;
use criterion::{Criterion, criterion_group, criterion_main};

/// A slowly rotating bearing, as seen while circling.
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

fn bench(c: &mut Criterion) {
    let obs = observations();
    let mut group = c.benchmark_group("estimator_step");
    let mut deghat = Deghat::new(12.0, 0.02, Vec2::new(5.0, 0.0)).expect("valid gains");
    let mut k = 0;
    group.bench_function("deghat", |b| {
        b.iter(|| {
            k = (k + 1) & 1023;
            black_box(deghat.update(black_box(&obs[k])))
        })
    });
    let mut sui = Sui::new(12.0, 6.0, 0.02, Vec2::new(5.0, 0.0)).expect("valid gains");
    group.bench_function("sui", |b| {
        b.iter(|| {
            k = (k + 1) & 1023;
            black_box(sui.update(black_box(&obs[k])))
        })
    });
    let mut ctrl = SuiController::new(Gains::PAPER, SuiVariant::TangentialPi, 0.02, 50.0)
        .expect("valid gains");
    let mut sui2 = Sui::new(12.0, 6.0, 0.02, Vec2::new(5.0, 0.0)).expect("valid gains");
    group.bench_function("sui+sui-t-pi controller", |b| {
        b.iter(|| {
            k = (k + 1) & 1023;
            let estimate = sui2.update(black_box(&obs[k]));
            black_box(ctrl.control(&ControlInput {
                step: k as u32,
                bearing: obs[k].bearing,
                estimate,
            }))
        })
    });
    let mut dctrl = DeghatController::new(Gains::PAPER).expect("valid gains");
    group.bench_function("deghat+controller", |b| {
        b.iter(|| {
            k = (k + 1) & 1023;
            let estimate = deghat.update(black_box(&obs[k]));
            black_box(dctrl.control(&ControlInput {
                step: k as u32,
                bearing: obs[k].bearing,
                estimate,
            }))
        })
    });
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
