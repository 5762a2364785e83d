//! Geometry and target-model properties (spec §0, §4).

#![allow(clippy::unwrap_used)] // tests may unwrap

use bearing_nav::sim::episode::{StepRecord, trial_target};
use bearing_nav::sim::math::Vec2;
use bearing_nav::sim::param::Param;
use bearing_nav::sim::rng::{CounterRng, Stream};
use bearing_nav::sim::sensor::{bearing, perp_clockwise};
use bearing_nav::sim::target::{CircleSpec, NonholonomicSpec, Target, TargetSpec};
use bearing_nav::sim::{Method, Models, Scenario};

#[test]
fn circle_speed_is_r_omega_and_positions_lie_on_the_circle() {
    for (r, omega, phase) in [
        (20.0, 0.4, -core::f64::consts::FRAC_PI_2),
        (12.5, -0.9, 0.3),
        (30.0, 0.05, 2.0),
    ] {
        let spec = TargetSpec::Circle(CircleSpec {
            radius: Param::Fixed(r),
            omega: Param::Fixed(omega),
            phase: Param::Fixed(phase),
        });
        let start = Vec2::new(1.0, -2.0);
        let mut t = spec.build(0, 1, start, 0.02, CounterRng::new(0, 0, Stream::Target));
        assert!(
            (t.position() - start).norm() < 1e-12,
            "starts at the scenario's target start"
        );
        let centre = start - Vec2::new(phase.cos(), phase.sin()) * r;
        for _ in 0..2000 {
            assert!((t.velocity().norm() - r * omega.abs()).abs() < 1e-9);
            assert!(((t.position() - centre).norm() - r).abs() < 1e-9);
            // velocity is tangent to the circle
            assert!(t.velocity().dot(&(t.position() - centre)).abs() < 1e-6);
            t.advance();
        }
    }
}

#[test]
fn paper_circle_starts_at_origin_heading_plus_x_counter_clockwise() {
    let s = Scenario::preset("circle").unwrap();
    let t = trial_target(&s, s.trials - 1); // omega = 0.4
    assert!(t.position().norm() < 1e-12);
    let v = t.velocity();
    assert!((v - Vec2::new(20.0 * 0.4, 0.0)).norm() < 1e-12, "{v:?}");
}

#[test]
fn nonholonomic_bounds_hold_and_inputs_are_redrawn_every_75_steps() {
    let spec = NonholonomicSpec::default();
    let s = Scenario::preset("nonholonomic").unwrap();
    let mut saw_top_speed = false;
    for trial in 0..200 {
        let mut t = trial_target(&s, trial);
        let Target::Nonholonomic(n) = &mut t else {
            panic!("nonholonomic preset builds a nonholonomic target")
        };
        let mut previous_inputs = (f64::NAN, f64::NAN);
        for k in 0..1000u32 {
            let v = n.speed();
            assert!(
                (spec.speed_limits[0]..=spec.speed_limits[1]).contains(&v),
                "speed {v}"
            );
            assert!(n.yaw_rate().abs() <= spec.max_yaw_rate + 1e-12);
            assert!((n.velocity().norm() - v).abs() < 1e-9);
            saw_top_speed |= v == spec.speed_limits[1];
            n.advance();
            let (a, alpha) = n.inputs();
            assert!((spec.accel[0]..=spec.accel[1]).contains(&a));
            assert!((spec.angular_accel[0]..=spec.angular_accel[1]).contains(&alpha));
            if k % 75 == 0 {
                // yaw rate was reset to 0, then took one Euler step of alpha
                assert!((n.yaw_rate() - (alpha * 0.02)).abs() < 1e-12);
                assert_ne!((a, alpha), previous_inputs, "inputs redrawn at step {k}");
            } else {
                assert_eq!((a, alpha), previous_inputs, "inputs held at step {k}");
            }
            previous_inputs = (a, alpha);
        }
    }
    assert!(saw_top_speed, "the speed clip is exercised");
}

#[test]
fn bearing_and_its_clockwise_perpendicular_follow_the_spec_sign() {
    // Agent at [15, 0], target at the origin: phi = [-1, 0], phi_bar = [0, 1].
    let phi = bearing(&Vec2::zeros(), &Vec2::new(15.0, 0.0)).unwrap();
    assert_eq!(phi, Vec2::new(-1.0, 0.0));
    assert_eq!(perp_clockwise(&phi), Vec2::new(0.0, 1.0));
    let mut rng = CounterRng::new(3, 0, Stream::Target);
    for _ in 0..1000 {
        let d = Vec2::new(rng.uniform(-50.0, 50.0), rng.uniform(-50.0, 50.0));
        let phi = bearing(&d, &Vec2::zeros()).unwrap();
        let bar = perp_clockwise(&phi);
        assert!((phi.norm() - 1.0).abs() < 1e-12);
        assert!(phi.dot(&bar).abs() < 1e-12, "perpendicular");
        assert!(phi.x * bar.y - phi.y * bar.x < 0.0, "clockwise from phi");
    }
    assert!(bearing(&Vec2::zeros(), &Vec2::zeros()).is_none());
}

#[test]
fn agent_first_moves_in_plus_y_and_circles_counter_clockwise() {
    let mut s = Scenario::preset("constant-velocity").unwrap();
    s.target = TargetSpec::ConstantVelocity(Default::default());
    s.trials = 1;
    s.steps = 200;
    if let TargetSpec::ConstantVelocity(cv) = &mut s.target {
        cv.speed = Param::Fixed(0.0);
    }
    let mut trace: Vec<StepRecord> = Vec::new();
    Method::DEGHAT
        .run_trial(&s, &Models::default(), 0, &mut trace)
        .unwrap();
    let first = &trace[0];
    assert!(
        first.command.y > 59.0 && first.command.x.abs() < 1e-3,
        "{:?}",
        first.command
    );
    // Angular momentum of the agent about the (static) target is positive.
    for r in &trace {
        let p = r.agent_position;
        assert!(p.x * r.command.y - p.y * r.command.x > 0.0);
    }
}
