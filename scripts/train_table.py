#!/usr/bin/env python3
"""Prints the per-iteration table of a model card from a `bn-cli train
--summary` JSON file (weights/<model>.train.json):

    python3 scripts/train_table.py weights/lstm-h64-fast.train.json
"""

import json
import sys


def main(path: str) -> None:
    with open(path, encoding="utf-8") as f:
        run = json.load(f)
    epochs = run["history"]["epochs"]
    selected = run["selected_iteration"]
    print("| iteration | s | lr | windows new / trained on | first-epoch loss | last-epoch loss "
          "| validation control (m) | validation estimation (m) | lost |")
    print("|---|---|---|---|---|---|---|---|---|")
    for it in run["history"]["iterations"]:
        i = it["iteration"]
        losses = [e["loss"] for e in epochs if e["iteration"] == i]
        v = it["validation"]
        mark = "**" if i == selected else ""
        print(
            f"| {mark}{i}{mark} | {it['truth_probability']:.1f} | {it['learning_rate']:.0e} "
            f"| {it['collected_windows']:,} / {it['kept_windows']:,} | {losses[0]:.5f} | {losses[-1]:.5f} "
            f"| {mark}{v['control']:.3f}{mark} | {mark}{v['estimation']:.3f}{mark} | {v['lost']} of {v['trials']} |"
        )
    s = run["seconds"]
    print(
        f"\nBurn time {s['train']:.0f} s, validation {s['validate']:.0f} s, collection "
        f"{s['collect']:.1f} s; {run['window_passes'] / s['train']:,.0f} windows/s; "
        f"selected iteration {selected}."
    )


if __name__ == "__main__":
    if len(sys.argv) != 2:
        sys.exit(__doc__)
    main(sys.argv[1])
