"""Independent reference for App. G (Tables G.1, G.2): the 512-corner worst case by brute
force, with M(q) written here from the link Jacobians of eq. 2.9.

At rest the decoupled arm is M(q) q'' = M_hat(q) u (h is quadratic in qd: no first-order
term), so the position FRF is G(jw) = -M^-1 M_hat / w^2, [output, input]. The margin of
input i is min_{j != i} |G_ii| / |G_ji| [dB]; rigid, it is the same at every frequency.
Configurations other than the report's four, the plant with R1 != R2 (the decoupler has
the same exact R1, R2), 5-20 % errors, 10 Hz and two other frequencies.
"""

import itertools
import math

import numpy as np
import pytest

from scara_drake import ScaraParameters
from scara_drake.analysis.decoupling import corner_margins_db, worst_case_decoupling

CONFIGS = np.array([[0.3, 2.1, -1.2], [-1.0, 0.4, 2.9], [2.5, -2.6, 0.7]])
FIELDS = ("m1", "I1", "L1", "m2", "I2", "L2", "m3", "I3", "L3")


def _mass_matrix(q, p):
    t1, t12, t123 = q[0], q[0] + q[1], q[0] + q[1] + q[2]
    s, c = math.sin, math.cos
    J = [np.array([[-p["L1"] * s(t1), 0, 0], [p["L1"] * c(t1), 0, 0]]),
         np.array([[-p["R1"] * s(t1) + p["L2"] * s(t12), p["L2"] * s(t12), 0],
                   [p["R1"] * c(t1) - p["L2"] * c(t12), -p["L2"] * c(t12), 0]]),
         np.array([[-p["R1"] * s(t1) + p["R2"] * s(t12) - p["L3"] * s(t123),
                    p["R2"] * s(t12) - p["L3"] * s(t123), -p["L3"] * s(t123)],
                   [p["R1"] * c(t1) - p["R2"] * c(t12) + p["L3"] * c(t123),
                    -p["R2"] * c(t12) + p["L3"] * c(t123), p["L3"] * c(t123)]])]
    W = [np.array([[1.0, 0, 0]]), np.array([[1.0, 1, 0]]), np.array([[1.0, 1, 1]])]
    return sum(p[f"m{i + 1}"] * J[i].T @ J[i] + p[f"I{i + 1}"] * W[i].T @ W[i]
               for i in range(3))


def _brute_force(plant: dict, q, error):
    """(512, 3) per-input margins [dB], corners in itertools.product((-1, 1), repeat=9)
    order, and the (512, 3, 3) matrices M^-1 M_hat."""
    Minv = np.linalg.inv(_mass_matrix(q, plant))
    per_input, mats = [], []
    for signs in itertools.product((-1.0, 1.0), repeat=9):
        model = dict(plant)
        for f, sgn in zip(FIELDS, signs, strict=True):
            model[f] = plant[f] * (1 + error * sgn)
        X = Minv @ _mass_matrix(q, model)
        mats.append(X)
        per_input.append([min(20 * math.log10(abs(X[i, i]) / abs(X[j, i]))
                              for j in range(3) if j != i) for i in range(3)])
    return np.array(per_input), np.array(mats)


@pytest.fixture(scope="module")
def plant():
    return ScaraParameters.nominal().replace(R1=0.24, R2=0.19)


def test_512_corners_against_the_brute_force(plant):
    """Every corner's margin (min over inputs) at three other configurations and
    5 / 7 / 10 / 20 % errors, at 10 Hz: within 1e-9 dB (round-off of 3x3 inverses whose
    off-diagonal terms are 1e-2 - 1e-4 of the diagonal)."""
    p = plant.as_dict()
    for error in (0.05, 0.07, 0.10, 0.20):
        lib = corner_margins_db(error, CONFIGS, freq_hz=10.0, params=plant)
        for k, q in enumerate(CONFIGS):
            per_input, _ = _brute_force(p, q, error)
            np.testing.assert_allclose(lib[k], per_input.min(axis=1), rtol=0, atol=1e-9,
                                       err_msg=f"{error} {q}")


def test_worst_case_and_table_gains_at_three_frequencies(plant):
    """The worst corner, its per-input margins and the velocity gains [dB] of Tables
    G.1 / G.2 (|G| w: the report's velocity spectra) at 10 Hz, 3 Hz and 40 Hz: the rigid
    margin does not depend on the frequency, the gains shift by -20 log10(f / 10 Hz)."""
    p = plant.as_dict()
    q = CONFIGS[0]
    per_input, mats = _brute_force(p, q, 0.07)
    k = int(np.argmin(per_input.min(axis=1)))
    for f in (10.0, 3.0, 40.0):
        res = worst_case_decoupling(0.07, q, freq_hz=f, params=plant, check_interior=False)
        assert res.margin_db == pytest.approx(per_input.min(), abs=1e-9)
        np.testing.assert_allclose(res.all_per_input_margins_db, per_input, atol=1e-9)
        # the worst corner (ties between corners would allow another index: none here)
        np.testing.assert_array_equal(res.signs, np.array(list(itertools.product(
            (-1.0, 1.0), repeat=9)))[k])
        w = 2 * math.pi * f
        want_vel = 20 * np.log10(np.abs(mats[k]) / w)
        np.testing.assert_allclose(res.velocity_gains_db, want_vel, atol=1e-9)
        np.testing.assert_allclose(res.gains_db, want_vel - 20 * math.log10(w), atol=1e-9)
        g = res.report_gains()
        assert g["G12"] == pytest.approx(want_vel[1, 0], abs=1e-9)   # input 1 -> output 2


def test_each_input_of_table_g2_against_the_brute_force(plant):
    """Table G.2's per-input question (elbow, wrist inputs) at 7 %: the worst corner of
    that input's column alone."""
    q = CONFIGS[1]
    per_input, _ = _brute_force(plant.as_dict(), q, 0.07)
    for i in (0, 1, 2):
        lib = corner_margins_db(0.07, [q], freq_hz=[10.0, 25.0], params=plant,
                                input_joint=i)[0]
        np.testing.assert_allclose(lib, per_input[:, i], rtol=0, atol=1e-9)
