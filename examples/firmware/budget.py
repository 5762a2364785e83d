#!/usr/bin/env python3
"""The firmware's real-time budget: instructions and cycles per estimator
update on a Cortex-M4F at 168 MHz and a Cortex-M7 at 480 MHz, and whether a
50 Hz control loop (20 ms per step) fits.

    budget.py NAME FIRMWARE_OUTPUT CYCLES_JSON [NAME FIRMWARE_OUTPUT CYCLES_JSON ...]

FIRMWARE_OUTPUT is the firmware's output under QEMU `-icount` (its SysTick
counts, calibrated to instructions on a delay loop of known length: exact
instructions per update). CYCLES_JSON is `cycle_model.py`'s result for a
short traced run of the same firmware: cycles per instruction of each
estimator's executed instruction mix. Cycles = exact instructions x that
ratio. One row per estimator; the classical estimators, which do not depend
on the model, are shown for the first model only.
"""
import json
import re
import sys

PERIOD_MS = 20.0  # 50 Hz
M4F_HZ, M7_HZ = 168e6, 480e6


def icount(path):
    calib, rows, header = None, {}, ""
    for line in open(path):
        if line.startswith("# bn-firmware:"):
            header = line
        m = re.match(r"# systick calibration instructions=(\d+) ticks=(\d+)", line)
        if m:
            calib = int(m.group(1)) / int(m.group(2))
        m = re.match(r"# systick (\S+) updates=(\d+) mean=(\d+) min=(\d+) max=(\d+)", line)
        if m:
            rows[m.group(1)] = (int(m.group(2)), int(m.group(3)), int(m.group(5)))
    if calib is None or not rows:
        sys.exit(f"FAIL: {path}: the firmware printed no SysTick counts")
    size = re.search(r"LSTM H=(\d+) l=(\d+)", header)
    shape = f"H={size.group(1)} l={size.group(2)}" if size else "?"
    return calib, rows, shape


def main(argv):
    if len(argv) < 3 or len(argv) % 3:
        sys.exit(__doc__)
    print(f"{'estimator':<24} {'instr/update':>12} {'trace':>10} {'CPI M4F':>7} "
          f"{'M4F cycles':>11} {'ms@168MHz':>9} {'M7 cycles':>10} {'ms@480MHz':>9}  50 Hz on M4F")
    failures = []
    for i in range(0, len(argv), 3):
        name, firmware, cycles_path = argv[i:i + 3]
        calib, rows, shape = icount(firmware)
        with open(cycles_path) as f:
            model = json.load(f)
        for est, (updates, mean, top) in rows.items():
            if i > 0 and est != "lstm":
                continue
            if est not in model:
                failures.append(f"{name}: no traced span for {est}")
                continue
            m = model[est]
            instr = mean * calib
            traced = m["instructions_per_update"]
            cpi4 = m["m4f_cycles_per_update"] / traced
            cpi7 = m["m7_cycles_per_update"] / traced
            c4, c7 = instr * cpi4, instr * cpi7
            ms4, ms7 = c4 / M4F_HZ * 1e3, c7 / M7_HZ * 1e3
            verdict = (f"yes ({100 * ms4 / PERIOD_MS:.0f}% of 20 ms)" if ms4 <= PERIOD_MS
                       else f"no ({ms4 / PERIOD_MS:.1f}x 20 ms)")
            label = f"lstm {shape} ({name})" if est == "lstm" else est
            print(f"{label:<24} {instr:>12,.0f} {traced:>10,.0f} {cpi4:>7.2f} "
                  f"{c4:>11,.0f} {ms4:>9.3f} {c7:>10,.0f} {ms7:>9.3f}  {verdict}")
    if failures:
        sys.exit("FAIL: " + "; ".join(failures))


if __name__ == "__main__":
    main(sys.argv[1:])
