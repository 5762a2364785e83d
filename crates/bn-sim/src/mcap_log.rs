//! One closed-loop run of every method as an MCAP file that Foxglove shows
//! natively (feature `mcap`).
//!
//! Channels:
//!
//! | topic | schema (encoding) | content |
//! |---|---|---|
//! | `/scene` | `foxglove.SceneUpdate` (protobuf) | the target and the desired orbit (radius `d*` around it); per method the agent, its measured bearing (an arrow from the agent) and its estimate of the target; with several targets or clutter also the other targets, and per method its scan (every bearing, clutter in grey) and its confirmed tracks (id, 2σ covariance ellipse; the designated one larger) |
//! | `/errors/<method>` | `bn.StepErrors` (JSON) | `control`, `estimation` (m) and `range` per step, for the Plot panel |
//! | `/truth` | `bn.Truth` (JSON) | target position and velocity per step |
//! | `/observations/<method>` | `bn.Observation` (JSON) | what the method's estimator saw: the bearing, the agent velocity `u(k−1)` and position, per step (read back by [`read_observations`] for `bn-cli replay`) |
//!
//! `/scene` is written with the official types of the Foxglove SDK
//! (`foxglove::schemas`), encoded as the SDK encodes them (protobuf), and
//! its schema in the file is the SDK's own (a protobuf
//! `FileDescriptorSet`). The project's `bn.*` channels, for which no
//! official type fits, are JSON with complete JSON schemas (every field
//! typed and required, no other fields).
//!
//! # Timestamps
//!
//! Every message's `log_time` and `publish_time`, and every scene entity's
//! `timestamp`, is simulated time after a fixed epoch: step `k` is at
//! [`EPOCH_NS`]` + k · dt`, with [`EPOCH_NS`] = 2000-01-01T00:00:00Z
//! (946 684 800 s after the Unix epoch), so Foxglove shows the run as
//! starting at midnight on 1 January 2000 rather than in 1970.
//! [`read_observations`] subtracts the epoch again (and reads older
//! recordings, which start at 0, as they are).
//!
//! Recording is separate from evaluation: [`record_methods`] (in
//! [`record`](crate::record)) reruns the
//! trial with a step recorder; [`evaluate`](crate::eval::evaluate) never
//! records.

use alloc::collections::BTreeMap;
use alloc::string::{String, ToString};
use alloc::vec::Vec;
use std::io::{Seek, Write};

use foxglove::Encode;
use foxglove::schemas::{
    ArrowPrimitive, Color, KeyValuePair, LinePrimitive, Point3, Pose, Quaternion, SceneEntity,
    SceneUpdate, SpherePrimitive, TextPrimitive, Timestamp, Vector3, line_primitive,
};
use serde_json::{Value, json};

use crate::error::SimError;
use crate::method::Method;
pub use crate::record::{MethodRun, record_methods};

/// Schema name of the scene channel (Foxglove's well-known type, from the
/// SDK).
pub const SCENE_SCHEMA: &str = "foxglove.SceneUpdate";
/// Schema name of the per-method error channels.
pub const ERRORS_SCHEMA: &str = "bn.StepErrors";
/// Schema name of the ground-truth channel.
pub const TRUTH_SCHEMA: &str = "bn.Truth";
/// Schema name of the estimators' observations.
pub const OBSERVATION_SCHEMA: &str = "bn.Observation";

/// The recordings' epoch, 2000-01-01T00:00:00Z, in seconds after the Unix
/// epoch: step `k` is at `EPOCH_SECONDS + k · dt`.
pub const EPOCH_SECONDS: u64 = 946_684_800;
/// [`EPOCH_SECONDS`] in nanoseconds (MCAP's unit of time).
pub const EPOCH_NS: u64 = EPOCH_SECONDS * 1_000_000_000;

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

