"""Sampled-data loop shaping and the mission's requirements for any arm (issue 23; sec. 4.2).

:func:`scara_drake.analysis.open_loop` is the SCARA's (its flexible modes, three outer loops,
Tables I). For an :class:`~scara_drake.arm.Arm`, :func:`arm_open_loop` is the loop the
equal-bandwidth tuner (:func:`scara_drake.systems.arm_blocks.equal_bandwidth_gains`) shapes:
the outer loop (``outer_loop``: eq. 5.2's "pd", backward-difference velocity; "pd_lowpass";
"observer_corrector") around the computed-torque decoupled arm, rigid, linearised at rest at
q, behind the servo's zero-order hold and computation delay
(:func:`scara_drake.lti.hold.sampled_plant`, exact):

* the continuous decoupled plant ``qdd = K q + M^-1 M_hat u`` (App. G's linearisation,
  :mod:`scara_drake.arm.decoupling`; with a perfect model ``K = 0`` and
  ``M^-1 M_hat = 1``: the double integrator 1/s^2 on every joint, whose ZOH equivalent is
  ``T^2 (z + 1) / (2 (z - 1)^2)``);
  a file's joint damping b adds ``- M^-1 b qd`` and the decoupler's ``+ M^-1 b qd_fb`` on
  the velocity it reads (the backward difference, its lowpass, the substitute), which,
  sampled, does not cancel it: closed through the outer loop's velocity (until 2026-12-24
  left out, every damped joint analysed as the double integrator);
* joint j's loop broken at its command u_j, the other joints open (as the SCARA's):
  ``L_j(z) = (kp_j + kd_j (1 - 1/z) / T) P_jj(z)`` for pd, ``L_j = -C_j(z) P_jj(z)`` with
  C_j the joint's outer loop from q to u for the others
  (:func:`scara_drake.systems.arm_outer_loops.controller_model`, the SCARA's structure on
  one joint); its crossover, phase and gain margins,
  sensitivity peak (the 6 dB rule) and closed-loop bandwidth
  (:func:`scara_drake.analysis.margins.loop_margins`). With ``K != 0`` an open other joint
  swings: P_jj has an undamped zero where it does (the two-link arm at (20, 30) deg under
  its 7 % worst model: 0.52151750 Hz, the elbow with the shoulder locked, s^2 = K22 -
  K12 B21 / B11 for B = M^-1 M_hat), a notch through 0 dB far narrower than the grid's
  spacing, which its points miss (audit 12's strict xfails); with the other joints closed
  by their loops (``others="closed"``, the loop-at-a-time) there is none (crossover
  103.71 Hz, bandwidth 213.58 Hz on every grid, against 103.64 and 213.71 Hz open on the
  default grid);
* ``closed_loop_stable``: every joint closed at once (the MIMO loop's eigenvalues inside the
  unit circle).

:func:`arm_tune` is :func:`scara_drake.analysis.tune` for an arm: the equal-bandwidth 6 dB
rule's gains (the ones ``tune --arm`` prints), with each joint's loop at the given
configurations and models.

:func:`arm_check_requirements` is section 1.1's two requirements for the arm: (1) decoupled,
the worst corner's margin (all 2^P corners of the error, ``sweep --arm``) above 0 dB in every
configuration; (2) every joint's bandwidth with that configuration's worst-case model above
``min_bandwidth_hz`` (10 Hz), the loop stable.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from ..arm import Arm, arm_worst_case_decoupling
from ..arm.decoupling import _terms
from ..arm_loop import check_within_limits
from ..lti.hold import sampled_plant
from ..lti.minimal import DEFAULT_RTOL
from ..lti.model import LinearModel, freqs_log
from ..systems.arm_blocks import ArmGains, ArmHardware
from ..systems.arm_outer_loops import (
    check_gains,
    check_outer_loop,
    closed_loop_poles,
    default_gains,
    joint_controller,
)
from .margins import (
    LoopMargins,
    joint_bandwidth,
    loop_margins,
    own_loop_model,
    own_loop_stable,
    own_loop_verdicts,
    refine_crossings,
    refine_sensitivity_peaks,
    unstable_note,
)

if TYPE_CHECKING:
    import control

__all__ = ["ArmJointLoop", "ArmLoopAnalysis", "ArmRequirementReport", "ArmTuneResult",
           "arm_check_requirements", "arm_open_loop", "arm_tune"]


@dataclass(frozen=True)
class ArmJointLoop:
    """One joint's sampled-data loop: its margins (section 4.2) and closed-loop bandwidth."""

    joint: str
    margins: LoopMargins
    #: closed-loop bandwidth [Hz]: where |T| first falls below 1/sqrt 2; the grid's first
    #: frequency when it is below there already (at most that), None when it never falls
    #: on the grid (as the SCARA's :class:`~scara_drake.analysis.loops.JointLoop`; the
    #: margins' own ``bandwidth_hz`` is None in both cases). Default: the margins'.
    bandwidth_hz: float | None = None
    #: this joint's own loop, the other joints held at rest: its sampled plant u_j -> q_j
    #: and its outer loop q_j -> u_j, or a function giving them (:func:`arm_open_loop`'s,
    #: built when first asked: 7-9 ms of its 16-22 ms on two_link); :meth:`model`
    sampled_data: tuple[LinearModel, LinearModel] | Callable[[], tuple[LinearModel,
                                                                     LinearModel]] | None = \
        field(default=None, repr=False, compare=False)

    def __post_init__(self) -> None:
        if self.bandwidth_hz is None:
            object.__setattr__(self, "bandwidth_hz", self.margins.bandwidth_hz)

    @property
    def crossover_hz(self) -> float | None:
        return self.margins.crossover_hz

    @property
    def sensitivity_peak_db(self) -> float:
        return self.margins.sensitivity_peak_db

    def as_dict(self) -> dict[str, Any]:
        d = self.margins.as_dict()
        d.update(joint=self.joint, bandwidth_hz=self.bandwidth_hz)
        return d

    def model(self) -> LinearModel:
        """This joint's own open loop -C_j P_j, discrete, broken at its command u_j, with
        the other joints held at rest (:func:`~scara_drake.analysis.margins.
        own_loop_model` on the joint's own states): with a perfect model and no joint
        damping the joint's ``L`` column (to rounding); with a model error its diagonal K_jj
        and (M^-1 M_hat)_jj. With joint damping the margins' loop leaves the other joints
        open and their (observed) velocities still reach the damping term, so the two
        differ (the Acrobot, damping 0.1: 3e-8 relative for pd, a factor of about 72 for
        the observer-corrector's loop): the verdict judges the held loop.
        Held, not merely open as the SCARA's: an arm's model error couples the joints
        through K (a gravity-like stiffness), so an open joint is a free, undamped (or,
        K_kk > 0, falling) mass that q_j sees; the own loop would then carry poles of
        modulus 1 +- 1e-10 (two_link at [0, 150] deg, 20 % error: 1 - 2e-11 here, python-
        control 1 + 1.7e-10 on the same loop), a verdict of rounding. On the SCARA (K = 0)
        open and held are the same loop: the others' motion never reaches q_j."""
        if self.sampled_data is None:
            raise ValueError(f"ArmJointLoop {self.joint!r} was made without its sampled "
                             "plant and controller (take it from arm_open_loop)")
        data = self.sampled_data
        plant, controller = data() if callable(data) else data
        return own_loop_model(plant, controller, 0, self.joint)

    def to_control(self, *, rtol: float = DEFAULT_RTOL) -> control.StateSpace:
        """This joint's own loop as a minimal discrete ``control.StateSpace``, as the
        SCARA's :meth:`~scara_drake.analysis.loops.JointLoop.to_control`: :meth:`model`
        without the states u_j cannot reach or the loop cannot see (tolerance ``rtol``),
        input ``u_<joint>``, output ``u_<joint>_returned`` (= -C P u, negative feedback)."""
        return self.model().to_control(minimal=True, rtol=rtol)

    def own_loop_stable(self, *, rtol: float = DEFAULT_RTOL) -> bool:
        """Whether this joint's own loop is stable: negative unity feedback around the
        minimal :meth:`model` (as the SCARA's
        :meth:`~scara_drake.analysis.loops.JointLoop.own_loop_stable`). With a perfect
        model it is the joint's double integrator under its outer loop; with a model
        error the diagonal of M^-1 M_hat and of K shape it. A MIMO loop unstable while
        every joint's own loop is stable is unstable through the coupling between them."""
        return own_loop_stable(self.model(), rtol=rtol)


