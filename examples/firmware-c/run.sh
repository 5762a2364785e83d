#!/usr/bin/env bash
# The C firmware check: a C program, built with arm-none-eabi-gcc and linked
# with the no_std staticlib of crates/bn-ffi, replays the Rust firmware's
# recorded closed-loop trial (examples/firmware/data/golden-trial.safetensors)
# through the C ABI on a Cortex-M4F under QEMU (mps2-an386): the shipped LSTM
# (from the bytes of weights/lstm-h64.safetensors) and bearing-nav (the
# nonholonomic EKF with the exact orbit law). compare.py checks that it
# prints the Rust firmware's numbers bit for bit, and that its SysTick ticks
# per call (instructions, under QEMU -icount) are within 2 % of the Rust
# firmware's for the same work. Then prints the C firmware's size.
#
#   examples/firmware-c/run.sh
#
# Installs what is missing: the thumbv7em-none-eabihf target (rustup),
# gcc-arm-none-eabi and qemu-system-arm (apt-get, as root, without
# recommended packages).
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
root="$(cd "$here/../.." && pwd)"
cd "$root"

TARGET="${CARGO_TARGET_DIR:-target}"
case "$TARGET" in /*) ;; *) TARGET="$root/$TARGET" ;; esac
OUT="$TARGET/firmware-c"
TRIAL="examples/firmware/data/golden-trial.safetensors"
WEIGHTS="weights/lstm-h64.safetensors"

apt_install() {
  local sudo=""
  [ "$(id -u)" -eq 0 ] || sudo="sudo"
  if ! command -v apt-get >/dev/null 2>&1; then
    echo "$1 not found and apt-get is unavailable: install it" >&2
    exit 1
  fi
  $sudo apt-get update -qq
  $sudo env DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends "$1" >/dev/null
}
if command -v rustup >/dev/null 2>&1; then
  installed="$(rustup target list --installed)"
  grep -qx 'thumbv7em-none-eabihf' <<<"$installed" || rustup target add thumbv7em-none-eabihf
fi
command -v arm-none-eabi-gcc >/dev/null 2>&1 || apt_install gcc-arm-none-eabi
command -v qemu-system-arm >/dev/null 2>&1 || apt_install qemu-system-arm
arm-none-eabi-gcc --version | sed -n 1p

mkdir -p "$OUT"
# The staticlib, no_std (no allocator, no unwinding), release.
# (cargo warns that it drops the `cdylib` crate type on this target.)
if ! cargo build --release --locked --quiet -p bn-ffi --no-default-features \
  --target thumbv7em-none-eabihf 2>"$OUT/cargo.err"; then
  cat "$OUT/cargo.err" >&2
  exit 1
fi
grep -v 'dropping unsupported crate type `cdylib`' "$OUT/cargo.err" >&2 || true
LIB="$TARGET/thumbv7em-none-eabihf/release/libbn_ffi.a"
python3 "$here/fixture.py" "$TRIAL" "$WEIGHTS" "$OUT/fixture.h"
arm-none-eabi-gcc -mcpu=cortex-m4 -mthumb -mfloat-abi=hard -mfpu=fpv4-sp-d16 -O2 -g -std=c11 \
  -Wall -Wextra -Werror -ffreestanding -nostdlib -ffunction-sections -fdata-sections \
  -Iinclude -I"$OUT" -T "$here/link.ld" "$here/main.c" "$LIB" -lgcc \
  -Wl,--gc-sections -Wl,-z,noexecstack -o "$OUT/firmware-c.elf"

# The Rust firmware with the shipped model and the committed trial (its own
# workspace and target directory, as examples/firmware/run.sh builds it).
rust_target="${CARGO_TARGET_DIR:-$root/examples/firmware/target}"
case "$rust_target" in /*) ;; *) rust_target="$root/examples/firmware/$rust_target" ;; esac
(cd examples/firmware && env -u BN_FIRMWARE_WEIGHTS -u BN_FIRMWARE_TRIAL -u BN_FIRMWARE_STEPS \
  cargo build --release --locked --quiet)
RUST_ELF="$rust_target/thumbv7em-none-eabihf/release/bn-firmware"

qemu() {
  timeout 300 qemu-system-arm -cpu cortex-m4 -machine mps2-an386 -nographic \
    -semihosting-config enable=on,target=native -kernel "$1" \
    -icount shift=5,align=off,sleep=off </dev/null
}
if ! qemu "$OUT/firmware-c.elf" >"$OUT/c.txt" 2>"$OUT/c.err"; then
  echo "FAIL: the C firmware failed under QEMU" >&2
  tail -n 5 "$OUT/c.txt" "$OUT/c.err" >&2
  exit 1
fi
grep '^# bn-firmware-c' "$OUT/c.txt"
if ! qemu "$RUST_ELF" >"$OUT/rust.txt" 2>"$OUT/rust.err"; then
  echo "FAIL: the Rust firmware failed under QEMU" >&2
  tail -n 5 "$OUT/rust.txt" "$OUT/rust.err" >&2
  exit 1
fi
python3 "$here/compare.py" "$OUT/rust.txt" "$OUT/c.txt"
arm-none-eabi-size -A "$OUT/firmware-c.elf" | awk '
  $1 == ".vectors" || $1 == ".text" || $1 == ".rodata" || $1 == ".ARM.exidx" { flash += $2 }
  $1 == ".data" { flash += $2; ram += $2 }
  $1 == ".bss" { ram += $2 }
  END { printf "C firmware: flash %d bytes (code, the weights blob and the trial), static RAM %d bytes (the LSTM and bearing-nav handles)\n", flash, ram }'
