"""Controller export: the discrete outer loop of a structure as numbers for a DSP (ch. 5).

:func:`controller_coefficients` computes, for one structure (``pd``, ``pd_lowpass``,
``observer_corrector``, ``decentralized``), its gains and a sample rate, every coefficient
the servo code of section 5.2 needs, per joint [shoulder, elbow, wrist], in SI units:

* ``pd``: ``kp``, ``kd`` and the discrete PD of eq. 5.2 with ``c0 = kp + kd/T``,
  ``c1 = -kd/T`` (the backward difference derivative of eq. 5.1). The library's PD
  (:func:`scara_drake.systems.pd.make_pd`) differentiates the measurement only and takes
  the reference velocity from the planner: ``u_fb[n] = kp (q_ref[n] - q[n]) + kd (qd_ref[n]
  - (q[n] - q[n-1]) / T) = kp q_ref[n] + kd qd_ref[n] - (c0 q[n] + c1 q[n-1])``. Eq. 5.2's
  ``c0 e[n] + c1 e[n-1]`` on e = q_ref - q is the same only while qd_ref[n] = (q_ref[n] -
  q_ref[n-1]) / T (a constant reference); a step of q_ref by d would add a kick kd d / T.
  Decoupled structures: kp [1/s^2], kd [1/s], u in
  rad/s^2 (the decoupler's input); ``decentralized``: kp [N m/rad], kd [N m s/rad], u in N m.
  With a lowpass or observer the D term acts on that velocity source instead:
  ``u_fb = kp (q_ref - q_fb) + kd (qd_ref - v_fb)``.
* ``integrator``: the static integrator (Table 6.1, backward Euler eq. 5.3),
  ``x[n] = x[n-1] + T g[n]``, ``u_I[n] = ki x[n]``; i.e. ``u_I[n] = u_I[n-1] + ki_T g[n]``
  with ``ki_T = ki T``; g is the position error while the joint's commanded velocity is zero.
* ``velocity_lowpass`` / ``feedback_lowpass``: second-order Tustin lowpasses
  w^2 / (s^2 + 2 zeta w s + w^2) (eqs. 5.4-5.7), ``b2 b1 b0 a2 a1 a0`` with ``a2 = 1``:
  ``y[n] = b2 u[n] + b1 u[n-1] + b0 u[n-2] - a1 y[n-1] - a0 y[n-2]`` (eq. 5.7). The
  velocity lowpass filters the raw velocity of PD + lowpass; the feedback lowpass the PD's
  feedback part (Table 6.1's 120 Hz filter; App. J's output filter for decentralized).
* ``corrector``: the corrector Gc of eq. 4.12 by Tustin on r = q - q_o: the lowpass
  coefficients for theta_c (same form as above) and ``db2 db1 db0`` for its derivative
  d theta_c / dt (same denominator), plus the Tustin state space (A, B, C, D) the library
  runs; substitute signals q_s = q_o + theta_c, v_s = v_o + d theta_c / dt.
* ``observer``: the digital observer (:func:`scara_drake.systems.velocity.observer_discrete`)
  ``x[n+1] = A x[n] + B [q[n]; u[n]]``, output ``[q_o; v_o] = x[n]`` (no feedthrough).
* ``ktau2dac`` (DAC counts per N m, Tables 6.2-6.3), DAC range, encoder resolution, the
  sample period, the decoupler's base parameter set (a1..a6, eq. 2.4) and the source gains.

:func:`write_c_header` writes them as a C header (``static const double`` arrays, units in
comments), :func:`write_json` as JSON.
"""

from __future__ import annotations

import dataclasses
import json
import math
import re
from pathlib import Path
from typing import Any

import numpy as np

from . import __version__, constants
from .constants import SERVO_RATE_HZ
from .diagrams import resolve_gains
from .gains import DecentralizedGains, OuterLoopGains
from .outputs import check_output_file, write_atomically
from .parameters import REVOLUTE_JOINTS, ScaraParameters
from .systems.velocity import (
    corrector_model,
    observer_discrete,
    tustin_lowpass_coefficients,
)
from .validators import number_or_nan, renamed_keyword

