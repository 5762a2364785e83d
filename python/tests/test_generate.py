"""The bn_sim wheel: generation, determinism, windows, errors, stubs."""

from __future__ import annotations

import ast
import importlib.metadata
import inspect
import json
import pathlib
import re

import numpy as np
import pytest

import bn_sim
from bn_sim import _native

ROOT = pathlib.Path(__file__).resolve().parents[2]
SHIPPED = ROOT / "weights" / "lstm-h64.safetensors"


def test_generate_returns_float32_arrays_per_field():
    data = bn_sim.generate("circle", method="sui", trials=4, steps=120)
    for name, (width, _doc) in bn_sim.FIELDS.items():
        a = data[name]
        assert a.dtype == np.float32, name
        assert a.shape == ((4, 120, width) if width > 1 else (4, 120)), name
        assert np.isfinite(a).all(), name
        assert a.flags["C_CONTIGUOUS"], name
    assert data["lost"].dtype == np.bool_ and data["lost"].shape == (4,)
    assert data["lost_at_step"].dtype == np.int64
    assert list(data["indices"]) == [0, 1, 2, 3]
    norms = np.linalg.norm(data["bearing"], axis=-1)
    assert np.allclose(norms, 1.0, atol=1e-5)
    # d = p_T - p_A, and the errors agree with the positions.
    d = data["target_position"] - data["agent_position"]
    assert np.allclose(d, data["relative_position"], atol=1e-4)
    est = np.linalg.norm(data["target_position"] - data["estimate_position"], axis=-1)
    assert np.allclose(est, data["estimation_error"], atol=1e-3)
    ctrl = np.abs(np.linalg.norm(d, axis=-1) - 10.0)
    assert np.allclose(ctrl, data["control_error"], atol=1e-3)
    # The observation's velocity is the previous step's command.
    assert np.allclose(data["observation"][:, 1:, 2:], data["agent_velocity"][:, :-1], atol=1e-5)
    assert (data["truth_used"] == 0).all()


def test_matches_the_cli_means():
    # bn-cli eval nonholonomic --trials 1000: Deghat 2.366 / 2.450 (seed 0).
    data = bn_sim.generate("nonholonomic", method="deghat", trials=1000, steps=1000)
    assert abs(float(data["control_error"].mean(dtype=np.float64)) - 2.366) < 0.002
    assert abs(float(data["estimation_error"].mean(dtype=np.float64)) - 2.450) < 0.002


def test_chunks_equal_one_call_and_threads_do_not_matter():
    kw = dict(trials=10, steps=150, seed=3)
    whole = bn_sim.generate("nonholonomic", "sui", **kw)
    parts = [
        bn_sim.generate("nonholonomic", "sui", indices=idx, **kw)
        for idx in (range(0, 3), [3, 4, 5, 6], range(7, 10))
    ]
    one_thread = bn_sim.generate("nonholonomic", "sui", threads=1, **kw)
    for name in whole:
        joined = np.concatenate([p[name] for p in parts])
        assert np.array_equal(joined, whole[name]), name
        assert np.array_equal(one_thread[name], whole[name]), name
    other_seed = bn_sim.generate("nonholonomic", "sui", trials=10, steps=150, seed=4)
    assert not np.array_equal(other_seed["target_position"], whole["target_position"])


def test_scenario_as_preset_dict_file_and_kwargs_agree(tmp_path):
    path = tmp_path / "s.toml"
    path.write_text('base = "circle"\ntrials = 3\nsteps = 90\n[target]\nomega = 0.3\n')
    from_file = bn_sim.scenario(path)
    from_dict = bn_sim.scenario({"base": "circle", "trials": 3, "steps": 90, "target": {"omega": 0.3}})
    from_kwargs = bn_sim.scenario("circle", trials=3, steps=90, target={"omega": 0.3})
    assert from_file == from_dict == from_kwargs
    assert from_file["target"]["omega"] == 0.3
    a = bn_sim.generate(str(path), "deghat")
    b = bn_sim.generate("circle", "deghat", trials=3, steps=90, target={"omega": 0.3})
    assert np.array_equal(a["agent_position"], b["agent_position"])


