#!/usr/bin/env bash
# The firmware check: for each model, records a closed-loop trial on the host
# (`cargo run --release --example firmware_golden -- record`: trial 0 of
# Table I with that model in the loop), builds the Cortex-M4F firmware with
# the model and the trial compiled in, runs it under QEMU (mps2-an386),
# compares its estimates line by line with the host's closed loop
# (`firmware_golden replay`), and measures each estimator update: exact
# instructions (QEMU `-icount`) and cycles on a Cortex-M4F and a Cortex-M7
# from the executed instruction mix (`cycle_model.py` over QEMU's execution
# trace of a short run). Then prints the firmware's flash and RAM use.
#
#   examples/firmware/run.sh
#   BN_FIRMWARE_MODELS="weights/my-model.safetensors" examples/firmware/run.sh
#
# BN_FIRMWARE_MODELS: the weights files to check, relative to the repository
# root (default: the shipped weights/lstm-h64.safetensors and the firmware
# model weights/lstm-h32.safetensors).
#
# Installs what is missing: the thumbv7em-none-eabihf target (rustup) and
# qemu-system-arm (apt-get, as root, without recommended packages).
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
root="$(cd "$here/../.." && pwd)"
TOLERANCE="${BN_FIRMWARE_TOLERANCE:-1e-4}"
DEFAULT_WEIGHTS="weights/lstm-h64.safetensors"
MODELS="${BN_FIRMWARE_MODELS:-$DEFAULT_WEIGHTS weights/lstm-h32.safetensors}"
# The trace run's length: 62 steps give 3 full-window LSTM updates.
TRACE_STEPS=62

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
    DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y --no-install-recommends qemu-system-arm
  else
    echo "qemu-system-arm not found and apt-get is unavailable: install QEMU (Arm system emulation)" >&2
    exit 1
  fi
fi
qemu-system-arm --version | head -n 1
command -v python3 >/dev/null 2>&1 || { echo "python3 is needed for the comparison" >&2; exit 1; }