__all__ = ["SCHEMA_VERSION", "STRUCTURES", "check_sample_rate", "controller_coefficients",
           "gains_as_dict",
           "c_header_text", "write_c_header", "write_json"]

SCHEMA_VERSION = 1
STRUCTURES = ("pd", "pd_lowpass", "observer_corrector", "decentralized")


def _version() -> str:

    return __version__


def _floats(x: Any) -> Any:
    """Nested lists of Python floats (None stays None)."""
    if x is None:
        return None
    arr = np.asarray(x, dtype=float)
    return arr.tolist()


def gains_as_dict(gains: OuterLoopGains | DecentralizedGains) -> dict[str, Any]:
    """The gains' fields (and the resulting kp, kd) as plain Python values."""
    out: dict[str, Any] = {"type": type(gains).__name__}
    for f in dataclasses.fields(gains):
        v = getattr(gains, f.name)
        if f.name in ("kp_override", "kd_override"):
            continue
        out[f.name] = v if (v is None or isinstance(v, str)) else _floats(v)
    out["kp"] = _floats(gains.kp)
    out["kd"] = _floats(gains.kd)
    return out


def _lowpass(freq_hz, damping, T: float, applies_to: str) -> dict[str, Any]:
    f = np.asarray(freq_hz, dtype=float)
    z = np.asarray(damping, dtype=float)
    cols: dict[str, list[float]] = {k: [] for k in ("b2", "b1", "b0", "a2", "a1", "a0")}
    for fi, zi in zip(f, z, strict=True):
        b, a = tustin_lowpass_coefficients(float(fi), float(zi), T)
        for k, v in zip(("b2", "b1", "b0"), b, strict=True):
            cols[k].append(float(v))
        for k, v in zip(("a2", "a1", "a0"), a, strict=True):
            cols[k].append(float(v))
    return {"applies_to": applies_to, "freq_hz": _floats(f), "damping": _floats(z), **cols}


def _corrector(freq_hz, damping, T: float) -> dict[str, Any]:
    import scipy.signal
    out = _lowpass(freq_hz, damping, T, "r = q - q_observed -> theta_c (eq. 4.12)")
    db: dict[str, list[float]] = {"db2": [], "db1": [], "db0": []}
    mats: dict[str, list] = {"A": [], "B": [], "C": [], "D": []}
    for fi, zi in zip(out["freq_hz"], out["damping"], strict=True):
        w = 2 * math.pi * fi
        b, a = scipy.signal.bilinear([w * w, 0.0], [1.0, 2 * zi * w, w * w], fs=1.0 / T)
        b = np.r_[np.zeros(3 - np.size(b)), np.atleast_1d(b)] / a[0]
        for k, v in zip(("db2", "db1", "db0"), b, strict=True):
            db[k].append(float(v))
        ss = corrector_model(fi, zi).c2d(T, method="tustin")
        for k in mats:
            mats[k].append(_floats(getattr(ss, k)))
    out.update(db)
    out["state_space"] = mats
    return out


def _observer(freq_hz, damping, T: float) -> dict[str, Any]:
    A, B, L, poles = [], [], [], []
    for fi, zi in zip(freq_hz, damping, strict=True):
        m = observer_discrete(float(fi), float(zi), T)
        A.append(_floats(m.A))
        B.append(_floats(m.B))
        L.append(_floats(m.B[:, 0]))
        w = 2 * math.pi * fi
        p = np.exp(np.roots([1.0, 2 * zi * w, w * w]) * T)
        poles.append([[float(v.real), float(v.imag)] for v in sorted(p, key=lambda c: c.imag)])
    return {"freq_hz": _floats(freq_hz), "damping": _floats(damping), "A": A, "B": B,
            "L": L, "poles_z": poles}


#: Largest relative rounding error accepted in the DC gain of a discretised section: a
#: second-order Tustin section at w with period T computes its DC gain from 1 + a1 + a0 ~
#: (w T)^2, so double rounding (eps = 2.2e-16) costs eps / (w T)^2 of it.
RATE_PRECISION = 1e-6


