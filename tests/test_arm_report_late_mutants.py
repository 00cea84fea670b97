"""Tests for the survivors of arm_report.py's second mutation run, and for its closed-loop
section (issue 26, docs/mutation.md "Killed by tests added after the last run").

Kept apart from tests/test_arm_report_mutants.py so that writing them reset no verdict of
that file's run. The sections' FRFs and worst cases are replaced here by small tables
written by hand where the two-link arm cannot show a behaviour (its shoulder is always the
worst input at 10 Hz), and the table's rows are checked against App. B's margin computed
from those tables pair by pair.
"""

from __future__ import annotations

import math
import time
from types import SimpleNamespace

import numpy as np
import pytest
from test_arm_report_mutants import SCARA, TWO_LINK, _recorded, _writer

from scara_drake import arm_report as ar
from scara_drake.analysis import worst_case_decoupling
from scara_drake.arm import load_arm
from scara_drake.diagrams import build_closed_loop
from scara_drake.loop_config import LoopConfig
from scara_drake.simulation import simulate
from scara_drake.systems.arm_blocks import ArmHardware


# ------------------------------------------------------------------ helpers
def test_filters_skip_a_filter_the_gains_do_not_have():
    assert ar._filters(SimpleNamespace(corrector_hz=3.0), "observer_corrector") == \
        ", corrector 3 Hz"
    assert ar._filters(SimpleNamespace(), "pd_lowpass") == ""


def test_the_time_domain_sentence_names_app_g_at_10_hz(tmp_path):
    _, text = ar._time_domain_corners(_writer(tmp_path, quick=False), 7)
    assert text == ("the 64 of the 128 corners worst ranked by the frequency-domain margin "
                    "(App. G at 10 Hz, its minimum along the move), not all of them")


# ------------------------------------------------------------------ the sections
def _fake_model_arm():
    """An arm whose numbers show the rounding: a mass of 8 digits, a prismatic joint with a
    non-zero lower limit, limits of 1 rad, a gravity of 7 digits."""
    joints = [SimpleNamespace(name=lambda: "lift", type_name=lambda: "prismatic"),
              SimpleNamespace(name=lambda: "turn", type_name=lambda: "revolute")]
    lims = {"lift": (0.125, 0.75), "turn": (-1.0, 1.0)}
    for j in joints:
        lo, hi = lims[j.name()]
        j.position_lower_limits = (lambda v=lo: [v])
        j.position_upper_limits = (lambda v=hi: [v])
    bp = SimpleNamespace(names=("m1", "ZZ2"), values=np.array([1.5, 0.25]), count=2)
    return SimpleNamespace(
        chain=SimpleNamespace(joints=joints, path=SimpleNamespace(name="fake.urdf")),
        link_names=("carriage", "arm"), gravity=np.array([0.0, 0.0, -9.812345]),
        standard_parameters=np.array([[1.23456789, 0.0], [2.5, 0.0]]),
        base_parameters=lambda: bp)


def test_the_model_section_rounds_masses_to_micrograms_and_limits_to_1e_4_deg(tmp_path):
    w = _writer(tmp_path)
    ar.section_model(w, _fake_model_arm(), {})
    _, rows, caption = w.raw["arm_joints"]
    assert rows == [["lift", "prismatic", "carriage", 1.234568, 0.125, 0.75],
                    ["turn", "revolute", "arm", 2.5, -57.2958, 57.2958]]
    assert all(isinstance(v, float) for r in rows for v in r[3:])      # not int
    assert caption == "Joints of fake.urdf, base to tip; gravity [0.0, 0.0, -9.8123] m/s^2"


class _Frf:
    """coupled_frf / decoupled_frf replaced by a table per configuration."""

    def __init__(self, tables):
        self.tables = tables

    def __call__(self, q, freqs, **kw):
        assert list(freqs) == [10.0]
        return np.array([self.tables[tuple(np.round(q, 6))]])


def test_the_coupling_section_names_the_worst_input_and_rounds_to_centi_db(tmp_path,
                                                                          monkeypatch):
    arm = load_arm(TWO_LINK)
    q1, q2 = (0.0, 0.0), (0.5, 0.25)
    bare = {q1: np.array([[1.0, 0.5], [0.1, 1.0]]),        # input 2 worst: 1 / 0.5
            q2: np.array([[1.0, 0.9], [0.8, 1.0]])}         # input 2 worst: 1 / 0.9
    dec = {q1: np.array([[1.0, 1.234e-3], [0.0, 1.0]]),     # 58.173 dB at input 2
           q2: np.array([[1.0, 0.0], [0.0, 1.0]])}          # exact: capped at 300 dB
    monkeypatch.setattr(ar, "coupled_frf", _Frf(bare))
    monkeypatch.setattr(ar, "decoupled_frf", _Frf(dec))
    w = _writer(tmp_path)
    ar.section_coupling(w, arm, {"x": np.array(q1), "y": np.array(q2)})
    _, rows, _ = w.raw["arm_coupling"]
    assert [r[2] for r in rows] == [round(20 * math.log10(2.0), 2),
                                    round(20 * math.log10(1 / 0.9), 2)]
    assert [r[3] for r in rows] == [arm.joint_names[1]] * 2
    assert rows[0][4] == round(-20 * math.log10(1.234e-3), 2) == 58.17
    assert rows[1][4] == 300.0
    assert all(type(r[4]) is float for r in rows)
    assert [i.payload["text"] for i in w.items if i.kind == "heading"] == \
        ["Coupling at the chosen configurations"]


