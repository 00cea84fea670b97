"""Section 6.3 and App. K: what the identified models do in closed loop (Tables 6.3,
K.1-K.3, 6.4), and the accuracy of least squares (eq. 2.5).

:func:`table_6_3_identification` (the final controller with each decoupler model and
Ktau2dac set: App. G margin and mean max error over motions 2-7),
:func:`table_6_4_identification` (Table 6.4's measure per motion, CAD against identified)
and :func:`identification_accuracy` (the least-squares error against torque noise, encoder
resolution and excitation length). The routes themselves are :mod:`.model`'s.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from typing import Any

import numpy as np

from .. import constants, dynamics, identification
from ..analysis import decoupling as dec
from ..analysis import loops as _loops
from ..diagrams import build_closed_loop
from ..gains import FINAL_GAINS
from ..parameters import REVOLUTE_JOINTS, ScaraParameters
from ..simulation import simulate
from ..trajectory import motion
from .model import identify_routes
from .study import Study
from .time_domain import REPORT_TABLE_6_4

#: Tables 6.3 / K.1-K.3: mean over motions 2-7 of the max dynamic error [counts], S / E / W,
#: per decoupler model and Ktau2dac set of the controller.
REPORT_TABLE_6_3: dict[str, tuple[int, int, int]] = {
    "SolidEdge, Ktau tuned": (376, 829, 941),
    "SolidEdge, Ktau measured": (313, 702, 1131),
    "SolidEdge, Ktau final": (305, 788, 1088),
    "spectra fit, Ktau final": (287, 762, 991),
    "prototype 1 (K.4 Old), Ktau tuned": (485, 790, 1306),
}
#: The motions Tables K.1-K.3 average over (motion 1 is missing there).
REPORT_TABLE_6_3_MOTIONS: tuple[int, ...] = (2, 3, 4, 5, 6, 7)


def _app_g_margin(plant: ScaraParameters, model: ScaraParameters,
                  k_ctrl: Sequence[float], k_amp: Sequence[float]) -> float:
    """Worst decoupling margin [dB] at 10 Hz over App. G's four configurations."""
    gain = np.asarray(k_ctrl, dtype=float) / np.asarray(k_amp, dtype=float)
    worst = math.inf
    for q in dec.REPORT_CONFIGURATIONS.values():
        G = _loops.decoupled_plant(q, plant_params=plant, model_params=model, flexible=False,
                                   dac_gain=gain).frf([10.0])
        worst = min(worst, float(np.min(dec.decoupling_margins_db(G))))
    return worst


