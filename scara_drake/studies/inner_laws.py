"""Ch. 3 and 8: every inner law side by side at equal bandwidth (:func:`compare_controllers`).

The laws of ``CONTROLLERS`` (computed torque, its adaptive form, passivity and adaptive
passivity, the LS-SVM, the motor-dynamics decoupler) on the same plant, hardware and outer
loop: App. G margins, Table 6.4-style motions, the model-error corners, repeated moves with a
payload, and the cost of a control step. :func:`compare_controllers` is a short sequence of
stages, each returning a small frozen dataclass.
"""

from __future__ import annotations

import dataclasses as _dataclasses
import math
import time
from collections.abc import Sequence
from typing import Any

import numpy as np

from ..analysis.decoupling import corner_signs as _corner_signs
from ..analysis.inner_loops import inner_loop_margins as _inner_loop_margins
from ..analysis.uncertainty import worst_case_decoupling_signs, worst_case_model
from ..diagrams import ClosedLoop, build_closed_loop
from ..gains import OuterLoopGains
from ..parameters import REVOLUTE_JOINTS, ScaraParameters
from ..simulation import SimulationResult, simulate
from ..systems.actuators import DEFAULT_MOTOR as _DEFAULT_MOTOR
from ..systems.inner_loops import make_inner_loop as _make_inner_loop
from ..systems.inner_loops import set_inner_loop_model as _set_inner_loop_model
from ..systems.lssvm import excitation_data as _excitation_data
from ..systems.lssvm import fit_lssvm as _fit_lssvm
from ..trajectory import MoveSequence as _MoveSequence
from ..trajectory import motion
from .study import Study

#: The laws :func:`compare_controllers` compares: label -> (inner_loop, actuators).
CONTROLLERS: dict[str, tuple[str, str]] = {
    "computed_torque": ("computed_torque", "ideal"),
    "adaptive_computed_torque": ("adaptive_computed_torque", "ideal"),
    "passivity": ("passivity", "ideal"),
    "adaptive_passivity": ("adaptive_passivity", "ideal"),
    "lssvm": ("lssvm", "ideal"),
    "computed_torque [dc_motor]": ("computed_torque", "dc_motor"),
    "motor_dynamics [dc_motor]": ("motor_dynamics", "dc_motor"),
}
#: Equal bandwidth for every law: the outer loop's 10 Hz (requirement 1.1), zeta = 1.
COMPARISON_GAINS = OuterLoopGains(wd_hz=(10.0, 10.0, 10.0))
_EXTENDED_Q = (math.pi, math.pi, math.pi)
_PAYLOAD_KG = 0.5
_COUNTS_PER_RAD = 4e6 / (2 * math.pi)


@_dataclasses.dataclass
class _ModelledLoop(ClosedLoop):
    """A closed loop whose decoupler gets the model ``model_bps`` in every new context."""

    model_bps: Any = None

    @classmethod
    def of(cls, loop: ClosedLoop) -> _ModelledLoop:
        return cls(**{f.name: getattr(loop, f.name) for f in _dataclasses.fields(ClosedLoop)})

    def initialize(self, context) -> None:
        super().initialize(context)
        if self.model_bps is not None:
            _set_inner_loop_model(self.subsystem("decoupler"), context, self.model_bps)


def _law_run(label: str, m, *, model: ScaraParameters, plant: ScaraParameters | None,
             gains, inner_opts: dict, duration: float | None = None) -> SimulationResult:
    inner, act = CONTROLLERS[label]
    cl = build_closed_loop(outer_loop="pd", motion=m, gains=gains, plant_params=plant,
                           model_params=model, flexible=False, inner_loop=inner,
                           actuators=act, inner_options=inner_opts.get(inner))
    return simulate(cl, duration)


def _max_counts(r: SimulationResult, keep=None) -> np.ndarray:
    e = np.abs(r.error if keep is None else r.error[keep])
    return e.max(axis=0) * _COUNTS_PER_RAD if e.size else np.full(3, np.nan)


