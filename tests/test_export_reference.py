"""Independent reference for the controller export (ch. 5): the exported numbers, run through
difference equations written here from eqs. 5.1-5.7 and the outer-loop laws (3.3, 4.8,
4.12-4.14), against the library's discrete outer loop (``make_outer_loop``) for a step and
a ramp of the reference, at 500 Hz, 2 kHz and 4 kHz.

The coefficients themselves are checked against a Tustin derivation written out here
(s = K (z - 1) / (z + 1), K = 2 / T) and against ``scipy.signal.cont2discrete`` (bilinear),
the observer against its own defining property (exact on a ZOH-driven double integrator).
"""

import math

import numpy as np
import pytest
import scipy.signal

from scara_drake.export import controller_coefficients
from scara_drake.gains import FINAL_GAINS
from scara_drake.outer_loops import make_outer_loop

N = 240
RATES = (500.0, 2000.0, 4000.0)
CASES = [("pd", None), ("pd", FINAL_GAINS), ("pd_lowpass", None),
         ("observer_corrector", None), ("decentralized", None)]


def _run_library(diagram, inputs):
    """The library's discrete outer loop stepped sample by sample (output, then update)."""
    ctx = diagram.CreateDefaultContext()
    xd = diagram.AllocateDiscreteVariables()
    out = []
    for k in range(N):
        for name in ("q", "q_ref", "qd_ref", "qdd_ref", "error_gated"):
            if diagram.HasInputPort(name):
                diagram.GetInputPort(name).FixValue(ctx, inputs[name][k])
        out.append(diagram.GetOutputPort("command").Eval(ctx).copy())
        diagram.CalcForcedDiscreteVariableUpdate(ctx, xd)
        ctx.SetDiscreteState(xd)
    return np.array(out)


def _tustin_2nd(w, zeta, T, numerator):
    """Tustin of numerator(s) / (s^2 + 2 zeta w s + w^2), by hand: (b, a) in z^-1, a[0] = 1.

    ``numerator``: "lowpass" (w^2) or "derivative" (w^2 s)."""
    K = 2.0 / T
    d = np.array([K * K + 2 * zeta * w * K + w * w, 2 * w * w - 2 * K * K,
                  K * K - 2 * zeta * w * K + w * w])
    n = w * w * (np.array([1.0, 2.0, 1.0]) if numerator == "lowpass"
                 else K * np.array([1.0, 0.0, -1.0]))
    return n / d[0], d / d[0]


def _filter(b, a, u):
    """y[n] = b0 u[n] + b1 u[n-1] + b2 u[n-2] - a1 y[n-1] - a2 y[n-2], zero initial state."""
    y = np.zeros_like(u)
    for n in range(u.size):
        y[n] = sum(b[k] * u[n - k] for k in range(3) if n - k >= 0) \
            - sum(a[k] * y[n - k] for k in (1, 2) if n - k >= 0)
    return y


def _lp(section, j):
    return [section[k][j] for k in ("b2", "b1", "b0")], [section[k][j] for k in
                                                         ("a2", "a1", "a0")]


