//! Several targets: adding targets, missed detections and clutter changes
//! neither target 0's path nor what the single-target estimators see;
//! scans are unlabelled sets with the asked detection rate and clutter;
//! the tracker circles the designated target and tracks the others; bad
//! input is an error that names the field.

#![allow(clippy::unwrap_used)]

use bn_sim::episode::{Episode, StepRecord};
use bn_sim::method::Registry;
use bn_sim::{Models, Scenario, SimError};

/// The slow manoeuvring targets of `configs/eval/targets-*.toml`.
fn scenario(targets: usize, agents: usize, trials: usize, steps: usize) -> Scenario {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../configs/eval/targets-2.toml"
    );
    let mut s = Scenario::from_file(std::path::Path::new(path)).unwrap();
    s.trials = trials;
    s.steps = steps;
    s.targets.count = targets;
    s.team.agents = agents;
    // Short trials: GOSPA from 2 s on.
    s.targets.settle_s = 2.0;
    s
}

fn run(
    s: &Scenario,
    method: &str,
    index: usize,
) -> (bn_sim::metrics::TrialSummary, Vec<StepRecord>) {
    let m = Registry::builtin().method(method).unwrap();
    m.check(s, &Models::default()).unwrap();
    let mut records = Vec::new();
    let summary = m
        .run_trial(s, &Models::default(), index, &mut records)
        .unwrap();
    (summary, records)
}

fn field_of(e: SimError) -> String {
    match e {
        SimError::InvalidScenario { field, .. } => field,
        other => panic!("expected an invalid scenario, got {other}"),
    }
}

#[test]
fn adding_targets_changes_neither_target_0_nor_the_labelled_estimators() {
    let mut one = scenario(1, 1, 3, 300);
    one.sensor.detection_probability = 1.0;
    one.sensor.clutter_rate = 0.0;
    assert!(!one.has_scans());
    let mut three = one.clone();
    three.targets.count = 3;
    assert!(three.has_scans());
    for method in ["bearing-nav", "ekf", "sui"] {
        for index in 0..3 {
            let (a, ra) = run(&one, method, index);
            let (b, rb) = run(&three, method, index);
            assert_eq!(ra, rb, "{method} trial {index}");
            assert_eq!(a.control, b.control);
            assert_eq!(a.estimation, b.estimation);
            assert!(a.targets.is_none());
            // Three targets: bearing-nav is one track, two targets missed.
            let t = b.targets.unwrap();
            assert!((t.missed - 2.0).abs() < 0.05, "{method}: {t:?}");
        }
    }
}

#[test]
fn scans_are_shuffled_sets_with_the_asked_detections_and_clutter() {
    let mut s = scenario(2, 1, 1, 2000);
    s.sensor.detection_probability = 1.0;
    s.sensor.clutter_rate = 0.0;
    s.sensor.bearing_std = 0.0;
    let mut e = Episode::new(&s, 0);
    let mut truths = Vec::new();
    let mut target_0_first = 0;
    let mut steps = 0;
    while steps < 500 {
        let m = e.measure();
        let scan = e.scans()[0];
        assert_eq!(scan.len(), 2);
        e.target_positions(&mut truths);
        let agent = e.agent_position(0);
        for (j, t) in truths.iter().enumerate() {
            let d = (t - agent).normalize();
            assert!(
                scan.bearings()
                    .iter()
                    .any(|b| (f64::from(b.x) - d.x).abs() < 1e-6
                        && (f64::from(b.y) - d.y).abs() < 1e-6),
                "target {j} missing from the scan at step {steps}"
            );
        }
        if scan.bearings()[0] == m.observation.bearing {
            target_0_first += 1;
        }
        e.act(
            &m,
            m.truth,
            &mut bn_control::ExactOrbitController::new(s.gains(), s.dt as f32).unwrap(),
            &mut (),
        );
        steps += 1;
    }
    // Shuffled: target 0 comes first about half the time.
    assert!((150..350).contains(&target_0_first), "{target_0_first}");

    // Detections and clutter at their rates.
    let mut s = scenario(3, 1, 1, 2000);
    s.sensor.detection_probability = 0.7;
    s.sensor.clutter_rate = 2.5;
    let mut e = Episode::new(&s, 0);
    let mut sizes = 0usize;
    let mut controller = bn_control::ExactOrbitController::new(s.gains(), s.dt as f32).unwrap();
    for _ in 0..2000 {
        let m = e.measure();
        sizes += e.scans()[0].len();
        e.act(&m, m.truth, &mut controller, &mut ());
    }
    let mean = sizes as f64 / 2000.0;
    // 3 × 0.7 detections + 2.5 false bearings = 4.6 per scan.
    assert!((mean - 4.6).abs() < 0.15, "mean scan size {mean}");
}

#[test]
fn the_trackers_circle_the_designated_target_and_track_the_other() {
    let s = scenario(2, 1, 6, 1000);
    for method in ["gnn-ekf", "jpda-ekf"] {
        for index in 0..6 {
            let (summary, _) = run(&s, method, index);
            assert!(!summary.lost, "{method} trial {index}");
            assert!(
                summary.control.whole < 0.5,
                "{method} trial {index}: {summary:?}"
            );
            let t = summary.targets.unwrap();
            assert!(t.gospa < 2.0, "{method} trial {index}: {t:?}");
            assert_eq!(t.switches, 0, "{method} trial {index}");
        }
    }
}

