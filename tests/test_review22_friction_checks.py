"""Review 22: the coupled RK2 checks of systems/friction.py (check_rk2_stable) where the
session's tests left room for a plausible bug. Each test below fails on a mutation that the
shipped tests let through (the mutation is named in the test's docstring); the two marked
xfail(strict=True) state review 22's findings 5 and 8 (docs: helper_notes/review22_findings.md)
and turn into failures once the library is fixed, to be unmarked then.

Independent references written here: M(q) from dynamics.mass_matrix, the damper's decay
rates as the eigenvalues of M^-1 C, the stuck arm's RK2 growth |1 + z + z^2 / 2| over the
eigenvalues of [[0, I], [-M^-1 K, -M^-1 (C + Fv)]].
"""

from __future__ import annotations

import math
import re

import numpy as np
import pytest

from scara_drake import ScaraParameters, build_closed_loop
from scara_drake.dynamics import mass_matrix
from scara_drake.identification.model import spectra_fit_parameters
from scara_drake.parameters import REVOLUTE_JOINTS
from scara_drake.systems.friction import (
    JointFriction,
    bristle_for_arm,
    check_rk2_stable,
    max_inverse_inertia,
)

NOMINAL = ScaraParameters.nominal()
BPS = NOMINAL.bps()
H, EPS = 1e-3, 1e-2


def _inv(q2: float, q3: float, bps=BPS) -> np.ndarray:
    return np.linalg.inv(mass_matrix(np.array([0.0, q2, q3]), bps))


def _rate(slope, q2: float, q3: float, bps=BPS) -> float:
    """The damper's fastest decay rate [1/s] at (q2, q3): max eig of M^-1 diag(slope)."""
    return float(np.linalg.eigvals(_inv(q2, q3, bps) @ np.diag(slope)).real.max())


def _growth(k, c, q2: float, q3: float, bps=BPS) -> float:
    """max |1 + z + z^2 / 2|, z = lambda h, of the stuck arm at (q2, q3)."""
    inv = _inv(q2, q3, bps)
    a = np.block([[np.zeros((3, 3)), np.eye(3)],
                  [-inv @ np.diag(k), -inv @ np.diag(c)]])
    z = np.linalg.eigvals(a) * H
    return float(np.abs(1 + z + z * z / 2).max())


def _alone() -> np.ndarray:
    """Each joint's own limit 2 eps / (h max_q (M^-1)_jj) on the nominal arm [N m]."""
    return 2 * EPS / (H * max_inverse_inertia(BPS))


def _refusal(friction, bps=BPS, h=H) -> str:
    with pytest.raises(ValueError) as err:
        check_rk2_stable(friction, bps, h)
    return str(err.value)


def _where(text: str) -> tuple[float, float]:
    m = re.search(r"at q2 = (-?[0-9.]+), q3 = (-?[0-9.]+) rad", text)
    assert m, text
    return float(m.group(1)), float(m.group(2))


def _named(text: str) -> str:
    return text.split("mostly the ")[1].split(")")[0]


# --- where the builder takes its numbers from ---------------------------------------------

def test_the_builder_checks_the_true_plant_not_the_decoupler_model():
    """Mutation: diagrams._joint_loads checking loop.model_params instead of plant_params.
    The elbow's own limit is 1.20 N m on the nominal arm and 0.75 N m on the spectra-fit
    one; 1.0 N m is refused on a spectra-fit plant whatever the model, accepted on a
    nominal plant whatever the model."""
    spectra = spectra_fit_parameters()
    law = JointFriction(fc=(0.0, 1.0, 0.0))
    with pytest.raises(ValueError, match="the elbow's friction at rest, 1 N m"):
        build_closed_loop(outer_loop="pd", motion=1, flexible=False, plant_params=spectra,
                          model_params=NOMINAL, joint_friction=law)
    build_closed_loop(outer_loop="pd", motion=1, flexible=False, plant_params=NOMINAL,
                      model_params=spectra, joint_friction=law)


@pytest.mark.parametrize("rate_hz", [500.0, 250.0])
def test_below_1_khz_the_check_takes_the_plants_1_ms_step_not_the_period(rate_hz):
    """Mutation: check_rk2_stable(..., loop.period) instead of fixed_step_s(loop.period).
    At 500 / 250 Hz simulate() integrates in 1 ms steps (2 / 4 per period): the elbow's
    limit stays 1.2 N m (with a 2 or 4 ms step it would be 0.6 / 0.3 N m)."""
    build_closed_loop(outer_loop="pd", motion=1, flexible=False, sample_rate_hz=rate_hz,
                      joint_friction=JointFriction(fc=(0.0, 1.1, 0.0)))
    with pytest.raises(ValueError, match=r"fixed 1 ms RK2 step"):
        build_closed_loop(outer_loop="pd", motion=1, flexible=False, sample_rate_hz=rate_hz,
                          joint_friction=JointFriction(fc=(0.0, 1.3, 0.0)))


# --- which law is checked how -----------------------------------------------------------

