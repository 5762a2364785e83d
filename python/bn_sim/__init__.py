"""bearing-nav's closed-loop simulator for Python: bulk training data for
bearing-only tracking and circumnavigation.

Trials run in Rust, in parallel, with the GIL released. Every trial depends
only on ``(seed, trial index)``, so generating trials ``0..n`` in one call
equals concatenating any chunks of those indices generated separately
(locally, or on a cluster with ``examples/ray_generate.py``).

>>> import bn_sim
>>> data = bn_sim.generate("nonholonomic", method="deghat", trials=8, steps=200)
>>> data["bearing"].shape
(8, 200, 2)
>>> X, Y = bn_sim.windows(data, horizon=60)[:2]
>>> X.shape[1:], Y.shape[1:]
((60, 4), (4,))
"""

from __future__ import annotations

import json
import os
import stat
from typing import Any, Dict, Iterable, Mapping, Optional, Sequence, Tuple, Union

import numpy as np

from . import _native

#: The package version: the Rust crate's (``CARGO_PKG_VERSION``), which is
#: also the wheel's.
__version__: str = _native.__version__

__all__ = [
    "FIELDS",
    "MAX_BYTES",
    "MAX_THREADS",
    "Trials",
    "fields",
    "generate",
    "lstm_forward",
    "methods",
    "presets",
    "record_mcap",
    "record_scans",
    "replay",
    "scenario",
    "summarize",
    "weights_config",
    "windows",
]

ScenarioSource = Union[str, "os.PathLike[str]", Mapping[str, Any]]

#: The per-step arrays :func:`generate` returns: ``name -> (width, doc)``.
FIELDS: Dict[str, Tuple[int, str]] = {
    name: (width, doc) for name, _offset, width, doc in _native.fields()
}

#: What :func:`generate` returns: field name -> NumPy array.
Trials = Dict[str, np.ndarray]

#: The output limit, in bytes, of a call that does not pass ``max_bytes=``:
#: 4 GiB by default (``2**32``). Set it to allow larger calls
#: (``bn_sim.MAX_BYTES = 16 * 2**30``). A call refuses with ``ValueError``,
#: before it allocates anything, when what it would return is larger; its
#: peak memory is about twice that size.
MAX_BYTES: int = _native.DEFAULT_MAX_BYTES

#: The most worker threads a call takes (``threads=``; 0 or None means one
#: per core). Results never depend on the thread count.
MAX_THREADS: int = _native.MAX_THREADS


def presets() -> list:
    """The preset scenario names (the paper's protocols)."""
    return list(_native.presets())


def methods() -> list:
    """The named methods (generated from the registry; any
    ``ESTIMATOR+CONTROLLER`` pair such as ``oracle+sui-t-pi`` is accepted too):

    {METHODS}"""
    return list(_native.methods())


def _method_needs_weights(method: str) -> bool:
    """Checks a method name against the registry; True if it needs weights."""
    return _native.method_info(method)[1]


def fields() -> Dict[str, Tuple[int, str]]:
    """The recorded per-step fields: ``name -> (width, description)``."""
    return dict(FIELDS)


def _is_path(source: str) -> bool:
    lower = source.lower()
    return lower.endswith((".toml", ".json")) or os.sep in source or os.path.isfile(source)


def _non_finite(value: Any, path: str = "") -> Optional[Tuple[str, float]]:
    """The first float in nested dicts and lists that is NaN or infinite,
    with its dotted path (``target.radius.uniform[1]``)."""
    if isinstance(value, (float, np.floating)):
        return None if np.isfinite(value) else (path, float(value))
    if isinstance(value, Mapping):
        for k, v in value.items():
            found = _non_finite(v, f"{path}.{k}" if path else str(k))
            if found:
                return found
    elif isinstance(value, (list, tuple)):
        for i, v in enumerate(value):
            found = _non_finite(v, f"{path}[{i}]")
            if found:
                return found
    return None


def _to_json(value: Mapping[str, Any], what: str) -> str:
    """``value`` as JSON; a clear error for what JSON cannot hold."""
    found = _non_finite(value)
    if found:
        path, v = found
        raise ValueError(f"{what}: `{path}` must be a finite number, found {v}")
    try:
        return json.dumps(dict(value), allow_nan=False)
    except TypeError as e:
        raise TypeError(f"{what} must hold JSON-like values: {e}") from None