def test_the_worst_case_section_names_the_worst_input_and_times_each_search(tmp_path,
                                                                         monkeypatch):
    arm = load_arm(TWO_LINK)
    calls = []

    def fake(error, q, *, freq_hz, params):
        calls.append((error, freq_hz, params))
        time.sleep(0.01)
        return SimpleNamespace(n_corners=64, margin_db=1.23456,
                               per_input_margin_db=np.array([5.0, 1.23456]))

    monkeypatch.setattr(ar, "worst_case_decoupling", fake)
    w = _writer(tmp_path)
    t0 = time.perf_counter()
    ar.section_worst_case(w, arm, {"x": np.zeros(2), "y": np.ones(2)})
    elapsed = time.perf_counter() - t0
    _, rows, _ = w.raw["arm_worst_case"]
    assert calls == [(0.07, 10.0, arm)] * 2
    assert [r[2:5] for r in rows] == [[64, 1.23, arm.joint_names[1]]] * 2
    assert all(type(r[5]) is float and 0.0 <= r[5] for r in rows)
    assert sum(r[5] for r in rows) <= elapsed + 0.011
    assert [i.payload["text"] for i in w.items if i.kind == "heading"] == \
        ["Worst-case decoupling (App. G)"]


def test_the_closed_loop_section_is_the_loop_on_the_report_move(tmp_path):
    arm = load_arm(TWO_LINK)
    cfgs = {"a": np.zeros(2), "b": np.radians([20.0, -30.0])}
    w = _writer(tmp_path)
    ar.section_closed_loop(w, arm, cfgs)
    header, rows, caption = w.raw["arm_closed_loop"]
    assert header == ["model", "joint", "completed", "max error [rad]", "peak torque [N m]",
                      "DAC saturated"]
    move = ar.report_move(cfgs)
    signs = worst_case_decoupling(0.07, cfgs["a"], freq_hz=10.0, params=arm).signs
    want = []
    for label, model in (("perfect", arm), ("0.07 worst", arm.perturbed(0.07, signs))):
        res = simulate(build_closed_loop(LoopConfig(outer_loop="pd", motion=move,
                                                    plant_params=arm, model_params=model,
                                                    hardware=ArmHardware())))
        m = res.metrics()
        for j in arm.joint_names:
            want.append([label, j, res.status.completed, m[j]["max_true_error_rad"],
                         m[j]["peak_torque_Nm"], m[j]["dac_saturated"]])
    assert [r[:3] for r in rows] == [r[:3] for r in want]
    np.testing.assert_allclose([r[3:5] for r in rows], [r[3:5] for r in want], rtol=1e-9)
    assert [r[5] for r in rows] == [r[5] for r in want]
    assert all(type(r[3]) is float and type(r[4]) is float for r in rows)
    perfect = [r[3] for r in rows if r[0] == "perfect"]
    worst = [r[3] for r in rows if r[0] != "perfect"]
    assert max(perfect) < 5e-5 and max(perfect) < max(worst) < 5e-4   # the 7 % shows
    assert caption == (f"pd + computed torque, 1 kHz, equal-bandwidth 6 dB gains: quintic move "
                       f"[0,0] -> [20,-30] deg in {move.duration:.3g} s")
    assert [i.payload["text"] for i in w.items if i.kind == "heading"] == ["Closed-loop move"]


# ------------------------------------------------------------------ run_arm_report
def test_run_arm_report_defaults_echo_timings_and_refusals(tmp_path, monkeypatch, capsys):
    calls = []
    monkeypatch.setattr(ar, "ARM_SECTIONS", (_recorded(calls),))
    monkeypatch.chdir(tmp_path)
    t0, c0 = time.perf_counter(), time.process_time()
    w = ar.run_arm_report(TWO_LINK, configurations={"a": [0, 1]})
    total, cpu = time.perf_counter() - t0, time.process_time() - c0
    assert w.out_dir.name == "scara_drake_report" and (tmp_path / "scara_drake_report" /
                                                        "report.md").is_file()
    assert capsys.readouterr().out == ""                # no echo given: nothing printed
    assert calls[0][2]["a"].dtype == np.float64          # configurations as floats
    (t,) = w.timings
    assert 0.0 <= t.wall_s <= total and 0.0 <= t.cpu_s <= cpu
    assert 0.0 <= w.elapsed_s <= total
    lines = []
    ar.run_arm_report(TWO_LINK, tmp_path / "echoed", echo=lines.append)
    assert "probe" in "\n".join(lines)
    with pytest.raises(ValueError) as err:
        ar.run_arm_report(TWO_LINK, configurations={})
    assert str(err.value) == "configurations must name at least one configuration"
    with pytest.raises(ValueError, match=r"^out_dir: "):
        ar.run_arm_report(TWO_LINK, tmp_path / "scara_drake_report")   # exists, no force


def test_the_scara_file_reports_its_prismatic_lift_in_metres(tmp_path):
    w = _writer(tmp_path)
    ar.section_model(w, load_arm(SCARA), {})
    _, rows, _ = w.raw["arm_joints"]
    assert rows[0][:2] == ["vertical", "prismatic"] and rows[0][4:] == [0.0, 0.88]


def test_a_joint_with_one_infinite_limit_starts_inside_its_range():
    """A range that excludes zero with one infinite limit: the finite limit, then 0.5 rad
    (0.05 m) into the range (before the fix, 0: outside it)."""
    from test_arm_report_mutants import _fake_arm, _joint

    cfg = ar.default_configurations(_fake_arm(_joint("revolute", 0.5, np.inf),
                                              _joint("prismatic", -np.inf, -0.2),
                                              _joint("revolute", -np.inf, np.inf)))
    np.testing.assert_array_equal(cfg["q_a"], [0.5, -0.2, 0.0])
    np.testing.assert_allclose(cfg["q_b"], [1.0, -0.25, 0.5], rtol=1e-15)
