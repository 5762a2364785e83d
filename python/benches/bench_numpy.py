"""Benchmark: the bn_sim wheel against a vectorised NumPy implementation of
the same closed loop (Table I protocol: nonholonomic target, Deghat's
estimator and controller, 1000 trials x 1000 steps), timed in one run.

    python python/benches/bench_numpy.py [--trials 1000] [--steps 1000] [--repeat 5]

NumPy steps all trials at once (one vectorised update per step) and keeps
only the error sums. The wheel records every step of every trial (25 float32
per step) and returns them as arrays. The script first checks that the two
implementations agree: NumPy replays the wheel's target trajectories and must
reproduce its errors. It then times both, each simulating its own targets,
and reports medians. It also times LSTM windows per second.
"""

from __future__ import annotations

import argparse
import pathlib
import statistics
import time

import numpy as np

import bn_sim

DT, K_T, K_R, D_STAR, GAIN = 0.02, 60.0, 10.0, 10.0, 12.0


def numpy_closed_loop(trials, steps, rng=None, replay=None):
    """Deghat estimator + controller, single-integrator agent, nonholonomic
    target (spec §4c), vectorised over trials. Returns per-trial mean
    control and estimation errors. With ``replay`` ([T, S, 2] target
    positions) the target is not simulated but read."""
    pa = np.tile([15.0, 0.0], (trials, 1))
    phat = np.tile([5.0, 0.0], (trials, 1))
    pt = np.zeros((trials, 2))
    speed = rng.uniform(0.0, 20.0, trials) if replay is None else None
    heading = np.zeros(trials)
    yaw = np.zeros(trials)
    accel = np.zeros(trials)
    alpha = np.zeros(trials)
    ctrl = np.zeros(trials)
    est = np.zeros(trials)
    for k in range(steps):
        if replay is not None:
            pt = replay[:, k]
        d = pt - pa
        r = np.sqrt((d * d).sum(axis=1))
        phi = d / r[:, None]
        prior = phat
        x = pa - prior
        phat = prior + (x - phi * (phi * x).sum(axis=1)[:, None]) * (GAIN * DT)
        e = pt - prior
        est += np.sqrt((e * e).sum(axis=1))
        ctrl += np.abs(r - D_STAR)
        dhat = prior - pa
        rhat = np.sqrt((dhat * dhat).sum(axis=1))
        perp = np.stack([phi[:, 1], -phi[:, 0]], axis=1)
        u = phi * (K_R * (rhat - D_STAR))[:, None] + perp * K_T
        pa = pa + u * DT
        if replay is None:
            if k % 75 == 0:
                accel = rng.uniform(-5.0, 5.0, trials)
                alpha = rng.uniform(-np.pi / 2, np.pi / 2, trials)
                yaw = np.zeros(trials)
            direction = np.stack([np.cos(heading), np.sin(heading)], axis=1)
            pt = pt + direction * speed[:, None] * DT
            heading = heading + yaw * DT
            speed = np.clip(speed + accel * DT, 0.0, 20.0)
            yaw = np.clip(yaw + alpha * DT, -np.pi / 2, np.pi / 2)
    return ctrl / steps, est / steps


def median_time(fn, repeat):
    times = []
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return statistics.median(times)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--trials", type=int, default=1000)
    p.add_argument("--steps", type=int, default=1000)
    p.add_argument("--repeat", type=int, default=5)
    args = p.parse_args()
    T, S = args.trials, args.steps

    # 1. Same closed loop: NumPy replaying the wheel's targets reproduces its errors.
    data = bn_sim.generate("nonholonomic", "deghat", trials=T, steps=S)
    ctrl, est = numpy_closed_loop(T, S, replay=data["target_position"].astype(np.float64))
    wheel_ctrl = data["control_error"].mean(axis=1, dtype=np.float64)
    wheel_est = data["estimation_error"].mean(axis=1, dtype=np.float64)
    dc = np.abs(ctrl - wheel_ctrl).max()
    de = np.abs(est - wheel_est).max()
    print(f"agreement (per-trial means, f64 NumPy vs f32 estimator): max |d ctrl| = {dc:.2e} m, max |d est| = {de:.2e} m")
    print(f"  means: NumPy {ctrl.mean():.4f} / {est.mean():.4f}, wheel {wheel_ctrl.mean():.4f} / {wheel_est.mean():.4f}")

    # 2. Timing, each simulating its own targets.
    rng = np.random.default_rng(0)
    t_numpy = median_time(lambda: numpy_closed_loop(T, S, rng=rng), args.repeat)
    t_wheel = median_time(lambda: bn_sim.generate("nonholonomic", "deghat", trials=T, steps=S), args.repeat)
    t_wheel1 = median_time(
        lambda: bn_sim.generate("nonholonomic", "deghat", trials=T, steps=S, threads=1), args.repeat
    )
    t_summary = median_time(lambda: bn_sim.summarize("nonholonomic", "deghat", trials=T, steps=S), args.repeat)
    t_summary1 = median_time(
        lambda: bn_sim.summarize("nonholonomic", "deghat", trials=T, steps=S, threads=1), args.repeat
    )
    steps = T * S
    print(f"{T} trials x {S} steps, Deghat, medians of {args.repeat}:")
    print(f"  NumPy (vectorised over trials): {t_numpy:.3f} s  ({steps / t_numpy / 1e6:.2f} M trial-steps/s)")
    print(f"  wheel, all cores:               {t_wheel:.3f} s  ({steps / t_wheel / 1e6:.2f} M trial-steps/s)  {t_numpy / t_wheel:.1f}x NumPy")
    print(f"  wheel, 1 thread:                {t_wheel1:.3f} s  ({steps / t_wheel1 / 1e6:.2f} M trial-steps/s)  {t_numpy / t_wheel1:.1f}x NumPy")
    print("  (generate() records and returns 25 float32 per trial-step; summarize() only the per-trial errors, like NumPy here)")
    print(f"  wheel summarize, all cores:     {t_summary:.3f} s  ({steps / t_summary / 1e6:.2f} M trial-steps/s)  {t_numpy / t_summary:.1f}x NumPy")
    print(f"  wheel summarize, 1 thread:      {t_summary1:.3f} s  ({steps / t_summary1 / 1e6:.2f} M trial-steps/s)  {t_numpy / t_summary1:.1f}x NumPy")

    # 3. LSTM windows per second (the shipped model, closed loop, recorded).
    weights = pathlib.Path(__file__).resolve().parents[2] / "weights" / "lstm-h64.safetensors"
    lt, ls = min(T, 200), S
    t_lstm = median_time(
        lambda: bn_sim.generate("nonholonomic", "lstm", trials=lt, steps=ls, weights=weights),
        max(1, args.repeat // 2),
    )
    windows = lt * (ls - 59)
    print(f"  LSTM H=64 l=60 closed loop: {lt} trials x {ls} steps in {t_lstm:.2f} s = {windows / t_lstm:,.0f} windows/s")
    data = bn_sim.generate("nonholonomic", "lstm", trials=lt, steps=ls, weights=weights)
    t_cut = median_time(lambda: bn_sim.windows(data, weights=weights), max(1, args.repeat // 2))
    n = len(bn_sim.windows(data, weights=weights)[1])
    print(f"  cutting training windows: {n:,} windows in {t_cut:.2f} s = {n / t_cut:,.0f} windows/s")


if __name__ == "__main__":
    main()