def _resolve(source: ScenarioSource, overrides: Mapping[str, Any]) -> str:
    """The full scenario as a JSON document (string)."""
    over = _to_json(overrides, "scenario overrides (the keyword arguments)")
    if isinstance(source, Mapping):
        doc = _to_json(source, "scenario dict")
        return _native.resolve_scenario(doc, "document", over)
    if isinstance(source, os.PathLike):
        source = os.fspath(source)
    if not isinstance(source, str):
        raise TypeError(
            "scenario must be a preset name, a path to a .toml/.json file or a dict, "
            f"not {type(source).__name__}"
        )
    kind = "path" if _is_path(source) else "preset"
    if kind == "path":
        _regular_file(source, "scenario file")
    return _native.resolve_scenario(source, kind, over)


def scenario(source: ScenarioSource = "nonholonomic", **overrides: Any) -> Dict[str, Any]:
    """The full scenario, every field spelled out, as a dict.

    ``source`` is a preset name (see :func:`presets`), a path to a TOML or
    JSON scenario file, or a dict in the same format; a file or dict must
    name its ``base`` preset (``{"base": "circle", "trials": 5}``). Keyword
    arguments override fields, nested as in the file:
    ``scenario("circle", trials=5, target={"omega": 0.3})``. Raises
    ``ValueError`` naming the field for an unknown, non-finite or
    out-of-range value. The dict returned has no ``base``: to pass it back
    as a source, add one (``{"base": "circle", **s}``).
    """
    return json.loads(_resolve(source, overrides))


def _count(name: str, value: Any, minimum: int = 0) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise TypeError(f"{name} must be an int, not {type(value).__name__}")
    if value < minimum:
        raise ValueError(f"{name} must be >= {minimum}, got {value}")
    return int(value)


def _threads(threads: Any) -> int:
    """``threads=``: 0 or None (one per core) up to :data:`MAX_THREADS`."""
    if threads is None:
        return 0
    threads = _count("threads", threads, 0)
    if threads > _native.MAX_THREADS:
        raise ValueError(
            f"threads = {threads} is over the limit of {_native.MAX_THREADS} worker threads "
            "(0 means one per core; results never depend on the thread count)"
        )
    return threads


def _max_bytes(max_bytes: Any) -> int:
    """``max_bytes=``: the call's output limit; None is :data:`MAX_BYTES`."""
    if max_bytes is None:
        return _count("bn_sim.MAX_BYTES", MAX_BYTES, 0)
    return _count("max_bytes", max_bytes, 0)


def _regular_file(path: str, what: str) -> str:
    """``path`` if it names a regular file (after symlinks); else
    ``ValueError`` saying what it names instead, in bn-sim's words (whose
    reader refuses the same files)."""
    try:
        mode = os.stat(path).st_mode
    except FileNotFoundError:
        raise ValueError(f"{what} `{path}` does not exist") from None
    except OSError as e:
        raise ValueError(f"cannot open {what} `{path}`: {e.strerror or e}") from None
    if stat.S_ISREG(mode):
        return path
    kinds = [
        (stat.S_ISDIR, "a directory"),
        (stat.S_ISFIFO, "a FIFO (named pipe)"),
        (stat.S_ISCHR, "a character device"),
        (stat.S_ISBLK, "a block device"),
        (stat.S_ISSOCK, "a socket"),
    ]
    kind = next((name for test, name in kinds if test(mode)), "not a regular file")
    raise ValueError(f"{what} `{path}` is {kind}, not a regular file")