def test_lstm_with_mixing_uses_the_truth_at_the_given_rate():
    data = bn_sim.generate(
        "nonholonomic", "lstm", trials=6, steps=300, weights=SHIPPED, truth_probability=0.3
    )
    used = data["truth_used"]
    assert set(np.unique(used)) <= {0.0, 1.0}
    assert 0.25 < used.mean() < 0.35
    plain = bn_sim.generate("nonholonomic", "lstm", trials=6, steps=300, weights=SHIPPED)
    assert plain["truth_used"].sum() == 0
    assert not np.array_equal(plain["agent_position"], data["agent_position"])
    config = bn_sim.weights_config(SHIPPED)
    assert config["horizon"] == 60 and config["frame"] == "latest-bearing"
    assert config["partial_windows"] == "hold"


def test_windows_are_encoded_as_the_model_sees_them():
    data = bn_sim.generate("nonholonomic", "oracle", trials=3, steps=200, indices=[0, 2])
    x, y, trial, step = bn_sim.windows(data, horizon=30, first_step=50, stride=10)
    assert x.shape == (2 * 15, 30, 4) and y.shape == (30, 4)
    assert x.dtype == np.float32 and y.dtype == np.float32
    assert list(np.unique(trial)) == [0, 2]
    assert step[0] == 50 and step[1] == 60
    # Latest-bearing frame: each window's newest bearing is [1, 0].
    assert np.allclose(x[:, -1, 0], 1.0, atol=1e-5) and np.allclose(x[:, -1, 1], 0.0, atol=1e-5)
    # Normalised targets: |d| / d* near 1 once the agent orbits.
    assert np.allclose(np.linalg.norm(y[-1, :2]), 1.0, atol=0.1)
    # A weights file's encoding equals the same encoding given by hand.
    a = bn_sim.windows(data, weights=SHIPPED, first_step=100, stride=7)
    b = bn_sim.windows(data, horizon=60, first_step=100, stride=7)
    for u, v in zip(a, b):
        assert np.array_equal(u, v)
    # World frame, no normalisation: the raw observations and truth.
    wx, wy, wtrial, wstep = bn_sim.windows(
        data, horizon=30, first_step=50, stride=10, frame="world", normalization="identity"
    )
    position = np.searchsorted(data["indices"], wtrial)
    assert np.array_equal(wx[:, -1], data["observation"][position, wstep])
    assert np.array_equal(wx[:, 0], data["observation"][position, wstep - 29])
    assert np.array_equal(wy[:, :2], data["relative_position"][position, wstep])
    assert np.array_equal(wy[:, 2:], data["target_velocity"][position, wstep])


def test_lstm_forward_matches_the_estimates_in_closed_loop():
    data = bn_sim.generate("nonholonomic", "lstm", trials=2, steps=120, weights=SHIPPED)
    x, _, trial, step = bn_sim.windows(data, weights=SHIPPED, first_step=100, stride=5)
    raw = bn_sim.lstm_forward(SHIPPED, x)
    assert raw.shape == (x.shape[0], 4)
    # Decode as the estimator does: un-normalise (d * d*), rotate back out of
    # the latest-bearing frame; that is the closed loop's estimate d_hat(k).
    phi = data["observation"][trial, step, :2]
    phi = phi / np.linalg.norm(phi, axis=1, keepdims=True)
    a, b = raw[:, 0] * 10.0, raw[:, 1] * 10.0
    d_hat = np.stack([phi[:, 0] * a - phi[:, 1] * b, phi[:, 1] * a + phi[:, 0] * b], axis=1)
    assert np.allclose(d_hat, data["estimate_relative"][trial, step], atol=1e-4)


