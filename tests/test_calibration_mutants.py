"""Tests for the surviving mutants of scara_drake/calibration/effects.py (issue 26,
docs/mutation.md).

They live apart from tests/test_calibration.py so that mutmut re-tests only the survivors
when tests are added here.
"""

from __future__ import annotations

import math
import re

import pytest

from scara_drake.calibration import effects as eff
from scara_drake.calibration.effects import Effect

# Table 6.2 [counts per N m]: calculated, tuned, measured; final 131 / 283 / 356
_TABLE = {"shoulder": (104.0, 118.0, 131.0, 131.0), "elbow": (256.0, 292.0, 283.0, 283.0),
          "wrist": (339.0, 356.0, 408.0, 356.0)}


def _same(a: Effect, b: Effect) -> None:
    assert (a.name, a.group, a.log) == (b.name, b.group, b.log)
    for k in ("start", "low", "high"):
        assert getattr(a, k) == pytest.approx(getattr(b, k), rel=1e-12), (a.name, k)


def test_ktau_effects_are_table_6_2_over_the_final_column_widened_by_5_percent():
    got = eff._ktau()
    assert [e.name for e in got] == ["ktau_shoulder", "ktau_elbow", "ktau_wrist"]
    for e in got:
        calc, tuned, meas, final = _TABLE[e.name.removeprefix("ktau_")]
        assert e.group == "ktau" and e.log
        assert e.start == pytest.approx(meas / final, rel=1e-12)
        assert e.low == pytest.approx(0.95 * min(calc, tuned, meas) / final, rel=1e-12)
        assert e.high == pytest.approx(1.05 * max(calc, tuned, meas) / final, rel=1e-12)
        _same(eff.EFFECTS[e.name], e)
    # wrist: measured 408 over the final 356; bounds 0.95 * 339 / 356 .. 1.05 * 408 / 356
    assert got[2].start == pytest.approx(1.146067, rel=1e-6)
    assert (got[2].low, got[2].high) == pytest.approx((0.904635, 1.203371), rel=1e-6)


def test_flex_effects_are_25_to_150_hz_and_a_participation_of_minus_0_02_to_0_7():
    got = eff._flex()
    starts = {"shoulder": (65.0, -0.30), "elbow": (80.0, -0.353), "wrist": (85.0, -0.109)}
    assert [e.name for e in got] == [f"mode_{k}_{n}" for n in starts for k in ("hz", "part")]
    for n, (f0, c0) in starts.items():
        hz, part = eff.EFFECTS[f"mode_hz_{n}"], eff.EFFECTS[f"mode_part_{n}"]
        assert (hz.start, hz.low, hz.high, hz.log, hz.group) == (f0, 25.0, 150.0, True, "flex")
        assert (part.start, part.low, part.high, part.log) == (c0, -0.7, -0.02, True)
        assert hz.unit == "Hz"
    for a, b in zip(got, (eff.EFFECTS[e.name] for e in got), strict=True):
        _same(a, b)


def test_friction_effects_by_hand():
    """fc_max = min(F R, RK2 cap) with R = 0.21 m (the caps: tests/test_calibration_friction_
    bounds.py derives them on the coupled arm); fv_max = sqrt(10^0.4 - 1) 2 pi (1 Hz) /
    max (M_hat^-1)_jj; starts 0.21 / 0.21 / 0.05 N m and 2 % of the former single-joint
    fv bound sqrt(10^0.4 - 1) 2 pi M_min (those of every fit since 2026-12-23)."""
    x4 = math.sqrt(10 ** 0.4 - 1)
    fc = {"shoulder": 1.86854, "elbow": 0.323768, "wrist": 0.147722}   # the RK2 caps bind
    start = {"shoulder": 0.21, "elbow": 0.21, "wrist": 0.05}
    m_min = {"shoulder": 0.2445, "elbow": 0.1819, "wrist": 0.025}
    got = eff._friction()
    assert [e.name for e in got] == [f"{k}_{n}" for n in fc for k in ("coulomb", "viscous")]
    for n in fc:
        c, v = eff.EFFECTS[f"coulomb_{n}"], eff.EFFECTS[f"viscous_{n}"]
        assert c.high == pytest.approx(fc[n], rel=1e-5) and c.low == 0.0
        assert c.start == start[n]
        assert v.high == pytest.approx(x4 * 2 * math.pi / eff.MAX_INVERSE_DIAGONAL[n],
                                       rel=1e-12) and v.low == 0.0
        assert v.start == pytest.approx(0.02 * x4 * 2 * math.pi * m_min[n], rel=1e-12)
        assert not c.log and not v.log and c.group == v.group == "friction"
        assert (c.unit, v.unit) == ("N m", "N m s/rad")
    for a, b in zip(got, (eff.EFFECTS[e.name] for e in got), strict=True):
        _same(a, b)
    assert eff.RK2_COULOMB_CAP["wrist"] == pytest.approx(0.147722, rel=1e-5)
    assert eff.EFFECTS["viscous_shoulder"].high == pytest.approx(1.674, abs=1e-3)


