"""Linear state-space models and exact frequency-response functions (FRFs).

The report designs every outer loop in the frequency domain: the decoupled plant is
``diag(1/s^2)`` (section 3.1; section 6.1: ``|1/s^2|`` at 10 Hz is -72 dB), the measured loop
delay is ``Td = 1/3 ms`` (App. M, phase ``-360 Td f`` degrees) and the servo runs at 1 kHz
(section 5.2).  pydrake has no FRF or Bode tool, so this module provides one:

* :class:`LinearModel` -- an immutable ``(A, B, C, D, dt)`` model with pure transport delays
  on its inputs and outputs, applied exactly (``e^{-j w tau}``) in the frequency domain;
* :meth:`LinearModel.frf` -- ``G(jw) = C (jwI - A)^-1 B + D`` (continuous) or
  ``G(e^{jwT})`` (discrete), solved for all frequencies at once with a batched
  :func:`numpy.linalg.solve`;
* ZOH-exact and Tustin discretisation, series / parallel / feedback interconnection,
  channel selection, poles and stability.

FRF arrays are complex with shape ``[frequency, output, input]``; frequencies are in Hz.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Literal

import numpy as np
from pydrake.systems.primitives import LinearSystem

from .freqs import MAX_FREQ_HZ, MAX_FREQS, freqs_log, validate_freqs
from .minimal import DEFAULT_RTOL, minimal_states

if TYPE_CHECKING:
    import control

__all__ = [
    "LinearModel",
    "hold_integrals",
    "as_linear_model",
    "frf",
    "freqs_log",
    "validate_freqs",
    "MAX_FREQ_HZ",
    "MAX_FREQS",
]

_DT_RTOL = 1e-9
_DELAY_TOL = 1e-9
# Batched solves are split into chunks of at most this many complex entries
# (frequencies * n * (n + m)) so that very long grids of big models stay within memory.
_CHUNK_ENTRIES = 4_000_000


# --------------------------------------------------------------------------------------
# helpers
# --------------------------------------------------------------------------------------
def _as_matrix(name: str, value: Any) -> np.ndarray:
    if np.iscomplexobj(value):
        raise ValueError(f"{name} must be real, got a complex array")
    try:
        arr = np.array(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name} must be a real numeric 2-D array: {exc}") from exc
    if arr.ndim != 2:
        raise ValueError(f"{name} must be 2-D, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} has non-finite entries")
    arr.setflags(write=False)
    return arr


def _as_delay(name: str, value: Any, n: int) -> np.ndarray:
    arr = np.array(value, dtype=float)
    if arr.ndim == 0:
        arr = np.full(n, float(arr))
    elif arr.ndim != 1 or arr.shape[0] != n:
        raise ValueError(f"{name} must be a scalar or have shape ({n},), got shape {arr.shape}")
    if not np.all(np.isfinite(arr)) or np.any(arr < 0.0):
        raise ValueError(f"{name} must be finite and non-negative, got {arr}")
    arr = arr.copy()
    arr.setflags(write=False)
    return arr


def _as_names(name: str, value: Any, n: int) -> tuple[str, ...] | None:
    if value is None:
        return None
    if isinstance(value, str):
        raise ValueError(f"{name} must be a sequence of str, not a single str")
    names = tuple(value)
    if len(names) != n or not all(isinstance(s, str) for s in names):
        raise ValueError(f"{name} must hold {n} strings, got {names!r}")
    return names


def _same_dt(a: float | None, b: float | None) -> bool:
    if a is None or b is None:
        return a is None and b is None
    return math.isclose(a, b, rel_tol=_DT_RTOL, abs_tol=0.0)


def _delay_steps(delays: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Split delays into (integer steps, mask of channels that are integer multiples)."""
    k = np.rint(delays / dt)
    is_int = np.abs(delays - k * dt) <= _DELAY_TOL * max(dt, 1.0)
    return k.astype(int), is_int


def _delay_line(steps: Sequence[int], dt: float) -> LinearModel:
    """Discrete block-diagonal shift register ``diag(z^-k_i)`` (k_i = 0 is a pass-through)."""
    steps = [int(k) for k in steps]
    n_ch = len(steps)
    n = sum(steps)
    A = np.zeros((n, n))
    B = np.zeros((n, n_ch))
    C = np.zeros((n_ch, n))
    D = np.zeros((n_ch, n_ch))
    row = 0
    for i, k in enumerate(steps):
        if k == 0:
            D[i, i] = 1.0
            continue
        B[row, i] = 1.0
        for j in range(1, k):
            A[row + j, row + j - 1] = 1.0
        C[i, row + k - 1] = 1.0
        row += k
    return LinearModel(A, B, C, D, dt=dt)