/// An error of the SDK's encoder (it has none with a growing buffer), as a
/// [`SimError`].
fn encode_error(e: &impl core::fmt::Display) -> SimError {
    SimError::Io {
        path: "<mcap>".into(),
        source: std::io::Error::other(alloc::format!("encoding {SCENE_SCHEMA}: {e}")),
    }
}

/// An `{x, y}` pair of numbers, both required.
fn xy_schema(description: &str) -> Value {
    json!({"type": "object", "description": description,
           "properties": {"x": {"type": "number"}, "y": {"type": "number"}},
           "required": ["x", "y"], "additionalProperties": false})
}

/// The step index every `bn.*` message carries.
fn step_schema() -> Value {
    json!({"type": "integer", "minimum": 0, "description": "step index k (the message is at k dt after the epoch)"})
}

fn errors_schema() -> Value {
    json!({
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "title": ERRORS_SCHEMA,
        "description": "Per-step errors of one method (m)",
        "type": "object",
        "properties": {
            "step": step_schema(),
            "control": {"type": "number", "minimum": 0, "description": "| ||d|| - d* | (m)"},
            "estimation": {"type": "number", "minimum": 0, "description": "||p_T - p_hat_T|| (m)"},
            "range": {"type": "number", "minimum": 0, "description": "||d||, agent to target (m)"}
        },
        "required": ["step", "control", "estimation", "range"],
        "additionalProperties": false
    })
}

fn truth_schema() -> Value {
    json!({
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "title": TRUTH_SCHEMA,
        "description": "Ground truth of the target",
        "type": "object",
        "properties": {
            "step": step_schema(),
            "target_position": xy_schema("target position p_T (m)"),
            "target_velocity": xy_schema("target velocity v_T (m/s)")
        },
        "required": ["step", "target_position", "target_velocity"],
        "additionalProperties": false
    })
}

fn observation_schema() -> Value {
    json!({
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "title": OBSERVATION_SCHEMA,
        "description": "What an estimator saw at one step (f32 values)",
        "type": "object",
        "properties": {
            "step": step_schema(),
            "bearing": xy_schema("measured bearing, a unit vector from the agent towards the target"),
            "agent_velocity": xy_schema("agent velocity u(k-1) applied over the previous step (m/s)"),
            "agent_position": xy_schema("agent position p_A (m)")
        },
        "required": ["step", "bearing", "agent_velocity", "agent_position"],
        "additionalProperties": false
    })
}

/// An opaque colour.
fn rgb([r, g, b]: [f64; 3]) -> Color {
    Color { r, g, b, a: 1.0 }
}

/// A method's colour (RGBA), from its registry entry (the figures' too).
fn color(method: Method) -> Color {
    rgb(method.colour().unit())
}

/// A scene coordinate, rounded to the millimetre (display only; the error
/// and truth channels keep full precision).
fn mm(v: f64) -> f64 {
    (v * 1e3).round() / 1e3
}

/// A scene point in the plane `z = 0`.
fn point(x: f64, y: f64) -> Point3 {
    Point3 {
        x: mm(x),
        y: mm(y),
        z: 0.0,
    }
}

/// A pose at `(x, y, 0)` turned by `yaw` (rad) about `z`.
fn pose(x: f64, y: f64, yaw: f64) -> Pose {
    let (s, c) = (0.5 * yaw).sin_cos();
    Pose {
        position: Some(Vector3 {
            x: mm(x),
            y: mm(y),
            z: 0.0,
        }),
        orientation: Some(Quaternion {
            x: 0.0,
            y: 0.0,
            z: s,
            w: c,
        }),
    }
}

fn sphere(x: f64, y: f64, size: f64, color: Color) -> SpherePrimitive {
    SpherePrimitive {
        pose: Some(pose(x, y, 0.0)),
        size: Some(Vector3 {
            x: size,
            y: size,
            z: size,
        }),
        color: Some(color),
    }
}

