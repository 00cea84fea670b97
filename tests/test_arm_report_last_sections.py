"""arm_report.py's last two sections (issue 26, docs/mutation.md). The time-domain section:
the call it makes and the tables and sentence it writes from the result, with
``time_domain_worst_case`` replaced by a result written by hand (its own runs are tested in
tests/test_arm_report_outer_loops.py and by the quick report of tests/test_arm_cli.py, too
slow for the mutation list). The identification section: its rows against the recipe its
caption states, computed here.
"""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest
from test_arm_report_mutants import TWO_LINK, _writer

from scara_drake import arm_report as ar
from scara_drake.arm import load_arm


def _result(method="exact"):
    rows = [["shoulder", np.float64(2.5e-4), "a1+ a2-", "completed", True, 1],
            ["elbow", 1.25e-4, "a1- a2-", "stopped", False, None]]
    return SimpleNamespace(
        method=method, n_candidates=50, restarts=3, seed=11, n_corners=2,
        frequency_margin_db=1.23456, table=lambda: rows,
        corners=np.array([5, 60]), corner_frequency_margin_db=np.array([1.234567, 9.87654]),
        corner_max_error_rad=np.array([[2.5e-4, 1e-4], [2e-4, 1.25e-4]]),
        corner_status=("completed", "stopped"))


@pytest.mark.parametrize("method", ["exact", "search"])
def test_the_time_domain_section_runs_the_report_move_and_tables_the_result(
        tmp_path, monkeypatch, method):
    arm = load_arm(TWO_LINK)
    calls = []

    def fake(move, **kw):
        calls.append((move, kw))
        return _result(method)

    monkeypatch.setattr(ar, "time_domain_worst_case", fake)
    cfgs = {"a": np.zeros(2), "b": np.radians([20.0, -30.0])}
    w = _writer(tmp_path, quick=True)
    w.outer_loop = "pd_lowpass"
    ar.section_time_domain(w, arm, cfgs)
    (move, kw), = calls
    want = ar.report_move(cfgs)
    np.testing.assert_array_equal(move.q_start, want.q_start)
    np.testing.assert_array_equal(move.q_end, want.q_end)
    assert move.duration == want.duration
    assert kw == {"error": 0.07, "plant_params": arm, "corners": 4,
                  "outer_loop": "pd_lowpass", "progress": False}
    (text,) = w.texts
    sentence = ("Every run is the closed-loop section's move [0,0] -> [20,-30] deg "
                f"({want.duration:.3g} s, plus 0.5 s) with the decoupler's model at one sign "
                "corner of the 0.07 error: quick mode: the 4 of the 64 corners worst ranked by "
                "the frequency-domain margin (App. G at 10 Hz, its minimum along the move), "
                "not all of them")
    if method == "search":
        sentence += ("; beyond 21 parameters the ranking is among the 50 candidates of a local "
                     "search along the move (3 seeded random starts, seed 11), which can miss "
                     "the worst corner")
    assert text == sentence + "."
    header, rows, caption = w.raw["arm_time_domain_worst_case"]
    assert header == ["joint", "worst max error [rad]", "worst signs", "status",
                      "frequency worst is time worst", "its rank"]
    assert rows == [["shoulder", 2.5e-4, "a1+ a2-", "completed", "yes", 1],
                    ["elbow", 1.25e-4, "a1- a2-", "stopped", "no", None]]
    assert type(rows[0][1]) is float
    assert caption == ("Worst corner per joint of 2 runs (max |q_ref - q| from the encoders); "
                       "frequency-domain worst corner's margin 1.23 dB")
    header, rows, caption = w.raw["arm_time_domain_corners"]
    assert caption == ("Every corner run (index into corner_signs(P)), its frequency-domain "
                       "margin along the move and its largest tracking error per joint")
    assert header == ["corner", "frequency margin [dB]", "max error shoulder [rad]",
                      "max error elbow [rad]", "status"]
    assert rows == [[5, 1.2346, 2.5e-4, 1e-4, "completed"],
                    [60, 9.8765, 2e-4, 1.25e-4, "stopped"]]
    assert all(type(r[0]) is int and all(type(x) is float for x in r[1:4]) for r in rows)
    assert [i.payload["text"] for i in w.items if i.kind == "heading"] == \
        ["Time-domain worst case"]


