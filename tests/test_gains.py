"""Tests of scara_drake.gains against the report's tables and hand conversions.

Tables I.1-I.3 (simulation gains per structure), Table 6.1 (PD on encoder counts, static
integrator) and Table J.1 (decentralised PD in DAC counts per encoder count); 4e6 counts per
revolution (section 2.1) and the final Ktau2dac 131 / 283 / 356 (Table 6.2).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from scara_drake.gains import (
    DECENTRALIZED_GAINS,
    FINAL_GAINS,
    REPORT_GAINS,
    TABLE_I_CROSSOVER_HZ,
    DecentralizedGains,
    OuterLoopGains,
)

COUNTS_PER_RAD = 4e6 / (2 * math.pi)  # 636619.77


# ------------------------------------------------------------------ pole placement (eq. 4.4)
def test_kp_kd_from_natural_frequency():
    g = OuterLoopGains(wd_hz=(3.2, 1.3, 4.0), zeta=(1.0, 0.7, 0.5))
    # hand: (2 pi 3.2)^2 = 404.2590; 2 * 0.7 * 2 pi 1.3 = 11.4354; 2 * 0.5 * 2 pi 4 = 25.1327
    np.testing.assert_allclose(g.kp, [404.2590, 66.7185, 631.6547], rtol=1e-6)
    np.testing.assert_allclose(g.kd, [40.2124, 11.4354, 25.1327], rtol=1e-5)
    # closed-loop characteristic polynomial s^2 + kd s + kp has the designed roots
    for kp, kd, f, z in zip(g.kp, g.kd, g.wd_hz, g.zeta, strict=True):
        w = 2 * math.pi * f
        roots = np.roots([1.0, kd, kp])
        assert np.all(np.isclose(np.abs(roots), w, rtol=1e-6))
        assert -np.mean(roots.real) == pytest.approx(z * w, rel=1e-6)


def test_scalar_arguments_broadcast():
    g = OuterLoopGains(wd_hz=10.0, zeta=0.5, ki=2.0, lowpass_hz=100.0)
    assert g.wd_hz == (10.0, 10.0, 10.0)
    assert g.zeta == (0.5, 0.5, 0.5)
    assert g.ki == (2.0, 2.0, 2.0)
    assert g.lowpass_hz == (100.0, 100.0, 100.0)
    assert g.corrector_damping == pytest.approx((1 / math.sqrt(2),) * 3)  # eq. 4.12
    assert g.lowpass_on in ("velocity", "feedback")


# ------------------------------------------------------------------ report tables
def test_report_gains_are_tables_i1_to_i3():
    pd, lp, oc = (REPORT_GAINS[k] for k in ("pd", "pd_lowpass", "observer_corrector"))
    # Table I.1 (shoulder), I.2 (elbow), I.3 (wrist): wd for PD, PD + lowpass, PD + observer
    assert pd.wd_hz == (3.2, 1.3, 4.0)
    assert lp.wd_hz == (5.5, 2.2, 2.8)
    assert oc.wd_hz == (11.0, 4.0, 12.5)
    assert pd.zeta == lp.zeta == oc.zeta == (1.0, 1.0, 1.0)
    assert lp.lowpass_hz == (25.0, 7.0, 10.0)
    assert oc.observer_hz == (12.5, 7.0, 13.0)
    assert oc.observer_damping == (1.0, 1.0, 1.0)
    # the corrector frequency is our assumption: half the observer frequency
    np.testing.assert_allclose(oc.corrector_hz, np.array(oc.observer_hz) / 2)
    assert TABLE_I_CROSSOVER_HZ == {"pd": (6.0, 6.0, 7.0), "pd_lowpass": (12.0, 6.0, 5.5),
                                    "observer_corrector": (8.0, 5.0, 8.0)}


def test_table_6_1_conversion_shoulder_hand_numbers():
    """gain 0.0125 on counts: kp = 0.0125 * 4e6 / (2 pi) = 7957.7 1/s^2, kd = kp / (2 pi 20)."""
    kp = FINAL_GAINS.kp
    kd = FINAL_GAINS.kd
    assert kp[0] == pytest.approx(7957.747, rel=1e-6)
    assert kd[0] == pytest.approx(7957.747 / (2 * math.pi * 20.0), rel=1e-6)  # 63.33 s^-1
    assert kd[0] == pytest.approx(63.326, rel=1e-4)
    # elbow 0.01 / 15 Hz, wrist 0.0125 / 30 Hz
    np.testing.assert_allclose(kp, np.array([0.0125, 0.01, 0.0125]) * COUNTS_PER_RAD, rtol=1e-12)
    np.testing.assert_allclose(kd, kp / (2 * math.pi * np.array([20.0, 15.0, 30.0])),
                               rtol=1e-12)
    # the equivalent natural frequency: sqrt(7957.7) / (2 pi) = 14.2 Hz (> 10 Hz requirement)
    assert FINAL_GAINS.wd_hz[0] == pytest.approx(14.198, rel=1e-4)
    np.testing.assert_allclose(FINAL_GAINS.wd_hz, np.sqrt(kp) / (2 * math.pi), rtol=1e-12)


def test_table_6_1_static_integrator():
    # Ki = 2.9e-5, 2.5e-5, 1e-4 per sample on counts -> ki = Ki * 4e6/(2 pi) / T [1/s^3]
    np.testing.assert_allclose(FINAL_GAINS.ki,
                               np.array([2.9e-5, 2.5e-5, 1e-4]) * COUNTS_PER_RAD / 1e-3,
                               rtol=1e-12)
    assert FINAL_GAINS.ki[0] == pytest.approx(18461.97, rel=1e-6)
    assert FINAL_GAINS.lowpass_hz == (120.0, 120.0, 120.0)  # 120 Hz / 0.7 lowpass (ch. 6)
    assert FINAL_GAINS.lowpass_damping == (0.7, 0.7, 0.7)
    assert FINAL_GAINS.lowpass_on == "feedback"


def test_from_counts_pd_period_scales_integrator():
    g = OuterLoopGains.from_counts_pd((0.01, 0.01, 0.01), (20.0, 20.0, 20.0),
                                      (1e-4, 0.0, 2e-4), period=2.5e-4)  # 4 kHz firmware
    np.testing.assert_allclose(g.ki, np.array([1e-4, 0.0, 2e-4]) * COUNTS_PER_RAD / 2.5e-4,
                               rtol=1e-12)
    assert g.kp[0] == pytest.approx(0.01 * COUNTS_PER_RAD, rel=1e-12)


def test_table_j1_decentralized_conversion():
    """gain 0.15 DAC counts per encoder count / Ktau2dac 131 -> kp = 728.95 N m/rad."""
    kp = np.array(DECENTRALIZED_GAINS.kp)
    np.testing.assert_allclose(kp, [728.95, 224.95, 178.83], rtol=1e-4)
    np.testing.assert_allclose(
        kp, np.array([0.15, 0.1, 0.1]) * COUNTS_PER_RAD / np.array([131.0, 283.0, 356.0]),
        rtol=1e-12)
    np.testing.assert_allclose(DECENTRALIZED_GAINS.kd, kp / (2 * math.pi * 5.0), rtol=1e-12)
    assert DECENTRALIZED_GAINS.lowpass_hz == (120.0, 120.0, 120.0)
    g = DecentralizedGains.from_table_j1(gain=(1.0, 1.0, 1.0), zero_hz=(10.0, 10.0, 10.0),
                                         ktau2dac=(100.0, 200.0, 400.0))
    np.testing.assert_allclose(g.kp, COUNTS_PER_RAD / np.array([100.0, 200.0, 400.0]))
    np.testing.assert_allclose(g.kd, np.array(g.kp) / (20 * math.pi))


# ------------------------------------------------------------------ overrides and replace
def test_overrides_take_precedence():
    g = OuterLoopGains(wd_hz=3.0, kp_override=(1.0, 2.0, 3.0), kd_override=0.0)
    np.testing.assert_array_equal(g.kp, [1.0, 2.0, 3.0])
    np.testing.assert_array_equal(g.kd, [0.0, 0.0, 0.0])


def test_replace_is_validated_and_frozen():
    g = REPORT_GAINS["pd"].replace(wd_hz=(1.0, 2.0, 3.0))
    np.testing.assert_allclose(g.kp, (2 * math.pi * np.array([1.0, 2.0, 3.0])) ** 2)
    assert REPORT_GAINS["pd"].wd_hz == (3.2, 1.3, 4.0)  # original untouched
    with pytest.raises(ValueError, match="wd_hz"):
        REPORT_GAINS["pd"].replace(wd_hz=-1.0)
    with pytest.raises(dataclasses.FrozenInstanceError):
        g.wd_hz = (1.0, 1.0, 1.0)


# ------------------------------------------------------------------ validation
@pytest.mark.parametrize(
    ("kwargs", "name"),
    [
        ({"wd_hz": 0.0}, "wd_hz"),
        ({"wd_hz": (1.0, 2.0)}, "wd_hz"),
        ({"wd_hz": (1.0, math.nan, 2.0)}, "wd_hz"),
        ({"wd_hz": 1.0, "zeta": -0.5}, "zeta"),
        ({"wd_hz": 1.0, "zeta": 0.0}, "zeta"),
        ({"wd_hz": 1.0, "ki": -1.0}, "ki"),
        ({"wd_hz": 1.0, "lowpass_hz": (10.0, 0.0, 10.0)}, "lowpass_hz"),
        ({"wd_hz": 1.0, "observer_hz": math.inf}, "observer_hz"),
        ({"wd_hz": 1.0, "corrector_hz": -2.0}, "corrector_hz"),
        ({"wd_hz": 1.0, "lowpass_damping": 0.0}, "lowpass_damping"),
        ({"wd_hz": 1.0, "observer_damping": (1.0, 1.0, 1.0, 1.0)}, "observer_damping"),
        ({"wd_hz": 1.0, "corrector_damping": -0.7}, "corrector_damping"),
        ({"wd_hz": 1.0, "lowpass_on": "output"}, "lowpass_on"),
        ({"wd_hz": 1.0, "kp_override": -1.0}, "kp_override"),
        ({"wd_hz": 1.0, "kd_override": (1.0, 2.0)}, "kd_override"),
    ],
)
def test_outer_loop_gains_validation(kwargs, name):
    with pytest.raises(ValueError, match=name):
        OuterLoopGains(**kwargs)


def test_zero_integrator_is_allowed():
    assert OuterLoopGains(wd_hz=1.0, ki=0.0).ki == (0.0, 0.0, 0.0)


@pytest.mark.parametrize(
    ("kwargs", "name"),
    [
        ({"kp": 0.0, "kd": 1.0}, "kp"),
        ({"kp": (1.0, 2.0), "kd": 1.0}, "kp"),
        ({"kp": 1.0, "kd": -1.0}, "kd"),
        ({"kp": 1.0, "kd": 1.0, "lowpass_hz": 0.0}, "lowpass_hz"),
        ({"kp": 1.0, "kd": 1.0, "lowpass_damping": math.nan}, "lowpass_damping"),
    ],
)
def test_decentralized_gains_validation(kwargs, name):
    with pytest.raises(ValueError, match=name):
        DecentralizedGains(**kwargs)


def test_decentralized_zero_kd_and_no_lowpass_allowed():
    g = DecentralizedGains(kp=1.0, kd=0.0, lowpass_hz=None)
    assert g.kd == (0.0, 0.0, 0.0) and g.lowpass_hz is None
