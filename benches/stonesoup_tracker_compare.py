"""bearing-nav's multi-target tracker against Stone Soup's GNN and JPDA
trackers on identical scans: GOSPA and the time per scan.

    target/test-venv/bin/python benches/stonesoup_tracker_compare.py \\
        [--config configs/eval/targets-3-team.toml] [--method central:gnn-ekf] \\
        [--trials 3] [--seed 0] [--steps 1000]

Each trial runs closed loop with ``--method`` (``bn_sim.record_scans``), which
records every agent's unlabelled scan; Stone Soup's trackers
(``python/tests/stonesoup_tracker_reference.py``: GNNWith2DAssignment and
JPDAwithEHM2 over its EKF, with bearing-nav's gates, probabilities, motion
model and track book-keeping, and the reference's swept initiation) then run
open loop on those same scans. GOSPA (c = 10 m, p = 2, alpha = 2) is the mean
over the steps after ``[targets] settle_s``, computed the same way for both;
bearing-nav's is also checked against the value ``eval`` reports.

Times: Stone Soup's per scan (association, updates and track starts, pure
Python over NumPy), the median over every scan and over the scans with 3
live tracks and 5 bearings; bearing-nav's is the whole closed-loop trial
(simulation and recording included) divided by its scans, an upper bound on
its tracker's cost. Needs the wheel and ``stonesoup`` (the test venv of
``scripts/test.sh`` has both). Stone Soup takes minutes per trial.
"""

from __future__ import annotations

import argparse
import datetime
import os
import re
import subprocess
import sys
import time

import numpy as np

ROOT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..")
sys.path.insert(0, os.path.join(ROOT, "python", "tests"))

import bn_sim  # noqa: E402
from stonesoup_tracker_reference import (  # noqa: E402
    DEFAULTS,
    REFERENCE,
    mean_gospa,
    one_scan,
    recorded_tracks,
    run_tracker,
)