def test_plant_blend_is_a_linear_coordinate_on_zero_to_one():
    e = eff.EFFECTS["plant_blend"]
    assert (e.start, e.low, e.high, e.log, e.group) == (0.5, 0.0, 1.0, False, "plant")
    assert e.to_coord(0.3) == 0.3 and e.from_coord(0.8) == 0.8
    assert e.coord_bounds == (0.0, 1.0)
    assert len(eff.EFFECTS) == 3 + 1 + 6 + 6 + 4 + 1 + 3 + 3  # + optional Stribeck, stick-slip,
    # damping, wires


def test_log_coordinate_is_the_log_of_the_value_over_its_start():
    e = Effect("x", "g", 2.0, 0.5, 8.0, "-", "src")
    assert e.to_coord(2.0) == 0.0
    assert e.to_coord(6.0) == pytest.approx(math.log(3.0), rel=1e-15)
    assert e.from_coord(math.log(3.0)) == pytest.approx(6.0, rel=1e-15)
    assert e.from_coord(0.0) == 2.0
    assert e.coord_bounds == pytest.approx((math.log(0.25), math.log(4.0)), rel=1e-15)
    # negative bounds: the coordinate runs the other way, the bounds stay ordered
    n = eff.EFFECTS["mode_part_shoulder"]                       # -0.3 in [-0.7, -0.02]
    assert n.to_coord(-0.6) == pytest.approx(math.log(2.0), rel=1e-15)
    assert n.from_coord(math.log(2.0)) == pytest.approx(-0.6, rel=1e-15)
    assert n.coord_bounds == pytest.approx((math.log(0.02 / 0.3), math.log(0.7 / 0.3)),
                                           rel=1e-15)
    lin = Effect("y", "g", -1.0, -2.0, 3.0, "-", "src", log=False)
    assert lin.to_coord(-1.5) == -1.5 and lin.from_coord(2.5) == 2.5
    assert lin.coord_bounds == (-2.0, 3.0)
    assert isinstance(lin.to_coord(1), float) and isinstance(lin.from_coord(1), float)


@pytest.mark.parametrize("field", ["start", "low", "high"])
@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf, "1.0", None])
def test_a_non_finite_number_is_named(field, bad):
    kw = {"start": 1.0, "low": 0.5, "high": 2.0, field: bad}
    with pytest.raises(ValueError, match=rf"effect 'x': {field} must be finite, got"):
        Effect("x", "g", kw["start"], kw["low"], kw["high"], "-", "src")


def test_bounds_and_start_are_checked_at_their_edges():
    Effect("x", "g", 0.5, 0.5, 2.0, "-", "src")                   # start on a bound
    Effect("x", "g", 2.0, 0.5, 2.0, "-", "src")
    Effect("x", "g", 0, 0, 1, "-", "src", log=False)                # ints are numbers
    with pytest.raises(ValueError, match=r"effect 'x': bounds inverted or empty: low 1.0 >= "
                                         r"high 1.0"):
        Effect("x", "g", 1.0, 1.0, 1.0, "-", "src")
    with pytest.raises(ValueError, match=r"bounds inverted or empty: low 2.0 >= high 1.0"):
        Effect("x", "g", 1.5, 2.0, 1.0, "-", "src", log=False)
    with pytest.raises(ValueError, match=r"effect 'x': start 2.5 outside \[0.5, 2.0\]"):
        Effect("x", "g", 2.5, 0.5, 2.0, "-", "src")
    with pytest.raises(ValueError, match=r"start 0.4 outside \[0.5, 2.0\]"):
        Effect("x", "g", 0.4, 0.5, 2.0, "-", "src")
    for low, high in ((0.0, 1.0), (-1.0, 1.0), (-1.0, 0.0)):
        with pytest.raises(ValueError, match=rf"effect 'x': a log coordinate needs bounds of "
                                             rf"one sign, got \[{low}, {high}\]"):
            Effect("x", "g", 0.5 * (low + high) or 0.5, low, high, "-", "src")
        Effect("x", "g", 0.5 * (low + high) or 0.5, low, high, "-", "src", log=False)


