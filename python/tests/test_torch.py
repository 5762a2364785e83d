"""The PyTorch path: a tiny run of examples/train_torch.py, whose exported
file the Rust loader reads and runs exactly as torch does (within 1e-5).
Skipped only when torch is not installed (scripts/test.sh does not install
it: several GB)."""

from __future__ import annotations

import pathlib
import sys

import numpy as np
import pytest

torch = pytest.importorskip("torch", reason="PyTorch is not installed")

import bn_sim  # noqa: E402

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1] / "examples"))
import train_torch  # noqa: E402


def test_tiny_torch_training_exports_weights_the_rust_loader_runs_identically(tmp_path):
    out = tmp_path / "torch-tiny.safetensors"
    lines = []
    model = train_torch.train(out, hidden=8, horizon=10, iterations=2, epochs=2, trials=2, steps=100, seed=1, log=lines.append)
    assert out.exists() and any("iteration 1" in l for l in lines)
    config = bn_sim.weights_config(out)
    assert config["hidden_size"] == 8 and config["horizon"] == 10 and config["frame"] == "latest-bearing"

    # The wheel's encoded windows through torch and through the Rust loader.
    data = bn_sim.generate("nonholonomic", "lstm", trials=3, steps=150, weights=out)
    x, _, _, _ = bn_sim.windows(data, weights=out, first_step=20, stride=3)
    with torch.no_grad():
        want = model.eval()(torch.from_numpy(x)).numpy()
    got = bn_sim.lstm_forward(out, x)
    assert got.shape == want.shape
    assert np.abs(got - want).max() < 1e-5
    # Saturated inputs too.
    big = (x[:8] * 50.0).astype(np.float32)
    with torch.no_grad():
        want = model(torch.from_numpy(big)).numpy()
    assert np.abs(bn_sim.lstm_forward(out, big) - want).max() < 1e-5
