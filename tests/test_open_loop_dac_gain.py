"""open_loop's Ktau2dac keywords (Tables 6.2-6.3): the amplifier delivers
Ktau2dac_controller / Ktau2dac_amplifier of each commanded torque, so the loop gain carries
that factor; and the twin's loop options reproduce the twin's own Table I loops."""

import numpy as np
import pytest

from scara_drake import calibration
from scara_drake.analysis import CONFIGURATIONS, open_loop
from scara_drake.calibration import targets as tg
from scara_drake.gains import DECENTRALIZED_GAINS, REPORT_GAINS
from scara_drake.loop_config import HardwareConfig

KC = np.array(HardwareConfig.ktau2dac_controller)       # Table 6.3: 131 / 283 / 356
Q = CONFIGURATIONS["folded"]


@pytest.mark.parametrize("outer_loop", ["pd", "decentralized"])
def test_a_uniform_amplifier_error_scales_the_rigid_loop(outer_loop):
    """Rigid plant, perfect model: the decoupled plant is 1/s^2 per joint whatever M(q), so
    an amplifier twice the controller's scale halves L exactly; on the coupled plant
    (decentralized) a uniform factor also scales every entry of L."""
    f = np.array([0.7, 3.0, 11.0, 40.0, 150.0])
    base = open_loop(Q, outer_loop=outer_loop, flexible=False, freqs_hz=f)
    half = open_loop(Q, outer_loop=outer_loop, flexible=False, freqs_hz=f,
                     ktau2dac_amplifier=tuple(2.0 * KC))
    tol = 1e-12 * np.abs(base.L).max()       # off-diagonal entries are round-off
    np.testing.assert_allclose(half.L, 0.5 * base.L, rtol=1e-9, atol=tol)
    # the controller's own scale at twice the amplifier's doubles it
    double = open_loop(Q, outer_loop=outer_loop, flexible=False, freqs_hz=f,
                       ktau2dac_controller=tuple(KC), ktau2dac_amplifier=tuple(0.5 * KC))
    np.testing.assert_allclose(double.L, 2.0 * base.L, rtol=1e-9, atol=tol)
    # the same scales on both sides: the nominal loop
    same = open_loop(Q, outer_loop=outer_loop, flexible=False, freqs_hz=f,
                     ktau2dac_amplifier=tuple(KC))
    np.testing.assert_array_equal(same.L, base.L)


def test_a_per_joint_amplifier_error_scales_the_columns_of_the_decentralized_loop():
    """On the coupled plant the amplifier's gain enters at the plant's input: L = -C P
    diag(g), so column j of L scales by g_j (g = 0.8 / 1.0 / 1.25)."""
    f = np.array([1.0, 5.0, 20.0])
    g = np.array([0.8, 1.0, 1.25])
    base = open_loop(Q, outer_loop="decentralized", gains=DECENTRALIZED_GAINS, flexible=False,
                     freqs_hz=f)
    got = open_loop(Q, outer_loop="decentralized", gains=DECENTRALIZED_GAINS, flexible=False,
                    freqs_hz=f, ktau2dac_amplifier=tuple(KC / g))
    np.testing.assert_allclose(got.L, base.L * g[None, None, :], rtol=1e-9,
                               atol=1e-12 * np.abs(base.L).max())


def test_the_twins_loop_options_give_the_twins_table_i_loops():
    """open_loop(**twin_loop_options()) is the loop tune_twin judges Table I on (the
    twin's plant, model, flexible modes and amplifier gain): its diagonal equals
    -C P on the twin's own plants at every configuration, and without the amplifier's
    keyword it does not (the twin's wrist amplifier delivers 0.87 of the command; with
    its model error the loop is M^-1 g M_hat, not g times the nominal one)."""
    opts = calibration.twin_loop_options()
    assert set(opts) == {"plant_params", "model_params", "flexible", "ktau2dac_amplifier"}
    values = calibration.twin_values()
    g = tg.dac_gain(values)
    np.testing.assert_allclose(g, KC / np.asarray(opts["ktau2dac_amplifier"]), rtol=1e-12)
    f = np.array([0.8, 2.0, 6.0, 25.0, 64.0, 120.0, 400.0])
    plants = tg._plants(calibration.twin_options(), g, f)
    gains = REPORT_GAINS["pd_lowpass"]
    for (_P, Pf), q in zip(plants, CONFIGURATIONS.values(), strict=True):
        la = open_loop(q, outer_loop="pd_lowpass", gains=gains, freqs_hz=f, **opts)
        Cf = la.controller.frf(f)
        want = -np.einsum("fjk,fkj->fj", Cf, Pf)
        np.testing.assert_allclose(np.diagonal(la.L, axis1=1, axis2=2), want, rtol=1e-9)
        without = {k: v for k, v in opts.items() if k != "ktau2dac_amplifier"}
        other = open_loop(q, outer_loop="pd_lowpass", gains=gains, freqs_hz=f, **without)
        wrist = abs(la.L[0, 2, 2] / other.L[0, 2, 2])             # 0.8 Hz, rigid-like
        assert abs(wrist - 1.0) > 0.1
    assert abs(g[2] - 0.87) < 0.01


@pytest.mark.parametrize("kw, match", [
    ({"ktau2dac_amplifier": (131.0, -283.0, 356.0)}, "ktau2dac_amplifier"),
    ({"ktau2dac_amplifier": (131.0, float("nan"), 356.0)}, "ktau2dac_amplifier"),
    ({"ktau2dac_amplifier": "131"}, "ktau2dac_amplifier"),
    ({"ktau2dac_controller": (0.0, 283.0, 356.0), "ktau2dac_amplifier": (131.0, 283.0, 356.0)},
     "ktau2dac_controller"),
])
def test_bad_scales_are_refused_by_name(kw, match):
    with pytest.raises(ValueError, match=match):
        open_loop(Q, outer_loop="pd", flexible=False, **kw)


def test_an_arms_loop_refuses_the_scaras_dac_scales():
    from pathlib import Path

    from scara_drake.arm import load_arm

    arm = load_arm(Path(__file__).resolve().parents[1] / "sdf" / "scara.sdf")
    with pytest.raises(ValueError, match="ktau2dac"):
        open_loop((0.0, 0.0, 0.0), plant_params=arm, ktau2dac_amplifier=tuple(KC))