def generate(
    scenario: ScenarioSource = "nonholonomic",
    method: str = "deghat",
    *,
    trials: Optional[int] = None,
    steps: Optional[int] = None,
    seed: Optional[int] = None,
    indices: Optional[Iterable[int]] = None,
    weights: Optional[Union[str, "os.PathLike[str]"]] = None,
    truth_probability: Optional[float] = None,
    threads: Optional[int] = 0,
    max_bytes: Optional[int] = None,
    **overrides: Any,
) -> Trials:
    """Runs closed-loop trials and returns every step as NumPy arrays.

    Parameters
    ----------
    scenario:
        A preset name, a TOML/JSON scenario file, or a scenario dict; the
        same format as ``bn-cli eval``. Extra keyword arguments override its
        fields (``target={"omega": 0.3}``, ``noise={"input_std": 0.1}``).
    method:
        A method name (see :func:`methods`) or ``ESTIMATOR+CONTROLLER``;
        those with the LSTM need ``weights``.
    trials, steps, seed:
        Override the scenario's trial count, trial length and seed.
    indices:
        Which trials to run (each in ``0 .. trials``); default all. Trial ``i``
        is the same whichever call runs it.
    weights:
        LSTM weights in the project's safetensors format (method ``lstm``).
    truth_probability:
        The training schedule's mixing: at each step the controller acts on
        the ground truth with this probability and on the estimate otherwise.
        Errors are always the estimator's. ``None``: no mixing.
    threads:
        Worker threads (0 or None = one per core; at most
        :data:`MAX_THREADS`). Results never depend on it.
    max_bytes:
        The largest output allowed, in bytes (default :data:`MAX_BYTES`,
        4 GiB): ``trials × steps × 100 + trials × 17``. A larger request
        raises ``ValueError`` stating both sizes, before anything runs.

    Trials run in chunks of about a quarter of a second; Ctrl-C between
    chunks raises ``KeyboardInterrupt`` (a single trial is not cut short).

    Returns
    -------
    dict
        float32 arrays ``[trials, steps, width]`` for every field of
        :data:`FIELDS` (``[trials, steps]`` for width-1 fields); ``lost``
        (bool ``[trials]``); ``lost_at_step`` (int64, -1 if never);
        ``indices`` (int64 ``[trials]``). A team scenario (``team={"agents":
        N}``, N ≥ 2) adds an agent axis after the steps:
        ``[trials, steps, N, width]`` (``[trials, steps, N]``); ``lost`` is
        then any agent's loss, and the target fields repeat per agent.
    """
    doc, chosen, path, truth_probability, threads, max_bytes = _prepare(
        "generate", scenario, method, trials, steps, seed, indices, weights, truth_probability,
        threads, max_bytes, overrides,
    )
    arrays, lost, lost_at = _native.generate(
        doc, method, chosen, path, truth_probability, threads, max_bytes
    )
    out: Trials = {name: a for (name, *_), a in zip(_native.fields(), arrays)}
    return _with_trials(out, lost, lost_at, chosen)


def summarize(
    scenario: ScenarioSource = "nonholonomic",
    method: str = "deghat",
    *,
    trials: Optional[int] = None,
    steps: Optional[int] = None,
    seed: Optional[int] = None,
    indices: Optional[Iterable[int]] = None,
    weights: Optional[Union[str, "os.PathLike[str]"]] = None,
    truth_probability: Optional[float] = None,
    threads: Optional[int] = 0,
    max_bytes: Optional[int] = None,
    **overrides: Any,
) -> Dict[str, np.ndarray]:
    """Runs closed-loop trials like :func:`generate` but returns only each
    trial's summary, as ``bn-cli eval`` reports it: float64 ``[trials]``
    arrays ``control_whole``, ``control_last``, ``estimation_whole``,
    ``estimation_last`` (means over the whole trial and over the scenario's
    last ``metric.last_steps`` steps), ``mean_target_speed``; ``lost``,
    ``lost_at_step`` and ``indices``. Much faster than recording every step.

    A scenario with several targets, missed detections or clutter adds
    ``gospa``, ``gospa_localisation``, ``missed_targets``, ``false_tracks``
    (means per step after ``[targets] settle_s``), ``identity_switches`` and
    ``wrong_target_steps`` (docs/targets.md); one with ``[standoff]`` adds
    ``range_rms``, ``sector_kept``, ``angle_rms_deg``, ``sector_violations``
    and ``band_violations`` (docs/standoff.md). The arguments are
    :func:`generate`'s; the output is ``trials × 57`` bytes, plus 8 per
    added column and trial."""
    doc, chosen, path, truth_probability, threads, max_bytes = _prepare(
        "summarize", scenario, method, trials, steps, seed, indices, weights, truth_probability,
        threads, max_bytes, overrides,
    )
    columns, lost, lost_at, extra = _native.summarize(
        doc, method, chosen, path, truth_probability, threads, max_bytes
    )
    names = ("control_whole", "control_last", "estimation_whole", "estimation_last", "mean_target_speed")
    out = dict(zip(names, columns))
    out.update(extra)
    return _with_trials(out, lost, lost_at, chosen)


