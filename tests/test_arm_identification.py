"""identification.estimate_base_parameters(..., arm=arm) and the n-joint excitation (issue 23).

Yardsticks independent of the code under test: Pinocchio's RNEA (PUMA 560, test-only) and
the two-link closed form (tests/test_arm.py) generate the torques; the held-out torques
come from a second excitation.
"""

from __future__ import annotations

import numpy as np
import pytest
from test_arm import PUMA, TWO_LINK, _two_link_closed_form

from scara_drake import identification
from scara_drake.arm import load_arm

T = 1e-3


def _run(ex, tau_of, rng, *, counts_per_rev=2 ** 20, noise=0.01, dac_step=1e-3):
    t = np.arange(0.0, ex.duration, T)
    q, qd, qdd = ex.evaluate(t)
    tau = np.array([tau_of(*s) for s in zip(q, qd, qdd, strict=True)])
    step = 2 * np.pi / counts_per_rev
    q_meas = np.round(q / step) * step
    tau_meas = tau + noise * tau.std(axis=0) * rng.standard_normal(tau.shape)
    return t, q_meas, np.round(tau_meas / dac_step) * dac_step


def _held_out_error(arm, est, ex, tau_of):
    t = np.arange(0.0, ex.duration, 0.05)
    q, qd, qdd = ex.evaluate(t)
    tau = np.array([tau_of(*s) for s in zip(q, qd, qdd, strict=True)])
    return float(np.linalg.norm(est.predict(q, qd, qdd) - tau) / np.linalg.norm(tau))


def test_excitation_starts_at_rest_within_limits_and_excites_every_base_parameter():
    arm = load_arm(TWO_LINK)
    ex = identification.arm_excitation_trajectory(arm, 10.0, seed=1, q_amplitude=0.8,
                                                  qd_max=1.5, qdd_max=4.0)
    q, qd, qdd = ex.evaluate(np.linspace(0.0, 10.0, 20001))
    np.testing.assert_allclose(qd[[0, -1]], 0.0, atol=1e-12)
    np.testing.assert_allclose(qdd[[0, -1]], 0.0, atol=1e-12)
    np.testing.assert_allclose(q[-1], q[0], atol=1e-12)
    assert np.abs(q).max() <= 0.8 + 1e-9 and np.abs(qd).max() <= 1.5 + 1e-9
    assert np.abs(qdd).max() <= 4.0 + 1e-9
    assert max(np.abs(q).max() / 0.8, np.abs(qd).max() / 1.5, np.abs(qdd).max() / 4.0) \
        == pytest.approx(1.0, abs=0.02)                   # scaled up to the limit
    # its derivatives are the numerical ones
    num = np.gradient(q, 10.0 / 20000, axis=0)
    assert np.abs(num[1:-1] - qd[1:-1]).max() < 1e-5
    assert 1.0 < ex.condition_number < 1e3
    with pytest.raises(ValueError, match="whole number of periods"):
        identification.arm_excitation_trajectory(arm, 7.0)


def test_two_link_identification_from_the_closed_form():
    arm = load_arm(TWO_LINK)
    rng = np.random.default_rng(0)
    ex = identification.arm_excitation_trajectory(arm, 10.0, seed=2)
    tau_of = lambda q, v, a: _two_link_closed_form(q, v, a)[1]  # noqa: E731
    t, q, tau = _run(ex, tau_of, rng)
    est = identification.estimate_base_parameters(t, q, tau, arm=arm)
    bp = arm.base_parameters()
    assert est.names == bp.names and est.bps.shape == (bp.count,)
    assert np.all(np.abs(est.bps - bp.values) < 0.002 * np.abs(bp.values) + 1e-4)
    assert np.all(np.abs(est.bps - bp.values) < 5 * est.std + 1e-6)
    assert np.all(est.std > 0) and 1.0 < est.condition_number < 1e3
    held = identification.arm_excitation_trajectory(arm, 10.0, seed=7)
    assert _held_out_error(arm, est, held, tau_of) < 0.01