@dataclass(frozen=True, eq=False)
class ArmLoopAnalysis:
    """The arm's sampled-data open loops at q: ``L`` [f, n] per joint (L = C P_jj, or with
    ``others="closed"`` the loop-at-a-time of :func:`arm_open_loop`), ``joints`` their
    margins, ``plant`` the discrete decoupled plant (n inputs, n outputs)."""

    q: np.ndarray
    freqs_hz: np.ndarray
    L: np.ndarray
    joints: tuple[ArmJointLoop, ...]
    closed_loop_stable: bool
    gains: ArmGains
    hardware: ArmHardware
    plant: LinearModel = field(repr=False)
    outer_loop: str = "pd"
    #: "open" or "closed": the other joints' loops while joint j's is broken
    #: (:func:`arm_open_loop`)
    others: str = "open"


def decoupled_state_space(plant: Arm, model: Arm | None, q: Any) -> LinearModel:
    """The continuous decoupled arm u [rad/s^2] -> q [rad] at rest at q: states [q; qd],
    ``qdd = K q + M^-1 M_hat u`` (module docstring)."""
    model = plant if model is None else model
    if model.chain is not plant.chain:
        raise ValueError("model_params must be the same arm as plant_params (from "
                         "perturbed / with_payload), not another file's")
    qv = np.asarray(q, dtype=float)
    if qv.shape != (plant.num_joints,) or not np.all(np.isfinite(qv)):
        raise ValueError(f"q must be {plant.num_joints} finite joint values, got {q!r}")
    t = _terms(plant, qv)
    n = plant.num_joints
    pi = model.standard_parameters.ravel()
    K = ((pi - t.pi0) @ t.stiff).reshape(n, n)
    Bu = t.minv @ (pi @ t.mass + t.reflected).reshape(n, n)     # M_hat with the rotors
    eye, zero = np.eye(n), np.zeros((n, n))
    return LinearModel(np.block([[zero, eye], [K, zero]]), np.vstack([zero, Bu]),
                       np.hstack([eye, zero]), zero)


