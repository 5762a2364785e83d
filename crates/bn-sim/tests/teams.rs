//! Teams: a team of one is the single agent bit for bit; agent 0 and the
//! target do not change when agents are added; central and distributed
//! fusion agree on a perfect network; the spacing laws spread a clustered
//! team; bad teams are errors that name the field.

#![allow(clippy::unwrap_used)]

use bn_sim::episode::StepRecord;
use bn_sim::method::Registry;
use bn_sim::network::Topology;
use bn_sim::team::Spacing;
use bn_sim::{Models, Scenario, SimError};

fn scenario(agents: usize, trials: usize, steps: usize) -> Scenario {
    let mut s = Scenario::preset("nonholonomic").unwrap();
    s.trials = trials;
    s.steps = steps;
    s.team.agents = agents;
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
fn a_team_of_one_is_the_single_agent() {
    let single = scenario(1, 3, 300);
    let mut explicit = single.clone();
    explicit.team.positions = vec![single.initial.agent_position];
    for method in [
        "bearing-nav",
        "deghat",
        "ekf",
        "central:bearing-nav",
        "ci:bearing-nav",
        "sui",
    ] {
        for index in 0..3 {
            let (a, ra) = run(&single, method, index);
            let (b, rb) = run(&explicit, method, index);
            assert_eq!(a, b, "{method} trial {index}");
            assert_eq!(ra, rb, "{method} trial {index}");
            assert!(a.team.is_none());
        }
    }
    // A fused filter with one agent's bearing is the plain filter.
    for index in 0..3 {
        assert_eq!(
            run(&single, "bearing-nav", index),
            run(&single, "central:bearing-nav", index)
        );
    }
}

#[test]
fn adding_agents_changes_neither_the_target_nor_agent_0() {
    // A law without a spacing rule and no separation rule: agent 0 flies
    // exactly as alone, on its own noisy sensor's unchanged draws.
    let mut single = scenario(1, 2, 400);
    single.sensor.bearing_std = 0.01;
    single.sensor.dropout = 0.1;
    single.team.min_separation = 0.0;
    let mut team = single.clone();
    team.team.agents = 4;
    for index in 0..2 {
        let (_, alone) = run(&single, "ekf", index);
        let (summary, records) = run(&team, "ekf", index);
        let agent0: Vec<_> = records.iter().filter(|r| r.agent == 0).copied().collect();
        // Compared as text: a dropout's bearing is NaN, which is not equal to itself.
        let same = |a: &StepRecord, b: &StepRecord| format!("{a:?}") == format!("{b:?}");
        assert_eq!(alone.len(), agent0.len());
        if let Some(k) = (0..alone.len()).find(|&k| !same(&alone[k], &agent0[k])) {
            panic!(
                "trial {index}: agent 0 differs from the single agent at step {k}:\n{:?}\n{:?}",
                alone[k], agent0[k]
            );
        }
        assert_eq!(records.len(), 4 * alone.len());
        let t = summary.team.unwrap();
        assert_eq!(t.agents, 4);
        // The others saw other noise: their observations differ.
        let agent1 = records
            .iter()
            .find(|r| r.agent == 1 && r.step == 10)
            .unwrap();
        assert_ne!(agent1.observation.bearing, agent0[10].observation.bearing);
        // Every agent sees the one target.
        for r in &records {
            assert_eq!(r.target_position, alone[r.step as usize].target_position);
        }
    }
}

#[test]
fn central_and_distributed_agree_on_a_perfect_network() {
    let mut s = scenario(3, 2, 400);
    s.sensor.bearing_std = 0.01;
    for index in 0..2 {
        let (central, rc) = run(&s, "central:bearing-nav", index);
        let (distributed, rd) = run(&s, "distributed:bearing-nav", index);
        assert_eq!(central, distributed);
        assert_eq!(rc, rd);
    }
    // A late, lossy network: distributed fusion differs, and still tracks.
    s.network.loss = 0.3;
    s.network.latency_steps = 2;
    let (lossy, _) = run(&s, "distributed:bearing-nav", 0);
    let (central, _) = run(&s, "central:bearing-nav", 0);
    assert_ne!(lossy, central);
    assert!(!lossy.lost && lossy.estimation.whole.is_finite());
    assert!(lossy.estimation.last < 1.0, "{lossy:?}");
}

#[test]
fn a_clustered_team_spreads_to_the_rule_and_keeps_its_distance() {
    let s = scenario(3, 2, 1000);
    for method in ["central:bearing-nav", "bearing-nav"] {
        for index in 0..2 {
            let (summary, _) = run(&s, method, index);
            let t = summary.team.unwrap();
            assert!(t.spacing_deg.last < 3.0, "{method}: {t:?}");
            // It starts clustered (0.3 rad apart, about 104° off the rule).
            assert!(t.spacing_deg.whole > 10.0, "{method}: {t:?}");
            assert!(t.spacing_reached_s.unwrap() < 10.0, "{method}: {t:?}");
            assert_eq!(t.separation_violations, 0);
            assert!(t.min_distance >= 2.0);
            assert!(!summary.lost);
        }
    }
    // Three agents triangulate: far better than one.
    let (team, _) = run(&s, "central:bearing-nav", 0);
    let (one, _) = run(&scenario(1, 2, 1000), "bearing-nav", 0);
    assert!(
        team.estimation.whole < 0.5 * one.estimation.whole,
        "{team:?} {one:?}"
    );
}

#[test]
fn two_agents_90_degrees_apart_triangulate_better_than_180() {
    let mut informative = scenario(2, 4, 1000);
    informative.sensor.bearing_std = 0.01;
    let mut even = informative.clone();
    even.team.spacing = Spacing::Even;
    let mean = |s: &Scenario| {
        (0..4)
            .map(|i| run(s, "central:bearing-nav", i).0.estimation.last)
            .sum::<f64>()
            / 4.0
    };
    let (at_90, at_180) = (mean(&informative), mean(&even));
    assert!(at_90 < at_180, "90°: {at_90}, 180°: {at_180}");
}

#[test]
fn the_classical_ring_law_and_the_slots_differ_from_the_single_laws() {
    let s = scenario(3, 1, 300);
    let (ring, _) = run(&s, "deghat", 0);
    let mut unspaced = s.clone();
    unspaced.controllers.insert(
        "exact-orbit".into(),
        serde_json::json!({ "slot_gain": 0.0 }),
    );
    let (slots, _) = run(&s, "bearing-nav", 0);
    let (no_slots, _) = run(&unspaced, "bearing-nav", 0);
    assert!(ring.team.is_some());
    assert!(
        slots.team.unwrap().spacing_deg.last < no_slots.team.unwrap().spacing_deg.last,
        "slots must spread the team"
    );
}

#[test]
fn shared_estimates_fuse_consistently_and_beat_each_alone() {
    // The `ci` rule: each agent filters its own bearings and fuses its
    // neighbours' estimates by covariance intersection.
    let mut s = scenario(3, 3, 400);
    s.sensor.bearing_std = 0.01;
    let mean = |method: &str, s: &Scenario| {
        (0..3)
            .map(|i| run(s, method, i).0.estimation.last)
            .sum::<f64>()
            / 3.0
    };
    let (ci, alone) = (mean("ci:bearing-nav", &s), mean("bearing-nav", &s));
    assert!(ci < 0.6 * alone, "ci {ci}, each alone {alone}");
    // It differs from sharing bearings, on the same network.
    let (a, _) = run(&s, "ci:bearing-nav", 0);
    let (b, _) = run(&s, "distributed:bearing-nav", 0);
    assert_ne!(a, b);
    // Late and lossy: still tracks, nothing lost.
    s.network.loss = 0.3;
    s.network.latency_steps = 2;
    let (lossy, _) = run(&s, "ci:ekf+exact-orbit", 1);
    assert!(!lossy.lost && lossy.estimation.last < 1.0, "{lossy:?}");
    // Without a network there is nothing to fuse: an error naming it.
    s.network.topology = Topology::None;
    let ci = Registry::builtin().method("ci:bearing-nav").unwrap();
    assert_eq!(
        field_of(ci.check(&s, &Models::default()).unwrap_err()),
        "network.topology"
    );
    // Only the fused filters share estimates.
    let ukf = Registry::builtin().method("ci:ukf").unwrap();
    assert_eq!(
        field_of(
            ukf.check(&scenario(3, 1, 10), &Models::default())
                .unwrap_err()
        ),
        "method ci:ukf"
    );
}

#[test]
fn bad_teams_are_errors_that_name_the_field() {
    let registry = Registry::builtin();
    let models = Models::default();
    for agents in [0, 17] {
        assert_eq!(
            field_of(scenario(agents, 1, 10).validate().unwrap_err()),
            "team.agents"
        );
    }
    let mut twins = scenario(2, 1, 10);
    twins.team.positions = vec![[1.0, 2.0], [1.0, 2.0]];
    assert_eq!(field_of(twins.validate().unwrap_err()), "team.positions[1]");
    let mut silent = scenario(3, 1, 10);
    silent.network.topology = Topology::None;
    let bn = registry.method("bearing-nav").unwrap();
    assert_eq!(
        field_of(bn.check(&silent, &models).unwrap_err()),
        "network.topology"
    );
    // A law without a spacing rule needs no network.
    registry
        .method("ekf")
        .unwrap()
        .check(&silent, &models)
        .unwrap();
    let ukf = registry.method("central:ukf").unwrap();
    assert_eq!(
        field_of(ukf.check(&scenario(3, 1, 10), &models).unwrap_err()),
        "method central:ukf"
    );
    let mut late = scenario(3, 1, 10);
    late.sensor.latency_steps = 2;
    let central = registry.method("central:bearing-nav").unwrap();
    assert_eq!(
        field_of(central.check(&late, &models).unwrap_err()),
        "sensor.latency_steps"
    );
    let mut lossy = scenario(3, 1, 10);
    lossy.network.loss = 1.0;
    assert_eq!(field_of(lossy.validate().unwrap_err()), "network.loss");
    assert!(registry.method("telepathic:bearing-nav").is_err());
    // A scenario file's bad team fails when read, by name.
    let text = "base = \"nonholonomic\"\n[team]\nagents = 3\nposition = [[1.0, 2.0]]\n";
    let value: serde_json::Value = toml::from_str(text).unwrap();
    let err = Scenario::from_value(value).unwrap_err().to_string();
    assert!(err.contains("position"), "{err}");
}

#[test]
fn team_methods_have_names_that_round_trip() {
    let registry = Registry::builtin();
    for name in [
        "central:bearing-nav",
        "distributed:ekf+exact-orbit",
        "central:nh-ekf",
        "ci:bearing-nav",
        "ci:ekf+exact-orbit",
    ] {
        let m = registry.method(name).unwrap();
        assert_eq!(registry.method(&m.name()).unwrap(), m, "{name}");
    }
    let alone = registry.method("alone:bearing-nav").unwrap();
    assert_eq!(alone.name(), "bearing-nav");
    assert_ne!(registry.method("central:bearing-nav").unwrap(), alone);
}

#[test]
fn recordings_have_an_agent_axis_and_what_takes_one_agent_refuses_a_team() {
    let s = scenario(3, 2, 20);
    let models = Models::default();
    let m = Registry::builtin().method("bearing-nav").unwrap();
    // A recording has a row per agent and step; training windows refuse it.
    let rec = bn_sim::record::record_trials(&s, m, &models, None, &[0, 1]).unwrap();
    assert_eq!(rec.agents, 3);
    assert_eq!(rec.rows.len(), 2 * 20 * 3 * bn_sim::record::ROW_WIDTH);
    assert_ne!(rec.agent_row(1, 5, 0), rec.agent_row(1, 5, 2));
    let encoding = bn_estimators::lstm::ModelConfig {
        hidden_size: 1,
        horizon: 10,
        frame: bn_estimators::lstm::Frame::LatestBearing,
        normalization: bn_estimators::lstm::Normalization::IDENTITY,
        k_t: 60.0,
        k_r: 10.0,
        d_star: 10.0,
        dt: 0.02,
        partial_windows: bn_estimators::lstm::PartialWindows::Hold,
    };
    assert_eq!(
        field_of(rec.windows(&encoding, 0, 1).unwrap_err()),
        "team.agents"
    );
    let e = bn_sim::record::record_methods(&s, &[m], &models, 0).unwrap_err();
    assert_eq!(field_of(e), "team.agents");
}

#[test]
fn the_team_pcrb_counts_every_agents_bearings() {
    let models = Models::default();
    let m = Registry::builtin().method("central:bearing-nav").unwrap();
    let bound = |agents: usize| {
        let mut s = scenario(agents, 2, 300);
        s.sensor.bearing_std = 0.01;
        let r = bn_sim::pcrb::pcrb(&s, &[m], &models, 0.01, &|_| {}).unwrap();
        (r.methods[0].bound.last, r.methods[0].rms_error.last)
    };
    let (one, _) = bound(1);
    let (three, error) = bound(3);
    // Three agents' bearings bound the error well below one agent's.
    assert!(three < 0.7 * one, "one agent {one}, three {three}");
    assert!(three > 0.0 && error.is_finite());
}

#[test]
fn on_a_white_noise_target_the_central_filter_meets_its_models_bound() {
    // The target moves exactly as the CV EKF's model says, so the
    // centralised, model-matched filter's RMS error sits on the team PCRB
    // (it is 1.000 at 1000 trials × 1000 steps: docs/teams.md), while each
    // agent alone is far above it.
    let path =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../configs/eval/team-3-wna.toml");
    let mut s = Scenario::parse_file(&path).unwrap();
    s.trials = 12;
    s.steps = 300;
    let methods = Registry::builtin()
        .methods("central:ekf+exact-orbit,ekf+exact-orbit")
        .unwrap();
    let r = bn_sim::pcrb::pcrb(&s, &methods, &Models::default(), 0.01, &|_| {}).unwrap();
    assert_eq!(r.model, bn_sim::pcrb::WNA_MODEL);
    let (central, alone) = (&r.methods[0], &r.methods[1]);
    let ratio = central.pooled_ratio(bn_sim::scenario::Average::Whole);
    assert!((0.85..1.15).contains(&ratio), "central: {central:?}");
    assert!(
        alone.pooled_ratio(bn_sim::scenario::Average::Whole) > 2.0,
        "alone: {alone:?}"
    );
}

#[test]
fn a_teams_csv_has_the_team_columns() {
    let methods = Registry::builtin()
        .methods("bearing-nav,central:bearing-nav")
        .unwrap();
    let models = Models::default();
    let team = bn_sim::eval::evaluate(&scenario(3, 2, 120), &methods, &models, &|_| {}).unwrap();
    let csv = team.to_csv().unwrap();
    let mut lines = csv.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let columns = bn_sim::eval::CSV_COLUMNS.len() + bn_sim::eval::TEAM_CSV_COLUMNS.len();
    assert_eq!(header.len(), columns);
    assert_eq!(header[bn_sim::eval::CSV_COLUMNS.len()], "agents");
    let rows: Vec<Vec<&str>> = lines.map(|l| l.split(',').collect()).collect();
    assert_eq!(rows.len(), 4);
    for (row, (trial, method)) in rows.iter().zip([(0, 0), (0, 1), (1, 0), (1, 1)]) {
        assert_eq!(row.len(), columns, "{row:?}");
        let summary = &team.trials[trial].results[method];
        let t = summary.team.as_ref().unwrap();
        let at = |name: &str| row[header.iter().position(|h| *h == name).unwrap()];
        assert_eq!(at("agents"), "3");
        assert_eq!(at("min_distance").parse::<f64>().unwrap(), t.min_distance);
        assert_eq!(
            at("spacing_last_deg").parse::<f64>().unwrap(),
            t.spacing_deg.last
        );
        assert_eq!(
            at("separation_violations").parse::<u32>().unwrap(),
            t.separation_violations
        );
    }
    // A single agent's CSV keeps its columns.
    let one = bn_sim::eval::evaluate(&scenario(1, 2, 120), &methods, &models, &|_| {}).unwrap();
    let header = one.to_csv().unwrap().lines().next().unwrap().to_string();
    assert_eq!(header, bn_sim::eval::CSV_COLUMNS.join(","));
}
