"""Registry of the inner (decoupling) laws of chapter 3 and the passivity laws of ch. 8.

``INNER_LOOPS[name](model_params, *, gains, period, **opts) -> System`` builds the law named
``name`` from the outer loop's :class:`~scara_drake.gains.OuterLoopGains` so that every law
is compared at EQUAL BANDWIDTH:

=============================  =============================================================
``"computed_torque"``          eq. 3.1, :func:`~scara_drake.systems.decoupler.make_decoupler`
                               (the outer loop's u = qdd_ref + kp e + kd e' drives it)
``"adaptive_computed_torque"`` eqs. 3.12-3.17; A of eq. 3.13 from the same kp, kd
``"passivity"``                Slotine-Li; Lambda and k_D from (kp, kd), see
                               :func:`passivity_gains`
``"adaptive_passivity"``       Slotine-Li adaptive, same gains
``"lssvm"``                    section 3.4: learned inverse dynamics driven by u; needs
                               ``model=`` (a fitted :class:`~scara_drake.systems.lssvm.LSSVM`)
                               or ``training_data=``
``"motor_dynamics"``           section 3.3: computed torque through the DC-motor model
                               (voltage output), for ``actuators="dc_motor"``
=============================  =============================================================

Gain mapping (equal bandwidth). Computed torque with u = qdd_ref + kp e + kd e' gives the
error dynamics e'' + kd e' + kp e = 0, poles the roots of s^2 + kd s + kp (kp = wd^2,
kd = 2 zeta wd, eq. 3.4). Slotine-Li's error dynamics with a perfect model are the cascade
M s' = -K_D s, q~' = -Lambda q~ + s, poles -k_D (K_D = k_D diag M(q)) and -Lambda. Equal
poles: Lambda = the slower root, k_D = the faster one, i.e. Lambda = k_D = wd for zeta = 1
(the report's default); for zeta < 1 (complex poles, which a cascade of two first-order
loops cannot have) both are wd, the same natural frequency at damping 1.

Every law has the output ``tau`` [N m] except ``motor_dynamics`` (``voltage`` [V]); the
adaptive laws also output ``bps_estimate`` (6). Input ports are named from q, qd
(feedback), q_ref, qd_ref, qdd_ref (planner), u (outer loop) and, for motor_dynamics,
current [A].
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
from pydrake.systems.framework import Context, Diagram, System

from ..constants import SERVO_PERIOD_S
from ..gains import OuterLoopGains
from ..parameters import ScaraParameters
from . import actuators, adaptive, lssvm, passivity
from ._laws import as_model_params
from .decoupler import make_decoupler

__all__ = ["INNER_LOOPS", "INNER_LOOP_NAMES", "MODEL_ACCELERATION_LAWS", "OUTER_LOOP_OPTIONS",
           "inner_loop_output", "law_options", "make_inner_loop", "observer_input", "pair_refusal",
           "passivity_gains", "set_inner_loop_model"]


def _pd(gains) -> tuple[np.ndarray, np.ndarray]:
    if not isinstance(gains, OuterLoopGains):
        raise ValueError(f"gains must be OuterLoopGains (the outer loop's wd, zeta), got "
                         f"{type(gains).__name__}")
    kp, kd = np.asarray(gains.kp, dtype=float), np.asarray(gains.kd, dtype=float)
    if np.any(kp <= 0) or np.any(kd <= 0):
        raise ValueError(f"unstable gains: the error dynamics e'' + kd e' + kp e = 0 need "
                         f"kp > 0 and kd > 0, got kp={kp.tolist()}, kd={kd.tolist()}")
    return kp, kd


def passivity_gains(gains: OuterLoopGains) -> tuple[np.ndarray, np.ndarray]:
    """(Lambda [1/s], damping rate k_D [1/s]) at the outer loop's bandwidth (module docstring)."""
    kp, kd = _pd(gains)
    disc = kd**2 - 4 * kp
    root = np.sqrt(np.maximum(disc, 0.0))
    wn = np.sqrt(kp)
    lam = np.where(disc >= 0, (kd - root) / 2, wn)
    rate = np.where(disc >= 0, (kd + root) / 2, wn)
    return lam, rate


