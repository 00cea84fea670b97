"""Tests for the survivors of arm_report.py's mutation run (issue 26, docs/mutation.md).

Created empty before the module's first run, so that its tests re-open only the survivors.
Each section is called directly on a writer that keeps the raw rows, and its numbers are
checked against an independent computation: the robot files' own numbers (sdf/scara.sdf's
limits and masses), the library's analysis functions called directly (``coupled_frf``,
``decoupled_frf``, ``worst_case_decoupling``) with App. B's margin computed here pair by
pair, the quintic's peaks 15/8 d/T and 10/sqrt(3) d/T^2 evaluated on the move itself.
"""

from __future__ import annotations

import itertools
import math
import warnings
import xml.etree.ElementTree as ET
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from scara_drake import arm_report as ar
from scara_drake.analysis import coupled_frf, decoupled_frf, worst_case_decoupling
from scara_drake.arm import load_arm

ROOT = Path(__file__).resolve().parent.parent
TWO_LINK = ROOT / "sdf" / "two_link.sdf"
SCARA = ROOT / "sdf" / "scara.sdf"


class _Writer(ar.ArmReportWriter):
    """The arm's writer that also keeps each table's raw rows and caption."""

    def __post_init__(self) -> None:
        super().__post_init__()
        self.raw: dict[str, tuple[list[str], list[list], str]] = {}
        self.texts: list[str] = []

    def table(self, name, header, rows, *, caption="", notes=()):
        self.raw[name] = (list(header), [list(r) for r in rows], caption)
        return super().table(name, header, rows, caption=caption, notes=notes)

    def text(self, text):
        self.texts.append(text)
        super().text(text)


def _writer(tmp_path, quick=True) -> _Writer:
    return _Writer(tmp_path / "w", quick=quick, echo=lambda s: None)


def _joint(kind: str, lo: float, hi: float):
    return SimpleNamespace(type_name=lambda: kind, position_lower_limits=lambda: [lo],
                           position_upper_limits=lambda: [hi])


def _fake_arm(*joints):
    return SimpleNamespace(chain=SimpleNamespace(joints=list(joints)))


# ------------------------------------------------------------------ the small helpers
def test_the_preamble_names_the_arm_and_the_run_time(tmp_path):
    w = _writer(tmp_path, quick=True)
    w.arm_label = "two_link.sdf (2 joints)"
    assert w._preamble(12.345) == [
        "The generic sections of scara-drake's report for two_link.sdf (2 joints).",
        "Run time: 12.3 s (quick mode: coarser grids)."]
    assert _writer(tmp_path, quick=False)._preamble(0.04)[1] == "Run time: 0.0 s."


def test_default_configurations_by_hand():
    arm = _fake_arm(_joint("revolute", -1.0, 1.0),       # zero inside: 0, then +0.5
                    _joint("revolute", 0.2, 1.0),        # zero outside: mid 0.6, then -0.5
                    _joint("prismatic", -np.inf, np.inf),  # 0, then +0.05 m
                    _joint("revolute", -1.0, 0.3),       # +0.5 beyond the upper: -0.5
                    _joint("revolute", 0.0, 0.5),        # both at the limits' edges
                    _joint("prismatic", -0.05, 0.0),     # zero at the upper limit: -0.05
                    _joint("prismatic", 0.0, 0.05))      # +0.05 exactly at the upper
    lo, hi = ar._limits(arm)
    np.testing.assert_array_equal(lo, [-1.0, 0.2, -np.inf, -1.0, 0.0, -0.05, 0.0])
    np.testing.assert_array_equal(hi, [1.0, 1.0, np.inf, 0.3, 0.5, 0.0, 0.05])
    cfg = ar.default_configurations(arm)
    assert list(cfg) == ["q_a", "q_b"]
    np.testing.assert_allclose(cfg["q_a"], [0.0, 0.6, 0.0, 0.0, 0.0, 0.0, 0.0], atol=1e-15)
    np.testing.assert_allclose(cfg["q_b"], [0.5, 0.1, 0.05, -0.5, 0.5, -0.05, 0.05],
                               atol=1e-15)
    # a joint whose whole range lies below zero: its mid-range, then 0.5 above it (to the
    # upper limit exactly in the second)
    cfg = ar.default_configurations(_fake_arm(_joint("revolute", -3.0, -1.0),
                                              _joint("revolute", -3.0, -2.0)))
    np.testing.assert_allclose(cfg["q_a"], [-2.0, -2.5])
    np.testing.assert_allclose(cfg["q_b"], [-1.5, -2.0])


