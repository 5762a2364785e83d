#!/usr/bin/env bash
# Runs every test of bearing-nav on a fresh machine: formatting, lints, the
# cargo tests (unit, integration, doc), the no_std build of the embeddable
# crates for a Cortex-M4F, the C ABI from C++ under ASan and UBSan, the
# firmware under QEMU, Foxglove's npm client and MCAP reader on bn-cli's
# output, the guide as an mdBook, and the Python wheel with pytest. It
# installs what it needs itself (Node.js 20 or newer must be there).
#
#   ./scripts/test.sh
#
# CI (.ci/run) calls exactly this script.
set -euo pipefail
cd "$(dirname "$0")/.."

# Each step is stamped with the seconds since the start (to see where CI time
# goes) and the disk space left where the build goes.
step() {
  local dir="${CARGO_TARGET_DIR:-target}" free
  [ -d "$dir" ] || dir=.
  free="$(df -Ph "$dir" | awk 'NR==2 {print $4}')" || free="?"
  printf '\n==> [%4ds, %s free] %s\n' "$SECONDS" "$free" "$*"
}

# One build from scratch: incremental compilation's caches (3.5 GB of the
# test build) buy nothing here. A developer's own setting is kept.
export CARGO_INCREMENTAL="${CARGO_INCREMENTAL:-0}"

# The optional features checked and tested beside the default build.
EXTRA_FEATURES="bn-cli/train,bn-cli/live"

step "toolchain"
if ! command -v cargo >/dev/null 2>&1; then
  echo "cargo not found: install Rust 1.95 or newer (https://rustup.rs)" >&2
  exit 1
fi
cargo --version
if command -v rustup >/dev/null 2>&1; then
  rustup component list --installed | grep -q '^rustfmt' || rustup component add rustfmt
  rustup component list --installed | grep -q '^clippy' || rustup component add clippy
  rustup target list --installed | grep -q '^thumbv7em-none-eabihf$' || rustup target add thumbv7em-none-eabihf
fi

step "cargo fmt --check"
cargo fmt --all -- --check

step "cargo clippy (all targets, warnings are errors)"
cargo clippy --workspace --all-targets --locked -- -D warnings
# `bn-cli train` (Burn) and `bn-cli simulate --live` (the Foxglove SDK's
# WebSocket server) are behind features, which keep them out of `eval`. The
# two are independent (no code depends on both), so one run with both checks
# what the default run does not. From the workspace (not `-p bn-cli`), so the
# dependencies keep the features they were just checked with.
cargo clippy --workspace --all-targets --features "$EXTRA_FEATURES" --locked -- -D warnings

step "cargo test (workspace)"
cargo test --workspace --locked

step "cargo test: bn-cli train and simulate --live (features train, live)"
# Only the tests of the two features, with the features the clippy step
# used: bn-cli (and bn-sim for `live`) is built once more, for both.
cargo test --workspace --features "$EXTRA_FEATURES" --locked --test cli train
cargo test --workspace --features "$EXTRA_FEATURES" --locked --test live

step "Foxglove's npm client and reader: tests/js on the live server and a recording"
# Foxglove's own JavaScript packages (pinned in tests/js/package-lock.json)
# read what bn-cli serves and writes: the binary the live test just built
# (features train and live).
if ! command -v node >/dev/null 2>&1 || ! command -v npm >/dev/null 2>&1; then
  echo "node or npm not found: install Node.js 20 or newer (tests/js checks the live server and recordings with Foxglove's npm packages)" >&2
  exit 1
fi
BN_CLI="${CARGO_TARGET_DIR:-target}/debug/bn-cli"
JS_RUN="${CARGO_TARGET_DIR:-target}/foxglove-js"
(cd tests/js && npm ci --no-audit --no-fund --loglevel=error)
mkdir -p "$JS_RUN"
"$BN_CLI" simulate nonholonomic --steps 150 --methods deghat,sui --mcap "$JS_RUN/run.mcap" >/dev/null
node tests/js/read_mcap.mjs "$JS_RUN/run.mcap" deghat,sui
node tests/js/live_client.mjs "$BN_CLI"

step "rustdoc (broken links are errors)"
RUSTDOCFLAGS="-D warnings" cargo doc --locked --no-deps --workspace

step "the guide as an mdBook (docs/book): build, then check every link of the HTML"
# Installs mdbook (pinned in the script) into the target directory once.
./scripts/build-book.sh

step "no_std build for thumbv7em-none-eabihf (no alloc, then alloc, then the C ABI)"
cargo build --locked -p bn-estimators -p bn-control --no-default-features --target thumbv7em-none-eabihf
cargo build --locked -p bn-estimators --no-default-features --features alloc --target thumbv7em-none-eabihf
# The C ABI's staticlib for C firmware (no_std: no allocator, no unwinding);
# release, as examples/firmware-c/run.sh links it.
cargo build --release --locked -p bn-ffi --no-default-features --target thumbv7em-none-eabihf

step "C ABI: the C++ examples under ASan and UBSan (closed loop = Rust bit for bit, every bad input)"
./examples/cpp/run.sh

step "firmware: fmt and clippy (thumbv7em-none-eabihf)"
(cd examples/firmware && cargo fmt -- --check && cargo clippy --release --locked --all-targets -- -D warnings)

step "firmware on a Cortex-M4F under QEMU (mps2-an386) vs the host"
./examples/firmware/run.sh

step "C firmware through the C ABI under QEMU = the Rust firmware, bit for bit (installs gcc-arm-none-eabi)"
./examples/firmware-c/run.sh

step "Python wheel: pip install ./python in a fresh venv, then pytest"
PYTHON="${PYTHON:-python3}"
if ! command -v "$PYTHON" >/dev/null 2>&1; then
  echo "python3 not found: install Python 3.10 or newer" >&2
  exit 1
fi
ROOT="$(pwd)"
VENV="${CARGO_TARGET_DIR:-$ROOT/target}/test-venv"
[ -x "$VENV/bin/python" ] || "$PYTHON" -m venv "$VENV"
"$VENV/bin/python" -m pip install -q --upgrade pip
# Ray for the scale-out test, mcap (and its protobuf decoder, for /scene) to read recordings back, Stone Soup for the filter cross-check,
# nbclient, ipykernel, nbformat and matplotlib to execute python/examples/tutorial.ipynb headless. PyTorch is not installed here (several GB):
# the PyTorch-path test is skipped without it; see python/README.md.
"$VENV/bin/python" -m pip install -q ./python "pytest>=7" "ray>=2.9" "mcap>=1.1" "mcap-protobuf-support>=0.5" "stonesoup==1.9" "nbclient>=0.7" "ipykernel>=6" "nbformat>=5.1" "matplotlib>=3.5"
# From outside the source tree, so that `import bn_sim` is the installed wheel.
(cd "$VENV" && "$VENV/bin/python" -m pytest -q "$ROOT/python/tests")

step "all tests passed"
