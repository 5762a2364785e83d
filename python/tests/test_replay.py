"""bn_sim.replay: estimators open loop on recorded observations."""

from __future__ import annotations

import numpy as np
import pytest

import bn_sim


def _recorded(method="ekf", trials=3, steps=150):
    d = bn_sim.generate("nonholonomic", method=method, trials=trials, steps=steps)
    obs = d["observation"]
    return d, obs[..., :2], obs[..., 2:], d["agent_position"]


def test_replay_gives_back_the_closed_loop_estimates():
    d, b, v, p = _recorded()
    out = bn_sim.replay("ekf", b, v, p)
    assert out["estimate"].shape == (3, 150, 4)
    assert out["covariance"].shape == (3, 150, 4, 4)
    assert out["failed"].shape == (3, 150) and not out["failed"].any()
    assert np.array_equal(out["estimate"][..., :2], d["estimate_relative"])
    assert np.array_equal(out["estimate"][..., 2:], d["estimate_velocity"])
    # Covariances are symmetric with a positive diagonal.
    c = out["covariance"]
    assert np.array_equal(c, np.swapaxes(c, -1, -2))
    assert (np.diagonal(c, axis1=-2, axis2=-1) > 0).all()


def test_angles_single_trials_and_missing_bearings():
    _, b, v, p = _recorded(trials=1)
    angles = np.arctan2(b[0, :, 1], b[0, :, 0])
    a = bn_sim.replay("ukf", angles, v[0], p[0])
    u = bn_sim.replay("ukf", b[0], v[0], p[0])
    assert a["estimate"].shape == (1, 150, 4)
    np.testing.assert_allclose(a["estimate"], u["estimate"], rtol=1e-4, atol=1e-4)
    gappy = b[0].copy()
    gappy[40:60] = np.nan
    g = bn_sim.replay("ekf", gappy, v[0], p[0])
    assert np.isfinite(g["estimate"]).all()
    # Without bearings the covariance grows.
    var = g["covariance"][0, :, 0, 0]
    assert (np.diff(var[41:60]) > 0).all()


def test_parameters_seed_and_estimators_without_covariance():
    _, b, v, p = _recorded(trials=2, steps=80)
    loose = bn_sim.replay("ekf", b, v, p, params={"bearing_std": 0.1})
    tight = bn_sim.replay("ekf", b, v, p)
    assert not np.array_equal(loose["estimate"], tight["estimate"])
    s0 = bn_sim.replay("pf", b, v, p, seed=0)
    s1 = bn_sim.replay("pf", b, v, p, seed=1)
    assert np.array_equal(s0["estimate"], bn_sim.replay("pf", b, v, p, seed=0)["estimate"])
    assert not np.array_equal(s0["estimate"], s1["estimate"])
    sui = bn_sim.replay("sui", b, v, p)
    assert np.isnan(sui["covariance"]).all() and np.isfinite(sui["estimate"]).all()


def test_replay_errors_name_the_problem():
    _, b, v, p = _recorded(trials=1, steps=20)
    with pytest.raises(ValueError, match="same trials and steps"):
        bn_sim.replay("ekf", b, v[:, :10], p)
    with pytest.raises(ValueError, match="agent_velocity must be"):
        bn_sim.replay("ekf", b, v[..., 0], p)
    with pytest.raises(ValueError, match="kalman"):
        bn_sim.replay("kalman", b, v, p)
    with pytest.raises(ValueError, match="ground truth"):
        bn_sim.replay("oracle", b, v, p)
    with pytest.raises(ValueError, match="bearing_std"):
        bn_sim.replay("ekf", b, v, p, params={"bearing_std": -1})
    with pytest.raises(ValueError, match="junk"):
        bn_sim.replay("ekf", b, v, p, params={"junk": 1})
    with pytest.raises(TypeError):
        bn_sim.replay(3, b, v, p)
