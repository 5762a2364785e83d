"""Train the paper's LSTM estimator in PyTorch on data from the bn_sim wheel,
by the same iterative on-policy schedule as `bn-cli train`, and export it in
the project's weights format (safetensors with PyTorch names and metadata).

    pip install ./python torch
    python python/examples/train_torch.py --out weights/torch-h64.safetensors
    cargo run --release -p bn-cli -- eval nonholonomic --methods lstm --weights weights/torch-h64.safetensors

At iteration i of I the controller acts on the ground truth with probability
s = 1 - 2i/I and on the current model's estimate otherwise (the wheel runs
the model in closed loop, in Rust). Each iteration collects new trials of
every family, cuts windows encoded as the Rust model sees them (latest-bearing
frame, normalisation), and trains on the union of the last `--keep` datasets.
The defaults follow configs/lstm-h64.toml; `--tiny` is a seconds-long run.
"""

from __future__ import annotations

import argparse
import json
import math
import pathlib
import struct
import time
from typing import Any, Dict, List, Optional

import numpy as np
import torch

import bn_sim

PI = math.pi
POLAR = {"range": {"uniform": [8.0, 25.0]}, "angle": {"uniform": [-PI, PI]}}

#: The training families of configs/lstm-h64.toml (ranges exclude the
#: evaluation sets).
FAMILIES: List[Dict[str, Any]] = [
    {
        "base": "constant-velocity",
        "target": {"speed": {"uniform": [0.0, 20.0]}, "heading": {"uniform": [-PI, PI]}},
        "initial": {"agent_polar": POLAR},
    },
    {
        "base": "circle",
        "target": {
            "radius": {"uniform": [10.0, 30.0]},
            "omega": {"uniform_abs": [0.03, 0.6]},
            "phase": {"uniform": [-PI, PI]},
        },
        "initial": {"agent_polar": POLAR},
    },
    {
        "base": "nonholonomic",
        "target": {
            "initial_speed": {"uniform": [0.0, 20.0]},
            "initial_heading": {"uniform": [-PI, PI]},
            "initial_yaw_rate": {"uniform": [-PI / 2, PI / 2]},
        },
        "initial": {"agent_polar": POLAR},
    },
]


class Estimator(torch.nn.Module):
    """LSTM(4 -> H) + Linear(H -> 4) on the last step: the project's names."""

    def __init__(self, hidden: int):
        super().__init__()
        self.lstm = torch.nn.LSTM(4, hidden, batch_first=True)
        self.head = torch.nn.Linear(hidden, 4)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        out, _ = self.lstm(x)
        return self.head(out[:, -1])


def encoding(hidden: int, horizon: int, k_t: float = 60.0, k_r: float = 10.0, d_star: float = 10.0, dt: float = 0.02) -> Dict[str, Any]:
    """The weights file's metadata for the latest-bearing frame and the
    `gains` normalisation (what `bn_sim.windows` encodes by default)."""
    return {
        "hidden_size": hidden,
        "horizon": horizon,
        "frame": "latest-bearing",
        "input_offset": [0.0, 0.0, 0.0, 0.0],
        "input_scale": [1.0, 1.0, k_t, k_t],
        "output_offset": [0.0, 0.0, 0.0, 0.0],
        "output_scale": [d_star, d_star, 10.0, 10.0],
        "k_t": k_t,
        "k_r": k_r,
        "d_star": d_star,
        "dt": dt,
    }


def save_weights(model: Estimator, path: pathlib.Path, enc: Dict[str, Any], training_config: Dict[str, Any]) -> None:
    """Writes the project's weights format: safetensors (little-endian F32,
    PyTorch's state_dict names) with the metadata `bn-estimators` reads.
    Plain Python; the `safetensors` package is not needed."""
    tensors = {k: v.detach().cpu().contiguous().numpy().astype("<f4") for k, v in model.state_dict().items()}
    q = lambda v: json.dumps([float(x) for x in v])  # noqa: E731
    meta = {
        "format": "bearing-nav-lstm",
        "format_version": "1",
        "hidden_size": str(enc["hidden_size"]),
        "horizon": str(enc["horizon"]),
        "frame": enc["frame"],
        "input_offset": q(enc["input_offset"]),
        "input_scale": q(enc["input_scale"]),
        "output_offset": q(enc["output_offset"]),
        "output_scale": q(enc["output_scale"]),
        "k_t": repr(float(enc["k_t"])),
        "k_r": repr(float(enc["k_r"])),
        "d_star": repr(float(enc["d_star"])),
        "dt": repr(float(enc["dt"])),
        "training_config": json.dumps(training_config),
    }
    header: Dict[str, Any] = {"__metadata__": meta}
    offset = 0
    for name, a in tensors.items():
        header[name] = {"dtype": "F32", "shape": list(a.shape), "data_offsets": [offset, offset + a.nbytes]}
        offset += a.nbytes
    blob = json.dumps(header, separators=(",", ":")).encode()
    blob += b" " * (-len(blob) % 8)
    tmp = path.with_suffix(path.suffix + ".partial")
    with open(tmp, "wb") as f:
        f.write(struct.pack("<Q", len(blob)))
        f.write(blob)
        for a in tensors.values():
            f.write(a.tobytes())
    tmp.replace(path)