def table_6_3_identification(routes: dict[str, Any] | None = None, *,
                             motions: Iterable[int] = range(1, 9), fused: bool = True,
                             flexible: Any = True, **kw: Any) -> Study:
    """Tables 6.3 / K.1-K.3 reproduced: the final controller (Table 6.1) on the simulated
    robot with each decoupler model and Ktau2dac set: App. G margin and the mean over
    motions 2-7 of the max dynamic error [counts], report beside ours. Per-motion errors
    (Table 6.4's measure) are in ``extras["per_motion"]``. ``flexible``: the robot's
    resonances in these runs (True: the default, fitted modes; False: none)."""
    r = identify_routes(**kw) if routes is None else routes
    truth, cad = r["truth"], r["cad"]
    old = identification.prototype1_parameters(prior=cad)
    k_final = constants.KTAU2DAC_FINAL
    k_push = tuple(e.value for e in r["ktau"])
    cases: list[tuple[str, ScaraParameters, Sequence[float]]] = [
        ("SolidEdge, Ktau tuned", cad, constants.KTAU2DAC_TUNED),
        ("SolidEdge, Ktau measured", cad, constants.KTAU2DAC_MEASURED),
        ("SolidEdge, Ktau final", cad, k_final),
        ("SolidEdge, Ktau push test (ours)", cad, k_push),
        ("spectra fit, Ktau final", truth, k_final),
        *((f"identified {name}, Ktau push test", m, k_push)
          for name, m in r["models"].items()),
        ("prototype 1 (K.4 Old), Ktau tuned", old, constants.KTAU2DAC_TUNED),
    ]
    motions = list(motions)
    rows, per_motion = [], {}
    for name, model, k in cases:
        errs = {}
        for n in motions:
            cl = build_closed_loop(outer_loop="pd", motion=motion(n), gains=FINAL_GAINS,
                                   plant_params=truth, model_params=model, flexible=flexible,
                                   ktau2dac_controller=tuple(k),
                                   ktau2dac_amplifier=k_final, fused=fused)
            res = simulate(cl)
            met = res.metrics()
            errs[n] = [met[j]["max_error_counts"] for j in REVOLUTE_JOINTS]
            if not res.status.completed:
                errs[n] = [math.nan] * 3
        per_motion[name] = errs
        used = [n for n in REPORT_TABLE_6_3_MOTIONS if n in errs] or motions
        mean = np.mean([errs[n] for n in used], axis=0)
        rep = REPORT_TABLE_6_3.get(name)
        rows.append([name, _app_g_margin(truth, model, k, k_final),
                     *((None,) * 3 if rep is None else rep),
                     *(round(float(v)) for v in mean)])
    header = ["decoupler model, controller Ktau2dac", "App. G margin ours [dB]",
              "S rep", "E rep", "W rep", "S ours", "E ours", "W ours"]
    notes = [
        "Robot: Table 2.2's spectra-fit parameters, amplifier Ktau2dac = Table 6.2 final; final "
        "controller (Table 6.1 PD, static integrator, 120 Hz lowpass), "
        + ("no flexible modes" if flexible is False else "with flexible modes")
        + ", quantised encoders, 16-bit DAC. Means over motions "
        + ", ".join(map(str, REPORT_TABLE_6_3_MOTIONS))
        + " as in Tables K.1-K.3 (motion 1 is missing there).",
        "Our robot's errors come from the rigid-body model error and the hardware only "
        "(no friction, cabling, configuration-dependent resonances), so the identified "
        "(near-perfect) models leave far smaller errors than the report's; the comparison "
        "is the ORDER and the CAD / old ratios: " + _ratio_note(rows),
        "App. G margin: worst of min_{j != i} |G_ii| / |G_ji| at 10 Hz over its four "
        "configurations, the robot decoupled by the model (Ktau2dac mismatch included).",
    ]
    return Study("table_6_3_identification",
                 "Tables 6.3 / K.1-K.3: mean max dynamic error [counts] per decoupler model",
                 header, rows, notes, extras={"per_motion": per_motion, "routes": r,
                                              "motions": motions,
                                              "flexible": flexible is not False})


def _ratio_note(rows: list[list[Any]]) -> str:
    """Measured CAD / identified / old error ratios for the Table 6.3 notes."""
    by = {r[0]: np.array(r[5:8], dtype=float) for r in rows}
    se, truth = by.get("SolidEdge, Ktau final"), by.get("spectra fit, Ktau final")
    old, se_t = by.get("prototype 1 (K.4 Old), Ktau tuned"), by.get("SolidEdge, Ktau tuned")
    parts = []
    if se is not None and truth is not None:
        parts.append("the SolidEdge model gives " + " / ".join(f"{v:.0f}" for v in se / truth)
                     + " times the errors of the true model (S / E / W)")
    if old is not None and se_t is not None:
        parts.append("prototype 1's parameters " + " / ".join(f"{v:.1f}" for v in old / se_t)
                     + " times those of the SolidEdge ones at the same Ktau2dac (report: "
                     "1.3 / 0.95 / 1.4)")
    return "; ".join(parts) + "."