@pytest.mark.parametrize(
    "call, error, needle",
    [
        (lambda: bn_sim.generate("nonholonomic", trials=-1), ValueError, "trials"),
        (lambda: bn_sim.generate("nonholonomic", trials=0), ValueError, "trials"),
        (lambda: bn_sim.generate("nonholonomic", trials=2.5), TypeError, "trials"),
        (lambda: bn_sim.generate("nonholonomic", steps=-5), ValueError, "steps"),
        (lambda: bn_sim.generate("nonholonomic", threads=-1), ValueError, "threads"),
        (lambda: bn_sim.generate("nonholonomic", indices=[-1]), ValueError, "indices"),
        (lambda: bn_sim.generate("nonholonomic", trials=3, indices=[3]), ValueError, "trial index 3"),
        (lambda: bn_sim.generate("spiral"), ValueError, "spiral"),
        (lambda: bn_sim.generate("nonholonomic", method="kalman"), ValueError, "kalman"),
        (lambda: bn_sim.generate("nonholonomic", method=3), TypeError, "method"),
        (lambda: bn_sim.generate(42), TypeError, "scenario"),
        (lambda: bn_sim.generate("nonholonomic", trialz=3), ValueError, "unknown field `trialz`"),
        (lambda: bn_sim.generate({"trials": 3}), ValueError, "missing field `base`"),
        (lambda: bn_sim.generate("nonholonomic", dt=-0.1), ValueError, "dt"),
        (lambda: bn_sim.generate("circle", target={"radius": "big"}), ValueError, "target"),
        (lambda: bn_sim.generate("missing.toml"), ValueError, "missing.toml"),
        (lambda: bn_sim.generate("nonholonomic", truth_probability=1.5), ValueError, "truth_probability"),
        (lambda: bn_sim.generate("nonholonomic", method="lstm"), ValueError, "weights"),
        (lambda: bn_sim.generate("nonholonomic", "lstm", weights="no/such.safetensors"), ValueError, "no/such"),
        (lambda: bn_sim.generate("fast-circle", "lstm", weights=SHIPPED), ValueError, "k_t"),
        (lambda: bn_sim.windows({"observation": np.zeros((2, 3))}), ValueError, "lacks"),
        (lambda: bn_sim.windows([1, 2]), TypeError, "generate"),
        (lambda: bn_sim.lstm_forward(SHIPPED, np.zeros((2, 60, 3))), ValueError, "[N, l, 4]"),
    ],
)
def test_bad_arguments_raise_clear_errors(call, error, needle):
    with pytest.raises(error) as info:
        call()
    assert needle in str(info.value)


def test_windows_longer_than_the_trials_raise_naming_horizon_and_steps():
    data = bn_sim.generate("circle", "deghat", trials=2, steps=40)
    with pytest.raises(ValueError) as info:
        bn_sim.windows(data, horizon=60, first_step=0)
    message = str(info.value)
    assert "horizon = 60" in message and "40 steps" in message, message
    # The horizon of a weights file (60) is named as that file's.
    with pytest.raises(ValueError, match=r"horizon = 60 \(the weights file's\).*40 steps"):
        bn_sim.windows(data, weights=SHIPPED, first_step=0)
    # A first step at or past the end leaves no window either.
    with pytest.raises(ValueError, match=r"first_step = 40 .*\(40\)"):
        bn_sim.windows(data, horizon=10, first_step=40)
    # A horizon of exactly the trial length fits once per trial.
    x, y, trial, step = bn_sim.windows(data, horizon=40, first_step=0)
    assert x.shape == (2, 40, 4) and y.shape == (2, 4)
    assert list(trial) == [0, 1] and list(step) == [39, 39]


@pytest.mark.parametrize(
    "overrides, key",
    [
        ({"trialz": 3}, "trialz"),
        ({"target": {"omegaa": 0.3}}, "omegaa"),
        ({"noise": {"input_sdt": 0.1}}, "input_sdt"),
    ],
)
def test_override_typos_say_it_is_the_overrides_and_name_the_key(overrides, key):
    with pytest.raises(ValueError) as info:
        bn_sim.generate("circle", "deghat", trials=1, steps=10, **overrides)
    message = str(info.value)
    assert "overrides" in message and "keyword arguments" in message, message
    assert f"unknown field `{key}`" in message, message
    assert "scenario file" not in message and "<overrides>" not in message, message