/// An entity in frame `world` that stays until replaced (zero lifetime),
/// labelled in its metadata.
fn entity(id: &str, timestamp: Timestamp, label: &str) -> SceneEntity {
    SceneEntity {
        timestamp: Some(timestamp),
        frame_id: "world".into(),
        id: id.into(),
        lifetime: None,
        frame_locked: false,
        metadata: vec![KeyValuePair {
            key: "label".into(),
            value: label.into(),
        }],
        ..SceneEntity::default()
    }
}

/// The desired orbit: a closed line strip of radius `d_star` around `(x, y)`.
fn orbit(x: f64, y: f64, d_star: f64, color: Color) -> LinePrimitive {
    let points = (0..=48)
        .map(|i| {
            let a = core::f64::consts::TAU * f64::from(i) / 48.0;
            point(x + d_star * a.cos(), y + d_star * a.sin())
        })
        .collect();
    LinePrimitive {
        r#type: line_primitive::Type::LineStrip as i32,
        pose: Some(pose(0.0, 0.0, 0.0)),
        thickness: 0.1,
        scale_invariant: false,
        points,
        color: Some(color),
        colors: Vec::new(),
        indices: Vec::new(),
    }
}

/// The measured bearing `(bx, by)` as an arrow of length `length` from the
/// agent at `(x, y)`.
fn bearing_arrow(x: f64, y: f64, bx: f64, by: f64, length: f64, color: Color) -> ArrowPrimitive {
    ArrowPrimitive {
        pose: Some(pose(x, y, by.atan2(bx))),
        shaft_length: 0.8 * length,
        shaft_diameter: 0.15,
        head_length: 0.2 * length,
        head_diameter: 0.4,
        color: Some(color),
    }
}

/// The time of step `k` after [`EPOCH_NS`] (ns).
fn step_nanos(k: usize, dt: f64) -> Result<u64, SimError> {
    let after = (k as f64 * dt * 1e9).round();
    // Foxglove's timestamps have u32 seconds: up to 2106.
    let last = f64::from(u32::MAX) * 1e9 - EPOCH_NS as f64;
    if !(0.0..last).contains(&after) {
        return Err(crate::error::invalid(
            "dt",
            alloc::format!("step {k} at {dt} s per step is past what an MCAP scene can time"),
        ));
    }
    Ok(EPOCH_NS + after as u64)
}

/// A Foxglove timestamp from nanoseconds after the Unix epoch.
fn timestamp(nanos: u64) -> Result<Timestamp, SimError> {
    let sec = u32::try_from(nanos / 1_000_000_000)
        .map_err(|_| crate::error::invalid("dt", "a step is past what an MCAP scene can time"))?;
    // Below 10^9: no carry, so never `None`.
    Timestamp::new_checked(sec, (nanos % 1_000_000_000) as u32)
        .ok_or_else(|| crate::error::invalid("dt", "a step is past what an MCAP scene can time"))
}

/// The JSON schema of a `bn.*` channel (`ERRORS_SCHEMA`, `TRUTH_SCHEMA`
/// or `OBSERVATION_SCHEMA`), as the recordings embed it and the live
/// server advertises it; `None` for any other name.
#[must_use]
pub fn json_schema(name: &str) -> Option<Value> {
    match name {
        ERRORS_SCHEMA => Some(errors_schema()),
        TRUTH_SCHEMA => Some(truth_schema()),
        OBSERVATION_SCHEMA => Some(observation_schema()),
        _ => None,
    }
}

/// The messages of one step, the same for the MCAP recording and the live
/// server: one home for each message.
#[derive(Debug, Clone, PartialEq)]
pub struct StepMessages {
    /// The step's time, nanoseconds after the Unix epoch
    /// ([`EPOCH_NS`]` + k · dt`).
    pub nanos: u64,
    /// `/scene`: the target, the orbit, and per method the agent, its
    /// bearing and its estimate.
    pub scene: SceneUpdate,
    /// `/errors/<method>` (`bn.StepErrors`), one per run, in the runs' order.
    pub errors: Vec<Value>,
    /// `/observations/<method>` (`bn.Observation`), one per run.
    pub observations: Vec<Value>,
    /// `/truth` (`bn.Truth`).
    pub truth: Value,
}