def test_a_stick_slip_law_is_not_refused_for_the_regularised_signs_band():
    """Mutation: check_rk2_stable running the damper check for a bristle law too. With a
    bristle the plant has no band |v| < eps (the stuck joint is the bristle's spring and
    damper, the slipping one a constant level): fc = 3 N m on the elbow, 2.5 times its
    regularised limit, is fine with the arm's bristle and refused without one."""
    bristle = bristle_for_arm(BPS, period=H)
    check_rk2_stable(JointFriction(fc=(0.0, 3.0, 0.0), bristle=bristle), BPS, H)
    check_rk2_stable(JointFriction(fc=(5.0, 3.0, 1.0), stribeck=((6.0, 3.5, 1.2), (0.05,) * 3),
                                   bristle=bristle), BPS, H)
    assert "the elbow's friction at rest, 3 N m" in _refusal(JointFriction(fc=(0.0, 3.0, 0.0)))


def test_the_stuck_check_counts_the_viscous_friction():
    """Mutation: _check_bristle's damping c instead of c + fv. A viscous 60 N m s/rad on
    the wrist adds fv max (M^-1)_33 = 3150 1/s to the stuck arm's fastest root: past
    RK2's 2 / h with the arm's bristle, which alone is stable."""
    k, c = (np.array(x) for x in bristle_for_arm(BPS, period=H))
    fv = np.array([0.0, 0.0, 60.0])
    g = np.linspace(-math.pi, math.pi, 73)
    worst = max(_growth(k, c + fv, a, b) for a in g[::4] for b in g)
    assert worst > 1.5
    assert max(_growth(k, c, a, b) for a in g[::4] for b in g) < 1.0
    text = _refusal(JointFriction(fv=tuple(fv), bristle=(tuple(k), tuple(c))))
    assert text.startswith("joint_friction: stuck, the bristle")
    assert "with fv (0, 0, 60) N m s/rad" in text
    check_rk2_stable(JointFriction(bristle=(tuple(k), tuple(c))), BPS, H)


@pytest.mark.parametrize("omega_h, stable", [(1.98, True), (2.02, False)])
def test_the_stuck_check_refuses_at_a_growth_just_past_1(omega_h, stable):
    """Mutation: _check_bristle's threshold loosened (g < 1.05). bristle_for_arm at
    zeta = 1 puts a double root at -omega on the worst configuration: one RK2 step
    multiplies it by 1 - omega h + (omega h)^2 / 2, 0.980 at omega h = 1.98 and 1.020 at
    2.02."""
    # the arm's bristle at omega h = 1, stiffened to omega_h by hand (bristle_for_arm
    # itself refuses omega h >= 2 for zeta = 1)
    k1, c1 = bristle_for_arm(BPS, period=H, omega_h=1.0)
    k, c = tuple(x * omega_h ** 2 for x in k1), tuple(x * omega_h for x in c1)
    law = JointFriction(fc=(0.1,) * 3, bristle=(k, c))
    edge = 1 - omega_h + omega_h ** 2 / 2
    if stable:
        check_rk2_stable(law, BPS, H)
        np.testing.assert_allclose(bristle_for_arm(BPS, period=H, omega_h=omega_h)[0], k,
                                   rtol=1e-12)
        return
    with pytest.raises(ValueError, match=r"bristle_for_arm: omega_h = 2\.02 with "
                                         r"damping_ratio = 1\.0 leaves a stuck mode"):
        bristle_for_arm(BPS, period=H, omega_h=omega_h)
    text = _refusal(law)
    grows = float(text.split("step grows by ")[1].split(" per step")[0])
    assert grows == pytest.approx(edge, abs=2e-3)


# --- what the messages say ---------------------------------------------------------------

@pytest.mark.parametrize("share", [(0.9, 0.3, 0.3), (0.97, 0.3, 0.6)])
def test_the_damper_message_names_the_worst_configuration_in_order(share):
    """Mutation: _q23 swapping q2 and q3. For these laws (fractions of each joint's own
    limit; each alone is inside it) the fastest coupled mode is at q2 != q3: the message's
    rate is the written-out one at the configuration it names, the largest on a 2-degree
    grid, and larger than at the swapped configuration."""
    slope = np.array(share) * _alone() / EPS
    text = _refusal(JointFriction(fc=tuple(np.array(share) * _alone())))
    assert text.startswith("joint_friction: together, the friction at rest")
    q2, q3 = _where(text)
    assert not math.isclose(abs(q2), abs(q3), abs_tol=1e-2)
    rate = float(text.split("decays at ")[1].split(" 1/s")[0])
    assert _rate(slope, q2, q3) == pytest.approx(rate, rel=2e-3)
    g = np.linspace(-math.pi, math.pi, 181)
    assert max(_rate(slope, a, b) for a in g[::3] for b in g[::3]) == pytest.approx(
        rate, rel=2e-3)
    assert _rate(slope, q3, q2) < 0.9 * rate


