"""Review 28: outer_loop_controller's cache (5e63042) keyed gains=None by None, so the
controller of the report's defaults was the one built at the first call: after
``REPORT_GAINS["pd"]`` was replaced (a user's or a test's defaults), gains=None still gave
the old controller, where an uncached build reads the dict at each call. The defaults are
resolved before the cache is asked now. Also: the cached model is shared, so it must stay
read-only, and equal gains give the same object, different gains different ones."""

from __future__ import annotations

import numpy as np
import pytest

from scara_drake.analysis.loops import _outer_loop_controller, outer_loop_controller
from scara_drake.gains import REPORT_GAINS, OuterLoopGains


def test_gains_none_follow_the_report_defaults_at_each_call(monkeypatch):
    before = outer_loop_controller("pd", None, 1e-3)          # cached under the old ones
    mine = OuterLoopGains(wd_hz=(6.0, 6.0, 6.0))
    monkeypatch.setitem(REPORT_GAINS, "pd", mine)
    after = outer_loop_controller("pd", None, 1e-3)
    want = _outer_loop_controller("pd", mine, 1e-3)
    assert np.array_equal(after.D, want.D) and np.array_equal(after.A, want.A)
    assert not np.array_equal(after.D, before.D)


def test_the_cached_controller_is_read_only_and_keyed_by_content():
    g = REPORT_GAINS["observer_corrector"]
    a = outer_loop_controller("observer_corrector", g, 1e-3)
    b = outer_loop_controller("observer_corrector", g.replace(wd_hz=g.wd_hz), 1e-3)
    assert a is b
    for name in ("A", "B", "C", "D", "input_delay_s", "output_delay_s"):
        with pytest.raises(ValueError, match="read-only"):
            getattr(a, name)[...] = 0.0
    other = outer_loop_controller("observer_corrector",
                                  g.replace(corrector_hz=(6.0, 3.5, 6.5)), 1e-3)
    slower = outer_loop_controller("observer_corrector", g, 2e-3)
    assert other is not a and slower is not a and slower.dt == 2e-3
    assert not np.array_equal(other.A, a.A)