def _with_trials(out, lost, lost_at, chosen):
    """Adds the per-trial ``lost``, ``lost_at_step`` and ``indices`` arrays."""
    out["lost"] = lost
    out["lost_at_step"] = lost_at
    out["indices"] = np.asarray(chosen, dtype=np.int64)
    return out


def _prepare(
    kind, scenario, method, trials, steps, seed, indices, weights, truth_probability, threads,
    max_bytes, overrides,
):
    """Checks :func:`generate`'s arguments; returns what the native calls take."""
    if not isinstance(method, str):
        raise TypeError(f"method must be a str, not {type(method).__name__}")
    needs_weights = _method_needs_weights(method)
    over = dict(overrides)
    if trials is not None:
        over["trials"] = _count("trials", trials, 1)
    if steps is not None:
        over["steps"] = _count("steps", steps, 1)
    if seed is not None:
        over["seed"] = _count("seed", seed, 0)
    threads = _threads(threads)
    max_bytes = _max_bytes(max_bytes)
    doc = _resolve(scenario, over)
    resolved = json.loads(doc)
    n = resolved["trials"]
    # A team records one row per agent and step.
    rows = resolved["steps"] * resolved.get("team", {}).get("agents", 1)
    if indices is None:
        # The size first: a list of 10**8 indices is itself gigabytes.
        _native.check_output(kind, n, rows, max_bytes)
        chosen = list(range(n))
    else:
        if isinstance(indices, (str, bytes)):
            raise TypeError("indices must be an iterable of ints")
        chosen = [_count("indices[]", i, 0) for i in indices]
        bad = [i for i in chosen if i >= n]
        if bad:
            raise ValueError(f"trial index {bad[0]} is not below trials = {n}")
        _native.check_output(kind, len(chosen), rows, max_bytes)
    if truth_probability is not None:
        if isinstance(truth_probability, bool) or not isinstance(
            truth_probability, (int, float, np.floating)
        ):
            raise TypeError("truth_probability must be a float")
        truth_probability = float(truth_probability)
        if not 0.0 <= truth_probability <= 1.0:
            raise ValueError(f"truth_probability must lie in [0, 1], got {truth_probability}")
    if needs_weights and weights is None:
        raise ValueError(f"method `{method}` needs weights=PATH (the project's safetensors format)")
    return doc, chosen, _weights_path(weights), truth_probability, threads, max_bytes


def _weights_path(weights: Any) -> Optional[str]:
    if weights is None:
        return None
    if isinstance(weights, os.PathLike):
        weights = os.fspath(weights)
    if not isinstance(weights, str):
        raise TypeError(f"weights must be a path, not {type(weights).__name__}")
    return _regular_file(weights, "weights file")


def _one_trial(methods, weights, scenario, trial, steps, seed, max_bytes, overrides):
    """Checks the arguments of a call that runs one trial of ``methods``
    (:func:`record_mcap`, :func:`record_scans`); returns the scenario
    document, the trial index and the size limit."""
    for m in methods:
        if not isinstance(m, str):
            raise TypeError(f"method must be a str, not {type(m).__name__}")
        if _method_needs_weights(m) and weights is None:
            raise ValueError(f"method `{m}` needs weights=PATH")
    over = dict(overrides)
    if steps is not None:
        over["steps"] = _count("steps", steps, 1)
    if seed is not None:
        over["seed"] = _count("seed", seed, 0)
    trial = _count("trial", trial, 0)
    max_bytes = _max_bytes(max_bytes)
    doc = _resolve(scenario, over)
    n = json.loads(doc)["trials"]
    if trial >= n:
        raise ValueError(f"trial {trial} is not below trials = {n}")
    return doc, trial, max_bytes


