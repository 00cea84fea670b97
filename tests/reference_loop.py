"""An independent sampled-data simulation of the SCARA's closed loops (audit 9).

Written from the report's equations and REPORT_NOTES, not from the library: the rigid arm
of (C.2) / corrected (C.3) in base parameters computed here from m, I, L, R (eq. 2.4),
integrated by classical RK4 on a fine grid with the torque held between samples (ZOH); the
encoders read exactly Tc before each actuation instant (the integration stops there, no
extrapolation); the controller's difference equations written out per joint: the
backward difference (eq. 5.1), the Tustin lowpass (eqs. 5.4-5.7, bilinear coefficients by
hand), the prediction observer on the ZOH double integrator with poles exp(p T) (eq. 4.8),
the corrector Gc by Tustin with theta_s = theta_o + theta_c (eqs. 4.11-4.15, Fig. 4.1's
sign), the PD with acceleration feed-forward (eq. 3.3), computed torque (eq. 3.1), App.
J's decentralised PD, the DAC of eq. 2.8 (round half up, 16 bits) and the encoders' round
to the nearest count.

Audit 15 adds the flexible modes of section 2.4 (``Setup.flex``) and Table 6.1's static
integrator with the feedback lowpass of ch. 6 (``ki``, ``lowpass_on="feedback"``): each
mode k of joint i is the oscillator eta'' + 2 zeta w eta' + w^2 eta = g tau_i (g = c / J_i)
under the held torque, advanced over every sub-interval by its closed-form (underdamped)
solution, written out here, and added to joint i's encoder reading at the sample instant.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


def bps(p) -> np.ndarray:
    """Eq. 2.4 from the physical parameters."""
    return np.array([p.I1 + p.m1 * p.L1 ** 2 + (p.m2 + p.m3) * p.R1 ** 2,
                     (p.m2 * p.L2 + p.m3 * p.R2) * p.R1, p.m3 * p.L3 * p.R1,
                     p.m3 * p.L3 * p.R2, p.I2 + p.m2 * p.L2 ** 2 + p.m3 * p.R2 ** 2,
                     p.I3 + p.m3 * p.L3 ** 2])


def mass(q, a) -> np.ndarray:
    """(C.2): M(q) in base parameters."""
    c2, c3, c23 = math.cos(q[1]), math.cos(q[2]), math.cos(q[1] + q[2])
    m11 = a[0] + a[4] + a[5] - 2 * a[1] * c2 + 2 * a[2] * c23 - 2 * a[3] * c3
    m12 = a[4] + a[5] - a[1] * c2 + a[2] * c23 - 2 * a[3] * c3
    m13 = a[5] + a[2] * c23 - a[3] * c3
    m22 = a[4] + a[5] - 2 * a[3] * c3
    m23 = a[5] - a[3] * c3
    return np.array([[m11, m12, m13], [m12, m22, m23], [m13, m23, a[5]]])


def bias(q, v, a) -> np.ndarray:
    """(C.3) with the factor a3 in h3 (REPORT_NOTES)."""
    s2, s3, s23 = math.sin(q[1]), math.sin(q[2]), math.sin(q[1] + q[2])
    v1, v2, v3 = v
    h1 = (a[1] * s2 * (v2 ** 2 + 2 * v1 * v2)
          - a[2] * s23 * (v2 ** 2 + v3 ** 2 + 2 * v1 * v2 + 2 * v1 * v3 + 2 * v2 * v3)
          + a[3] * s3 * (v3 ** 2 + 2 * v1 * v3 + 2 * v2 * v3))
    h2 = -a[1] * s2 * v1 ** 2 + a[2] * s23 * v1 ** 2 + a[3] * s3 * (v3 ** 2 + 2 * v1 * v3
                                                                    + 2 * v2 * v3)
    h3 = a[2] * s23 * v1 ** 2 - a[3] * s3 * (v1 ** 2 + v2 ** 2 + 2 * v1 * v2)
    return np.array([h1, h2, h3])


def _rk4(x, tau, a, h, n, friction=None):
    """x = [q; v] (and, with a friction that has state, its bristles d, d' = v): ``friction``
    None or an object whose ``force(v, d)`` is the friction Ff opposing the motion (audit 16,
    tests/reference_friction.py)."""
    def f(x):
        ff = 0.0 if friction is None else friction.force(x[3:6], x[6:])
        acc = np.linalg.solve(mass(x[:3], a), tau - ff - bias(x[:3], x[3:6], a))
        return np.concatenate((x[3:6], acc, x[3:6][:x.size - 6]))
    for _ in range(n):
        k1 = f(x)
        k2 = f(x + h / 2 * k1)
        k3 = f(x + h / 2 * k2)
        k4 = f(x + h * k3)
        x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return x


def mode_step(eta, deta, w, zeta, force, t):
    """The oscillator eta'' + 2 zeta w eta' + w^2 eta = force (constant, 0 < zeta < 1)
    advanced by t from (eta, deta): eta = force / w^2 + e^(-sigma t) (A cos wd t + B sin
    wd t), A = eta0 - force / w^2, B = (deta0 + sigma A) / wd."""
    sigma, wd = zeta * w, w * math.sqrt(1.0 - zeta * zeta)
    ss = force / (w * w)
    A = eta - ss
    B = (deta + sigma * A) / wd
    e, c, s = math.exp(-sigma * t), math.cos(wd * t), math.sin(wd * t)
    return ss + e * (A * c + B * s), e * (deta * c - (sigma * B + wd * A) * s)


def trapezoid(q0, q1, v_max, a_max, t_start=0.0, grid=None):
    """Closed-form synchronised trapezoid / triangle: returns f(t) -> (q, qd, qdd). With
    ``grid`` the acceleration and the cruise last whole multiples of it (rounded up) and the
    normalised profile is rescaled to still reach 1."""
    q0, q1 = np.asarray(q0, float), np.asarray(q1, float)
    d = q1 - q0
    mv = np.abs(d) > 0
    v = float(np.min(np.broadcast_to(v_max, (3,))[mv] / np.abs(d[mv])))
    acc = float(np.min(np.broadcast_to(a_max, (3,))[mv] / np.abs(d[mv])))
    if v * v <= acc:
        ta, tf = v / acc, v / acc + 1.0 / v
    else:
        ta = 1.0 / math.sqrt(acc)
        tf = 2 * ta
        v = acc * ta
    if grid is not None:
        tv = math.ceil((tf - 2 * ta) / grid - 1e-9) * grid if tf > 2 * ta + 1e-12 else 0.0
        ta = math.ceil(ta / grid - 1e-9) * grid
        tf = 2 * ta + tv
        v = 1.0 / (ta + tv)           # area v (ta + tv) = 1
        acc = v / ta

    def f(t):
        u = t - t_start
        if u < 0:
            s, sd, sdd = 0.0, 0.0, 0.0
        elif u < ta:
            s, sd, sdd = acc * u * u / 2, acc * u, acc
        elif u < tf - ta:
            s, sd, sdd = acc * ta * ta / 2 + v * (u - ta), v, 0.0
        elif u < tf:
            r = tf - u
            s, sd, sdd = 1.0 - acc * r * r / 2, acc * r, -acc
        else:
            s, sd, sdd = 1.0, 0.0, 0.0
        return q0 + s * d, sd * d, sdd * d
    f.t_end = t_start + tf
    f.peak = (v * np.abs(d), acc * np.abs(d))
    return f


def tustin2(w, zeta, T, numerator):
    """Bilinear map of numerator(s) / (s^2 + 2 zeta w s + w^2), numerator 'w2' or 'w2s':
    (b, a) in powers z^0, z^-1, z^-2 with a[0] = 1."""
    K = 2.0 / T
    a = np.array([K * K + 2 * zeta * w * K + w * w, 2 * w * w - 2 * K * K,
                  K * K - 2 * zeta * w * K + w * w])
    b = w * w * (np.array([1.0, 2.0, 1.0]) if numerator == "w2" else K * np.array([1.0, 0, -1.0]))
    return b / a[0], a / a[0]


class _Filter:
    """y[n] = b0 x[n] + b1 x[n-1] + b2 x[n-2] - a1 y[n-1] - a2 y[n-2], one channel."""

    def __init__(self, ba):
        self.b, self.a = ba
        self.x = np.zeros((2, 1))
        self.y = np.zeros((2, 1))

    def __call__(self, x):
        y = self.b[0] * x + self.b[1] * self.x[0] + self.b[2] * self.x[1] \
            - self.a[1] * self.y[0] - self.a[2] * self.y[1]
        self.x = np.vstack([x, self.x[0]])
        self.y = np.vstack([y, self.y[0]])
        return y


@dataclass
class Setup:
    outer: str
    ref: object                       # f(t) -> (q, qd, qdd)
    plant: object                     # ScaraParameters of the arm
    model: object                     # of the decoupler
    T: float = 1e-3
    tc: float = 0.21e-3
    wd_hz: tuple = (3.2, 1.3, 4.0)
    zeta: tuple = (1.0, 1.0, 1.0)
    lowpass_hz: tuple | None = None
    lowpass_zeta: tuple = (0.7, 0.7, 0.7)
    observer_hz: tuple | None = None
    observer_zeta: tuple = (1.0, 1.0, 1.0)
    corrector_hz: tuple | None = None
    corrector_zeta: tuple = (1 / math.sqrt(2),) * 3
    kp_nm: tuple | None = None         # decentralized, N m / rad
    kd_nm: tuple | None = None
    kc: tuple = (131.0, 283.0, 356.0)  # Ktau2dac controller
    ka: tuple | None = None            # amplifier
    quantize: float | None = None      # encoder step [rad]
    dac: bool = False
    substeps: int = 20
    kp: tuple | None = None            # [1/s^2], instead of wd^2 (Table 6.1's counts PD)
    kd: tuple | None = None            # [1/s], instead of 2 zeta wd
    ki: tuple | None = None            # static integrator [1/s^3] (Table 6.1)
    lowpass_on: str = "velocity"       # or "feedback": LP(kp e + kd de + ki x) (ch. 6)
    flex: tuple = ()                   # modes (joint, w [rad/s], zeta, c / J_i [1/(kg m^2)])
    friction: object = None           # the plant's joint friction (tests/reference_friction.py)
    compensation: object = None       # qd_ref -> Ff added to the command (the decoupler's)


def _observer_gain(f_hz, zeta, T):
    w = 2 * math.pi * f_hz
    p = np.roots([1.0, 2 * zeta * w, w * w])
    z = np.exp(p * T)
    s1, s2 = float(np.real(z.sum())), float(np.real(z.prod()))
    l1 = 2 - s1                     # det(zI - (Phi - L C)) = z^2 - (2 - l1) z + 1 - l1 + l2 T
    return l1, (s2 - 1 + l1) / T


def simulate_reference(s: Setup, n_samples: int, record: dict | None = None):
    """(t, y, e, tau_applied): samples n T, the encoder reading y_n = q(n T - Tc), the error
    q_ref(n T) - y_n, the torque held on [n T, (n + 1) T). ``record``, a dict, receives
    "q_rigid" and "deflection": the two parts of y_n before the encoder's rounding, and
    "state": the integrated state ([q; v], with bristles [q; v; d]) at the readings."""
    T, tc = s.T, s.tc
    a_true, a_mod = bps(s.plant), bps(s.model)
    kc = np.asarray(s.kc, float)
    ka = kc if s.ka is None else np.asarray(s.ka, float)
    w = 2 * math.pi * np.asarray(s.wd_hz, float)
    kp, kd = w * w, 2 * np.asarray(s.zeta) * w
    kp = kp if s.kp is None else np.asarray(s.kp, float)
    kd = kd if s.kd is None else np.asarray(s.kd, float)
    ki = np.zeros(3) if s.ki is None else np.asarray(s.ki, float)
    xi = np.zeros(3)                                    # the integrator's sum
    q0 = np.asarray(s.ref(0.0)[0], float)
    x = np.r_[q0, np.zeros(3)]
    if s.friction is not None and s.friction.stateful:
        x = np.r_[x, np.zeros(3)]                       # the bristles, relaxed at the start
    eta = np.zeros((len(s.flex), 2))                    # the modes' [eta, eta'] at rest

    def advance(x, eta, tau, h, m):
        """Rigid arm by RK4 (m steps of h), the modes exactly, over m h."""
        for k, (j, wk, zk, gk) in enumerate(s.flex):
            eta[k] = mode_step(eta[k, 0], eta[k, 1], wk, zk, gk * tau[j], h * m)
        return _rk4(x, tau, a_true, h, m, s.friction)

    def deflection():
        d = np.zeros(3)
        for k, (j, _, _, _) in enumerate(s.flex):
            d[j] += eta[k, 0]
        return d

    def read(q):
        return q if s.quantize is None else np.floor(q / s.quantize + 0.5) * s.quantize
    y_prev = read(q0)
    lp = None
    if s.lowpass_hz is not None:
        lps = [_Filter(tustin2(2 * math.pi * f, z, T, "w2"))
               for f, z in zip(s.lowpass_hz, s.lowpass_zeta, strict=True)]
        lp = lps
    if s.outer == "observer_corrector":
        L = [_observer_gain(f, z, T) for f, z in zip(s.observer_hz, s.observer_zeta,
                                                      strict=True)]
        xo = np.vstack([y_prev, np.zeros(3)])           # [theta_o; v_o] per joint
        gc = [(_Filter(tustin2(2 * math.pi * f, z, T, "w2")),
               _Filter(tustin2(2 * math.pi * f, z, T, "w2s")))
              for f, z in zip(s.corrector_hz, s.corrector_zeta, strict=True)]
    out_t, out_y, out_e, out_tau = [], [], [], []
    parts = [(q0, np.zeros(3))]
    n1 = max(1, round(s.substeps * (T - tc) / T)) if tc > 0 else s.substeps
    n2 = s.substeps - n1 if tc > 0 else 0
    y = y_prev
    for n in range(n_samples):
        t = n * T
        if s.friction is not None and s.friction.stateful:   # the slip projection at nT
            x[6:] = s.friction.project(x[6:], x[3:6])
        qr, qdr, qddr = (np.asarray(v, float) for v in s.ref(t))
        qd_raw = (y - y_prev) / T
        if s.outer == "pd_lowpass":
            qd_lp = np.array([lp[j](qd_raw[j:j + 1])[0] for j in range(3)])
        if s.outer == "pd":
            q_fb, qd_fb = y, qd_raw
        elif s.outer == "pd_lowpass":
            q_fb, qd_fb = y, qd_lp
        elif s.outer == "observer_corrector":
            r = y - xo[0]
            th_c = np.array([gc[j][0](r[j:j + 1])[0] for j in range(3)])
            dth_c = np.array([gc[j][1](r[j:j + 1])[0] for j in range(3)])
            q_fb, qd_fb = xo[0] + th_c, xo[1] + dth_c
        if s.outer == "decentralized":
            fb = np.asarray(s.kp_nm) * (qr - y) + np.asarray(s.kd_nm) * (qdr - qd_raw)
            tau_cmd = fb if lp is None else np.array([lp[j](fb[j:j + 1])[0] for j in range(3)])
        else:
            if np.any(ki > 0):                          # backward Euler, gated at rest
                xi = xi + T * np.where(np.abs(qdr) <= 1e-12, qr - y, 0.0)
            fb = kp * (qr - q_fb) + kd * (qdr - qd_fb) + ki * xi
            if lp is not None and s.lowpass_on == "feedback":
                fb = np.array([lp[j](fb[j:j + 1])[0] for j in range(3)])
            u = qddr + fb
            tau_cmd = mass(q_fb, a_mod) @ u + bias(q_fb, qd_fb, a_mod)
        if s.compensation is not None:
            tau_cmd = tau_cmd + s.compensation(qdr)
        if s.outer == "observer_corrector":
            for j in range(3):
                l1, l2 = L[j]
                inn = y[j] - xo[0, j]
                xo[:, j] = [xo[0, j] + T * xo[1, j] + T * T / 2 * u[j] + l1 * inn,
                            xo[1, j] + T * u[j] + l2 * inn]
        counts = tau_cmd * kc
        if s.dac:
            counts = np.clip(np.floor(counts + 0.5), -32768, 32767)
        tau = counts / ka
        out_t.append(t)
        out_y.append(y)
        out_e.append(qr - y)
        out_tau.append(tau)
        # integrate to the next reading (Tc before (n + 1) T), then to (n + 1) T
        x = advance(x, eta, tau, (T - tc) / n1, n1)
        parts.append((x[:3].copy(), deflection()))
        if record is not None:
            record.setdefault("state", []).append(x.copy())
        y_prev, y = y, read(parts[-1][0] + parts[-1][1])
        if n2:
            x = advance(x, eta, tau, tc / n2, n2)
    if record is not None:
        record["q_rigid"] = np.array([p[0] for p in parts[:n_samples]])
        record["deflection"] = np.array([p[1] for p in parts[:n_samples]])
        record["state"] = np.array(([np.r_[q0, np.zeros(x.size - 3)]]
                                    + record.get("state", []))[:n_samples])
    return (np.array(out_t), np.array(out_y), np.array(out_e), np.array(out_tau))
