"""Argument checks of the decoupling analysis (each a ValueError naming the argument)."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from ...lti.model import MAX_FREQ_HZ as MAX_FREQ_HZ
from ...lti.model import MAX_FREQS as MAX_FREQS
from ...lti.model import validate_freqs
from ...parameters import REVOLUTE_JOINTS, ScaraParameters
from ...validators import as_q, is_real_scalar


def _as_q(q: Any, params: ScaraParameters | None = None, name: str = "q") -> np.ndarray:
    """A configuration [rad]: 3 finite angles within the stoppers of ``params`` (nominal
    when None: +/-320 deg, section 2.1)."""
    limit = ScaraParameters.q_limit if params is None else params.q_limit
    return as_q(q, name, limit)


def _as_freqs(freqs: Any, name: str) -> np.ndarray:
    arr = np.atleast_1d(np.asarray(freqs, dtype=float)) if np.ndim(freqs) == 0 else freqs
    try:
        return validate_freqs(arr)
    except ValueError as err:
        raise ValueError(f"{name}: {err}") from None


def _as_error(error: Any, name: str = "error") -> float:
    """App. G's error level: a real scalar (numpy scalars and 0-d arrays too; not a bool,
    text such as "0.07" or a sequence) in [0, 1), else a ValueError naming it."""
    if not is_real_scalar(error):
        raise ValueError(f"{name} must be a real fraction (e.g. 0.07), got {error!r}")
    e = float(error)
    if not math.isfinite(e) or e < 0.0:
        raise ValueError(f"{name} must be finite and non-negative, got {error!r}")
    if e >= 1.0:
        raise ValueError(f"{name} must be < 1 (a -100 % mass is not a model), got {error!r}")
    return e


def _as_method(method: Any) -> str:
    if method not in ("batched", "drake"):
        raise ValueError(f"method must be 'batched' or 'drake', got {method!r}")
    return method


def _as_params(params: Any, name: str) -> ScaraParameters:
    if params is None:
        return ScaraParameters.nominal()
    if not isinstance(params, ScaraParameters):
        raise ValueError(f"{name} must be a ScaraParameters or None, got {type(params).__name__}")
    return params


def _as_input_joint(input_joint: Any) -> int | None:
    if input_joint is None:
        return None
    if isinstance(input_joint, str):
        if input_joint not in REVOLUTE_JOINTS:
            raise ValueError(f"input_joint must be one of {REVOLUTE_JOINTS} or 0/1/2, "
                             f"got {input_joint!r}")
        return REVOLUTE_JOINTS.index(input_joint)
    if isinstance(input_joint, bool) or not isinstance(input_joint, (int, np.integer)) \
            or not 0 <= int(input_joint) <= 2:
        raise ValueError(f"input_joint must be None, 0, 1, 2 or a joint name, got {input_joint!r}")
    return int(input_joint)

def _select_margin(per_input: np.ndarray, input_joint: int | None) -> np.ndarray:
    return per_input[..., input_joint] if input_joint is not None else per_input.min(axis=-1)


def _as_configs(qs: Any, params: ScaraParameters | None = None) -> np.ndarray:
    try:
        arr = np.asarray(qs, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"configurations must be an (n, 3) array of angles, got {qs!r}") \
            from None
    if arr.ndim != 2 or arr.shape[1] != 3:
        raise ValueError(f"configurations must have shape (n, 3), got {arr.shape}")
    if arr.shape[0] == 0:
        raise ValueError("configurations is empty")
    if not np.all(np.isfinite(arr)):
        raise ValueError("configurations must be finite")
    for k, q in enumerate(arr):
        _as_q(q, params, f"configurations[{k}]")
    return arr


def _as_grid(x: Any, name: str) -> np.ndarray:
    try:
        arr = np.atleast_1d(np.asarray(x, dtype=float))
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a 1-D array of angles [rad], got {x!r}") from None
    if arr.ndim != 1:
        raise ValueError(f"{name} must be 1-D, got shape {arr.shape}")
    if arr.size == 0:
        raise ValueError(f"{name} is empty")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite")
    return arr
