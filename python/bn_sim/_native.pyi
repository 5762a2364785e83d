"""Type stubs of the native module ``bn_sim._native`` (Rust, pyo3).

Use the wrappers in :mod:`bn_sim`; these are the raw functions they call.
"""

from typing import Any, Dict, List, Optional, Tuple

import numpy as np
import numpy.typing as npt

ROW_WIDTH: int
#: The output limit (bytes) of a call without ``max_bytes``: 4 GiB.
DEFAULT_MAX_BYTES: int
#: The most worker threads a call takes: 1024.
MAX_THREADS: int
__version__: str

def resolve_scenario(source: str, kind: str, overrides: str) -> str:
    """Resolves a preset, a file or a JSON document, with JSON overrides, to the full scenario (JSON)."""

def generate(
    scenario: str,
    method: str,
    indices: List[int],
    weights: Optional[str] = None,
    truth_probability: Optional[float] = None,
    threads: int = 0,
    max_bytes: Optional[int] = None,
) -> Tuple[
    List[npt.NDArray[np.float32]], npt.NDArray[np.bool_], npt.NDArray[np.int64]
]:
    """Runs trials `indices`; returns one float32 array per field (fields() order), lost, lost_at_step."""

def summarize(
    scenario: str,
    method: str,
    indices: List[int],
    weights: Optional[str] = None,
    truth_probability: Optional[float] = None,
    threads: int = 0,
    max_bytes: Optional[int] = None,
) -> Tuple[
    List[npt.NDArray[np.float64]],
    npt.NDArray[np.bool_],
    npt.NDArray[np.int64],
    List[Tuple[str, npt.NDArray[np.float64]]],
]:
    """Per-trial summaries only: [control_whole, control_last, estimation_whole, estimation_last, mean_target_speed], lost, lost_at_step, and the scenario's own columns by name (several targets, stand-off)."""

def record_mcap(
    scenario: str,
    methods: str,
    index: int,
    path: str,
    weights: Optional[str] = None,
    max_bytes: Optional[int] = None,
) -> Dict[str, int]:
    """Records one trial per method as an MCAP file for Foxglove; returns messages per topic."""

def record_scans(
    scenario: str,
    method: str,
    index: int,
    weights: Optional[str] = None,
    max_bytes: Optional[int] = None,
) -> Tuple[Dict[str, npt.NDArray[Any]], str]:
    """One trial of a scenario with scans, scan by scan: the arrays by name, and the summary as JSON."""

def fields() -> List[Tuple[str, int, int, str]]:
    """The recorded fields: (name, offset, width, doc)."""

def presets() -> List[str]:
    """The preset scenario names."""

def methods() -> List[str]:
    """The named methods of the registry."""

def describe_methods() -> str:
    """Every method, estimator and controller, one line each."""

def method_info(name: str) -> Tuple[str, bool]:
    """``(name, needs_weights)`` of a method; ``ValueError`` if unknown."""

def weights_config(path: str) -> str:
    """The encoding stored in a weights file (JSON)."""

def windows(
    observation: npt.NDArray[np.float32],
    agent_position: npt.NDArray[np.float32],
    relative_position: npt.NDArray[np.float32],
    target_velocity: npt.NDArray[np.float32],
    horizon: int,
    first_step: int,
    stride: int,
    frame: str,
    normalization: str,
    k_t: float,
    d_star: float,
    weights: Optional[str] = None,
    max_bytes: Optional[int] = None,
) -> Tuple[
    npt.NDArray[np.float32],
    npt.NDArray[np.float32],
    npt.NDArray[np.int64],
    npt.NDArray[np.int64],
]:
    """Cuts encoded training windows: X [N, l, 4], Y [N, 4], trial position [N], step [N]."""

def lstm_forward(weights: str, inputs: npt.NDArray[np.float32]) -> npt.NDArray[np.float32]:
    """The raw network forward of a weights file: [N, l, 4] -> [N, 4]."""

def replay(
    scenario: str,
    estimator: str,
    bearing: npt.NDArray[np.float32],
    agent_velocity: npt.NDArray[np.float32],
    agent_position: npt.NDArray[np.float32],
    weights: Optional[str] = None,
    threads: int = 0,
    max_bytes: Optional[int] = None,
) -> Tuple[npt.NDArray[np.float32], npt.NDArray[np.float32], npt.NDArray[np.bool_]]:
    """Runs an estimator open loop on [N, T, 2] arrays: estimates [N, T, 4], covariances [N, T, 4, 4], failed [N, T]."""

def check_output(kind: str, count: int, steps: int, max_bytes: Optional[int] = None) -> int:
    """The output bytes of a ``generate``/``summarize`` call (``count`` trials of ``steps`` steps) or of ``record_mcap`` (``count`` methods); ``ValueError`` stating the size and the limit when over ``max_bytes`` (default ``DEFAULT_MAX_BYTES``)."""
