#!/usr/bin/env python3
"""Compares the per-trial results and summaries of `bn-cli eval --json` files,
method by method, and exits 1 on any difference (bits: JSON floats round-trip).

    scripts/compare_eval.py BEFORE.json AFTER.json [...]   # pairs, or
    scripts/compare_eval.py --dirs BEFORE_DIR AFTER_DIR     # every *.json by name (recursive)

The scenario block may differ (new tables); the methods' names and numbers
may not.
"""
import json
import pathlib
import sys


def methods_of(report):
    trials = sorted(report["trials"], key=lambda t: t["index"])
    out = {}
    for i, m in enumerate(report["methods"]):
        rows = [[t["index"], t["results"][i]] for t in trials]
        summary = [s for s in report.get("summary", []) if s["method"] == m]
        out[m] = (rows, summary[0] if summary else None)
    return out


def compare(a_path, b_path):
    a, b = json.load(open(a_path)), json.load(open(b_path))
    if not isinstance(a, dict) or "trials" not in a or "methods" not in a:
        return None
    ma, mb = methods_of(a), methods_of(b)
    problems = []
    for m, v in ma.items():
        if m not in mb:
            problems.append(f"{b_path}: method {m} missing")
        elif mb[m] != v:
            problems.append(f"{b_path}: {m} differs")
    for m in mb:
        if m not in ma:
            problems.append(f"{b_path}: method {m} is new")
    if a.get("common_trials") != b.get("common_trials"):
        problems.append(f"{b_path}: common_trials differs")
    return problems


def main(argv):
    if argv[:1] == ["--dirs"]:
        before, after = map(pathlib.Path, argv[1:3])
        pairs = [(p, after / p.relative_to(before)) for p in sorted(before.rglob("*.json"))]
    else:
        if not argv or len(argv) % 2:
            print(__doc__)
            return 2
        pairs = list(zip(argv[0::2], argv[1::2]))
    problems, n = [], 0
    for a, b in pairs:
        if not pathlib.Path(b).exists():
            problems.append(f"{b}: missing")
            continue
        found = compare(a, b)
        if found is None:
            continue  # not an eval report (an index, a trajectory)
        problems += found
        n += 1
    for p in problems:
        print(p)
    print(f"compared {n} reports: {'identical' if not problems else f'{len(problems)} differences'}")
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