def _computed_torque(model_params, *, gains=None, period=SERVO_PERIOD_S, backend="drake",
                     inertia_only=False, name="decoupler", **_ignored) -> System:
    _ = period
    system = make_decoupler(model_params, backend=backend, inertia_only=inertia_only)
    system.set_name(name)
    return system


def _adaptive_ct(model_params, *, gains, period, **opts) -> System:
    kp, kd = _pd(gains)
    return adaptive.make_adaptive_computed_torque(model_params=as_model_params(model_params),
                                                  period=period, kp=kp, kd=kd, **opts)


def _passivity(model_params, *, gains, period, **opts) -> System:
    lam, rate = passivity_gains(gains)
    return passivity.make_passivity(model_params=as_model_params(model_params), period=period,
                                    Lambda=lam, damping_rate=rate, **opts)


def _adaptive_passivity(model_params, *, gains, period, **opts) -> System:
    lam, rate = passivity_gains(gains)
    return passivity.make_adaptive_passivity(model_params=as_model_params(model_params),
                                             period=period, Lambda=lam, damping_rate=rate,
                                             **opts)


def _lssvm(model_params, *, gains=None, period=SERVO_PERIOD_S, model=None, training_data=None,
           **opts) -> System:
    _ = model_params, gains
    if model is None:
        if training_data is None:
            raise ValueError("inner_loop='lssvm' needs training data: pass model=fit_lssvm(...) "
                             "or training_data=excitation_data(...) (section 3.4: the inverse "
                             "dynamics are learned from the robot's data, not its model)")
        model = lssvm.fit_lssvm(training_data)
    return lssvm.make_lssvm_decoupler(model=model, period=period, **opts)


def _motor_dynamics(model_params, *, gains=None, period, motor=None, **opts) -> System:
    _ = gains
    return actuators.make_motor_dynamics_decoupler(
        model_params=as_model_params(model_params), period=period,
        motor=actuators.DEFAULT_MOTOR if motor is None else motor, **opts)


#: name -> factory ``(model_params, *, gains, period, **opts) -> System``.
INNER_LOOPS: dict[str, Callable[..., System]] = {
    "computed_torque": _computed_torque,
    "adaptive_computed_torque": _adaptive_ct,
    "passivity": _passivity,
    "adaptive_passivity": _adaptive_passivity,
    "lssvm": _lssvm,
    "motor_dynamics": _motor_dynamics,
}
INNER_LOOP_NAMES: tuple[str, ...] = tuple(INNER_LOOPS)


def make_inner_loop(name: str, model_params: ScaraParameters | None = None, *,
                    gains: OuterLoopGains, period: float = SERVO_PERIOD_S, **opts: Any) -> System:
    """Build the inner law ``name`` (see the module docstring); ValueError for unknown names."""
    if name not in INNER_LOOPS:
        raise ValueError(f"unknown inner loop {name!r}; choose one of {list(INNER_LOOPS)}")
    return INNER_LOOPS[name](as_model_params(model_params), gains=gains, period=period, **opts)


def set_inner_loop_model(law: System, context: Context, bps) -> None:
    """Give a built law another model a1..a6 in ``context`` (its own context or a root
    context of a diagram that contains it), as building it with that model would, except
    that an adaptive law's Gamma and bounds stay those of the model it was built with.

    Sets the model parameters (computed torque with ``backend="bps"``, passivity, motor
    dynamics) or the initial estimate and the damping model (adaptive laws). One built
    system then serves many models: Python systems in pydrake diagrams are never freed
    (Drake issues #22515, #23161), so rebuilding per model grows the memory.
    Raises ValueError for laws without such a model (Drake-backend computed torque,
    LS-SVM).
    """
    a = np.asarray(bps.bps() if isinstance(bps, ScaraParameters) else bps, dtype=float)
    if a.shape != (6,) or not np.all(np.isfinite(a)):
        raise ValueError(f"bps must be 6 finite numbers a1..a6, got {bps!r}")
    leaf = law
    if isinstance(law, Diagram):
        if not law.HasSubsystemNamed("computed_torque"):
            raise ValueError(f"{law.get_name()!r} has no settable model (Drake-backend "
                             "computed torque: rebuild it, or use backend='bps')")
        leaf = law.GetSubsystemByName("computed_torque")
    try:
        ctx = leaf.GetMyMutableContextFromRoot(context)
    except RuntimeError:
        ctx = context
    if isinstance(leaf, (adaptive.AdaptiveComputedTorque_[float],)):
        x = ctx.get_discrete_state(0).CopyToVector()
        x[:6] = a
        ctx.SetDiscreteState(0, x)
    elif isinstance(leaf, passivity.AdaptivePassivity_[float]):
        ctx.SetDiscreteState(0, a)
        ctx.get_mutable_numeric_parameter(0).SetFromVector(a)
    elif ctx.num_numeric_parameter_groups() == 1 and \
            ctx.get_numeric_parameter(0).size() == 6:
        ctx.get_mutable_numeric_parameter(0).SetFromVector(a)
    else:
        raise ValueError(f"{type(leaf).__name__} has no settable model a1..a6")


