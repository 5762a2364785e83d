"""Times bearing-nav's filters against Stone Soup's on the same recorded
bearings (the same model, noise, prior and time step as the agreement test,
``python/tests/test_stonesoup.py``).

    target/test-venv/bin/python benches/stonesoup_compare.py [--steps 300] [--trials 4]

Needs the wheel and ``stonesoup`` installed (the test venv of
``scripts/test.sh`` has both). Stone Soup runs one trial at a time (it is
pure Python over NumPy); bearing-nav replays the same trials on one thread
(``threads=1``), repeated until at least a second has passed. Prints the
median time per filter step for each and their ratio.
"""

from __future__ import annotations

import argparse
import os
import sys
import time

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", "python", "tests"))

import bn_sim  # noqa: E402
from stonesoup_reference import run_gaussian, run_particle  # noqa: E402

PARAMS = dict(accel_psd=10.0, bearing_std=0.01, position_std=5.0, velocity_std=5.0,
              innovation_gate=1e30)  # Stone Soup has no gate


def per_step(fn, steps, repeats):
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append((time.perf_counter() - t0) / steps)
    return float(np.median(times))


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=300)
    ap.add_argument("--trials", type=int, default=4)
    args = ap.parse_args()
    d = bn_sim.generate("nonholonomic", method="ekf", trials=args.trials, steps=args.steps,
                        seed=11, sensor={"bearing_std": 0.01})
    obs = d["observation"]
    bearing, velocity, position = obs[..., :2], obs[..., 2:], d["agent_position"]
    b64, p64 = bearing.astype(np.float64), position.astype(np.float64)
    total = args.trials * args.steps
    print(f"{args.trials} trials x {args.steps} steps of recorded bearings "
          f"(nonholonomic, sensor noise 0.01 rad); median time per filter step")
    print(f"{'filter':<10} {'Stone Soup':>14} {'bearing-nav':>14} {'ratio':>10}")
    for kind in ["ekf", "ukf", "pf"]:
        if kind == "pf":
            ss = per_step(lambda: [run_particle(b64[t], p64[t], dt=0.02, initial_position=(5.0, 0.0),
                                                seed=t, **PARAMS) for t in range(args.trials)],
                          total, 1)
        else:
            ss = per_step(lambda: [run_gaussian(kind, b64[t], p64[t], dt=0.02,
                                                initial_position=(5.0, 0.0), **PARAMS)
                                   for t in range(args.trials)], total, 3)
        # Enough copies of the trials that one replay call takes a while.
        reps = max(1, int(2e5 / total)) if kind != "pf" else max(1, int(2e4 / total))
        big = [np.ascontiguousarray(np.repeat(a, reps, axis=0)) for a in (bearing, velocity, position)]
        params = dict(PARAMS, regularise=False) if kind == "pf" else PARAMS
        ours = per_step(lambda: bn_sim.replay(kind, *big, params=params, threads=1),
                        total * reps, 5)
        print(f"{kind:<10} {ss * 1e6:>11.1f} µs {ours * 1e9:>11.1f} ns {ss / ours:>9.0f}x")


if __name__ == "__main__":
    main()