def _step_cost_us(law, n: int = 2000) -> float:
    """Mean wall time [us] of one control step of ``law``: new inputs, the command output
    and (for laws with state) the discrete update, through Drake's port evaluation; a moving
    arm with tracking errors of 1e-4 rad (the projection of the estimates idle)."""
    ctx = law.CreateDefaultContext()
    vals = {"q": np.array([0.3, 2.0, 1.0]), "qd": np.array([1.0, 0.5, -0.5]),
            "q_ref": np.array([0.3001, 2.0001, 0.9999]), "qd_ref": np.array([1.001, 0.5, -0.5]),
            "qdd_ref": np.array([2.0, -1.0, 3.0]), "u": np.array([2.0, -1.0, 3.0]),
            "current": np.array([0.5, 0.2, 0.1])}
    for i in range(law.num_input_ports()):
        port = law.get_input_port(i)
        port.FixValue(ctx, vals[port.get_name()])
    out = law.GetOutputPort("voltage" if law.HasOutputPort("voltage") else "tau")
    q_port = law.GetInputPort("q")
    discrete = ctx.num_discrete_state_groups() > 0
    t0 = time.perf_counter()
    for k in range(n):
        q_port.FixValue(ctx, vals["q"] + 1e-6 * k)
        out.Eval(ctx)
        if discrete:
            upd = law.EvalUniquePeriodicDiscreteUpdate(ctx)
            ctx.SetDiscreteState(upd.get_vector(0).CopyToVector())
    return (time.perf_counter() - t0) / n * 1e6