def test_deg_shows_revolute_joints_in_degrees_and_prismatic_ones_in_metres():
    arm = _fake_arm(_joint("revolute", -1, 1), _joint("prismatic", 0, 1),
                    _joint("revolute", -1, 1))
    assert ar._deg(arm, np.array([math.pi / 2, 0.123456, -1e-3])) == \
        "[90,0.1235 m,-0.0573]"
    with pytest.raises(ValueError):                 # one value per joint
        ar._deg(arm, np.array([0.0, 0.0]))


def test_margins_db_is_the_smallest_ratio_down_each_input_column():
    G = np.array([[2.0, 1.0, 0.0], [0.2, -4.0, 0.5j], [0.0, 0.1, 1.0 + 1.0j]])
    want = []
    for i in range(3):
        ratios = [abs(G[i, i]) / abs(G[j, i]) for j in range(3) if j != i and G[j, i] != 0]
        want.append(min(20 * math.log10(r) for r in ratios))
    with warnings.catch_warnings():
        warnings.simplefilter("error")              # no division warning for a zero entry
        got = ar._margins_db(G)
        np.testing.assert_allclose(got, want, rtol=1e-12)
        assert np.all(ar._margins_db(np.diag([1.0, 2.0])) == np.inf)


def test_opt_rounds_a_margin_and_keeps_none_and_inf():
    assert ar._opt(None) is None
    assert ar._opt(math.inf) == math.inf and ar._opt(-math.inf) == -math.inf
    assert math.isnan(ar._opt(math.nan))
    assert ar._opt(1.23456) == 1.235 and ar._opt(1.23456, 1) == 1.2
    assert ar._opt(np.float64(2.0004)) == 2.0 and type(ar._opt(np.float64(2.0))) is float


def test_filters_name_the_outer_loops_filter_frequencies_of_joint_1():
    g = SimpleNamespace(lowpass_hz=np.array([12.3456, 9.0]), observer_hz=(100.0, 7.0),
                        corrector_hz=np.array([1.5, 2.0]))
    assert ar._filters(g, "pd") == ""
    assert ar._filters(g, "pd_lowpass") == ", lowpass 12.35 Hz"
    assert ar._filters(g, "observer_corrector") == ", observer 100 Hz, corrector 1.5 Hz"
    assert ar._filters(SimpleNamespace(observer_hz=None, corrector_hz=3.0),
                       "observer_corrector") == ", corrector 3 Hz"


@pytest.mark.parametrize(("quick", "n", "k"), [
    (True, 2, None), (True, 3, 4), (False, 6, None), (False, 7, 64), (False, 1, None)])
def test_the_time_domain_runs_all_corners_up_to_its_limit(tmp_path, quick, n, k):
    w = _writer(tmp_path, quick=quick)
    got, text = ar._time_domain_corners(w, n)
    assert got == k
    if k is None:
        assert text == f"all {2 ** n} corners of the {n} uncertain parameters"
    else:
        assert text.startswith(("quick mode: " if quick else "") + f"the {k} of the {2 ** n} "
                               "corners worst ranked by the frequency-domain margin")
    assert ar.TIME_DOMAIN_QUICK == 4 and ar.TIME_DOMAIN_ALL == 64


def test_the_report_move_is_the_quintic_within_1_rad_s_and_2_rad_s2():
    a, b = np.array([0.0, 0.1]), np.array([0.5, -0.2])
    move = ar.report_move({"x": a, "y": b, "z": np.zeros(2)})
    np.testing.assert_array_equal(move.q_start, a)
    np.testing.assert_array_equal(move.q_end, b)
    d = 0.5                                         # the largest step
    assert move.duration == pytest.approx(
        max(15 / 8 * d / 1.0, math.sqrt(10 / math.sqrt(3) * d / 2.0)), rel=1e-12)
    t = np.linspace(0.0, move.duration, 2001)
    _, v, acc = move.evaluate(t)
    assert np.abs(v).max() <= 1.0 + 1e-9 and np.abs(acc).max() == pytest.approx(2.0, rel=1e-3)
    one = ar.report_move({"only": np.array([0.3, 0.4])})
    np.testing.assert_allclose(one.q_end, [0.5, 0.6], rtol=1e-12)
    assert one.duration == pytest.approx(math.sqrt(10 / math.sqrt(3) * 0.2 / 2.0), rel=1e-12)
    # a long move is bound by the speed: 15/8 d / v
    far = ar.report_move({"a": np.zeros(1), "b": np.array([3.0])})
    assert far.duration == pytest.approx(15 / 8 * 3.0, rel=1e-12)