#: The laws whose joint acceleration is not the outer loop's u: they output ``qdd_model``,
#: the acceleration their torque gives the robot of their model, and the observer of
#: Fig. 4.1 runs on it (docs/controllers.md, "Inner laws and outer loops").
MODEL_ACCELERATION_LAWS: tuple[str, ...] = ("passivity", "adaptive_passivity")


def observer_input(law: str) -> str:
    """What drives the observer's 1/s^2 model under the inner law ``law``: "pd" (the PD's
    u, the joint acceleration computed torque gives, eq. 3.1) or "law" (the law's own
    ``qdd_model``, :data:`MODEL_ACCELERATION_LAWS`)."""
    return "law" if law in MODEL_ACCELERATION_LAWS else "pd"


#: Law options an outer loop needs (docs/controllers.md, "Inner laws and outer loops"):
#: PD + lowpass feeds the law a lowpassed velocity. The adaptive updates then read the raw
#: backward difference (the lag breaks the error models of eq. 3.13 and of Slotine-Li;
#: adaptive computed torque also adapts 4 times slower, its default rate 200 being made for
#: 10 Hz loops and Table I's PD + lowpass elbow having 2.2 Hz), and
#: the passivity laws damp with K_D = M(q) diag(k_D), so that the loop they leave is the
#: decoupled one the lowpass was shaped for (k_D diag M(q) leaves M^-1 diag(M) k_D, up to
#: 4.7 times the designed damping at the extended configuration).
OUTER_LOOP_OPTIONS: dict[tuple[str, str], dict[str, Any]] = {
    ("adaptive_computed_torque", "pd_lowpass"): {"adaptation_velocity": "raw",
                                                "adaptation_rate": 50.0},
    ("passivity", "pd_lowpass"): {"damping": "inertia"},
    ("adaptive_passivity", "pd_lowpass"): {"damping": "inertia", "adaptation_velocity": "raw"},
}


def law_options(law: str, outer_loop: Any, options: dict[str, Any] | None = None
                ) -> dict[str, Any]:
    """The options of ``law`` under ``outer_loop``: :data:`OUTER_LOOP_OPTIONS`, then the
    user's ``options`` (which win)."""
    key = (law, outer_loop) if isinstance(outer_loop, str) else None
    return {**OUTER_LOOP_OPTIONS.get(key, {}), **(options or {})}


def pair_refusal(law: str, outer_loop: Any, options: dict[str, Any] | None = None
                 ) -> str | None:
    """Why ``law`` cannot run with ``outer_loop`` (None: it can); the message names both.

    Every law of :data:`INNER_LOOPS` works with every decoupled outer loop (pd, pd_lowpass,
    observer_corrector) given :func:`law_options` and :func:`observer_input`; refused is
    only what cannot work in principle: an LS-SVM with nothing to learn from (section 3.4:
    no model enters it, so without a fitted model or training data it has no inverse
    dynamics at all).
    """
    opts = options or {}
    name = outer_loop if isinstance(outer_loop, str) else "custom"
    if law == "lssvm" and opts.get("model") is None and opts.get("training_data") is None:
        return (f"inner_loop='lssvm' with outer_loop={name!r} is refused: the LS-SVM learns "
                "the inverse dynamics from the robot's data (section 3.4) and was given "
                "none; pass inner_options={'model': fit_lssvm(...)} or "
                "{'training_data': excitation_data(...)}")
    return None


def inner_loop_output(system: System) -> str:
    """Name of the command output of a built law: "tau" [N m] or "voltage" [V]."""
    return "voltage" if system.HasOutputPort("voltage") else "tau"