def test_the_stuck_message_names_the_worst_configuration_in_order():
    """The same for the bristle: the arm's bristle with the wrist's 20 times stiffer rings
    fastest at q2 = 0, q3 = pi (the wrist's largest (M^-1)_33), not at q2 = pi, q3 = 0."""
    k, c = (np.array(x) for x in bristle_for_arm(BPS, period=H))
    k[2] *= 20.0
    c[2] *= math.sqrt(20.0)
    text = _refusal(JointFriction(bristle=(tuple(k), tuple(c))))
    q2, q3 = _where(text)
    grows = float(text.split("step grows by ")[1].split(" per step")[0])
    assert _growth(k, c, q2, q3) == pytest.approx(grows, rel=2e-3)
    assert _growth(k, c, q3, q2) < 0.9 * grows
    assert _named(text) == "wrist"


def _elasticities(slope, q2, q3) -> np.ndarray:
    """d ln(rate) / d ln(slope_j) at (q2, q3), by central differences."""
    base = _rate(slope, q2, q3)
    out = []
    for j in range(3):
        up, dn = np.array(slope, float), np.array(slope, float)
        up[j] *= 1.001
        dn[j] /= 1.001
        out.append((_rate(up, q2, q3) - _rate(dn, q2, q3)) / (2 * math.log(1.001) * base))
    return np.array(out)


@pytest.mark.parametrize("share", [(0.6, 0.9, 0.0), (0.9, 0.6, 0.6), (0.6, 0.6, 0.97),
                                   (2.0 / 5.2, 1.0 / 1.2, 0.3 / 0.38)])
def test_the_damper_messages_joint_is_the_one_whose_friction_speeds_the_mode_most(share):
    """Mutation: the dominant joint read from a row of eigh's eigenvector matrix instead of
    its column. The damper's rate mu is homogeneous of degree 1 in the slopes, and
    d ln mu / d ln C_j = y_j^2 / |y|^2 for the eigenvector y of C^1/2 M^-1 C^1/2: the
    message's argmax |y_j| is the joint whose friction, lowered, lowers the rate most."""
    fc = np.array(share) * _alone()
    text = _refusal(JointFriction(fc=tuple(fc)))
    q2, q3 = _where(text)
    e = _elasticities(fc / EPS, q2, q3)
    assert e.sum() == pytest.approx(1.0, abs=1e-6)
    assert _named(text) == REVOLUTE_JOINTS[int(np.argmax(e))]


# --- review 22's findings 5 and 8, fixed ----------------------------------------------------

def _growth_drop(k, c, q2, q3) -> np.ndarray:
    """How much softening joint j's bristle by 1 % (k_j, c_j together) lowers the growth."""
    base = _growth(k, c, q2, q3)
    out = []
    for j in range(3):
        s = np.ones(3)
        s[j] = 0.99
        out.append(base - _growth(k * s, c * s, q2, q3))
    return np.array(out)


def test_the_stuck_messages_joint_is_the_one_whose_bristle_matters_most():
    """A bristle stiffer than the arm's on the shoulder (7.2x), softer on the elbow (0.5x),
    1.6x on the wrist, damping ratio 1.47: the growth is the shoulder's (softening its
    bristle lowers the growth 3.5 times more than the elbow's), but the elbow's angle moves
    most in the mode (it follows the shoulder through the coupling), and is named."""
    ka = np.array(bristle_for_arm(BPS, period=H)[0])
    d = ka / (1.0 / H) ** 2
    k = ka * np.array([7.22, 0.5, 1.59])
    c = 2 * 1.47 * np.sqrt(k * d)
    text = _refusal(JointFriction(bristle=(tuple(k), tuple(c))))
    q2, q3 = _where(text)
    drop = _growth_drop(k, c, q2, q3)
    assert REVOLUTE_JOINTS[int(np.argmax(drop))] == "shoulder"
    assert _named(text) == "shoulder"


@pytest.mark.parametrize("omega_h, zeta", [(1.9, 0.3), (1.5, 0.2), (2.2, 1.0)])
def test_bristle_for_arm_refuses_what_the_plant_would_refuse(omega_h, zeta):
    """The stuck arm's modes are s^2 + 2 zeta omega mu s + omega^2 mu (mu in (0, 1]): at
    mu = 1 and omega h = 1.9 RK2 needs zeta >= 0.43, at 1.5 zeta >= 0.22; zeta = 1 needs
    omega h < 2. bristle_for_arm should say so itself (ValueError naming omega_h and
    damping_ratio), not hand back a bristle the builder then refuses telling the user to
    size it with bristle_for_arm."""
    k, c = (np.array(x) for x in (
        bristle_for_arm(BPS, period=H, omega_h=1.0, damping_ratio=1.0)))
    assert _growth(k, c, math.pi, math.pi) < 1.0            # the default is fine
    with pytest.raises(ValueError, match="damping_ratio|omega_h"):
        bristle_for_arm(BPS, period=H, omega_h=omega_h, damping_ratio=zeta)
