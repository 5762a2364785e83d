#!/usr/bin/env python3
"""Compares the C firmware's output with the Rust firmware's, under QEMU.

    python3 compare.py RUST.txt C.txt [TOLERANCE]

Both print a `# step NAME ...` header and one line per step. Every column of
the C firmware (hex bits of an f32) must equal the Rust firmware's column of
the same name (a decimal that reads back as the same f32), bit for bit. Then
the SysTick ticks per call (instructions, under QEMU -icount) of the C path
through the ABI must be within TOLERANCE (default 0.02) of the Rust
firmware's for the same work: the LSTM's full-window update, and bearing-nav
(the nonholonomic EKF plus the exact orbit law). Prints the table; exits 1 on
a difference. Standard library only.
"""

import struct
import sys


def read(path):
    header, rows, ticks = None, [], {}
    with open(path) as f:
        for line in f:
            if line.startswith("# step "):
                header = line.split()[2:]
            elif line.startswith("# systick ") and "mean=" in line:
                parts = line.split()
                fields = dict(p.split("=", 1) for p in parts[3:] if "=" in p)
                ticks[parts[2]] = (int(fields["updates"]), int(fields["mean"]))
            elif line.strip() and not line.startswith("#"):
                rows.append(line.split())
    if header is None:
        raise SystemExit(f"{path}: no `# step` header")
    return header, rows, ticks


def rust_bits(text):
    if text in ("NaN", "-NaN"):
        return "nan"
    return "%08x" % struct.unpack("<I", struct.pack("<f", float(text)))[0]


def c_bits(text):
    v = struct.unpack("<f", bytes.fromhex(text)[::-1])[0]
    return "nan" if v != v else text


def main(argv):
    if len(argv) not in (3, 4):
        print(__doc__.strip().splitlines()[2].strip(), file=sys.stderr)
        return 2
    tolerance = float(argv[3]) if len(argv) == 4 else 0.02
    r_head, r_rows, r_ticks = read(argv[1])
    c_head, c_rows, c_ticks = read(argv[2])
    if len(r_rows) != len(c_rows) or not c_rows:
        print(f"{len(c_rows)} C steps against {len(r_rows)} Rust steps", file=sys.stderr)
        return 1
    cols = []
    for name in c_head:
        if name not in r_head:
            print(f"the Rust firmware has no column `{name}`", file=sys.stderr)
            return 1
        cols.append((name, 1 + c_head.index(name), 1 + r_head.index(name)))
    diffs = 0
    for r, c in zip(r_rows, c_rows):
        if r[0] != c[0]:
            print(f"step {c[0]} against Rust step {r[0]}", file=sys.stderr)
            return 1
        for name, ci, ri in cols:
            if c_bits(c[ci]) != rust_bits(r[ri]):
                diffs += 1
                if diffs <= 10:
                    print(f"step {c[0]} {name}: C {c[ci]}, Rust {r[ri]} ({rust_bits(r[ri])})", file=sys.stderr)
    if diffs:
        print(f"{diffs} values differ", file=sys.stderr)
        return 1
    print(f"C firmware = Rust firmware, bit for bit: {len(c_rows)} steps x {len(cols)} columns "
          f"({', '.join(n for n, _, _ in cols)})")

    # Instructions per SysTick tick, from the Rust firmware's calibration
    # (same QEMU -icount settings).
    per_tick = None
    with open(argv[1]) as f:
        for line in f:
            if line.startswith("# systick calibration"):
                fields = dict(p.split("=", 1) for p in line.split()[3:] if "=" in p)
                per_tick = int(fields["instructions"]) / int(fields["ticks"])
    pairs = [
        ("LSTM, full window", "lstm", ["lstm"]),
        ("bearing-nav (nh-ekf + exact orbit)", "bearing_nav", ["nh_ekf", "exact_orbit"]),
    ]
    unit = "instructions" if per_tick else "SysTick ticks"
    scale = per_tick or 1.0
    print(f"{unit + ' per call (QEMU -icount)':<38} | {'Rust firmware':>13} | {'C via the ABI':>13} | {'C / Rust':>8}")
    bad = 0
    for label, c_name, r_names in pairs:
        if c_name not in c_ticks or any(n not in r_ticks for n in r_names):
            print(f"no SysTick figures for {label}", file=sys.stderr)
            return 1
        c_updates, c_mean = c_ticks[c_name]
        r_mean = sum(r_ticks[n][1] for n in r_names)
        r_updates = r_ticks[r_names[0]][0]
        ratio = c_mean / r_mean
        print(f"{label:<38} | {round(r_mean * scale):>13} | {round(c_mean * scale):>13} | {ratio:>8.4f}")
        if c_updates != r_updates:
            print(f"{label}: {c_updates} C updates against {r_updates}", file=sys.stderr)
            bad += 1
        if abs(ratio - 1) > tolerance:
            print(f"{label}: the C path costs {ratio:.4f}x the Rust one (tolerance {tolerance})", file=sys.stderr)
            bad += 1
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
