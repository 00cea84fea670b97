"""The flexible model's grid search and its full MIMO check (identification/flexible_fit.py,
section 2.4), on small grids and one or two configurations so that each call takes seconds.

The search (``fit_flexible_model``) is checked against what the full default grid chose
(:data:`~scara_drake.systems.flexible.FITTED_MODES`) and against the rule it states: the
lowest frequency first, then the highest damping, a participation at most
``max_participation`` that puts Table I's PD at 6 dB, and the chapter-6 and App. J loops
within ``peak_slack_db`` of their rigid peaks. The numbers the rule turns on (measured once
with :func:`joint_loop` and :func:`participation_for_limit`, nominal robot):

* elbow 75 Hz / 0.01: c = -0.316, App. J's decentralised peak 6.40 dB against the rigid
  3.33 dB + 3 dB: refused by the default slack by 0.07 dB, accepted with 3.1 dB;
* elbow 80 Hz / 0.02: c = -0.687, stable, within the slack: refused only by
  ``max_participation`` 0.5;
* elbow 80 Hz / 0.01: c = -0.353, the fitted mode; 85 Hz / 0.01 also passes (c = -0.376);
* wrist 85 Hz / 0.01: c = -0.109, the fitted mode; 80 Hz does not pass.

The check (``check_flexible_model``) is compared with the per-joint SISO loops of the same
module. With a model error of 0 the decoupler is the robot's, so each decoupled MIMO loop is
close to the joint's rigid 1/s^2 plus its modes scaled by M_jj(q) / J_ref (a mode is driven
by the joint's torque M(q) u, so the other joints' commands reach it through M's
off-diagonal terms); App. J's decentralised loop has no decoupler, and its SISO version
keeps (M^-1)_jj / s^2 of the coupled plant. On the rows compared here (each the worst of the
two configurations) the MIMO peaks agree with the SISO ones within 0.05 dB (measured: 0.031
dB at most, the chapter-6 PD's elbow; the decentralised elbow at [45,45,45], not its row's
worst, differs by 0.049 dB).
"""

from __future__ import annotations

import functools
import math

import numpy as np
import pytest

from scara_drake.analysis.loops import CONFIGURATIONS
from scara_drake.gains import DECENTRALIZED_GAINS, FINAL_GAINS, REPORT_GAINS
from scara_drake.identification.flexible_fit import (
    check_flexible_model,
    fit_flexible_model,
    joint_loop,
)
from scara_drake.parameters import REVOLUTE_JOINTS
from scara_drake.systems.flexible import (
    FITTED_MODES,
    TABLE_I_MODES,
    FlexibleMode,
    fitted_flexible_model,
    table_i_flexible_model,
)

EXT = CONFIGURATIONS["extended"]
TWO = {"extended": EXT, "[45,45,45]": CONFIGURATIONS["[45,45,45]"]}


@functools.cache
def extended_check(model_error: float | None = None):
    """check_flexible_model of the fitted model at the extended configuration (model_error
    None: the default, App. G's 7 %), computed once per process: several tests here and in
    tests/test_identification_flexible_fit_inputs.py read the same check (it does not use
    the fitter's grid that dense_joint_loop patches)."""
    kw = {} if model_error is None else {"model_error": model_error}
    return check_flexible_model(fitted_flexible_model(), configurations={"extended": EXT}, **kw)


def _siso_peaks(outer_loop: str, gains, q, modes=FITTED_MODES) -> np.ndarray:
    return np.array([joint_loop(outer_loop, gains, j, q, modes[n])[1]
                     for j, n in enumerate(REVOLUTE_JOINTS)])


