"""The time-domain worst case of the decoupler's model error for any arm from a file (issue 23).

:func:`scara_drake.studies.time_domain_worst_case` with ``plant_params=arm`` (an
:class:`~scara_drake.arm.Arm`) lands here: every sign corner of the arm's
:attr:`~scara_drake.arm.Arm.uncertain_parameters` (2^P; App. G's 512 for the SCARA's
nine) is one Drake simulation of the arm's closed loop (:mod:`scara_drake.arm_loop`: pd +
computed torque on the model ``plant.perturbed(error, signs)``, the sampled-data hardware
of :class:`~scara_drake.systems.arm_blocks.ArmHardware`) through the public builder
:func:`scara_drake.diagrams.build_closed_loop` and :func:`scara_drake.simulation.simulate`;
the worst corner per joint is the one with the largest max |q_ref - q| (the encoders'
reading, as for the SCARA). The frequency-domain ranking is App. G's 10 Hz margin of each
corner (:func:`scara_drake.arm.arm_worst_case_decoupling`), its minimum over 33 instants
along the move. No batched route: one run costs about 1.4 s on the two-link arm (build
0.7 s, 1.5 s simulated in 0.7 s), so ``corners`` (a count of the frequency-domain worst,
or indices) keeps a 2^18-corner arm practical.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..analysis.sweeps import map_tasks
from ..arm import Arm, arm_worst_case_decoupling, corner_signs, load_arm
from ..arm.decoupling import MAX_EXACT_PARAMETERS
from ..diagrams import build_closed_loop
from ..loop_config import LoopConfig
from ..simulation import simulate
from ..systems.arm_blocks import ArmGains, ArmHardware, ArmMove
from ._corner_choice import _PATH_POINTS, _choose_corners
from ._worst_case_result import TimeDomainWorstCase

__all__ = ["ArmTimeDomainWorstCase", "arm_time_domain_worst_case"]

#: The options an arm's run takes (LoopConfig fields of :mod:`scara_drake.arm_loop`).
ARM_OPTIONS = ("hardware", "error_bound_rad")


@dataclass(frozen=True)
class _ArmCornerRun:
    """One simulation (picklable: the file, the joints and the parameter arrays)."""

    path: str
    joints: tuple[str, ...]
    uncertain: tuple[str, ...]
    plant_pi: np.ndarray
    model_pi: np.ndarray
    motion: ArmMove
    gains: ArmGains | None
    hardware: ArmHardware
    error_bound_rad: float
    duration: float | None


_LOADED: dict[tuple[str, tuple[str, ...]], Arm] = {}


def _rebuild(task: _ArmCornerRun) -> tuple[Arm, Arm]:
    key = (task.path, task.joints)
    if key not in _LOADED:                      # one parse per process
        _LOADED[key] = load_arm(task.path, joints=task.joints)
    base = _LOADED[key]
    return (Arm(base.chain, task.plant_pi, task.uncertain, base.geometry),
            Arm(base.chain, task.model_pi, task.uncertain, base.geometry))


def _run_arm_corner(task: _ArmCornerRun) -> tuple[np.ndarray, str, str | None, float | None]:
    """Worker: (max |e| per joint [rad], status reason, joint, time) of one corner's run."""
    plant, model = _rebuild(task)
    cl = build_closed_loop(LoopConfig(outer_loop="pd", motion=task.motion, gains=task.gains,
                                      plant_params=plant, model_params=model,
                                      hardware=task.hardware,
                                      error_bound_rad=task.error_bound_rad))
    r = simulate(cl, task.duration)
    n = plant.num_joints
    e = np.max(np.abs(r.error), axis=0) if r.t.size else np.zeros(n)
    return e, r.status.reason, r.status.joint, r.status.time


@dataclass(frozen=True, eq=False)
class ArmTimeDomainWorstCase(TimeDomainWorstCase):
    """:class:`~scara_drake.studies.worst_case.TimeDomainWorstCase` for an arm: per joint of
    ``joint_names``; signs in the order of ``parameters`` (the arm's uncertain parameters);
    ``corners`` index :func:`scara_drake.arm.corner_signs` (P); ``corner_max_error_rad``
    (K, n)."""

    joint_names: tuple[str, ...]
    parameters: tuple[str, ...]

    def table(self) -> list[list[Any]]:
        """Rows [joint, worst max error [rad], worst signs, its status, frequency worst is
        time worst, its rank]."""
        return [[j, self.max_error_rad[j], _signs_text(self.parameters, self.signs[j]),
                 self.status[j], self.frequency_is_time_worst[j], self.frequency_rank[j]]
                for j in self.joint_names]


def _signs_text(names: tuple[str, ...], signs: np.ndarray) -> str:
    return " ".join(f"{n}{'+' if s > 0 else '-'}" for n, s in zip(names, signs, strict=True))