target_dir="${CARGO_TARGET_DIR:-$here/target}"
case "$target_dir" in /*) ;; *) target_dir="$here/$target_dir" ;; esac
elf="$target_dir/thumbv7em-none-eabihf/release/bn-firmware"

tmp="$(mktemp -d)"
trap 'rm -rf "$tmp"' EXIT

step "build the host tools (cargo build --release --example firmware_golden)"
(cd "$root" && cargo build --release --locked --quiet --example firmware_golden)
golden="$(cd "$root" && cargo metadata --format-version 1 --no-deps 2>/dev/null \
  | python3 -c 'import json,sys; print(json.load(sys.stdin)["target_directory"])')/release/examples/firmware_golden"

qemu() {
  # `-icount`: virtual time advances by 2^5 ns per instruction, so the
  # SysTick timer the firmware reads counts instructions (calibrated by the
  # firmware). Extra arguments go to QEMU.
  local kernel="$1"
  shift
  timeout 300 qemu-system-arm -cpu cortex-m4 -machine mps2-an386 -nographic \
    -semihosting-config enable=on,target=native -kernel "$kernel" "$@" </dev/null
}

# Flash: what is loaded from it (vector table, code, constants, .data's
# initial values). RAM: .data + .bss + .uninit (static), plus the stack.
size_tool=""
sizes() {
  if [ -z "$size_tool" ]; then
    for t in rust-size llvm-size arm-none-eabi-size size; do
      if command -v "$t" >/dev/null 2>&1 && "$t" -A "$1" >/dev/null 2>&1; then
        size_tool="$t"
        break
      fi
    done
  fi
  if [ -z "$size_tool" ] && command -v apt-get >/dev/null 2>&1; then
    local sudo=""
    [ "$(id -u)" -eq 0 ] || sudo="sudo"
    DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y --no-install-recommends binutils-arm-none-eabi >/dev/null
    size_tool="arm-none-eabi-size"
  fi
  "$size_tool" -A "$1" | grep -E '^(section|\.vector_table|\.text|\.rodata|\.data|\.bss|\.uninit)' || true
  "$size_tool" -A "$1" | awk '
    $1 == ".vector_table" || $1 == ".text" || $1 == ".rodata" { flash += $2 }
    $1 == ".data" { flash += $2; ram += $2 }
    $1 == ".bss" || $1 == ".uninit" { ram += $2 }
    END { printf "flash: %d bytes (vector table + code + read-only data + .data image)\nstatic RAM: %d bytes (.data + .bss + .uninit; the stack comes on top)\n", flash, ram }'
  grep -h '^# stack' "$2" | sed 's/^# stack /stack (measured on the target, painted at reset): /' || true
}

for weights in $MODELS; do
  name="$(basename "$weights" .safetensors)"
  out="$tmp/$name"
  mkdir -p "$out"

  step "$name: record a closed-loop trial on the host (firmware_golden record)"
  (cd "$root" && "$golden" record --weights "$weights" --out "$out/trial.safetensors")
  if [ "$weights" = "$DEFAULT_WEIGHTS" ]; then
    if cmp -s "$out/trial.safetensors" "$here/data/golden-trial.safetensors"; then
      echo "the committed examples/firmware/data/golden-trial.safetensors is reproduced bit for bit"
    else
      echo "FAIL: examples/firmware/data/golden-trial.safetensors differs from a fresh recording;" >&2
      echo "      re-record it: cargo run --release --example firmware_golden -- record --out examples/firmware/data/golden-trial.safetensors" >&2
      exit 1
    fi
  fi

  step "$name: build the instruction-trace firmware ($TRACE_STEPS steps) and trace it"
  (cd "$here" && BN_FIRMWARE_WEIGHTS="$weights" BN_FIRMWARE_TRIAL="$out/trial.safetensors" \
    BN_FIRMWARE_STEPS="$TRACE_STEPS" cargo build --release --locked --quiet)
  cp "$elf" "$out/trace.elf"
  mkfifo "$out/trace.fifo"
  python3 "$here/cycle_model.py" "$out/trace.fifo" --json "$out/cycles.json" >"$out/cycles.txt" &
  model_pid=$!
  set +e
  qemu "$out/trace.elf" -d in_asm,exec,nochain -D "$out/trace.fifo" >/dev/null 2>"$out/trace.err"
  status=$?
  set -e
  if ! wait "$model_pid" || [ "$status" -ne 0 ]; then
    echo "FAIL: the trace run failed (QEMU status $status)" >&2
    cat "$out/cycles.txt" "$out/trace.err" >&2
    exit 1
  fi
  cat "$out/cycles.txt"

  step "$name: build the firmware (release, thumbv7em-none-eabihf) and run it under QEMU -icount"
  (cd "$here" && BN_FIRMWARE_WEIGHTS="$weights" BN_FIRMWARE_TRIAL="$out/trial.safetensors" \
    cargo build --release --locked --quiet)
  cp "$elf" "$out/firmware.elf"
  set +e
  qemu "$out/firmware.elf" -icount shift=5,align=off,sleep=off >"$out/firmware.txt" 2>"$out/firmware.err"
  status=$?
  set -e
  if [ "$status" -ne 0 ]; then
    echo "FAIL: the firmware exited with status $status (124: timed out after 300 s)" >&2
    tail -n 20 "$out/firmware.txt" "$out/firmware.err" >&2
    exit 1
  fi
  grep '^#' "$out/firmware.txt" || true

  step "$name: the host's closed loop (firmware_golden replay)"
  (cd "$root" && "$golden" replay --trial-file "$out/trial.safetensors" --weights "$weights") >"$out/host.txt"
  grep '^#' "$out/host.txt" || true

  step "$name: compare firmware and host (tolerance $TOLERANCE, relative above 1)"
  python3 "$here/compare.py" "$out/firmware.txt" "$out/host.txt" "$TOLERANCE"

  step "$name: firmware size"
  sizes "$out/firmware.elf" "$out/firmware.txt"
done

# The default build: the shipped model and the committed trial.
(cd "$here" && cargo build --release --locked --quiet)

step "LSTM work per update"
for weights in $MODELS; do
  name="$(basename "$weights" .safetensors)"
  grep -h '^# lstm_flops_per_update' "$tmp/$name/host.txt" | sed "s/^# lstm_flops_per_update /$name: FLOPs per update (host): /"
  grep -h '^# lstm_flops_per_update' "$tmp/$name/firmware.txt" | sed "s/^# lstm_flops_per_update /$name: FLOPs per update (firmware): /"
  grep -h '^# cycles' "$tmp/$name/firmware.txt" | sed "s/^# /$name: /" || true
done

step "cycles per update and the 50 Hz budget (instructions: QEMU -icount; cycles: instruction-mix model)"
args=()
for weights in $MODELS; do
  name="$(basename "$weights" .safetensors)"
  args+=("$name" "$tmp/$name/firmware.txt" "$tmp/$name/cycles.json")
done
python3 "$here/budget.py" "${args[@]}"

step "firmware check passed"
