"""Tests for the surviving mutants of scara_drake/calibration/twin.py (issue 26,
docs/mutation.md).

They live apart from tests/test_calibration.py so that mutmut re-tests only the survivors
when tests are added here.
"""

from __future__ import annotations

import math
import tomllib

import numpy as np
import pytest

from scara_drake.calibration import twin
from scara_drake.calibration.effects import EFFECTS, friction_cap
from scara_drake.constants import KTAU2DAC_FINAL
from scara_drake.dynamics import mass_matrix
from scara_drake.systems.flexible import FITTED_MODES, FlexibleMode

# twin.toml as shipped (scripts/fit_twin.py, docs/calibration.md): never refitted here


def test_write_then_load_gives_back_values_errors_and_info(tmp_path):
    values = {"ktau_wrist": 1.0123456789012345, "plant_blend": 0.25, "coulomb_elbow": 0.0}
    errors = {"ktau_wrist": 0.0125, "plant_blend": math.inf}
    info = {"cost": 12.5, "n_targets": 27, "status": 'the "gtol" test \\ passed',
            "note": "±2.1 N m", "wall_time_s": np.float64(3.25), "converged": True,
            "refitted": np.bool_(False)}
    path = tmp_path / "twin.toml"
    twin.write_twin(path, values, errors, info)
    text = path.read_bytes().decode("utf-8")
    assert text.endswith("\n") and "±2.1 N m" in text
    got = twin.load_twin(path)
    assert got["values"] == values and got["standard_errors"] == errors
    assert got["info"] == {**info, "wall_time_s": 3.25}
    assert type(got["info"]["n_targets"]) is int and got["info"]["converged"] is True
    assert got["info"]["refitted"] is False
    assert list(got) == ["info", "values", "standard_errors"]


def test_an_info_entry_toml_cannot_hold_is_named(tmp_path):
    with pytest.raises(ValueError, match=r"info 'runs': .*\[1, 2\]"):
        twin.write_twin(tmp_path / "t.toml", {}, {}, {"runs": [1, 2]})
    assert not (tmp_path / "t.toml").exists()


def test_the_shipped_twin_loads_with_its_three_tables(tmp_path):
    data = twin.load_twin()
    # the shipped fit is of the default effects (all but the optional Stribeck peak) to the
    # fitted targets (docs/calibration.md)
    from scara_drake.calibration import DEFAULT_FIT_EFFECTS, FIT_TARGETS

    info = data["info"]
    assert (info["n_parameters"], info["n_targets"]) == (len(DEFAULT_FIT_EFFECTS),
                                                         len(FIT_TARGETS))
    assert len(DEFAULT_FIT_EFFECTS) == len(EFFECTS) - 11 == 16   # 11 optional effects
    assert isinstance(info["n_evaluations"], int) \
        and info["n_evaluations"] > len(DEFAULT_FIT_EFFECTS)
    assert math.isfinite(info["cost"]) and info["cost"] > 0
    assert isinstance(info["status"], str) and info["status"]
    assert set(data["values"]) == set(DEFAULT_FIT_EFFECTS)
    assert set(data["standard_errors"]) == set(DEFAULT_FIT_EFFECTS)
    for k, v in data["values"].items():
        assert EFFECTS[k].low <= v <= EFFECTS[k].high, k
    assert tomllib.loads(twin.TWIN_FILE.read_text(encoding="utf-8")) == data
    # written again by write_twin, it reads back the same
    twin.write_twin(tmp_path / "again.toml", data["values"], data["standard_errors"],
                    data["info"])
    assert twin.load_twin(tmp_path / "again.toml") == data


@pytest.mark.parametrize("missing", ["info", "values", "standard_errors"])
def test_a_twin_file_without_a_table_is_named(tmp_path, missing):
    path = tmp_path / "bad.toml"
    twin.write_twin(path, {"plant_blend": 0.5}, {"plant_blend": 0.1}, {"cost": 1.0})
    text = path.read_text(encoding="utf-8").replace(f"[{missing}]", "[other]")
    path.write_text(text, encoding="utf-8")
    with pytest.raises(ValueError, match=rf"bad.toml: missing table \[{missing}\]"):
        twin.load_twin(path)


