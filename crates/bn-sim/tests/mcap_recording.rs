//! The MCAP recording read back with the `mcap` crate: every message valid
//! against the schema embedded in the file, `/scene` with the Foxglove
//! SDK's own protobuf schema, timestamps after the documented epoch, and
//! `read_observations` getting the step period back.

#![cfg(feature = "mcap")]
#![allow(clippy::unwrap_used)] // tests may unwrap

#[path = "support/mcap_check.rs"]
mod mcap_check;

use std::io::Cursor;

use bn_sim::Models;
use bn_sim::mcap_log::{
    EPOCH_NS, ERRORS_SCHEMA, OBSERVATION_SCHEMA, SCENE_SCHEMA, TRUTH_SCHEMA, read_observations,
    record_methods, write_mcap,
};
use bn_sim::method::Registry;
use bn_sim::scenario::Scenario;
use foxglove::Encode;
use mcap_check::{Body, check, validate};
use prost_reflect::{DynamicMessage, ReflectMessage};
use serde_json::{Value, json};

const STEPS: usize = 60;
const METHODS: [&str; 3] = ["deghat", "sui", "oracle"];

fn recording() -> (Vec<u8>, Scenario) {
    let mut scenario = Scenario::preset("circle").unwrap();
    scenario.steps = STEPS;
    let methods = Registry::builtin().methods(&METHODS.join(",")).unwrap();
    let runs = record_methods(&scenario, &methods, &Models::default(), 14).unwrap();
    let mut out = Cursor::new(Vec::new());
    let stats = write_mcap(&mut out, &runs, scenario.control.d_star, scenario.dt).unwrap();
    assert_eq!(stats.steps, STEPS);
    assert_eq!(stats.messages.len(), 2 + 2 * METHODS.len());
    (out.into_inner(), scenario)
}

/// A protobuf field of `m`, by name.
fn field(m: &DynamicMessage, name: &str) -> prost_reflect::Value {
    m.get_field_by_name(name)
        .unwrap_or_else(|| panic!("{}: no field {name}", m.descriptor().full_name()))
        .into_owned()
}

fn list(m: &DynamicMessage, name: &str) -> Vec<DynamicMessage> {
    field(m, name)
        .as_list()
        .unwrap()
        .iter()
        .map(|v| v.as_message().unwrap().clone())
        .collect()
}

fn message(m: &DynamicMessage, name: &str) -> DynamicMessage {
    field(m, name).as_message().unwrap().clone()
}

fn f64_of(m: &DynamicMessage, name: &str) -> f64 {
    field(m, name).as_f64().unwrap()
}