def record_mcap(
    path: Union[str, "os.PathLike[str]"],
    scenario: ScenarioSource = "nonholonomic",
    methods: Sequence[str] = ("deghat", "sui", "oracle"),
    *,
    trial: int = 0,
    steps: Optional[int] = None,
    seed: Optional[int] = None,
    weights: Optional[Union[str, "os.PathLike[str]"]] = None,
    max_bytes: Optional[int] = None,
    **overrides: Any,
) -> Dict[str, int]:
    """Records trial ``trial`` of the scenario once per method as an MCAP file
    that Foxglove opens natively (``/scene``: ``foxglove.SceneUpdate``,
    protobuf, with the Foxglove SDK's schema; ``/errors/<method>``: per-step
    errors; ``/observations/<method>``; ``/truth``: JSON), in simulated time
    after the epoch 2000-01-01T00:00:00Z (step k at that epoch + k·dt). The
    same recording as ``bn-cli simulate``. Returns messages per topic.

    The recorded steps are held in memory while the file is written
    (``methods × steps × 240`` bytes); ``max_bytes`` (default
    :data:`MAX_BYTES`) limits that as in :func:`generate`. Ctrl-C is noticed
    between methods."""
    if isinstance(methods, str):
        methods = [methods]
    names = list(methods)
    doc, trial, max_bytes = _one_trial(
        names, weights, scenario, trial, steps, seed, max_bytes, overrides
    )
    if isinstance(path, os.PathLike):
        path = os.fspath(path)
    if not isinstance(path, str):
        raise TypeError(f"path must be a path, not {type(path).__name__}")
    return dict(
        _native.record_mcap(doc, ",".join(names), trial, path, _weights_path(weights), max_bytes)
    )


def weights_config(weights: Union[str, "os.PathLike[str]"]) -> Dict[str, Any]:
    """The encoding stored in a weights file: hidden size, window length,
    frame, normalisation, the gains and ``dt`` it was trained for, and
    ``partial_windows`` (``"hold"``: no estimate until the window is full, as
    in the paper; ``"zero-pad"``: estimates from the first step on)."""
    path = _weights_path(weights)
    assert path is not None
    return json.loads(_native.weights_config(path))


