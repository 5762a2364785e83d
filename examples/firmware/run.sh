#!/usr/bin/env bash
# Builds the Cortex-M4F firmware, runs it under QEMU (mps2-an386), runs the
# same estimators on the host (`cargo run --release --example
# firmware_golden`) and compares the two outputs line by line. Then prints
# the firmware's flash and RAM use and the LSTM's FLOPs per update.
#
#   examples/firmware/run.sh
#
# Installs what is missing: the thumbv7em-none-eabihf target (rustup) and
# qemu-system-arm (apt-get, as root).
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
root="$(cd "$here/../.." && pwd)"
TOLERANCE="${BN_FIRMWARE_TOLERANCE:-1e-4}"

step() { printf '\n==> %s\n' "$*"; }

step "tools"
if command -v rustup >/dev/null 2>&1; then
  rustup target list --installed | grep -q '^thumbv7em-none-eabihf$' \
    || rustup target add thumbv7em-none-eabihf
fi
if ! command -v qemu-system-arm >/dev/null 2>&1; then
  if command -v apt-get >/dev/null 2>&1; then
    sudo=""
    [ "$(id -u)" -eq 0 ] || sudo="sudo"
    $sudo apt-get update
    DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y qemu-system-arm
  else
    echo "qemu-system-arm not found and apt-get is unavailable: install QEMU (Arm system emulation)" >&2
    exit 1
  fi
fi
qemu-system-arm --version | head -n 1
command -v python3 >/dev/null 2>&1 || { echo "python3 is needed for the comparison" >&2; exit 1; }

step "build the firmware (release, thumbv7em-none-eabihf)"
(cd "$here" && cargo build --release --locked)
target_dir="${CARGO_TARGET_DIR:-$here/target}"
case "$target_dir" in /*) ;; *) target_dir="$here/$target_dir" ;; esac
elf="$target_dir/thumbv7em-none-eabihf/release/bn-firmware"

tmp="$(mktemp -d)"
trap 'rm -rf "$tmp"' EXIT

step "run the firmware under QEMU (mps2-an386, Cortex-M4F)"
set +e
# `-icount`: virtual time advances by 2^5 ns per instruction, so the SysTick
# timer the firmware reads counts instructions (calibrated by the firmware).
timeout 120 qemu-system-arm -cpu cortex-m4 -machine mps2-an386 -nographic \
  -icount shift=5,align=off,sleep=off \
  -semihosting-config enable=on,target=native -kernel "$elf" \
  >"$tmp/firmware.txt" 2>"$tmp/firmware.err" </dev/null
status=$?
set -e
if [ "$status" -ne 0 ]; then
  echo "FAIL: the firmware exited with status $status (124: timed out after 120 s)" >&2
  tail -n 20 "$tmp/firmware.txt" "$tmp/firmware.err" >&2
  exit 1
fi
grep '^#' "$tmp/firmware.txt" || true

step "run the host golden (cargo run --release --example firmware_golden)"
(cd "$root" && cargo run --release --locked --quiet --example firmware_golden) >"$tmp/host.txt"
grep '^#' "$tmp/host.txt" || true

step "compare firmware and host (tolerance $TOLERANCE, relative above 1)"
python3 - "$tmp/firmware.txt" "$tmp/host.txt" "$TOLERANCE" <<'PY'
import math
import sys

firmware_path, host_path, tol = sys.argv[1], sys.argv[2], float(sys.argv[3])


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
columns = ["step", "lstm_dx", "lstm_dy", "lstm_vx", "lstm_vy",
           "sui_dx", "sui_dy", "sui_vx", "sui_vy", "deghat_dx", "deghat_dy",
           "ekf_dx", "ekf_dy", "ekf_vx", "ekf_vy"]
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
PY

step "firmware size ($elf)"
size_tool=""
for t in rust-size llvm-size arm-none-eabi-size size; do
  if command -v "$t" >/dev/null 2>&1 && "$t" -A "$elf" >/dev/null 2>&1; then
    size_tool="$t"
    break
  fi
done
if [ -z "$size_tool" ] && command -v apt-get >/dev/null 2>&1; then
  sudo=""
  [ "$(id -u)" -eq 0 ] || sudo="sudo"
  DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y binutils-arm-none-eabi >/dev/null
  size_tool="arm-none-eabi-size"
fi
"$size_tool" -A "$elf" | grep -E '^(section|\.vector_table|\.text|\.rodata|\.data|\.bss|\.uninit)' || true
# Flash: what is loaded from it (vector table, code, constants, .data's
# initial values). RAM: .data + .bss + .uninit (static), plus the stack.
"$size_tool" -A "$elf" | awk '
  $1 == ".vector_table" || $1 == ".text" || $1 == ".rodata" { flash += $2 }
  $1 == ".data" { flash += $2; ram += $2 }
  $1 == ".bss" || $1 == ".uninit" { ram += $2 }
  END { printf "flash: %d bytes (vector table + code + read-only data + .data image)\nstatic RAM: %d bytes (.data + .bss + .uninit; the stack comes on top)\n", flash, ram }'
grep -h '^# lstm_flops_per_update' "$tmp/host.txt" | sed 's/^# lstm_flops_per_update /LSTM FLOPs per update (host): /'
grep -h '^# lstm_flops_per_update' "$tmp/firmware.txt" | sed 's/^# lstm_flops_per_update /LSTM FLOPs per update (firmware): /'
grep -h '^# stack' "$tmp/firmware.txt" | sed 's/^# stack /stack (measured on the target, painted at reset): /' || true
grep -h '^# cycles' "$tmp/firmware.txt" || true

step "instructions per update (QEMU -icount, exact) and the 50 Hz budget"
python3 - "$tmp/firmware.txt" <<'PY'
import re
import sys

calib, rows = None, []
for line in open(sys.argv[1]):
    m = re.match(r"# systick calibration instructions=(\d+) ticks=(\d+)", line)
    if m:
        calib = int(m.group(1)) / int(m.group(2))
    m = re.match(r"# systick (\S+) updates=(\d+) mean=(\d+) min=(\d+) max=(\d+)", line)
    if m:
        rows.append((m.group(1), int(m.group(2)), int(m.group(3)), int(m.group(5))))
if calib is None or not rows:
    sys.exit("FAIL: the firmware printed no SysTick counts")
# Lower bounds on cycles: the Cortex-M4F issues at most one instruction per
# cycle, the Cortex-M7 at most two. Real code needs more (FPU loads and
# multiply-accumulates take 2-3 cycles on the M4F; see the firmware README).
print(f"{'estimator':<13} {'updates':>7} {'instr/update':>13} {'max':>10} "
      f"{'M4F@168MHz >=ms':>16} {'M7@480MHz >=ms':>15}  50 Hz on M4F")
for name, n, mean, top in rows:
    instr, worst = mean * calib, top * calib
    m4_ms, m7_ms = instr / 168e3, instr / 2 / 480e3
    verdict = "no (even at 1 instr/cycle)" if m4_ms > 20 else "fits at 1 instr/cycle"
    print(f"{name:<13} {n:>7} {instr:>13,.0f} {worst:>10,.0f} {m4_ms:>16.3f} {m7_ms:>15.3f}  {verdict}")
PY

step "firmware check passed"
