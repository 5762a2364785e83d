"""Fan bn_sim data generation out over a Ray cluster.

Each Ray task generates one chunk of trial indices. A trial depends only on
(seed, trial index), so the concatenated chunks equal one local call,
whatever the chunk size or the number of machines.

    # one machine (starts a local Ray instance)
    python examples/ray_generate.py --trials 10000 --chunk 500 --out data.npz

    # a cluster: start it with `ray start --head` on one node and
    # `ray start --address=HEAD:6379` on the others (each needs
    # `pip install ./python ray`), then on any node:
    python examples/ray_generate.py --address auto --trials 1000000 --chunk 2000 --out data.npz

Mind the size: every step of every trial is kept, trials x steps x 25
float32 values (4 bytes each) plus 17 bytes per trial, so 100 000 trials of
1000 steps are about 10 GB and the 1 000 000 above about 100 GB, in the
driver's memory (about twice that while the chunks are joined) and, with
--out, on disk (np.savez does not compress). The script prints its estimate
before it starts.
"""

from __future__ import annotations

import argparse
from typing import Any, Dict, List

import numpy as np
import ray

import bn_sim


def expected_bytes(trials: int, steps: int) -> int:
    """The size of what :func:`generate_on_ray` returns, in bytes (``--out``
    adds a few kB of headers): per step, ``ROW_WIDTH`` (25) float32 values,
    the widths of :data:`bn_sim.FIELDS`; per trial, ``lost`` (bool, 1 byte),
    ``lost_at_step`` and ``indices`` (int64, 8 bytes each)::

        trials * steps * 25 * 4 + trials * 17
    """
    row = sum(width for width, _doc in bn_sim.FIELDS.values())
    return trials * steps * row * 4 + trials * (1 + 8 + 8)


def _size(n: int) -> str:
    """``n`` bytes in GB, MB or kB (powers of 1000)."""
    for unit, scale in (("GB", 1e9), ("MB", 1e6), ("kB", 1e3)):
        if n >= scale:
            return f"{n / scale:.1f} {unit}"
    return f"{n} B"


@ray.remote
def _chunk(scenario: Any, method: str, indices: List[int], options: Dict[str, Any]) -> Dict[str, np.ndarray]:
    # One thread per task: Ray schedules one task per CPU.
    return bn_sim.generate(scenario, method, indices=indices, threads=1, **options)


def generate_on_ray(
    scenario: Any = "nonholonomic",
    method: str = "deghat",
    *,
    trials: int,
    chunk: int = 1000,
    **options: Any,
) -> Dict[str, np.ndarray]:
    """:func:`bn_sim.generate` over trials ``0 .. trials``, as Ray tasks of
    ``chunk`` trials each, concatenated in index order. ``options`` are
    passed to :func:`bn_sim.generate` (``steps``, ``seed``, ``weights``,
    ``truth_probability``, scenario overrides)."""
    if chunk < 1:
        raise ValueError(f"chunk must be >= 1, got {chunk}")
    options = dict(options, trials=trials)
    if "weights" in options and options["weights"] is not None:
        # Workers read the file themselves: it must be on every node's disk.
        options["weights"] = str(options["weights"])
    starts = range(0, trials, chunk)
    futures = [
        _chunk.remote(scenario, method, list(range(s, min(s + chunk, trials))), options)
        for s in starts
    ]
    parts = ray.get(futures)
    return {k: np.concatenate([p[k] for p in parts]) for k in parts[0]}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--address", default=None, help="Ray cluster address (default: start a local instance)")
    parser.add_argument("--scenario", default="nonholonomic")
    parser.add_argument("--method", default="deghat")
    parser.add_argument("--trials", type=int, default=1000)
    parser.add_argument("--steps", type=int, default=None)
    parser.add_argument("--chunk", type=int, default=250)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--weights", default=None)
    parser.add_argument("--out", default=None, help="write the arrays to this .npz file")
    args = parser.parse_args()
    steps = args.steps if args.steps is not None else bn_sim.scenario(args.scenario)["steps"]
    size = expected_bytes(args.trials, steps)
    print(
        f"expected output: {args.trials} trials x {steps} steps x "
        f"{sum(w for w, _ in bn_sim.FIELDS.values())} float32 = {_size(size)} in memory "
        f"(about twice that while the chunks are joined)"
        + (f" and in {args.out}" if args.out else ""),
        flush=True,
    )
    ray.init(address=args.address)
    options: Dict[str, Any] = {"seed": args.seed}
    if args.steps is not None:
        options["steps"] = args.steps
    if args.weights is not None:
        options["weights"] = args.weights
    data = generate_on_ray(args.scenario, args.method, trials=args.trials, chunk=args.chunk, **options)
    print(
        f"{args.trials} trials x {data['bearing'].shape[1]} steps: "
        f"control error {data['control_error'].mean():.3f} m, "
        f"estimation error {data['estimation_error'].mean():.3f} m, "
        f"{int(data['lost'].sum())} lost"
    )
    if args.out:
        np.savez(args.out, **data)
        print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