def test_scenario_dict_errors_say_it_is_the_dict():
    with pytest.raises(ValueError) as info:
        bn_sim.scenario({"base": "circle", "trialz": 3})
    message = str(info.value)
    assert message.startswith("invalid scenario dict") and "unknown field `trialz`" in message, message
    assert "scenario file" not in message and "<document>" not in message, message
    with pytest.raises(ValueError) as info:
        bn_sim.scenario({"trials": 3})
    message = str(info.value)
    assert "missing field `base`" in message, message
    for name in bn_sim.presets():
        assert name in message, message
    # What scenario() returns runs again once it names its base.
    full = bn_sim.scenario("circle", trials=2)
    assert bn_sim.scenario({"base": "circle", **full}) == full


@pytest.mark.parametrize(
    "target, path, found",
    [
        ({"radius": float("nan")}, "target.radius", "nan"),
        ({"radius": {"uniform": [0.0, float("nan")]}}, "target.radius.uniform[1]", "nan"),
        ({"omega": {"linspace": [float("-inf"), 0.4]}}, "target.omega.linspace[0]", "-inf"),
    ],
)
def test_non_finite_numbers_name_the_field(tmp_path, target, path, found):
    # As keyword overrides, in a dict, and in a TOML file.
    with pytest.raises(ValueError) as info:
        bn_sim.scenario("circle", target=target)
    assert f"`{path}` must be a finite number, found {found}" in str(info.value)
    assert "overrides" in str(info.value)
    with pytest.raises(ValueError) as info:
        bn_sim.scenario({"base": "circle", "target": target})
    assert f"`{path}` must be a finite number, found {found}" in str(info.value)
    assert "scenario dict" in str(info.value)
    def toml(v):
        if isinstance(v, dict):
            return "{ " + ", ".join(f"{k} = {toml(x)}" for k, x in v.items()) + " }"
        if isinstance(v, list):
            return "[" + ", ".join(toml(x) for x in v) + "]"
        return repr(v)
    file = tmp_path / "nan.toml"
    file.write_text('base = "circle"\n[target]\n' + "".join(f"{k} = {toml(v)}\n" for k, v in target.items()))
    with pytest.raises(ValueError) as info:
        bn_sim.scenario(file)
    message = str(info.value)
    assert f"at `{path}`: must be a finite number, found {found}" in message, message
    assert "nan.toml" in message and "untagged" not in message, message


def test_version_is_the_crate_version():
    assert isinstance(bn_sim.__version__, str)
    assert bn_sim.__version__ == _native.__version__
    cargo = (ROOT / "Cargo.toml").read_text()
    section = cargo.split("[workspace.package]", 1)[1].split("\n[", 1)[0]
    crate = re.search(r'^version\s*=\s*"([^"]+)"', section, re.M)
    assert crate and bn_sim.__version__ == crate.group(1)
    assert importlib.metadata.version("bn-sim") == bn_sim.__version__


def test_wrong_shapes_and_corrupt_weights_raise_value_errors(tmp_path):
    data = bn_sim.generate("circle", "deghat", trials=2, steps=80)
    bad = dict(data)
    bad["agent_position"] = data["agent_position"][:, :50]
    with pytest.raises(ValueError, match="agent_position"):
        bn_sim.windows(bad, horizon=10, first_step=10)
    with pytest.raises(ValueError, match="frame"):
        bn_sim.windows(data, horizon=10, first_step=10, frame="polar")
    corrupt = tmp_path / "corrupt.safetensors"
    corrupt.write_bytes(b"\x10\x00\x00\x00\x00\x00\x00\x00{not json at all")
    with pytest.raises(ValueError, match="corrupt.safetensors"):
        bn_sim.generate("nonholonomic", "lstm", trials=1, steps=10, weights=corrupt)
    truncated = tmp_path / "truncated.safetensors"
    truncated.write_bytes(SHIPPED.read_bytes()[:5000])
    with pytest.raises(ValueError):
        bn_sim.weights_config(truncated)


def _stub_functions():
    tree = ast.parse((pathlib.Path(bn_sim.__file__).parent / "_native.pyi").read_text())
    return {
        node.name: [a.arg for a in node.args.args] for node in tree.body if isinstance(node, ast.FunctionDef)
    }