def test_effect_names_the_unknown_one_and_the_choices():
    assert eff.effect("ktau_wrist") is eff.EFFECTS["ktau_wrist"]
    with pytest.raises(ValueError, match=r"unknown effect 'ktau_base'; choose from \["
                                         r"'coulomb_elbow', "):
        eff.effect("ktau_base")


def test_check_available_refuses_friction_only_without_the_loops_field(monkeypatch):
    assert eff.friction_available()
    eff.check_available(["coulomb_wrist", "ktau_elbow"])
    eff.check_available([])
    with pytest.raises(ValueError, match="unknown effect 'nope'"):
        eff.check_available(["ktau_elbow", "nope"])
    monkeypatch.setattr(eff, "friction_available", lambda: False)
    eff.check_available(["ktau_elbow", "plant_blend", "mode_hz_wrist"])
    with pytest.raises(ValueError, match=r"effect 'viscous_elbow' needs "
                                         r"LoopConfig.joint_friction \(arm joint friction\)"):
        eff.check_available(["ktau_elbow", "viscous_elbow"])


def test_friction_available_reads_the_loop_configs_fields(monkeypatch):
    from types import SimpleNamespace
    monkeypatch.setattr(eff, "config_fields",
                        lambda: [SimpleNamespace(name="plant.kp"),
                                 SimpleNamespace(name="arm.other")])
    assert not eff.friction_available()
    monkeypatch.setattr(eff, "config_fields",
                        lambda: [SimpleNamespace(name="x.joint_friction")])
    assert eff.friction_available()


# A report reference as the sources write them: Table 6.2, Figs. 6.1-6.3, H.1-H.3, App. D,
# section(s) 2.1, 8.2, ch. 6 summary; an optional remark in brackets after it.
_NUM = r"(?:[A-Z]\.)?\d+(?:\.\d+)?(?:-(?:[A-Z]\.)?\d+(?:\.\d+)?)?"
_REF = (rf"(?:(?:Table|Figs?\.|sections?) {_NUM}(?:, {_NUM})*|App\. [A-Z]|"
        rf"ch\. \d+ summary)")
_CITATION = re.compile(rf"{_REF}(?: \((?:{_REF}|[^()]*\b(?:dB|Hz|line)\b[^()]*)\))?")


def _cites(source: str) -> list[str]:
    """The references of a source, "; "-separated, each checked against the grammar."""
    assert isinstance(source, str), source
    parts = source.split("; ")
    for p in parts:
        assert _CITATION.fullmatch(p), (source, p)
    return parts


def test_every_effect_cites_the_report_pages_that_bound_it():
    """The source column of the report's twin_parameters table and of fit's bound error:
    each effect names the table / figures / sections its bounds come from (module
    docstring), in the report's own spelling."""
    built = eff._ktau() + eff._flex() + eff._friction()
    want = {"ktau": ["Table 6.2", "section 6.1 (43 + 72 dB vs 115 dB)"],
            "mode_hz": ["Figs. 6.1-6.3, H.1-H.3", "section 2.4"],
            "mode_part": ["Figs. 6.1-6.3 (peak height over the rigid line)"],
            "coulomb": ["App. D (Figs. D.1-D.3)", "sections 2.1, 8.2"],
            "viscous": ["section 6.1 (4 dB from 1 Hz)", "Figs. 6.1-6.3"]}
    for e in built + [eff.EFFECTS["plant_blend"]]:
        refs = _cites(e.source)
        key = e.name.rsplit("_", 1)[0]
        if key in want:
            assert refs == want[key], e.name
        assert e.source == eff.EFFECTS[e.name].source
    assert _cites(eff.EFFECTS["plant_blend"].source) == ["Table 2.2", "ch. 6 summary"]
    # the grammar refuses what is not a reference of the report
    for bad in ("table 6.2", "FIGS. 6.1-6.3", "XXTable 6.2XX", "section 6.1 (4 db from 1 hz)",
                "app. d (figs. d.1-d.3)"):
        assert not _CITATION.fullmatch(bad), bad