def test_a_twin_file_with_a_bad_value_is_named(tmp_path):
    path = tmp_path / "bad.toml"
    twin.write_twin(path, {"plant_blend": math.nan}, {}, {})
    with pytest.raises(ValueError, match=r"effect 'plant_blend' must be a finite number, got "
                                         r"nan"):
        twin.load_twin(path)
    twin.write_twin(path, {"mode_hz_base": 30.0}, {}, {})
    with pytest.raises(ValueError, match=r"unknown effect\(s\) \['mode_hz_base'\]"):
        twin.load_twin(path)


@pytest.mark.parametrize("bad", [math.nan, math.inf, "1.0", None])
def test_a_non_finite_effect_value_is_named(bad):
    with pytest.raises(ValueError, match=rf"effect 'ktau_elbow' must be a finite number, got "
                                         rf"{bad!r}"):
        twin.options_for({"ktau_elbow": bad})


def test_every_unknown_effect_is_named_at_once():
    with pytest.raises(ValueError, match=r"unknown effect\(s\) \['ktau_base', 'zeta'\]; choose "
                                         r"from \['coulomb_elbow'"):
        twin.options_for({"zeta": 1.0, "ktau_elbow": 1.0, "ktau_base": 1.0})


def test_no_values_is_every_effect_at_its_start():
    a, b = twin.options_for(), twin.options_for({})
    start = (EFFECTS["ktau_shoulder"].start, EFFECTS["ktau_elbow"].start,
             EFFECTS["ktau_wrist"].start)
    want = tuple(s * k for s, k in zip(start, KTAU2DAC_FINAL, strict=True))
    assert a["ktau2dac_amplifier"] == pytest.approx(want, rel=1e-12)
    assert a["ktau2dac_amplifier"] == pytest.approx((131.0, 283.0, 408.0), rel=1e-12)
    assert b["ktau2dac_amplifier"] == a["ktau2dac_amplifier"]
    assert a["joint_friction"].fc == tuple(EFFECTS[f"coulomb_{n}"].start
                                           for n in ("shoulder", "elbow", "wrist"))


def test_dac_gain_is_the_controllers_ktau2dac_over_the_amplifiers():
    """Table 6.2: the amplifier's measured 131 / 283 / 408 counts per N m against the
    controller's final 131 / 283 / 356 deliver 1, 1, 356 / 408 of the commanded torque."""
    np.testing.assert_allclose(twin.dac_gain(), [1.0, 1.0, 356.0 / 408.0], rtol=1e-12)
    np.testing.assert_allclose(twin.dac_gain({}), twin.dac_gain(), rtol=0)
    g = twin.dac_gain({"ktau_wrist": 1.25, "ktau_shoulder": 0.8})
    np.testing.assert_allclose(g, [1.25, 1.0, 0.8], rtol=1e-12)
    amp = twin.options_for({"ktau_wrist": 1.25, "ktau_shoulder": 0.8})["ktau2dac_amplifier"]
    np.testing.assert_allclose(g * np.array(amp), KTAU2DAC_FINAL, rtol=1e-12)
    with pytest.raises(ValueError, match="unknown effect"):
        twin.dac_gain({"ktau_base": 1.0})


@pytest.mark.parametrize("blend", [0.0, 0.6, 1.0])
def test_the_modes_refer_to_the_twins_own_extended_inertia(blend):
    """The first mode of each joint carries the fitted frequency and participation with the
    fitted damping; the reference inertias are M_jj of the twin's plant (the Table 2.2 blend)
    at the extended configuration q = (pi, pi, pi), not of the nominal arm."""
    v = {"plant_blend": blend, "mode_hz_elbow": 50.0, "mode_part_elbow": -0.2}
    opts = twin.options_for(v)
    M = mass_matrix(np.full(3, math.pi), opts["plant_params"].bps())
    ref = opts["flexible"].reference_inertia
    assert [ref[n] for n in ("shoulder", "elbow", "wrist")] == pytest.approx(np.diag(M),
                                                                             rel=1e-12)
    modes = opts["flexible"].modes
    assert modes["elbow"][0] == FlexibleMode(50.0, FITTED_MODES["elbow"][0].damping, -0.2)
    assert modes["elbow"][1:] == FITTED_MODES["elbow"][1:]


