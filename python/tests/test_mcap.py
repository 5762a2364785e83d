"""MCAP recordings (`bn_sim.record_mcap`, the same writer as `bn-cli
simulate`) read back with the Python mcap reader."""

from __future__ import annotations

import json

import pytest

reader = pytest.importorskip("mcap.reader", reason="the mcap package is not installed (scripts/test.sh installs it)")

import bn_sim  # noqa: E402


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
        assert all(c.message_encoding == "json" for c in channels.values())
        assert all(summary.schemas[c.schema_id].encoding == "jsonschema" for c in channels.values())
        assert summary.statistics.message_count == len(topics) * 120
        last = {}
        seen = {t: 0 for t in topics}
        for _schema, channel, message in r.iter_messages(log_time_order=False):
            assert message.log_time >= last.get(channel.topic, 0), channel.topic
            last[channel.topic] = message.log_time
            seen[channel.topic] += 1
            body = json.loads(message.data)
            if channel.topic == "/scene":
                ids = {e["id"] for e in body["entities"]}
                assert {"target", "sui/agent", "sui/estimate"} <= ids
            elif channel.topic.startswith("/errors/"):
                assert body["control"] >= 0 and body["estimation"] >= 0
            elif channel.topic.startswith("/observations/"):
                b = body["bearing"]
                assert abs(b["x"] ** 2 + b["y"] ** 2 - 1.0) < 1e-5
        assert seen == counts
        # Simulated time: step k at k * dt.
        assert last["/scene"] == round(119 * 0.02 * 1e9)


def test_recording_errors(tmp_path):
    with pytest.raises(ValueError, match="trial 15"):
        bn_sim.record_mcap(tmp_path / "x.mcap", "circle", ["sui"], trial=15)
    with pytest.raises(ValueError, match="kalman"):
        bn_sim.record_mcap(tmp_path / "x.mcap", "circle", ["kalman"])
    with pytest.raises(ValueError, match="cannot write"):
        bn_sim.record_mcap(tmp_path / "no" / "such" / "x.mcap", "circle", ["sui"], steps=10)