def _frequencies(outer_loop: str, gains) -> dict[str, float]:
    """The controller's characteristic frequencies [Hz]: PD natural frequency sqrt(kp)
    (decoupled) or zero kp/kd (decentralized, torque units), and every filter it has."""
    out: dict[str, float] = {}
    kp, kd = np.asarray(gains.kp, dtype=float), np.asarray(gains.kd, dtype=float)
    if outer_loop == "decentralized":
        with np.errstate(divide="ignore"):
            zero = np.where(kd > 0, kp / np.where(kd > 0, kd, 1.0), np.inf)
        for j, name in enumerate(REVOLUTE_JOINTS):
            if math.isfinite(zero[j]):
                out[f"{name} PD zero"] = float(zero[j]) / (2 * math.pi)
    else:
        for j, name in enumerate(REVOLUTE_JOINTS):
            out[f"{name} PD"] = math.sqrt(float(kp[j])) / (2 * math.pi)
    filters = []
    lp = getattr(gains, "lowpass_hz", None)
    if lp is not None and (outer_loop in ("pd_lowpass", "decentralized")
                           or getattr(gains, "lowpass_on", None) == "feedback"):
        filters.append(("lowpass", lp))
    if outer_loop == "observer_corrector":
        filters += [("observer", gains.observer_hz), ("corrector", gains.corrector_hz)]
    for label, freqs in filters:
        for name, f in zip(REVOLUTE_JOINTS, freqs, strict=True):
            out[f"{name} {label}"] = float(f)
    return out


@renamed_keyword("structure", "outer_loop")
def check_sample_rate(outer_loop: str, gains, sample_rate_hz: float) -> float:
    """The rate [Hz] if the discretisation of ``outer_loop``'s controller means something.

    Refused (ValueError naming the frequency): a rate at or below twice the controller's
    fastest frequency (beyond Nyquist the Tustin map folds it: no discrete equivalent), or
    one so far above its slowest frequency f that the coefficients keep fewer than six
    significant digits in double precision: (2 pi f T)^2 < eps / :data:`RATE_PRECISION`,
    i.e. above about 4.2e5 f (1.5 MHz for the 3.5 Hz elbow corrector of Table I.3).
    """
    rate = number_or_nan(sample_rate_hz)
    if not (math.isfinite(rate) and rate > 0):
        raise ValueError(f"sample_rate_hz must be a positive number, got {sample_rate_hz!r}")
    freqs = _frequencies(outer_loop, gains)
    fast = max(freqs, key=freqs.get)
    if rate <= 2.0 * freqs[fast]:
        raise ValueError(f"sample_rate_hz {rate:g} Hz: the {fast} at {freqs[fast]:.4g} Hz is "
                         f"beyond the Nyquist frequency {rate / 2:g} Hz; the discrete "
                         f"controller would mean nothing (use more than "
                         f"{2 * freqs[fast]:.4g} Hz)")
    slow = min(freqs, key=freqs.get)
    eps = float(np.finfo(float).eps)
    top = 2 * math.pi * freqs[slow] / math.sqrt(eps / RATE_PRECISION)
    if rate > top:
        raise ValueError(f"sample_rate_hz {rate:g} Hz: far above the {slow} at "
                         f"{freqs[slow]:.4g} Hz, whose discrete coefficients would keep fewer "
                         f"than 6 significant digits in double precision (at most "
                         f"{top:.3g} Hz)")
    return rate


def _ktau2dac(name: str, value: Any) -> list[float]:
    """Three finite positive Ktau2dac constants [counts per N m] (eq. 2.8, Tables 6.2-6.3),
    or ValueError naming ``name`` and the value (a DSP header must not carry NaN or a sign
    flip)."""
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be 3 positive numbers [counts per N m], got "
                         f"{value!r}") from None
    if isinstance(value, str) or arr.shape != (3,) or not np.all(np.isfinite(arr)) \
            or np.any(arr <= 0.0):
        raise ValueError(f"{name} must be 3 positive numbers [counts per N m], got "
                         f"{value!r}")
    return arr.tolist()