/// Checks that `runs` (one per method, as from [`record_methods`]) have the
/// same number of steps, all of them timeable at `dt`, and returns it.
///
/// # Errors
/// Runs of different lengths, or a step past what a Foxglove timestamp
/// holds (the year 2106).
pub fn checked_steps(runs: &[MethodRun], dt: f64) -> Result<usize, SimError> {
    let steps = runs.first().map_or(0, |r| r.steps.len());
    if runs.iter().any(|r| r.steps.len() != steps) {
        return Err(crate::error::invalid(
            "runs",
            "every method must record the same number of steps",
        ));
    }
    step_nanos(steps.saturating_sub(1), dt)?;
    Ok(steps)
}

/// The messages of step `k` of `runs` (checked with [`checked_steps`]).
/// `d_star` draws the desired orbit (and the length of the bearing
/// arrows) and `dt` times them, step `k` at [`EPOCH_NS`]` + k · dt`.
///
/// # Errors
/// `k` is not a step of every run, or past what a timestamp holds.
pub fn step_messages(
    runs: &[MethodRun],
    k: usize,
    d_star: f64,
    dt: f64,
) -> Result<StepMessages, SimError> {
    let nanos = step_nanos(k, dt)?;
    let time = timestamp(nanos)?;
    let missing = || crate::error::invalid("runs", alloc::format!("no step {k} in every run"));
    let reference = runs
        .first()
        .and_then(|r| r.steps.get(k))
        .ok_or_else(missing)?;
    let (tx, ty) = (reference.target_position.x, reference.target_position.y);
    let mut target = entity("target", time, "target (truth)");
    target.spheres.push(sphere(
        tx,
        ty,
        1.2,
        Color {
            r: 0.85,
            g: 0.1,
            b: 0.1,
            a: 1.0,
        },
    ));
    if let Some(frame) = runs.iter().find_map(|r| r.scans.get(k)) {
        for p in frame.targets().iter().skip(1) {
            target.spheres.push(sphere(
                p.x,
                p.y,
                1.2,
                Color {
                    r: 0.85,
                    g: 0.45,
                    b: 0.1,
                    a: 1.0,
                },
            ));
        }
    }
    let mut entities = vec![target];
    let mut errors = Vec::with_capacity(runs.len());
    let mut observations = Vec::with_capacity(runs.len());
    for run in runs {
        let s = run.steps.get(k).ok_or_else(missing)?;
        let name = run.method.name();
        let label = run.method.label();
        let c = color(run.method);
        let (ax, ay) = (s.agent_position.x, s.agent_position.y);
        let mut agent = entity(
            &alloc::format!("{name}/agent"),
            time,
            &alloc::format!("{label} agent, desired orbit"),
        );
        agent.spheres.push(sphere(ax, ay, 0.8, c));
        agent.lines.push(orbit(tx, ty, d_star, c));
        entities.push(agent);
        let o = &s.observation;
        let mut bearing = entity(
            &alloc::format!("{name}/bearing"),
            time,
            &alloc::format!("{label} measured bearing"),
        );
        bearing.arrows.push(bearing_arrow(
            ax,
            ay,
            f64::from(o.bearing.x),
            f64::from(o.bearing.y),
            d_star,
            Color { a: 0.7, ..c },
        ));
        entities.push(bearing);
        let mut estimate = entity(
            &alloc::format!("{name}/estimate"),
            time,
            &alloc::format!("{label} estimate of the target"),
        );
        estimate.spheres.push(sphere(
            s.estimate_position.x,
            s.estimate_position.y,
            0.8,
            Color { a: 0.5, ..c },
        ));
        entities.push(estimate);
        if let Some(frame) = run.scans.get(k) {
            entities.push(scan_entity(&name, &label, time, frame, d_star, c));
            if frame.tracker {
                entities.push(tracks_entity(&name, &label, time, frame, c));
            }
        }
        let range = (s.target_position - s.agent_position).norm();
        errors.push(json!({"step": k, "control": s.errors.control,
                           "estimation": s.errors.estimation, "range": range}));
        let xy = |v: &bn_estimators::math::Vec2| json!({"x": v.x, "y": v.y});
        observations.push(json!({"step": k, "bearing": xy(&o.bearing),
                                 "agent_velocity": xy(&o.agent_velocity),
                                 "agent_position": xy(&o.agent_position)}));
    }
    let truth = json!({"step": k,
        "target_position": {"x": tx, "y": ty},
        "target_velocity": {"x": reference.target_velocity.x, "y": reference.target_velocity.y}});
    Ok(StepMessages {
        nanos,
        scene: SceneUpdate {
            deletions: Vec::new(),
            entities,
        },
        errors,
        observations,
        truth,
    })
}

