"""Sampled-data loop analysis against independent derivations and the simulation."""

import math

import numpy as np
import pytest

from scara_drake import build_closed_loop, simulate
from scara_drake.analysis.loops import (
    CONFIGURATIONS,
    check_requirements,
    open_loop,
    scaled_gains,
    tune,
)
from scara_drake.gains import OuterLoopGains
from scara_drake.systems.flexible import table_i_flexible_model
from scara_drake.trajectory import PointToPoint

T = 1e-3
F = np.geomspace(0.5, 450.0, 300)


def _pd_backward(kp, kd, z):
    return kp + kd * (1 - 1 / z) / T


def _double_integrator_delayed(z, tc):
    """Discrete response of 1/s^2 behind a ZOH whose output starts tc after the sample,
    from its impulse response y_1 = (T - tc)^2 / 2, y_k = T (k T - tc - T/2), k >= 2."""
    zi = 1 / z
    s_k = zi**2 * (2 - zi) / (1 - zi) ** 2          # sum_{k>=2} k z^-k
    s_1 = zi**2 / (1 - zi)                           # sum_{k>=2} z^-k
    return (T - tc) ** 2 / 2 * zi + T * (T * s_k - (tc + T / 2) * s_1)


@pytest.mark.parametrize("tc", [0.0, 5 / 24 * 1e-3])
def test_pd_loop_equals_hand_derivation(tc):
    g = OuterLoopGains(wd_hz=(5.0, 3.0, 7.0))
    la = open_loop([1.0, 2.0, -0.5], outer_loop="pd", gains=g, flexible=False, delay_s=tc,
                   freqs_hz=F)
    z = np.exp(1j * 2 * np.pi * F * T)
    for j in range(3):
        L = _pd_backward(g.kp[j], g.kd[j], z) * _double_integrator_delayed(z, tc)
        np.testing.assert_allclose(la.L[:, j, j], L, rtol=1e-7)
    # decoupled: no cross terms with a perfect model
    assert np.max(np.abs(la.L[:, 0, 1])) < 1e-9 * np.max(np.abs(la.L[:, 0, 0]))


def test_delay_costs_the_expected_phase():
    g = OuterLoopGains(wd_hz=(5.0, 3.0, 7.0))
    tc = 5 / 24 * 1e-3
    a = open_loop([1.0, 2.0, -0.5], outer_loop="pd", gains=g, flexible=False, delay_s=0.0,
                  freqs_hz=F)
    b = open_loop([1.0, 2.0, -0.5], outer_loop="pd", gains=g, flexible=False, delay_s=tc,
                  freqs_hz=F)
    lo = F < 20
    dphi = np.degrees(np.angle(b.L[lo, 0, 0] / a.L[lo, 0, 0]))
    np.testing.assert_allclose(dphi, -360 * tc * F[lo], atol=0.05)


def test_tuned_pd_sits_on_the_6_db_rule():
    cfgs = {k: CONFIGURATIONS[k] for k in ("extended", "folded")}
    res = tune("pd", configurations=cfgs, iterations=12)
    for j in range(3):
        assert res.sensitivity_peak_db[j] <= 6.0 + 1e-9
        worst = max(open_loop(q, outer_loop="pd", gains=scaled_gains("pd", res.gains, j, 1.03))
                    .joints[j].sensitivity_peak_db for q in cfgs.values())
        assert worst > 6.0
    # our flexible model is calibrated so that the largest PD is the report's (Table I)
    np.testing.assert_allclose(res.gains.wd_hz, (3.2, 1.3, 4.0), rtol=0.05)


def test_linear_prediction_matches_simulation():
    """A loop the analysis calls unstable diverges in simulation; a stable one does not."""
    q = CONFIGURATIONS["extended"]
    hold = PointToPoint(q, q, 1.0, 1.0)
    # Table I's flexible modes (the former default) make the decentralised PD unstable
    table_i = table_i_flexible_model()
    assert not open_loop(q, outer_loop="decentralized", flexible=table_i).closed_loop_stable
    # it grows at the unstable pair (about 68 Hz) into a DAC-saturated limit cycle
    r = simulate(build_closed_loop(outer_loop="decentralized", motion=hold, flexible=table_i,
                                   error_bound_rad=0.01), 1.5,
                 disturbance_torque=[0.05, 0.0, 0.0])
    assert r.status.reason == "error_bound"
    assert open_loop(q, outer_loop="decentralized", flexible=False).closed_loop_stable
    r = simulate(build_closed_loop(outer_loop="decentralized", motion=hold, flexible=False,
                                   error_bound_rad=0.01), 1.5,
                 disturbance_torque=[0.05, 0.0, 0.0])
    assert r.status.completed
    assert open_loop(q, outer_loop="observer_corrector").closed_loop_stable


def test_check_requirements_names_the_worst_configuration():
    cfgs = {k: CONFIGURATIONS[k] for k in ("extended", "folded")}
    rep = check_requirements("observer_corrector", configurations=cfgs)
    assert rep.worst_decoupling_configuration in cfgs
    # independently: the App. G worst case at the extended configuration (7.3 dB; report 8)
    from scara_drake.analysis.decoupling import worst_case_decoupling

    wc = worst_case_decoupling(0.07, cfgs["extended"], check_interior=False, executor="serial")
    assert rep.details["extended"]["margin_db"] == pytest.approx(wc.margin_db)
    assert 5.0 < wc.margin_db < 10.0
    assert rep.worst_decoupling_margin_db == pytest.approx(
        min(d["margin_db"] for d in rep.details.values()))
    for j in range(3):
        bws = [rep.details[c]["joints"][j]["bandwidth_hz"] for c in cfgs]
        assert rep.min_bandwidth_hz[j] == pytest.approx(min(bws))
    # the report's elbow gains (Table I.2, wd = 4 Hz) cannot give 10 Hz of bandwidth
    assert rep.min_bandwidth_hz[1] < 10.0 and not rep.bandwidth_ok
    assert "elbow" in rep.summary()


def test_bad_structure():
    with pytest.raises(ValueError, match="outer_loop"):
        open_loop([0, 0, 0], outer_loop="pid")
    assert math.isfinite(open_loop([0, 0, 0], outer_loop="pd").joints[0].sensitivity_peak_db)


def test_decentralized_axes_are_not_decoupled():
    """Without a decoupler the decoupling requirement is judged on the robot itself: in the
    extended configuration tau1 drives q2 harder than q1 (App. B), a negative margin."""
    from scara_drake.analysis.decoupling import coupled_frf

    q = CONFIGURATIONS["extended"]
    rep = check_requirements("decentralized", configurations={"extended": q}, flexible=False)
    G = coupled_frf(q, [10.0])[0]
    assert not rep.decoupled
    assert rep.worst_decoupling_margin_db <= 20 * np.log10(abs(G[0, 0]) / abs(G[1, 0])) + 1e-9
