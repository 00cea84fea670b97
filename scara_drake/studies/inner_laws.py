"""Ch. 3 and 8: every inner law side by side at equal bandwidth (:func:`compare_controllers`).

The laws of ``CONTROLLERS`` (computed torque, its adaptive form, passivity and adaptive
passivity, the LS-SVM, the motor-dynamics decoupler) on the same plant, hardware and outer
loop: App. G margins, Table 6.4-style motions, the model-error corners, repeated moves with a
payload, and the cost of a control step. :func:`compare_controllers` is a short sequence of
stages, each returning a small frozen dataclass.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..analysis.decoupling import corner_signs as _corner_signs
from ..analysis.inner_loops import inner_loop_margins as _inner_loop_margins
from ..analysis.uncertainty import worst_case_decoupling_signs, worst_case_model
from ..constants import APP_G_ERROR, COUNTS_PER_RAD, SERVO_PERIOD_S
from ..diagrams import ClosedLoop, build_closed_loop
from ..gains import FINAL_GAINS, REPORT_GAINS, OuterLoopGains
from ..parameters import REVOLUTE_JOINTS, ScaraParameters
from ..simulation import SimulationResult, simulate
from ..systems.actuators import DEFAULT_MOTOR as _DEFAULT_MOTOR
from ..systems.friction import JointFriction
from ..systems.inner_loops import make_inner_loop as _make_inner_loop
from ..systems.inner_loops import pair_refusal as _pair_refusal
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


@dataclasses.dataclass
class _ModelledLoop(ClosedLoop):
    """A closed loop whose decoupler gets the model ``model_bps`` in every new context."""

    model_bps: Any = None

    @classmethod
    def of(cls, loop: ClosedLoop) -> _ModelledLoop:
        return cls(**{f.name: getattr(loop, f.name) for f in dataclasses.fields(ClosedLoop)})

    def initialize(self, context) -> None:
        super().initialize(context)
        if self.model_bps is not None:
            _set_inner_loop_model(self.subsystem("decoupler"), context, self.model_bps)


def _max_counts(r: SimulationResult, keep=None) -> np.ndarray:
    e = np.abs(r.error if keep is None else r.error[keep])
    return e.max(axis=0) * COUNTS_PER_RAD if e.size else np.full(3, np.nan)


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


# --------------------------------------------------------- the stages of compare_controllers
@dataclass(frozen=True)
class ComparisonPlan:
    """What :func:`compare_controllers` runs: the laws (labels of ``CONTROLLERS``), the
    motions of Fig. 6.6, the number of model-error corners (of App. G's 512) and of
    repeated moves, the outer-loop gains, the mode and the seed."""

    labels: tuple[str, ...]
    motions: tuple[int, ...]
    corners: int
    moves: int
    gains: OuterLoopGains
    quick: bool
    seed: int

    def __post_init__(self) -> None:
        unknown = [x for x in self.labels if x not in CONTROLLERS]
        if unknown:
            raise ValueError(f"unknown law(s) {unknown}; choose from {list(CONTROLLERS)}")
        if not self.motions or not 1 <= self.corners <= 512 or self.moves < 2:
            raise ValueError(f"need motions (1-8), 1-512 corners and >= 2 moves, got "
                             f"{self.motions}, {self.corners}, {self.moves}")

    @classmethod
    def of(cls, quick: bool, gains: OuterLoopGains, laws: Sequence[str] | None, seed: int,
           motions: Sequence[int] | None, corners: int | None,
           moves: int | None) -> ComparisonPlan:
        """The plan of :func:`compare_controllers`'s arguments (None: the mode's choice)."""
        return cls(labels=tuple(CONTROLLERS) if laws is None else tuple(laws),
                   motions=tuple(motions) if motions is not None else
                   ((1, 7) if quick else tuple(range(1, 9))),
                   corners=int(corners) if corners is not None else (4 if quick else 512),
                   moves=int(moves) if moves is not None else (3 if quick else 6),
                   gains=gains, quick=quick, seed=seed)


@dataclass(frozen=True)
class Laws:
    """The laws as built for every stage: the gains, the options per inner law (the
    trained LS-SVM's model) and the LS-SVM's training figures (section 3.4)."""

    gains: OuterLoopGains
    options: dict[str, dict]
    lssvm_info: dict[str, Any]

    def factory(self, label: str, model: ScaraParameters) -> Callable[[], Any]:
        """A function building ``label``'s law (a fresh Drake system) with ``model``."""
        inner, _ = CONTROLLERS[label]
        return lambda: _make_inner_loop(inner, model, gains=self.gains, period=SERVO_PERIOD_S,
                                        **self.options.get(inner, {}))

    def motor(self, label: str) -> Any:
        """The DC motor of ``label``'s actuators (None: ideal torque sources)."""
        return _DEFAULT_MOTOR if CONTROLLERS[label][1] == "dc_motor" else None

    def run(self, label: str, m: Any, *, model: ScaraParameters,
            plant: ScaraParameters | None, duration: float | None = None
            ) -> SimulationResult:
        """``label``'s closed loop (PD outer loop, no flexible modes) on motion ``m``."""
        inner, act = CONTROLLERS[label]
        cl = build_closed_loop(outer_loop="pd", motion=m, gains=self.gains,
                               plant_params=plant, model_params=model, flexible=False,
                               inner_loop=inner, actuators=act,
                               inner_options=self.options.get(inner))
        return simulate(cl, duration)


def _train_laws(plan: ComparisonPlan) -> Laws:
    """Stage 1: the LS-SVM's data and fit (section 3.4) when it is compared; 1500 samples
    of random excitation of the nominal robot (800 and a smaller grid when quick)."""
    options: dict[str, dict] = {}
    info: dict[str, Any] = {}
    if any(CONTROLLERS[x][0] == "lssvm" for x in plan.labels):
        data = _excitation_data(ScaraParameters.nominal(),
                                n_samples=800 if plan.quick else 1500, seed=plan.seed + 1,
                                torque_noise_nm=0.01)
        grid = dict(sigmas=(13.0, 20.0), gammas=(1e7, 1e9)) if plan.quick else {}
        model_ls = _fit_lssvm(data, seed=plan.seed, **grid)
        options["lssvm"] = {"model": model_ls}
        info = {k: model_ls.info[k] for k in ("n_samples", "fit_time_s",
                                              "validation_relative")}
    return Laws(plan.gains, options, info)


def _payload_plant() -> ScaraParameters:
    """The robot with the 0.5 kg payload at R3 that the models do not know (App. G.2)."""
    nominal = ScaraParameters.nominal()
    return nominal.with_payload(_PAYLOAD_KG, nominal.R3)


@dataclass(frozen=True)
class Margins:
    """Stage 2: the App. G margins at 10 Hz, extended configuration, linearised: per law
    ``{"7%": ..., "payload": ...}`` (:class:`~scara_drake.analysis.InnerLoopMargins`),
    with ``model_7pc`` the 7 % worst-case model used there."""

    model_7pc: ScaraParameters
    by_law: dict[str, dict[str, Any]]


def _margins(plan: ComparisonPlan, laws: Laws) -> Margins:
    """Stage 2: closed and open loop with the 7 % worst-case model, and with the payload
    unknown to an otherwise exact model."""
    nominal = ScaraParameters.nominal()
    wc_ext = worst_case_model(_EXTENDED_Q)
    payload = _payload_plant()
    out: dict[str, dict[str, Any]] = {}
    for label in plan.labels:
        m7 = _inner_loop_margins(laws.factory(label, wc_ext), _EXTENDED_Q,
                                 plant_params=nominal, gains=plan.gains,
                                 motor=laws.motor(label))
        mp = _inner_loop_margins(laws.factory(label, nominal), _EXTENDED_Q,
                                 plant_params=payload, gains=plan.gains,
                                 motor=laws.motor(label))
        out[label] = {"7%": m7, "payload": mp}
    return Margins(wc_ext, out)


@dataclass(frozen=True)
class MotionRuns:
    """Stage 3: the motions in Table 6.4's form with the 7 % worst-case model at each
    motion's end (``models``): ``rows`` [law, motion, max error S/E/W [counts], settling
    S/E/W [ms], status] and ``max_error[law][motion]`` the worst joint's (None: failed)."""

    rows: list[list[Any]]
    max_error: dict[str, dict[int, int | None]]
    models: dict[int, ScaraParameters]


def _motion_runs(plan: ComparisonPlan, laws: Laws) -> MotionRuns:
    """Stage 3: every law on every motion of the plan."""
    rows, max_error = [], {x: {} for x in plan.labels}
    models = {n: worst_case_model(motion(n).q_end) for n in plan.motions}
    for label in plan.labels:
        for n in plan.motions:
            r = laws.run(label, motion(n), model=models[n], plant=None)
            met = r.metrics()
            err = [round(met[j]["max_error_counts"]) for j in REVOLUTE_JOINTS]
            st = [None if met[j]["settling_time_s"] is None
                  else round(1000 * met[j]["settling_time_s"]) for j in REVOLUTE_JOINTS]
            max_error[label][n] = max(err) if r.status.completed else None
            rows.append([label, n, *err, *st, str(r.status)])
    return MotionRuns(rows, max_error, models)


@dataclass(frozen=True)
class CornerRuns:
    """Stage 4: motion 1 over the model-error corners: ``rows`` [law, worst max error
    [counts], corner index, status], ``worst[law]`` [counts] (None: no model, the LS-SVM)
    and ``n`` the corners simulated."""

    rows: list[list[Any]]
    worst: dict[str, float | None]
    n: int


def _corner_set(plan: ComparisonPlan) -> list[np.ndarray]:
    """All 512 corners, or App. G's worst at motion 1's end and ``corners - 1`` drawn."""
    signs = _corner_signs()
    if plan.corners >= len(signs):
        return list(signs)
    wc_signs = worst_case_decoupling_signs(motion(1).q_end)
    pick = np.random.default_rng(plan.seed).choice(len(signs), plan.corners - 1,
                                                   replace=False)
    return [wc_signs] + [signs[k] for k in pick]


def _worst_corner(label: str, laws: Laws, corner_set: list[np.ndarray]
                  ) -> tuple[float, int | None, Any]:
    """(worst max error [counts], its corner, its status) of ``label`` on motion 1."""
    inner, act = CONTROLLERS[label]
    nominal, m1 = ScaraParameters.nominal(), motion(1)
    # Python laws: one built loop, the corner's model set in each run's context
    # (Python systems in pydrake diagrams are never freed, Drake #22515)
    base = None if inner == "computed_torque" else _ModelledLoop.of(build_closed_loop(
        outer_loop="pd", motion=m1, gains=laws.gains, model_params=nominal, flexible=False,
        inner_loop=inner, actuators=act))
    worst = (-1.0, None, None)
    for k, s in enumerate(corner_set):
        corner_model = nominal.perturbed(APP_G_ERROR, s)
        if base is None:
            r = laws.run(label, m1, model=corner_model, plant=None)
        else:
            r = simulate(dataclasses.replace(base, model_bps=corner_model.bps()))
        e = float(_max_counts(r).max()) if r.status.completed else math.inf
        if e > worst[0]:
            worst = (e, k, r.status)
    return worst


def _corner_runs(plan: ComparisonPlan, laws: Laws) -> CornerRuns:
    """Stage 4: every law with a model on motion 1 at each corner of the plan."""
    corner_set = _corner_set(plan)
    rows, worst = [], {}
    for label in plan.labels:
        if CONTROLLERS[label][0] == "lssvm":
            worst[label] = None
            rows.append([label, None, None, "no model: the corners do not apply"])
            continue
        e, k, status = _worst_corner(label, laws, corner_set)
        worst[label] = e
        rows.append([label, round(e) if math.isfinite(e) else None, k, str(status)])
    return CornerRuns(rows, worst, len(corner_set))


@dataclass(frozen=True)
class RepeatedMoves:
    """Stage 5: motion 1 out and back with the 7 % model and the payload: ``rows`` [law,
    max error per move [counts], CL margin with the final estimate [dB], status] and
    ``by_law[law] = (per-move errors, margin after or None)``."""

    rows: list[list[Any]]
    by_law: dict[str, tuple[list[float], float | None]]


#: The laws repeated moves compare: the adaptive ones and their fixed counterparts.
_REPEATED_LAWS = ("computed_torque", "adaptive_computed_torque", "passivity",
                  "adaptive_passivity")


def _repeated_moves(plan: ComparisonPlan, laws: Laws, motions: MotionRuns,
                    margins: Margins) -> RepeatedMoves:
    """Stage 5: the adaptive laws and their fixed counterparts (ideal actuators)."""
    m1 = motion(1)
    back = dataclasses.replace(m1, q_start=m1.q_end, q_end=m1.q_start)
    seq = _MoveSequence([m1 if k % 2 == 0 else back for k in range(plan.moves)], dwell=0.2)
    model = motions.models[1] if 1 in motions.models else worst_case_model(m1.q_end)
    payload = _payload_plant()
    rows, by_law = [], {}
    for label in plan.labels:
        if CONTROLLERS[label][0] not in _REPEATED_LAWS or CONTROLLERS[label][1] != "ideal":
            continue
        r = laws.run(label, seq, model=model, plant=payload, duration=seq.t_end + 0.2)
        per = [float(_max_counts(r, (r.t >= mv.t_start) & (r.t < mv.t_end + 0.2)).max())
               for mv in seq.moves]
        after = None
        if "bps_estimate" in r.signals:
            after = _margin_with_estimate(label, motions.models.get(1, margins.model_7pc),
                                          r.bps_estimate[-1], payload, plan.gains)
        by_law[label] = (per, after)
        rows.append([label, *[round(v) for v in per],
                     None if after is None else round(after, 1), str(r.status)])
    return RepeatedMoves(rows, by_law)


#: The decoupled outer loops every law is paired with (Table I gains each).
PAIR_OUTER_LOOPS = ("pd", "pd_lowpass", "observer_corrector")


@dataclass(frozen=True)
class PairRuns:
    """Stage 5b: every law with every decoupled outer loop (Table I's gains of each) on
    motion 1 with the 7 % model: ``rows`` [law, outer loop, max error S/E/W [counts],
    status, or the refusal's reason] and ``refused`` [(law, outer loop, reason)]."""

    rows: list[list[Any]]
    refused: list[tuple[str, str, str]]


def _pair_runs(plan: ComparisonPlan, laws: Laws, motions: MotionRuns) -> PairRuns:
    """Stage 5b: each pair built as ``build_closed_loop`` builds it (its law options, the
    observer on the law's model acceleration), or refused naming the reason."""
    m1 = motion(1)
    model = motions.models.get(1) or worst_case_model(m1.q_end)
    rows, refused = [], []
    for label in plan.labels:
        inner, act = CONTROLLERS[label]
        for outer in PAIR_OUTER_LOOPS:
            reason = _pair_refusal(inner, outer, laws.options.get(inner))
            if reason is not None:
                refused.append((label, outer, reason))
                rows.append([label, outer, None, None, None, f"refused: {reason}"])
                continue
            r = simulate(build_closed_loop(
                outer_loop=outer, motion=m1, gains=REPORT_GAINS[outer], model_params=model,
                inner_loop=inner, actuators=act, inner_options=laws.options.get(inner)))
            rows.append([label, outer, *[round(v) for v in _max_counts(r)], str(r.status)])
    return PairRuns(rows, refused)


@dataclass(frozen=True)
class StepCost:
    """Stage 6: the mean wall time [us] of one control step per law (nominal model)."""

    us: dict[str, float]


def _step_costs(plan: ComparisonPlan, laws: Laws) -> StepCost:
    """Stage 6: :func:`_step_cost_us` of every law."""
    return StepCost({label: _step_cost_us(laws.factory(label, ScaraParameters.nominal())())
                     for label in plan.labels})


def _summary(plan: ComparisonPlan, margins: Margins, motions: MotionRuns,
             corners: CornerRuns, repeats: RepeatedMoves
             ) -> tuple[list[str], list[list[Any]]]:
    """The summary table (header, one row per law) of every stage but the cost: its
    wall-clock figures differ from run to run, so they have their own table
    (:func:`_timings_table`) and every other table is the same for the same inputs."""
    rows = []
    for label in plan.labels:
        m7, mp = margins.by_law[label]["7%"], margins.by_law[label]["payload"]
        rep = repeats.by_law.get(label)
        err = motions.max_error[label]
        worst = corners.worst[label]
        rows.append([
            label, round(m7.worst, 1),
            None if m7.open_loop is None else round(float(m7.open_loop.min()), 1),
            round(mp.worst, 1),
            None if mp.open_loop is None else round(float(mp.open_loop.min()), 1),
            err.get(1), max((v for v in err.values() if v is not None), default=None),
            None if worst is None else round(worst),
            None if rep is None else f"{rep[0][0]:.0f} -> {rep[0][-1]:.0f}"])
    header = ["law", "CL margin 7% [dB]", "OL margin 7% [dB]", "CL margin payload [dB]",
              "OL margin payload [dB]", "motion 1 err [cnt]",
              f"motions {plan.motions[0]}-{plan.motions[-1]} worst err [cnt]",
              f"motion 1 worst of {corners.n} corners [cnt]",
              "repeat err first -> last [cnt]"]
    return header, rows


def _detail_tables(plan: ComparisonPlan, motions: MotionRuns, corners: CornerRuns,
                   repeats: RepeatedMoves, pairs: PairRuns | None = None) -> list[Study]:
    """The detailed tables behind the summary: motions, corners, repeated moves."""
    return [
        Study("controllers_motions", "Motions with the 7 % model: max error [counts], "
              "settling time [ms]", ["law", "motion", "S err", "E err", "W err", "S settle",
                                     "E settle", "W settle", "status"], motions.rows),
        Study("controllers_corners", f"Motion 1 over {corners.n} corners of the 7 % "
              "error box: worst max error [counts]",
              ["law", "worst err", "corner", "status"], corners.rows),
        Study("controllers_repeats", f"Motion 1 out and back ({plan.moves} moves), 7 % model, "
              f"{_PAYLOAD_KG} kg payload: max error per move [counts], CL margin with the "
              "final estimate [dB]",
              ["law"] + [f"move {k + 1}" for k in range(plan.moves)] + ["CL margin after",
                                                                         "status"],
              repeats.rows),
    ] + ([] if pairs is None else [_pairs_table(pairs)])


def _timings_table(cost: StepCost) -> Study:
    """Stage 6 as its own table ``controllers_timings``: wall-clock microseconds, which
    differ from run to run and machine to machine (the other tables reproduce bit for bit)."""
    return Study("controllers_timings", "Cost of one control step: mean wall time [us] "
                 "(this machine, this run)", ["law", "cost/step [us]"],
                 [[label, round(us, 1)] for label, us in cost.us.items()],
                 ["Timings only: every other table of the comparison is the same in every "
                  "run with the same inputs."])


def _pairs_table(pairs: PairRuns) -> Study:
    """The pairs of stage 5b as a table, with which pairs were refused and why."""
    refused = ("refused: " + "; ".join(f"{law} + {outer}: {why}"
                                       for law, outer, why in pairs.refused)
               if pairs.refused else
               "refused: none here (the one refusal in principle is an LS-SVM without "
               "training data, which this study trains; systems.inner_loops.pair_refusal)")
    return Study("controllers_pairs", "Every law with every outer loop (Table I gains), "
                 "motion 1, 7 % model: max error [counts]",
                 ["law", "outer loop", "S err", "E err", "W err", "status"], pairs.rows,
                 [refused, "The passivity laws drive the observer with their model "
                  "acceleration (qdd_model); with PD + lowpass they damp with K_D = M(q) "
                  "diag(k_D) and the adaptive laws adapt on the raw velocity "
                  "(docs/controllers.md, 'Inner laws and outer loops')."])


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
    * every law with every decoupled outer loop (pd, pd_lowpass, observer_corrector with
      Table I's gains) on motion 1 with the 7 % model, or the reason it is refused
      (table ``controllers_pairs``);
    * the computation cost per control step [us].

    The LS-SVM is trained on random-excitation data of the robot (1500 samples, 800 in
    ``quick``; 0.01 N m torque noise) before anything else; it has no model, so the model
    corners do not apply to it. Returns a Study whose rows summarise every law;
    ``extras`` holds the detailed tables (``tables``: motions, corners, repeats, pairs and
    ``controllers_timings``, the cost per step: the one table of wall-clock figures, so
    that the summary and the others are the same in every run) and the LS-SVM's training
    figures. ``motions``, ``corners`` (>= 1) and ``moves``
    (>= 2) override the mode's choices.

    The stages, each returning a frozen dataclass: :class:`ComparisonPlan` (the arguments
    checked), :class:`Laws` (the LS-SVM trained), :class:`Margins`, :class:`MotionRuns`,
    :class:`CornerRuns`, :class:`RepeatedMoves`, :class:`StepCost`; then the summary, the
    notes and the detailed tables.
    """
    plan = ComparisonPlan.of(quick, gains, laws, seed, motions, corners, moves)
    t_all = time.perf_counter()
    built = _train_laws(plan)
    margins = _margins(plan, built)
    runs = _motion_runs(plan, built)
    worst = _corner_runs(plan, built)
    repeats = _repeated_moves(plan, built, runs, margins)
    pairs = _pair_runs(plan, built, runs)
    cost = _step_costs(plan, built)
    header, rows = _summary(plan, margins, runs, worst, repeats)
    notes = _comparison_notes(list(plan.labels), margins.by_law, runs.max_error, worst.worst,
                              repeats.by_law, cost.us, built.lssvm_info)
    notes.append(f"wall time {time.perf_counter() - t_all:.0f} s "
                 f"({'quick' if quick else 'full'} mode)")
    return Study("compare_controllers", "Inner laws at equal bandwidth (10 Hz): decoupling, "
                 "tracking, adaptation, cost", header, rows, notes,
                 extras={"tables": _detail_tables(plan, runs, worst, repeats, pairs)
                         + [_timings_table(cost)],
                         "pairs": pairs,
                         "margins": margins.by_law, "lssvm": built.lssvm_info,
                         "cost_us": cost.us, "repeats": repeats.by_law, "quick": quick})


def _margin_with_estimate(label: str, model: ScaraParameters, a_hat, plant: ScaraParameters,
                          gains) -> float:
    """Closed-loop margin [dB] of an adaptive law started from the estimate ``a_hat``
    (linearised at rest the estimate is frozen), extended configuration."""
    inner = CONTROLLERS[label][0]
    return _inner_loop_margins(
        lambda: _make_inner_loop(inner, model, gains=gains, period=SERVO_PERIOD_S,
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


#: Assumed joint friction of the arm for :func:`friction_compensation_study` (the report
#: gives none for the arm; of the order of a direct drive's bearing friction).
ARM_FRICTION = JointFriction(fc=(1.5, 0.7, 0.2), fv=(1.0, 0.5, 0.1))


def friction_compensation_study(motions: Sequence[int] = (1, 7), *,
                                friction: JointFriction = ARM_FRICTION,
                                flexible: Any = True) -> Study:
    """Section 8.2's friction compensation in the decoupler on Table 6.4's settling.

    Table 6.4's loop (Table 6.1's final PD with lowpass and static integrator, the 7 %
    worst-case model at each motion's end) with ``friction`` in the plant: none,
    uncompensated, and compensated by the decoupler with the exact model on the reference
    velocity. Rows: [motion, case, max error S/E/W [counts], settling S/E/W [ms], status].
    """
    rows: list[list[Any]] = []
    cases = (("no friction", {}), ("friction", {"joint_friction": friction}),
             ("friction, compensated", {"joint_friction": friction,
                                        "decoupler_friction": friction}))
    for n in motions:
        m = motion(n)
        model = worst_case_model(m.q_end)
        for case, kw in cases:
            r = simulate(build_closed_loop(outer_loop="pd", motion=m, gains=FINAL_GAINS,
                                           model_params=model, flexible=flexible, **kw))
            met = r.metrics()
            st = [None if met[j]["settling_time_s"] is None
                  else round(1000 * met[j]["settling_time_s"]) for j in REVOLUTE_JOINTS]
            rows.append([n, case, *[round(v) for v in _max_counts(r)], *st, str(r.status)])
    return Study("friction_compensation", "Friction compensation in the decoupler "
                 "(section 8.2): Table 6.4's errors [counts] and settling [ms]",
                 ["motion", "case", "S err", "E err", "W err", "S settle", "E settle",
                  "W settle", "status"], rows,
                 [f"Joint friction fc = {list(friction.fc)} N m, fv = {list(friction.fv)} "
                  "N m s/rad (assumed: the report gives none for the arm), regularised sign "
                  f"within {friction.velocity_tolerance} rad/s; compensated on the reference "
                  "velocity (a measured velocity's sign chatters at rest)."])
