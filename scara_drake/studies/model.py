"""Ch. 2: the robot's model identified by the report's routes (Tables 2.1, 2.2, section
2.4, App. D).

:func:`identify_routes` identifies the simulated robot by clamped-joint spectra, least
squares (eq. 2.5) and the push test; :func:`table_2_2_identification` (base parameters by
route) and :func:`table_2_1_identification` (Ktau2dac, Tables 2.1 / 6.2) tabulate the
results; :func:`flexible_model_comparison` checks flexible models against the report's
facts about the resonances (section 2.4).
"""

from __future__ import annotations

import math
from typing import Any

from .. import constants, identification
from ..identification.flexible_fit import check_flexible_model
from ..parameters import REVOLUTE_JOINTS, ScaraParameters
from ..systems.flexible import fitted_flexible_model, table_i_flexible_model
from .study import Study

#: Push-test forces [N] of Figs. D.1-D.3 (shoulder, elbow, wrist).
_PUSH_FORCES_N = ((10.0, 20.0, 30.0), (10.0, 20.0), (6.0, 10.0))


def identify_routes(*, truth: ScaraParameters | None = None,
                    cad: ScaraParameters | None = None, seed: int = 0,
                    excitation_s: float = 20.0, spectra_s: float = 30.0,
                    flexible: bool = True) -> dict[str, Any]:
    """Identify the simulated robot by each of the report's routes (sections 2.3, App. D).

    The robot (``truth``, default Table 2.2's "spectra fit" column, resonances of section
    2.4 when ``flexible``, amplifier Ktau2dac = Table 6.2's final values) is unknown to the
    estimators; the controller starts from the CAD model (``cad``, default nominal =
    Table 2.2's SolidEdge column) and Table 2.1's calculated Ktau2dac. Routes:

    * ``spectra5`` / ``spectra6``: clamped-joint spectra at the report's five
      configurations (a3 = a4 needed) and with a sixth, q = [0, 0, pi] (not needed);
    * ``ls``: least squares (eq. 2.5) on a closed-loop run along an optimised excitation
      (observer-corrector of Table I, CAD decoupler, quantised encoders, DAC, delay);
    * ``ktau``: the push test of App. D per joint at Figs. D.1-D.3's forces.

    Returns a dict with those results, ``truth``, ``cad``, ``excitation`` and the
    identified decoupler models ``models`` (name -> ScaraParameters).
    """
    ident = identification
    p_true = ident.spectra_fit_parameters() if truth is None else truth
    p_cad = ScaraParameters.nominal() if cad is None else cad
    ms = []
    configs = [*ident.REPORT_SPECTRA_CONFIGURATIONS.items(),
               ("J_F", ("shoulder", (0.0, 0.0, math.pi)))]
    for k, (name, (joint, q)) in enumerate(configs):
        ms.append(ident.simulate_clamped_spectrum(joint, q, plant_params=p_true,
                                                  flexible=flexible, duration_s=spectra_s,
                                                  seed=seed + k, name=name))
    spectra5 = ident.fit_spectra(ms[:5], r1_over_r2=p_cad.R1 / p_cad.R2)
    spectra6 = ident.fit_spectra(ms)
    exc = ident.excitation_trajectory(excitation_s, seed=seed)
    run = ident.simulate_excitation_run(exc, plant_params=p_true, model_params=p_cad,
                                        outer_loop="observer_corrector", flexible=flexible,
                                        ktau2dac_amplifier=constants.KTAU2DAC_FINAL,
                                        ktau2dac_controller=constants.KTAU2DAC_FINAL)
    ls = ident.estimate_base_parameters(run.t, run.q, run.tau, tau_shift_s=run.tau_shift_s)
    ktau = []
    for name, forces in zip(REVOLUTE_JOINTS, _PUSH_FORCES_N, strict=True):
        recs = ident.simulate_push_test(name, forces, flexible=flexible,
                                        ktau2dac_amplifier=constants.KTAU2DAC_FINAL,
                                        ktau2dac_controller=constants.KTAU2DAC_CALCULATED,
                                        plant_params=p_true, duration_s=2.0, record_s=0.5)
        ktau.append(ident.estimate_ktau2dac(forces, recs))
    models = {"spectra (5 configurations)": ident.parameters_from_bps(spectra5.bps,
                                                                      prior=p_cad),
              "spectra (6 configurations)": ident.parameters_from_bps(spectra6.bps,
                                                                      prior=p_cad),
              "least squares (eq. 2.5)": ls.parameters(prior=p_cad)}
    return {"truth": p_true, "cad": p_cad, "spectra5": spectra5, "spectra6": spectra6,
            "ls": ls, "ktau": ktau, "excitation": exc, "run": run, "models": models}


