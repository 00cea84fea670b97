"""Issue 21's independent check, pinned: the twin's held-out numbers as an outsider measures
them (scripts/twin_outside.py: the public builder and simulate, the report's definitions in
its own code, none of calibration's or studies' measurement helpers) equal ours
(``calibration.evaluate``, what ``studies.twin_validation()`` and docs/calibration.md print):
Table 6.4 motions 4, 6, 7, 8 (max error to 1e-9 relative, settling to the sample), Table J.2
both cases, one Table I row's joint to the bisections' 0.5 %. The whole comparison, Table I
included, is the script's (about 2 min)."""

from __future__ import annotations

import importlib.util
import math
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from scara_drake import calibration
from scara_drake.simulation import SimulationStatus
from scara_drake.trajectory import PointToPoint

SCRIPT = Path(__file__).resolve().parents[1] / "scripts" / "twin_outside.py"


def _load():
    spec = importlib.util.spec_from_file_location("twin_outside", SCRIPT)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


outside = _load()
HELD_OUT = [t for t in calibration.VALIDATION_TARGETS
            if t.experiment.startswith(("table_6_4", "table_j2"))]


@pytest.fixture(scope="module")
def ours() -> dict[str, float]:
    return calibration.evaluate(HELD_OUT, calibration.twin_values())


@pytest.mark.parametrize("n", [4, 6, 7, 8])
def test_table_6_4_held_out_measured_from_outside(n, ours):
    mine = outside.table_6_4(n)
    for name, m in mine.items():
        assert m["t_stop"] == pytest.approx(1.122, abs=1e-9)       # every joint at rest
        # the max error over the record is the one while the reference moves
        assert m["error"] == pytest.approx(m["error_moving"], rel=1e-12)
        assert ours[f"table_6_4.m{n}.{name}.error"] == pytest.approx(m["error"], rel=1e-9)
        st = math.inf if m["settling"] is None else m["settling"]
        assert ours[f"table_6_4.m{n}.{name}.settling"] == pytest.approx(st, abs=1e-9), name


def test_the_held_out_settling_times_the_band_edge_moved(ours):
    """The settling times whose joint rests at exactly 50 counts on the way in: the report's
    "smaller than 8e-5 rad" counts it inside (|e| < 50 counts, the former measure, did not:
    306 / 199 / 43 / 189 ms)."""
    got = {k: round(1000 * ours[f"table_6_4.{k}.settling"]) for k in
           ("m4.shoulder", "m4.wrist", "m7.wrist", "m8.wrist")}
    assert got == {"m4.shoulder": 296, "m4.wrist": 198, "m7.wrist": 42, "m8.wrist": 179}


def test_a_joint_resting_at_exactly_50_counts_is_settled():
    """Table 6.4's band is the report's 8e-5 rad: 50 counts (7.85e-5 rad) inside, 51 out."""
    c = 2 * math.pi / 4_000_000
    t = np.arange(0.0, 0.5, 1e-3)
    e = np.zeros((t.size, 3))
    e[:, 0] = np.where(t < 0.2, 60 * c, 50 * c)       # 50 counts from 0.2 s: settled there
    e[:, 1] = np.where(t < 0.2, 60 * c, 51 * c)       # 51 counts to the end: never
    e[:, 2] = np.where(t < 0.3, 51 * c, 0.0)
    motion = PointToPoint((0.0,) * 3, (0.1,) * 3, 10.0, 10.0, time_grid=1e-3)
    fake = SimpleNamespace(t=t, error=e, status=SimulationStatus(True),
                           closed_loop=SimpleNamespace(motion=motion))
    t_stop = motion.t_end
    st = calibration.settling_times(fake)
    assert st["shoulder"] == pytest.approx(0.2 - t_stop, abs=1e-9)
    assert st["elbow"] is None
    assert st["wrist"] == pytest.approx(0.3 - t_stop, abs=1e-9)
    assert calibration.settling_times(SimpleNamespace(
        status=SimulationStatus(False, "diverged"))) == dict.fromkeys(st)


@pytest.mark.parametrize("case", ["three_link", "two_link"])
def test_table_j2_measured_from_outside(case, ours):
    mine = outside.table_j2(case)
    names = ("shoulder", "elbow", "wrist") if case == "three_link" else ("elbow", "wrist")
    for name in names:
        assert ours[f"table_j2.{case}.{name}.error"] == pytest.approx(mine[name], rel=1e-9)


def test_one_table_i_joint_measured_from_outside():
    """The PD + lowpass wrist: the outside bisection (own FRF on 4000 points, own poles, the
    amplifier gain on the decoupler's torque) within 0.5 % of tune_twin's (its bisection's
    step; tune_twin returns the step's lower end)."""
    mine = outside.table_i("pd_lowpass", n_freqs=4000, joints=("wrist",))["wrist"]
    ours = calibration.evaluate(calibration.targets_named(["table_i.pd_lowpass.wrist.wd"]),
                                calibration.twin_values())["table_i.pd_lowpass.wrist.wd"]
    assert ours == pytest.approx(mine, rel=5e-3)
