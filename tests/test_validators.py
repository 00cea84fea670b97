"""Tests of scara_drake.validators: the joint-vector checks and the renamed keyword."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from scara_drake.analysis.loops import open_loop
from scara_drake.validators import as_q, as_q_batch, renamed_keyword


def test_as_q_returns_a_float_array_unchanged_and_names_bad_input():
    q = np.array([0.1, 0.2, 0.3])
    assert as_q(q) is q
    assert as_q([1, 2, 3]).dtype == float
    with pytest.raises(ValueError, match=r"^q_near must have shape \(3,\)"):
        as_q([1.0, 2.0], "q_near")
    with pytest.raises(ValueError, match=r"^q must be 3 real joint angles"):
        as_q(["a", 1, 2])
    with pytest.raises(ValueError, match=r"^q must be finite, got \[0.0, nan, 0.0\]"):
        as_q([0.0, np.nan, 0.0])


def test_as_q_batch_accepts_stacks_and_object_arrays():
    assert as_q_batch(np.zeros((5, 3)), "qd").shape == (5, 3)
    obj = np.array([object(), object(), object()])
    assert as_q_batch(obj) is not None
    with pytest.raises(ValueError, match=r"^tau must have shape \(\.\.\., 3\), got \(4,\)"):
        as_q_batch(np.zeros(4), "tau")
    with pytest.raises(ValueError, match="^qd must be finite"):
        as_q_batch(np.array([0.0, np.inf, 0.0]), "qd")


@renamed_keyword("structure", "outer_loop")
def _choose(q, *, outer_loop="pd", gains=None):
    return (q, outer_loop, gains)


def test_renamed_keyword_warns_and_still_works():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert _choose(1, outer_loop="pd_lowpass") == (1, "pd_lowpass", None)
    with pytest.warns(DeprecationWarning, match="structure= is deprecated, use outer_loop="):
        assert _choose(1, structure="observer_corrector", gains=2) == (1, "observer_corrector", 2)
    with pytest.raises(TypeError, match="both 'structure'"):
        _choose(1, structure="pd", outer_loop="pd")


def test_the_old_spelling_of_open_loop_gives_the_same_loop():
    f = np.array([5.0, 20.0])
    new = open_loop([np.pi] * 3, outer_loop="pd", flexible=False, freqs_hz=f)
    with pytest.warns(DeprecationWarning, match="open_loop"):
        old = open_loop([np.pi] * 3, structure="pd", flexible=False, freqs_hz=f)
    np.testing.assert_array_equal(old.L, new.L)
    assert old.outer_loop == new.outer_loop == "pd"
    with pytest.warns(DeprecationWarning, match="LoopAnalysis.structure"):
        assert new.structure == "pd"          # the old field name, a deprecated property
