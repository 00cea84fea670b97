"""Tests for the surviving mutants of scara_drake/validators.py (issue 26, docs/mutation.md).

They live apart from the module's main test files so that mutmut re-tests only the
survivors when tests are added here: editing a test file resets every verdict of the
functions its tests cover (a full re-run of the module).
"""

from __future__ import annotations

import numpy as np
import pytest

from scara_drake.validators import as_q_batch


def test_a_float_stack_is_returned_without_a_copy():
    """A float64 stack (..., n) is checked in place: the caller's array comes back."""
    stack = np.arange(12.0).reshape(4, 3)
    assert as_q_batch(stack) is stack


def test_lists_and_integer_vectors_become_float_joint_vectors():
    """A plain list or an int array of n values is one joint vector, as floats."""
    out = as_q_batch([1, 2, 3])
    assert out.dtype == np.float64 and out.tolist() == [1.0, 2.0, 3.0]
    out = as_q_batch(np.array([1, 2], dtype=np.int64), "qd", n=2)
    assert out.dtype == np.float64 and out.tolist() == [1.0, 2.0]


def test_the_default_name_is_q_and_stacks_are_checked_for_finiteness():
    with pytest.raises(ValueError, match=r"^q must have shape \(\.\.\., 3\), got \(4,\)"):
        as_q_batch(np.zeros(4))
    bad = np.zeros((2, 3))
    bad[1, 2] = np.nan
    with pytest.raises(ValueError, match=r"^qd must be finite, got \[\[0.0, 0.0, 0.0\], "
                                         r"\[0.0, 0.0, nan\]\]"):
        as_q_batch(bad, "qd")


def test_object_arrays_of_the_wrong_size_are_refused():
    """AutoDiff/symbolic arrays are checked for their shape: 4 entries are not 3 joints."""
    with pytest.raises(ValueError, match=r"^tau must have shape \(\.\.\., 3\), got \(4,\)"):
        as_q_batch(np.array([object()] * 4), "tau")
    with pytest.raises(ValueError, match=r"^q must have shape \(\.\.\., 3\), got \(\)"):
        as_q_batch(np.array(object()))