def _damped_state_space(plant: Arm, model: Arm | None, q: Any) -> LinearModel:
    """:func:`decoupled_state_space` with the file's joint damping: the plant's -b v and the
    decoupler's + b qd_fb as a second input w = qd_fb (n), inputs [u; w]:
    ``qdd = K q - M^-1 b qd + M^-1 M_hat u + M^-1 b_hat w``."""
    model = plant if model is None else model
    base = decoupled_state_space(plant, model, q)
    n = plant.num_joints
    minv = _terms(plant, np.asarray(q, dtype=float)).minv
    A = base.A.copy()
    A[n:, n:] = -minv * plant.joint_damping[None, :]
    Bw = np.vstack([np.zeros((n, n)), minv * model.joint_damping[None, :]])
    return LinearModel(A, np.hstack([base.B, Bw]), base.C, np.zeros((n, 2 * n)))


def _close_damping(P2: LinearModel, W: LinearModel, n: int) -> LinearModel:
    """The discrete plant u -> q of ``P2`` ([u; w] -> q, D = 0) with w = the velocity rows
    of ``W`` (q -> [u; w]) closed: the decoupler's b qd_fb acting on every joint."""
    Bu, Bw = P2.B[:, :n], P2.B[:, n:]
    Cv, Dv = W.C[n:], W.D[n:]
    A = np.block([[P2.A + Bw @ Dv @ P2.C, Bw @ Cv], [W.B @ P2.C, W.A]])
    B = np.vstack([Bu, np.zeros((W.A.shape[0], n))])
    C = np.hstack([P2.C, np.zeros((n, W.A.shape[0]))])
    return LinearModel(A, B, C, np.zeros((n, n)), dt=P2.dt)