@renamed_keyword("structure", "outer_loop")
def controller_coefficients(outer_loop: str, gains: OuterLoopGains | DecentralizedGains | None
                            = None, *, sample_rate_hz: float = SERVO_RATE_HZ,
                            params: ScaraParameters | None = None,
                            ktau2dac_controller=constants.KTAU2DAC_FINAL,
                            ktau2dac_amplifier=None) -> dict[str, Any]:
    """Every coefficient of the discrete controller of ``outer_loop`` (see the module doc).

    ``gains``: Tables I.1-I.3 for that outer loop by default (Table J.1 for decentralized);
    ``sample_rate_hz``: the servo's 1 kHz, the 4 kHz of section 5.1, or any rate where the
    discretisation means something (:func:`check_sample_rate`: above twice the fastest
    and below about 4.2e5 times the slowest frequency of the controller);
    ``params``: the decoupler's model whose a1..a6 are exported (nominal by default).
    Returns a JSON-able dict (lists of floats; sections an outer loop lacks are None).
    """
    gains = resolve_gains(outer_loop, gains)
    rate = check_sample_rate(outer_loop, gains, sample_rate_hz)
    kc = _ktau2dac("ktau2dac_controller", ktau2dac_controller)
    amp = kc if ktau2dac_amplifier is None else _ktau2dac("ktau2dac_amplifier",
                                                          ktau2dac_amplifier)
    if params is not None and not isinstance(params, ScaraParameters):
        raise ValueError(f"params must be ScaraParameters (the decoupler's model) or None, "
                         f"got {type(params).__name__}")
    T = 1.0 / rate
    kp, kd = np.asarray(gains.kp, dtype=float), np.asarray(gains.kd, dtype=float)
    decentral = outer_loop == "decentralized"
    units = ({"kp": "N m/rad", "kd": "N m s/rad", "u": "N m"} if decentral
             else {"kp": "1/s^2", "kd": "1/s", "u": "rad/s^2"})
    pd = {"kp": _floats(kp), "kd": _floats(kd), "c0": _floats(kp + kd / T),
          "c1": _floats(-kd / T), "units": units,
          "equation": "u_fb[n] = kp q_ref[n] + kd qd_ref[n] - (c0 q[n] + c1 q[n-1])"}
    ki = np.zeros(3) if decentral else np.asarray(gains.ki, dtype=float)
    integrator = {"enabled": bool(np.any(ki > 0)), "ki": _floats(ki), "ki_T": _floats(ki * T),
                  "units": {"ki": "1/s^3" if not decentral else "-", "ki_T": "1/s^2"}}
    velocity_lp = feedback_lp = observer = corrector = None
    if decentral:
        source = "backward_difference"
        if gains.lowpass_hz is not None:
            feedback_lp = _lowpass(gains.lowpass_hz, gains.lowpass_damping, T,
                                   "PD output torque (App. J)")
    else:
        source = "backward_difference"
        if outer_loop == "pd_lowpass" and gains.lowpass_on == "velocity":
            source = "lowpass"
            velocity_lp = _lowpass(gains.lowpass_hz, gains.lowpass_damping, T,
                                   "raw velocity (q[n] - q[n-1]) / T -> v_fb")
        if gains.lowpass_hz is not None and gains.lowpass_on == "feedback":
            feedback_lp = _lowpass(gains.lowpass_hz, gains.lowpass_damping, T,
                                   "PD feedback kp e + kd de + u_I (not the feed-forward)")
        if outer_loop == "observer_corrector":
            source = "observer_corrector"
            observer = _observer(gains.observer_hz, gains.observer_damping, T)
            corrector = _corrector(gains.corrector_hz, gains.corrector_damping, T)
    if decentral:
        law = "tau = LP(kp (q_ref - q) + kd (qd_ref - v)) (no decoupler, App. J)"
    else:
        law = ("u = qdd_ref + LP(kp (q_ref - q_fb) + kd (qd_ref - v_fb) + u_I); "
               "tau = M_hat(q_fb) u + h_hat(q_fb, v_fb) (eqs. 3.1, 3.3)")
    p = ScaraParameters.nominal() if params is None else params
    return {
        "schema_version": SCHEMA_VERSION,
        "generator": f"scara-drake {_version()} (scara_drake.export.controller_coefficients)",
        "structure": outer_loop,
        "joints": list(REVOLUTE_JOINTS),
        "sample_rate_hz": rate,
        "period_s": T,
        "control_law": law,
        "velocity_source": source,
        "gains": gains_as_dict(gains),
        "differentiator": {"gain_per_s": 1.0 / T,
                           "equation": "v[n] = (q[n] - q[n-1]) / T (eq. 5.1)"},
        "pd": pd,
        "integrator": integrator,
        "velocity_lowpass": velocity_lp,
        "feedback_lowpass": feedback_lp,
        "observer": observer,
        "corrector": corrector,
        "ktau2dac": {"controller": kc, "amplifier": amp,
                     "dac_min_counts": constants.DAC_MIN_COUNTS,
                     "dac_max_counts": constants.DAC_MAX_COUNTS},
        "encoder": {"counts_per_rev": float(constants.ENCODER_COUNTS_PER_REV),
                    "rad_per_count": 2 * math.pi / constants.ENCODER_COUNTS_PER_REV},
        "decoupler": None if decentral else {
            "bps": _floats(p.bps()), "names": ["a1", "a2", "a3", "a4", "a5", "a6"],
            "units": "kg m^2", "R1_m": p.R1, "R2_m": p.R2},
    }