def hold_integrals(A: np.ndarray, B: np.ndarray, tau: float) -> tuple[np.ndarray, np.ndarray]:
    """``(Phi, Gamma) = (e^{A tau}, int_0^tau e^{A s} ds B)``: a held input over ``tau`` s.

    The one ZOH-exact discretisation of the project (section 5.2), from a single matrix
    exponential ``expm([[A, B], [0, 0]] tau) = [[Phi, Gamma], [0, I]]``; used by
    :meth:`LinearModel.c2d`, :func:`scara_drake.lti.hold.sampled_plant` and the flexible
    modes' read-ahead (:func:`scara_drake.lti.hold.sampled_read_ahead`).
    """
    import scipy.linalg
    A = np.asarray(A, dtype=float)
    B = np.asarray(B, dtype=float)
    n, m = B.shape
    big = np.zeros((n + m, n + m))
    big[:n, :n] = A * tau
    big[:n, n:] = B * tau
    e = scipy.linalg.expm(big)
    return e[:n, :n], e[:n, n:]


def _pade_bank(delays: np.ndarray, order: int) -> control.StateSpace:
    """Block-diagonal Pade approximants of per-channel delays (identity where zero).

    Each block is the unit delay's approximant in a balanced state space, time-scaled to
    the channel's delay (``P_tau(s) = P_1(s tau)``: A and B divided by tau). The companion
    form of ``control.pade(tau, order)`` itself has coefficients up to ``tau^-order``
    (1e26 for 0.5 ms at order 8), and a series connection with it lost all accuracy."""
    import control
    import scipy.linalg
    import scipy.signal
    num1, den1 = control.pade(1.0, order)
    A1, B1, C1, D1 = scipy.signal.tf2ss(num1, den1)
    _, (d, _) = scipy.linalg.matrix_balance(A1, permute=False, separate=True)
    A1, B1, C1 = A1 * (1.0 / d)[:, None] * d[None, :], B1 / d[:, None], C1 * d[None, :]
    blocks = []
    for tau in delays:
        if tau > 0.0:
            blocks.append(control.ss(A1 / float(tau), B1 / float(tau), C1, D1))
        else:
            blocks.append(control.ss([], [], [], [[1.0]]))
    return control.append(*blocks)


def _tf_to_ss(tf: Any) -> Any:
    """A python-control TransferFunction as a StateSpace, MIMO too: each entry realised
    alone (``control.tf2ss`` of a SISO system), the entries stacked block-diagonally and
    wired from their input to their output (not minimal; python-control's own MIMO
    conversion needs slycot). Keeps dt and the signal names."""
    import control
    if tf.ninputs == 1 and tf.noutputs == 1:
        return control.tf2ss(tf)
    p, m = tf.noutputs, tf.ninputs
    blocks = [[control.tf2ss(control.tf(tf.num[i][j], tf.den[i][j], tf.dt))
               for j in range(m)] for i in range(p)]
    n = sum(b.nstates for row in blocks for b in row)
    A, B = np.zeros((n, n)), np.zeros((n, m))
    C, D = np.zeros((p, n)), np.zeros((p, m))
    k = 0
    for i in range(p):
        for j in range(m):
            b = blocks[i][j]
            s = slice(k, k + b.nstates)
            A[s, s], B[s, j], C[i, s] = b.A, np.ravel(b.B), np.ravel(b.C)
            D[i, j] = float(np.squeeze(b.D))
            k += b.nstates
    return control.ss(A, B, C, D, tf.dt, inputs=tf.input_labels, outputs=tf.output_labels)


def _is_drake_affine(obj: Any) -> bool:
    return all(hasattr(obj, m) for m in ("A", "B", "C", "D", "time_period")) and callable(
        getattr(obj, "time_period", None)
    )


