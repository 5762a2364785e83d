"""The wheel under hostile input: size and thread limits, errors that keep
their reason, Ctrl-C, and no Rust panic or abort reaching the interpreter."""

from __future__ import annotations

import json
import os
import pathlib
import signal
import struct
import subprocess
import sys
import textwrap
import time

import numpy as np
import pytest

import bn_sim
from bn_sim import _native

ROOT = pathlib.Path(__file__).resolve().parents[2]
SHIPPED = ROOT / "weights" / "lstm-h64.safetensors"
GiB4 = 4 * 2**30


def _python(code: str, timeout: float = 120) -> subprocess.CompletedProcess:
    """Runs ``code`` in a fresh interpreter (outside the source tree, so that
    ``bn_sim`` is the installed wheel)."""
    return subprocess.run(
        [sys.executable, "-c", textwrap.dedent(code)],
        capture_output=True,
        text=True,
        timeout=timeout,
        cwd=os.path.dirname(sys.executable),
    )


def test_requests_over_the_size_limit_raise_and_the_interpreter_survives():
    # Each of these aborted the interpreter ("memory allocation of ... bytes
    # failed"); now each raises before anything is allocated.
    out = _python(
        """
        import numpy as np, bn_sim
        from bn_sim import _native
        calls = [
            lambda: bn_sim.generate("nonholonomic", "deghat", trials=100, steps=10**8),
            lambda: bn_sim.record_mcap("/nonexistent/x.mcap", "nonholonomic", steps=10**8),
            lambda: bn_sim.summarize("nonholonomic", "deghat", trials=10**8),
            # A broadcast view: 10**5 x 10**4 steps that take no memory.
            lambda: _native.windows(
                *[np.broadcast_to(np.zeros((1, 1, w), np.float32), (10**5, 10**4, w))
                  for w in (4, 2, 2, 2)],
                60, 60, 1, "latest-bearing", "gains", 60.0, 10.0,
            ),
        ]
        for call in calls:
            try:
                call()
                print("NO ERROR")
            except ValueError as e:
                print("ValueError:", e)
        data = bn_sim.generate("nonholonomic", "deghat", trials=2, steps=50)
        print("alive", data["bearing"].shape)
        """
    )
    assert out.returncode == 0, out.stderr
    lines = out.stdout.splitlines()
    assert lines[-1] == "alive (2, 50, 2)", out.stdout
    assert len(lines) == 5 and all(line.startswith("ValueError:") for line in lines[:4]), out.stdout
    generate, mcap, summarize, windows = lines[:4]
    # 100 x 10**8 steps x 25 float32 + 17 bytes a trial.
    assert "100 trials x 100000000 steps" in generate, generate
    assert "1000000001700 bytes (931.3 GiB)" in generate, generate
    assert f"over the limit of {GiB4} bytes (4.0 GiB)" in generate, generate
    assert "max_bytes=" in generate and "bn_sim.MAX_BYTES" in generate, generate
    assert "3 methods x 100000000 steps" in mcap and f"{GiB4} bytes" in mcap, mcap
    assert "100000000 trials" in summarize and "5700000000 bytes" in summarize, summarize
    assert "windows of 60 steps" in windows and f"{GiB4} bytes" in windows, windows
    assert "panicked" not in out.stderr and "memory allocation" not in out.stderr, out.stderr


def test_sizes_that_overflow_are_refused():
    with pytest.raises(ValueError, match="more bytes than a u64 holds"):
        _native.check_output("generate", 2**62, 1000)
    assert _native.check_output("generate", 4, 100) == 4 * 100 * 100 + 4 * 17
    assert _native.check_output("summarize", 10, 1000) == 10 * 57
    with pytest.raises(ValueError, match="unknown kind"):
        _native.check_output("train", 1, 1)


