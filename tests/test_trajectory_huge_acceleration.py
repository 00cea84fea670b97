"""A finite velocity limit with an acceleration limit so large that the time-optimal ramps
last less than Drake's time resolution (``a_max = 1e300``): the trapezoid keeps its coast
and takes one servo period per ramp, within both limits, instead of dividing by the zero
distance of a profile without ramps (a ZeroDivisionError traceback from the CLI before)."""

from __future__ import annotations

import numpy as np

from scara_drake import cli
from scara_drake.vertical import move_reference


def test_a_huge_a_max_keeps_the_coast_at_v_max():
    ref = move_reference(0.3, 0.09, 1e300)
    # d / v = 3.3333 s of coast on the 1 ms grid, plus a period per ramp
    assert 0.3 / 0.09 + 2e-3 <= ref.duration <= 0.3 / 0.09 + 3e-3 + 1e-9
    t = np.linspace(0.0, ref.duration + 0.1, 20001)
    z, zd, _ = (np.asarray(x) for x in ref.evaluate(t))
    assert abs(z[-1] - 0.3) < 1e-12 and z.min() >= -1e-15
    assert 0.0899 < np.abs(zd).max() <= 0.09


def test_the_cli_moves_with_a_huge_a_max(capsys):
    assert cli.main(["simulate", "--a-max", "1e300", "--duration", "0.01", "--json"]) == 0
    assert cli.main(["vertical", "--controller", "pd", "--move", "0.3", "--a-max", "1e300",
                     "--duration", "0.05", "--json"]) == 0
    assert capsys.readouterr().err == ""