# --------------------------------------------------------------------------------------
# the model
# --------------------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class LinearModel:
    """Immutable LTI state-space model with pure input / output transport delays.

    Continuous (``dt is None``)::

        x' = A x + B u(t - tau_in),   y(t + tau_out) = C x + D u(t - tau_in)

    Discrete (``dt > 0``): ``x[k+1] = A x[k] + B u[k]``, ``y[k] = C x[k] + D u[k]``, with the
    same delays in seconds.  In the frequency domain the delays are the exact factors
    ``e^{-j w tau}`` (App. M: a delay ``Td`` gives the phase ``-360 Td f`` degrees), so
    ``G_total[f, o, i] = e^{-j w tau_out[o]} G[f, o, i] e^{-j w tau_in[i]}``.  For a discrete
    model a delay that is not a multiple of ``dt`` is the report's frequency-domain
    convention (``Td = Tc + Ts/2``), not a rational discrete-time system.

    Parameters
    ----------
    A, B, C, D
        State-space matrices, shapes ``(n, n)``, ``(n, m)``, ``(p, n)``, ``(p, m)``; ``n = 0``
        (a static gain) is allowed.  Stored as read-only float arrays.
    dt
        ``None`` for continuous time, otherwise the sample period in seconds (``> 0``).
    input_delay_s, output_delay_s
        Non-negative scalars (applied to every channel) or per-channel arrays of shape
        ``(m,)`` / ``(p,)``.  Stored as arrays.
    input_names, output_names
        Optional channel names (tuples of ``str`` of length ``m`` / ``p``).

    Notes
    -----
    ``eq=False``: models compare by identity (arrays do not define a truth value); use
    :func:`numpy.allclose` on the matrices or on :meth:`frf` to compare behaviour.
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    dt: float | None = None
    input_delay_s: Any = 0.0
    output_delay_s: Any = 0.0
    input_names: tuple[str, ...] | None = field(default=None)
    output_names: tuple[str, ...] | None = field(default=None)

    def __post_init__(self) -> None:
        A = _as_matrix("A", self.A)
        B = _as_matrix("B", self.B)
        C = _as_matrix("C", self.C)
        D = _as_matrix("D", self.D)
        n = A.shape[0]
        if A.shape != (n, n):
            raise ValueError(f"A must be square, got shape {A.shape}")
        if B.shape[0] != n:
            raise ValueError(f"B must have {n} rows to match A {A.shape}, got shape {B.shape}")
        if C.shape[1] != n:
            raise ValueError(f"C must have {n} columns to match A {A.shape}, got shape {C.shape}")
        p, m = C.shape[0], B.shape[1]
        if D.shape != (p, m):
            raise ValueError(
                f"D must have shape ({p}, {m}) to match B {B.shape} and C {C.shape}, "
                f"got shape {D.shape}"
            )
        dt = self.dt
        if dt is not None:
            if isinstance(dt, bool) or not isinstance(dt, (int, float, np.floating, np.integer)):
                raise ValueError(f"dt must be None or a positive float, got {dt!r}")
            dt = float(dt)
            if not (math.isfinite(dt) and dt > 0.0):
                raise ValueError(f"dt must be None (continuous) or > 0, got {dt}")
        object.__setattr__(self, "A", A)
        object.__setattr__(self, "B", B)
        object.__setattr__(self, "C", C)
        object.__setattr__(self, "D", D)
        object.__setattr__(self, "dt", dt)
        object.__setattr__(self, "input_delay_s", _as_delay("input_delay_s", self.input_delay_s, m))
        object.__setattr__(
            self, "output_delay_s", _as_delay("output_delay_s", self.output_delay_s, p)
        )
        object.__setattr__(self, "input_names", _as_names("input_names", self.input_names, m))
        object.__setattr__(self, "output_names", _as_names("output_names", self.output_names, p))

    # ---------------------------------------------------------------- properties
    @property
    def n_states(self) -> int:
        """Number of states ``n``."""
        return int(self.A.shape[0])

    @property
    def n_inputs(self) -> int:
        """Number of inputs ``m``."""
        return int(self.B.shape[1])

    @property
    def n_outputs(self) -> int:
        """Number of outputs ``p``."""
        return int(self.C.shape[0])

    @property
    def is_discrete(self) -> bool:
        """True for a discrete-time model (``dt`` is not None)."""
        return self.dt is not None

    @property
    def has_delays(self) -> bool:
        """True if any input or output delay is non-zero."""
        return bool(np.any(self.input_delay_s > 0.0) or np.any(self.output_delay_s > 0.0))

    def __repr__(self) -> str:
        kind = "continuous" if self.dt is None else f"discrete dt={self.dt:g}"
        return (
            f"LinearModel({kind}, n_states={self.n_states}, n_inputs={self.n_inputs}, "
            f"n_outputs={self.n_outputs}, delays={'yes' if self.has_delays else 'no'})"
        )

    # ---------------------------------------------------------------- constructors
    @classmethod
    def from_drake(
        cls,
        linear_system: Any,
        *,
        input_names: Sequence[str] | None = None,
        output_names: Sequence[str] | None = None,
    ) -> LinearModel:
        """Build from a pydrake ``LinearSystem`` / ``AffineSystem`` (e.g. from ``Linearize``).

        Reads ``A()``, ``B()``, ``C()``, ``D()`` and ``time_period()``; a period of 0 means
        continuous time.  The affine offsets ``f0`` and ``y0`` do not enter a frequency
        response and are ignored (small-signal model).
        """
        if not _is_drake_affine(linear_system):
            raise TypeError(
                "from_drake expects a pydrake LinearSystem/AffineSystem (with A(), B(), C(), "
                f"D(), time_period()), got {type(linear_system).__name__}"
            )
        period = float(linear_system.time_period())
        return cls(
            np.asarray(linear_system.A(), dtype=float),
            np.asarray(linear_system.B(), dtype=float),
            np.asarray(linear_system.C(), dtype=float),
            np.asarray(linear_system.D(), dtype=float),
            dt=None if period == 0.0 else period,
            input_names=tuple(input_names) if input_names is not None else None,
            output_names=tuple(output_names) if output_names is not None else None,
        )

    @classmethod
    def from_tf(
        cls,
        num: Sequence[float],
        den: Sequence[float],
        dt: float | None = None,
        **kwargs: Any,
    ) -> LinearModel:
        """SISO model from polynomial coefficients (descending powers of ``s`` or ``z``).

        Uses :func:`scipy.signal.tf2ss` (controllable canonical form).  A static gain
        (denominator of degree 0) gives a model with no states.  Extra keyword arguments
        (delays, names) are passed to the constructor.
        """
        import scipy.signal
        num_a = np.atleast_1d(np.asarray(num, dtype=float))
        den_a = np.trim_zeros(np.atleast_1d(np.asarray(den, dtype=float)), "f")
        if num_a.ndim != 1 or den_a.ndim != 1 or den_a.size == 0:
            raise ValueError("num and den must be 1-D coefficient sequences, den non-zero")
        num_t = np.trim_zeros(num_a, "f")
        if num_t.size > den_a.size:
            raise ValueError(
                f"improper transfer function: deg num {num_t.size - 1} > deg den {den_a.size - 1}"
            )
        if den_a.size == 1:
            gain = (num_t[0] if num_t.size else 0.0) / den_a[0]
            return cls(
                np.zeros((0, 0)), np.zeros((0, 1)), np.zeros((1, 0)), [[gain]], dt=dt, **kwargs
            )
        A, B, C, D = scipy.signal.tf2ss(num_a, den_a)
        return cls(A, B, C, D, dt=dt, **kwargs)

    def to_drake(self) -> Any:
        """Return an equivalent pydrake ``LinearSystem`` (delay-free models only)."""
        if self.has_delays:
            raise ValueError(
                "a LinearSystem cannot hold transport delays; for a discrete model call "
                "absorb_delays() first"
            )

        return LinearSystem(self.A, self.B, self.C, self.D, 0.0 if self.dt is None else self.dt)

    # ---------------------------------------------------------------- python-control
    def _core_ss(self) -> control.StateSpace:
        """The delay-free part as a python-control StateSpace (no names, same dt)."""
        import control
        return control.ss(self.A, self.B, self.C, self.D, 0 if self.dt is None else self.dt)

    def minimal(self, *, rtol: float = DEFAULT_RTOL) -> LinearModel:
        """This model without its uncontrollable and unobservable states: the same
        transfer function, ``dt``, delays and names (:func:`scara_drake.lti.minimal.
        minimal_states`: exact structural zeros first, then an orthogonal staircase with
        the relative rank tolerance ``rtol``). A channel :meth:`select` -ed from a MIMO
        model sheds the other channels' states (e.g. their integrators at z = 1)."""
        A, B, C = minimal_states(self.A, self.B, self.C, rtol=rtol)
        return LinearModel(A, B, C, self.D, dt=self.dt, input_delay_s=self.input_delay_s,
                           output_delay_s=self.output_delay_s, input_names=self.input_names,
                           output_names=self.output_names)

    def to_control(self, *, pade_order: int | None = None, minimal: bool = True,
                   rtol: float = DEFAULT_RTOL) -> control.StateSpace:
        """This model as a ``control.StateSpace``, to use python-control's tools on it.

        Discrete models keep their ``dt``; delays that are whole multiples of ``dt`` become
        ``z^-k`` states (:meth:`absorb_delays`). A fractional delay has no rational
        discrete-time form and raises a ValueError naming it. Continuous models with delays
        need ``pade_order``: each channel's delay becomes a Pade approximant of that order
        (``control.pade``); without it a ValueError names the delays. Channel names carry
        over as python-control signal names. ``minimal`` (default): without the states no
        input reaches or no output sees (:meth:`minimal`, tolerance ``rtol``), so that
        python-control's pole-based tools (``feedback(...).poles()``, the polynomial
        ``stability_margins``) see no cancelled poles; ``minimal=False`` keeps every state.
        python-control's own indexing ``sys[i, j]`` keeps all states: select first.
        """
        import control
        model = self
        if self.dt is not None:
            model = self.absorb_delays()
            if model.has_delays:
                raise ValueError(
                    "to_control: fractional delays (input "
                    f"{model.input_delay_s.tolist()} s, output {model.output_delay_s.tolist()} "
                    f"s) are not whole multiples of dt = {self.dt:g} s and have no rational "
                    "discrete-time form"
                )
            sys = model._core_ss()
        elif self.has_delays:
            if pade_order is None:
                raise ValueError(
                    "to_control: a continuous model with delays (input "
                    f"{self.input_delay_s.tolist()} s, output {self.output_delay_s.tolist()} s) "
                    "needs pade_order= to approximate them"
                )
            if isinstance(pade_order, bool) or not isinstance(pade_order, int | np.integer) \
                    or pade_order < 1:
                raise ValueError(f"pade_order must be an integer >= 1, got {pade_order!r}")
            sys = self._core_ss()
            sys = control.series(_pade_bank(self.input_delay_s, int(pade_order)), sys)
            sys = control.series(sys, _pade_bank(self.output_delay_s, int(pade_order)))
        else:
            sys = self._core_ss()
        if minimal:
            sys = control.ss(*minimal_states(sys.A, sys.B, sys.C, rtol=rtol), sys.D, sys.dt)
        names = {}
        if self.input_names is not None:
            names["inputs"] = list(self.input_names)
        if self.output_names is not None:
            names["outputs"] = list(self.output_names)
        return control.ss(sys.A, sys.B, sys.C, sys.D, sys.dt, **names)

    @classmethod
    def from_control(cls, sys: Any) -> LinearModel:
        """A LinearModel from a python-control ``StateSpace`` or ``TransferFunction``.

        ``dt = 0`` is continuous; an unspecified sampling time (``dt=True``) is refused.
        Signal names other than python-control's defaults (``u[i]``, ``y[i]``) are kept.
        """
        import control
        if isinstance(sys, control.TransferFunction):
            sys = _tf_to_ss(sys)
        if not isinstance(sys, control.StateSpace):
            raise TypeError(f"from_control expects a control.StateSpace or TransferFunction, "
                            f"got {type(sys).__name__}")
        if sys.dt is True:
            raise ValueError("from_control: the system's sampling time is unspecified "
                             "(dt=True); give it a dt in seconds")
        dt = None if not sys.dt else float(sys.dt)

        def names(labels: Sequence[str], prefix: str) -> tuple[str, ...] | None:
            labels = tuple(labels)
            default = tuple(f"{prefix}[{i}]" for i in range(len(labels)))
            return None if labels == default else labels

        return cls(np.asarray(sys.A, dtype=float), np.asarray(sys.B, dtype=float),
                   np.asarray(sys.C, dtype=float), np.asarray(sys.D, dtype=float), dt=dt,
                   input_names=names(sys.input_labels, "u"),
                   output_names=names(sys.output_labels, "y"))

    # ---------------------------------------------------------------- frequency response
    def frf(self, freqs_hz: Any) -> np.ndarray:
        """Exact frequency response, complex array of shape ``[f, n_outputs, n_inputs]``.

        Continuous: ``G(jw) = C (jwI - A)^-1 B + D``.  Discrete:
        ``G(z) = C z^-1 (I - z^-1 A)^-1 B + D`` at ``z = e^{jw dt}`` (the same value as
        ``C (zI - A)^-1 B + D``).  Then multiplied by the delay factors ``e^{-jw tau}``.
        All frequencies are solved at once (batched :func:`numpy.linalg.solve`).

        Parameters
        ----------
        freqs_hz
            1-D array of positive frequencies in Hz.  For a discrete model frequencies above
            the Nyquist frequency ``1/(2 dt)`` are allowed; the rational part is periodic in
            ``1/dt`` (aliasing), fractional delay factors are not.

        Notes
        -----
        A pole exactly on the evaluation contour (e.g. ``z = 1`` of a discrete integrator at
        ``f = 1/dt``) makes the resolvent singular: those frequencies get ``nan`` and a
        :class:`RuntimeWarning` is issued.
        """
        f = validate_freqs(freqs_hz)
        w = 2.0 * np.pi * f
        n, m, p = self.n_states, self.n_inputs, self.n_outputs
        G = np.empty((f.size, p, m), dtype=complex)
        G[:] = self.D
        if n > 0:
            eye = np.eye(n)
            # continuous: (jw I - A) X = B;  discrete: (I - z^-1 A) X = z^-1 B
            zinv = None if self.dt is None else np.exp(-1j * w * self.dt)
            chunk = max(1, _CHUNK_ENTRIES // max(1, n * (n + m)))
            for start in range(0, f.size, chunk):
                sl = slice(start, min(start + chunk, f.size))
                if zinv is None:
                    M = (1j * w[sl])[:, None, None] * eye - self.A
                    R = np.broadcast_to(self.B.astype(complex), (M.shape[0], n, m))
                else:
                    M = eye - zinv[sl, None, None] * self.A
                    R = zinv[sl, None, None] * self.B
                try:
                    X = np.linalg.solve(M, R)
                except np.linalg.LinAlgError:
                    X = np.empty((M.shape[0], n, m), dtype=complex)
                    bad = 0
                    for i in range(M.shape[0]):
                        try:
                            X[i] = np.linalg.solve(M[i], R[i])
                        except np.linalg.LinAlgError:
                            X[i] = np.nan
                            bad += 1
                    warnings.warn(
                        f"{bad} frequencies lie on a pole of the model; FRF set to nan there",
                        RuntimeWarning,
                        stacklevel=2,
                    )
                G[sl] += self.C @ X
        if np.any(self.input_delay_s > 0.0):
            G *= np.exp(-1j * w[:, None, None] * self.input_delay_s[None, None, :])
        if np.any(self.output_delay_s > 0.0):
            G *= np.exp(-1j * w[:, None, None] * self.output_delay_s[None, :, None])
        return G

    # ---------------------------------------------------------------- discretisation
    def c2d(
        self,
        dt: float,
        method: Literal["zoh", "tustin"] = "zoh",
        *,
        prewarp_hz: float | None = None,
        delays: Literal["absorb", "keep"] = "absorb",
    ) -> LinearModel:
        """Discretise a continuous model with sample period ``dt``.

        Parameters
        ----------
        dt
            Sample period in seconds (the report's servo runs at 1 kHz, ``dt = 1e-3``).
        method
            ``"zoh"``: exact for a piecewise-constant input,
            ``expm([[A, B], [0, 0]] dt) = [[A_d, B_d], [0, I]]`` with ``C_d = C``,
            ``D_d = D`` (section 5.2 uses a ZOH DAC).  ``"tustin"``: bilinear map
            ``s = (2/T) (z - 1)/(z + 1)`` (the report's discrete lowpass, section 5.2), with
            ``T = dt`` or, with ``prewarp_hz = f0``, ``T = 2 tan(w0 dt/2)/w0`` so that the
            response at ``f0`` is matched exactly.
        prewarp_hz
            Tustin pre-warping frequency in Hz (below Nyquist); ignored for ``"zoh"``.
        delays
            ``"absorb"`` (default): every input/output delay that is an integer multiple
            ``k dt`` becomes ``k`` shift-register states ``z^-k`` (exact); delays that are
            not integer multiples stay in ``input_delay_s`` / ``output_delay_s`` and are
            applied exactly in the frequency domain.  ``"keep"``: all delays stay as
            delays.

        Returns
        -------
        LinearModel
            Discrete model with ``dt`` set; channel names are kept.
        """
        if self.dt is not None:
            raise ValueError(f"c2d needs a continuous model, this one has dt={self.dt}")
        if not (math.isfinite(dt) and dt > 0.0):
            raise ValueError(f"dt must be > 0, got {dt}")
        if delays not in ("absorb", "keep"):
            raise ValueError(f"delays must be 'absorb' or 'keep', got {delays!r}")
        n = self.n_states
        A, B, C, D = self.A, self.B, self.C, self.D
        if method == "zoh":
            Ad, Bd = hold_integrals(A, B, dt)
            Cd, Dd = C, D
        elif method == "tustin":
            T = dt
            if prewarp_hz is not None:
                w0 = 2.0 * np.pi * float(prewarp_hz)
                if not (0.0 < w0 * dt / 2.0 < np.pi / 2.0):
                    raise ValueError("prewarp_hz must lie in (0, Nyquist)")
                T = 2.0 * np.tan(w0 * dt / 2.0) / w0
            eye = np.eye(n)
            ima = eye - A * (T / 2.0)
            try:
                Ad = np.linalg.solve(ima, eye + A * (T / 2.0))
                Bd = np.linalg.solve(ima, B * T)
            except np.linalg.LinAlgError as exc:
                raise ValueError("Tustin map is singular: A has an eigenvalue at 2/T") from exc
            Cd = np.linalg.solve(ima.T, C.T).T
            Dd = D + C @ Bd / 2.0
        else:
            raise ValueError(f"method must be 'zoh' or 'tustin', got {method!r}")
        out = LinearModel(
            Ad,
            Bd,
            Cd,
            Dd,
            dt=dt,
            input_delay_s=self.input_delay_s,
            output_delay_s=self.output_delay_s,
            input_names=self.input_names,
            output_names=self.output_names,
        )
        return out.absorb_delays() if delays == "absorb" else out

    def absorb_delays(self) -> LinearModel:
        """Discrete models: turn delays that are integer multiples of ``dt`` into states.

        A delay ``k dt`` on a channel becomes a ``z^-k`` shift register (``k`` states) in
        series with that channel; other delays are left in place.  The frequency response
        is unchanged.  Returns ``self`` when nothing is absorbed.
        """
        if self.dt is None:
            raise ValueError("absorb_delays needs a discrete model (dt set)")
        k_in, int_in = _delay_steps(self.input_delay_s, self.dt)
        k_out, int_out = _delay_steps(self.output_delay_s, self.dt)
        k_in = np.where(int_in, k_in, 0)
        k_out = np.where(int_out, k_out, 0)
        if not (np.any(k_in > 0) or np.any(k_out > 0)):
            return self
        core = LinearModel(self.A, self.B, self.C, self.D, dt=self.dt)
        if np.any(k_in > 0):
            core = _delay_line(k_in, self.dt).series(core)
        if np.any(k_out > 0):
            core = core.series(_delay_line(k_out, self.dt))
        return LinearModel(
            core.A,
            core.B,
            core.C,
            core.D,
            dt=self.dt,
            input_delay_s=np.where(int_in, 0.0, self.input_delay_s),
            output_delay_s=np.where(int_out, 0.0, self.output_delay_s),
            input_names=self.input_names,
            output_names=self.output_names,
        )

    # ---------------------------------------------------------------- interconnection
    def _check_same_type(self, other: LinearModel, what: str) -> None:
        if not isinstance(other, LinearModel):
            raise TypeError(f"{what} needs a LinearModel, got {type(other).__name__}")
        if not _same_dt(self.dt, other.dt):
            raise ValueError(
                f"{what}: both models must be continuous or discrete with the same dt, "
                f"got dt={self.dt} and dt={other.dt}"
            )

    def series(self, other: LinearModel) -> LinearModel:
        """Cascade ``u -> self -> other -> y``, i.e. the product ``other * self``.

        Requires ``other.n_inputs == self.n_outputs``.  Delays at the junction
        (``self.output_delay_s + other.input_delay_s``) must be equal on every junction
        channel, and are then moved to the outputs of the result (a uniform delay commutes
        with an LTI system).  For discrete models integer-multiple delays are absorbed
        into states first if that is needed.
        """
        import control
        self._check_same_type(other, "series")
        if other.n_inputs != self.n_outputs:
            raise ValueError(
                f"series: other has {other.n_inputs} inputs but self has {self.n_outputs} outputs"
            )
        junction = self.output_delay_s + other.input_delay_s
        a, b = self, other
        if junction.size and np.ptp(junction) > _DELAY_TOL:
            if self.dt is None:
                raise ValueError(
                    "series: unequal delays at the junction cannot be moved to the ports "
                    f"of the result (junction delays {junction})"
                )
            a, b = self.absorb_delays(), other.absorb_delays()
            junction = a.output_delay_s + b.input_delay_s
            if junction.size and np.ptp(junction) > _DELAY_TOL:
                raise ValueError(
                    f"series: unequal non-integer junction delays {junction} cannot be represented"
                )
        tau = float(junction[0]) if junction.size else 0.0
        core = control.series(a._core_ss(), b._core_ss())
        return LinearModel(
            core.A,
            core.B,
            core.C,
            core.D,
            dt=self.dt,
            input_delay_s=a.input_delay_s,
            output_delay_s=b.output_delay_s + tau,
            input_names=self.input_names,
            output_names=other.output_names,
        )

    def parallel(self, other: LinearModel) -> LinearModel:
        """Sum ``y = self(u) + other(u)``; same input and output counts and equal delays."""
        import control
        self._check_same_type(other, "parallel")
        if (other.n_inputs, other.n_outputs) != (self.n_inputs, self.n_outputs):
            raise ValueError(
                f"parallel: dimension mismatch, self is {self.n_outputs}x{self.n_inputs}, "
                f"other is {other.n_outputs}x{other.n_inputs}"
            )
        a, b = self, other
        if not self._same_delays(other):
            if self.dt is not None:
                a, b = self.absorb_delays(), other.absorb_delays()
            if not a._same_delays(b):
                raise ValueError("parallel: the two models must have the same delays")
        core = control.parallel(a._core_ss(), b._core_ss())
        return LinearModel(
            core.A,
            core.B,
            core.C,
            core.D,
            dt=self.dt,
            input_delay_s=a.input_delay_s,
            output_delay_s=a.output_delay_s,
            input_names=self.input_names,
            output_names=self.output_names,
        )

    def _same_delays(self, other: LinearModel) -> bool:
        return bool(
            np.allclose(self.input_delay_s, other.input_delay_s, rtol=0, atol=_DELAY_TOL)
            and np.allclose(self.output_delay_s, other.output_delay_s, rtol=0, atol=_DELAY_TOL)
        )

    def feedback(self, other: LinearModel | None = None, sign: int = -1) -> LinearModel:
        """Closed loop ``y = self(e)``, ``e = r + sign * other(y)``; input ``r``, output ``y``.

        ``other=None`` is unity feedback (a static identity).  With ``sign=-1`` (negative
        feedback) and static ``other = 1``, ``k/s`` gives ``k/(s + k)``.  Delays inside
        the loop cannot be represented as port delays: continuous models must be
        delay-free, discrete ones are tried with :meth:`absorb_delays`.

        Raises
        ------
        ValueError
            On dimension mismatch, delays in the loop, or an ill-posed algebraic loop
            (``I - sign D_self D_other`` singular).
        """
        import control
        if other is None:
            other = LinearModel(
                np.zeros((0, 0)),
                np.zeros((0, self.n_outputs)),
                np.zeros((self.n_outputs, 0)),
                np.eye(self.n_outputs),
                dt=self.dt,
            )
        self._check_same_type(other, "feedback")
        if sign not in (-1, 1):
            raise ValueError(f"sign must be -1 or +1, got {sign}")
        if other.n_inputs != self.n_outputs or other.n_outputs != self.n_inputs:
            raise ValueError(
                f"feedback: other must be {self.n_inputs}x{self.n_outputs} (outputs x inputs), "
                f"got {other.n_outputs}x{other.n_inputs}"
            )
        g, h = self, other
        if g.has_delays or h.has_delays:
            if self.dt is not None:
                g, h = g.absorb_delays(), h.absorb_delays()
            if g.has_delays or h.has_delays:
                raise ValueError(
                    "feedback: transport delays inside the loop cannot be represented; "
                    "discretise (c2d) so that they become integer multiples of dt"
                )
        p = g.n_outputs
        F_inv = np.eye(p) - float(sign) * g.D @ h.D
        if p and np.linalg.cond(F_inv) > 1e12:
            raise ValueError("feedback: algebraic loop is ill-posed (I - sign*D1*D2 singular)")
        core = control.feedback(g._core_ss(), h._core_ss(), sign=sign)
        return LinearModel(
            core.A,
            core.B,
            core.C,
            core.D,
            dt=self.dt,
            input_names=self.input_names,
            output_names=self.output_names,
        )

    # ---------------------------------------------------------------- selection, poles
    def select(self, outputs: Any = None, inputs: Any = None) -> LinearModel:
        """Sub-model with the given output and input channels (int, sequence or slice).

        ``None`` keeps all channels.  States are kept (the result may be non-minimal).
        """

        def _idx(sel: Any, n: int, what: str) -> np.ndarray:
            if sel is None:
                return np.arange(n)
            try:
                idx = np.arange(n)[sel]
            except IndexError as exc:
                raise ValueError(f"select: {what} index {sel!r} out of range for {n}") from exc
            return np.atleast_1d(idx)

        o = _idx(outputs, self.n_outputs, "output")
        i = _idx(inputs, self.n_inputs, "input")
        return LinearModel(
            self.A,
            self.B[:, i],
            self.C[o, :],
            self.D[np.ix_(o, i)],
            dt=self.dt,
            input_delay_s=self.input_delay_s[i],
            output_delay_s=self.output_delay_s[o],
            input_names=None if self.input_names is None else tuple(self.input_names[k] for k in i),
            output_names=None
            if self.output_names is None
            else tuple(self.output_names[k] for k in o),
        )

    def poles(self) -> np.ndarray:
        """Eigenvalues of ``A`` (continuous: in s; discrete: in z)."""
        if self.n_states == 0:
            return np.zeros(0, dtype=complex)
        return np.linalg.eigvals(self.A).astype(complex)

    def is_stable(self) -> bool:
        """Asymptotic stability: all ``Re(p) < 0`` (continuous) or ``|p| < 1`` (discrete)."""
        p = self.poles()
        if p.size == 0:
            return True
        if self.dt is None:
            return bool(np.all(p.real < 0.0))
        return bool(np.all(np.abs(p) < 1.0))


# --------------------------------------------------------------------------------------
# module-level FRF
# --------------------------------------------------------------------------------------
def as_linear_model(system: Any) -> LinearModel:
    """Coerce a LinearModel, a pydrake LinearSystem/AffineSystem or ``(A, B, C, D[, dt])``."""
    if isinstance(system, LinearModel):
        return system
    if _is_drake_affine(system):
        return LinearModel.from_drake(system)
    if isinstance(system, (tuple, list)) and len(system) in (4, 5):
        dt = system[4] if len(system) == 5 else None
        if dt is not None and float(dt) == 0.0:
            dt = None
        return LinearModel(*system[:4], dt=dt)
    raise TypeError(
        "system must be a LinearModel, a pydrake LinearSystem/AffineSystem or a tuple "
        f"(A, B, C, D[, dt]); got {type(system).__name__}"
    )


def frf(system: Any, freqs_hz: Any) -> np.ndarray:
    """Frequency response ``[f, out, in]`` of any system :func:`as_linear_model` accepts.

    A tuple ``(A, B, C, D, dt)`` with ``dt = 0`` or ``None`` is continuous.
    """
    return as_linear_model(system).frf(freqs_hz)