/// `{name}/scan`: every bearing of the agent's scan as an arrow from the
/// agent, a target's detection in the method's colour, clutter in grey.
fn scan_entity(
    name: &str,
    label: &str,
    time: Timestamp,
    frame: &crate::record::ScanFrame,
    d_star: f64,
    c: Color,
) -> SceneEntity {
    let mut e = entity(
        &alloc::format!("{name}/scan"),
        time,
        &alloc::format!("{label} scan: detections, clutter in grey"),
    );
    let (ax, ay) = (
        f64::from(frame.scan.agent_position.x),
        f64::from(frame.scan.agent_position.y),
    );
    let grey = Color {
        r: 0.55,
        g: 0.55,
        b: 0.55,
        a: 0.6,
    };
    for (b, &o) in frame.scan.bearings().iter().zip(frame.origins()) {
        let color = if o == crate::scan::CLUTTER {
            grey
        } else {
            Color { a: 0.45, ..c }
        };
        e.arrows.push(bearing_arrow(
            ax,
            ay,
            f64::from(b.x),
            f64::from(b.y),
            1.5 * d_star,
            color,
        ));
    }
    e
}

/// `{name}/tracks`: every confirmed track as a sphere with its id and the
/// 2σ ellipse of its position covariance; the designated one larger.
fn tracks_entity(
    name: &str,
    label: &str,
    time: Timestamp,
    frame: &crate::record::ScanFrame,
    c: Color,
) -> SceneEntity {
    let mut e = entity(
        &alloc::format!("{name}/tracks"),
        time,
        &alloc::format!("{label} confirmed tracks (2σ ellipses)"),
    );
    for t in frame.tracks() {
        let (x, y) = (t.position.x, t.position.y);
        let size = if t.designated { 1.0 } else { 0.6 };
        e.spheres.push(sphere(x, y, size, Color { a: 0.8, ..c }));
        e.lines.push(ellipse(x, y, &t.position_covariance, 2.0, c));
        e.texts.push(TextPrimitive {
            pose: Some(pose(x + 0.8, y + 0.8, 0.0)),
            billboard: true,
            font_size: 14.0,
            scale_invariant: true,
            color: Some(c),
            text: if t.designated {
                alloc::format!("#{} (designated)", t.id)
            } else {
                alloc::format!("#{}", t.id)
            },
        });
    }
    e
}