def _frf(P: LinearModel, z: np.ndarray) -> np.ndarray:
    """[f, n, n] of a discrete model at the points z."""
    eye = np.eye(P.A.shape[0])
    X = np.linalg.solve(z[:, None, None] * eye - P.A,
                        np.broadcast_to(P.B, (z.size,) + P.B.shape))
    return P.C @ X + P.D


def _stable(P: LinearModel, g: ArmGains, T: float) -> bool:
    """All joints closed: u = -(kp + kd/T) y + (kd/T) y_prev (refs at zero; D = 0)."""
    n = g.num_joints
    k0, k1 = np.diag(g.kp + g.kd / T), np.diag(g.kd / T)
    A, B, C = P.A, P.B, P.C
    Acl = np.block([[A - B @ k0 @ C, B @ k1], [C, np.zeros((n, n))]])
    return bool(np.max(np.abs(np.linalg.eigvals(Acl))) < 1.0)


def _held_joint_loops(plant: Arm, model: Arm | None, q: Any, g: ArmGains,
                      hw: ArmHardware, outer_loop: str
                      ) -> list[tuple[LinearModel, LinearModel]]:
    """Per joint j its own loop's (plant, controller), 1 x 1, the other joints held at
    rest: the states q_j, qd_j of the continuous decoupled arm alone (K_jj, (M^-1 M_hat)_jj,
    a file's damping -(M^-1)_jj b_j and the decoupler's (M^-1)_jj b_hat_j on its own
    velocity), behind the hold and delay, with joint j's outer loop (and its velocity
    closing the damping term)."""
    n, T = plant.num_joints, hw.period
    damped = bool(np.any(plant.joint_damping > 0.0))
    full = _damped_state_space(plant, model, q) if damped \
        else decoupled_state_space(plant, model, q)
    C = joint_controller(outer_loop, g, T)
    W = joint_controller(outer_loop, g, T, velocity=True) if damped else None
    out = []
    for j in range(n):
        x, u = [j, n + j], ([j, n + j] if damped else [j])
        cont = LinearModel(full.A[np.ix_(x, x)], full.B[np.ix_(x, u)], full.C[np.ix_([j], x)],
                           np.zeros((1, len(u))))
        Pj = sampled_plant(cont, T, hw.delay_s)
        if W is not None:
            Pj = _close_damping(Pj, W.select(outputs=[j, n + j], inputs=[j]).minimal(), 1)
        out.append((Pj, C.select(outputs=[j], inputs=[j]).minimal()))
    return out


class _HeldLoops:
    """The joints' own loops of :func:`_held_joint_loops`, built when first asked and kept:
    a plain object (not a closure), so an :func:`arm_open_loop` result pickles for a
    process pool as it did before its joints carried their own loops."""

    def __init__(self, *args: Any) -> None:
        self._args, self._loops = args, None

    def __call__(self, j: int) -> tuple[LinearModel, LinearModel]:
        if self._loops is None:
            self._loops, self._args = _held_joint_loops(*self._args), None
        return self._loops[j]

    def __getstate__(self) -> dict[str, Any]:
        # pickled as the built loops (LinearModels), not the Arm and its Drake plant
        self(0)
        return {"_args": None, "_loops": self._loops}


@dataclass(frozen=True)
class _HeldLoop:
    """Joint j's (plant, controller) of a shared :class:`_HeldLoops` (picklable)."""

    loops: _HeldLoops
    j: int

    def __call__(self) -> tuple[LinearModel, LinearModel]:
        return self.loops(self.j)


