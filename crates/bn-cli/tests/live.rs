//! `bn-cli simulate --live` (feature `live`): the run served over the
//! Foxglove SDK's WebSocket server, read by a plain WebSocket client
//! (tests/js/live_client.mjs reads it with Foxglove's own npm client).

extern crate alloc;

use alloc::collections::BTreeSet;
use core::time::Duration;
use std::io::{BufRead, BufReader};
use std::net::TcpStream;
use std::process::{Command, Stdio};
use std::sync::mpsc;
use std::time::Instant;

use foxglove::Decode;
use foxglove::schemas::SceneUpdate;
use serde_json::{Value, json};
use tungstenite::Message;
use tungstenite::client::IntoClientRequest;

/// The recordings' epoch (2000-01-01), ns after the Unix epoch.
const EPOCH_NS: u64 = bn_sim::mcap_log::EPOCH_NS;

/// Waits for the `live: serving on ws://HOST:PORT` line on `lines` and
/// returns the port.
fn port_from(lines: &mpsc::Receiver<String>, seen: &mut Vec<String>) -> u16 {
    let deadline = Instant::now() + Duration::from_secs(120);
    while let Some(left) = deadline.checked_duration_since(Instant::now()) {
        let Ok(line) = lines.recv_timeout(left) else {
            break;
        };
        seen.push(line.clone());
        if let Some(rest) = line.strip_prefix("live: serving on ws://") {
            let addr = rest.split(';').next().unwrap_or("");
            let port = addr.rsplit(':').next().unwrap_or("");
            return port.parse().expect("a port after ws://HOST:");
        }
    }
    panic!("no `live: serving on` line on stderr:\n{}", seen.join("\n"));
}

