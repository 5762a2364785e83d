//! One controller step: the exact orbit law against the stand-off laws
//! (pursuit, weave and the information-seeking choice at two horizons),
//! each from the same estimates with a covariance, as the nonholonomic EKF
//! gives them.
//!
//! `cargo bench --bench controller_step`

use bearing_nav::control::{
    ControlInput, Controller, ExactOrbitController, Gains, InfoSeeking, StandoffController,
    StandoffGeometry, StandoffLaw, Weave,
};
use bearing_nav::estimators::math::Vec2;
use bearing_nav::estimators::{Covariance, Estimate};
use core::hint::black_box;
use criterion::{Criterion, criterion_group, criterion_main};

const DT: f32 = 0.02;

/// Estimates of a target 10 m away at slowly changing angles, heading east
/// at 5 m/s, with a covariance long along the line of sight.
fn inputs() -> Vec<ControlInput> {
    (0..1024)
        .map(|k| {
            let a = core::f32::consts::PI + 0.3 * (k as f32 * 0.05).sin();
            let d = -Vec2::new(a.cos(), a.sin()) * 10.0;
            let e = d / d.norm();
            let mut p = Covariance::identity() * 0.5;
            p[(0, 0)] += 4.0 * e.x * e.x;
            p[(1, 1)] += 4.0 * e.y * e.y;
            p[(0, 1)] += 4.0 * e.x * e.y;
            p[(1, 0)] = p[(0, 1)];
            ControlInput {
                step: k,
                bearing: e,
                estimate: Estimate::new(d, Vec2::new(5.0, 0.0)).with_covariance(p),
            }
        })
        .collect()
}

fn run(c: &mut Criterion, name: &str, ctrl: &mut dyn Controller, inputs: &[ControlInput]) {
    let mut k = 0;
    c.bench_function(name, |b| {
        b.iter(|| {
            k = (k + 1) & 1023;
            black_box(ctrl.control(black_box(&inputs[k])))
        })
    });
}

fn bench(c: &mut Criterion) {
    let inputs = inputs();
    let standoff = |law| {
        StandoffController::new(Gains::PAPER, StandoffGeometry::behind(), law, DT)
            .expect("valid settings")
    };
    let mut orbit = ExactOrbitController::new(Gains::PAPER, DT).expect("valid gains");
    run(c, "controller_step/exact-orbit", &mut orbit, &inputs);
    run(
        c,
        "controller_step/standoff-pursuit",
        &mut standoff(StandoffLaw::Pursuit),
        &inputs,
    );
    let weave = Weave {
        amplitude: 20f32.to_radians(),
        period: 0.5,
    };
    run(
        c,
        "controller_step/standoff-weave",
        &mut standoff(StandoffLaw::Weave(weave)),
        &inputs,
    );
    for horizon in [5, 10] {
        let info = InfoSeeking {
            horizon_steps: horizon,
            ..InfoSeeking::default()
        };
        run(
            c,
            &format!("controller_step/standoff-info (H = {horizon}, 5 motions)"),
            &mut standoff(StandoffLaw::Info(info)),
            &inputs,
        );
    }
}

criterion_group!(benches, bench);
criterion_main!(benches);