def test_stubs_match_the_native_module():
    stubs = _stub_functions()
    public = {n for n in dir(_native) if not n.startswith("_") and callable(getattr(_native, n))}
    assert public == set(stubs), f"stub/module mismatch: {public ^ set(stubs)}"
    for name, params in stubs.items():
        sig = inspect.signature(getattr(_native, name))
        assert list(sig.parameters) == params, name
    assert (pathlib.Path(bn_sim.__file__).parent / "py.typed").exists()
    assert _native.ROW_WIDTH == sum(w for w, _ in bn_sim.FIELDS.values())


def test_every_public_function_is_documented():
    for name in bn_sim.__all__:
        obj = getattr(bn_sim, name)
        if callable(obj) and not isinstance(obj, type) and name != "Trials":
            assert inspect.getdoc(obj), name
    for name in dir(_native):
        if not name.startswith("_") and callable(getattr(_native, name)):
            assert getattr(_native, name).__doc__, name


def test_summarize_agrees_with_the_recorded_steps():
    kw = dict(trials=5, steps=300, seed=2)
    summary = bn_sim.summarize("circle", "deghat", **kw)
    data = bn_sim.generate("circle", "deghat", **kw)
    assert summary["control_whole"].dtype == np.float64
    assert np.allclose(summary["control_whole"], data["control_error"].mean(axis=1, dtype=np.float64), atol=1e-5)
    assert np.allclose(summary["estimation_whole"], data["estimation_error"].mean(axis=1, dtype=np.float64), atol=1e-5)
    assert np.allclose(summary["control_last"], data["control_error"][:, -250:].mean(axis=1, dtype=np.float64), atol=1e-5)
    assert np.array_equal(summary["lost"], data["lost"])
    part = bn_sim.summarize("circle", "deghat", indices=[3, 4], **kw)
    assert np.array_equal(part["estimation_whole"], summary["estimation_whole"][3:])


def test_methods_come_from_the_registry_and_pairs_are_accepted():
    names = bn_sim.methods()
    for name in ("lstm", "deghat", "sui", "sui-plain", "oracle"):
        assert name in names
    # The docstring lists every method, estimator and controller.
    assert "sui-t-pi" in bn_sim.methods.__doc__ and "{METHODS}" not in bn_sim.methods.__doc__
    pair = bn_sim.generate("nonholonomic", method="oracle+sui-t-pi", trials=2, steps=80)
    own = bn_sim.generate("nonholonomic", method="oracle", trials=2, steps=80)
    assert pair["agent_position"].shape == own["agent_position"].shape
    # Another controller, another closed loop; the same target.
    assert not np.array_equal(pair["agent_position"], own["agent_position"])
    np.testing.assert_array_equal(pair["target_position"], own["target_position"])
    # A pair with the LSTM needs weights, like `lstm` itself.
    with pytest.raises(ValueError, match="weights"):
        bn_sim.generate("nonholonomic", method="lstm+sui-t-pi", trials=1, steps=10)
    with pytest.raises(ValueError, match="expected one of"):
        bn_sim.generate("nonholonomic", method="oracle+pid", trials=1, steps=10)


def test_parameter_tables_are_checked():
    base = bn_sim.generate("nonholonomic", method="deghat", trials=2, steps=150)
    faster = bn_sim.generate(
        "nonholonomic", method="deghat", trials=2, steps=150, estimators={"deghat": {"gain": 24.0}}
    )
    assert not np.array_equal(base["estimate_position"], faster["estimate_position"])
    for tables, needle in [
        ({"estimators": {"deghta": {}}}, "estimators.deghta"),
        ({"estimators": {"Deghat": {"gain": 24.0}}}, "estimators.Deghat"),
        ({"estimators": {"deghat": {"gian": 24.0}}}, "estimators.deghat"),
        ({"controllers": {"sui-t-pi": {"integral_rate": -1.0}}}, "integral_rate"),
    ]:
        with pytest.raises(ValueError, match=needle):
            bn_sim.generate("nonholonomic", method="sui", trials=1, steps=10, **tables)


