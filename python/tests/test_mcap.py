"""MCAP recordings (`bn_sim.record_mcap`, the same writer as `bn-cli
simulate`) read back with the Python mcap reader: `/scene` decoded as the
Foxglove SDK's protobuf `foxglove.SceneUpdate` with the schema embedded in
the file (mcap-protobuf-support), the project's `bn.*` channels as JSON."""

from __future__ import annotations

import json

import pytest

reader = pytest.importorskip("mcap.reader", reason="the mcap package is not installed (scripts/test.sh installs it)")
protobuf_decoder = pytest.importorskip(
    "mcap_protobuf.decoder", reason="mcap-protobuf-support is not installed (scripts/test.sh installs it)"
)

import bn_sim  # noqa: E402

# The recordings' epoch, 2000-01-01T00:00:00Z (`bn_sim::mcap_log::EPOCH_NS`).
EPOCH_NS = 946_684_800 * 10**9


def test_recording_validates_with_the_python_reader(tmp_path):
    path = tmp_path / "run.mcap"
    counts = bn_sim.record_mcap(path, "circle", ["deghat", "sui", "oracle"], trial=14, steps=120)
    methods = ["deghat", "sui", "oracle"]
    topics = {"/scene", "/truth"} | {f"/{kind}/{m}" for kind in ("errors", "observations") for m in methods}
    assert set(counts) == topics and all(n == 120 for n in counts.values())
    with open(path, "rb") as f:
        r = reader.make_reader(f)
        summary = r.get_summary()
        channels = {c.topic: c for c in summary.channels.values()}
        assert set(channels) == topics
        names = {t: summary.schemas[c.schema_id].name for t, c in channels.items()}
        assert names["/scene"] == "foxglove.SceneUpdate"
        assert names["/truth"] == "bn.Truth"
        assert names["/errors/sui"] == "bn.StepErrors"
        assert names["/observations/sui"] == "bn.Observation"
        scene = channels["/scene"]
        assert scene.message_encoding == "protobuf"
        assert summary.schemas[scene.schema_id].encoding == "protobuf"
        own = [c for t, c in channels.items() if t != "/scene"]
        assert all(c.message_encoding == "json" for c in own)
        assert all(summary.schemas[c.schema_id].encoding == "jsonschema" for c in own)
        decode_scene = protobuf_decoder.DecoderFactory().decoder_for("protobuf", summary.schemas[scene.schema_id])
        assert decode_scene is not None
        assert summary.statistics.message_count == len(topics) * 120
        last = {}
        seen = {t: 0 for t in topics}
        for _schema, channel, message in r.iter_messages(log_time_order=False):
            assert message.log_time >= last.get(channel.topic, 0), channel.topic
            last[channel.topic] = message.log_time
            seen[channel.topic] += 1
            if channel.topic == "/scene":
                update = decode_scene(message.data)
                assert type(update).DESCRIPTOR.full_name == "foxglove.SceneUpdate"
                ids = {e.id for e in update.entities}
                assert {"target", "sui/agent", "sui/bearing", "sui/estimate"} <= ids
                for e in update.entities:
                    assert e.timestamp.seconds * 10**9 + e.timestamp.nanos == message.log_time
                    assert e.frame_id == "world"
                bearing = next(e for e in update.entities if e.id == "sui/bearing")
                assert len(bearing.arrows) == 1 and bearing.arrows[0].shaft_length > 0
                continue
            body = json.loads(message.data)
            if channel.topic.startswith("/errors/"):
                assert body["control"] >= 0 and body["estimation"] >= 0
            elif channel.topic.startswith("/observations/"):
                b = body["bearing"]
                assert abs(b["x"] ** 2 + b["y"] ** 2 - 1.0) < 1e-5
        assert seen == counts
        # Simulated time after the epoch: step k at EPOCH + k * dt.
        assert last["/scene"] == EPOCH_NS + round(119 * 0.02 * 1e9)


def test_recording_errors(tmp_path):
    with pytest.raises(ValueError, match="trial 15"):
        bn_sim.record_mcap(tmp_path / "x.mcap", "circle", ["sui"], trial=15)
    with pytest.raises(ValueError, match="kalman"):
        bn_sim.record_mcap(tmp_path / "x.mcap", "circle", ["kalman"])
    with pytest.raises(ValueError, match="cannot write"):
        bn_sim.record_mcap(tmp_path / "no" / "such" / "x.mcap", "circle", ["sui"], steps=10)