# ------------------------------------------------------------------ the sections
def _sdf_joints(path: Path) -> list[tuple[str, str, str, float, float]]:
    """(joint, type, child link, lower, upper) of the moving joints, from the file's text."""
    model = ET.parse(path).getroot().find("model")
    out = []
    for j in model.findall("joint"):
        if j.get("type") == "fixed":
            continue
        limit = j.find("axis/limit")
        out.append((j.get("name"), j.get("type"), j.findtext("child"),
                    float(limit.findtext("lower")), float(limit.findtext("upper"))))
    return out


def test_the_model_section_is_the_files_joints_links_and_masses(tmp_path):
    arm = load_arm(SCARA)
    w = _writer(tmp_path)
    ar.section_model(w, arm, {})
    header, rows, caption = w.raw["arm_joints"]
    assert header == ["joint", "type", "link", "mass [kg]", "lower [deg; m]",
                      "upper [deg; m]"]
    masses = {link.get("name"): float(link.findtext("inertial/mass"))
              for link in ET.parse(SCARA).getroot().find("model").findall("link")}
    want = [[name, kind, link, masses[link],
             round(math.degrees(lo), 4) if kind == "revolute" else lo,
             round(math.degrees(hi), 4) if kind == "revolute" else hi]
            for name, kind, link, lo, hi in _sdf_joints(SCARA)]
    assert [r[:3] for r in rows] == [r[:3] for r in want]
    np.testing.assert_allclose([r[3:] for r in rows], [r[3:] for r in want], rtol=1e-12)
    assert rows[1][4] == -320.0 and rows[0][5] == 0.88      # +-320 deg, a stroke of 0.88 m
    assert caption == "Joints of scara.sdf, base to tip; gravity [0.0, 0.0, -9.81] m/s^2"
    header, rows, caption = w.raw["arm_base_parameters"]
    bp = arm.base_parameters()
    assert header == ["#", "base parameter", "value"]
    assert [r[0] for r in rows] == list(range(1, bp.count + 1))
    assert [r[1] for r in rows] == list(bp.names)
    np.testing.assert_array_equal([r[2] for r in rows], bp.values)
    assert all(type(r[2]) is float for r in rows)
    assert caption.startswith(f"The {bp.count} base parameters (the regressor's numerical")
    assert caption.endswith("SI")
    assert [i.payload["text"] for i in w.items if i.kind == "heading"] == \
        ["Model and base parameters"]


def _app_b_margin(G: np.ndarray) -> np.ndarray:
    n = G.shape[0]
    return np.array([min(20 * math.log10(abs(G[i, i]) / abs(G[j, i]))
                         for j in range(n) if j != i) for i in range(n)])


CFGS = {"fold": np.zeros(2), "bent": np.radians([30.0, 60.0]), "back": np.radians([-90, 45])}


def test_the_coupling_section_is_app_b_of_the_bare_and_decoupled_arm(tmp_path):
    arm = load_arm(TWO_LINK)
    w = _writer(tmp_path)
    ar.section_coupling(w, arm, CFGS)
    header, rows, caption = w.raw["arm_coupling"]
    assert header == ["configuration", "q [deg]", "bare arm [dB]", "worst input",
                      "perfect decoupler [dB]"]
    assert [r[0] for r in rows] == list(CFGS) and [r[1] for r in rows] == \
        ["[0,0]", "[30,60]", "[-90,45]"]
    for row, q in zip(rows, CFGS.values(), strict=True):
        bare = _app_b_margin(coupled_frf(q, [10.0], params=arm)[0])
        assert row[2] == round(float(bare.min()), 2) and row[2] < 0
        assert row[3] == arm.joint_names[int(np.argmin(bare))]
        dec = decoupled_frf(q, [10.0], plant_params=arm)[0]
        off = abs(dec[0, 1]) + abs(dec[1, 0])
        assert row[4] == (300 if off == 0 else round(min(float(_app_b_margin(dec).min()),
                                                         300), 2))
    assert caption.startswith("Decoupling margin at 10 Hz: per input the smallest |G_ii/G_ji|")
    assert "capped at 300 dB" in caption