def test_the_physical_effects_carry_their_si_units():
    """Frequencies in Hz (not rad/s), the participation dimensionless, Coulomb torque in
    N m and viscous friction in N m s/rad (eq. 7.2 per joint), as built."""
    units = {"mode_hz": "Hz", "mode_part": "-", "coulomb": "N m", "viscous": "N m s/rad"}
    built = eff._flex() + eff._friction()
    assert len(built) == 12
    for e in built:
        assert e.unit == units[e.name.rsplit("_", 1)[0]], e.name


def test_friction_available_reads_the_last_part_of_a_nested_field_name(monkeypatch):
    from types import SimpleNamespace
    monkeypatch.setattr(eff, "config_fields",
                        lambda: [SimpleNamespace(name="hardware.arm.joint_friction")])
    assert eff.friction_available()
    monkeypatch.setattr(eff, "config_fields",
                        lambda: [SimpleNamespace(name="joint_friction.arm.kp")])
    assert not eff.friction_available()


def test_stribeck_effects_by_hand():
    """The optional peak (module docstring): a fraction in [0, 1] per joint starting at 0 (no
    peak, linear coordinate), one vs [rad/s] from twice the sign's 1e-2 rad/s to a tenth of
    Table 6.4's 5.6 rad/s, log coordinate, starting at 0.1 rad/s; the same as the EFFECTS
    built at import, and the optional effects are exactly these."""
    got = eff._stribeck()
    joints = ("shoulder", "elbow", "wrist")
    assert [e.name for e in got] == [f"stribeck_{n}" for n in joints] + ["stribeck_velocity"]
    for e in got[:3]:
        assert (e.group, e.start, e.low, e.high, e.log) == ("friction", 0.0, 0.0, 1.0, False)
        assert e.unit == "0 no peak (fs = fc) .. 1 fs at the cap of fc"
        assert e.source == "App. D (Figs. D.1-D.3, the push at rest); Fig. 7.1"
    vs = got[3]
    assert (vs.group, vs.unit, vs.log) == ("friction", "rad/s", True)
    assert (vs.start, vs.low, vs.high) == pytest.approx((0.1, 0.02, 0.56), rel=1e-12)
    assert vs.source == "Fig. 7.1; Table 6.4's 5.6 rad/s"
    for e in got:
        _same(e, eff.EFFECTS[e.name])
        assert (e.unit, e.source) == (eff.EFFECTS[e.name].unit, eff.EFFECTS[e.name].source)
    assert eff.OPTIONAL_EFFECTS == tuple(e.name for e in got) + ("stick_slip",) + tuple(
        f"mode_damping_{n}" for n in joints) + tuple(f"wire_{n}" for n in joints)


def test_friction_cap_is_app_d_push_or_the_rk2_cap():
    """min(F R, s 2 eps / (h max_q (M^-1)_jj)): 10 N and 6 N at 0.21 m against one fraction
    s of each joint's RK2 limit on the coupled arm (1.869, 0.324, 0.148 N m)."""
    assert eff.friction_cap("shoulder") == eff.RK2_COULOMB_CAP["shoulder"]  # 2.1 pushed
    assert eff.friction_cap("elbow") == eff.RK2_COULOMB_CAP["elbow"]        # 2.1 pushed
    assert eff.friction_cap("wrist") == eff.RK2_COULOMB_CAP["wrist"]        # 1.26 pushed
    assert eff.RK2_COULOMB_CAP["shoulder"] == pytest.approx(1.8685, abs=1e-4)
    # App. D's push binds where the RK2 cap is above it
    saved = dict(eff.RK2_COULOMB_CAP)
    try:
        eff.RK2_COULOMB_CAP["shoulder"] = 4.0
        assert eff.friction_cap("shoulder") == pytest.approx(2.1, rel=1e-12)
        eff.RK2_COULOMB_CAP["wrist"] = 1.3
        assert eff.friction_cap("wrist") == pytest.approx(1.26, rel=1e-12)
    finally:
        eff.RK2_COULOMB_CAP.update(saved)


