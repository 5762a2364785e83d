//! One closed-loop run of every method as an MCAP file that Foxglove shows
//! natively (feature `mcap`).
//!
//! Channels, all JSON, timestamps in simulated time (`k · dt`, in ns):
//!
//! | topic | schema | content |
//! |---|---|---|
//! | `/scene` | `foxglove.SceneUpdate` | the target and the desired orbit (radius `d*` around it); per method the agent and its estimate of the target |
//! | `/errors/<method>` | `bn.StepErrors` | `control`, `estimation` (m) and `range` per step, for the Plot panel |
//! | `/truth` | `bn.Truth` | target position and velocity per step |
//! | `/observations/<method>` | `bn.Observation` | what the method's estimator saw: the bearing, the agent velocity `u(k−1)` and position, per step (read back by [`read_observations`] for `bn-cli replay`) |
//!
//! Recording is separate from evaluation: [`record_methods`] (in
//! [`record`](crate::record)) reruns the
//! trial with a step recorder; [`evaluate`](crate::eval::evaluate) never
//! records.

use alloc::collections::BTreeMap;
use alloc::string::{String, ToString};
use alloc::vec::Vec;
use std::io::{Seek, Write};

use serde_json::{Value, json};

use crate::error::SimError;
use crate::method::Method;
pub use crate::record::{MethodRun, record_methods};

/// Schema name of the scene channel (Foxglove's well-known type).
pub const SCENE_SCHEMA: &str = "foxglove.SceneUpdate";
/// Schema name of the per-method error channels.
pub const ERRORS_SCHEMA: &str = "bn.StepErrors";
/// Schema name of the ground-truth channel.
pub const TRUTH_SCHEMA: &str = "bn.Truth";
/// Schema name of the estimators' observations.
pub const OBSERVATION_SCHEMA: &str = "bn.Observation";

/// What [`write_mcap`] wrote.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct McapStats {
    /// Messages per topic.
    pub messages: BTreeMap<String, u64>,
    /// Steps recorded.
    pub steps: usize,
}

/// An error of the MCAP writer, as a [`SimError`].
fn mcap_error(e: mcap::McapError) -> SimError {
    SimError::Io {
        path: "<mcap>".into(),
        source: std::io::Error::other(e.to_string()),
    }
}

fn scene_schema() -> Value {
    let vec3 = json!({"type": "object", "properties": {
        "x": {"type": "number"}, "y": {"type": "number"}, "z": {"type": "number"}}});
    let quat = json!({"type": "object", "properties": {
        "x": {"type": "number"}, "y": {"type": "number"}, "z": {"type": "number"}, "w": {"type": "number"}}});
    let pose = json!({"type": "object", "properties": {"position": vec3, "orientation": quat}});
    let color = json!({"type": "object", "properties": {
        "r": {"type": "number"}, "g": {"type": "number"}, "b": {"type": "number"}, "a": {"type": "number"}}});
    let time = json!({"type": "object", "properties": {
        "sec": {"type": "integer", "minimum": 0}, "nsec": {"type": "integer", "minimum": 0}}});
    json!({
        "title": "foxglove.SceneUpdate",
        "description": "An update to the entities displayed in a 3D scene (the subset bearing-nav writes)",
        "type": "object",
        "properties": {
            "deletions": {"type": "array", "items": {"type": "object"}},
            "entities": {"type": "array", "items": {
                "type": "object",
                "properties": {
                    "timestamp": time,
                    "frame_id": {"type": "string"},
                    "id": {"type": "string"},
                    "lifetime": time,
                    "frame_locked": {"type": "boolean"},
                    "metadata": {"type": "array", "items": {"type": "object", "properties": {
                        "key": {"type": "string"}, "value": {"type": "string"}}}},
                    "spheres": {"type": "array", "items": {"type": "object", "properties": {
                        "pose": pose, "size": vec3, "color": color}}},
                    "lines": {"type": "array", "items": {"type": "object", "properties": {
                        "type": {"type": "integer"}, "pose": pose, "thickness": {"type": "number"},
                        "scale_invariant": {"type": "boolean"},
                        "points": {"type": "array", "items": vec3},
                        "color": color, "colors": {"type": "array", "items": color},
                        "indices": {"type": "array", "items": {"type": "integer"}}}}},
                    "arrows": {"type": "array"}, "cubes": {"type": "array"},
                    "cylinders": {"type": "array"}, "triangles": {"type": "array"},
                    "texts": {"type": "array"}, "models": {"type": "array"}
                }
            }}
        }
    })
}