# ----------------------------------------------------------------------------- writers
def _num(x: float) -> str:
    x = float(x)
    if not math.isfinite(x):
        raise ValueError(f"cannot export a non-finite coefficient {x!r}")
    s = repr(x)
    if "e" not in s and "." not in s:
        s += ".0"
    return s


def _init(value: Any) -> str:
    if isinstance(value, list | tuple):
        return "{" + ", ".join(_init(v) for v in value) + "}"
    return _num(value)


def _dims(value: Any) -> str:
    dims = []
    while isinstance(value, list | tuple):
        dims.append(len(value))
        value = value[0]
    return "".join(f"[{d}]" for d in dims)


def _guard(path: Path) -> str:
    name = re.sub(r"[^A-Za-z0-9]", "_", path.name).upper()
    if not name or name[0].isdigit():
        name = "_" + name
    return name if name.endswith("_H") else name + "_H"


def _comment(text: str) -> str:
    return text.replace("*/", "* /")


class _HeaderLines:
    """The lines of a C header being written: ``add`` a raw line, ``arr`` / ``scalar`` a
    ``static const double`` with its comment."""

    def __init__(self) -> None:
        self.lines: list[str] = []
        self.add = self.lines.append

    def arr(self, name: str, value: Any, comment: str) -> None:
        self.add(f"static const double {name}{_dims(value)} = {_init(value)}; "
                 f"/* {_comment(comment)} */")

    def scalar(self, name: str, value: float, comment: str) -> None:
        self.add(f"static const double {name} = {_num(value)}; /* {_comment(comment)} */")


def _header_preamble(h: _HeaderLines, c: dict[str, Any], guard: str, filename: str) -> None:
    """The comment block, include guard, feature macros and rates."""
    add, scalar = h.add, h.scalar
    g = c["gains"]
    src = ", ".join(f"{k} = {v}" for k, v in g.items() if k not in ("kp", "kd"))
    add("/*")
    add(f" * {_comment(filename)}: discrete controller of the direct-drive SCARA")
    add(f" * Generated by {_comment(c['generator'])}. Do not edit; regenerate with")
    add(f" *   scara-drake export --outer-loop {c['structure']} "
        f"--sample-rate-hz {c['sample_rate_hz']:g}")
    add(f" * Structure: {c['structure']}; velocity source: {c['velocity_source']}.")
    add(f" * Source parameters: {_comment(src)}")
    add(f" * Control law: {_comment(c['control_law'])}")
    add(" * Arrays are per joint [shoulder, elbow, wrist]; SI units (rad, rad/s, rad/s^2, N m).")
    add(" * Lowpass (eq. 5.7): y[n] = b2 u[n] + b1 u[n-1] + b0 u[n-2] - a1 y[n-1] - a0 y[n-2],"
        " a2 = 1.")
    add(" */")
    add("#pragma once")
    add(f"#ifndef {guard}")
    add(f"#define {guard}")
    add("")
    add("#define SCARA_N_JOINTS 3")
    for key in ("velocity_lowpass", "feedback_lowpass", "observer", "corrector"):
        add(f"#define SCARA_HAS_{key.upper()} {0 if c[key] is None else 1}")
    add(f"#define SCARA_HAS_INTEGRATOR {1 if c['integrator']['enabled'] else 0}")
    add(f"#define SCARA_HAS_DECOUPLER {0 if c['decoupler'] is None else 1}")
    add("")
    scalar("SCARA_SAMPLE_RATE_HZ", c["sample_rate_hz"], "servo rate [Hz]")
    scalar("SCARA_SAMPLE_PERIOD_S", c["period_s"], "sample period T [s]")
    scalar("SCARA_DIFFERENTIATOR_GAIN", c["differentiator"]["gain_per_s"],
           "1/T [1/s]: v[n] = (q[n] - q[n-1]) / T (eq. 5.1)")