def test_the_blend_moves_the_reference_inertia():
    """SolidEdge (0) and spectra-fit (1) columns of Table 2.2 differ in M_11 at the extended
    configuration: 1.0835 against 1.0929 kg m^2."""
    r0 = twin.options_for({"plant_blend": 0.0})["flexible"].reference_inertia
    r1 = twin.options_for({"plant_blend": 1.0})["flexible"].reference_inertia
    assert r0["shoulder"] == pytest.approx(1.0835, abs=1e-4)
    assert r1["shoulder"] == pytest.approx(1.0929, abs=1e-4)
    assert r0["elbow"] == pytest.approx(0.2845, abs=1e-4)


def test_twin_config_defaults_to_motion_7_under_the_pd_loop():
    cfg = twin.twin_config()
    assert cfg.outer_loop == "pd" and cfg.motion == 7
    amp = twin.twin_options()["ktau2dac_amplifier"]
    assert cfg.hardware.ktau2dac_amplifier == pytest.approx(tuple(amp), rel=1e-12)
    cfg = twin.twin_config("observer_corrector", 4)
    assert cfg.outer_loop == "observer_corrector" and cfg.motion == 4


def _friction_values(**stribeck):
    """Every effect at its start (no peak), Coulomb levels 1.0, 0.2, 0.1 N m, the given
    Stribeck fractions and velocity."""
    v = {e.name: e.start for e in EFFECTS.values()}
    v.update(coulomb_shoulder=1.0, coulomb_elbow=0.2, coulomb_wrist=0.1)
    v.update(stribeck)
    return v


def test_the_stribeck_fractions_place_fs_between_fc_and_the_cap():
    """fs = fc + stribeck (cap - fc), caps 1.869, 0.324, 0.148 N m (the RK2 caps on the
    coupled arm), one vs for the three joints; 0 everywhere is no peak at all."""
    f = twin._friction(_friction_values(stribeck_shoulder=0.25, stribeck_elbow=0.0,
                                        stribeck_wrist=1.0, stribeck_velocity=0.2))
    assert f.fc == (1.0, 0.2, 0.1)
    fs, vs = f.stribeck
    np.testing.assert_allclose(fs, [1.0 + 0.25 * (friction_cap("shoulder") - 1.0), 0.2,
                                    friction_cap("wrist")], rtol=1e-12)
    assert fs[0] == pytest.approx(1.0 + 0.25 * 0.8685, abs=1e-4)
    assert vs == (0.2, 0.2, 0.2)
    assert f.fv == tuple(EFFECTS[f"viscous_{n}"].start for n in ("shoulder", "elbow", "wrist"))
    # the elbow alone at its cap: the other two joints' fs stay their fc
    f = twin._friction(_friction_values(stribeck_elbow=1.0, stribeck_velocity=0.05))
    np.testing.assert_allclose(f.stribeck[0], [1.0, friction_cap("elbow"), 0.1], rtol=1e-12)
    assert friction_cap("elbow") == pytest.approx(0.3238, abs=1e-4)
    assert f.stribeck[1] == (0.05, 0.05, 0.05)
    assert twin._friction(_friction_values()).stribeck is None


def test_a_stribeck_fraction_outside_zero_to_one_is_named():
    for x in (0.0, 1.0):
        twin._friction(_friction_values(stribeck_wrist=x))
    for x in (-1e-9, 1.0 + 1e-9, 1.5):
        with pytest.raises(ValueError) as err:
            twin._friction(_friction_values(stribeck_elbow=x))
        assert str(err.value) == ("effect 'stribeck_elbow' (the static friction between fc, "
                                  f"0, and the cap of fc, 1) must be in [0, 1], got {x!r}")
