"""Tests written for the surviving mutants of identification/flexible_fit.py
(docs/mutation.md).

The per-joint plant is checked against its transfer function written out (section 2.4:
the rigid 1/s^2, or (M^-1)_jj / s^2 for the decentralised loop, plus each mode
c s_j / J_ref / (s^2 + 2 zeta w s + w^2) with s_j = M_jj(q) or 1); the rigid loop's
sensitivity peak against the modified z-transform of a ZOH double integrator with the
computation delay; the participation search against the 6 dB limit it solves for.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from scara_drake import ScaraParameters, constants
from scara_drake.analysis.loops import CONFIGURATIONS, outer_loop_controller, scaled_gains
from scara_drake.dynamics import mass_matrix
from scara_drake.gains import DECENTRALIZED_GAINS, FINAL_GAINS, REPORT_GAINS
from scara_drake.identification.flexible_fit import (
    FlexibleModelCheck,
    _siso_plant,
    joint_loop,
    participation_for_limit,
    scan_first_mode,
)
from scara_drake.systems.flexible import TABLE_I_MODES, FlexibleMode

T = constants.SERVO_PERIOD_S
EXT = CONFIGURATIONS["extended"]
Q = (0.3, 1.2, -0.7)
MODES = [(60.0, 0.02, -0.25), (150.0, 0.03, 0.4)]


@pytest.mark.parametrize("decentralized", [False, True])
def test_siso_plant_is_the_rigid_part_plus_the_scaled_modes(decentralized):
    p = ScaraParameters.nominal().with_payload(1.0, 0.05)
    M = mass_matrix(np.array(Q), p.bps())
    j_ref = mass_matrix(np.array([math.pi] * 3), p.bps())[1, 1]
    f = np.array([3.0, 40.0, 60.0, 100.0, 151.0])
    s = 2j * np.pi * f
    if decentralized:
        rigid, scale = np.linalg.inv(M)[1, 1], 1.0
    else:
        rigid, scale = 1.0, M[1, 1]
    G = rigid / s ** 2
    for fm, z, c in MODES:
        w = 2 * np.pi * fm
        G = G + c * scale / j_ref / (s * s + 2 * z * w * s + w * w)
    P = _siso_plant(1, np.array(Q), MODES, p, decentralized)
    assert P.A.shape == (6, 6) and P.dt is None
    np.testing.assert_allclose(P.frf(f)[:, 0, 0], G, rtol=1e-10)
    assert abs(M[1, 1] / j_ref - 1) > 0.05 and abs(np.linalg.inv(M)[1, 1] - 1) > 0.05


def _rigid_peak_by_hand(outer_loop, gains, joint, delay_s, f):
    """Sensitivity peak [dB] of C(z) around T^2/2 (m^2 z^2 + (1 + 2m - 2m^2) z +
    (1 - m)^2) / (z (z - 1)^2), m = 1 - delay / T: the ZOH double integrator with the
    computation delay (modified z-transform), behind a perfect decoupler."""
    z = np.exp(2j * np.pi * f * T)
    m = 1.0 - delay_s / T
    P = T * T / 2 * (m * m * z * z + (1 + 2 * m - 2 * m * m) * z + (1 - m) ** 2) \
        / (z * (z - 1) ** 2)
    C = outer_loop_controller(outer_loop, gains, T).select(outputs=[joint],
                                                           inputs=[joint]).frf(f)[:, 0, 0]
    return float(np.max(-20 * np.log10(np.abs(1 - C * P))))


@pytest.mark.parametrize("joint", [0, 2])
def test_rigid_loop_peak_against_the_modified_z_transform(joint):
    f = np.geomspace(0.1, 499.5, 3000)
    g = REPORT_GAINS["pd"]
    for delay in (constants.COMPUTATION_DELAY_S, 0.0, 0.6e-3):
        stable, peak = joint_loop("pd", g, joint, EXT, [], delay_s=delay)
        assert stable
        assert peak == pytest.approx(_rigid_peak_by_hand("pd", g, joint, delay, f), abs=2e-3)
    # the default delay is the computation delay of App. M
    assert joint_loop("pd", g, joint, EXT, []) == joint_loop(
        "pd", g, joint, EXT, [], delay_s=constants.COMPUTATION_DELAY_S)
    # and the rigid loop alone is far from the 6 dB rule (below 1 dB)
    assert 0.2 < joint_loop("pd", g, joint, EXT, [])[1] < 1.0


def test_mode_tuples_and_flexible_modes_give_the_same_loop_and_unstable_is_inf():
    modes = TABLE_I_MODES["elbow"]
    as_tuples = [(m.freq_hz, m.damping, m.participation) for m in modes]
    as_ints = [(27, 0.03, -0.3), (140, 0.02, 0.6)]
    a = joint_loop("pd", REPORT_GAINS["pd"], 1, EXT, modes)
    assert a == joint_loop("pd", REPORT_GAINS["pd"], 1, EXT, as_tuples)
    assert a == joint_loop("pd", REPORT_GAINS["pd"], 1, EXT, as_ints)
    assert a[0] and 5.0 < a[1] < 7.0
    # the Table I elbow mode with the chapter-6 gains: unstable, peak +inf
    assert joint_loop("pd", FINAL_GAINS, 1, EXT, modes) == (False, math.inf)
    # a heavier robot's own masses are used when given (the mode scales with M_jj(q))
    heavy = ScaraParameters.nominal().with_payload(3.0, 0.1)
    b = joint_loop("pd", REPORT_GAINS["pd"], 1, (0.0, 0.5, 0.0), modes, params=heavy)
    c = joint_loop("pd", REPORT_GAINS["pd"], 1, (0.0, 0.5, 0.0), modes)
    assert b[1] != pytest.approx(c[1], abs=1e-3)


def _ti_peak(joint, modes):
    g = scaled_gains("pd", REPORT_GAINS["pd"], joint, 1.0)
    return joint_loop("pd", g, joint, EXT, modes)[1]


def test_participation_puts_table_i_pd_at_the_limit():
    coll = TABLE_I_MODES["elbow"][1:]
    c = participation_for_limit(1, 30.0, 0.03, other_modes=coll)
    assert -0.95 < c < -1e-4
    rest = [(m.freq_hz, m.damping, m.participation) for m in coll]
    # the bisection's 16 halvings of (-0.95, -1e-4): c within 1.5e-5 on the safe side
    assert _ti_peak(1, [(30.0, 0.03, c), *rest]) <= 6.0
    assert _ti_peak(1, [(30.0, 0.03, c - 3e-5), *rest]) > 6.0
    # another limit gives another participation, a weaker mode for a tighter rule
    c5 = participation_for_limit(1, 30.0, 0.03, other_modes=coll, limit_db=5.0)
    assert _ti_peak(1, [(30.0, 0.03, c5), *rest]) == pytest.approx(5.0, abs=0.01)
    assert abs(c5) < abs(c)
    # below the rigid loop's own peak (0.16 dB) no participation helps: 0.0; a mode far
    # above the
    # loop cannot reach the limit: None
    assert participation_for_limit(1, 30.0, 0.03, other_modes=coll, limit_db=0.1) == 0.0
    assert participation_for_limit(1, 400.0, 0.03, other_modes=coll) is None
    # the search covers -0.95 < c < 0 (the docstring's range): at 70 Hz c = -0.95 gives
    # 6.8 dB, so a c inside it reaches 6 dB; at 80 Hz it gives 5.4 dB and only c = -1.2
    # would reach it (7.4 dB): None
    c70 = participation_for_limit(1, 70.0, 0.03, other_modes=coll)
    assert -0.95 < c70 < -0.7
    assert _ti_peak(1, [(70.0, 0.03, c70), *rest]) == pytest.approx(6.0, abs=0.01)
    assert _ti_peak(1, [(70.0, 0.03, -0.95), *rest]) < 7.0
    assert participation_for_limit(1, 80.0, 0.03, other_modes=coll) is None
    assert _ti_peak(1, [(80.0, 0.03, -1.2), *rest]) > 6.0
    # without the collocated mode the answer changes
    assert participation_for_limit(1, 30.0, 0.03) != c


def test_scan_rows_against_the_loops_they_summarise():
    coll = TABLE_I_MODES["elbow"][1:]
    # damping outer, frequency inner; modes too high for the limit: no participation
    far = scan_first_mode("elbow", [400.0, 450.0], [0.03, 0.02])
    assert [(r.freq_hz, r.damping) for r in far] == [(400.0, 0.03), (450.0, 0.03),
                                                     (400.0, 0.02), (450.0, 0.02)]
    for r in far:
        assert r.joint == "elbow"
        assert r.participation is None and r.final_stable is False and \
            r.decentralized_stable is False
        assert math.isnan(r.final_peak_db) and math.isnan(r.decentralized_peak_db) \
            and math.isnan(r.observer_corrector_peak_db)
    rows = scan_first_mode(1, [27.0], [0.03])
    r = rows[0]
    assert (r.freq_hz, r.damping) == (27.0, 0.03)
    assert r.joint == "elbow"
    assert r.participation == participation_for_limit(1, 27.0, 0.03, other_modes=coll)
    assert r.participation == pytest.approx(-0.30, abs=0.02)
    modes = [(27.0, 0.03, r.participation), *coll]
    fin = [joint_loop("pd", FINAL_GAINS, 1, q, modes) for q in CONFIGURATIONS.values()]
    dec = [joint_loop("decentralized", DECENTRALIZED_GAINS, 1, q, modes)
           for q in CONFIGURATIONS.values()]
    oc = [joint_loop("observer_corrector", REPORT_GAINS["observer_corrector"], 1, q, modes)
          for q in CONFIGURATIONS.values()]
    assert r.final_stable == all(s for s, _ in fin) is False
    assert r.final_peak_db == max(m for _, m in fin) == math.inf
    assert r.decentralized_stable == all(s for s, _ in dec)
    assert r.decentralized_peak_db == max(m for _, m in dec)
    assert r.observer_corrector_peak_db == max(m for _, m in oc) < 6.0
    # other modes given: one that alone breaks Table I's limit leaves nothing to the
    # first mode (participation 0), where Table I's collocated mode leaves it unreachable
    strong = scan_first_mode(1, [400.0], [0.03], collocated=[(30.0, 0.03, -0.5)])
    assert strong[0].participation == 0.0 and not strong[0].final_stable


def _check(wd=(3.2, 1.3, 4.0), oc=(5.0, 5.0, 5.0), fin=True, fin_wc=True, dec=True):
    return FlexibleModelCheck(
        tuned_pd_wd_hz=wd, final_stable={"a": True, "b": fin},
        final_worst_case_stable={"a": fin_wc}, decentralized_stable={"a": dec, "b": True},
        final_peak_db=(1.0, 2.0, 3.0), decentralized_peak_db=(4.0, 5.0, 6.0),
        observer_corrector_peak_db=oc, pd_lowpass_peak_db=(7.0, 6.0, 5.0))


def test_check_verdicts_and_rows():
    ok = _check()
    assert ok.table_i_limit_ok and ok.passed and ok.details == {}
    # 15 % around Table I's 3.2 / 1.3 / 4.0 Hz, per joint
    assert _check(wd=(3.2 * 1.14, 1.3 * 0.86, 4.0)).table_i_limit_ok
    assert not _check(wd=(3.2 * 1.16, 1.3, 4.0)).table_i_limit_ok
    assert not _check(wd=(3.2, 1.3 * 0.84, 4.0)).table_i_limit_ok
    assert not _check(wd=(3.2, 1.3, 4.0 * 1.16)).passed
    for bad in (dict(fin=False), dict(fin_wc=False), dict(dec=False),
                dict(oc=(5.0, 6.01, 5.0))):
        assert not _check(**bad).passed, bad
    assert _check(oc=(6.0, 6.0, 6.0)).passed
    rows = ok.rows()
    assert [r[0][:3] for r in rows] == ["(T)", "(F)", "(J)", "(O)", "Tab"]
    assert rows[0][1:] == [3.2, 1.3, 4.0, "3.2 / 1.3 / 4.0", True]
    assert rows[1][1:] == [1.0, 2.0, 3.0, "stable on the robot", True]
    assert rows[2][1:] == [4.0, 5.0, 6.0, "stable, all configurations", True]
    assert rows[3][1:] == [5.0, 5.0, 5.0, "<= 6", True]
    assert rows[4][1:] == [7.0, 6.0, 5.0, "<= 6", False]
    assert _check(fin_wc=False).rows()[1][-1] is False
    assert _check(fin=False).rows()[1][-1] is False
    assert _check(dec=False).rows()[2][-1] is False
    assert _check(oc=(6.5, 1.0, 1.0)).rows()[3][-1] is False
    assert _check(oc=(6.0, 1.0, 1.0)).rows()[3][-1] is True
    assert dataclasses.replace(ok, pd_lowpass_peak_db=(6.0, 5.0, 1.0)).rows()[4][-1] is True
    assert FlexibleMode(80.0, 0.01, -0.353).freq_hz == 80.0


def test_scan_uses_the_robot_it_is_given():
    # the participation is found at the extended configuration, where a mode's scale
    # M_jj(q) / J_ref is 1 for any robot; the other configurations' loops (final, App. J,
    # observer-corrector) see the heavier robot's own M_jj(q) / J_ref and M^-1
    heavy = ScaraParameters.nominal().with_payload(3.0, 0.1)
    coll = [(m.freq_hz, m.damping, m.participation) for m in TABLE_I_MODES["elbow"][1:]]
    r = scan_first_mode(1, [70.0], [0.03], params=heavy)[0]
    modes = [(70.0, 0.03, r.participation), *coll]
    qs = list(CONFIGURATIONS.values())
    fin = [joint_loop("pd", FINAL_GAINS, 1, q, modes, params=heavy) for q in qs]
    dec = [joint_loop("decentralized", DECENTRALIZED_GAINS, 1, q, modes, params=heavy)
           for q in qs]
    oc = [joint_loop("observer_corrector", REPORT_GAINS["observer_corrector"], 1, q,
                     modes, params=heavy) for q in qs]
    assert (r.final_stable, r.final_peak_db) == (all(s for s, _ in fin),
                                                 max(m for _, m in fin))
    assert (r.decentralized_stable, r.decentralized_peak_db) == (
        all(s for s, _ in dec), max(m for _, m in dec))
    assert r.observer_corrector_peak_db == max(m for _, m in oc)
    nominal = [joint_loop("decentralized", DECENTRALIZED_GAINS, 1, q, modes) for q in qs]
    assert max(m for _, m in nominal) != r.decentralized_peak_db
    assert math.isfinite(r.final_peak_db) or math.isfinite(r.decentralized_peak_db)