def _header_pd(h: _HeaderLines, c: dict[str, Any]) -> None:
    """The PD (eq. 5.2) and the static integrator (eq. 5.3)."""
    add, arr = h.add, h.arr
    pd = c["pd"]
    u = pd["units"]
    add("/* PD (eq. 5.2), the measurement differentiated: u_fb[n] = KP q_ref[n] + KD qd_ref[n]"
        " - (C0 q[n] + C1 q[n-1]) (= C0 e[n] + C1 e[n-1] only for a constant q_ref) */")
    arr("SCARA_PD_KP", pd["kp"], f"kp [{u['kp']}]")
    arr("SCARA_PD_KD", pd["kd"], f"kd [{u['kd']}]")
    arr("SCARA_PD_C0", pd["c0"], f"kp + kd/T [{u['kp']}], u in {u['u']}")
    arr("SCARA_PD_C1", pd["c1"], f"-kd/T [{u['kp']}], u in {u['u']}")
    add("")
    it = c["integrator"]
    add("/* static integrator (eq. 5.3): u_I[n] = u_I[n-1] + KI_T g[n], g = gated error */")
    arr("SCARA_INTEGRATOR_KI", it["ki"], f"ki [{it['units']['ki']}]")
    arr("SCARA_INTEGRATOR_KI_T", it["ki_T"], f"ki T [{it['units']['ki_T']}]")


def _header_filters(h: _HeaderLines, c: dict[str, Any]) -> None:
    """The lowpass filters (eqs. 5.4-5.7), observer (eq. 4.8) and corrector (eq. 4.12)."""
    add, arr = h.add, h.arr
    for key, title in (("velocity_lowpass", "VELOCITY_LOWPASS"),
                       ("feedback_lowpass", "FEEDBACK_LOWPASS")):
        lp = c[key]
        if lp is None:
            continue
        add("")
        add(f"/* {key.replace('_', ' ')} on {_comment(lp['applies_to'])}: Tustin (eqs. 5.4-5.7) */")
        arr(f"SCARA_{title}_FREQ_HZ", lp["freq_hz"], "cut-off [Hz]")
        arr(f"SCARA_{title}_DAMPING", lp["damping"], "damping ratio [-]")
        for k in ("b2", "b1", "b0", "a2", "a1", "a0"):
            arr(f"SCARA_{title}_{k.upper()}", lp[k], f"{k} [-]")
    ob = c["observer"]
    if ob is not None:
        add("")
        add("/* observer (eq. 4.8, digital): x[n+1] = A x[n] + B [q[n]; u[n]], "
            "x = [q_o [rad]; v_o [rad/s]] */")
        arr("SCARA_OBSERVER_FREQ_HZ", ob["freq_hz"], "observer frequency [Hz]")
        arr("SCARA_OBSERVER_DAMPING", ob["damping"], "observer damping [-]")
        arr("SCARA_OBSERVER_A", ob["A"], "[joint][row][col], rows [q_o; v_o] [-, 1/s]")
        arr("SCARA_OBSERVER_B", ob["B"], "[joint][row][input], inputs [q [rad], u [rad/s^2]]")
    co = c["corrector"]
    if co is not None:
        add("")
        add("/* corrector Gc (eq. 4.12) on r = q - q_o, Tustin: theta_c from b*, its derivative "
            "from db* (same a*); q_s = q_o + theta_c, v_s = v_o + dtheta_c */")
        arr("SCARA_CORRECTOR_FREQ_HZ", co["freq_hz"], "corrector frequency [Hz]")
        arr("SCARA_CORRECTOR_DAMPING", co["damping"], "corrector damping [-]")
        for k in ("b2", "b1", "b0", "a2", "a1", "a0"):
            arr(f"SCARA_CORRECTOR_{k.upper()}", co[k], f"{k} [-]")
        for k in ("db2", "db1", "db0"):
            arr(f"SCARA_CORRECTOR_{k.upper()}", co[k], f"{k} [1/s] (d theta_c / dt)")
        ss = co["state_space"]
        arr("SCARA_CORRECTOR_SS_A", ss["A"], "Tustin state space x[n+1] = A x + B r")
        arr("SCARA_CORRECTOR_SS_B", ss["B"], "[joint][row][0]")
        arr("SCARA_CORRECTOR_SS_C", ss["C"], "y = C x + D r, y = [theta_c; dtheta_c]")
        arr("SCARA_CORRECTOR_SS_D", ss["D"], "[joint][row][0]")


