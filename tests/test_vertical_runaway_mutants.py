"""Survivor tests of vertical.py's `_runaway_cut` / `_check` mutation run (audit 13,
docs/mutation.md)."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from scara_drake.vertical import _runaway_cut


def _loop(stroke=0.2, bound=0.01):
    return SimpleNamespace(plant_params=SimpleNamespace(z_stroke=stroke), error_bound_m=bound)


def _cut(z, e=None, **kw):
    z = np.array(z, dtype=float)
    e = np.zeros(z.size) if e is None else np.array(e, dtype=float)
    keep = _runaway_cut(_loop(**kw), z, e)
    assert keep.dtype == bool and keep.shape == z.shape
    return keep.tolist()


def test_a_record_inside_the_stroke_and_the_error_bound_is_kept_whole():
    """z on [0, stroke] (both ends included) and |e| up to the bound: no stop, nothing cut."""
    assert _cut([0.0, 0.1, 0.2, 0.2], [0.0, 0.01, -0.01, 0.0]) == [True] * 4


@pytest.mark.parametrize(("z", "keep"), [
    ([0.1, -1e-9, 0.05, 0.05], [True, True, False, False]),     # below the lower end
    ([0.1, 0.2 + 1e-9, 0.05, 0.05], [True, True, False, False]),  # above the upper end
])
def test_the_record_ends_at_its_first_stroke_end_sample(z, keep):
    assert _cut(z) == keep


def test_the_record_ends_at_its_first_error_beyond_the_bound():
    assert _cut([0.1] * 4, [0.0, 0.0, -0.0101, 0.0]) == [True, True, True, False]


@pytest.mark.parametrize(("z", "keep"), [
    ([0.1, 0.1, np.nan, 0.1], [True, True, False, False]),       # non-finite: cut before it
    ([0.1, 0.1, np.inf, 0.1], [True, True, False, False]),
    ([0.1, 0.1, -np.inf, 0.1], [True, True, False, False]),
])
def test_a_non_finite_sample_and_all_after_it_are_cut(z, keep):
    # the stop before it (the absurd -inf is itself below the stroke) is not kept: the
    # non-finite sample is no record
    assert _cut(z) == keep


def test_an_absurd_sample_beyond_a_stroke_end_by_more_than_the_stroke_is_cut():
    """Stroke 0.25 m (exact in binary): z = 0.5 m is 0.25 m beyond the upper end (a stroke
    end sample, kept as the first stop); 0.5 + 2^-20 m is more than the stroke beyond it,
    absurd: cut before it. The same below: -0.25 m kept, -0.25 - 2^-20 m cut."""
    s = 0.25
    d = 2.0 ** -20
    assert _cut([0.1, 0.5, 0.1], stroke=s) == [True, True, False]
    assert _cut([0.1, 0.5 + d, 0.1], stroke=s) == [True, False, False]
    assert _cut([0.1, -0.25, 0.1], stroke=s) == [True, True, False]
    assert _cut([0.1, -0.25 - d, 0.1], stroke=s) == [True, False, False]


def test_an_absurd_sample_after_the_first_stop_is_cut_with_the_rest():
    assert _cut([0.1, 0.21, 0.22, 1.0, np.nan]) == [True, True, False, False, False]


@pytest.mark.parametrize(("z", "e"), [([0.0, np.nan], [0.0, 0.0]), ([0.2, np.nan], [0.0, 0.0]),
                                      ([0.1, np.nan], [0.01, 0.0])])
def test_a_runaway_after_samples_on_the_stroke_ends_or_the_bound_names_no_earlier_stop(z, e):
    """z exactly 0 or exactly the 0.2 m stroke, or |e| exactly the 0.01 m bound, is inside the
    safe range: the runaway (NaN at t = 0.1 s) is named without an earlier stop."""
    from scara_drake.vertical import _check
    st = _check(_loop(), np.array([0.0, 0.1]), np.array(z), np.array(e), 0)
    assert st.reason == "diverged" and st.time == 0.1
    assert "left the safe range first" not in st.message
    assert st.message.startswith("the loop diverged: vertical ran away; z = nan m")