def test_the_full_mode_runs_every_corner_of_the_two_link_arm(tmp_path, monkeypatch):
    calls = []
    monkeypatch.setattr(ar, "time_domain_worst_case",
                        lambda move, **kw: calls.append(kw) or _result())
    w = _writer(tmp_path, quick=False)
    ar.section_time_domain(w, load_arm(TWO_LINK), {"a": np.zeros(2)})
    assert calls[0]["corners"] is None and calls[0]["outer_loop"] == "pd"
    assert "0.07 error: all 64 corners of the 6 uncertain parameters." in w.texts[0]


def test_the_identification_section_is_eq_2_5_on_the_stated_data(tmp_path):
    """The section's rows against the recipe its caption states, computed here: the arm's
    excitation of 10 s (quick) sampled at 200 Hz, the rigid model's torques with 1 % rms
    noise (seed 0) quantised to 1e-3 N m, eq. 2.5's least squares, held-out torques of a
    second excitation (seed 7) every 0.05 s."""
    from scara_drake.identification import arm_excitation_trajectory

    arm = load_arm(TWO_LINK)
    w = _writer(tmp_path, quick=True)
    ar.section_identification(w, arm, {})
    header, rows, caption = w.raw["arm_identification"]
    assert header == ["quantity", "value"]
    assert caption == "10 s excitation at 200 Hz, torque noise 1 % rms, quantised to 0.001 N m"
    est = _estimate(arm, 10.0, candidates=2, samples=2000, max_samples=1000)
    held = arm_excitation_trajectory(arm, 10.0, seed=7, candidates=1)
    hq, hqd, hqdd = held.evaluate(np.arange(200) * 0.05)
    ref = arm.inverse_dynamics(hq, hqd, hqdd)
    err = np.linalg.norm(est.predict(hq, hqd, hqdd) - ref) / np.linalg.norm(ref)
    true = arm.base_parameters().values
    big = np.abs(true) > 1e-9 * np.abs(true).max()
    got = dict((r[0], r[1]) for r in rows)
    assert list(got) == ["samples", "base parameters", "condition number",
                         "held-out torque error [%]",
                         "largest error of a non-zero base parameter [%]",
                         "largest error over its standard error"]
    assert got["samples"] == 2000 and got["base parameters"] == arm.base_parameters().count
    assert got["condition number"] == pytest.approx(est.condition_number, rel=1e-9)
    assert got["held-out torque error [%]"] == round(100 * err, 4)
    assert 0 < got["held-out torque error [%]"] < 1.0          # 1 % noise, 2000 samples
    assert got["largest error of a non-zero base parameter [%]"] == round(
        100 * np.max(np.abs(est.bps - true)[big] / np.abs(true[big])), 3)
    assert got["largest error over its standard error"] == round(
        np.max(np.abs(est.bps - true) / est.std), 3)
    assert all(type(got[k]) is float for k in list(got)[2:])


def test_the_full_mode_identifies_from_two_periods_of_the_best_of_eight(tmp_path):
    """Outside quick mode: two 10 s periods (4000 samples at 200 Hz) of the best of 8
    seeded candidates, thinned to 2000 rows."""

    arm = load_arm(TWO_LINK)
    w = _writer(tmp_path, quick=False)
    ar.section_identification(w, arm, {})
    _, rows, caption = w.raw["arm_identification"]
    assert caption == "20 s excitation at 200 Hz, torque noise 1 % rms, quantised to 0.001 N m"
    got = dict((r[0], r[1]) for r in rows)
    assert got["samples"] == 4000
    est = _estimate(arm, 20.0, candidates=8, samples=4000, max_samples=2000)
    assert got["condition number"] == pytest.approx(est.condition_number, rel=1e-9)
    assert [i.payload["text"] for i in w.items if i.kind == "heading"] == \
        ["Identification accuracy"]


def _estimate(arm, duration, *, candidates, samples, max_samples):
    """The section's experiment redone here: the seeded excitation at 200 Hz, 1 % rms torque
    noise (default_rng(0)), quantised to 1e-3 N m, eq. 2.5's estimate."""
    from scara_drake.identification import arm_excitation_trajectory, estimate_base_parameters

    ex = arm_excitation_trajectory(arm, duration, seed=1, candidates=candidates)
    t = np.arange(samples) / 200.0
    q, qd, qdd = ex.evaluate(t)
    tau = arm.inverse_dynamics(q, qd, qdd)
    rms = np.sqrt((tau ** 2).mean(axis=0))
    noisy = np.round((tau + 0.01 * rms * np.random.default_rng(0).standard_normal(tau.shape))
                     / 1e-3) * 1e-3
    return estimate_base_parameters(t, q, noisy, arm=arm, max_samples=max_samples)
