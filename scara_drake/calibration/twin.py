"""The twin as build_closed_loop keyword arguments, and the shipped fitted twin (twin.toml).

:func:`options_for` turns effect values (:mod:`.effects`) into the keyword arguments of
:func:`scara_drake.diagrams.build_closed_loop`: ``plant_params`` (Table 2.2 blend),
``model_params`` (the decoupler's spectra-fit model), ``flexible`` (a FlexibleModel with the
fitted first modes), ``ktau2dac_amplifier``, ``joint_friction`` (a JointFriction) and
``joint_stiffness`` (the wires' JointStiffness, relaxed at the motion's start; None when
every ``wire_<joint>`` is 0). :func:`twin_options` does it for the values
shipped in ``twin.toml`` (written by ``scripts/fit_twin.py``), so a user runs the twin
without re-fitting::

    loop = build_closed_loop(outer_loop="pd", motion=7, gains=FINAL_GAINS, **twin_options())
"""

from __future__ import annotations

import json
import math
import tomllib
from collections.abc import Mapping
from functools import lru_cache
from pathlib import Path
from typing import Any

import numpy as np

from ..constants import KTAU2DAC_FINAL, SERVO_PERIOD_S
from ..identification.model import (
    TABLE_2_2_SOLIDEDGE,
    TABLE_2_2_SPECTRA_FIT,
    parameters_from_bps,
    spectra_fit_parameters,
)
from ..loop_config import LoopConfig
from ..parameters import REVOLUTE_JOINTS, ScaraParameters
from ..systems.flexible import FITTED_MODES, FlexibleMode, FlexibleModel, fitted_flexible_model
from ..systems.friction import JointFriction, bristle_for_arm
from ..systems.stiffness import JointStiffness
from .effects import BLENDED_PLANTS, EFFECTS, check_available, friction_cap

__all__ = ["TWIN_FILE", "load_twin", "options_for", "twin_config", "twin_loop_options",
           "twin_options", "twin_values", "write_twin"]

#: The fitted twin shipped with the package.
TWIN_FILE = Path(__file__).with_name("twin.toml")


def _full(values: Mapping[str, float]) -> dict[str, float]:
    unknown = sorted(set(values) - set(EFFECTS))
    if unknown:
        raise ValueError(f"unknown effect(s) {unknown}; choose from {sorted(EFFECTS)}")
    for k, v in values.items():
        if not (isinstance(v, int | float | np.floating) and math.isfinite(v)):
            raise ValueError(f"effect {k!r} must be a finite number, got {v!r}")
    check_available([k for k in values])
    out = {k: e.start for k, e in EFFECTS.items()}
    out.update({k: float(v) for k, v in values.items()})
    return out


@lru_cache(maxsize=64)
def _plant(blend: float) -> ScaraParameters:
    a = (1.0 - blend) * np.asarray(TABLE_2_2_SOLIDEDGE) + blend * np.asarray(
        TABLE_2_2_SPECTRA_FIT)
    return parameters_from_bps(a)


def _flexible(v: Mapping[str, float], plant: ScaraParameters) -> FlexibleModel:
    ref = fitted_flexible_model(plant).reference_inertia
    modes = {}
    for name in REVOLUTE_JOINTS:
        _, *rest = FITTED_MODES[name]
        for key, ok, what in ((f"mode_hz_{name}", v[f"mode_hz_{name}"] > 0.0, "positive"),
                              (f"mode_damping_{name}", v[f"mode_damping_{name}"] > 0.0,
                               "positive"),
                              (f"mode_part_{name}", v[f"mode_part_{name}"] > -1.0,
                               "above -1 (the high-frequency inertia stays positive)")):
            if not ok:
                raise ValueError(f"effect {key!r} must be {what}, got {v[key]!r}")
        modes[name] = (FlexibleMode(v[f"mode_hz_{name}"], v[f"mode_damping_{name}"],
                                    v[f"mode_part_{name}"]), *rest)
    return FlexibleModel(modes=modes, reference_inertia=dict(ref))


def options_for(values: Mapping[str, float] | None = None) -> dict[str, Any]:
    """``build_closed_loop`` keyword arguments of a twin with these effect values (missing
    ones at their start; see :mod:`.effects`). ValueError names an unknown or non-finite
    effect."""
    v = _full({} if values is None else values)
    plant = _plant(float(v["plant_blend"]))
    amp = tuple(float(v[f"ktau_{n}"] * KTAU2DAC_FINAL[j])
                for j, n in enumerate(REVOLUTE_JOINTS))
    return {"plant_params": plant, "model_params": spectra_fit_parameters(),
            "flexible": _flexible(v, plant), "ktau2dac_amplifier": amp,
            "joint_friction": _friction(v), "joint_stiffness": _wires(v)}


def _wires(v: Mapping[str, float]) -> JointStiffness | None:
    """The wires' spring per joint, relaxed at the motion's start; None without wires."""
    k = tuple(float(v[f"wire_{n}"]) for n in REVOLUTE_JOINTS)
    for n, x in zip(REVOLUTE_JOINTS, k, strict=True):
        if x < 0.0:
            raise ValueError(f"effect 'wire_{n}' (the wires' stiffness [N m/rad]) must be "
                             f"non-negative, got {x!r}")
    return JointStiffness(stiffness=k) if any(x > 0.0 for x in k) else None


