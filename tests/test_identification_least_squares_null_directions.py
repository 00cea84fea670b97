"""The least-squares refusal (eq. 2.5) with several near-null directions.

The tests of tests/test_mutation_identification_least_squares.py refuse regressors with one
small singular value or an exactly singular one; here the elbow and the wrist move 100
times less than the shoulder, so the column-scaled regressor has three singular values
between 1/400 and 1/50 of its largest. With ``max_condition=50`` all three are
undetermined directions: the refusal must show each of them (an SVD of the exact
regressor in the test tells how many there are and what they span).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from scara_drake.dynamics import regressor
from scara_drake.identification import estimate_base_parameters
from tests.test_mutation_identification_least_squares import A_TRUE, NAMES, T, _motion


def _small_motion():
    t = np.arange(0.0, 6.0, T)
    q, qd, qdd = _motion(t)
    scale = np.array([1.0, 0.01, 0.01])
    return t, q * scale, qd * scale, qdd * scale


def _directions(message):
    text = message.split("scaled parameters: ")[1].split(". Excite")[0]
    out = []
    for combo in text.split("; "):
        parts = combo.split()
        v = np.zeros(6)
        for c, name in zip(parts[::2], parts[1::2], strict=True):
            v[NAMES.index(name)] = float(c)
        out.append(v)
    return out


def test_every_near_null_direction_is_shown():
    t, q, qd, qdd = _small_motion()
    A = regressor(q, qd, qdd).reshape(-1, 6)
    As = A / np.linalg.norm(A, axis=0)
    _, s, Vt = np.linalg.svd(As, full_matrices=False)
    small = s < s[0] / 50
    # the design of the test: three directions below 1/50 (the largest of them 1/99), none
    # below 1/1000, and the second singular value far above them (a threshold relative to
    # it would see fewer)
    assert np.count_nonzero(small) == 3 and s[-1] > s[0] / 1000
    assert np.count_nonzero(s < s[1] / 50) < 3
    with pytest.raises(ValueError) as err:
        estimate_base_parameters(t, q, regressor(q, qd, qdd) @ A_TRUE, max_condition=50)
    msg = str(err.value)
    cond = s[0] / s[-1]
    # the module's regressor is built from filtered, trimmed data: within 5 % of the exact
    shown = float(msg.split("condition number ")[1].split(" > 50")[0])
    assert shown == pytest.approx(cond, rel=0.05)
    dirs = _directions(msg)
    assert len(dirs) == 3
    null = Vt[small]                                  # orthonormal rows: the near-null space
    for v in dirs:
        # printed to two digits, entries below 0.05 dropped: within 0.1 of the space
        u = v / np.linalg.norm(v)
        assert np.linalg.norm(u - null.T @ (null @ u)) < 0.1, v
    # and they span it: three independent directions of a three-dimensional space
    assert np.linalg.matrix_rank(np.array(dirs), tol=0.05) == 3
    # every parameter with a share above 0.2 of the near-null space is named
    weight = np.sqrt(np.sum(null ** 2, axis=0))
    named = msg.split("do not determine ")[1].split(" (")[0].split(", ")
    assert named == [NAMES[i] for i in np.nonzero(weight > 0.2)[0]]
    assert not math.isinf(cond)