#[test]
fn a_team_fed_into_one_tracker_beats_each_agent_alone() {
    let s = scenario(3, 3, 4, 800);
    for tracker in ["gnn-ekf", "jpda-ekf"] {
        let (mut alone, mut central) = (0.0, 0.0);
        for index in 0..4 {
            alone += run(&s, tracker, index).0.targets.unwrap().gospa;
            central += run(&s, &format!("central:{tracker}"), index)
                .0
                .targets
                .unwrap()
                .gospa;
        }
        assert!(
            central < alone,
            "{tracker}: central {central} alone {alone}"
        );
        assert!(
            central / 4.0 < 1.0,
            "{tracker}: central mean GOSPA {}",
            central / 4.0
        );
    }
    let err = Registry::builtin()
        .method("distributed:gnn-ekf")
        .unwrap()
        .check(&s, &Models::default())
        .unwrap_err();
    assert!(err.to_string().contains("distributed"), "{err}");
}

#[test]
fn bad_targets_and_detection_models_are_errors_that_name_the_field() {
    let base = scenario(2, 1, 1, 10);
    let bad = |f: &dyn Fn(&mut Scenario)| {
        let mut s = base.clone();
        f(&mut s);
        field_of(s.validate().unwrap_err())
    };
    assert_eq!(
        bad(&|s| s.sensor.detection_probability = 0.0),
        "sensor.detection_probability"
    );
    assert_eq!(
        bad(&|s| s.sensor.detection_probability = 1.5),
        "sensor.detection_probability"
    );
    assert_eq!(
        bad(&|s| s.sensor.detection_probability = f64::NAN),
        "sensor.detection_probability"
    );
    assert_eq!(
        bad(&|s| s.sensor.clutter_rate = -1.0),
        "sensor.clutter_rate"
    );
    assert_eq!(bad(&|s| s.targets.count = 9), "targets.count");
    assert_eq!(bad(&|s| s.targets.count = 0), "targets.count");
    assert_eq!(bad(&|s| s.targets.gospa_c = 0.0), "targets.gospa_c");
    assert_eq!(bad(&|s| s.targets.settle_s = -1.0), "targets.settle_s");
    // A TOML file with a bad field names it, and so does a tracker table.
    let err = Scenario::parse_value(serde_json::json!({
        "base": "nonholonomic",
        "targets": { "count": 12 }
    }))
    .and_then(|s| s.validate())
    .unwrap_err();
    assert!(err.to_string().contains("targets.count"), "{err}");
    let mut s = base.clone();
    s.estimators
        .insert("gnn-ekf".into(), serde_json::json!({ "gate": -1.0 }));
    let err = Registry::builtin()
        .method("gnn-ekf")
        .unwrap()
        .check(&s, &Models::default())
        .unwrap_err();
    assert_eq!(field_of(err), "estimators.gnn-ekf.gate");
}

#[test]
fn a_trial_is_the_same_alone_or_in_an_evaluation() {
    // `evaluate` runs the trials on every worker thread in any order; each
    // trial must be what it is when run alone.
    let s = scenario(3, 1, 6, 300);
    let methods = Registry::builtin().methods("gnn-ekf,bearing-nav").unwrap();
    let report = bn_sim::eval::evaluate(&s, &methods, &Models::default(), &|_| {}).unwrap();
    for (index, trial) in report.trials.iter().enumerate() {
        assert_eq!(
            trial.results[0],
            run(&s, "gnn-ekf", index).0,
            "trial {index}"
        );
        assert_eq!(
            trial.results[1],
            run(&s, "bearing-nav", index).0,
            "trial {index}"
        );
    }
}

#[test]
fn enclosing_the_group_keeps_every_target_at_least_d_star_away() {
    // Three targets, three agents on one tracker, and one agent alone:
    // after settling, no true target comes much inside d* of an agent,
    // while circling target 0 at d* lets the others come closer.
    for (agents, method) in [(3, "central:gnn-ekf+enclose"), (1, "gnn-ekf+enclose")] {
        let s = scenario(3, agents, 3, 400);
        let (mut enclosed, mut circled) = (0.0, 0.0);
        for index in 0..3 {
            let t = run(&s, method, index).0.targets.unwrap();
            assert!(t.min_clearance > -1.0, "{method} trial {index}: {t:?}");
            assert!(
                t.clearance_violation < 0.05,
                "{method} trial {index}: {t:?}"
            );
            enclosed += t.clearance;
            let base = method.trim_end_matches("+enclose");
            circled += run(&s, base, index).0.targets.unwrap().clearance;
        }
        assert!(enclosed > circled + 3.0, "{method}: {enclosed} {circled}");
    }
}

#[test]
fn the_enclose_controller_is_registered_and_checks_its_table() {
    let registry = Registry::builtin();
    let m = registry.method("central:gnn-ekf+enclose").unwrap();
    assert_eq!(m.controller().name, "enclose");
    let mut s = scenario(3, 3, 1, 10);
    m.check(&s, &Models::default()).unwrap();
    s.controllers.insert(
        "enclose".into(),
        serde_json::json!({ "k_t": 30.0, "clearance": 12.0 }),
    );
    m.check(&s, &Models::default()).unwrap();
    for (field, value) in [("k_t", -1.0), ("k_r", 0.0), ("clearance", -2.0)] {
        let mut s = s.clone();
        s.controllers
            .insert("enclose".into(), serde_json::json!({ field: value }));
        let err = m.check(&s, &Models::default()).unwrap_err();
        assert_eq!(field_of(err), format!("controllers.enclose.{field}"));
    }
    let mut s = s.clone();
    s.controllers
        .insert("enclose".into(), serde_json::json!({ "radius": 3.0 }));
    let err = m.check(&s, &Models::default()).unwrap_err();
    assert!(err.to_string().contains("radius"), "{err}");
}