def _header_hardware(h: _HeaderLines, c: dict[str, Any]) -> None:
    """The DAC (eq. 2.8), the encoder and the decoupler model (eq. 2.4)."""
    add, arr, scalar = h.add, h.arr, h.scalar
    k2d = c["ktau2dac"]
    add("/* DAC (eq. 2.8): counts = sat16(round(tau * KTAU2DAC_CONTROLLER)) */")
    arr("SCARA_KTAU2DAC_CONTROLLER", k2d["controller"], "[counts/(N m)]")
    arr("SCARA_KTAU2DAC_AMPLIFIER", k2d["amplifier"], "[counts/(N m)]")
    add(f"#define SCARA_DAC_MIN_COUNTS ({int(k2d['dac_min_counts'])})")
    add(f"#define SCARA_DAC_MAX_COUNTS ({int(k2d['dac_max_counts'])})")
    scalar("SCARA_ENCODER_RAD_PER_COUNT", c["encoder"]["rad_per_count"], "[rad/count]")
    dec = c["decoupler"]
    if dec is not None:
        add("")
        add("/* decoupler model: base parameter set a1..a6 (eq. 2.4) and link lengths */")
        arr("SCARA_DECOUPLER_BPS", dec["bps"], "a1..a6 [kg m^2]")
        scalar("SCARA_DECOUPLER_R1_M", dec["R1_m"], "R1 [m]")
        scalar("SCARA_DECOUPLER_R2_M", dec["R2_m"], "R2 [m]")


def c_header_text(coeffs: dict[str, Any], *, guard: str = "SCARA_CONTROLLER_H",
                  filename: str = "scara_controller.h") -> str:
    """The C header of :func:`write_c_header` as a string (valid C99)."""
    h = _HeaderLines()
    _header_preamble(h, coeffs, guard, filename)
    h.add("")
    _header_pd(h, coeffs)
    _header_filters(h, coeffs)
    h.add("")
    _header_hardware(h, coeffs)
    h.add("")
    h.add(f"#endif /* {guard} */")
    return "\n".join(h.lines) + "\n"


def write_c_header(coeffs: dict[str, Any], path: str | Path, *, force: bool = True) -> Path:
    """Write ``coeffs`` as a C header at ``path`` (include guard from the file name).

    Through a temporary file renamed into place; ``force=False`` refuses an existing file
    (:class:`scara_drake.outputs.OutputError`).
    """
    p = check_output_file(path, force=force, what="header")
    text = c_header_text(coeffs, guard=_guard(p), filename=p.name)
    return write_atomically(p, text)


def write_json(coeffs: dict[str, Any], path: str | Path, *, force: bool = True) -> Path:
    """Write ``coeffs`` as JSON at ``path`` (strict JSON: no NaN/inf), like
    :func:`write_c_header`."""
    p = check_output_file(path, force=force, what="json file")
    return write_atomically(p, json.dumps(coeffs, indent=2, allow_nan=False) + "\n")