def _check_q_within_limits(plant: Arm, q: Any) -> None:
    """q within the file's joint limits, as ``build_closed_loop`` and the CLI's ``--q`` ask
    (:func:`scara_drake.arm_loop.check_within_limits`); a q of the wrong shape is left to
    :func:`decoupled_state_space`'s message."""
    try:
        qv = np.asarray(q, dtype=float)
    except (TypeError, ValueError):
        return
    if qv.shape == (plant.num_joints,) and np.all(np.isfinite(qv)):
        check_within_limits(plant, "q", qv)


def arm_open_loop(plant: Arm, q: Any, *, model: Arm | None = None,
                  gains: ArmGains | None = None, hardware: ArmHardware | None = None,
                  freqs_hz: Any = None, n_freqs: int = 800,
                  outer_loop: str = "pd", others: str = "open") -> ArmLoopAnalysis:
    """The arm's per-joint sampled-data open loop at q (module docstring): ``model`` the
    decoupler's (default the plant: a perfect model), ``outer_loop`` "pd", "pd_lowpass" or
    "observer_corrector", ``gains`` default that outer loop's rule
    (:func:`~scara_drake.systems.arm_outer_loops.default_gains`) on ``hardware`` (default
    :class:`ArmHardware`), ``freqs_hz`` default a log grid of ``n_freqs`` points from
    0.1 Hz to 0.999 of Nyquist. A q beyond the file's joint limits is a ValueError naming
    the joint, the value and the limits (as ``build_closed_loop`` refuses a move).

    ``others``: "open" (default, as the SCARA's: L_j = H_jj of H = C P) or "closed", the
    loop broken at u_j while the other joints' loops run (loop-at-a-time):
    ``L_j = H_jj - H_jo (I + H_oo)^-1 H_oj``, whose ``L_j / (1 + L_j)`` is joint j's own
    tracking response T_jj of the closed MIMO loop. The two agree with a perfect model
    (H diagonal); with a model error the closed one is what the running arm sees (no open
    joint's zero: the module docstring's 0.5215 Hz notch is not in it)."""
    if others not in ("open", "closed"):
        raise ValueError(f"others must be 'open' or 'closed', got {others!r}")
    hw = ArmHardware() if hardware is None else hardware
    if not isinstance(hw, ArmHardware):
        raise ValueError(f"hardware must be an ArmHardware, got {type(hw).__name__}")
    check_outer_loop(outer_loop)
    n, T = plant.num_joints, hw.period
    _check_q_within_limits(plant, q)
    g = default_gains(outer_loop, n, hw) if gains is None \
        else check_gains(outer_loop, gains, n)
    f = freqs_log(0.1, 0.5 * hw.servo_rate_hz * 0.999, int(n_freqs)) if freqs_hz is None \
        else np.asarray(freqs_hz, dtype=float)
    if f.ndim != 1 or f.size < 2 or not np.all(np.isfinite(f)) or np.any(f <= 0) \
            or np.any(f >= 0.5 * hw.servo_rate_hz):
        raise ValueError(f"freqs_hz must be at least 2 frequencies in (0, Nyquist "
                         f"{0.5 * hw.servo_rate_hz:g} Hz), got {freqs_hz!r}")
    damped = bool(np.any(plant.joint_damping > 0.0))
    if damped:       # the decoupler's b qd_fb does not cancel the plant's -b v once sampled
        P2 = sampled_plant(_damped_state_space(plant, model, q), T, hw.delay_s)
        W = joint_controller(outer_loop, g, T, velocity=True)            # q -> [u; qd_fb]
        P = _close_damping(P2, W, n)
    else:
        P = sampled_plant(decoupled_state_space(plant, model, q), T, hw.delay_s)
    Cm = None if outer_loop == "pd" else joint_controller(outer_loop, g, T)  # q -> u

    def L_at(x: np.ndarray) -> np.ndarray:
        """[len(x), n]: every joint's loop at the frequencies x [Hz] (``others``)."""
        z = np.exp(2j * math.pi * np.asarray(x, dtype=float) * T)
        c = (g.kp[None, :] + g.kd[None, :] * (1.0 - 1.0 / z[:, None]) / T) if Cm is None \
            else -np.diagonal(_frf(Cm, z), axis1=1, axis2=2)              # [f, n]
        H = c[:, :, None] * _frf(P, z)                                    # C P, [f, n, n]
        return np.diagonal(H, axis1=1, axis2=2) if others == "open" else _loop_at_a_time(H)

    stable = _stable(P, g, T) if Cm is None \
        else bool(np.max(np.abs(closed_loop_poles(P, Cm))) < 1.0)
    if damped:                          # one copy of the controller's states
        stable = bool(np.max(np.abs(closed_loop_poles(P2, W))) < 1.0)
    L = L_at(f)
    margins = refine_crossings(refine_sensitivity_peaks(
        [loop_margins(L[:, j], f) for j in range(n)], f, L, L_at), f, L, L_at)
    held = _HeldLoops(plant, model, np.array(q, dtype=float), g, hw, outer_loop)
    joints = tuple(ArmJointLoop(name, margins[j], joint_bandwidth(margins[j], L[:, j], f),
                                sampled_data=_HeldLoop(held, j))
                   for j, name in enumerate(plant.joint_names))
    return ArmLoopAnalysis(np.asarray(q, dtype=float), f, L, joints, stable, g, hw, P,
                           outer_loop, others)