def test_the_worst_case_section_is_app_g_at_every_configuration(tmp_path):
    arm = load_arm(TWO_LINK)
    w = _writer(tmp_path)
    ar.section_worst_case(w, arm, CFGS)
    header, rows, caption = w.raw["arm_worst_case"]
    assert header == ["configuration", "q [deg]", "corners", "margin [dB]", "worst input",
                      "wall [s]"]
    assert [r[0] for r in rows] == list(CFGS)
    for row, q in zip(rows, CFGS.values(), strict=True):
        wc = worst_case_decoupling(0.07, q, freq_hz=10.0, params=arm)
        # the worst of the 64 corners, App. B's margin pair by pair
        brute = min(_app_b_margin(decoupled_frf(q, [10.0], plant_params=arm,
                                                model_params=arm.perturbed(0.07, np.array(s)))
                                  [0]).min()
                    for s in itertools.product((-1.0, 1.0), repeat=6))
        assert row[2] == 64 == wc.n_corners
        assert row[3] == round(float(wc.margin_db), 2)
        assert row[3] == pytest.approx(brute, abs=0.006)
        assert row[4] == arm.joint_names[int(np.argmin(wc.per_input_margin_db))]
        assert 0 <= row[5] < 60
    params = arm.uncertain_parameters
    assert caption == (f"0.07 model error on {', '.join(params[:3])}, ... (6 parameters), "
                       "10 Hz; margin > 0 dB: still decoupled")


# ------------------------------------------------------------------ run_arm_report
def _recorded(calls):
    def section_probe(w, arm, cfgs):
        calls.append((w, arm, {k: v.copy() for k, v in cfgs.items()}))
        w.heading("probe")
    return section_probe


def test_run_arm_report_runs_every_section_with_the_configurations(tmp_path, monkeypatch):
    calls, progress = [], []
    monkeypatch.setattr(ar, "ARM_SECTIONS", (ar.section_model, _recorded(calls)))
    out = tmp_path / "rep"
    w = ar.run_arm_report(str(TWO_LINK), out, quick=True, progress=progress.append,
                          configurations={"a": [0, 0], 7: (0.1, 0.2)}, outer_loop="pd_lowpass")
    assert progress == ["[1/2] model ...", "[2/2] probe ..."]
    (_, arm, cfgs), = calls
    assert arm.num_joints == 2 and list(cfgs) == ["a", "7"]
    np.testing.assert_array_equal(cfgs["7"], [0.1, 0.2])
    assert cfgs["7"].dtype == float
    assert w.arm_label == "two_link.sdf (2 joints)" and w.outer_loop == "pd_lowpass"
    assert w.quick is True and w.out_dir == out
    assert [t.name for t in w.timings] == ["model", "probe"]
    assert all(t.wall_s >= 0 for t in w.timings)
    names = sorted(f.name for f in w.files)
    assert names == sorted(["arm_joints.csv", "arm_base_parameters.csv", "report.md",
                            "report.html"])
    assert all(f.parent == out and f.is_file() for f in w.files)
    md = (out / "report.md").read_text()
    assert "for two_link.sdf (2 joints)." in md and "quick mode" in md
    assert w.elapsed_s >= 0 and w.peak_memory_mib > 0
    # the default configurations, and an arm given as an Arm
    calls.clear()
    monkeypatch.setattr(ar, "ARM_SECTIONS", (_recorded(calls),))
    arm = load_arm(TWO_LINK)
    w = ar.run_arm_report(arm, tmp_path / "rep2")
    assert calls[0][1] is arm and w.quick is False and w.outer_loop == "pd"
    assert list(calls[0][2]) == ["q_a", "q_b"]
    np.testing.assert_array_equal(calls[0][2]["q_b"], [0.5, 0.5])


def test_run_arm_report_refuses_by_the_value_and_writes_nothing(tmp_path, monkeypatch):
    calls = []
    monkeypatch.setattr(ar, "ARM_SECTIONS", (_recorded(calls),))
    out = tmp_path / "rep"
    with pytest.raises(ValueError, match="outer_loop must be one of .*'decentralized'"):
        ar.run_arm_report(TWO_LINK, out, outer_loop="decentralized")
    for cfgs, words in (({"x": [0.0]}, "configuration 'x' must be 2 finite values, got [0.0]"),
                        ({"y": [0.0, math.nan]}, "configuration 'y' must be 2 finite"),
                        ({"z": [[0.0, 0.0]]}, "configuration 'z' must be 2"),
                        ({}, "configurations must name at least one configuration")):
        with pytest.raises(ValueError, match=words.replace("[", r"\[").replace("]", r"\]")):
            ar.run_arm_report(TWO_LINK, out, configurations=cfgs)
    assert not out.exists() and not calls
    out.mkdir()
    (out / "report.md").write_text("old")
    with pytest.raises(ValueError):
        ar.run_arm_report(TWO_LINK, out)                 # no force: the old report stays
    assert (out / "report.md").read_text() == "old"
    ar.run_arm_report(TWO_LINK, out, force=True)
    assert (out / "report.md").read_text() != "old" and len(calls) == 1