/// The `sigmas`-σ ellipse of a 2 × 2 covariance (row-major) about `(x,
/// y)`, as a closed line strip; a point for a covariance that is not
/// positive semi-definite.
fn ellipse(x: f64, y: f64, cov: &[f64; 4], sigmas: f64, color: Color) -> LinePrimitive {
    let (a, b, d) = (cov[0], 0.5 * (cov[1] + cov[2]), cov[3]);
    // Eigen-decomposition of [[a, b], [b, d]].
    let mean = 0.5 * (a + d);
    let half = (0.25 * (a - d) * (a - d) + b * b).sqrt();
    let (l1, l2) = ((mean + half).max(0.0), (mean - half).max(0.0));
    let angle = 0.5 * (2.0 * b).atan2(a - d);
    let (r1, r2) = (sigmas * l1.sqrt(), sigmas * l2.sqrt());
    let (ca, sa) = (angle.cos(), angle.sin());
    let finite = r1.is_finite() && r2.is_finite() && angle.is_finite();
    let points = (0..=32)
        .map(|i| {
            let t = core::f64::consts::TAU * f64::from(i) / 32.0;
            let (u, v) = if finite {
                (r1 * t.cos(), r2 * t.sin())
            } else {
                (0.0, 0.0)
            };
            point(x + ca * u - sa * v, y + sa * u + ca * v)
        })
        .collect();
    LinePrimitive {
        r#type: line_primitive::Type::LineStrip as i32,
        pose: Some(pose(0.0, 0.0, 0.0)),
        thickness: 1.5,
        scale_invariant: true,
        points,
        color: Some(Color { a: 0.8, ..color }),
        colors: Vec::new(),
        indices: Vec::new(),
    }
}

/// Writes `runs` (the same trial, one run per method, as from
/// [`record_methods`]) to `out` as MCAP, the messages of each step from
/// [`step_messages`]. `d_star` draws the desired orbit (and the length of
/// the bearing arrows) and `dt` times the messages, step `k` at
/// [`EPOCH_NS`]` + k · dt`.
pub fn write_mcap<W: Write + Seek>(
    out: W,
    runs: &[MethodRun],
    d_star: f64,
    dt: f64,
) -> Result<McapStats, SimError> {
    // Every step's time is checked before anything is written.
    let steps = checked_steps(runs, dt)?;
    let options = mcap::WriteOptions::new()
        .compression(None)
        .profile("bearing-nav");
    let mut w = mcap::Writer::with_options(out, options).map_err(mcap_error)?;
    let encode = |v: &Value| v.to_string().into_bytes();
    // The scene: the SDK's schema (a protobuf FileDescriptorSet) and
    // message encoding.
    let sdk_schema =
        SceneUpdate::get_schema().ok_or_else(|| encode_error(&"the SDK has no schema"))?;
    let scene_schema = w
        .add_schema(&sdk_schema.name, &sdk_schema.encoding, &sdk_schema.data)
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
        .add_channel(
            scene_schema,
            "/scene",
            &SceneUpdate::get_message_encoding(),
            &no_metadata,
        )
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
    let mut scene_bytes = Vec::new();
    for k in 0..steps {
        let m = step_messages(runs, k, d_star, dt)?;
        let header = |channel_id: u16| mcap::records::MessageHeader {
            channel_id,
            sequence: k as u32,
            log_time: m.nanos,
            publish_time: m.nanos,
        };
        for (i, run) in runs.iter().enumerate() {
            let name = run.method.name();
            w.write_to_known_channel(&header(error_channels[i]), &encode(&m.errors[i]))
                .map_err(mcap_error)?;
            count(&alloc::format!("/errors/{name}"));
            w.write_to_known_channel(
                &header(observation_channels[i]),
                &encode(&m.observations[i]),
            )
            .map_err(mcap_error)?;
            count(&alloc::format!("/observations/{name}"));
        }
        scene_bytes.clear();
        m.scene
            .encode(&mut scene_bytes)
            .map_err(|e| encode_error(&e))?;
        w.write_to_known_channel(&header(scene), &scene_bytes)
            .map_err(mcap_error)?;
        count("/scene");
        w.write_to_known_channel(&header(truth), &encode(&m.truth))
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
    /// The step period from the timestamps (s, after [`EPOCH_NS`]), if
    /// there are two steps.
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
        // Simulated time: after the epoch (older recordings start at 0).
        times.push(if message.log_time >= EPOCH_NS {
            message.log_time - EPOCH_NS
        } else {
            message.log_time
        });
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
    let dt = (times.len() >= 2)
        .then(|| times[1].checked_sub(times[0]))
        .flatten()
        .map(|n| n as f64 * 1e-9);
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
