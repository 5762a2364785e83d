#!/usr/bin/env python3
"""PyTorch reference timings for `benches/lstm_window.rs`.

Times `torch.nn.LSTM(4, H)` + `nn.Linear(H, 4)` on windows of l = 60 (the
same work as one `LstmModel::forward`): batch 1 on one thread, and batch
1000 on two threads. Run it right after `cargo bench --bench lstm_window`
on the same machine and compare the medians as ratios.

    pip install torch   # not a dependency of the project or its tests
    python benches/torch_lstm.py
"""

import statistics
import time

import torch


def median_us(fn, reps, inner):
    samples = []
    for _ in range(reps):
        t = time.perf_counter()
        for _ in range(inner):
            fn()
        samples.append((time.perf_counter() - t) / inner * 1e6)
    return statistics.median(samples)


def main():
    torch.manual_seed(0)
    l = 60
    print(f"torch {torch.__version__}")
    for h in [32, 64, 128, 512]:
        lstm = torch.nn.LSTM(4, h, batch_first=True)
        head = torch.nn.Linear(h, 4)
        with torch.no_grad():
            x1 = torch.randn(1, l, 4)
            xb = torch.randn(1000, l, 4)
            f1 = lambda: head(lstm(x1)[0][:, -1])
            fb = lambda: head(lstm(xb)[0][:, -1])
            torch.set_num_threads(1)
            inner = 200 if h < 512 else 20
            b1 = median_us(f1, 15, inner)
            torch.set_num_threads(2)
            fb()
            bb = median_us(fb, 7, 1 if h >= 128 else 3) / 1000
        print(f"H={h:4d}  batch 1, 1 thread: {b1:9.1f} us/window   batch 1000, 2 threads: {bb:8.2f} us/window")


if __name__ == "__main__":
    main()
