"""Velocity sources of the outer loops (report sections 4.2, 5.2; Fig. 4.2).

All are discrete ``LinearSystem``s (C++, scalar-convertible) running at the servo period T,
wrapped in Diagrams with named ports; each channel is one joint, [shoulder, elbow, wrist].

* :func:`make_differentiator` -- raw backward difference v[n] = (q[n] - q[n-1]) / T (eq. 5.1).
* :func:`make_lowpass` -- second-order lowpass w^2 / (s^2 + 2 zeta w s + w^2) by Tustin
  (eqs. 5.4-5.7), used on the raw velocity (PD + lowpass) or on the PD output.
* :func:`make_observer` -- the per-joint state observer of eq. 4.8 on the decoupled model
  1/s^2, implemented digitally: the prediction observer
  x[n+1] = Phi x[n] + Gamma u[n] + L (theta[n] - x1[n]) on the ZOH-exact double integrator
  (u is held by the servo loop), with L placing the poles at z = exp(p T), p the roots of
  s^2 + 2 xi_o w_o s + w_o^2 of eq. 4.8 (k1 = 2 xi_o w_o, k2 = w_o^2). For a perfectly
  decoupled plant its estimate is exact at the samples once the error has decayed.
* :func:`make_corrector` -- the corrector lowpass Gc (eq. 4.12, xi_c = 1/sqrt 2 by default)
  on theta - theta_o (eq. 4.11), Tustin, with the substitute signal
  theta_s = theta_o + theta_c (eqs. 4.13-4.15 with the sign of Fig. 4.1, see REPORT_NOTES)
  and its velocity v_s = v_o + d theta_c / dt.

Discrete states start at zero in a default context; :func:`initialize_differentiator` and
:func:`initialize_observer` set them consistently with a resting initial configuration.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from pydrake.systems.framework import Context, Diagram, DiagramBuilder
from pydrake.systems.primitives import Demultiplexer, LinearSystem, MatrixGain, Multiplexer

from ..lti.model import LinearModel
from .hardware import check_period

__all__ = [
    "second_order_lowpass",
    "tustin_lowpass_coefficients",
    "observer_model",
    "observer_discrete",
    "corrector_model",
    "make_differentiator",
    "make_lowpass",
    "make_observer",
    "make_corrector",
    "initialize_observer",
    "initialize_differentiator",
]

_N = 3


def _per_joint(name: str, value, n: int = _N) -> np.ndarray:
    arr = np.full(n, float(value)) if np.ndim(value) == 0 else np.asarray(value, dtype=float)
    if arr.shape != (n,) or not np.all(np.isfinite(arr)) or np.any(arr <= 0):
        raise ValueError(f"{name} must be positive (scalar or {n} values), got {value!r}")
    return arr


def _positive(name: str, value) -> float:
    """``value`` as a finite positive float, else a ValueError naming ``name`` and the value
    (a negative frequency or damping flips the sign of 2 zeta w: an unstable filter)."""
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a positive number, got {value!r}") from None
    if not (math.isfinite(x) and x > 0.0):
        raise ValueError(f"{name} must be a positive number, got {value!r}")
    return x


def _below_nyquist(name: str, freq_hz: np.ndarray, period: float) -> None:
    """ValueError naming ``name`` if a frequency lies at or beyond the Nyquist frequency
    1 / (2 T): the Tustin map (eq. 5.4) and the pole map exp(p T) fold it onto a slower
    filter, no discrete equivalent (the rule of :func:`scara_drake.export.check_sample_rate`)."""
    nyq = 0.5 / period
    bad = np.asarray(freq_hz, dtype=float) >= nyq
    if np.any(bad):
        raise ValueError(f"{name} must lie below the Nyquist frequency {nyq:g} Hz of the "
                         f"{1.0 / period:g} Hz servo, got {freq_hz.tolist()!r}")


def _joints(n: int) -> int:
    if isinstance(n, bool) or int(n) != n or n < 1:
        raise ValueError(f"n (the number of joints) must be a positive integer, got {n!r}")
    return int(n)


def _block_diag(blocks: Sequence[np.ndarray]) -> np.ndarray:
    import scipy.linalg
    return scipy.linalg.block_diag(*blocks)


def second_order_lowpass(freq_hz: float, damping: float) -> LinearModel:
    """Continuous w^2 / (s^2 + 2 zeta w s + w^2), states [y, dy/dt] (eq. 4.12).

    ValueError naming the value for a frequency or damping that is not finite and positive.
    """
    w = 2 * math.pi * _positive("lowpass freq_hz", freq_hz)
    damping = _positive("lowpass damping", damping)
    A = np.array([[0.0, 1.0], [-w * w, -2 * damping * w]])
    return LinearModel(A, np.array([[0.0], [w * w]]), np.eye(2), np.zeros((2, 1)))


def tustin_lowpass_coefficients(freq_hz: float, damping: float, period: float):
    """(b, a) of the Tustin lowpass, b2 + b1 z^-1 + b0 z^-2 over a2 + a1 z^-1 + a0 z^-2.

    Eq. 5.5 with s = 2/T (z - 1)/(z + 1) (eq. 5.4), normalised to a2 = 1; the difference
    equation (5.7) is y[n] = b2 u[n] + b1 u[n-1] + b0 u[n-2] - a1 y[n-1] - a0 y[n-2].
    Returned in descending powers of z: b = [b2, b1, b0], a = [1, a1, a0].

    ValueError naming the value: a frequency or damping that is not finite and positive
    (a negative one gives poles at |z| > 1), a frequency at or beyond the Nyquist frequency
    1 / (2 T), a bad period.
    """
    import scipy.signal
    period = check_period(period)
    freq_hz = _positive("lowpass freq_hz", freq_hz)
    damping = _positive("lowpass damping", damping)
    _below_nyquist("lowpass freq_hz", np.array([freq_hz]), period)
    w = 2 * math.pi * freq_hz
    b, a = scipy.signal.bilinear([w * w], [1.0, 2 * damping * w, w * w], fs=1.0 / period)
    b = np.atleast_1d(b)
    b = np.r_[np.zeros(3 - b.size), b]
    return b / a[0], a / a[0]


def _tustin_ss(model: LinearModel, period: float) -> LinearModel:
    return model.c2d(period, method="tustin")


def observer_model(freq_hz: float, damping: float = 1.0) -> LinearModel:
    """Continuous observer of eq. 4.8 for one joint: inputs [theta, u], outputs [theta_o, v_o].

    xdot = [[-2 xi w, 1], [-w^2, 0]] x + [[2 xi w, 0], [w^2, 1]] [theta; u].
    ValueError naming the value for a frequency or damping that is not finite and positive.
    """
    w = 2 * math.pi * _positive("observer freq_hz", freq_hz)
    damping = _positive("observer damping", damping)
    k1, k2 = 2 * damping * w, w * w
    A = np.array([[-k1, 1.0], [-k2, 0.0]])
    B = np.array([[k1, 0.0], [k2, 1.0]])
    return LinearModel(A, B, np.eye(2), np.zeros((2, 2)))


def observer_discrete(freq_hz: float, damping: float, period: float) -> LinearModel:
    """Digital observer of eq. 4.8 for one joint (see the module docstring).

    Inputs [theta, u], outputs [theta_o, v_o] = the state (prediction form, no feedthrough).
    ValueError naming the value for a frequency or damping that is not finite and positive
    (a negative one places the poles outside the unit circle).
    """
    T = check_period(period)
    w = 2 * math.pi * _positive("observer freq_hz", freq_hz)
    damping = _positive("observer damping", damping)
    p = np.roots([1.0, 2 * damping * w, w * w])
    z = np.exp(p * T)
    s1, s2 = float(np.real(z[0] + z[1])), float(np.real(z[0] * z[1]))
    l1 = 2.0 - s1
    l2 = (s2 - 1.0 + l1) / T
    phi = np.array([[1.0, T], [0.0, 1.0]])
    gam = np.array([[T * T / 2], [T]])
    L = np.array([[l1], [l2]])
    A = phi - L @ np.array([[1.0, 0.0]])
    B = np.hstack([L, gam])
    return LinearModel(A, B, np.eye(2), np.zeros((2, 2)), dt=T)


def corrector_model(freq_hz: float, damping: float = 1 / math.sqrt(2)) -> LinearModel:
    """Continuous corrector Gc (eq. 4.12): input theta - theta_o, outputs [theta_c, dtheta_c]."""
    return second_order_lowpass(_positive("corrector freq_hz", freq_hz),
                                _positive("corrector damping", damping))


def _named(builder: DiagramBuilder, name: str) -> Diagram:
    diagram = builder.Build()
    diagram.set_name(name)
    return diagram


def _to_drake(models: Sequence[LinearModel], period: float) -> LinearSystem:
    A = _block_diag([m.A for m in models])
    B = _block_diag([m.B for m in models])
    C = _block_diag([m.C for m in models])
    D = _block_diag([m.D for m in models])
    return LinearSystem(A, B, C, D, period)


def _interleave(n_per: int, n: int = _N) -> np.ndarray:
    """Permutation taking [signal_a(n), signal_b(n)] to per-joint blocks [(a_i, b_i)]."""
    P = np.zeros((n_per * n, n_per * n))
    for j in range(n):
        for k in range(n_per):
            P[j * n_per + k, k * n + j] = 1.0
    return P


def make_differentiator(period: float, *, name: str = "differentiator",
                        n: int = _N) -> Diagram:
    """Backward difference v[n] = (q[n] - q[n-1]) / T (eq. 5.1), ``n`` joints (default the
    SCARA's 3).

    Ports: input ``q`` [rad]; output ``qd`` [rad/s]. State: q[n-1].
    """
    T = check_period(period)
    n = _joints(n)
    eye = np.eye(n)
    b = DiagramBuilder()
    sys = b.AddNamedSystem("backward_difference",
                           LinearSystem(np.zeros((n, n)), eye, -eye / T, eye / T, T))
    b.ExportInput(sys.get_input_port(0), "q")
    b.ExportOutput(sys.get_output_port(0), "qd")
    return _named(b, name)


def make_lowpass(freq_hz, damping, period: float, *, name: str = "lowpass",
                 port: str = "qd", n: int = _N) -> Diagram:
    """Second-order Tustin lowpass per channel (eqs. 5.4-5.7), ``n`` channels.

    Ports: input ``<port>_raw``; output ``<port>_filtered`` (same units). A frequency at or
    beyond the Nyquist frequency 1 / (2 T) is refused (ValueError naming it).
    """
    T = check_period(period)
    n = _joints(n)
    f = _per_joint("lowpass freq_hz", freq_hz, n)
    _below_nyquist("lowpass freq_hz", f, T)
    z = _per_joint("lowpass damping", damping, n)
    models = [_tustin_ss(second_order_lowpass(fi, zi).select(outputs=[0]), T)
              for fi, zi in zip(f, z, strict=True)]
    b = DiagramBuilder()
    sys = b.AddNamedSystem("tustin_lowpass", _to_drake(models, T))
    b.ExportInput(sys.get_input_port(0), f"{port}_raw")
    b.ExportOutput(sys.get_output_port(0), f"{port}_filtered")
    return _named(b, name)


def make_observer(freq_hz, damping, period: float, *, name: str = "observer",
                  n: int = _N) -> Diagram:
    """State observer of eq. 4.8 per joint (digital, poles at exp(p T)), ``n`` joints.

    Ports: inputs ``q`` (measured angle [rad]) and ``u`` (decoupled-plant input [rad/s^2]);
    outputs ``q_observed`` [rad] and ``qd_observed`` [rad/s]. The outputs depend on the
    state only (no feedthrough), so the loop u -> observer -> PD -> u is not algebraic.
    A frequency at or beyond the Nyquist frequency 1 / (2 T) is refused (ValueError).
    """
    T = check_period(period)
    n = _joints(n)
    f = _per_joint("observer freq_hz", freq_hz, n)
    _below_nyquist("observer freq_hz", f, T)
    z = _per_joint("observer damping", damping, n)
    models = [observer_discrete(fi, zi, T) for fi, zi in zip(f, z, strict=True)]
    b = DiagramBuilder()
    sys = b.AddNamedSystem("observer_dynamics", _to_drake(models, T))
    mux = b.AddNamedSystem("inputs", Multiplexer([n, n]))
    perm_in = b.AddNamedSystem("interleave", MatrixGain(_interleave(2, n)))
    perm_out = b.AddNamedSystem("deinterleave", MatrixGain(_interleave(2, n).T))
    demux = b.AddNamedSystem("outputs", Demultiplexer([n, n]))
    b.ExportInput(mux.get_input_port(0), "q")
    b.ExportInput(mux.get_input_port(1), "u")
    b.Connect(mux.get_output_port(0), perm_in.get_input_port(0))
    b.Connect(perm_in.get_output_port(0), sys.get_input_port(0))
    b.Connect(sys.get_output_port(0), perm_out.get_input_port(0))
    b.Connect(perm_out.get_output_port(0), demux.get_input_port(0))
    b.ExportOutput(demux.get_output_port(0), "q_observed")
    b.ExportOutput(demux.get_output_port(1), "qd_observed")
    return _named(b, name)


def make_corrector(freq_hz, damping, period: float, *, name: str = "corrector",
                   n: int = _N) -> Diagram:
    """Corrector lowpass Gc on theta - theta_o and the substitute signal (eqs. 4.11-4.15),
    ``n`` joints.

    Ports: inputs ``q`` (measured [rad]), ``q_observed``, ``qd_observed``; outputs
    ``q_correction`` (theta_c [rad]), ``q_substitute`` (theta_s = theta_o + theta_c [rad]) and
    ``qd_substitute`` (v_o + d theta_c/dt [rad/s]). A frequency at or beyond the Nyquist
    frequency 1 / (2 T) is refused (ValueError naming it).
    """
    T = check_period(period)
    n = _joints(n)
    f = _per_joint("corrector freq_hz", freq_hz, n)
    _below_nyquist("corrector freq_hz", f, T)
    z = _per_joint("corrector damping", damping, n)
    models = [_tustin_ss(corrector_model(fi, zi), T) for fi, zi in zip(f, z, strict=True)]
    eye, zero = np.eye(n), np.zeros((n, n))
    b = DiagramBuilder()
    inputs = b.AddNamedSystem("inputs", Multiplexer([n, n, n]))
    residual = b.AddNamedSystem("observation_residual", MatrixGain(np.hstack([eye, -eye, zero])))
    dyn = b.AddNamedSystem("corrector_dynamics", _to_drake(models, T))
    stack = b.AddNamedSystem("substitute_inputs", Multiplexer([3 * n, 2 * n]))
    # dyn's output is per joint [theta_c, dtheta_c]; P maps it to [theta_c(n); dtheta_c(n)]
    P = _interleave(2, n).T
    sub = np.zeros((3 * n, 5 * n))
    sub[0:n, 3 * n:] = P[0:n]                                    # theta_c
    sub[n:2 * n, n:2 * n] = eye                                 # theta_s = theta_o
    sub[n:2 * n, 3 * n:] = P[0:n]                               #          + theta_c
    sub[2 * n:, 2 * n:3 * n] = eye                               # v_s = v_o
    sub[2 * n:, 3 * n:] = P[n:2 * n]                            #       + dtheta_c
    combine = b.AddNamedSystem("substitute", MatrixGain(sub))
    outputs = b.AddNamedSystem("outputs", Demultiplexer([n, n, n]))
    for k, port in enumerate(("q", "q_observed", "qd_observed")):
        b.ExportInput(inputs.get_input_port(k), port)
    b.Connect(inputs.get_output_port(0), residual.get_input_port(0))
    b.Connect(residual.get_output_port(0), dyn.get_input_port(0))
    b.Connect(inputs.get_output_port(0), stack.get_input_port(0))
    b.Connect(dyn.get_output_port(0), stack.get_input_port(1))
    b.Connect(stack.get_output_port(0), combine.get_input_port(0))
    b.Connect(combine.get_output_port(0), outputs.get_input_port(0))
    for k, port in enumerate(("q_correction", "q_substitute", "qd_substitute")):
        b.ExportOutput(outputs.get_output_port(k), port)
    return _named(b, name)


def initialize_observer(observer: Diagram, context: Context, q0) -> None:
    """Set the observer's state to theta_o = q0, v_o = 0 (a resting start).

    ``context`` is the ROOT context of the diagram that contains ``observer``.
    """
    leaf = observer.GetSubsystemByName("observer_dynamics")
    sub = leaf.GetMyMutableContextFromRoot(context)
    q0 = np.asarray(q0, dtype=float)
    x = np.zeros(2 * q0.size)
    x[0::2] = q0
    # the digital observer's output is its state [theta_o, v_o] per joint
    sub.SetDiscreteState(x)


def initialize_differentiator(diff: Diagram, context: Context, q0) -> None:
    """Set the backward difference's memory q[n-1] = q0 (``context``: the root context)."""
    leaf = diff.GetSubsystemByName("backward_difference")
    leaf.GetMyMutableContextFromRoot(context).SetDiscreteState(np.asarray(q0, dtype=float))
