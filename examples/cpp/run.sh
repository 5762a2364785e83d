#!/usr/bin/env bash
# Builds the C++ examples against bn-ffi's staticlib with AddressSanitizer
# and UBSan, then:
#   * closed_loop (C++, through the C ABI) and the Rust example
#     `closed_loop` (the library directly) must print the same lines, bit
#     for bit;
#   * bad_inputs must get the right status for every bad input, with no
#     sanitizer report.
#
#   ./examples/cpp/run.sh            # CXX=clang++ to use another compiler
#
# Installs g++ (apt-get, as root, without recommended packages) when there
# is no `c++`.
set -euo pipefail
cd "$(dirname "$0")/../.."

TARGET="${CARGO_TARGET_DIR:-target}"
OUT="$TARGET/cpp-examples"
WEIGHTS="weights/lstm-h64.safetensors"
CXX="${CXX:-c++}"
if ! command -v "$CXX" >/dev/null 2>&1; then
  if [ "$CXX" = "c++" ] && command -v apt-get >/dev/null 2>&1; then
    # g++ brings the sanitizer runtimes (libasan, libubsan) with it.
    sudo=""
    [ "$(id -u)" -eq 0 ] || sudo="sudo"
    $sudo apt-get update
    $sudo env DEBIAN_FRONTEND=noninteractive apt-get install -y --no-install-recommends g++
  else
    echo "no C++ compiler ($CXX): install g++ (Debian: g++) or set CXX" >&2
    exit 1
  fi
fi
"$CXX" --version | sed -n 1p

cargo build --locked -p bn-ffi --lib --example closed_loop
mkdir -p "$OUT"
# -ffp-contract=off: no fused multiply-add in the loop's own arithmetic, so
# it rounds as the Rust example's does.
FLAGS=(-std=c++17 -O1 -g -Wall -Wextra -Werror -pedantic -ffp-contract=off
  -fsanitize=address,undefined -fno-sanitize-recover=all -fno-omit-frame-pointer
  -Iinclude -Iexamples/cpp)
LIBS=("$TARGET/debug/libbn_ffi.a" -lpthread -ldl -lm)
"$CXX" "${FLAGS[@]}" examples/cpp/closed_loop.cpp "${LIBS[@]}" -o "$OUT/closed_loop"
"$CXX" "${FLAGS[@]}" examples/cpp/bad_inputs.cpp "${LIBS[@]}" -o "$OUT/bad_inputs"

export ASAN_OPTIONS="detect_leaks=1:abort_on_error=1"
export UBSAN_OPTIONS="print_stacktrace=1:halt_on_error=1"
"$OUT/closed_loop" "$WEIGHTS" > "$OUT/closed_loop.cpp.txt"
"$TARGET/debug/examples/closed_loop" "$WEIGHTS" > "$OUT/closed_loop.rust.txt"
if ! cmp -s "$OUT/closed_loop.cpp.txt" "$OUT/closed_loop.rust.txt"; then
  echo "the C++ closed loop (C ABI) and the Rust one differ:" >&2
  diff "$OUT/closed_loop.rust.txt" "$OUT/closed_loop.cpp.txt" | head -20 >&2
  exit 1
fi
echo "closed loop: C++ through the C ABI = Rust, bit for bit ($(grep -vc '^#' "$OUT/closed_loop.cpp.txt") steps)"
tail -1 "$OUT/closed_loop.cpp.txt"
"$OUT/bad_inputs" "$WEIGHTS"