@pytest.fixture
def dense_joint_loop(monkeypatch):
    """joint_loop's peaks on 30000 log points (steps of 2.8e-4 relative, a seventieth of a
    mode's half-power band at zeta = 0.01; these loops' peaks within 3.3e-4 dB of 100000
    points', the grid until 2026-12-24, 4 s slower): the loop's true peak to well inside
    the 1e-3 dB compared, where the fitter's 3000 points read up to 0.1 dB low (the
    elbow's final PD: 8.248 against 8.346 dB)."""
    import scara_drake.identification.flexible_fit as ff
    from scara_drake.lti.model import freqs_log
    monkeypatch.setattr(ff, "_F", freqs_log(0.1, 499.5, 30000))


def test_a_grid_through_the_fitted_modes_gives_them_back():
    got = fit_flexible_model(freqs_hz=(80, 85), dampings=(0.01,))
    assert got == FITTED_MODES
    # the shoulder keeps Table I's modes (they satisfy (T), (F), (J)); the others keep
    # Table I's collocated mode behind the new first one
    assert got["shoulder"] == TABLE_I_MODES["shoulder"]
    for name in ("elbow", "wrist"):
        assert got[name][1:] == TABLE_I_MODES[name][1:]
        assert got[name][0] != TABLE_I_MODES[name][0]
    # (T): the chosen participation (rounded to 3 decimals) puts Table I's PD at 6 dB
    for j, name in enumerate(REVOLUTE_JOINTS):
        ok, peak = joint_loop("pd", REPORT_GAINS["pd"], j, EXT, got[name])
        assert ok and peak == pytest.approx(6.0, abs=0.05)


def test_the_slack_admits_a_lower_mode_and_the_search_takes_the_lowest():
    got = fit_flexible_model(freqs_hz=(75, 80, 85), dampings=(0.01,), peak_slack_db=3.1)
    assert got["elbow"][0] == FlexibleMode(75.0, 0.01, -0.316)
    assert got["wrist"] == FITTED_MODES["wrist"]
    assert got["shoulder"] == TABLE_I_MODES["shoulder"]
    # the same grid with the default slack: 75 Hz is refused, the search goes on to 80 Hz
    # (measured: App. J's elbow peak 6.40 dB, 0.07 dB over the rigid peak + 3 dB)
    _, dec = joint_loop("decentralized", DECENTRALIZED_GAINS, 1, EXT,
                        [(75.0, 0.01, -0.316), *TABLE_I_MODES["elbow"][1:]])
    _, rigid = joint_loop("decentralized", DECENTRALIZED_GAINS, 1, EXT, [])
    assert 3.0 < dec - rigid < 3.1


def test_the_largest_participation_decides_between_two_dampings():
    got = fit_flexible_model(freqs_hz=(80, 85), dampings=(0.02, 0.01), max_participation=0.7)
    # the higher damping first: 80 Hz / 0.02 needs c = -0.687, allowed by 0.7 ...
    assert got["elbow"][0] == FlexibleMode(80.0, 0.02, -0.687)
    assert got["wrist"] == FITTED_MODES["wrist"]
    # ... and refused by the default 0.5, which leaves the lighter damped 80 Hz / 0.01
    assert fit_flexible_model(freqs_hz=(80,), dampings=(0.02, 0.01),
                              max_participation=0.5, peak_slack_db=100.0)["elbow"][0] \
        == FITTED_MODES["elbow"][0]


def test_no_candidate_on_the_grid_names_the_joint():
    # 20 Hz: the participation that puts Table I's PD at 6 dB destabilises the chapter-6 elbow
    with pytest.raises(ValueError, match=r"the elbow on the grid"):
        fit_flexible_model(freqs_hz=(20,), dampings=(0.03,))
    # no joint keeps its Table I modes with a negative slack: the first joint is named
    with pytest.raises(ValueError, match=r"the shoulder on the grid"):
        fit_flexible_model(freqs_hz=(20,), dampings=(0.03,), peak_slack_db=-1.0)