#[test]
fn every_message_is_valid_against_its_embedded_schema() {
    let (bytes, scenario) = recording();
    let nanos = |k: usize| EPOCH_NS + (k as f64 * scenario.dt * 1e9).round() as u64;
    let mut scenes = 0;
    let mut observations: Vec<Value> = Vec::new();
    let checked = check(&bytes, |topic, log_time, body| match body {
        Body::Proto(scene) => {
            assert_eq!(topic, "/scene");
            let k = scenes;
            scenes += 1;
            assert_eq!(log_time, nanos(k), "scene {k}");
            let entities = list(scene, "entities");
            let ids: Vec<String> = entities
                .iter()
                .map(|e| field(e, "id").as_str().unwrap().to_string())
                .collect();
            let mut expected = vec!["target".to_string()];
            for m in METHODS {
                for part in ["agent", "bearing", "estimate"] {
                    expected.push(format!("{m}/{part}"));
                }
            }
            assert_eq!(ids, expected);
            for e in &entities {
                let t = message(e, "timestamp");
                let sec = u64::try_from(field(&t, "seconds").as_i64().unwrap()).unwrap();
                let nsec = u64::try_from(field(&t, "nanos").as_i32().unwrap()).unwrap();
                assert_eq!(sec * 1_000_000_000 + nsec, log_time, "entity timestamp");
                assert_eq!(field(e, "frame_id").as_str(), Some("world"));
            }
            // The bearing arrow starts at the agent and points along the
            // measured bearing of the same step.
            let agent = &entities[1];
            let arrow = &list(&entities[2], "arrows")[0];
            let sphere = &list(agent, "spheres")[0];
            let at = message(&message(sphere, "pose"), "position");
            let tail = message(&message(arrow, "pose"), "position");
            assert_eq!(f64_of(&at, "x"), f64_of(&tail, "x"));
            assert_eq!(f64_of(&at, "y"), f64_of(&tail, "y"));
            let q = message(&message(arrow, "pose"), "orientation");
            let yaw = 2.0 * f64_of(&q, "z").atan2(f64_of(&q, "w"));
            let b = &observations[observations.len() - METHODS.len()]["bearing"];
            let measured = b["y"].as_f64().unwrap().atan2(b["x"].as_f64().unwrap());
            let diff = (yaw - measured + core::f64::consts::PI).rem_euclid(core::f64::consts::TAU)
                - core::f64::consts::PI;
            assert!(
                diff.abs() < 1e-9,
                "step {k}: arrow {yaw}, bearing {measured}"
            );
            assert!(f64_of(arrow, "shaft_length") > 0.0);
        }
        Body::Json(v) => {
            let k = v["step"].as_u64().unwrap() as usize;
            assert_eq!(log_time, nanos(k), "{topic} step {k}");
            if topic.starts_with("/observations/") {
                observations.push(v.clone());
            }
        }
    })
    .unwrap();
    assert_eq!(scenes, STEPS);
    assert_eq!(checked.counts.len(), 2 + 2 * METHODS.len());
    assert!(checked.counts.values().all(|&n| n == STEPS as u64));
    // The scene's schema is the SDK's, byte for byte.
    let scene = &checked.channels["/scene"];
    assert_eq!(scene.schema, SCENE_SCHEMA);
    assert_eq!(scene.schema_encoding, "protobuf");
    assert_eq!(scene.message_encoding, "protobuf");
    let sdk = foxglove::schemas::SceneUpdate::get_schema().unwrap();
    let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
    let embedded = summary
        .channels
        .values()
        .find(|c| c.topic == "/scene")
        .and_then(|c| c.schema.clone())
        .unwrap();
    assert_eq!(embedded.name, sdk.name);
    assert_eq!(embedded.encoding, sdk.encoding);
    assert_eq!(embedded.data.as_ref(), sdk.data.as_ref());
    // The project's channels: JSON, with their own complete schemas.
    assert_eq!(checked.channels["/truth"].schema, TRUTH_SCHEMA);
    for m in METHODS {
        let e = &checked.channels[&format!("/errors/{m}")];
        assert_eq!(
            (e.schema.as_str(), e.message_encoding.as_str()),
            (ERRORS_SCHEMA, "json")
        );
        let o = &checked.channels[&format!("/observations/{m}")];
        assert_eq!(o.schema, OBSERVATION_SCHEMA);
        assert_eq!(o.schema_encoding, "jsonschema");
    }
}

/// Every field a `bn.*` message carries is in its schema, typed and
/// required: a message with a field missing, an extra field or a wrong
/// type is refused.
#[test]
fn the_json_schemas_are_complete() {
    let (bytes, _) = recording();
    let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
    let schema_of = |name: &str| -> Value {
        let s = summary.schemas.values().find(|s| s.name == name).unwrap();
        serde_json::from_slice(&s.data).unwrap()
    };
    let errors = schema_of(ERRORS_SCHEMA);
    let good = json!({"step": 3, "control": 0.5, "estimation": 1.0, "range": 9.5});
    validate(&errors, &good, "$").unwrap();
    let mut missing = good.clone();
    missing.as_object_mut().unwrap().remove("range");
    assert!(
        validate(&errors, &missing, "$")
            .unwrap_err()
            .contains("range")
    );
    let mut extra = good.clone();
    extra["other"] = json!(1);
    assert!(
        validate(&errors, &extra, "$")
            .unwrap_err()
            .contains("other")
    );
    let mut wrong = good;
    wrong["step"] = json!(1.5);
    assert!(validate(&errors, &wrong, "$").is_err());
    for name in [TRUTH_SCHEMA, OBSERVATION_SCHEMA] {
        let schema = schema_of(name);
        let required: Vec<&str> = schema["required"]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_str().unwrap())
            .collect();
        let properties: Vec<&str> = schema["properties"]
            .as_object()
            .unwrap()
            .keys()
            .map(String::as_str)
            .collect();
        let mut sorted = required.clone();
        sorted.sort_unstable();
        assert_eq!(sorted, properties, "{name}: every property required");
        assert_eq!(schema["additionalProperties"], json!(false), "{name}");
    }
    // A truncated scene message does not decode with the embedded
    // descriptor (field 2, `entities`, 255 bytes long, none there).
    let scene = summary
        .schemas
        .values()
        .find(|s| s.name == SCENE_SCHEMA)
        .unwrap();
    let pool = prost_reflect::DescriptorPool::decode(scene.data.as_ref()).unwrap();
    let descriptor = pool.get_message_by_name(SCENE_SCHEMA).unwrap();
    assert!(DynamicMessage::decode(descriptor.clone(), &[0x12, 0xff][..]).is_err());
    assert!(DynamicMessage::decode(descriptor, &[][..]).is_ok());
}