def compare_controllers(quick: bool = False, *, gains: OuterLoopGains = COMPARISON_GAINS,
                        laws: Sequence[str] | None = None, seed: int = 0,
                        motions: Sequence[int] | None = None, corners: int | None = None,
                        moves: int | None = None) -> Study:
    """Every inner law of ch. 3 and the passivity laws of ch. 8 on the same plant, hardware
    and outer loop, at equal bandwidth (``gains``, 10 Hz by default).

    Measures per law (``CONTROLLERS``):

    * App. G decoupling margins at 10 Hz in the extended configuration, linearised
      (:mod:`scara_drake.analysis.inner_loops`): closed loop (reference -> q, exact state
      feedback) and open loop (u -> q, laws with u) with the 7 % worst-case model of
      App. G, and with a 0.5 kg payload at R3 unknown to an otherwise exact model;
    * motions 1-8 (``quick``: 1 and 7) in the Table 6.4 form (max error [counts], settling
      time [ms] per joint) with the 7 % worst-case model at each motion's end (the loop:
      PD outer loop with backward-difference velocity, encoder, DAC, 5/24 ms delay, no
      flexible modes);
    * motion 1 over the 512 error corners (``quick``: 4), the worst max error [counts];
    * the adaptive laws and their fixed counterparts over repeated motions (motion 1 out
      and back, 7 % model and the 0.5 kg payload), max error per move [counts], and the
      closed-loop margin linearised with the final estimate;
    * the computation cost per control step [us].

    The LS-SVM is trained on random-excitation data of the robot (1500 samples, 800 in
    ``quick``; 0.01 N m torque noise) before anything else; it has no model, so the model
    corners do not apply to it. Returns a Study whose rows summarise every law;
    ``extras`` holds the detailed tables (``tables``: margins, motions, corners, repeats,
    cost) and the LS-SVM's training figures. ``motions``, ``corners`` (>= 1) and ``moves``
    (>= 2) override the mode's choices.
    """
    nominal = ScaraParameters.nominal()
    labels = list(CONTROLLERS) if laws is None else list(laws)
    unknown = [x for x in labels if x not in CONTROLLERS]
    if unknown:
        raise ValueError(f"unknown law(s) {unknown}; choose from {list(CONTROLLERS)}")
    motions_used = tuple(motions) if motions is not None else \
        ((1, 7) if quick else tuple(range(1, 9)))
    n_corners = int(corners) if corners is not None else (4 if quick else 512)
    moves = int(moves) if moves is not None else (3 if quick else 6)
    if not motions_used or not 1 <= n_corners <= 512 or moves < 2:
        raise ValueError(f"need motions (1-8), 1-512 corners and >= 2 moves, got "
                         f"{motions_used}, {n_corners}, {moves}")
    t_all = time.perf_counter()

    # --- the LS-SVM's data and fit (section 3.4)
    inner_opts: dict[str, dict] = {}
    lssvm_info: dict[str, Any] = {}
    if any(CONTROLLERS[x][0] == "lssvm" for x in labels):
        data = _excitation_data(nominal, n_samples=800 if quick else 1500, seed=seed + 1,
                                torque_noise_nm=0.01)
        grid = dict(sigmas=(13.0, 20.0), gammas=(1e7, 1e9)) if quick else {}
        model_ls = _fit_lssvm(data, seed=seed, **grid)
        inner_opts["lssvm"] = {"model": model_ls}
        lssvm_info = {k: model_ls.info[k] for k in ("n_samples", "fit_time_s",
                                                      "validation_relative")}

    def factory(label, model):
        inner, _ = CONTROLLERS[label]
        return lambda: _make_inner_loop(inner, model, gains=gains, period=1e-3,
                                        **inner_opts.get(inner, {}))

    def motor_of(label):
        return _DEFAULT_MOTOR if CONTROLLERS[label][1] == "dc_motor" else None

    # --- App. G margins (linearised)
    wc_ext = worst_case_model(_EXTENDED_Q)
    payload_plant = nominal.with_payload(_PAYLOAD_KG, nominal.R3)
    margins: dict[str, dict[str, Any]] = {}
    for label in labels:
        m7 = _inner_loop_margins(factory(label, wc_ext), _EXTENDED_Q, plant_params=nominal,
                                 gains=gains, motor=motor_of(label))
        mp = _inner_loop_margins(factory(label, nominal), _EXTENDED_Q,
                                 plant_params=payload_plant, gains=gains, motor=motor_of(label))
        margins[label] = {"7%": m7, "payload": mp}

    # --- motions 1-8 with the 7 % model (Table 6.4 form)
    motion_rows, motion_err = [], {x: {} for x in labels}
    models = {n: worst_case_model(motion(n).q_end) for n in motions_used}
    for label in labels:
        for n in motions_used:
            r = _law_run(label, motion(n), model=models[n], plant=None, gains=gains,
                         inner_opts=inner_opts)
            met = r.metrics()
            err = [round(met[j]["max_error_counts"]) for j in REVOLUTE_JOINTS]
            st = [None if met[j]["settling_time_s"] is None
                  else round(1000 * met[j]["settling_time_s"]) for j in REVOLUTE_JOINTS]
            motion_err[label][n] = max(err) if r.status.completed else None
            motion_rows.append([label, n, *err, *st, str(r.status)])

    # --- motion 1 over the error corners
    signs = _corner_signs()
    m1 = motion(1)
    if n_corners < len(signs):
        wc_signs = worst_case_decoupling_signs(m1.q_end)
        pick = np.random.default_rng(seed).choice(len(signs), n_corners - 1, replace=False)
        corner_set = [wc_signs] + [signs[k] for k in pick]
    else:
        corner_set = list(signs)
    corner_rows, corner_worst = [], {}
    for label in labels:
        inner, act = CONTROLLERS[label]
        if inner == "lssvm":
            corner_worst[label] = None
            corner_rows.append([label, None, None, "no model: the corners do not apply"])
            continue
        # Python laws: one built loop, the corner's model set in each run's context
        # (Python systems in pydrake diagrams are never freed, Drake #22515)
        base = None if inner == "computed_torque" else _ModelledLoop.of(build_closed_loop(
            outer_loop="pd", motion=m1, gains=gains, model_params=nominal, flexible=False,
            inner_loop=inner, actuators=act))
        worst = (-1.0, None, None)
        for k, s in enumerate(corner_set):
            corner_model = nominal.perturbed(0.07, s)
            if base is None:
                r = _law_run(label, m1, model=corner_model, plant=None, gains=gains,
                             inner_opts=inner_opts)
            else:
                r = simulate(_dataclasses.replace(base, model_bps=corner_model.bps()))
            e = float(_max_counts(r).max()) if r.status.completed else math.inf
            if e > worst[0]:
                worst = (e, k, r.status)
        corner_worst[label] = worst[0]
        corner_rows.append([label, round(worst[0]) if math.isfinite(worst[0]) else None,
                            worst[1], str(worst[2])])

    # --- repeated motions: the adaptive laws and their fixed counterparts, with payload
    back = _dataclasses.replace(m1, q_start=m1.q_end, q_end=m1.q_start)
    seq = _MoveSequence([m1 if k % 2 == 0 else back for k in range(moves)], dwell=0.2)
    repeat_rows, repeats = [], {}
    for label in labels:
        if CONTROLLERS[label][0] not in ("computed_torque", "adaptive_computed_torque",
                                         "passivity", "adaptive_passivity") \
                or CONTROLLERS[label][1] != "ideal":
            continue
        r = _law_run(label, seq, model=models.get(1, worst_case_model(m1.q_end)),
                     plant=payload_plant, gains=gains, inner_opts=inner_opts,
                     duration=seq.t_end + 0.2)
        per = [float(_max_counts(r, (r.t >= mv.t_start) & (r.t < mv.t_end + 0.2)).max())
               for mv in seq.moves]
        after = None
        if "bps_estimate" in r.signals:
            after = _margin_with_estimate(label, models.get(1, wc_ext), r.bps_estimate[-1],
                                          payload_plant, gains)
        repeats[label] = (per, after)
        repeat_rows.append([label, *[round(v) for v in per],
                            None if after is None else round(after, 1), str(r.status)])

    # --- cost per control step
    cost = {label: _step_cost_us(factory(label, nominal)()) for label in labels}

    # --- summary
    rows = []
    for label in labels:
        m7, mp = margins[label]["7%"], margins[label]["payload"]
        rep = repeats.get(label)
        rows.append([
            label, round(m7.worst, 1),
            None if m7.open_loop is None else round(float(m7.open_loop.min()), 1),
            round(mp.worst, 1),
            None if mp.open_loop is None else round(float(mp.open_loop.min()), 1),
            motion_err[label].get(1), max((v for v in motion_err[label].values()
                                           if v is not None), default=None),
            None if corner_worst[label] is None else round(corner_worst[label]),
            None if rep is None else f"{rep[0][0]:.0f} -> {rep[0][-1]:.0f}",
            round(cost[label], 1)])
    header = ["law", "CL margin 7% [dB]", "OL margin 7% [dB]", "CL margin payload [dB]",
              "OL margin payload [dB]", "motion 1 err [cnt]",
              f"motions {motions_used[0]}-{motions_used[-1]} worst err [cnt]",
              f"motion 1 worst of {len(corner_set)} corners [cnt]",
              "repeat err first -> last [cnt]", "cost/step [us]"]
    notes = _comparison_notes(labels, margins, motion_err, corner_worst, repeats, cost,
                              lssvm_info)
    notes.append(f"wall time {time.perf_counter() - t_all:.0f} s "
                 f"({'quick' if quick else 'full'} mode)")
    tables = [
        Study("controllers_motions", "Motions with the 7 % model: max error [counts], "
              "settling time [ms]", ["law", "motion", "S err", "E err", "W err", "S settle",
                                     "E settle", "W settle", "status"], motion_rows),
        Study("controllers_corners", f"Motion 1 over {len(corner_set)} corners of the 7 % "
              "error box: worst max error [counts]",
              ["law", "worst err", "corner", "status"], corner_rows),
        Study("controllers_repeats", f"Motion 1 out and back ({moves} moves), 7 % model, "
              f"{_PAYLOAD_KG} kg payload: max error per move [counts], CL margin with the "
              "final estimate [dB]",
              ["law"] + [f"move {k + 1}" for k in range(moves)] + ["CL margin after",
                                                                    "status"],
              repeat_rows),
    ]
    return Study("compare_controllers", "Inner laws at equal bandwidth (10 Hz): decoupling, "
                 "tracking, adaptation, cost", header, rows, notes,
                 extras={"tables": tables, "margins": margins, "lssvm": lssvm_info,
                         "cost_us": cost, "repeats": repeats, "quick": quick})