def criterion_medians():
    """Runs ``cargo bench --bench tracker_step`` (the one-agent cases) and
    returns its medians in seconds by association."""
    out = {}
    for assoc in ("gnn", "jpda"):
        name = f"tracker_step/{assoc}, 3 tracks, 5 bearings"
        run = subprocess.run(
            ["cargo", "bench", "--quiet", "--bench", "tracker_step", "--", "--exact", name],
            cwd=ROOT, capture_output=True, text=True, check=True,
        )
        m = re.search(r"time:\s+\[\S+ \S+ (\S+) (\S+)", run.stdout)
        if m is None:
            raise SystemExit(f"no criterion time for {name} in:\n{run.stdout}")
        scale = {"ns": 1e-9, "µs": 1e-6, "us": 1e-6, "ms": 1e-3, "s": 1.0}[m.group(2)]
        out[assoc] = float(m.group(1)) * scale
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--config", default=os.path.join(ROOT, "configs/eval/targets-3-team.toml"))
    ap.add_argument("--method", default="central:gnn-ekf")
    ap.add_argument("--trials", type=int, default=3)
    ap.add_argument("--first", type=int, default=0, help="first trial index")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--steps", type=int, default=1000)
    ap.add_argument("--criterion", action="store_true",
                    help="also run `cargo bench --bench tracker_step` for the one-scan ratio")
    ap.add_argument("--settle-s", type=float, default=None,
                    help="[targets] settle_s (default: the config's)")
    args = ap.parse_args()

    over = {} if args.settle_s is None else {"targets": {"settle_s": args.settle_s}}
    scenario = bn_sim.scenario(args.config, seed=args.seed, steps=args.steps, **over)
    dt = scenario["dt"]
    settle = int(round(scenario["targets"]["settle_s"] / dt))
    sensor = scenario["sensor"]
    common = dict(
        dt=dt, bearing_std=sensor["bearing_std"],
        detection_probability=sensor["detection_probability"],
        clutter_rate=sensor["clutter_rate"],
        **dict(DEFAULTS, **REFERENCE),
    )
    print(f"# {os.path.relpath(args.config, ROOT)}, seed {args.seed}, {args.steps} steps, "
          f"trials {args.first}..{args.first + args.trials - 1}; GOSPA after step {settle}")
    print(f"# Stone Soup settings: {REFERENCE}")
    rows = {"ours": [], "gnn": [], "jpda": []}
    ours_per_scan, ss_all, ss_3x5 = [], {"gnn": [], "jpda": []}, {"gnn": [], "jpda": []}
    for i in range(args.first, args.first + args.trials):
        t0 = time.perf_counter()
        rec = bn_sim.record_scans(args.config, args.method, trial=i, seed=args.seed,
                                  steps=args.steps, **over)
        scans = rec["scan_count"].size
        ours_per_scan.append((time.perf_counter() - t0) / scans)
        ours = mean_gospa(rec["target_position"], recorded_tracks(rec), settle)
        reported = rec["summary"]["targets"]["gospa"]
        if abs(ours - reported) > 1e-9 * max(1.0, reported):
            raise SystemExit(f"trial {i}: GOSPA {ours} here but {reported} in eval's summary")
        rows["ours"].append(ours)
        line = f"trial {i}: {args.method} {ours:.3f}"
        for assoc in ("gnn", "jpda"):
            timings = []
            tracks = run_tracker(rec, assoc, timings=timings, **common)
            g = mean_gospa(rec["target_position"], tracks, settle)
            rows[assoc].append(g)
            t = np.array(timings)
            ss_all[assoc].extend(t[:, 2])
            ss_3x5[assoc].extend(t[(t[:, 0] == 3) & (t[:, 1] == 5), 2])
            line += f", Stone Soup {assoc} {g:.3f} (confirmed at the end: {len(tracks[-1])})"
        print(line, flush=True)

    print()
    print("| tracker | mean GOSPA (m) | median | trials |")
    print("|---|---|---|---|")
    names = {"ours": f"bearing-nav `{args.method}`", "gnn": "Stone Soup GNN-EKF",
             "jpda": "Stone Soup JPDA-EKF"}
    for k, name in names.items():
        v = np.array(rows[k])
        print(f"| {name} | {v.mean():.3f} | {np.median(v):.3f} | {len(v)} |")
    for assoc in ("gnn", "jpda"):
        ratio = np.mean(rows["ours"]) / np.mean(rows[assoc])
        print(f"# bearing-nav / Stone Soup {assoc}: {ratio:.3f} "
              f"({100 * (1 - ratio):.0f} % below)")
    print()
    ours_t = float(np.median(ours_per_scan))
    print(f"# time per scan: bearing-nav closed loop (upper bound) {1e6 * ours_t:.1f} us")
    for assoc in ("gnn", "jpda"):
        a = float(np.median(ss_all[assoc]))
        line = f"# Stone Soup {assoc}: median {1e3 * a:.2f} ms over {len(ss_all[assoc])} scans"
        if ss_3x5[assoc]:
            b = float(np.median(ss_3x5[assoc]))
            line += (f"; {1e3 * b:.2f} ms over the {len(ss_3x5[assoc])} scans with 3 live "
                     f"tracks and 5 bearings ({b / ours_t:.0f}x bearing-nav's upper bound)")
        print(line)
    print()
    single = {a: one_scan(a, **common) for a in ("gnn", "jpda")}
    ours = criterion_medians() if args.criterion else None
    for assoc in ("gnn", "jpda"):
        line = (f"# one scan, 3 confirmed tracks, 5 bearings (benches/tracker_step.rs's scene): "
                f"Stone Soup {assoc} {1e3 * single[assoc]:.2f} ms (median of 200)")
        if ours is not None:
            line += (f", bearing-nav {1e6 * ours[assoc]:.1f} us (criterion median): "
                     f"{single[assoc] / ours[assoc]:.0f}x")
        print(line)


if __name__ == "__main__":
    main()
