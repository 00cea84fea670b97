"""open_loop on a user's frequency grid: the margins are the loop's, not the grid's.

A user's coarse grid (40 log points, 0.2-499 Hz) steps over the twin's lightly damped
modes: the phase between two points turned by more than 180 deg unseen, and the wrist PD's
two lowest phase crossings went missing (gain margin 15.62 dB read instead of the loop's
7.32 dB, at the extended and folded configurations). The margins are now found on the
user's grid joined with the default grid's points in its range (17 across every mode),
and the result keeps the user's grid for L."""

from __future__ import annotations

import numpy as np
import pytest

from scara_drake import calibration
from scara_drake.analysis import CONFIGURATIONS, open_loop

TWIN = calibration.twin_loop_options()
FIELDS = ("crossover_hz", "phase_margin_deg", "delay_margin_s", "gain_margin_db",
          "sensitivity_peak_db", "bandwidth_hz")


@pytest.mark.parametrize("config", ["extended", "folded"])
@pytest.mark.parametrize("outer_loop, n", [("pd", 40), ("pd", 60), ("observer_corrector", 40)])
def test_a_coarse_user_grid_gives_the_loops_margins(config, outer_loop, n):
    q = CONFIGURATIONS[config]
    ref = open_loop(q, outer_loop=outer_loop, **TWIN)
    f = np.geomspace(0.2, 499.0, n)
    got = open_loop(q, outer_loop=outer_loop, freqs_hz=f, **TWIN)
    np.testing.assert_array_equal(got.freqs_hz, f)           # L on the user's grid
    assert got.L.shape == (n, 3, 3)
    np.testing.assert_allclose(np.diagonal(got.L, axis1=1, axis2=2), got.joint_loops_at(f),
                               rtol=1e-12)
    for a, b in zip(ref.joints, got.joints, strict=True):
        ma, mb = a.margins, b.margins
        for name in FIELDS:
            x, y = getattr(ma, name), getattr(mb, name)
            assert (x is None) == (y is None), (a.joint, name)
            if x is not None:
                assert y == pytest.approx(x, rel=1e-7, abs=1e-9), (a.joint, name, x, y)
        assert len(mb.gain_margins_db) == len(ma.gain_margins_db), a.joint
        np.testing.assert_allclose(mb.phase_crossovers_hz, ma.phase_crossovers_hz, rtol=1e-7)
        np.testing.assert_allclose(mb.crossovers_hz, ma.crossovers_hz, rtol=1e-7)


def test_the_wrists_lowest_gain_margin_on_40_points():
    """The case the grid alone got wrong: 3 phase crossings, the smallest margin 7.32 dB
    (the grid alone: one crossing, 15.62 dB)."""
    q = CONFIGURATIONS["extended"]
    got = open_loop(q, outer_loop="pd", freqs_hz=np.geomspace(0.2, 499.0, 40), **TWIN)
    m = got.joints[2].margins
    assert len(m.gain_margins_db) == 3
    assert m.gain_margin_db == pytest.approx(7.3226, abs=1e-3)


def test_the_users_range_is_kept():
    """No crossing outside the user's range is sought: on 0.2-50 Hz the wrist's phase
    crossings are the loop's below 50 Hz (none of the modes' above)."""
    q = CONFIGURATIONS["extended"]
    ref = open_loop(q, outer_loop="pd", **TWIN).joints[2].margins
    got = open_loop(q, outer_loop="pd", freqs_hz=np.geomspace(0.2, 50.0, 30),
                    **TWIN).joints[2].margins
    below = [x for x in ref.phase_crossovers_hz if x < 50.0]
    np.testing.assert_allclose(got.phase_crossovers_hz, below, rtol=1e-7)
    assert len(below) < len(ref.phase_crossovers_hz)


def test_a_user_grid_that_is_not_increasing_is_refused():
    with pytest.raises(ValueError, match="strictly increasing"):
        open_loop(CONFIGURATIONS["extended"], outer_loop="pd",
                  freqs_hz=[1.0, 10.0, 5.0, 100.0])