/// Three simulated seconds (150 steps of 0.02 s) at 6x on an ephemeral
/// port: a client offering only `foxglove.websocket.v1` is refused with
/// HTTP 400; one offering `foxglove.sdk.v1` subscribes to `/scene` and
/// gets a SceneUpdate in every simulated second, then the server closes the
/// connection by itself and the command exits 0.
#[test]
fn live_serves_a_scene_update_every_simulated_second_then_stops() {
    let mut child = Command::new(env!("CARGO_BIN_EXE_bn-cli"))
        .args([
            "simulate",
            "nonholonomic",
            "--steps",
            "150",
            "--methods",
            "deghat,sui",
            "--live",
            "--live-port",
            "0",
            "--speed",
            "6",
            "--live-wait",
            "60",
            "--live-linger",
            "0.5",
        ])
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("cannot run the bn-cli binary");
    let stderr = child.stderr.take().expect("piped stderr");
    let (send, lines) = mpsc::channel();
    let reader = std::thread::spawn(move || {
        for line in BufReader::new(stderr).lines().map_while(Result::ok) {
            if send.send(line).is_err() {
                break;
            }
        }
    });
    let mut seen = Vec::new();
    let port = port_from(&lines, &mut seen);

    // The subprotocol Foxglove's npm client (`@foxglove/ws-protocol`)
    // offers by default is refused: the SDK's server speaks only
    // `foxglove.sdk.v1` and `foxglove.sdk.v1.1` (docs/guide/foxglove.md).
    let stream = TcpStream::connect(("127.0.0.1", port)).expect("connect to the live server");
    let mut request = format!("ws://127.0.0.1:{port}")
        .into_client_request()
        .expect("request");
    request.headers_mut().insert(
        "Sec-WebSocket-Protocol",
        "foxglove.websocket.v1".parse().expect("header value"),
    );
    match tungstenite::client(request, stream) {
        Err(tungstenite::HandshakeError::Failure(tungstenite::Error::Http(response))) => {
            assert_eq!(response.status(), 400);
        }
        Ok(_) => panic!("the server accepted foxglove.websocket.v1"),
        Err(e) => panic!("offering foxglove.websocket.v1: {e}"),
    }

    let stream = TcpStream::connect(("127.0.0.1", port)).expect("connect to the live server");
    stream
        .set_read_timeout(Some(Duration::from_secs(60)))
        .expect("read timeout");
    let mut request = format!("ws://127.0.0.1:{port}")
        .into_client_request()
        .expect("request");
    request.headers_mut().insert(
        "Sec-WebSocket-Protocol",
        "foxglove.sdk.v1".parse().expect("header value"),
    );
    let (mut socket, response) = tungstenite::client(request, stream).expect("WebSocket handshake");
    assert_eq!(
        response
            .headers()
            .get("Sec-WebSocket-Protocol")
            .and_then(|v| v.to_str().ok()),
        Some("foxglove.sdk.v1")
    );

    let mut topics = BTreeSet::new();
    let mut subscribed = false;
    let mut seconds = BTreeSet::new();
    let mut scenes = 0_usize;
    // The loop ends only when the server closes the connection.
    loop {
        let message = match socket.read() {
            Ok(m) => m,
            Err(tungstenite::Error::ConnectionClosed | tungstenite::Error::AlreadyClosed) => {
                break;
            }
            Err(tungstenite::Error::Io(e)) if e.kind() == std::io::ErrorKind::ConnectionReset => {
                break;
            }
            Err(e) => panic!("reading from the live server: {e}"),
        };
        match message {
            Message::Text(text) => {
                let v: Value = serde_json::from_str(text.as_str()).expect("JSON control message");
                if v["op"] != "advertise" {
                    continue;
                }
                for channel in v["channels"].as_array().expect("channels") {
                    let topic = channel["topic"].as_str().expect("topic").to_string();
                    if topic == "/scene" && !subscribed {
                        assert_eq!(channel["schemaName"], "foxglove.SceneUpdate");
                        assert_eq!(channel["encoding"], "protobuf");
                        let sub = json!({"op": "subscribe",
                            "subscriptions": [{"id": 1, "channelId": channel["id"]}]});
                        socket
                            .send(Message::text(sub.to_string()))
                            .expect("subscribe");
                        subscribed = true;
                    }
                    if topic.starts_with("/errors/") || topic.starts_with("/observations/") {
                        assert_eq!(channel["encoding"], "json", "{topic}");
                    }
                    topics.insert(topic);
                }
            }
            Message::Binary(data) => {
                // Message data: opcode 1, subscription id (u32), log time
                // (u64), the payload; all little-endian.
                assert!(data.len() > 13 && data[0] == 1, "not a message-data frame");
                assert_eq!(
                    u32::from_le_bytes(data[1..5].try_into().expect("4 bytes")),
                    1
                );
                let log_time = u64::from_le_bytes(data[5..13].try_into().expect("8 bytes"));
                assert!(log_time >= EPOCH_NS, "log time {log_time} before the epoch");
                let update = SceneUpdate::decode(&data[13..]).expect("a SceneUpdate");
                assert!(update.entities.iter().any(|e| e.id == "target"));
                assert!(update.entities.iter().any(|e| e.id == "sui/agent"));
                seconds.insert((log_time - EPOCH_NS) / 1_000_000_000);
                scenes += 1;
            }
            Message::Close(_) => {
                break;
            }
            _ => {}
        }
    }
    let status = child.wait().expect("wait for bn-cli");
    drop(lines);
    reader.join().expect("stderr reader");
    for topic in [
        "/scene",
        "/truth",
        "/errors/deghat",
        "/errors/sui",
        "/observations/deghat",
        "/observations/sui",
    ] {
        assert!(topics.contains(topic), "{topic} not advertised: {topics:?}");
    }
    assert!(status.success(), "bn-cli exited with {status}");
    assert_eq!(
        seconds,
        BTreeSet::from([0, 1, 2]),
        "SceneUpdates in simulated seconds {seconds:?} ({scenes} in all)"
    );
}