fn errors_schema() -> Value {
    json!({
        "title": ERRORS_SCHEMA,
        "description": "Per-step errors of one method (m)",
        "type": "object",
        "properties": {
            "step": {"type": "integer"},
            "control": {"type": "number", "description": "| ||d|| - d* | (m)"},
            "estimation": {"type": "number", "description": "||p_T - p_hat_T|| (m)"},
            "range": {"type": "number", "description": "||d|| (m)"}
        }
    })
}

fn truth_schema() -> Value {
    json!({
        "title": TRUTH_SCHEMA,
        "description": "Ground truth of the target",
        "type": "object",
        "properties": {
            "step": {"type": "integer"},
            "target_position": {"type": "object", "properties": {"x": {"type": "number"}, "y": {"type": "number"}}},
            "target_velocity": {"type": "object", "properties": {"x": {"type": "number"}, "y": {"type": "number"}}}
        }
    })
}

fn observation_schema() -> Value {
    let xy = json!({"type": "object", "properties": {"x": {"type": "number"}, "y": {"type": "number"}},
                    "required": ["x", "y"]});
    json!({
        "title": OBSERVATION_SCHEMA,
        "description": "What an estimator saw at one step (f32 values)",
        "type": "object",
        "properties": {
            "step": {"type": "integer"},
            "bearing": xy.clone(),
            "agent_velocity": xy.clone(),
            "agent_position": xy
        },
        "required": ["step", "bearing", "agent_velocity", "agent_position"]
    })
}

/// A method's colour (RGBA), from its registry entry (the figures' too).
fn color(method: Method) -> Value {
    let [r, g, b] = method.colour().unit();
    json!({"r": r, "g": g, "b": b, "a": 1.0})
}

/// A scene point, rounded to the millimetre (display only; the error and
/// truth channels keep full precision).
fn point(x: f64, y: f64) -> Value {
    let mm = |v: f64| (v * 1e3).round() / 1e3;
    json!({"x": mm(x), "y": mm(y), "z": 0.0})
}