def test_summarize_runs_a_team_and_generate_refuses_one_by_name():
    team = {"agents": 3}
    alone = bn_sim.summarize("nonholonomic", "bearing-nav", trials=4, steps=300)
    shared = bn_sim.summarize("nonholonomic", "central:bearing-nav", trials=4, steps=300, team=team)
    distributed = bn_sim.summarize(
        "nonholonomic", "distributed:bearing-nav", trials=4, steps=300, team=team
    )
    # Three agents that share bearings estimate far better than one; on a
    # perfect network the two fusion rules are the same filter.
    assert np.all(shared["estimation_whole"] < 0.5 * alone["estimation_whole"])
    np.testing.assert_array_equal(shared["estimation_whole"], distributed["estimation_whole"])
    assert not shared["lost"].any()
    # generate adds an agent axis; agent 0 of a team without a spacing law
    # flies as the single agent.
    out = bn_sim.generate("nonholonomic", "ekf", trials=2, steps=50, team=team)
    one = bn_sim.generate("nonholonomic", "ekf", trials=2, steps=50)
    assert out["agent_position"].shape == (2, 50, 3, 2)
    assert out["control_error"].shape == (2, 50, 3)
    np.testing.assert_array_equal(out["target_position"][:, :, 0], one["target_position"])
    np.testing.assert_array_equal(out["target_position"][:, :, 2], one["target_position"])
    assert not np.array_equal(out["agent_position"][:, :, 1], out["agent_position"][:, :, 0])
    with pytest.raises(ValueError, match="network.topology"):
        bn_sim.summarize(
            "nonholonomic", "bearing-nav", trials=2, steps=20, team=team, network={"topology": "none"}
        )


def test_summarize_adds_the_scenarios_own_columns():
    # Several targets: the GOSPA columns are eval's, trial by trial.
    kw = dict(trials=3, steps=200, targets={"count": 2, "settle_s": 1.0},
              sensor={"clutter_rate": 1.0, "bearing_std": 0.01})
    s = bn_sim.summarize("nonholonomic", "gnn-ekf", **kw)
    for name in ("gospa", "gospa_localisation", "missed_targets", "false_tracks",
                 "identity_switches", "wrong_target_steps"):
        assert s[name].shape == (3,) and s[name].dtype == np.float64, name
    rec = bn_sim.record_scans("nonholonomic", "gnn-ekf", trial=1, **kw)
    assert s["gospa"][1] == rec["summary"]["targets"]["gospa"]
    assert s["identity_switches"][1] == rec["summary"]["targets"]["switches"]
    assert "range_rms" not in s
    # Stand-off: its range and sector columns.
    config = pathlib.Path(__file__).resolve().parents[2] / "configs" / "eval" / "standoff.toml"
    st = bn_sim.summarize(config, "nh-ekf+standoff-pursuit", trials=2, steps=400)
    for name in ("range_rms", "sector_kept", "angle_rms_deg", "sector_violations", "band_violations"):
        assert st[name].shape == (2,) and np.isfinite(st[name]).all(), name
    assert ((st["sector_kept"] >= 0) & (st["sector_kept"] <= 1)).all()
    assert "gospa" not in st
    # A plain scenario has only the five columns.
    assert "gospa" not in bn_sim.summarize("circle", "deghat", trials=1, steps=50)


def test_record_scans_refuses_bad_requests_by_name():
    with pytest.raises(ValueError, match=r"\[targets\] count"):
        bn_sim.record_scans("nonholonomic", "gnn-ekf", steps=20)
    kw = dict(steps=20, targets={"count": 2})
    with pytest.raises(ValueError, match="trial 7 is not below trials = 3"):
        bn_sim.record_scans("nonholonomic", "gnn-ekf", trial=7, trials=3, **kw)
    with pytest.raises(ValueError, match="max_bytes|limit"):
        bn_sim.record_scans("nonholonomic", "gnn-ekf", max_bytes=1000, **kw)
    with pytest.raises(TypeError, match="method must be a str"):
        bn_sim.record_scans("nonholonomic", 3, **kw)
    rec = bn_sim.record_scans("nonholonomic", "bearing-nav", **kw)
    # A single-target estimator reports no tracks.
    assert (rec["track_id"] == -1).all() and rec["summary"]["targets"] is not None