def test_check_with_no_model_error_is_the_siso_analysis(dense_joint_loop):
    check = check_flexible_model(fitted_flexible_model(), model_error=0.0, configurations=TWO)
    assert set(check.final_stable) == set(TWO) == set(check.decentralized_stable)
    assert all(check.final_stable.values()) and all(check.final_worst_case_stable.values())
    assert all(check.decentralized_stable.values())
    # each row is the worst over the two configurations of that loop's per-joint peaks
    final = np.maximum(*[_siso_peaks("pd", FINAL_GAINS, q) for q in TWO.values()])
    dec = np.maximum(*[_siso_peaks("decentralized", DECENTRALIZED_GAINS, q)
                       for q in TWO.values()])
    oc = np.maximum(*[_siso_peaks("observer_corrector", REPORT_GAINS["observer_corrector"], q)
                      for q in TWO.values()])
    lp = np.maximum(*[_siso_peaks("pd_lowpass", REPORT_GAINS["pd_lowpass"], q)
                      for q in TWO.values()])
    np.testing.assert_allclose(check.final_peak_db, final, atol=1e-3)
    np.testing.assert_allclose(check.decentralized_peak_db, dec, atol=1e-3)
    np.testing.assert_allclose(check.observer_corrector_peak_db, oc, atol=1e-3)
    np.testing.assert_allclose(check.pd_lowpass_peak_db, lp, atol=1e-3)
    # the elbow's worst final-gain peak is the extended one (8.35 dB against 6.26 dB)
    assert check.final_peak_db[1] > 8.0
    assert all(isinstance(v, float) for v in check.final_peak_db)


def test_check_of_the_fitted_model_meets_the_facts():
    check = extended_check()
    # (T): the 7 % worst-case tuner's largest 6 dB PD within 15 % of Table I's
    rep = REPORT_GAINS["pd"].wd_hz
    assert check.table_i_limit_ok
    np.testing.assert_allclose(check.tuned_pd_wd_hz, rep, rtol=0.15)
    assert check.tuned_pd_wd_hz == tuple(check.details["tune"].gains.wd_hz)
    # (F), (J), (O) -- and the PD + lowpass above 6 dB, as the module docstring says
    assert check.final_stable == {"extended": True} == check.final_worst_case_stable
    assert check.decentralized_stable == {"extended": True}
    assert max(check.observer_corrector_peak_db) <= 6.0 < max(check.pd_lowpass_peak_db)
    assert check.passed
    # the 7 % worst-case decoupler moves the observer-corrector's peaks off the nominal ones
    nominal = _siso_peaks("observer_corrector", REPORT_GAINS["observer_corrector"], EXT)
    assert np.max(np.abs(np.array(check.observer_corrector_peak_db) - nominal)) > 0.1
    # the final-gain row is the worst of the nominal and the worst-case decoupler
    assert np.all(np.array(check.final_peak_db) >= _siso_peaks("pd", FINAL_GAINS, EXT) - 0.05)


def test_check_of_table_i_modes_fails_on_the_robots_gains():
    # (F) fails on Table I's 27 Hz elbow mode, (J) on its 80 Hz wrist mode (module docstring)
    check = check_flexible_model(table_i_flexible_model(), configurations={"extended": EXT},
                                 tune_iterations=12)
    assert check.table_i_limit_ok
    assert check.final_stable == {"extended": False} == check.final_worst_case_stable
    assert check.decentralized_stable == {"extended": False}
    assert all(math.isinf(v) for v in check.final_peak_db + check.decentralized_peak_db)
    assert not check.passed


def test_too_few_tuning_iterations_miss_table_i():
    check = check_flexible_model(fitted_flexible_model(), configurations={"extended": EXT},
                                 tune_iterations=3)
    # measured: 2.02 / 0.82 / 2.53 Hz after three iterations, 3.06 / 1.18 / 4.34 after twelve
    assert all(w < 0.85 * r for w, r in zip(check.tuned_pd_wd_hz, REPORT_GAINS["pd"].wd_hz,
                                            strict=True))
    assert not check.table_i_limit_ok and not check.passed