fn sphere(x: f64, y: f64, size: f64, color: Value) -> Value {
    json!({"pose": {"position": point(x, y), "orientation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}},
           "size": {"x": size, "y": size, "z": size}, "color": color})
}

fn entity(id: &str, time: Value, spheres: Vec<Value>, lines: Vec<Value>, label: &str) -> Value {
    json!({
        "timestamp": time, "frame_id": "world", "id": id,
        "lifetime": {"sec": 0, "nsec": 0}, "frame_locked": false,
        "metadata": [{"key": "label", "value": label}],
        "spheres": spheres, "lines": lines,
        "arrows": [], "cubes": [], "cylinders": [], "triangles": [], "texts": [], "models": []
    })
}

/// The desired orbit: a closed line strip of radius `d_star` around `(x, y)`.
fn orbit(x: f64, y: f64, d_star: f64, color: Value) -> Value {
    let points: Vec<Value> = (0..=48)
        .map(|i| {
            let a = core::f64::consts::TAU * f64::from(i) / 48.0;
            point(x + d_star * a.cos(), y + d_star * a.sin())
        })
        .collect();
    json!({"type": 0, "pose": {"position": point(0.0, 0.0), "orientation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}},
           "thickness": 0.1, "scale_invariant": false, "points": points, "color": color,
           "colors": [], "indices": []})
}

/// Writes `runs` (the same trial, one run per method, as from
/// [`record_methods`]) to `out` as MCAP. `d_star` draws the desired orbit
/// and `dt` times the messages.
pub fn write_mcap<W: Write + Seek>(
    out: W,
    runs: &[MethodRun],
    d_star: f64,
    dt: f64,
) -> Result<McapStats, SimError> {
    let steps = runs.first().map_or(0, |r| r.steps.len());
    if runs.iter().any(|r| r.steps.len() != steps) {
        return Err(crate::error::invalid(
            "runs",
            "every method must record the same number of steps",
        ));
    }
    let options = mcap::WriteOptions::new()
        .compression(None)
        .profile("bearing-nav");
    let mut w = mcap::Writer::with_options(out, options).map_err(mcap_error)?;
    let encode = |v: &Value| v.to_string().into_bytes();
    let scene_schema = w
        .add_schema(SCENE_SCHEMA, "jsonschema", &encode(&scene_schema()))
        .map_err(mcap_error)?;
    let errors_schema = w
        .add_schema(ERRORS_SCHEMA, "jsonschema", &encode(&errors_schema()))
        .map_err(mcap_error)?;
    let truth_schema = w
        .add_schema(TRUTH_SCHEMA, "jsonschema", &encode(&truth_schema()))
        .map_err(mcap_error)?;
    let observation_schema = w
        .add_schema(
            OBSERVATION_SCHEMA,
            "jsonschema",
            &encode(&observation_schema()),
        )
        .map_err(mcap_error)?;
    let no_metadata = BTreeMap::new();
    let scene = w
        .add_channel(scene_schema, "/scene", "json", &no_metadata)
        .map_err(mcap_error)?;
    let truth = w
        .add_channel(truth_schema, "/truth", "json", &no_metadata)
        .map_err(mcap_error)?;
    let mut error_channels = Vec::with_capacity(runs.len());
    let mut observation_channels = Vec::with_capacity(runs.len());
    for run in runs {
        let topic = alloc::format!("/errors/{}", run.method.name());
        error_channels.push(
            w.add_channel(errors_schema, &topic, "json", &no_metadata)
                .map_err(mcap_error)?,
        );
        let topic = alloc::format!("/observations/{}", run.method.name());
        observation_channels.push(
            w.add_channel(observation_schema, &topic, "json", &no_metadata)
                .map_err(mcap_error)?,
        );
    }
    let mut stats = McapStats {
        messages: BTreeMap::new(),
        steps,
    };
    let mut count = |topic: &str| *stats.messages.entry(topic.to_string()).or_insert(0) += 1;
    for k in 0..steps {
        let nanos = (k as f64 * dt * 1e9).round() as u64;
        let time = json!({"sec": nanos / 1_000_000_000, "nsec": nanos % 1_000_000_000});
        let header = |channel_id: u16| mcap::records::MessageHeader {
            channel_id,
            sequence: k as u32,
            log_time: nanos,
            publish_time: nanos,
        };
        let reference = &runs[0].steps[k];
        let (tx, ty) = (reference.target_position.x, reference.target_position.y);
        let mut entities = vec![entity(
            "target",
            time.clone(),
            vec![sphere(
                tx,
                ty,
                1.2,
                json!({"r": 0.85, "g": 0.1, "b": 0.1, "a": 1.0}),
            )],
            vec![],
            "target (truth)",
        )];
        for ((run, &channel), &obs_channel) in
            runs.iter().zip(&error_channels).zip(&observation_channels)
        {
            let s = &run.steps[k];
            let name = run.method.name();
            let c = color(run.method);
            entities.push(entity(
                &alloc::format!("{name}/agent"),
                time.clone(),
                vec![sphere(
                    s.agent_position.x,
                    s.agent_position.y,
                    0.8,
                    c.clone(),
                )],
                vec![orbit(tx, ty, d_star, c.clone())],
                &alloc::format!("{} agent, desired orbit", run.method.label()),
            ));
            let mut faded = c.clone();
            faded["a"] = json!(0.5);
            entities.push(entity(
                &alloc::format!("{name}/estimate"),
                time.clone(),
                vec![sphere(
                    s.estimate_position.x,
                    s.estimate_position.y,
                    0.8,
                    faded,
                )],
                vec![],
                &alloc::format!("{} estimate of the target", run.method.label()),
            ));
            let range = (s.target_position - s.agent_position).norm();
            let errors = json!({"step": k, "control": s.errors.control,
                                "estimation": s.errors.estimation, "range": range});
            w.write_to_known_channel(&header(channel), &encode(&errors))
                .map_err(mcap_error)?;
            count(&alloc::format!("/errors/{name}"));
            let o = &s.observation;
            let xy = |v: &bn_estimators::math::Vec2| json!({"x": v.x, "y": v.y});
            let obs = json!({"step": k, "bearing": xy(&o.bearing),
                             "agent_velocity": xy(&o.agent_velocity),
                             "agent_position": xy(&o.agent_position)});
            w.write_to_known_channel(&header(obs_channel), &encode(&obs))
                .map_err(mcap_error)?;
            count(&alloc::format!("/observations/{name}"));
        }
        let update = json!({"deletions": [], "entities": entities});
        w.write_to_known_channel(&header(scene), &encode(&update))
            .map_err(mcap_error)?;
        count("/scene");
        let t = json!({"step": k,
            "target_position": {"x": tx, "y": ty},
            "target_velocity": {"x": reference.target_velocity.x, "y": reference.target_velocity.y}});
        w.write_to_known_channel(&header(truth), &encode(&t))
            .map_err(mcap_error)?;
        count("/truth");
    }
    w.finish().map_err(mcap_error)?;
    Ok(stats)
}

/// What [`read_observations`] found in a recording.
#[derive(Debug, Clone, PartialEq)]
pub struct RecordedRun {
    /// The method whose observations these are.
    pub method: String,
    /// Its observations, step by step.
    pub observations: crate::replay::Recorded,
    /// The target's true position and velocity per step (`/truth`), if
    /// the file has them.
    pub truth: Vec<([f64; 2], [f64; 2])>,
    /// The step period from the timestamps (s), if there are two steps.
    pub dt: Option<f64>,
}

/// The observations of method `method` (or, with `None`, of the first
/// `/observations/…` channel) in an MCAP recording written by
/// [`write_mcap`], with the ground truth.
///
/// # Errors
/// Not an MCAP file, no such channel (the message lists those there are),
/// or a message that does not match `bn.Observation`.
pub fn read_observations(bytes: &[u8], method: Option<&str>) -> Result<RecordedRun, SimError> {
    let bad = |m: String| SimError::Parse {
        path: "<mcap>".into(),
        message: m,
    };
    let mut topics: Vec<String> = Vec::new();
    let mut chosen: Option<String> = method.map(|m| alloc::format!("/observations/{m}"));
    let mut rows: BTreeMap<u64, [f32; 6]> = BTreeMap::new();
    let mut truth: BTreeMap<u64, ([f64; 2], [f64; 2])> = BTreeMap::new();
    let mut times: Vec<u64> = Vec::new();
    for message in mcap::MessageStream::new(bytes).map_err(mcap_error)? {
        let message = message.map_err(mcap_error)?;
        let topic = &message.channel.topic;
        let body = || -> Result<Value, SimError> {
            serde_json::from_slice(&message.data).map_err(|e| bad(alloc::format!("{topic}: {e}")))
        };
        if topic == "/truth" {
            let v = body()?;
            let (Some(step), Some(p), Some(vel)) = (
                v["step"].as_u64(),
                xy64(&v["target_position"]),
                xy64(&v["target_velocity"]),
            ) else {
                return Err(bad(alloc::format!("/truth: not a {TRUTH_SCHEMA} message")));
            };
            truth.insert(step, (p, vel));
            continue;
        }
        let Some(name) = topic.strip_prefix("/observations/") else {
            continue;
        };
        if !topics.iter().any(|t| t == topic) {
            topics.push(topic.clone());
        }
        if chosen.is_none() {
            chosen = Some(topic.clone());
        }
        if chosen.as_deref() != Some(topic.as_str()) {
            continue;
        }
        let _ = name;
        let v = body()?;
        let (Some(step), Some(b), Some(u), Some(p)) = (
            v["step"].as_u64(),
            xy64(&v["bearing"]),
            xy64(&v["agent_velocity"]),
            xy64(&v["agent_position"]),
        ) else {
            return Err(bad(alloc::format!(
                "{topic}: not a {OBSERVATION_SCHEMA} message"
            )));
        };
        times.push(message.log_time);
        rows.insert(
            step,
            [
                b[0] as f32,
                b[1] as f32,
                u[0] as f32,
                u[1] as f32,
                p[0] as f32,
                p[1] as f32,
            ],
        );
    }
    let Some(topic) = chosen else {
        return Err(bad(
            "no /observations/<method> channel (recorded by an older bn-cli?)".into(),
        ));
    };
    if rows.is_empty() {
        return Err(bad(alloc::format!(
            "no messages on {topic}; channels with observations: {}",
            if topics.is_empty() {
                "none".to_string()
            } else {
                topics.join(", ")
            }
        )));
    }
    let steps = rows.len();
    if rows.keys().copied().ne(0..steps as u64) {
        return Err(bad(alloc::format!("{topic}: steps are not 0..{steps}")));
    }
    let mut observations = crate::replay::Recorded::default();
    for r in rows.values() {
        observations.bearing.push([r[0], r[1]]);
        observations.agent_velocity.push([r[2], r[3]]);
        observations.agent_position.push([r[4], r[5]]);
    }
    let truth: Vec<_> =
        if truth.len() >= steps && truth.keys().take(steps).copied().eq(0..steps as u64) {
            truth.into_values().take(steps).collect()
        } else {
            Vec::new()
        };
    let dt = (times.len() >= 2).then(|| (times[1] - times[0]) as f64 * 1e-9);
    Ok(RecordedRun {
        method: topic.trim_start_matches("/observations/").to_string(),
        observations,
        truth,
        dt,
    })
}

fn xy64(v: &Value) -> Option<[f64; 2]> {
    Some([v["x"].as_f64()?, v["y"].as_f64()?])
}