def _friction(v: Mapping[str, float]) -> JointFriction:
    """Coulomb + viscous per joint, with a Stribeck peak where ``stribeck_<joint>`` is above
    0: fs = fc + stribeck (cap - fc), vs = ``stribeck_velocity``; the stick-slip law's
    bristle where ``stick_slip`` is above 0 (:mod:`.effects`)."""
    fc = tuple(float(v[f"coulomb_{n}"]) for n in REVOLUTE_JOINTS)
    fs = []
    for n, c in zip(REVOLUTE_JOINTS, fc, strict=True):
        x = float(v[f"stribeck_{n}"])
        if not 0.0 <= x <= 1.0:
            raise ValueError(f"effect 'stribeck_{n}' (the static friction between fc, 0, and "
                             f"the cap of fc, 1) must be in [0, 1], got {v[f'stribeck_{n}']!r}")
        fs.append(c + x * max(friction_cap(n) - c, 0.0))
    peak = None if tuple(fs) == fc else (tuple(fs), (float(v["stribeck_velocity"]),) * 3)
    omega_h = float(v["stick_slip"])
    if not 0.0 <= omega_h <= 1.0:
        raise ValueError(f"effect 'stick_slip' (0 the regularised sign, up to 1 the bristle "
                         f"at omega h = 1) must be in [0, 1], got {v['stick_slip']!r}")
    bristle = None if omega_h == 0.0 else bristle_for_arm(
        BLENDED_PLANTS, period=SERVO_PERIOD_S, omega_h=omega_h)
    return JointFriction(fc=fc, fv=tuple(float(v[f"viscous_{n}"]) for n in REVOLUTE_JOINTS),
                         stribeck=peak, bristle=bristle)


def dac_gain(values: Mapping[str, float] | None = None) -> np.ndarray:
    """Ktau2dac_controller / Ktau2dac_amplifier per joint: what the amplifier delivers of
    the commanded torque (the ``dac_gain`` of ``analysis.loops.decoupled_plant``)."""
    v = _full({} if values is None else values)
    return np.array([1.0 / v[f"ktau_{n}"] for n in REVOLUTE_JOINTS])


def _toml_scalar(key: str, x: Any) -> str:
    """One info entry as TOML: a JSON string is a TOML basic string (quotes, backslashes and
    non-ASCII escaped or kept), booleans in lower case, numbers by their float or int repr
    (numpy 2's repr of np.float64 is not TOML)."""
    if isinstance(x, str):
        return json.dumps(x, ensure_ascii=False)
    if isinstance(x, bool | np.bool_):
        return "true" if x else "false"
    if isinstance(x, int | np.integer):
        return repr(int(x))
    if isinstance(x, float | np.floating):
        return repr(float(x))
    raise ValueError(f"info {key!r}: a twin file holds strings, booleans and numbers, got "
                     f"{x!r}")


def write_twin(path: str | Path, values: Mapping[str, float],
               errors: Mapping[str, float], info: Mapping[str, Any]) -> None:
    """Write a fitted twin: effect values, their standard errors and fit information."""
    lines = ["# The calibrated twin (scripts/fit_twin.py): effect values and standard errors",
             "[info]"]
    lines += [f"{k} = {_toml_scalar(k, x)}" for k, x in info.items()]
    lines.append("[values]")
    lines += [f"{k} = {float(x)!r}" for k, x in values.items()]
    lines.append("[standard_errors]")
    lines += [f"{k} = {float(x)!r}" for k, x in errors.items()]
    Path(path).write_text("\n".join(lines) + "\n", encoding="utf-8")


def load_twin(path: str | Path = TWIN_FILE) -> dict[str, Any]:
    """The twin file's tables (``info``, ``values``, ``standard_errors``), checked."""
    data = tomllib.loads(Path(path).read_text(encoding="utf-8"))
    for key in ("info", "values", "standard_errors"):
        if key not in data:
            raise ValueError(f"{path}: missing table [{key}]")
    _full(data["values"])
    return data


def twin_values() -> dict[str, float]:
    """The shipped twin's effect values."""
    return dict(load_twin()["values"])


def twin_options() -> dict[str, Any]:
    """``build_closed_loop`` keyword arguments of the shipped, fitted twin."""
    return options_for(twin_values())


def twin_loop_options() -> dict[str, Any]:
    """:func:`scara_drake.analysis.open_loop` keyword arguments of the shipped twin: its
    plant, decoupler model, flexible modes and the amplifier's Ktau2dac (:func:`twin_options`
    without the friction and the wires, which are no linear loop elements; Table I on the
    twin, :func:`~scara_drake.calibration.tune_twin`, leaves them out too).
    ``analysis.check_requirements`` takes them without ``model_params`` (its decoupler
    model is each configuration's worst case around ``plant_params``; given, a ValueError)."""
    opts = twin_options()
    return {k: opts[k] for k in ("plant_params", "model_params", "flexible",
                                 "ktau2dac_amplifier")}


def twin_config(outer_loop: str = "pd", motion: Any = 7, **kw: Any) -> LoopConfig:
    """The twin as a :class:`~scara_drake.loop_config.LoopConfig` (``kw``: other fields in
    build_closed_loop's keyword form, e.g. ``gains``)."""
    return LoopConfig.from_keywords(outer_loop=outer_loop, motion=motion,
                                    **{**twin_options(), **kw})
