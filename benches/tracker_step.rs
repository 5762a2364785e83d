//! One multi-target tracker step (`gnn-ekf`, `jpda-ekf`): predict every
//! track, then associate one scan of 5 bearings (3 targets and 2 false
//! ones) with 3 confirmed tracks by global nearest neighbour or by JPDA,
//! correct, and manage the table; and the same with three agents' scans
//! fed to one tracker.
//!
//! `cargo bench --bench tracker_step`

use bearing_nav::estimators::math::Vec2;
use bearing_nav::estimators::tracker::{Association, Scan, Tracker, TrackerParams};
use core::hint::black_box;
use criterion::{BatchSize, Criterion, criterion_group, criterion_main};

const DT: f32 = 0.02;
const TARGETS: [Vec2; 3] = [
    Vec2::new(0.0, 0.0),
    Vec2::new(-14.0, -14.0),
    Vec2::new(-14.0, 14.0),
];

/// Agent `a` of `n` on a 10 m circle about target 0 at step `k`.
fn agent(k: usize, a: usize, n: usize) -> Vec2 {
    let phase = k as f32 * DT + a as f32 * core::f32::consts::TAU / n as f32;
    Vec2::new(10.0 * phase.cos(), 10.0 * phase.sin())
}

/// Agent `a`'s scan at step `k`: the three targets and two false bearings.
fn scan(k: usize, a: usize, n: usize) -> Scan {
    let at = agent(k, a, n);
    let mut s = Scan::new(at, Vec2::zeros());
    for t in TARGETS {
        s.push((t - at).normalize());
    }
    let c = 0.7 * k as f32;
    s.push(Vec2::new(c.cos(), c.sin()));
    s.push(Vec2::new((2.0 * c).sin(), (2.0 * c).cos()));
    s
}

/// A tracker that has followed the targets for 300 steps with `n` agents
/// (three confirmed tracks), and the scans of the next step.
fn settled(n: usize, association: Association) -> (Tracker, Vec<Scan>) {
    let mut tracker = Tracker::new(TrackerParams {
        clutter_rate: 2.0,
        association,
        ..TrackerParams::new(DT, Vec2::new(5.0, 0.0))
    })
    .expect("valid parameters");
    for k in 0..300 {
        let scans: Vec<Scan> = (0..n).map(|a| scan(k, a, n)).collect();
        let _ = tracker.step_scans(&scans, &agent(k, 0, n));
    }
    assert_eq!(tracker.confirmed().count(), 3, "three confirmed tracks");
    (tracker, (0..n).map(|a| scan(300, a, n)).collect())
}

fn bench(c: &mut Criterion) {
    let mut group = c.benchmark_group("tracker_step");
    for (name, n, association) in [
        ("gnn, 3 tracks, 5 bearings", 1, Association::Gnn),
        ("jpda, 3 tracks, 5 bearings", 1, Association::Jpda),
        ("gnn, 3 tracks, 3 agents x 5 bearings", 3, Association::Gnn),
        (
            "jpda, 3 tracks, 3 agents x 5 bearings",
            3,
            Association::Jpda,
        ),
    ] {
        let (tracker, scans) = settled(n, association);
        let own = scans[0].agent_position;
        group.bench_function(name, |b| {
            b.iter_batched_ref(
                || tracker.clone(),
                |t| black_box(t.step_scans(black_box(&scans), &own)),
                BatchSize::SmallInput,
            )
        });
    }
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
