"""Input checks shared by the whole package (layer 0): joint vectors and renamed keywords.

Every check raises a ``ValueError`` naming the offending argument and value (the project's
rule for bad input). :func:`as_q` is the one check of a joint vector ``q = [shoulder,
elbow, wrist]`` [rad] (or any other 3-vector of the joints: ``qd``, ``tau``, ...);
:func:`as_q_batch` its form for stacks ``(..., 3)`` and for AutoDiff/symbolic arrays (the
dynamics of eqs. 2.1-2.7). :func:`renamed_keyword` keeps an old keyword spelling working
with a ``DeprecationWarning`` (``structure=`` -> ``outer_loop=``).
"""

from __future__ import annotations

import decimal
import functools
import math
import numbers
import warnings
from collections.abc import Callable
from typing import Any, TypeVar

import numpy as np

__all__ = ["as_float_array", "as_q", "as_q_batch", "number_or_nan", "renamed_keyword"]

_F = TypeVar("_F", bound=Callable[..., Any])
_JOINTS = ("shoulder", "elbow", "wrist")


def as_q(q: Any, name: str = "q", limit: float | None = None) -> np.ndarray:
    """``q`` as a finite float array of shape (3,) (shoulder, elbow, wrist).

    With ``limit`` [rad] a configuration: every |q_j| <= limit (the +/-320 deg stoppers,
    section 2.1, ``ScaraParameters.q_limit``). A float64 array of that shape is returned as
    it is (no copy).
    """
    try:
        arr = np.asarray(q, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be 3 real joint angles [rad], got {q!r}") from None
    if arr.shape != (3,):
        raise ValueError(f"{name} must have shape (3,) (shoulder, elbow, wrist), got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite, got {arr.tolist()}")
    if limit is not None:
        beyond = np.flatnonzero(np.abs(arr) > limit + 1e-9)
        if beyond.size:
            j = int(beyond[0])
            raise ValueError(f"{name} = {arr.tolist()} rad: the {_JOINTS[j]} at "
                             f"{math.degrees(arr[j]):.0f} deg lies beyond the "
                             f"+/-{math.degrees(limit):.0f} deg stoppers (section 2.1)")
    return arr


def number_or_nan(value: Any) -> float:
    """``value`` as a float, NaN for what is no number -- a bool, a string or bytes included
    (``float("1e-3")`` would take it: a period read from a text field then worked in one
    builder and failed in the next). The caller refuses the NaN naming its argument, as
    :func:`scara_drake.systems.hardware.check_period` does (the LTI core at layer 0, below
    ``systems``, converts with this)."""
    if isinstance(value, bool | np.bool_ | str | bytes):
        return math.nan
    try:
        return float(value)
    except (TypeError, ValueError):
        return math.nan


def is_real_scalar(value: Any) -> bool:
    """Whether ``value`` is one real number: a Python or numpy integer or float, a Fraction
    or a Decimal, or a 0-d integer / float array (what numpy reductions return); not a
    bool, text, a sequence or an array of one entry."""
    if isinstance(value, bool | np.bool_ | str | bytes):
        return False
    if isinstance(value, np.ndarray):
        return value.ndim == 0 and value.dtype.kind in ("i", "u", "f")
    return isinstance(value, numbers.Real | decimal.Decimal)   # a Decimal is no numbers.Real


def as_float_array(x: Any, name: str) -> np.ndarray:
    """``x`` as a float array, or a ``ValueError`` naming ``name`` and its first entry
    that is not a real number (numpy's own "could not convert string to float" names
    neither)."""
    try:
        return np.asarray(x, dtype=float)
    except (TypeError, ValueError):
        pass
    try:
        items = list(x)
    except TypeError:
        raise ValueError(f"{name} must be real numbers, got {x!r}") from None
    for k, item in enumerate(items):
        try:
            np.asarray(item, dtype=float)
        except (TypeError, ValueError):
            raise ValueError(f"{name}[{k}] must be a real number, got {item!r}") from None
    raise ValueError(f"{name} must be an array of real numbers (ragged?), got {x!r}")


def as_q_batch(x: Any, name: str = "q", n: int = 3) -> np.ndarray:
    """``x`` as an array of shape ``(..., n)``: float and finite, or an object array.

    Object arrays (AutoDiffXd, symbolic) are checked for their shape only. A float64 array
    of shape ``(n,)`` takes a cheap path (one state of a controller step); any float64
    array of the right shape is returned as it is (no copy).
    """
    if type(x) is np.ndarray and x.dtype == np.float64 and x.shape == (n,):
        # the common case of a controller step: one float state, checked cheaply
        if all(map(math.isfinite, x.tolist())):
            return x
        raise ValueError(f"{name} must be finite, got {x.tolist()}")
    arr = np.asarray(x)
    if arr.dtype != object:
        arr = arr.astype(float, copy=False)
        if arr.ndim == 0 or arr.shape[-1] != n:
            raise ValueError(f"{name} must have shape (..., {n}), got {arr.shape}")
        if not np.all(np.isfinite(arr)):
            raise ValueError(f"{name} must be finite, got {arr.tolist()}")
    elif arr.ndim == 0 or arr.shape[-1] != n:
        raise ValueError(f"{name} must have shape (..., {n}), got {arr.shape}")
    return arr


def renamed_keyword(old: str, new: str) -> Callable[[_F], _F]:
    """Decorator: the keyword ``old`` still works as ``new``, with a ``DeprecationWarning``.

    Passing both is a ``TypeError`` (as for any keyword given twice). Positional calls and
    the new spelling are unaffected.
    """

    def decorate(fn: _F) -> _F:
        @functools.wraps(fn)
        def wrapper(*args: Any, **kwargs: Any) -> Any:
            if old in kwargs:
                if new in kwargs:
                    raise TypeError(f"{fn.__qualname__}() got both {old!r} (deprecated) "
                                    f"and {new!r}; pass {new}= only")
                warnings.warn(f"{fn.__qualname__}(): the keyword {old}= is deprecated, "
                              f"use {new}=", DeprecationWarning, stacklevel=2)
                kwargs[new] = kwargs.pop(old)
            return fn(*args, **kwargs)

        return wrapper  # type: ignore[return-value]

    return decorate


def per_joint(owner: str, label: str, value: Any, *,
              non_negative: str | None = None) -> tuple[float, float, float]:
    """Three finite numbers (shoulder, elbow, wrist) as a tuple of floats; ValueError
    naming ``owner.label`` otherwise. ``non_negative``: the reason a negative value is
    refused (None: any sign), put in the message."""
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        arr = None
    if arr is None or arr.shape != (3,):
        raise ValueError(f"{owner}.{label} must be 3 numbers (shoulder, elbow, wrist), got "
                         f"{value!r}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{owner}.{label} must be finite, got {value!r}")
    if non_negative is not None and np.any(arr < 0):
        raise ValueError(f"{owner}.{label} must be non-negative ({non_negative}), got "
                         f"{value!r}")
    return tuple(float(x) for x in arr)
