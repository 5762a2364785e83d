//! One closed-loop run of every method served live to Foxglove over the
//! Foxglove SDK's WebSocket server (feature `live`).
//!
//! [`serve`] publishes, step by step, the messages an MCAP recording of
//! the same run holds (each from [`step_messages`], the recorder's own
//! builder): `/scene` as the SDK's protobuf `foxglove.SceneUpdate`, and
//! the JSON channels `/errors/<method>`, `/truth` and
//! `/observations/<method>` with the same JSON schemas
//! ([`json_schema`]). Step `k` goes out `k · dt / speed` wall seconds after
//! the start, stamped [`EPOCH_NS`](crate::mcap_log::EPOCH_NS)` + k · dt`
//! as in a recording. The run itself is recorded first
//! ([`record_methods`](crate::record::record_methods)): serving paces what
//! was simulated, it changes no number.

use alloc::collections::BTreeMap;
use alloc::string::{String, ToString};
use alloc::sync::Arc;
use alloc::vec::Vec;
use core::time::Duration;
use std::time::Instant;

use foxglove::schemas::SceneUpdate;
use foxglove::{Channel, Context, PartialMetadata, RawChannel, Schema};

use crate::error::SimError;
use crate::mcap_log::{
    ERRORS_SCHEMA, MethodRun, OBSERVATION_SCHEMA, TRUTH_SCHEMA, checked_steps, json_schema,
    step_messages,
};

/// The port Foxglove connects to by default (`ws://localhost:8765`).
pub const DEFAULT_PORT: u16 = 8765;

/// How [`serve`] serves a run.
#[derive(Debug, Clone, PartialEq)]
pub struct LiveOptions {
    /// The address the server listens on (loopback by default).
    pub host: String,
    /// The port; 0 picks a free one (passed to `on_listening`).
    pub port: u16,
    /// Simulated seconds per wall-clock second (finite, above 0).
    pub speed: f64,
    /// How long to wait for a client to subscribe to `/scene` before the
    /// run starts anyway.
    pub wait_for_client: Duration,
    /// How long the server stays up after the last step before it stops.
    pub linger: Duration,
}

impl Default for LiveOptions {
    fn default() -> Self {
        Self {
            host: "127.0.0.1".into(),
            port: DEFAULT_PORT,
            speed: 1.0,
            wait_for_client: Duration::from_secs(30),
            linger: Duration::from_secs(2),
        }
    }
}

/// What [`serve`] published.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct LiveStats {
    /// The port the server listened on.
    pub port: u16,
    /// Steps published.
    pub steps: usize,
    /// Whether a client had subscribed to `/scene` when the run started.
    pub client_at_start: bool,
    /// Messages published per topic.
    pub messages: BTreeMap<String, u64>,
}

/// An error of the SDK, as a [`SimError`].
fn sdk_error(what: &str, e: &impl core::fmt::Display) -> SimError {
    SimError::Io {
        path: "<live>".into(),
        source: std::io::Error::other(alloc::format!("{what}: {e}")),
    }
}

/// A JSON channel of `context` on `topic` with the `bn.*` schema `schema`.
fn json_channel(
    context: &Arc<Context>,
    topic: &str,
    schema: &str,
) -> Result<Arc<RawChannel>, SimError> {
    let body = json_schema(schema)
        .ok_or_else(|| sdk_error("schema", &alloc::format!("no JSON schema {schema}")))?;
    context
        .channel_builder(topic)
        .message_encoding("json")
        .schema(Schema::new(
            schema,
            "jsonschema",
            body.to_string().into_bytes(),
        ))
        .build_raw()
        .map_err(|e| sdk_error(&alloc::format!("channel {topic}"), &e))
}

/// Serves `runs` (the same trial, one run per method, as from
/// [`record_methods`](crate::record::record_methods)) over a Foxglove
/// WebSocket server at `options.host:options.port`, then stops the server.
///
/// `on_listening` gets the bound port once the server listens. The run
/// starts when a client subscribes to `/scene`, or after
/// `options.wait_for_client`; step `k` is published `k · dt / speed`
/// seconds after the start. After the last step the server lingers for
/// `options.linger`, then closes every connection and stops.
///
/// # Errors
/// A `speed` that is not finite and above 0, runs of different lengths, a
/// step past what a timestamp holds, or a server that cannot start (the
/// port is taken).
pub fn serve(
    runs: &[MethodRun],
    d_star: f64,
    dt: f64,
    options: &LiveOptions,
    on_listening: impl FnOnce(u16),
) -> Result<LiveStats, SimError> {
    if !(options.speed.is_finite() && options.speed > 0.0) {
        return Err(crate::error::invalid(
            "speed",
            alloc::format!("{} is not a finite speed-up above 0", options.speed),
        ));
    }
    let steps = checked_steps(runs, dt)?;
    let context = Context::new();
    let scene: Channel<SceneUpdate> = context.channel_builder("/scene").build();
    let truth = json_channel(&context, "/truth", TRUTH_SCHEMA)?;
    let mut errors = Vec::with_capacity(runs.len());
    let mut observations = Vec::with_capacity(runs.len());
    for run in runs {
        let name = run.method.name();
        errors.push(json_channel(
            &context,
            &alloc::format!("/errors/{name}"),
            ERRORS_SCHEMA,
        )?);
        observations.push(json_channel(
            &context,
            &alloc::format!("/observations/{name}"),
            OBSERVATION_SCHEMA,
        )?);
    }
    let server = context
        .websocket_server()
        .name("bearing-nav")
        .bind(options.host.clone(), options.port)
        .start_blocking()
        .map_err(|e| {
            sdk_error(
                &alloc::format!("starting the server on {}:{}", options.host, options.port),
                &e,
            )
        })?;
    let port = server.port();
    on_listening(port);
    let waiting = Instant::now();
    while !scene.has_sinks() && waiting.elapsed() < options.wait_for_client {
        std::thread::sleep(Duration::from_millis(10));
    }
    let client_at_start = scene.has_sinks();
    let mut stats = LiveStats {
        port,
        steps,
        client_at_start,
        messages: BTreeMap::new(),
    };
    let mut count =
        |topic: &str, n: u64| *stats.messages.entry(topic.to_string()).or_insert(0) += n;
    let start = Instant::now();
    let mut result = Ok(());
    for k in 0..steps {
        let due =
            Duration::try_from_secs_f64(k as f64 * dt / options.speed).unwrap_or(Duration::MAX);
        if let Some(wait) = due.checked_sub(start.elapsed()) {
            std::thread::sleep(wait);
        }
        let m = match step_messages(runs, k, d_star, dt) {
            Ok(m) => m,
            Err(e) => {
                result = Err(e);
                break;
            }
        };
        let at = || PartialMetadata::with_log_time(m.nanos);
        for (channel, message) in errors.iter().zip(&m.errors) {
            channel.log_with_meta(message.to_string().as_bytes(), at());
        }
        for (channel, message) in observations.iter().zip(&m.observations) {
            channel.log_with_meta(message.to_string().as_bytes(), at());
        }
        scene.log_with_meta(&m.scene, at());
        truth.log_with_meta(m.truth.to_string().as_bytes(), at());
        count("/scene", 1);
        count("/truth", 1);
        for run in runs {
            let name = run.method.name();
            count(&alloc::format!("/errors/{name}"), 1);
            count(&alloc::format!("/observations/{name}"), 1);
        }
    }
    if result.is_ok() {
        std::thread::sleep(options.linger);
    }
    server.stop().wait_blocking();
    result.map(|()| stats)
}
