"""Survivor tests for scara_drake/systems/pd.py's gain-kind refusals (_check_gains, make_pd,
make_decentralized_pd; docs/mutation.md): created empty before their first run, so that
tests written for the survivors re-open only the survivors."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest

import scara_drake as sd
from scara_drake.systems.arm_blocks import ArmGains
from scara_drake.systems.pd import make_decentralized_pd, make_pd


def test_make_pd_refuses_decentralized_gains_in_full():
    with pytest.raises(ValueError) as info:
        make_pd(sd.DECENTRALIZED_GAINS, 1e-3)
    assert str(info.value) == (
        "make_pd: gains must be OuterLoopGains (or an arm's ArmGains: kp = wd^2 [1/s^2], "
        "kd = 2 zeta wd [1/s]), got DecentralizedGains; DecentralizedGains [N m/rad] are "
        "make_decentralized_pd's")


@pytest.mark.parametrize("gains, kind", [
    ({"kp": (1.0,) * 3, "kd": (1.0,) * 3, "wd_hz": (1.0,) * 3}, "dict"),
    (SimpleNamespace(kd=(1.0,) * 3, wd_hz=(1.0,) * 3), "SimpleNamespace"),     # no kp
    (SimpleNamespace(kp=(1.0,) * 3, wd_hz=(1.0,) * 3), "SimpleNamespace"),     # no kd
    (SimpleNamespace(kp=(1.0,) * 3, kd=(1.0,) * 3), "SimpleNamespace"),        # no wd_hz
])
def test_make_pd_refuses_gains_without_kp_kd_and_wd_hz(gains, kind):
    """Any of the three attributes missing is no outer-loop gain set; the message then
    names the type only (no DecentralizedGains hint)."""
    with pytest.raises(ValueError) as info:
        make_pd(gains, 1e-3)
    assert str(info.value) == (
        "make_pd: gains must be OuterLoopGains (or an arm's ArmGains: kp = wd^2 [1/s^2], "
        f"kd = 2 zeta wd [1/s]), got {kind}")


def test_make_decentralized_pd_refuses_outer_loop_gains_in_full():
    with pytest.raises(ValueError) as info:
        make_decentralized_pd(sd.REPORT_GAINS["pd"], 1e-3)
    assert str(info.value) == (
        "make_decentralized_pd: gains must be DecentralizedGains (App. J, kp [N m/rad], kd "
        "[N m s/rad]), got OuterLoopGains; OuterLoopGains [1/s^2] are make_pd's, behind a "
        "decoupler")


def test_make_pd_takes_an_arms_gains_without_integrator_or_feedback_lowpass():
    """ArmGains (two joints) have no ``ki`` and no ``lowpass_on``: no integrator and no
    feedback lowpass (its ``lowpass_hz`` is pd_lowpass's velocity filter, not make_pd's).
    u = qdd_ref + kp (q_ref - q) + kd (qd_ref - qd), kp = (2 pi wd)^2, kd = 2 zeta 2 pi wd,
    by hand, with no state."""
    g = ArmGains(wd_hz=(3.0, 5.0), zeta=(1.0, 0.8), lowpass_hz=40.0)
    pd = make_pd(g, 1e-3)
    assert pd.num_discrete_state_groups() == 0 and pd.num_continuous_states() == 0
    ctx = pd.CreateDefaultContext()
    vals = {"q_ref": [0.3, -0.2], "qd_ref": [0.5, 0.1], "qdd_ref": [2.0, -1.0],
            "q": [0.1, 0.05], "qd": [-0.4, 0.6]}
    for name, v in vals.items():
        pd.GetInputPort(name).FixValue(ctx, np.array(v))
    w = 2 * math.pi * np.array([3.0, 5.0])
    kp, kd = w**2, 2 * np.array([1.0, 0.8]) * w
    want = (np.array(vals["qdd_ref"]) + kp * (np.array(vals["q_ref"]) - vals["q"])
            + kd * (np.array(vals["qd_ref"]) - vals["qd"]))
    np.testing.assert_allclose(pd.GetOutputPort("u").Eval(ctx), want, rtol=1e-13)