def test_a_damped_arms_drive_torque_identifies_its_rigid_base_parameters(tmp_path):
    """The drives' torque of a file with joint damping is the rigid closed form plus b qd
    (Drake's plant applies -b qd; the loop's decoupler adds b qd): the fit subtracts the
    file's known damping, so noise-free data give the closed form's base parameters (the
    damping left in, five of the six came out wrong, by up to 124 %)."""
    text = TWO_LINK.read_text()
    damping = {"shoulder": 0.8, "elbow": 0.3}
    for joint, b in damping.items():
        head = f'<joint name="{joint}" type="revolute">'
        at = text.index(head)
        end = text.index("</axis>", at)
        text = text[:end] + f"<dynamics><damping>{b}</damping></dynamics>" + text[end:]
    path = tmp_path / "two_link_damped.sdf"
    path.write_text(text)
    arm = load_arm(path)
    b = np.array(list(damping.values()))
    np.testing.assert_allclose(arm.joint_damping, b)
    ex = identification.arm_excitation_trajectory(arm, 10.0, seed=2)
    t = np.arange(0.0, ex.duration, T)
    q, qd, qdd = ex.evaluate(t)
    tau = np.array([_two_link_closed_form(*s)[1] for s in zip(q, qd, qdd, strict=True)])
    est = identification.estimate_base_parameters(t, q, tau + b * qd, arm=arm)
    bp = load_arm(TWO_LINK).base_parameters()          # the undamped file's: the same set
    assert est.names == bp.names
    np.testing.assert_allclose(est.bps, bp.values, rtol=2e-4, atol=1e-6)
    assert np.all(est.residual_rms < 1e-3)


def test_puma_identification_from_pinocchio_predicts_held_out_torques():
    pin = pytest.importorskip("pinocchio")
    model = pin.buildModelFromUrdf(str(PUMA))
    data = model.createData()
    arm = load_arm(PUMA)
    tau_of = lambda q, v, a: pin.rnea(model, data, q, v, a).copy()  # noqa: E731
    rng = np.random.default_rng(3)
    ex = identification.arm_excitation_trajectory(arm, 10.0, seed=4, candidates=4)
    t, q, tau = _run(ex, tau_of, rng, dac_step=1e-4)
    est = identification.estimate_base_parameters(t, q, tau, arm=arm, max_samples=1500)
    assert est.names == arm.base_parameters().names
    held = identification.arm_excitation_trajectory(arm, 10.0, seed=9, candidates=1)
    err = _held_out_error(arm, est, held, tau_of)
    assert err < 0.01
    assert np.isfinite(est.condition_number) and est.std.shape == est.bps.shape


def test_arm_estimate_checks_its_inputs():
    arm = load_arm(TWO_LINK)
    t = np.arange(0.0, 1.0, T)
    with pytest.raises(ValueError, match=r"\(1000, 2\)"):
        identification.estimate_base_parameters(t, np.zeros((1000, 3)), np.zeros((1000, 2)),
                                                arm=arm)
    with pytest.raises(ValueError, match="do not determine"):
        identification.estimate_base_parameters(t, np.zeros((1000, 2)), np.zeros((1000, 2)),
                                                arm=arm)
    with pytest.raises(ValueError, match="weighting"):
        identification.estimate_base_parameters(t, np.zeros((1000, 2)), np.zeros((1000, 2)),
                                                arm=arm, weighting="joint")
    ex = identification.arm_excitation_trajectory(arm, 10.0, seed=2, candidates=1)
    tt = np.arange(0.0, ex.duration, T)
    q, qd, qdd = ex.evaluate(tt)
    tau = arm.inverse_dynamics(q, qd, qdd)
    # each bad option named (a negative or NaN cutoff was blamed on trim_s / tau_shift_s,
    # a zero or fractional filter order was taken silently)
    for bad in (-1.0, float("nan"), 0.0):
        with pytest.raises(ValueError, match=r"cutoff_hz must be positive"):
            identification.estimate_base_parameters(tt, q, tau, arm=arm, cutoff_hz=bad)
    # None, text and NaN: a TypeError or int()'s own message, not naming the option
    for bad in (0, 2.5, 9, True, None, "4", float("nan")):
        with pytest.raises(ValueError, match=r"filter_order must be an integer 1-8"):
            identification.estimate_base_parameters(tt, q, tau, arm=arm, filter_order=bad)
    for bad in (None, "x", float("inf")):
        with pytest.raises(ValueError, match=r"max_samples must be an integer >= "):
            identification.estimate_base_parameters(tt, q, tau, arm=arm, max_samples=bad)
    # no candidate (None came back) or no grid point
    for name in ("candidates", "points"):
        for bad in (0, -2, 1.5, None, "8", float("nan")):
            with pytest.raises(ValueError, match=rf"{name} must be a positive integer"):
                identification.arm_excitation_trajectory(arm, 10.0, **{name: bad})
    for bad in (None, "5", 2):
        with pytest.raises(ValueError, match=r"harmonics must be an integer >= 3"):
            identification.arm_excitation_trajectory(arm, 10.0, harmonics=bad)