def _reference_law(c, inputs):
    """The exported controller run by hand from its numbers, joint by joint."""
    T = c["period_s"]
    pd, it = c["pd"], c["integrator"]
    out = np.zeros((N, 3))
    for j in range(3):
        q, qr, qdr, qddr = (inputs[k][:, j] for k in ("q", "q_ref", "qd_ref", "qdd_ref"))
        kp, kd, c0, c1 = pd["kp"][j], pd["kd"][j], pd["c0"][j], pd["c1"][j]
        q_prev = np.r_[0.0, q[:-1]]                 # the differentiator starts from q = 0
        v_raw = (q - q_prev) / T                    # eq. 5.1
        if c["structure"] == "observer_corrector":
            A = np.asarray(c["observer"]["A"][j])
            B = np.asarray(c["observer"]["B"][j])
            co = c["corrector"]
            b, a = _lp(co, j)
            db = [co[k][j] for k in ("db2", "db1", "db0")]
            x = np.zeros(2)
            r_hist, th_hist, dth_hist = [], [], []
            for n in range(N):
                qo, vo = x
                r_hist.append(q[n] - qo)
                r = np.array(r_hist[::-1][:3] + [0.0] * 3)[:3]
                th = b @ r - a[1] * (th_hist[-1] if n >= 1 else 0.0) \
                    - a[2] * (th_hist[-2] if n >= 2 else 0.0)
                dth = db @ r - a[1] * (dth_hist[-1] if n >= 1 else 0.0) \
                    - a[2] * (dth_hist[-2] if n >= 2 else 0.0)
                th_hist.append(th)
                dth_hist.append(dth)
                qs, vs = qo + th, vo + dth          # substitute signals, + + (eq. 4.14)
                u = qddr[n] + kp * (qr[n] - qs) + kd * (qdr[n] - vs)
                out[n, j] = u
                x = A @ x + B @ np.array([q[n], u])  # the observer sees the PD's u
            continue
        if c["velocity_source"] == "lowpass":
            v = _filter(*_lp(c["velocity_lowpass"], j), v_raw)
            fb = kp * (qr - q) + kd * (qdr - v)
        else:
            # the exported equation: u_fb = kp q_ref + kd qd_ref - (c0 q[n] + c1 q[n-1])
            fb = kp * qr + kd * qdr - (c0 * q + c1 * q_prev)
        if it["enabled"]:
            fb = fb + np.cumsum(it["ki_T"][j] * (qr - q))    # backward Euler (eq. 5.3)
        if c["feedback_lowpass"] is not None:
            fb = _filter(*_lp(c["feedback_lowpass"], j), fb)   # eq. 5.7
        out[:, j] = fb + (0.0 if c["structure"] == "decentralized" else qddr)
    return out


def _signals(T, kind):
    """A step (q_ref by 1e-3 rad, qd_ref = 0) or a ramp (q_ref = v t, qd_ref = v) of the
    reference from sample 7 on, with a measured q that lags and overshoots it."""
    t = np.arange(N) * T
    on = (t >= 7 * T)[:, None]
    v = np.array([0.8, -1.3, 2.1])
    if kind == "step":
        qr, qdr = np.where(on, 1e-3 * np.array([1.0, -0.5, 2.0]), 0.0), np.zeros((N, 3))
    else:
        qr, qdr = np.where(on, (t[:, None] - 7 * T) * v, 0.0), np.where(on, v, 0.0)
    q = 0.9 * np.vstack([np.zeros((3, 3)), qr[:-3]]) + 1e-5 * np.sin(300 * t)[:, None]
    return {"q": q, "q_ref": qr, "qd_ref": qdr, "qdd_ref": np.zeros((N, 3)),
            "error_gated": qr - q}


@pytest.mark.parametrize("rate", RATES)
@pytest.mark.parametrize("outer_loop,gains", CASES)
def test_exported_difference_equations_reproduce_the_library(outer_loop, gains, rate):
    """Step and ramp of the reference: the exported numbers run by hand = make_outer_loop.

    Before the fix the export stated eq. 5.2 on e = q_ref - q (u_fb = c0 e[n] + c1 e[n-1]),
    which differentiates the reference: on the 1e-3 rad step at 1 kHz that gave a kick of
    kd 1e-3 / T = 50.3 rad/s^2 on the shoulder where the library's PD gives 0.63 rad/s^2,
    and kd v = 40.2 rad/s^2 at the first sample of the ramp. Round-off: commands reach
    about 1e3 (ramp, kd v), the filters sum a few hundred terms: 1e-9 relative."""
    c = controller_coefficients(outer_loop, gains, sample_rate_hz=rate)
    assert c["pd"]["equation"] == ("u_fb[n] = kp q_ref[n] + kd qd_ref[n] - (c0 q[n] + c1 "
                                   "q[n-1])")
    lib_loop = make_outer_loop(outer_loop, gains, period=c["period_s"])
    for kind in ("step", "ramp"):
        sig = _signals(c["period_s"], kind)
        lib = _run_library(lib_loop, sig)
        ours = _reference_law(c, sig)
        scale = np.abs(lib).max()
        assert scale > 1e-3
        np.testing.assert_allclose(ours, lib, rtol=0, atol=1e-9 * scale, err_msg=kind)