def _path_margins(arm: Arm, motion: ArmMove, error: float) -> np.ndarray:
    """(2^P,) every corner's App. G margin [dB] at 10 Hz, its minimum along the move."""
    q = np.asarray(motion.evaluate(np.linspace(0.0, motion.duration, _PATH_POINTS))[0])
    return np.min([arm_worst_case_decoupling(arm, error, qk).all_margins_db for qk in q],
                  axis=0)


def _check(arm: Arm, motion: Any, outer_loop: str | None, gains: Any,
           options: dict[str, Any]) -> tuple[ArmHardware, float]:
    if outer_loop not in (None, "pd"):
        raise ValueError(f"outer_loop={outer_loop!r}: an Arm's loop has the outer loop 'pd' "
                         f"(eq. 5.2)")
    unknown = sorted(set(options) - set(ARM_OPTIONS))
    if unknown:
        raise ValueError(f"unknown option(s) {unknown} for an Arm's run (it takes "
                         f"{', '.join(ARM_OPTIONS)})")
    hw = options.get("hardware", ArmHardware())
    config = LoopConfig(outer_loop="pd", motion=motion, plant_params=arm, gains=gains,
                        hardware=hw, **{k: v for k, v in options.items() if k != "hardware"})
    return hw, float(config.error_bound_rad)                     # checked by LoopConfig


def arm_time_domain_worst_case(motion: ArmMove, *, arm: Arm, error: float,
                               outer_loop: str | None = None, executor: Any = None,
                               progress: Any = None, corners: Any = None, gains: Any = None,
                               duration: float | None = None, batched: bool | None = None,
                               **options: Any) -> ArmTimeDomainWorstCase:
    """The worst corner per joint of ``arm`` on ``motion`` (see the module docstring).

    ``error`` a fraction in [0, 1); ``corners`` None (all 2^P), a count n (the n corners
    worst in the frequency domain) or indices into ``corner_signs(P)``; ``gains`` ArmGains
    (default the equal-bandwidth rule); ``options``: ``hardware`` (ArmHardware),
    ``error_bound_rad``; ``duration`` default the move plus 0.5 s. ``executor`` /
    ``progress`` as :func:`scara_drake.analysis.map_tasks`. ``batched=True`` is refused
    (the Drake route only).
    """
    if batched:
        raise ValueError("batched=True: an Arm's time-domain worst case has the Drake route "
                         "only (one simulation per corner); use batched=None or False")
    hw, bound = _check(arm, motion, outer_loop, gains, options)
    P = len(arm.uncertain_parameters)
    if P > MAX_EXACT_PARAMETERS:
        raise ValueError(f"{P} uncertain parameters: the time-domain worst case ranks all "
                         f"2^P corners (at most {MAX_EXACT_PARAMETERS} parameters); pass "
                         f"fewer with Arm.with_uncertain_parameters")
    freq_margins = _path_margins(arm, motion, error)
    order = np.argsort(freq_margins, kind="stable")
    idx = _choose_corners(corners, order)
    signs = corner_signs(P)[idx]
    dur = None if duration is None else float(duration)
    tasks = [_ArmCornerRun(str(arm.chain.path), arm.joint_names, arm.uncertain_parameters,
                           arm.standard_parameters, arm.perturbed(error, s).standard_parameters,
                           motion, gains, hw, bound, dur) for s in signs]
    span = float(motion.t_end) + 0.5 if dur is None else dur
    t0 = time.perf_counter()
    out = map_tasks(_run_arm_corner, tasks, executor=executor, progress=progress,
                    label="time-domain worst case", task_seconds=0.7 + span / 2.0)
    wall = time.perf_counter() - t0
    n = arm.num_joints
    errs = np.array([o[0] for o in out]).reshape(len(tasks), n)
    reasons = tuple(o[1] for o in out)
    f_corner = int(order[0])
    res_max, res_signs, res_status, same, rank = {}, {}, {}, {}, {}
    pos = np.nonzero(idx == f_corner)[0]
    for j, name in enumerate(arm.joint_names):
        k = int(np.argmax(errs[:, j]))
        res_max[name] = float(errs[k, j])
        res_signs[name] = signs[k].copy()
        res_status[name] = reasons[k]
        same[name] = bool(idx[k] == f_corner)
        rank[name] = None if pos.size == 0 else int(np.sum(errs[:, j] > errs[pos[0], j])) + 1
    return ArmTimeDomainWorstCase(
        motion=motion, error=float(error), outer_loop="pd", corners=idx,
        corner_max_error_rad=errs, corner_status=reasons,
        corner_frequency_margin_db=freq_margins[idx], max_error_rad=res_max,
        signs=res_signs, status=res_status,
        safety_stopped=int(sum(r != "completed" for r in reasons)),
        frequency_signs=corner_signs(P)[f_corner].copy(),
        frequency_margin_db=float(freq_margins[f_corner]), frequency_is_time_worst=same,
        frequency_rank=rank, wall_time_s=wall, joint_names=arm.joint_names,
        parameters=arm.uncertain_parameters)