def table_2_2_identification(routes: dict[str, Any] | None = None, **kw: Any) -> Study:
    """Table 2.2 reproduced: the base parameters by each route against the simulated truth
    (the report's "spectra fit" column), beside the report's SolidEdge column."""
    r = identify_routes(**kw) if routes is None else routes
    truth = r["truth"].bps()
    cols = {"spectra, 5 config.": r["spectra5"].bps, "spectra, 6 config.": r["spectra6"].bps,
            "least squares": r["ls"].bps}
    rows = []
    for k, name in enumerate(identification.BPS_NAMES):
        row: list[Any] = [name, identification.TABLE_2_2_SOLIDEDGE[k],
                          identification.TABLE_2_2_SPECTRA_FIT[k], float(truth[k])]
        for est in cols.values():
            row += [float(est[k]), 100.0 * float(est[k] / truth[k] - 1.0)]
        rows.append(row)
    header = ["param", "SolidEdge rep", "spectra fit rep", "truth ours"]
    for c in cols:
        header += [c, "err %"]
    notes = [
        "The simulated robot's truth is the report's spectra-fit column; the estimators see "
        "only simulated, quantised data (4e6 counts/rev, 16-bit DAC, 1 kHz, computation "
        "delay, resonances of section 2.4).",
        f"Spectra: {r['spectra5'].constraint}; with a sixth shoulder configuration q = "
        "[0, 0, pi] the measurements determine a3 and a4 separately (no constraint).",
        f"Least squares: excitation of {r['excitation'].duration:g} s, scaled regressor "
        f"condition number {r['ls'].condition_number:.3g}; closed loop with the SolidEdge "
        "decoupler.",
    ]
    kt = r["ktau"]
    notes.append("Ktau2dac by the push test (App. D; truth Table 6.2 final 131 / 283 / 356, "
                 "controller starting from the calculated 104.5 / 256 / 339): "
                 + " / ".join(f"{e.value:.1f}" for e in kt) + " counts per N m.")
    return Study("table_2_2_identification", "Table 2.2: base parameters [kg m^2] by route",
                 header, rows, notes, extras={"routes": r})


def table_2_1_identification(routes: dict[str, Any]) -> Study:
    """Tables 2.1 / 6.2: Ktau2dac [counts / (N m)] calculated, measured, final (report) and
    the push test on the simulated robot (truth = final) with its standard error."""
    rows = []
    for j, name in enumerate(REVOLUTE_JOINTS):
        est = routes["ktau"][j]
        rows.append([name, constants.KTAU2DAC_CALCULATED[j], constants.KTAU2DAC_MEASURED[j],
                     constants.KTAU2DAC_FINAL[j], est.value, est.std])
    notes = ["Push test (App. D): the final controller with its static integrator holds the "
             "folded arm while a constant force pushes at 0.21 m (forces of Figs. D.1-D.3); "
             "the controller believes the calculated constants, the amplifier has the final "
             "ones. The DAC average at standstill gives the amplifier's constant."]
    return Study("table_2_1_identification", "Tables 2.1 / 6.2: Ktau2dac [counts / (N m)]",
                 ["joint", "calculated rep", "measured rep", "final rep", "push test ours",
                  "std ours"], rows, notes)


def flexible_model_comparison(*, models: dict[str, Any] | None = None) -> Study:
    """The report's facts about the resonances against flexible models (section 2.4):
    (T) Table I's PD the largest meeting 6 dB, (F) the Table 6.1 gains stable, (J) the
    Table J.1 decentralised PD stable, (O) the Table I observer-corrector within 6 dB; per
    model, per joint (see :mod:`scara_drake.identification.flexible_fit`)."""
    ms = {"Table I": table_i_flexible_model(), "fitted": fitted_flexible_model()} \
        if models is None else models
    checks = {name: check_flexible_model(m) for name, m in ms.items()}
    rows = []
    for name, chk in checks.items():
        for r in chk.rows():
            rows.append([name, *r])
    notes = ["Full MIMO sampled-data loops (1 kHz, computation delay, 7 % worst-case "
             "decoupler models for (T), (O) and the worst-case (F) check); inf: the MIMO loop "
             "is unstable (identification.flexible_fit.scan_first_mode shows the joint: the "
             "elbow's 27 Hz mode for (F), the wrist's 80 Hz mode for (J)). "
             "Table I's PD + lowpass exceeds 6 dB for every model: its rigid loop already "
             "does with our reading of that structure, not a question of the resonances."]
    return Study("flexible_model_comparison",
                 "Flexible models against the report's resonance facts (section 2.4)",
                 ["model", "fact", "shoulder", "elbow", "wrist", "report", "ok"], rows, notes,
                 extras={"checks": checks})