def _loop_at_a_time(H: np.ndarray) -> np.ndarray:
    """[f, n] of H [f, n, n] (the loop matrix C P): joint j's loop with the others closed,
    H_jj - H_jo (I + H_oo)^-1 H_oj (push-through of u_o = -(C P)_oo u_o - (C P)_oj u_j)."""
    n = H.shape[1]
    out = np.empty(H.shape[:2], dtype=complex)
    for j in range(n):
        o = [k for k in range(n) if k != j]
        if not o:
            out[:, j] = H[:, j, j]
            continue
        Hoo = H[:, o][:, :, o]
        X = np.linalg.solve(np.eye(n - 1)[None] + Hoo, H[:, o, j][:, :, None])
        out[:, j] = H[:, j, j] - (H[:, j, o][:, None, :] @ X)[:, 0, 0]
    return out


@dataclass(frozen=True)
class ArmRequirementReport:
    """Section 1.1's requirements for an arm: per configuration the worst-case decoupling
    margin [dB] and per joint the bandwidth [Hz] with that worst-case model."""

    joint_names: tuple[str, ...]
    error: float
    min_bandwidth_limit_hz: float
    decoupled: bool
    worst_decoupling_margin_db: float
    worst_decoupling_configuration: str
    bandwidth_ok: bool
    min_bandwidth_hz: tuple[float, ...]
    worst_bandwidth_configuration: tuple[str, ...]
    stable_everywhere: bool
    details: dict[str, Any] = field(default_factory=dict)
    #: Each configuration whose MIMO closed loop is unstable -> the joints whose own loop
    #: (:meth:`ArmJointLoop.own_loop_stable`, the others open) is unstable there; an empty
    #: tuple: every joint's own loop is stable and the coupling between them is to blame
    #: (as the SCARA's :class:`~scara_drake.analysis.loops.RequirementReport`).
    unstable_configurations: dict[str, tuple[str, ...]] = field(default_factory=dict)

    @property
    def passed(self) -> bool:
        return self.decoupled and self.bandwidth_ok and self.stable_everywhere

    def summary(self) -> str:
        bw = ", ".join(f"{n} {b:.1f} Hz ({c})" for n, b, c in zip(
            self.joint_names, self.min_bandwidth_hz, self.worst_bandwidth_configuration,
            strict=True))
        return (f"decoupled: {'yes' if self.decoupled else 'NO'} (worst margin "
                f"{self.worst_decoupling_margin_db:.2f} dB at "
                f"{self.worst_decoupling_configuration}); bandwidth > "
                f"{self.min_bandwidth_limit_hz:g} Hz: {'yes' if self.bandwidth_ok else 'NO'} "
                f"(lowest {bw}); stable in every configuration: "
                f"{'yes' if self.stable_everywhere else 'NO'}"
                + unstable_note(self.unstable_configurations))