def windows(
    data: Trials,
    horizon: int = 60,
    *,
    first_step: int = 60,
    stride: int = 1,
    frame: str = "latest-bearing",
    normalization: str = "gains",
    k_t: float = 60.0,
    d_star: float = 10.0,
    weights: Optional[Union[str, "os.PathLike[str]"]] = None,
    max_bytes: Optional[int] = None,
) -> Tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Cuts LSTM training windows from :func:`generate`'s output.

    One window per trial and step ``k >= first_step`` (and ``k >= horizon - 1``)
    with ``(k - first_step) % stride == 0``, encoded as the model sees it:
    rotated into the latest-bearing frame (or not, ``frame="world"``) and
    normalised (``"gains"``: ``v_A / k_t`` in, ``d / d_star`` and ``v_T / 10``
    out; or ``"identity"``), exactly as ``bn-cli train`` collects. With
    ``weights`` the encoding is that file's.

    Returns ``(X [N, horizon, 4], Y [N, 4], trial [N], step [N])``: float32
    inputs and targets, the trial *index* and the step of each window.
    Raises ``ValueError`` when no window fits: a ``horizon`` longer than the
    trials' steps, or ``first_step`` at or past their end; and when the
    output (``N × (16 × horizon + 32)`` bytes; ``stride=1`` makes it about
    ``horizon / 6`` times the input) is over ``max_bytes`` (default
    :data:`MAX_BYTES`).
    """
    horizon = _count("horizon", horizon, 1)
    max_bytes = _max_bytes(max_bytes)
    first_step = _count("first_step", first_step, 0)
    stride = _count("stride", stride, 1)
    if not isinstance(data, Mapping):
        raise TypeError("data must be the dict that generate() returns")
    need = ("observation", "agent_position", "relative_position", "target_velocity")
    missing = [k for k in need if k not in data]
    if missing:
        raise ValueError(f"data lacks {', '.join(missing)}: pass what generate() returns")
    arrays = [np.ascontiguousarray(data[k], dtype=np.float32) for k in need]
    for k, a in zip(need, arrays):
        if a.ndim != 3:
            raise ValueError(f"data[{k!r}] must be [trials, steps, width], got shape {a.shape}")
    x, y, position, step = _native.windows(
        *arrays,
        horizon,
        first_step,
        stride,
        frame,
        normalization,
        float(k_t),
        float(d_star),
        _weights_path(weights),
        max_bytes,
    )
    indices = np.asarray(data.get("indices", np.arange(arrays[0].shape[0])), dtype=np.int64)
    return x, y, indices[position], step


def lstm_forward(weights: Union[str, "os.PathLike[str]"], inputs: np.ndarray) -> np.ndarray:
    """The raw network of a weights file on encoded windows ``[N, l, 4]``
    (float32), as the Rust loader (and the firmware) computes it: ``[N, 4]``."""
    path = _weights_path(weights)
    a = np.ascontiguousarray(inputs, dtype=np.float32)
    if a.ndim != 3 or a.shape[2] != 4:
        raise ValueError(f"inputs must be [N, l, 4], got shape {a.shape}")
    return _native.lstm_forward(path, a)


def _per_trial(name: str, a: Any, *, angles_ok: bool) -> np.ndarray:
    """``[N, T, 2]`` float32 from ``[T, 2]`` / ``[N, T, 2]`` (or bearing
    angles ``[T]`` / ``[N, T]`` in radians when ``angles_ok``)."""
    arr = np.asarray(a, dtype=np.float64)
    if angles_ok and arr.ndim in (1, 2) and (arr.ndim == 1 or arr.shape[-1] != 2):
        arr = np.stack([np.cos(arr), np.sin(arr)], axis=-1)
    if arr.ndim == 2 and arr.shape[-1] == 2:
        arr = arr[None]
    if arr.ndim != 3 or arr.shape[-1] != 2:
        raise ValueError(f"{name} must be [T, 2] or [N, T, 2], got shape {arr.shape}")
    return np.ascontiguousarray(arr, dtype=np.float32)


def record_scans(
    scenario: ScenarioSource,
    method: str = "gnn-ekf",
    *,
    trial: int = 0,
    steps: Optional[int] = None,
    seed: Optional[int] = None,
    weights: Optional[Union[str, "os.PathLike[str]"]] = None,
    max_bytes: Optional[int] = None,
    **overrides: Any,
) -> Dict[str, Any]:
    """Runs trial ``trial`` of a scenario with scans (several targets,
    missed detections or clutter: see ``docs/targets.md``) closed loop with
    ``method``, and returns it scan by scan: what a reference tracker needs
    to run on identical scans, and what a plot of the tracks needs.

    With ``S`` steps, ``N`` agents, ``M`` targets, ``B`` = 24 bearings and
    ``K`` = 16 tracks per row (padding ``NaN``, origin ``-2``, track id
    ``-1``):

    - ``agent_position`` float32 ``[S, N, 2]``: where each scan was taken;
    - ``scan_bearing`` float32 ``[S, N, B, 2]``: the unit bearings, in the
      (shuffled) order the tracker got them; ``scan_count`` uint8 ``[S, N]``;
    - ``scan_origin`` int8 ``[S, N, B]``: each bearing's hidden origin, the
      target's index or ``-1`` for clutter;
    - ``target_position`` float64 ``[S, M, 2]``: the truth, target 0 first;
    - ``track_id`` int64 ``[S, N, K]``, ``track_position`` and
      ``track_velocity`` float64 ``[S, N, K, 2]``, ``track_covariance``
      float64 ``[S, N, K, 2, 2]``, ``track_designated`` bool ``[S, N, K]``:
      the confirmed tracks agent ``a``'s estimator reported after step
      ``k`` (for ``central:``, every agent reports the one tracker's);
    - ``summary``: the trial's summary, as ``eval`` reports it (a dict).

    A scenario without scans is refused with ``ValueError`` naming
    ``[targets]`` and ``[sensor]``."""
    doc, trial, max_bytes = _one_trial(
        [method], weights, scenario, trial, steps, seed, max_bytes, overrides
    )
    arrays, summary = _native.record_scans(doc, method, trial, _weights_path(weights), max_bytes)
    out: Dict[str, Any] = dict(arrays)
    out["summary"] = json.loads(summary)
    return out


def replay(
    estimator: str,
    bearing: Any,
    agent_velocity: Any,
    agent_position: Any,
    *,
    params: Optional[Mapping[str, Any]] = None,
    scenario: ScenarioSource = "nonholonomic",
    seed: Optional[int] = None,
    weights: Any = None,
    threads: Optional[int] = 0,
    max_bytes: Optional[int] = None,
    **overrides: Any,
) -> Dict[str, np.ndarray]:
    """Runs ``estimator`` open loop on recorded observations: a flight log,
    or arrays from :func:`generate`.

    ``bearing`` is the unit vector agent -> target, ``[T, 2]`` or
    ``[N, T, 2]`` (or the bearing angle in radians, ``[T]`` or ``[N, T]``);
    a non-finite bearing means no measurement that step. ``agent_velocity``
    is the velocity applied over the previous step (zero at the first),
    ``agent_position`` the agent's position, both ``[T, 2]`` or
    ``[N, T, 2]`` in the same world frame.

    ``estimator`` is a registry name (``ekf``, ``mp-ekf``, ``ukf``, ``pf``,
    ``plkf``, ``bc-plkf``, ``imm``, ``nh-ekf``, ``deghat``, ``sui``, ``lstm``);
    ``params`` its parameter table (as ``[estimators.NAME]`` in a scenario
    file). The scenario supplies ``dt``, the prior ``p_hat_T(0)``
    (``initial.estimate_position``) and the seed (trial ``i`` of the batch
    draws from ``(seed, i)``); keyword overrides apply to it as in
    :func:`scenario`.

    Returns ``estimate [N, T, 4]`` (``d_hat_x, d_hat_y, v_hat_x, v_hat_y``:
    the agent-to-target vector and the target velocity),
    ``covariance [N, T, 4, 4]`` (NaN for estimators without one) and
    ``failed [N, T]`` (a step the estimator could not take; its row is NaN
    and the filter carries on from its last good state). The GIL is
    released and trials run in parallel, in chunks (Ctrl-C is noticed
    between them). The output is ``N × T × 81`` bytes, at most
    ``max_bytes`` (default :data:`MAX_BYTES`); ``threads`` as in
    :func:`generate`.

    >>> import numpy as np, bn_sim
    >>> d = bn_sim.generate("nonholonomic", method="ekf", trials=2, steps=100)
    >>> out = bn_sim.replay("ekf", d["observation"][..., :2],
    ...                     d["observation"][..., 2:], d["agent_position"])
    >>> bool(np.array_equal(out["estimate"][..., :2], d["estimate_relative"]))
    True
    """
    if not isinstance(estimator, str):
        raise TypeError(f"estimator must be a name, not {type(estimator).__name__}")
    over = dict(overrides)
    if seed is not None:
        over["seed"] = _count("seed", seed)
    if params is not None:
        if not isinstance(params, Mapping):
            raise TypeError(f"params must be a dict, not {type(params).__name__}")
        over["estimators"] = {estimator: dict(params)}
    doc = _resolve(scenario, over)
    b = _per_trial("bearing", bearing, angles_ok=True)
    v = _per_trial("agent_velocity", agent_velocity, angles_ok=False)
    p = _per_trial("agent_position", agent_position, angles_ok=False)
    if not (b.shape == v.shape == p.shape):
        raise ValueError(
            "bearing, agent_velocity and agent_position must describe the same "
            f"trials and steps, got {b.shape[:2]}, {v.shape[:2]} and {p.shape[:2]}"
        )
    threads = _threads(threads)
    max_bytes = _max_bytes(max_bytes)
    est, cov, failed = _native.replay(
        doc, estimator, b, v, p, _weights_path(weights), threads, max_bytes
    )
    return {"estimate": est, "covariance": cov, "failed": failed}


if methods.__doc__:
    methods.__doc__ = methods.__doc__.replace(
        "{METHODS}", "\n    ".join(_native.describe_methods().splitlines())
    )
