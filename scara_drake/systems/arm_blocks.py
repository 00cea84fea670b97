"""Blocks of the closed loop for any serial arm read from a file (issue 23; Figs. 3.1, 5.2).

The SCARA's blocks carry its numbers (Table 2.1's encoders and DAC, Table I's gains, three
joints). For an :class:`~scara_drake.arm.Arm` without them:

* :class:`ArmHardware` -- the sampled-data hardware per joint with documented defaults:
  servo rate, computation delay, encoder resolution, DAC range and scale (eq. 2.8
  generalised: 16-bit counts, full scale at the joint's torque limit: the file's effort
  limit where it gives one, :func:`scara_drake.arm.limits.file_limits`, else a stated rule);
* :class:`ArmGains` and :func:`equal_bandwidth_gains` -- the outer loop's PD (eqs. 3.3,
  4.4, 5.2) and its default rule: the same closed-loop natural frequency on every joint,
  the largest whose sampled-data sensitivity peak on the rigid, perfectly decoupled model
  (1/s^2 behind the hold and the delay) stays at 6 dB (the report's tuning rule, App. I);
  never the SCARA's Table I;
* :class:`ArmMove` -- a rest-to-rest quintic move of n joints (the report's point-to-point
  motions generalised), with its sampled reference source;
* :func:`make_arm_pd` -- eq. 5.2's PD with the backward-difference velocity (eq. 5.1) as
  one discrete LinearSystem;
* :func:`make_arm_decoupler` -- the computed-torque decoupler of eq. 3.1 on the arm's own
  model: ``tau = M_hat(q) u + h_hat(q, qd)`` = ``model.inverse_dynamics(q, qd, u)``.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from pydrake.systems.framework import BasicVector, LeafSystem
from pydrake.systems.primitives import LinearSystem, TrajectorySource
from pydrake.trajectories import PiecewisePolynomial

from ..arm import Arm
from ..arm.base import random_states
from ..arm.limits import file_limits
from ..constants import DAC_MAX_COUNTS
from ..lti import LinearModel
from ..lti.hold import sampled_plant
from ..validators import number_or_nan
from .hardware import check_period

__all__ = ["ArmGains", "ArmHardware", "ArmMove", "DEFAULT_ENCODER_COUNTS_PER_REV",
           "DEFAULT_PRISMATIC_M_PER_COUNT", "DEFAULT_TORQUE_ACCEL", "equal_bandwidth_gains",
           "make_arm_decoupler", "make_arm_pd", "quintic_duration", "sampled_reference_source",
           "sensitivity_peak_db", "widen_and_bisect"]

#: Default encoder: 2^20 counts per revolution (a 20-bit absolute encoder) on a revolute
#: joint, 1 um per count on a prismatic one.
DEFAULT_ENCODER_COUNTS_PER_REV = 2 ** 20
DEFAULT_PRISMATIC_M_PER_COUNT = 1e-6
#: The default torque limit (DAC full scale) of a joint whose file gives no effort limit:
#: twice its largest gravity torque plus its largest inertia M_jj (reflected inertia
#: included) times this acceleration [rad/s^2 or m/s^2], over :data:`_LIMIT_STATES` seeded
#: random configurations.
DEFAULT_TORQUE_ACCEL = 50.0
_LIMIT_STATES = 64
#: The tuner's bounds on the natural frequency [Hz] and its bisection steps. A servo fast
#: enough that 500 Hz still meets the rule (about 9.8 kHz and up) doubles the upper bound
#: until it does not, at most :data:`_WIDENINGS` times.
_WD_BOUNDS_HZ = (0.1, 500.0)
_BISECTIONS = 30
_WIDENINGS = 40


def _rule_limits(arm: Arm) -> np.ndarray:
    """(n,) ``2 max|g_j(q)| + DEFAULT_TORQUE_ACCEL max M_jj(q)`` over 64 seeded
    configurations (the default torque limit without the file's)."""
    q, _, _ = random_states(arm, _LIMIT_STATES, seed=0)
    zero = np.zeros_like(q)
    gravity = np.abs(arm.inverse_dynamics(q, zero, zero)).max(axis=0)
    inertia = np.diagonal(arm.mass_matrix(q), axis1=1, axis2=2).max(axis=0)
    return 2.0 * gravity + DEFAULT_TORQUE_ACCEL * inertia


def _numbers(value: Any) -> np.ndarray | None:
    """``value`` as a float array, None when it is not numbers (None, text, a mapping)."""
    if value is None or isinstance(value, str | bytes):
        return None
    try:
        return np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        return None


def _per_joint(name: str, value: Any, n: int) -> np.ndarray:
    arr = _numbers(value)
    if arr is not None and arr.ndim == 0:
        arr = np.full(n, float(arr))
    if arr is None or arr.shape != (n,) or not np.all(np.isfinite(arr)) \
            or np.any(arr <= 0.0):
        raise ValueError(f"{name} must be a positive number or {n} positive numbers, "
                         f"got {value!r}")
    return arr


# ----------------------------------------------------------------------------- hardware
@dataclass(frozen=True)
class ArmHardware:
    """The sampled-data hardware of an arm's loop (Fig. 5.2), per joint where it differs.

    Defaults (none is the SCARA's): ``servo_rate_hz`` 1000 Hz; ``delay_s`` 0 s computation
    delay between sample and actuation (App. M; set your controller's); encoders of
    ``encoder_counts_per_rev`` = 2^20 counts/rev on revolute joints and
    ``prismatic_m_per_count`` = 1 um on prismatic ones (section 2.1's quantiser); a 16-bit
    DAC (eq. 2.8) whose full scale, +-32767 counts, is the joint's ``torque_limit`` [N m or
    N] (default None: per joint the effort limit of the file's actuator where it declares
    one -- a URDF ``<transmission>``, an SDF joint's ``<effort>``: Drake's
    ``JointActuator.effort_limit()``, :func:`scara_drake.arm.limits.file_limits` -- else
    :data:`DEFAULT_TORQUE_ACCEL`'s rule; "file": also a URDF joint's bare ``<limit
    effort>``, which the format requires and which is often a placeholder; "rule": the rule
    on every joint, whatever the file says; :meth:`torque_limits`, and
    :meth:`torque_limit_sources` says which joint's value came from where), so the DAC
    scale is 32767 / limit counts per N m. ``quantize`` / ``dac`` switch the encoder
    rounding and the DAC's rounding and saturation off. A scalar applies to every joint.
    """

    servo_rate_hz: float = 1000.0
    delay_s: float = 0.0
    encoder_counts_per_rev: float | Sequence[float] = DEFAULT_ENCODER_COUNTS_PER_REV
    prismatic_m_per_count: float | Sequence[float] = DEFAULT_PRISMATIC_M_PER_COUNT
    torque_limit: float | Sequence[float] | str | None = None
    quantize: bool = True
    dac: bool = True

    def __post_init__(self) -> None:
        rate = number_or_nan(self.servo_rate_hz)
        if not (math.isfinite(rate) and rate > 0.0):
            raise ValueError(f"servo_rate_hz must be positive, got {self.servo_rate_hz!r}")
        tc = number_or_nan(self.delay_s)
        if not (math.isfinite(tc) and 0.0 <= tc < 1.0 / rate):
            raise ValueError(f"delay_s must lie in [0, the servo period {1.0 / rate:g} s), "
                             f"got {self.delay_s!r}")
        for name in ("quantize", "dac"):
            if not isinstance(getattr(self, name), bool):
                raise ValueError(f"{name} must be True or False, got {getattr(self, name)!r}")
        if isinstance(self.torque_limit, str) and self.torque_limit not in ("rule", "file"):
            raise ValueError(f"torque_limit must be None, 'rule', 'file', a positive number "
                             f"or one per joint, got {self.torque_limit!r}")

    @property
    def period(self) -> float:
        """The servo period T [s]."""
        return 1.0 / float(self.servo_rate_hz)

    def encoder_steps(self, arm: Arm) -> np.ndarray:
        """(n,) the encoders' resolution: rad per count (revolute), m per count (prismatic)."""
        n = arm.num_joints
        counts = _per_joint("encoder_counts_per_rev", self.encoder_counts_per_rev, n)
        m = _per_joint("prismatic_m_per_count", self.prismatic_m_per_count, n)
        revolute = np.array([j.type_name() == "revolute" for j in arm.chain.joints])
        return np.where(revolute, 2.0 * math.pi / counts, m)

    def torque_limits(self, arm: Arm) -> np.ndarray:
        """(n,) the DAC full scale per joint [N m or N]: ``torque_limit``, or by default the
        effort limit of the file's actuator where it declares one (``"file"``: any effort
        the file gives), else ``2 max|g_j(q)| + DEFAULT_TORQUE_ACCEL max M_jj(q)`` over 64
        seeded configurations. A file's effort that is zero, negative or NaN raises
        ``ValueError`` naming the joint."""
        n = arm.num_joints
        if self.torque_limit == "rule":
            return _rule_limits(arm)
        if self.torque_limit is not None and self.torque_limit != "file":
            return _per_joint("torque_limit", self.torque_limit, n)
        file = self.torque_limit == "file"
        efforts = [lim.effort if lim.actuated or file else None
                   for lim in file_limits(arm, check_bare=file)]
        if all(e is not None for e in efforts):
            return np.array(efforts, dtype=float)
        rule = _rule_limits(arm)
        return np.array([r if e is None else e for e, r in zip(efforts, rule, strict=True)])

    def torque_limit_sources(self, arm: Arm) -> dict[str, str]:
        """Per joint name, where :meth:`torque_limits` took its value: "torque_limit" (this
        dataclass's), the file's element (``file: ...``) or the rule."""
        rule = (f"rule: 2 max|g_j| + {DEFAULT_TORQUE_ACCEL:g} max M_jj over "
                f"{_LIMIT_STATES} seeded configurations")
        if self.torque_limit == "rule":
            return dict.fromkeys(arm.joint_names, rule + " (torque_limit='rule')")
        if self.torque_limit is not None and self.torque_limit != "file":
            _per_joint("torque_limit", self.torque_limit, arm.num_joints)
            return dict.fromkeys(arm.joint_names, "torque_limit")
        out = {}
        for lim in file_limits(arm, check_bare=self.torque_limit == "file"):
            if lim.effort is None:
                out[lim.joint] = rule + (f" ({lim.effort_source[6:]})" if
                                         lim.effort_source.startswith("file: ") else
                                         " (no effort limit in the file)")
            elif lim.actuated or self.torque_limit == "file":
                out[lim.joint] = lim.effort_source
            else:
                out[lim.joint] = (rule + f" (the file's {lim.effort_source[6:]} without an "
                                  "actuator is not used: torque_limit='file' takes it)")
        return out

    def dac_scale(self, arm: Arm) -> np.ndarray:
        """(n,) DAC counts per N m (eq. 2.8's Ktau2dac): full scale at the torque limit."""
        return DAC_MAX_COUNTS / self.torque_limits(arm)


# -------------------------------------------------------------------------------- gains
@dataclass(frozen=True)
class ArmGains:
    """The PD of eqs. 3.3, 4.4 per joint: kp = wd^2, kd = 2 zeta wd (wd = 2 pi wd_hz), and
    the filters of the other outer loops (scalars apply to every joint; None: not set):

    * ``lowpass_hz`` / ``lowpass_damping`` (0.7): "pd_lowpass"'s Tustin lowpass on the
      backward-difference velocity (eqs. 5.4-5.7);
    * ``observer_hz`` / ``observer_damping`` (1, eq. 4.8's xi_o) and ``corrector_hz`` /
      ``corrector_damping`` (1/sqrt 2, eq. 4.12's xi_c): "observer_corrector".

    :func:`scara_drake.systems.arm_outer_loops.default_gains` gives each outer loop's
    default by a stated rule (the filters at fixed multiples of wd, wd by the 6 dB rule).
    """

    wd_hz: tuple[float, ...]
    zeta: tuple[float, ...]
    lowpass_hz: float | tuple[float, ...] | None = None
    lowpass_damping: float | tuple[float, ...] = 0.7
    observer_hz: float | tuple[float, ...] | None = None
    observer_damping: float | tuple[float, ...] = 1.0
    corrector_hz: float | tuple[float, ...] | None = None
    corrector_damping: float | tuple[float, ...] = 1.0 / math.sqrt(2.0)

    def __post_init__(self) -> None:
        wd = _numbers(self.wd_hz)
        if wd is None:
            raise ValueError(f"wd_hz must be a positive number or one per joint, got "
                             f"{self.wd_hz!r}")
        wd = np.atleast_1d(wd)
        n = wd.size
        object.__setattr__(self, "wd_hz", tuple(float(x) for x in _per_joint("wd_hz", wd, n)))
        for name in ("zeta", "lowpass_hz", "lowpass_damping", "observer_hz",
                     "observer_damping", "corrector_hz", "corrector_damping"):
            value = getattr(self, name)
            if value is not None or not name.endswith("_hz"):
                object.__setattr__(self, name, tuple(float(x) for x in
                                                     _per_joint(name, value, n)))

    @property
    def num_joints(self) -> int:
        return len(self.wd_hz)

    @property
    def kp(self) -> np.ndarray:
        return (2.0 * math.pi * np.array(self.wd_hz)) ** 2

    @property
    def kd(self) -> np.ndarray:
        return 2.0 * np.array(self.zeta) * 2.0 * math.pi * np.array(self.wd_hz)


def _rigid_loop(wd_hz: float, zeta: float, period: float, delay_s: float
                ) -> tuple[LinearModel, float, float]:
    """The sampled 1/s^2 behind hold and delay, and the PD's kp, kd at wd_hz."""
    P = sampled_plant(LinearModel(np.array([[0.0, 1.0], [0.0, 0.0]]), np.array([[0.0], [1.0]]),
                                  np.array([[1.0, 0.0]]), np.zeros((1, 1))), period, delay_s)
    wd = 2.0 * math.pi * wd_hz
    return P, wd * wd, 2.0 * zeta * wd


def sensitivity_peak_db(wd_hz: float, *, zeta: float = 1.0, period: float = 1e-3,
                        delay_s: float = 0.0, n_freqs: int = 2000) -> float:
    """The sampled-data sensitivity peak [dB] of eq. 5.2's PD (backward-difference velocity)
    on 1/s^2 behind the hold and the delay; +inf when the closed loop is unstable.

    L(z) = (kp + kd (1 - 1/z) / T) P(z), S = 1 / (1 + L) on a log grid to Nyquist, the
    largest point then searched between its neighbours (two stages of 33 log-spaced points,
    a step of 1/256 of the grid's), as the loop analyses refine their peaks
    (:func:`scara_drake.analysis.margins.refine_sensitivity_peak`): on the grid alone the
    6 dB rule's wd gave a sampled loop of 6.000017 dB.
    """
    P, kp, kd = _rigid_loop(wd_hz, zeta, period, delay_s)
    T = period
    A, B, C = P.A, P.B, P.C
    # closed loop: u = -(kp + kd/T) y + (kd/T) y_prev, y = C x (D = 0: sampled before u acts)
    k0, k1 = kp + kd / T, kd / T
    Acl = np.block([[A - k0 * B @ C, k1 * B], [C, np.zeros((1, 1))]])
    if np.max(np.abs(np.linalg.eigvals(Acl))) >= 1.0:
        return math.inf
    eye = np.eye(A.shape[0])

    def s_abs(f: np.ndarray) -> np.ndarray:
        z = np.exp(2j * math.pi * f * T)
        X = np.linalg.solve(z[:, None, None] * eye - A,
                            np.broadcast_to(B, (z.size,) + B.shape))
        L = (kp + kd * (1.0 - 1.0 / z) / T) * (C @ X)[:, 0, 0]
        return np.abs(1.0 / (1.0 + L))

    f = np.geomspace(0.01, 0.4999 / T, n_freqs)
    s = s_abs(f)
    i = int(np.argmax(s))
    best = float(s[i])
    lo, hi = f[max(i - 1, 0)], f[min(i + 1, f.size - 1)]
    for _stage in range(2):
        x = np.geomspace(lo, hi, 33)
        sx = s_abs(x)
        k = int(np.argmax(sx))
        best = max(best, float(sx[k]))
        lo, hi = x[max(k - 1, 0)], x[min(k + 1, x.size - 1)]
    return float(20.0 * np.log10(best))


def widen_and_bisect(ok: Callable[[float], bool], lo: float, hi: float, *,
                     bisections: int, widenings: int = _WIDENINGS) -> tuple[str, float]:
    """The largest x in [lo, hi] (a log scale) with ``ok(x)``: the top doubled (hi + log 2)
    while it still meets the rule, at most ``widenings`` times, then ``bisections``
    halvings. Returns ("ok", the last x that met it), ("bottom", lo) when ``ok(lo)`` fails,
    or ("top", the last top tried) when every widened top meets it."""
    if not ok(lo):
        return "bottom", lo
    for _ in range(widenings):          # the bracket's top still meets the rule: widen it
        if not ok(hi):
            break
        lo, hi = hi, hi + math.log(2.0)
    else:
        return "top", hi
    for _ in range(bisections):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if ok(mid) else (lo, mid)
    return "ok", lo


def largest_wd_meeting(ok: Callable[[float], bool], rule: str, rule_at_top: str) -> float:
    """The largest wd [Hz] with ``ok(log wd)``: :func:`widen_and_bisect` in log wd from
    :data:`_WD_BOUNDS_HZ`. ValueError "no natural frequency above 0.1 Hz meets the
    {rule}" when the bottom fails, "every natural frequency up to ... meets the
    {rule_at_top}" when every widened top passes."""
    outcome, x = widen_and_bisect(ok, *(math.log(b) for b in _WD_BOUNDS_HZ),
                                  bisections=_BISECTIONS)
    if outcome == "bottom":
        raise ValueError(f"no natural frequency above {_WD_BOUNDS_HZ[0]} Hz meets the {rule}")
    if outcome == "top":
        raise ValueError(f"every natural frequency up to {math.exp(x):g} Hz meets the "
                         f"{rule_at_top}")
    return math.exp(x)


def check_rule(zeta: float, limit_db: float) -> None:
    """The 6 dB rule's ``zeta`` positive and ``limit_db`` finite; ValueError naming them
    (else they surfaced as "no natural frequency ... meets the rule")."""
    if not (math.isfinite(float(zeta)) and float(zeta) > 0.0):
        raise ValueError(f"zeta must be positive and finite, got {zeta!r}")
    if not math.isfinite(float(limit_db)):
        raise ValueError(f"limit_db must be a finite sensitivity peak [dB], got {limit_db!r}")


def equal_bandwidth_gains(n_joints: int, hardware: ArmHardware | None = None, *,
                          limit_db: float = 6.0, zeta: float = 1.0) -> ArmGains:
    """The default outer-loop gains of an arm: one natural frequency wd for every joint,
    the largest whose sensitivity peak (:func:`sensitivity_peak_db`) on the rigid,
    perfectly decoupled model is ``limit_db`` (6 dB, the report's rule), zeta = 1
    (critically damped, eq. 4.4). Bisection in log wd on [0.1, 500] Hz, the upper bound
    doubled while it still meets the rule (a servo of about 9.8 kHz and up: the loop
    depends on wd T, so the 6 dB wd grows with the rate; until 2026-12-24 such a servo got
    500 Hz, below the rule's wd)."""
    hw = ArmHardware() if hardware is None else hardware
    if int(n_joints) != n_joints or n_joints < 1:
        raise ValueError(f"n_joints must be a positive integer, got {n_joints!r}")
    check_rule(zeta, limit_db)

    def ok(log_wd: float) -> bool:
        return sensitivity_peak_db(math.exp(log_wd), zeta=zeta, period=hw.period,
                                   delay_s=hw.delay_s) <= limit_db

    rule = f"{limit_db} dB rule at {hw.servo_rate_hz:g} Hz"
    wd = largest_wd_meeting(ok, rule, rule)
    return ArmGains(wd_hz=(wd,) * int(n_joints), zeta=(float(zeta),) * int(n_joints))


# --------------------------------------------------------------------------------- move
@dataclass(frozen=True)
class ArmMove:
    """A rest-to-rest quintic move of n joints from ``q_start`` to ``q_end`` [rad or m] in
    ``duration`` s (s(tau) = 10 tau^3 - 15 tau^4 + 6 tau^5), held at q_end afterwards."""

    q_start: tuple[float, ...]
    q_end: tuple[float, ...]
    duration: float

    def __post_init__(self) -> None:
        a = np.atleast_1d(np.asarray(self.q_start, dtype=float))
        b = np.atleast_1d(np.asarray(self.q_end, dtype=float))
        if a.ndim != 1 or a.shape != b.shape or not np.all(np.isfinite(a)) \
                or not np.all(np.isfinite(b)):
            raise ValueError(f"q_start and q_end must be finite and of one length, got "
                             f"{self.q_start!r}, {self.q_end!r}")
        d = float(self.duration)
        if not (math.isfinite(d) and d > 0.0):
            raise ValueError(f"duration must be positive [s], got {self.duration!r}")
        object.__setattr__(self, "q_start", tuple(a.tolist()))
        object.__setattr__(self, "q_end", tuple(b.tolist()))
        object.__setattr__(self, "duration", d)

    @property
    def num_joints(self) -> int:
        return len(self.q_start)

    @property
    def t_end(self) -> float:
        return self.duration

    def evaluate(self, t: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(q, qd, qdd): (n,) each for a scalar t, (N, n) for N times."""
        tt = np.asarray(t, dtype=float)
        d = self.duration
        x = np.clip(tt / d, 0.0, 1.0)[..., None]
        s = x ** 3 * (10 - 15 * x + 6 * x * x)
        sd = 30 * x * x * (1 - x) ** 2 / d
        sdd = 60 * x * (1 - x) * (1 - 2 * x) / (d * d)
        a, delta = np.array(self.q_start), np.array(self.q_end) - np.array(self.q_start)
        return a + s * delta, sd * delta, sdd * delta

    def reference_source(self, period: float) -> TrajectorySource:
        """[q_ref; qd_ref; qdd_ref] (3n) held from each sample kT (what the servo reads);
        after the move the last sample (at rest at q_end) is held (Drake's zero-order-hold
        polynomial keeps its last value)."""
        return sampled_reference_source(self, period)


def sampled_reference_source(motion: Any, period: float) -> TrajectorySource:
    """``planner``: [q_ref; qd_ref; qdd_ref] (3n) of ``motion`` (``evaluate(times)`` ->
    (N, n) arrays, ``duration`` [s]) held from each sample kT, the last sample held after
    the end (an :class:`ArmMove`, or an excitation that ends at rest)."""
    times = np.arange(0.0, motion.duration + 2.0 * period, period)
    q, qd, qdd = motion.evaluate(times)
    traj = PiecewisePolynomial.ZeroOrderHold(times, np.hstack([q, qd, qdd]).T)
    src = TrajectorySource(traj)
    src.set_name("planner")
    return src


# ------------------------------------------------------------------------------- blocks
def make_arm_pd(gains: ArmGains, period: float) -> LinearSystem:
    """Eq. 5.2 with eq. 5.1's backward difference as one discrete LinearSystem ``pd``.

    Input [q_ref; qd_ref; qdd_ref; q] (4n), state q[k-1], output [u; qd_hat] (2n):
    qd_hat = (q - q[k-1]) / T, u = qdd_ref + kp (q_ref - q) + kd (qd_ref - qd_hat).
    """
    n, T = gains.num_joints, check_period(period)
    eye, zero = np.eye(n), np.zeros((n, n))
    kp, kd = np.diag(gains.kp), np.diag(gains.kd)
    A = zero
    B = np.hstack([zero, zero, zero, eye])
    C = np.vstack([kd / T, -eye / T])
    D = np.vstack([np.hstack([kp, kd, eye, -kp - kd / T]),
                   np.hstack([zero, zero, zero, eye / T])])
    pd = LinearSystem(A, B, C, D, T)
    pd.set_name("pd")
    return pd


class _ArmDecoupler(LeafSystem):
    """tau = model.inverse_dynamics(q, qd, u) + b qd (eq. 3.1 on the arm's model, b its
    file's joint damping)."""

    def __init__(self, model: Arm) -> None:
        super().__init__()
        self._model = model
        self._damping = model.joint_damping
        n = model.num_joints
        self._q = self.DeclareVectorInputPort("q", n)
        self._qd = self.DeclareVectorInputPort("qd", n)
        self._u = self.DeclareVectorInputPort("u", n)
        self.DeclareVectorOutputPort("tau", BasicVector(n), self._calc)

    def _calc(self, context: Any, output: Any) -> None:
        q = self._q.Eval(context)
        qd = self._qd.Eval(context)
        u = self._u.Eval(context)
        output.SetFromVector(self._model.inverse_dynamics(q, qd, u) + self._damping * qd)


def make_arm_decoupler(model: Arm) -> LeafSystem:
    """The computed-torque decoupler (eq. 3.1) on ``model``'s parameters, named
    ``decoupler``: inputs ``q`` [rad], ``qd`` [rad/s], ``u`` [rad/s^2], output ``tau``
    = M(q) u + C(q, qd) qd - tau_g(q) + b qd, with b the file's joint damping
    (:attr:`Arm.joint_damping`, which the plant applies), so that the default model (the
    plant arm) is a perfect one."""
    dec = _ArmDecoupler(model)
    dec.set_name("decoupler")
    return dec


def quintic_duration(delta: Any, v_max: float, a_max: float) -> float:
    """The shortest quintic rest-to-rest move of ``delta`` [rad] within ``v_max`` and
    ``a_max`` on every joint: peaks 15/8 d/T and 10/sqrt(3) d/T^2; at least 0.1 s."""
    d = float(np.max(np.abs(np.asarray(delta, dtype=float))))
    return max(0.1, 1.875 * d / v_max, math.sqrt(10.0 / math.sqrt(3.0) * d / a_max))
