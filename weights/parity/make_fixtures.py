#!/usr/bin/env python3
"""PyTorch parity fixtures for bn-estimators' LSTM.

Builds `torch.nn.LSTM(4, H)` + `nn.Linear(H, 4)` with random weights, saves
them in the project's weights format (safetensors, PyTorch names, metadata),
and saves torch's outputs for:

* raw windows (`windows` [N, l, 4] -> `outputs` [N, 4]), including one window
  of large inputs where the gates saturate;
* a closed-loop-like observation sequence through the full windowed pipeline
  (ring buffer, latest-bearing rotation, normalisation, held estimate while
  the window fills): `observations` [T, 6] = (phi, v_A, p_A) ->
  `estimates` [T, 4] = (d_hat, v_hat).

The Rust test `crates/bn-estimators/tests/torch_parity.rs` reads them, so the
tests need no torch. Regenerate with

    python weights/parity/make_fixtures.py --out crates/bn-estimators/tests/data

(needs torch, numpy, safetensors). `--hidden 512` makes the large case once.
"""

import argparse
import json
import os

import numpy as np
import torch
from safetensors.torch import save_file


class Estimator(torch.nn.Module):
    def __init__(self, hidden):
        super().__init__()
        self.lstm = torch.nn.LSTM(4, hidden, batch_first=True)
        self.head = torch.nn.Linear(hidden, 4)

    def forward(self, x):  # x: [N, l, 4] -> [N, 4]
        out, _ = self.lstm(x)
        return self.head(out[:, -1])


def metadata(hidden, horizon, norm, frame, k_t=60.0, k_r=10.0, d_star=10.0, dt=0.02):
    q = lambda v: json.dumps([float(x) for x in v])
    return {
        "format": "bearing-nav-lstm",
        "format_version": "1",
        "hidden_size": str(hidden),
        "horizon": str(horizon),
        "frame": frame,
        "input_offset": q(norm["input_offset"]),
        "input_scale": q(norm["input_scale"]),
        "output_offset": q(norm["output_offset"]),
        "output_scale": q(norm["output_scale"]),
        "k_t": repr(k_t),
        "k_r": repr(k_r),
        "d_star": repr(d_star),
        "dt": repr(dt),
        "training_config": json.dumps({"fixture": "random weights", "seed": 0, "note": "parity \"quoted\""}),
    }


def windowed_reference(model, norm, horizon, obs, held_position):
    """The windowed estimator of bn-estimators, in torch (float32)."""
    f32 = np.float32
    T = obs.shape[0]
    est = np.zeros((T, 4), dtype=f32)
    ring = []
    for k in range(T):
        phi, v, p_a = obs[k, 0:2], obs[k, 2:4], obs[k, 4:6]
        ring.append(np.concatenate([phi, v]).astype(f32))
        ring = ring[-horizon:]
        if len(ring) < horizon:
            est[k, 0:2] = held_position - p_a
            est[k, 2:4] = 0.0
            continue
        n = np.float32(np.hypot(phi[0], phi[1]))
        c, s = (phi[0] / n, phi[1] / n) if n > 0 else (f32(1), f32(0))
        R = np.array([[c, s], [-s, c]], dtype=f32)
        win = np.stack(ring)
        rot = np.concatenate([win[:, 0:2] @ R.T, win[:, 2:4] @ R.T], axis=1)
        x = (rot - norm["input_offset"]) / norm["input_scale"]
        with torch.no_grad():
            y = model(torch.from_numpy(x.astype(f32))[None])[0].numpy()
        y = y * norm["output_scale"] + norm["output_offset"]
        est[k, 0:2] = R.T @ y[0:2]
        est[k, 2:4] = R.T @ y[2:4]
    return est


def make(hidden, horizon, out_dir, seed):
    torch.manual_seed(seed)
    rng = np.random.default_rng(seed)
    model = Estimator(hidden).eval()
    norm = {
        "input_offset": np.array([0.0, 0.0, 0.5, -0.5], dtype=np.float32),
        "input_scale": np.array([1.0, 1.0, 60.0, 60.0], dtype=np.float32),
        "output_offset": np.array([0.1, -0.2, 0.0, 0.3], dtype=np.float32),
        "output_scale": np.array([10.0, 10.0, 10.0, 10.0], dtype=np.float32),
    }
    tensors = {k: v.detach().contiguous() for k, v in model.state_dict().items()}
    name = f"lstm_h{hidden}_l{horizon}"
    save_file(tensors, os.path.join(out_dir, f"{name}.safetensors"),
              metadata=metadata(hidden, horizon, norm, "latest-bearing"))

    windows = rng.standard_normal((6, horizon, 4)).astype(np.float32)
    windows[1] *= 50.0  # saturated gates
    windows[2] = 0.0
    angles = np.linspace(0, 3, horizon)
    windows[3] = np.stack([np.cos(angles), np.sin(angles), -np.sin(angles), np.cos(angles)], 1)
    with torch.no_grad():
        outputs = model(torch.from_numpy(windows)).numpy()

    # An observation sequence: circling a slowly moving target, noisy bearings.
    T = horizon + 40
    t = np.arange(T) * 0.02
    target = np.stack([3.0 * t, 0.5 * t], 1)
    ang = 6.0 * t
    agent = target + 10.0 * np.stack([np.cos(ang), np.sin(ang)], 1)
    d = target - agent
    phi = d / np.linalg.norm(d, axis=1, keepdims=True) + 0.05 * rng.standard_normal((T, 2))
    vel = np.vstack([[0.0, 0.0], np.diff(agent, axis=0) / 0.02])
    obs = np.concatenate([phi, vel, agent], 1).astype(np.float32)
    held = np.array([5.0, 0.0], dtype=np.float32)
    est = windowed_reference(model, norm, horizon, obs, held)

    save_file({
        "windows": torch.from_numpy(windows),
        "outputs": torch.from_numpy(outputs),
        "observations": torch.from_numpy(obs),
        "estimates": torch.from_numpy(est),
        "held_position": torch.from_numpy(held),
    }, os.path.join(out_dir, f"{name}_cases.safetensors"), metadata={"torch": torch.__version__})
    print(f"wrote {name}: |outputs|max = {np.abs(outputs).max():.3f}")


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", required=True)
    ap.add_argument("--hidden", type=int, nargs="*", default=[16, 64])
    ap.add_argument("--horizon", type=int, nargs="*", default=None,
                    help="one per hidden size (default: 30 for H=16, 60 otherwise)")
    ap.add_argument("--seed", type=int, default=0)
    a = ap.parse_args()
    os.makedirs(a.out, exist_ok=True)
    horizons = a.horizon or [30 if h == 16 else 60 for h in a.hidden]
    for h, l in zip(a.hidden, horizons):
        make(h, l, a.out, a.seed + h)


if __name__ == "__main__":
    main()
