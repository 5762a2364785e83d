"""bearing-nav's filters against Stone Soup's (the tracking framework users
know), on the same recorded bearings with the same model, noise and prior.

The EKF and UKF must agree step by step (f32 against Stone Soup's f64);
the particle filters, whose random draws differ, statistically.
"""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("stonesoup")

import bn_sim  # noqa: E402
from stonesoup_reference import run_gaussian, run_particle  # noqa: E402

PARAMS = dict(accel_psd=10.0, bearing_std=0.01, position_std=5.0, velocity_std=5.0,
              innovation_gate=1e30)  # Stone Soup has no gate
DT = 0.02
P0 = (5.0, 0.0)


def recorded(trials, steps, seed=11, bearing_std=0.01):
    """Closed-loop EKF trials with a noisy bearing sensor: the bearings,
    agent velocities and positions a flight log would hold, and the truth."""
    d = bn_sim.generate(
        "nonholonomic", method="ekf", trials=trials, steps=steps, seed=seed,
        sensor={"bearing_std": bearing_std},
    )
    obs = d["observation"]
    return obs[..., :2], obs[..., 2:], d["agent_position"], d["target_position"]


def world_state(out, agent_position):
    """bearing-nav's estimate as the world-frame state [p_T, v_T]."""
    est = out["estimate"].astype(np.float64)
    return np.concatenate([est[..., :2] + agent_position, est[..., 2:]], axis=-1)


@pytest.mark.parametrize("kind", ["ekf", "ukf"])
def test_gaussian_filters_match_stone_soup(kind):
    bearing, velocity, position, _ = recorded(trials=2, steps=300)
    out = bn_sim.replay(kind, bearing, velocity, position, params=PARAMS)
    ours = world_state(out, position.astype(np.float64))
    assert not out["failed"].any()
    worst = 0.0
    for t in range(bearing.shape[0]):
        ref, ref_cov = run_gaussian(
            kind, bearing[t].astype(np.float64), position[t].astype(np.float64), dt=DT,
            initial_position=P0, **PARAMS,
        )
        # Relative to the state's size (position and velocity each at least
        # 1 m, 1 m/s), step by step over the whole run.
        scale = np.maximum(np.linalg.norm(ref, axis=1), 1.0)
        rel = np.linalg.norm(ours[t] - ref, axis=1) / scale
        worst = max(worst, float(rel.max()))
        # Covariances too: the position variances, relative.
        pv = out["covariance"][t][:, [0, 1], [0, 1]].astype(np.float64)
        rv = ref_cov[:, [0, 1], [0, 1]]
        assert np.max(np.abs(pv - rv) / rv) < 1e-2, kind
    assert worst < 1e-3, f"{kind}: largest relative difference {worst:.2e}"


def test_particle_filters_agree_statistically():
    # Plain SIR (no regularisation, as Stone Soup's) on a target it can
    # follow: the circle sweep, a constant-speed turn, 30 trials. Plain SIR
    # with a vague prior diverges in some trials whatever the library, so the
    # per-trial errors are heavy-tailed: compare their medians. The
    # reference is seeded (NumPy's global state too), so the test is
    # deterministic; over five seed offsets (0, 1000, ..., 4000) its median
    # ranged 0.150-0.169 m, ours 0.149 m.
    steps = 300
    d = bn_sim.generate("circle", method="ekf", trials=30, steps=steps, seed=3,
                        sensor={"bearing_std": 0.02})
    obs = d["observation"]
    bearing, velocity, position, target = (
        obs[..., :2], obs[..., 2:], d["agent_position"], d["target_position"]
    )
    params = dict(PARAMS, accel_psd=2.0, bearing_std=0.02)
    out = bn_sim.replay("pf", bearing, velocity, position,
                        params=dict(params, regularise=False, resample_threshold=0.5))
    ours = world_state(out, position.astype(np.float64))
    ours_err = np.linalg.norm(ours[..., :2] - target, axis=-1)[:, steps // 2:].mean(axis=1)
    ref_err = np.array([
        np.linalg.norm(
            run_particle(bearing[t].astype(np.float64), position[t].astype(np.float64),
                         dt=DT, initial_position=P0, seed=t, **params)[:, :2] - target[t],
            axis=-1,
        )[steps // 2:].mean()
        for t in range(bearing.shape[0])
    ])
    a, b = np.median(ours_err), np.median(ref_err)
    assert abs(a - b) / b < 0.15, (a, b)