def test_max_bytes_overrides_the_limit():
    assert bn_sim.MAX_BYTES == GiB4 == _native.DEFAULT_MAX_BYTES
    need = 4 * 100 * 100 + 4 * 17  # 40068 bytes
    with pytest.raises(ValueError) as info:
        bn_sim.generate("circle", "deghat", trials=4, steps=100, max_bytes=need - 1)
    assert f"{need} bytes (39.1 KiB), over the limit of {need - 1} bytes" in str(info.value)
    data = bn_sim.generate("circle", "deghat", trials=4, steps=100, max_bytes=need)
    assert data["bearing"].shape == (4, 100, 2)
    # The module-level setting is the default of every call.
    try:
        bn_sim.MAX_BYTES = need - 1
        with pytest.raises(ValueError, match="over the limit of 40067 bytes"):
            bn_sim.generate("circle", "deghat", trials=4, steps=100)
        with pytest.raises(ValueError, match="over the limit"):
            bn_sim.generate("circle", "deghat", trials=10, steps=100, indices=[0, 1, 2, 3])
        assert bn_sim.generate("circle", "deghat", trials=4, steps=100, max_bytes=need)["lost"].shape == (4,)
    finally:
        bn_sim.MAX_BYTES = _native.DEFAULT_MAX_BYTES
    # Every call that builds arrays takes max_bytes.
    with pytest.raises(ValueError, match="summaries of 4 trials would take 228 bytes"):
        bn_sim.summarize("circle", "deghat", trials=4, steps=100, max_bytes=100)
    with pytest.raises(ValueError, match="windows of 30 steps"):
        bn_sim.windows(data, horizon=30, first_step=50, max_bytes=1000)
    x = bn_sim.windows(data, horizon=30, first_step=50, max_bytes=4 * 50 * (30 * 16 + 32))[0]
    assert x.shape == (200, 30, 4)
    with pytest.raises(ValueError, match="replay of 4 trials x 100 steps"):
        bn_sim.replay("ekf", data["observation"][..., :2], data["observation"][..., 2:],
                      data["agent_position"], max_bytes=1000)
    with pytest.raises(ValueError, match="recording of 2 methods x 100 steps"):
        bn_sim.record_mcap("/nonexistent/x.mcap", "circle", methods=["deghat", "sui"], steps=100, max_bytes=1000)
    # The native functions check too, for callers that skip the wrapper.
    doc = bn_sim._resolve("circle", {"steps": 100})
    with pytest.raises(ValueError, match="over the limit of 10 bytes"):
        _native.generate(doc, "deghat", [0, 1], max_bytes=10)
    with pytest.raises(ValueError, match="max_bytes must be >= 0"):
        bn_sim.generate("circle", trials=1, max_bytes=-1)


def test_thread_counts_over_the_limit_raise():
    assert bn_sim.MAX_THREADS == _native.MAX_THREADS == 1024
    d = bn_sim.generate("circle", "deghat", trials=2, steps=20, threads=None)
    calls = [
        lambda: bn_sim.generate("circle", "deghat", trials=2, steps=20, threads=10**6),
        lambda: bn_sim.summarize("circle", "deghat", trials=2, steps=20, threads=1025),
        lambda: bn_sim.replay("ekf", d["observation"][..., :2], d["observation"][..., 2:],
                              d["agent_position"], threads=10**6),
        lambda: _native.generate(bn_sim._resolve("circle", {}), "deghat", [0], None, None, 10**6),
    ]
    for call in calls:
        with pytest.raises(ValueError) as info:
            call()
        assert "over the limit of 1024 worker threads" in str(info.value), info.value
    assert bn_sim.generate("circle", "deghat", trials=2, steps=20, threads=3)["lost"].shape == (2,)


def _f16_weights(path: pathlib.Path) -> pathlib.Path:
    """The shipped weights with `lstm.weight_ih_l0` marked F16 in the header."""
    raw = SHIPPED.read_bytes()
    n = struct.unpack("<Q", raw[:8])[0]
    header = json.loads(raw[8 : 8 + n])
    header["lstm.weight_ih_l0"]["dtype"] = "F16"
    text = json.dumps(header).encode()
    path.write_bytes(struct.pack("<Q", len(text)) + text + raw[8 + n :])
    return path


def test_weights_errors_say_which_tensor_and_why(tmp_path):
    bad = _f16_weights(tmp_path / "f16.safetensors")
    for call in (
        lambda: bn_sim.weights_config(bad),
        lambda: bn_sim.generate("nonholonomic", "lstm", trials=1, steps=100, weights=bad),
        lambda: bn_sim.lstm_forward(bad, np.zeros((1, 60, 4), np.float32)),
    ):
        with pytest.raises(ValueError) as info:
            call()
        message = str(info.value)
        assert message.startswith(f"invalid weights file `{bad}`: "), message
        assert "tensor `lstm.weight_ih_l0`" in message and "F32" in message, message