def arm_check_requirements(plant: Arm, configurations: dict[str, Any], *,
                           error: float = 0.07, gains: ArmGains | None = None,
                           hardware: ArmHardware | None = None,
                           min_bandwidth_hz: float = 10.0, freq_hz: float = 10.0,
                           n_freqs: int = 800, outer_loop: str = "pd",
                           others: str = "open") -> ArmRequirementReport:
    """(1) the worst corner of ``error`` decoupled (margin > 0 dB at ``freq_hz``) and
    (2) every joint's bandwidth above ``min_bandwidth_hz`` with that corner's model, the
    loop stable, in every configuration (name -> q); the joint loops of ``outer_loop``
    (:func:`arm_open_loop`, with the other joints ``others``)."""
    check_outer_loop(outer_loop)
    if others not in ("open", "closed"):
        raise ValueError(f"others must be 'open' or 'closed', got {others!r}")
    if not configurations:
        raise ValueError("configurations must name at least one configuration")
    bw_limit = float(min_bandwidth_hz)
    if not (math.isfinite(bw_limit) and bw_limit > 0):
        raise ValueError(f"min_bandwidth_hz must be positive, got {min_bandwidth_hz!r}")
    n = plant.num_joints
    worst, worst_cfg = math.inf, ""
    min_bw, bw_cfg = [math.inf] * n, [""] * n
    stable, details, unstable = True, {}, {}
    for name, q in configurations.items():
        wc = arm_worst_case_decoupling(plant, error, q, freq_hz=freq_hz)
        model = plant.perturbed(error, wc.signs)
        la = arm_open_loop(plant, q, model=model, gains=gains, hardware=hardware,
                           n_freqs=n_freqs, outer_loop=outer_loop, others=others)
        if wc.margin_db < worst:
            worst, worst_cfg = float(wc.margin_db), name
        stable &= la.closed_loop_stable
        details[name] = {"margin_db": float(wc.margin_db), "signs": wc.signs,
                         "stable": la.closed_loop_stable,
                         "joints": [jl.as_dict() for jl in la.joints]}
        if not la.closed_loop_stable:       # whose own loop, or the coupling between them
            own, unstable[name] = own_loop_verdicts(la.joints, plant.joint_names)
            details[name]["own_loop_stable"] = own
        for j, jl in enumerate(la.joints):
            # None: |T| never falls 3 dB below within the grid, at least its top frequency
            b = 0.0 if not la.closed_loop_stable else (
                float(la.freqs_hz[-1]) if jl.bandwidth_hz is None else float(jl.bandwidth_hz))
            if b < min_bw[j]:
                min_bw[j], bw_cfg[j] = b, name
    return ArmRequirementReport(
        joint_names=plant.joint_names, error=float(error), min_bandwidth_limit_hz=bw_limit,
        decoupled=worst > 0.0, worst_decoupling_margin_db=worst,
        worst_decoupling_configuration=worst_cfg,
        bandwidth_ok=all(b > bw_limit for b in min_bw), min_bandwidth_hz=tuple(min_bw),
        worst_bandwidth_configuration=tuple(bw_cfg), stable_everywhere=bool(stable),
        details=details, unstable_configurations=unstable)


