"""examples/ray_generate.py on a local Ray instance equals one local call."""

from __future__ import annotations

import pathlib
import sys

import numpy as np
import pytest

ray = pytest.importorskip("ray", reason="Ray is not installed (scripts/test.sh installs it)")
if not hasattr(ray, "remote"):  # e.g. Ray's own /tmp/ray session folder on sys.path
    pytest.skip("`ray` is not the Ray package here", allow_module_level=True)

import bn_sim  # noqa: E402

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1] / "examples"))
from ray_generate import expected_bytes, generate_on_ray  # noqa: E402


@pytest.fixture(scope="module")
def local_ray():
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    yield
    ray.shutdown()


def test_ray_chunks_equal_one_local_call(local_ray):
    kw = dict(steps=200, seed=11)
    local = bn_sim.generate("nonholonomic", "sui", trials=23, **kw)
    for chunk in (5, 23):
        fanned = generate_on_ray("nonholonomic", "sui", trials=23, chunk=chunk, **kw)
        assert set(fanned) == set(local)
        for name in local:
            assert np.array_equal(fanned[name], local[name]), (chunk, name)


def test_ray_with_the_lstm_and_mixing(local_ray):
    weights = pathlib.Path(__file__).resolve().parents[2] / "weights" / "lstm-h64.safetensors"
    kw = dict(steps=120, weights=weights, truth_probability=0.5)
    local = bn_sim.generate("circle", "lstm", trials=6, **kw)
    fanned = generate_on_ray("circle", "lstm", trials=6, chunk=4, **kw)
    for name in local:
        assert np.array_equal(fanned[name], local[name]), name


def test_the_size_estimate_is_what_generate_returns():
    data = bn_sim.generate("circle", "deghat", trials=3, steps=40)
    assert expected_bytes(3, 40) == sum(a.nbytes for a in data.values())
    # The README's example: 100 000 trials of the nonholonomic preset's 1000 steps.
    assert bn_sim.scenario("nonholonomic")["steps"] == 1000
    assert expected_bytes(100_000, 1000) == 100_000 * 1000 * 25 * 4 + 100_000 * 17