/// Replay reads the recording back at simulated time: the epoch is
/// subtracted, so the step period is `dt`.
#[test]
fn read_observations_gets_the_step_period_back() {
    let (bytes, scenario) = recording();
    let run = read_observations(&bytes, Some("sui")).unwrap();
    assert_eq!(run.method, "sui");
    assert_eq!(run.observations.bearing.len(), STEPS);
    assert_eq!(run.truth.len(), STEPS);
    let dt = run.dt.unwrap();
    assert!((dt - scenario.dt).abs() < 1e-12, "{dt}");
}

/// With several targets and clutter, `/scene` also shows the other
/// targets, every bearing of each method's scan (clutter in grey) and a
/// tracker's confirmed tracks with their ids and ellipses; the file stays
/// valid against its schemas.
#[test]
fn several_targets_show_scans_and_tracks() {
    let mut scenario = Scenario::preset("nonholonomic").unwrap();
    scenario.steps = 80;
    scenario.targets.count = 2;
    scenario.sensor.clutter_rate = 1.5;
    scenario.noise.input_std = 0.01;
    let methods = Registry::builtin().methods("gnn-ekf,bearing-nav").unwrap();
    let runs = record_methods(&scenario, &methods, &Models::default(), 3).unwrap();
    assert!(runs.iter().all(|r| r.scans.len() == scenario.steps));
    let mut out = Cursor::new(Vec::new());
    write_mcap(&mut out, &runs, scenario.control.d_star, scenario.dt).unwrap();
    let bytes = out.into_inner();
    let mut scenes = 0;
    let mut tracked = 0;
    check(&bytes, |topic, _, body| {
        let Body::Proto(scene) = body else { return };
        assert_eq!(topic, "/scene");
        let k = scenes;
        scenes += 1;
        let entities = list(scene, "entities");
        let by_id = |id: &str| {
            entities
                .iter()
                .find(|e| field(e, "id").as_str() == Some(id))
                .cloned()
        };
        // Both targets.
        assert_eq!(list(&by_id("target").unwrap(), "spheres").len(), 2);
        for run in &runs {
            let name = run.method.name();
            let frame = &run.scans[k];
            let scan = by_id(&format!("{name}/scan")).unwrap();
            assert_eq!(list(&scan, "arrows").len(), frame.scan.len(), "step {k}");
            let tracks = by_id(&format!("{name}/tracks"));
            if name == "gnn-ekf" {
                let tracks = tracks.unwrap();
                let n = frame.tracks().len();
                assert_eq!(list(&tracks, "spheres").len(), n);
                assert_eq!(list(&tracks, "lines").len(), n);
                let texts = list(&tracks, "texts");
                for (t, v) in texts.iter().zip(frame.tracks()) {
                    let text = field(t, "text").as_str().unwrap().to_string();
                    assert!(text.starts_with(&format!("#{}", v.id)), "{text}");
                }
                tracked += usize::from(n > 0);
            } else {
                // A single-target estimator has no tracks to draw.
                assert!(tracks.is_none());
            }
        }
    })
    .unwrap();
    assert_eq!(scenes, scenario.steps);
    assert!(tracked > scenario.steps / 2, "tracks in {tracked} steps");
}