def _margin_with_estimate(label: str, model: ScaraParameters, a_hat, plant: ScaraParameters,
                          gains) -> float:
    """Closed-loop margin [dB] of an adaptive law started from the estimate ``a_hat``
    (linearised at rest the estimate is frozen), extended configuration."""
    inner = CONTROLLERS[label][0]
    return _inner_loop_margins(
        lambda: _make_inner_loop(inner, model, gains=gains, period=1e-3,
                                 initial_estimate=a_hat),
        _EXTENDED_Q, plant_params=plant, gains=gains).worst


def _comparison_notes(labels, margins, motion_err, corner_worst, repeats, cost,
                      lssvm_info) -> list[str]:
    """The report's qualitative conclusions and what the numbers say."""
    notes = [
        "Report (ch. 3.5, 8.1): computed torque is the practical choice (the others need "
        "states that are not measured: acceleration for adaptive computed torque, jerk and "
        "current for the motor-dynamics scheme); LS-SVM is promising but needs training data "
        "and study on real systems; ch. 8.2 recommends passivity-based control for its "
        "robustness to model error.",
        "Setting: PD outer loop (backward-difference velocity), 16-bit DAC, encoder "
        "quantisation, 5/24 ms delay, no flexible modes; every law at the same 10 Hz "
        "(Lambda = k_D = wd for the Slotine-Li laws).",
    ]
    def get(label, key):
        return margins[label][key].worst if label in margins else None

    ct, pa = "computed_torque", "passivity"
    if ct in labels and pa in labels:
        a, b = get(ct, "7%"), get(pa, "7%")
        notes.append(
            f"Robustness to model error (7 %, closed-loop margin): passivity {b:.1f} dB vs "
            f"computed torque {a:.1f} dB -- "
            + ("passivity is more robust, as ch. 8 expects." if b > a else
               "passivity is NOT more robust here, against ch. 8's expectation."))
        a, b = get(ct, "payload"), get(pa, "payload")
        notes.append(f"Payload 0.5 kg: passivity {b:.1f} dB vs computed torque {a:.1f} dB. "
                     "With a perfect model computed torque decouples the sampled loop "
                     "exactly; passivity's per-joint damping K_D couples it (about 32 dB).")
        ea, eb = motion_err[ct].get(1), motion_err[pa].get(1)
        if ea is not None and eb is not None:
            notes.append(f"Motion 1, 7 % model: max error passivity {eb} vs computed torque "
                         f"{ea} counts.")
        ca, cb = corner_worst.get(ct), corner_worst.get(pa)
        if ca is not None and cb is not None:
            notes.append(f"Worst corner for motion 1: passivity {cb:.0f} vs computed torque "
                         f"{ca:.0f} counts.")
    for label in ("adaptive_computed_torque", "adaptive_passivity"):
        if label in repeats:
            per, after = repeats[label]
            notes.append(f"{label}: max error {per[0]:.0f} counts on the first move, "
                         f"{per[-1]:.0f} on the last (7 % model + payload); closed-loop "
                         f"margin with its final estimate {after:.1f} dB.")
    if "lssvm" in labels and lssvm_info:
        notes.append(
            f"LS-SVM: {lssvm_info['n_samples']} training samples, fit "
            f"{lssvm_info['fit_time_s']:.1f} s, validation error "
            + "/".join(f"{100 * v:.1f}" for v in lssvm_info["validation_relative"])
            + f" % per joint; {cost['lssvm']:.0f} us per step. Its 7 % column is its learning "
            "error (no model), its payload column a robot it was not trained on.")
    if "motor_dynamics [dc_motor]" in labels and "computed_torque [dc_motor]" in labels:
        a = motion_err["computed_torque [dc_motor]"].get(1)
        b = motion_err["motor_dynamics [dc_motor]"].get(1)
        notes.append(f"DC motors (our assumed values, L/R = 3 ms): motion 1 max error with "
                     f"the motor-dynamics decoupler {b} vs computed torque through the static "
                     f"inverse {a} counts.")
    return notes
