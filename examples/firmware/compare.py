#!/usr/bin/env python3
"""Compares the firmware's estimate lines with the host's, value by value.

    compare.py FIRMWARE_OUTPUT HOST_OUTPUT TOLERANCE

Each data line is `step` and the estimates named by the `# step ...` header
line, which both outputs must share (other lines starting with `#` are
comments). A value passes when it deviates from the host's by at most
TOLERANCE, relative above 1 (absolute below). Prints how many values are
bit-identical and the largest deviation; exits non-zero at the first failure.
"""
import math
import sys

firmware_path, host_path, tol = sys.argv[1], sys.argv[2], float(sys.argv[3])


def header(path):
    """The column names from the `# step ...` comment line."""
    with open(path) as f:
        for line in f:
            if line.startswith("# step "):
                return line[2:].split()
    sys.exit(f"FAIL: {path} has no '# step ...' header line")


def rows(path):
    out = []
    with open(path) as f:
        for n, line in enumerate(f, 1):
            line = line.strip()
            if line and not line.startswith("#"):
                out.append((n, line.split()))
    return out


fw, host = rows(firmware_path), rows(host_path)
if not host:
    sys.exit("FAIL: the host printed no data lines")
if len(fw) != len(host):
    sys.exit(f"FAIL: the firmware printed {len(fw)} data lines, the host {len(host)}")
columns = header(host_path)
if header(firmware_path) != columns:
    sys.exit(f"FAIL: the firmware's columns {header(firmware_path)} differ from the host's {columns}")
worst, worst_at, exact = 0.0, None, 0
total = 0
for (n_fw, a), (n_host, b) in zip(fw, host):
    if len(a) != len(columns) or len(b) != len(columns):
        sys.exit(f"FAIL: firmware line {n_fw} has {len(a)} fields, host line {n_host} "
                 f"{len(b)}; expected {len(columns)}")
    if a[0] != b[0]:
        sys.exit(f"FAIL: step mismatch: firmware {a[0]!r} (line {n_fw}), host {b[0]!r} (line {n_host})")
    for col, x, y in zip(columns[1:], a[1:], b[1:]):
        fx, fy = float(x), float(y)
        total += 1
        if not (math.isfinite(fx) and math.isfinite(fy)):
            sys.exit(f"FAIL: step {a[0]} {col}: non-finite (firmware {x}, host {y})")
        exact += x == y
        dev = abs(fx - fy) / max(1.0, abs(fy))
        if dev > worst:
            worst, worst_at = dev, (a[0], col, x, y)
        if dev > tol:
            sys.exit(f"FAIL: first mismatch at step {a[0]} {col}: firmware {x}, host {y} "
                     f"(deviation {dev:.3e} > {tol:g})")
print(f"PASS: {len(fw)} steps x {len(columns) - 1} values, {exact}/{total} bit-identical, "
      f"max deviation {worst:.3e} (tolerance {tol:g})")
if worst_at:
    print(f"      largest at step {worst_at[0]} {worst_at[1]}: firmware {worst_at[2]}, host {worst_at[3]}")