@dataclass(frozen=True)
class ArmTuneResult:
    """:func:`arm_tune`'s gains and, per joint, its loop at the configuration of the largest
    sensitivity peak (+inf where the closed loop is unstable)."""

    outer_loop: str
    gains: ArmGains
    joint_names: tuple[str, ...]
    limit_db: float
    crossover_hz: tuple[float | None, ...]
    bandwidth_hz: tuple[float | None, ...]
    worst_configuration: tuple[str, ...]
    sensitivity_peak_db: tuple[float, ...]

    def table(self) -> list[dict[str, Any]]:
        """Rows {joint, wd_hz, zeta, kp, kd, [lowpass_hz | observer_hz, corrector_hz,]
        crossover_hz, bandwidth_hz, worst_configuration, sensitivity_peak_db} (as
        ``tune --arm``'s, plus the loop; the filters of the outer loop that has them)."""
        g = self.gains
        filters = {"pd": (), "pd_lowpass": ("lowpass_hz",),
                   "observer_corrector": ("observer_hz", "corrector_hz")}[self.outer_loop]
        return [dict(joint=n, wd_hz=g.wd_hz[j], zeta=g.zeta[j], kp=float(g.kp[j]),
                     kd=float(g.kd[j]), **{k: getattr(g, k)[j] for k in filters},
                     crossover_hz=self.crossover_hz[j],
                     bandwidth_hz=self.bandwidth_hz[j],
                     worst_configuration=self.worst_configuration[j],
                     sensitivity_peak_db=self.sensitivity_peak_db[j])
                for j, n in enumerate(self.joint_names)]


def arm_tune(plant: Arm, *, configurations: dict[str, Any] | None = None,
             model_params: Arm | dict[str, Arm] | None = None,
             hardware: ArmHardware | None = None, limit_db: float = 6.0, zeta: float = 1.0,
             n_freqs: int = 800, outer_loop: str = "pd") -> ArmTuneResult:
    """The arm's outer-loop gains by the equal-bandwidth rule
    (:func:`~scara_drake.systems.arm_blocks.equal_bandwidth_gains`: one wd for every joint,
    the largest whose sensitivity peak on the rigid, perfectly decoupled, sampled loop is
    ``limit_db``; section 4.2's rule 3), and each joint's loop (:func:`arm_open_loop`) at
    its worst configuration of ``configurations`` (name -> q; default ``{"zero": 0}``:
    with a perfect model the loop is the same at every q). ``model_params`` one decoupler
    model (from :meth:`Arm.perturbed`) or one per configuration: the gains stay the rule's
    (they do not shrink to a model error); the peaks show what the error does to it.
    ``outer_loop`` "pd_lowpass" or "observer_corrector": the same rule with that loop's
    filters at fixed multiples of wd (:func:`~scara_drake.systems.arm_outer_loops.
    default_gains`)."""
    check_outer_loop(outer_loop)
    lim = float(limit_db)
    if not (math.isfinite(lim) and lim > 0):
        raise ValueError(f"limit_db must be positive, got {limit_db!r}")
    hw = ArmHardware() if hardware is None else hardware
    if not isinstance(hw, ArmHardware):
        raise ValueError(f"hardware must be an ArmHardware, got {type(hw).__name__}")
    n = plant.num_joints
    configs = {"zero": np.zeros(n)} if configurations is None else dict(configurations)
    if not configs:
        raise ValueError("configurations must name at least one configuration")
    if isinstance(model_params, dict) and set(model_params) != set(configs):
        raise ValueError(f"model_params must have one model per configuration "
                         f"{sorted(configs)}, got {sorted(model_params)}")
    g = default_gains(outer_loop, n, hw, limit_db=lim, zeta=zeta)
    ms, xo, bw, wc = [-math.inf] * n, [None] * n, [None] * n, [""] * n
    for name, q in configs.items():
        mp = model_params[name] if isinstance(model_params, dict) else model_params
        la = arm_open_loop(plant, q, model=mp, gains=g, hardware=hw, n_freqs=n_freqs,
                           outer_loop=outer_loop)
        for j, jl in enumerate(la.joints):
            peak = jl.sensitivity_peak_db if la.closed_loop_stable else math.inf
            if peak > ms[j]:
                ms[j], xo[j], bw[j], wc[j] = peak, jl.crossover_hz, jl.bandwidth_hz, name
    return ArmTuneResult(outer_loop, g, plant.joint_names, lim, tuple(xo), tuple(bw), tuple(wc),
                         tuple(ms))