def collect(iteration: int, iterations: int, trials: int, steps: int, horizon: int, seed: int, weights: Optional[pathlib.Path]):
    """The dataset of `iteration`: windows (X, Y) from every family."""
    s = max(0.0, 1.0 - 2.0 * iteration / iterations)
    xs, ys = [], []
    for f, family in enumerate(FAMILIES):
        indices = range(iteration * trials, (iteration + 1) * trials)
        common = dict(trials=trials * iterations, steps=steps, seed=seed * 1000 + f, indices=indices, truth_probability=s)
        if s >= 1.0 or weights is None:
            # The oracle's controller is the paper's; with s = 1 it always acts on the truth.
            data = bn_sim.generate(family, "oracle", **dict(common, truth_probability=1.0))
        else:
            data = bn_sim.generate(family, "lstm", weights=weights, **common)
        x, y, _, _ = bn_sim.windows(data, horizon=horizon, first_step=60)
        xs.append(x)
        ys.append(y)
    return np.concatenate(xs), np.concatenate(ys), s


def train(
    out: pathlib.Path,
    hidden: int = 64,
    horizon: int = 60,
    iterations: int = 10,
    epochs: int = 10,
    trials: int = 28,
    steps: int = 360,
    batch: int = 64,
    lr: float = 1e-3,
    keep: int = 3,
    seed: int = 0,
    log=print,
) -> Estimator:
    """The iterative on-policy training; writes `out` after every iteration
    (the next iteration's collection runs that file through the wheel)."""
    torch.manual_seed(seed)
    gen = torch.Generator().manual_seed(seed)
    model = Estimator(hidden)
    optim = torch.optim.Adam(model.parameters(), lr=lr)
    enc = encoding(hidden, horizon)
    config = dict(hidden=hidden, horizon=horizon, iterations=iterations, epochs=epochs, trials=trials,
                  steps=steps, batch=batch, lr=lr, keep=keep, seed=seed, trainer="python/examples/train_torch.py")
    kept: List[tuple] = []
    current: Optional[pathlib.Path] = None
    for i in range(iterations):
        t0 = time.perf_counter()
        x, y, s = collect(i, iterations, trials, steps, horizon, seed, current)
        kept = (kept + [(x, y)])[-keep:]
        X = torch.from_numpy(np.concatenate([k[0] for k in kept]))
        Y = torch.from_numpy(np.concatenate([k[1] for k in kept]))
        factor = 0.1 if i >= math.ceil(0.85 * iterations) else 0.3 if i >= math.ceil(0.7 * iterations) else 1.0
        for g in optim.param_groups:
            g["lr"] = lr * factor
        t1 = time.perf_counter()
        for e in range(epochs):
            # An epoch visits as many windows as the newest dataset holds.
            order = torch.randperm(len(X), generator=gen)[: len(x)]
            total = 0.0
            for start in range(0, len(order), batch):
                idx = order[start : start + batch]
                loss = torch.nn.functional.mse_loss(model(X[idx]), Y[idx])
                optim.zero_grad()
                loss.backward()
                optim.step()
                total += loss.item() * len(idx)
            log(f"iteration {i} (s = {s:.2f}) epoch {e}: loss {total / len(order):.5f}")
        save_weights(model, out, enc, config)
        current = out
        log(f"iteration {i}: {len(x)} new windows, {len(X)} kept; collect {t1 - t0:.1f} s, train {time.perf_counter() - t1:.1f} s")
    return model


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--out", type=pathlib.Path, required=True)
    p.add_argument("--hidden", type=int, default=64)
    p.add_argument("--horizon", type=int, default=60)
    p.add_argument("--iterations", type=int, default=10)
    p.add_argument("--epochs", type=int, default=10)
    p.add_argument("--trials", type=int, default=28, help="trials per family per iteration")
    p.add_argument("--steps", type=int, default=360)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--tiny", action="store_true", help="a seconds-long run (H=8, l=10, 2 iterations)")
    a = p.parse_args()
    if a.tiny:
        a.hidden, a.horizon, a.iterations, a.epochs, a.trials, a.steps = 8, 10, 2, 1, 2, 100
    train(a.out, a.hidden, a.horizon, a.iterations, a.epochs, a.trials, a.steps, seed=a.seed)
    print(f"wrote {a.out}")


if __name__ == "__main__":
    main()