def test_eq_5_2_on_the_error_differs_from_the_library_on_a_step():
    """Why the exported equation differentiates the measurement only: eq. 5.2's
    c0 e[n] + c1 e[n-1] on e = q_ref - q adds kd (Delta q_ref) / T at the step."""
    c = controller_coefficients("pd")
    T = c["period_s"]
    sig = _signals(T, "step")
    lib = _run_library(make_outer_loop("pd", period=T), sig)
    e = sig["q_ref"] - sig["q"]
    e_prev = np.vstack([np.zeros((1, 3)), e[:-1]])
    eq52 = np.asarray(c["pd"]["c0"]) * e + np.asarray(c["pd"]["c1"]) * e_prev
    kick = np.asarray(c["pd"]["kd"]) * 1e-3 * np.array([1.0, -0.5, 2.0]) / T
    np.testing.assert_allclose((eq52 - lib)[7], kick, rtol=1e-9)


@pytest.mark.parametrize("rate", RATES)
def test_coefficients_against_a_hand_tustin_and_scipy(rate):
    """Every second-order section against the hand Tustin (rtol 1e-12: a handful of
    roundings on numbers of order 1) and scipy's bilinear cont2discrete (1e-10: its own
    state-space route); the corrector's state space has the same transfer functions."""
    T = 1.0 / rate
    for outer_loop, gains in CASES:
        c = controller_coefficients(outer_loop, gains, sample_rate_hz=rate)
        sections = [(c[k], "lowpass") for k in ("velocity_lowpass", "feedback_lowpass")
                    if c[k] is not None]
        if c["corrector"] is not None:
            sections.append((c["corrector"], "lowpass"))
        for sec, kind in sections:
            for j in range(3):
                w, z = 2 * math.pi * sec["freq_hz"][j], sec["damping"][j]
                b, a = _tustin_2nd(w, z, T, kind)
                got_b, got_a = _lp(sec, j)
                np.testing.assert_allclose(got_b, b, rtol=1e-12, atol=1e-15)
                np.testing.assert_allclose(got_a, a, rtol=1e-12, atol=1e-15)
                bs, as_, _ = scipy.signal.cont2discrete(([w * w], [1, 2 * z * w, w * w]), T,
                                                        method="bilinear")
                np.testing.assert_allclose(got_b, np.ravel(bs), rtol=1e-10, atol=1e-15)
                np.testing.assert_allclose(got_a, as_, rtol=1e-10)
        co = c["corrector"]
        if co is None:
            continue
        for j in range(3):
            w, z = 2 * math.pi * co["freq_hz"][j], co["damping"][j]
            b, a = _tustin_2nd(w, z, T, "derivative")
            np.testing.assert_allclose([co[k][j] for k in ("db2", "db1", "db0")], b,
                                       rtol=1e-12, atol=1e-12 * abs(b[0]))
            ss = co["state_space"]
            A, B, C, D = (np.asarray(ss[k][j]) for k in "ABCD")
            for row, bb in ((0, _tustin_2nd(w, z, T, "lowpass")[0]), (1, b)):
                num, den = scipy.signal.ss2tf(A, B, C[row:row + 1], D[row:row + 1])
                np.testing.assert_allclose(den, a, rtol=1e-9, atol=1e-12)
                np.testing.assert_allclose(num[0], bb, rtol=1e-8, atol=1e-9 * abs(bb).max())


@pytest.mark.parametrize("rate", RATES)
def test_observer_is_exact_on_a_zoh_double_integrator(rate):
    """The exported observer started at the true state follows q'' = u (u held over each
    sample) exactly, and its poles are exp(p T) of s^2 + 2 xi w s + w^2 (eq. 4.8)."""
    c = controller_coefficients("observer_corrector", sample_rate_hz=rate)
    T = c["period_s"]
    ob = c["observer"]
    u = 30.0 * np.sin(np.arange(N) * 0.05) + 5.0
    for j in range(3):
        A, B = np.asarray(ob["A"][j]), np.asarray(ob["B"][j])
        q, v = 0.3, -0.7
        x = np.array([q, v])
        for n in range(N):
            np.testing.assert_allclose(x, [q, v], rtol=0, atol=1e-12)
            x = A @ x + B @ np.array([q, u[n]])
            q, v = q + v * T + u[n] * T * T / 2, v + u[n] * T
        w, xi = 2 * math.pi * ob["freq_hz"][j], ob["damping"][j]
        want = np.sort_complex(np.exp(np.roots([1.0, 2 * xi * w, w * w]) * T))
        np.testing.assert_allclose(np.sort_complex(np.linalg.eigvals(A)), want, atol=1e-6)
