"""Independent reference for the kinematics of eq. 2.9 / 2.10: forward kinematics written
here, the Jacobian against central differences, inverse kinematics round trips on both
elbow branches with R1 != R2 and several R3, the workspace boundary and beyond, singular
poses, and a GL Cartesian move against the straight line it promises."""

import math

import numpy as np
import pytest

from scara_drake import ScaraParameters
from scara_drake import kinematics as kin
from scara_drake.trajectory import CartesianMove

GEOMETRIES = [(0.21, 0.21, 0.25), (0.25, 0.18, 0.0), (0.18, 0.25, 0.3), (0.30, 0.10, 0.05)]


def _params(R1, R2, R3):
    return ScaraParameters.nominal().replace(R1=R1, R2=R2, R3=R3)


def _fk(q, R1, R2, R3):
    """Eq. 2.9: x2 = x1 - R2 cos(t1 + t2), x3 = x2 + R3 cos(t1 + t2 + t3)."""
    t1, t12, t123 = q[0], q[0] + q[1], q[0] + q[1] + q[2]
    return (R1 * math.cos(t1) - R2 * math.cos(t12) + R3 * math.cos(t123),
            R1 * math.sin(t1) - R2 * math.sin(t12) + R3 * math.sin(t123), t123)


def _wrapped(a):
    return (a + math.pi) % (2 * math.pi) - math.pi


@pytest.mark.parametrize("geometry", GEOMETRIES)
def test_forward_jacobian_and_inverse_round_trips(geometry):
    """FK to 1e-15 m (the same three terms), the Jacobian to central differences (step
    1e-6: truncation (1e-6)^2 / 6 times lengths < 1, rounding eps |t123| / 1e-6 < 4e-9 with
    |t123| up to 17 rad, so 1e-8), IK back to the pose to
    1e-13 m on both branches, and to the same q on the branch q came from (1e-9 rad:
    |sin q2| > 0.05 keeps it well conditioned)."""
    p = _params(*geometry)
    rng = np.random.default_rng(3)
    for _ in range(60):
        q = rng.uniform(-p.q_limit, p.q_limit, 3)
        want = _fk(q, *geometry)
        got = kin.forward(q, p)
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-15)
        h = 1e-6
        fd = np.column_stack([(np.array(_fk(q + h * e, *geometry))
                               - np.array(_fk(q - h * e, *geometry))) / (2 * h)
                              for e in np.eye(3)])
        np.testing.assert_allclose(kin.jacobian(q, p), fd, rtol=0, atol=1e-8)
        if abs(math.sin(q[1])) < 0.05:
            continue
        for elbow in (1, -1):
            qi = kin.inverse(*want, p, elbow=elbow, near=q)
            back = _fk(qi, *geometry)
            assert abs(back[0] - want[0]) < 1e-13 and abs(back[1] - want[1]) < 1e-13
            assert abs(_wrapped(back[2] - want[2])) < 1e-13
            assert elbow * math.sin(qi[1]) >= 0.0
            assert np.all(np.abs(qi) <= p.q_limit)
            if elbow * math.sin(q[1]) > 0:
                np.testing.assert_allclose(qi, q, rtol=0, atol=1e-9)


@pytest.mark.parametrize("geometry", GEOMETRIES[:3])
def test_workspace_boundary_singular_poses_and_beyond(geometry):
    """On the outer and inner boundary (sin q2 = 0: det J = -R1 R2 sin q2 = 0) the
    solution reaches the target to 1e-12 m; 1e-9 m beyond, a ValueError names the target,
    the radius to 1e-9 and how far beyond (before: 'radius 0.43 m, outside [0.07, 0.43]')."""
    R1, R2, R3 = geometry
    p = _params(*geometry)
    th, phi = 0.7, 0.3
    for r in (R1 + R2, abs(R1 - R2)):
        x, y = r * math.cos(phi) + R3 * math.cos(th), r * math.sin(phi) + R3 * math.sin(th)
        qi = kin.inverse(x, y, th, p)
        back = _fk(qi, *geometry)
        assert math.hypot(back[0] - x, back[1] - y) < 1e-12
        assert abs(math.sin(qi[1])) < 1e-7
        assert abs(np.linalg.det(kin.jacobian(qi, p))) < 1e-7
    for r, side in ((R1 + R2 + 1e-9, "beyond the reach R1 \\+ R2"),
                    (abs(R1 - R2) - 1e-9, "inside the inner limit")):
        if r < 0:
            continue
        x, y = r * math.cos(phi) + R3 * math.cos(th), r * math.sin(phi) + R3 * math.sin(th)
        with pytest.raises(kin.UnreachableError,
                           match=rf"target \(x={x:.9g}, y={y:.9g}, theta_end=0\.7\) puts "
                                 rf"the wrist at radius {r:.9g} m, 1e-09 m {side}"):
            kin.inverse(x, y, th, p)
    with pytest.raises(ValueError, match="outside the reachable annulus"):
        kin.inverse(1.0, 0.0, 0.0, p)


def test_gl_move_follows_its_straight_line_with_fixed_orientation():
    """A GL move with R1 != R2: at every sample the FK of its joints (written here) lies on
    the segment, orientation constant, and the joint velocity maps to the line's
    direction through the Jacobian (1e-12 m, 1e-10 m/s)."""
    geometry = (0.25, 0.18, 0.1)
    p = _params(*geometry)
    move = CartesianMove((0.30, 0.05), (0.10, 0.25), 0.3, 1.0, kind="GL", theta_end=0.4,
                         params=p, q_near=[0.2, 2.0, -1.0])
    t = np.linspace(move.t_start, move.t_end, 57)
    q, qd, _ = move.evaluate(t)
    d = np.array([0.10 - 0.30, 0.25 - 0.05]) / math.hypot(0.2, 0.2)
    for k in range(t.size):
        x, y, th = _fk(q[k], *geometry)
        rel = np.array([x - 0.30, y - 0.05])
        assert abs(rel[0] * d[1] - rel[1] * d[0]) < 1e-12      # on the line
        assert -1e-12 <= rel @ d <= math.hypot(0.2, 0.2) + 1e-12
        assert abs(_wrapped(th - 0.4)) < 1e-12
        v = kin.jacobian(q[k], p) @ qd[k]
        assert abs(v[0] * d[1] - v[1] * d[0]) < 1e-10 and abs(v[2]) < 1e-10
    x1, y1, _ = _fk(q[-1], *geometry)
    assert math.hypot(x1 - 0.10, y1 - 0.25) < 1e-12
