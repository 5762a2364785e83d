"""bearing-nav's multi-target tracker against Stone Soup's GNN and JPDA
trackers (the framework this field's trackers are built on), on identical
scans that ``bn_sim.record_scans`` exports; and the GOSPA metric against
Stone Soup's.

The longer measurement the README quotes is
``benches/stonesoup_tracker_compare.py`` (1000 steps, several trials); this
test runs one short trial so that CI can afford it (Stone Soup takes about
25 ms per scan).
"""

from __future__ import annotations

import datetime
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("stonesoup")

import bn_sim  # noqa: E402
from stonesoup.metricgenerator.ospametric import GOSPAMetric  # noqa: E402
from stonesoup.types.array import StateVector  # noqa: E402
from stonesoup.types.state import State  # noqa: E402
from stonesoup_tracker_reference import (  # noqa: E402
    DEFAULTS,
    REFERENCE,
    gospa,
    mean_gospa,
    recorded_tracks,
    run_tracker,
)

CONFIG = Path(__file__).resolve().parents[2] / "configs" / "eval" / "targets-3-team.toml"
STEPS = 150
SETTLE = {"targets": {"settle_s": 1.0}}  # GOSPA from step 50


@pytest.fixture(scope="module")
def recording():
    return bn_sim.record_scans(CONFIG, "central:gnn-ekf", trial=0, steps=STEPS, **SETTLE)


def test_scans_are_the_loops_and_labelled(recording):
    rec = recording
    s = bn_sim.scenario(CONFIG)
    n, m = s["team"]["agents"], s["targets"]["count"]
    assert rec["scan_count"].shape == (STEPS, n)
    assert rec["target_position"].shape == (STEPS, m, 2)
    count = rec["scan_count"].astype(int)
    origin = rec["scan_origin"]
    j = np.arange(origin.shape[-1])
    inside = j[None, None, :] < count[..., None]
    # Padding beyond the count, labels inside it.
    assert (origin[~inside] == -2).all() and np.isnan(rec["scan_bearing"][~inside]).all()
    assert ((origin[inside] >= -1) & (origin[inside] < m)).all()
    b = rec["scan_bearing"][inside].astype(float)
    assert np.allclose(np.hypot(b[:, 0], b[:, 1]), 1.0, atol=1e-5)
    # About P_D = 0.9 of the targets detected, Poisson(2) clutter per scan.
    per_scan = lambda mask: mask.sum() / count.size  # noqa: E731
    assert abs(per_scan((origin >= 0) & inside) - 0.9 * m) < 0.15
    assert abs(per_scan((origin == -1) & inside) - 2.0) < 0.3
    # A detection points at its target, within the noise.
    steps, agents, slots = np.nonzero(inside & (origin >= 0))
    tgt = rec["target_position"][steps, origin[steps, agents, slots]]
    d = tgt - rec["agent_position"][steps, agents].astype(float)
    seen = rec["scan_bearing"][steps, agents, slots].astype(float)
    err = np.angle(np.exp(1j * (np.arctan2(seen[:, 1], seen[:, 0]) - np.arctan2(d[:, 1], d[:, 0]))))
    assert np.abs(err).max() < 0.06  # 6 sigma of 0.01 rad
    # `central`: every agent reports the one tracker's tracks.
    assert (rec["track_id"][:, 0] == rec["track_id"][:, 1]).all()


def test_gospa_is_stone_soups_and_evals(recording):
    rec = recording
    metric = GOSPAMetric(c=10.0, p=2.0)
    t = datetime.datetime(2000, 1, 1)
    tracks = recorded_tracks(rec)
    for k in range(0, STEPS, 7):
        truth = rec["target_position"][k]
        # Ours on the tracks, and on the tracks shifted off their targets
        # (missed and false parts).
        for est in (tracks[k], tracks[k] + np.array([6.0, 0.0]), tracks[k][:1]):
            ref, _ = metric.compute_gospa_metric(
                [State(StateVector(p), timestamp=t) for p in est],
                [State(StateVector(p), timestamp=t) for p in truth],
            )
            d, loc, missed, false = gospa(truth, est)
            v = ref.value
            assert d == pytest.approx(v["distance"], rel=1e-9, abs=1e-12)
            assert loc == pytest.approx(v["localisation"], rel=1e-9, abs=1e-12)
            # Stone Soup states the missed and false parts as costs,
            # c^p / alpha = 50 m^2 per target or track.
            assert (50.0 * missed, 50.0 * false) == (v["missed"], v["false"])
    # The trial's mean equals the one eval reports.
    ours = mean_gospa(rec["target_position"], tracks, 50)
    assert ours == pytest.approx(rec["summary"]["targets"]["gospa"], rel=1e-9)


def test_stone_soup_trackers_on_the_same_scans(recording):
    rec = recording
    sensor = bn_sim.scenario(CONFIG)["sensor"]
    common = dict(
        dt=0.02, bearing_std=sensor["bearing_std"],
        detection_probability=sensor["detection_probability"],
        clutter_rate=sensor["clutter_rate"], **dict(DEFAULTS, **REFERENCE),
    )
    truth = rec["target_position"]
    ours = recorded_tracks(rec)
    ss_gnn = run_tracker(rec, "gnn", **common)
    ss_jpda = run_tracker(rec, "jpda", **common)
    g_ours = mean_gospa(truth, ours, 50)
    g_gnn = mean_gospa(truth, ss_gnn, 50)
    g_jpda = mean_gospa(truth, ss_jpda, 50)

    # The same targets found: in most steps after settling, both trackers
    # have a confirmed track within 1 m of the same set of targets.
    def found(tracks, k):
        if len(tracks[k]) == 0:
            return frozenset()
        d = np.linalg.norm(truth[k][:, None, :] - tracks[k][None], axis=-1)
        return frozenset(np.nonzero(d.min(axis=1) < 1.0)[0])

    agree = np.mean([found(ours, k) == found(ss_gnn, k) for k in range(50, STEPS)])
    assert agree >= 0.9, agree
    # Measured (seed 0, trial 0, 150 steps): 0.168 against Stone Soup's
    # GNN 0.185 and JPDA 5.69 (a duplicate track).
    assert g_ours <= 1.25 * g_gnn, (g_ours, g_gnn)
    assert g_ours <= 0.7 * g_jpda, (g_ours, g_jpda)