def table_6_4_identification(study: Study) -> Study:
    """Table 6.4's measure per motion: max dynamic error [counts] of the final controller
    with the CAD decoupler and with the least-squares identified one, from a
    :func:`table_6_3_identification` study, the report's Table 6.4 beside."""
    per = study.extras["per_motion"]
    cad = per["SolidEdge, Ktau final"]
    ls_name = next(k for k in per if k.startswith("identified least squares"))
    ls = per[ls_name]
    rows = []
    for n in study.extras["motions"]:
        rep = REPORT_TABLE_6_4.get(n)
        row: list[Any] = [n]
        for j in range(3):
            row += [None if rep is None else rep[0][j], round(cad[n][j]), round(ls[n][j])]
        rows.append(row)
    header = ["motion"] + [f"{j[0].upper()} {w}" for j in REVOLUTE_JOINTS
                           for w in ("rep", "CAD", "ident.")]
    flex = "with flexible modes" if study.extras.get("flexible") else "no flexible modes"
    notes = [f"Final controller (Table 6.1), robot = Table 2.2's spectra fit, {flex}; "
             "'CAD': SolidEdge decoupler; 'ident.': least-squares identified decoupler and "
             "push-test Ktau2dac. The report's column is the real robot's final controller "
             "(with its resonances and friction)."]
    return Study("table_6_4_identification",
                 "Table 6.4: max dynamic error [counts] per motion, CAD vs identified model",
                 header, rows, notes)


def identification_accuracy(*, noise_levels: Sequence[float] = (0.0, 0.001, 0.003, 0.01,
                                                                 0.03),
                            counts_per_rev: Sequence[float] = (4e6, 4e5, 4e4, 4e3),
                            periods: Sequence[int] = (1, 2, 4, 8), seeds: int = 4,
                            base_hz: float = 0.2, harmonics: int = 5,
                            truth: ScaraParameters | None = None) -> dict[str, Any]:
    """Least-squares accuracy (eq. 2.5) against torque noise, encoder resolution and
    excitation length.

    Open-loop data along one optimised excitation (``base_hz``, ``harmonics``): angles
    exact then quantised to ``counts_per_rev``, torques from the rigid model plus white
    noise of a fraction of each joint's peak torque, ``seeds`` seeded repetitions. Returns
    the rms over seeds of the largest relative parameter error per setting (and of the
    small a3, a4 and the large a1, a2, a5, a6 separately), with the defaults 4e6 counts
    and 1 % noise, 2 periods, held where not swept.
    """
    p = identification.spectra_fit_parameters() if truth is None else truth
    a_true = p.bps()
    exc = identification.excitation_trajectory(max(periods) / base_hz, base_hz=base_hz,
                                               harmonics=harmonics, seed=0)
    T = constants.SERVO_PERIOD_S

    def err(noise: float, cpr: float, n_per: int) -> np.ndarray:
        t = np.arange(0.0, n_per / base_hz + T / 2, T)
        q, qd, qdd = exc.evaluate(t)
        tau = dynamics.inverse_dynamics(q, qd, qdd, p)
        step = 2 * math.pi / cpr
        qm = np.round(q / step) * step
        out = []
        for s in range(seeds):
            noisy = tau + noise * np.max(np.abs(tau), axis=0) * \
                np.random.default_rng(s).standard_normal(tau.shape)
            est = identification.estimate_base_parameters(t, qm, noisy)
            out.append(np.abs(est.bps / a_true - 1.0))
        return np.sqrt(np.mean(np.square(out), axis=0))        # (6,) rms over seeds

    def sweep(values, make):
        e = np.array([make(v) for v in values])
        return {"values": np.asarray(values, dtype=float), "max": e.max(axis=1),
                "small": e[:, [2, 3]].max(axis=1), "large": e[:, [0, 1, 4, 5]].max(axis=1),
                "per_parameter": e}

    return {"noise": sweep(noise_levels, lambda v: err(v, 4e6, 2)),
            "resolution": sweep(counts_per_rev, lambda v: err(0.01, v, 2)),
            "periods": sweep(periods, lambda v: err(0.01, 4e6, int(v))),
            "base_hz": base_hz, "condition_number": exc.condition_number}