def test_directories_and_devices_are_named_as_such(tmp_path):
    fifo = tmp_path / "fifo.safetensors"
    os.mkfifo(fifo)
    for what, call in [
        ("weights file", lambda p: bn_sim.weights_config(p)),
        ("weights file", lambda p: bn_sim.generate("nonholonomic", "lstm", trials=1, weights=p)),
        ("scenario file", lambda p: bn_sim.generate(p)),
    ]:
        for path, kind in [
            (str(tmp_path) + os.sep, "a directory"),
            ("/dev/zero", "a character device"),
            (str(fifo), "a FIFO (named pipe)"),
        ]:
            with pytest.raises(ValueError) as info:
                call(path)
            assert f"{what} `{path}` is {kind}, not a regular file" in str(info.value), info.value
        with pytest.raises(ValueError) as info:
            call(str(tmp_path / "missing.toml"))
        assert "missing.toml` does not exist" in str(info.value), info.value
    # The native module (bn-sim's reader) says so too, and never reads
    # /dev/zero or blocks on the FIFO.
    for path, reason in [
        (str(tmp_path), "is a directory"),
        ("/dev/zero", "is a character device, not a regular file"),
        (str(fifo), "is a FIFO (named pipe), not a regular file"),
        (str(tmp_path / "missing.safetensors"), ": does not exist"),
    ]:
        with pytest.raises(ValueError) as info:
            _native.weights_config(path)
        assert f"weights file `{path}`" in str(info.value) and reason in str(info.value), info.value


# A run of ~15 s on two cores (the particle filter), small in memory.
LONG_RUN = "bn_sim.{}('nonholonomic', 'pf', trials=400, steps=1000)"


def _default_sigint() -> None:
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def _interrupt(code: str, delay: float) -> tuple[subprocess.CompletedProcess, float]:
    """Runs ``code``, which prints ``go`` before the part to interrupt; sends
    SIGINT ``delay`` seconds after ``go``; returns the process and the
    seconds from the signal to its exit."""
    child = subprocess.Popen(
        [sys.executable, "-c", textwrap.dedent(code)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        cwd=os.path.dirname(sys.executable),
        # As in a terminal: a test runner started in the background of a
        # non-interactive shell inherits SIGINT ignored, and Python then
        # never raises KeyboardInterrupt at all.
        preexec_fn=_default_sigint,
    )
    try:
        assert child.stdout is not None
        assert child.stdout.readline().strip() == "go"
        time.sleep(delay)
        sent = time.monotonic()
        child.send_signal(signal.SIGINT)
        out, err = child.communicate(timeout=120)
        took = time.monotonic() - sent
    finally:
        child.kill()
    return subprocess.CompletedProcess(child.args, child.returncode, out, err), took


def _assert_keyboard_interrupt(done: subprocess.CompletedProcess, took: float, what: str):
    assert "done" not in done.stdout, f"{what}: the run was not interrupted"
    assert done.returncode != 0, what
    assert "KeyboardInterrupt" in done.stderr, f"{what}: {done.stderr}"
    assert "PanicException" not in done.stderr and "panicked" not in done.stderr, f"{what}: {done.stderr}"
    assert took < 5.0, f"{what}: exited {took:.1f} s after SIGINT"


def test_ctrl_c_during_import_and_the_first_call_is_a_keyboard_interrupt():
    # SIGINT while `bn_sim` is imported (NumPy's C API set up) and during
    # the first call: once a PanicException from the numpy crate.
    code = f"""
        import numpy
        print("go", flush=True)
        import bn_sim
        {LONG_RUN.format("generate")}
        print("done")
        """
    for delay in (0.0, 0.005, 0.02, 0.1, 1.0):
        done, took = _interrupt(code, delay)
        _assert_keyboard_interrupt(done, took, f"SIGINT {delay} s after start")


@pytest.mark.parametrize("function", ["generate", "summarize"])
def test_ctrl_c_stops_a_long_run_promptly(function):
    code = f"""
        import bn_sim
        bn_sim.generate("nonholonomic", "deghat", trials=2, steps=10)
        print("go", flush=True)
        {LONG_RUN.format(function)}
        print("done")
        """
    done, took = _interrupt(code, 1.0)
    _assert_keyboard_interrupt(done, took, function)
