"""Batched fast path of the sampled-data loop: many decoupler models simulated together.

:func:`simulate_corners` runs the loop of ``build_closed_loop(..., fused=True)`` (Fig. 4.1
with the hardware of Fig. 5.2) for many decoupler models at once -- App. G's sign corners
of the model error -- stepping one numpy model with the corners on the leading axis. The
sampled-data loop is the same discrete controller for every corner; only the decoupler's
model differs. Per corner it returns what :func:`scara_drake.simulate` reports: the max
tracking error per joint over the record and how the run ended (status reason, joint,
time). The Drake diagram stays the reference: this is a tested fast path of it, built from
the same pieces, not a second model:

* outer loop: the fused outer loop's ``LinearSystem`` matrices
  (:func:`scara_drake.diagrams.fused_outer_loop`), its rest state
  (``FusedOuterLoop.rest_state`` of the quantised start angle, as
  ``ClosedLoop.initialize``);
* decoupler (eq. 3.1): tau = M_hat(q) u + h_hat(q, qd) = Y(q, qd, u) a_hat with the
  regressor of :mod:`scara_drake.dynamics` (eq. 2.3) and each corner's base parameter set;
* DAC (eq. 2.8), encoder quantiser (section 2.1): the same floating-point operations as
  the Drake blocks (``WrapToSystem``'s x - r floor((x - low) / r), the saturation, the
  1 / Ktau2dac gain), so counts and encoder readings round the same way;
* ZOH and computation delay (App. M): the torque computed from the sample at nT acts from
  nT on; the sample is the plant state and acceleration at nT read Tc earlier
  (q - Tc v + Tc^2/2 a, with the acceleration under the torque held since (n-1)T, as
  ``systems.hardware.make_delay``) plus the flexible deflection of
  ``systems.flexible.make_flexible`` (its discrete matrices, read Tc before actuation);
* plant: the rigid arm M(q) qdd + h(q, qd) = tau of :mod:`scara_drake.dynamics` (the SDF
  plant's dynamics: no damping, no friction, the vertical axis clamped) integrated as
  ``simulate``'s default integrator does: Drake's RK2 (explicit trapezoid, Heun) with the
  fixed step of ``simulation.plant_step_s`` (one step per servo period up to 1 ms, else the
  period split into equal steps of at most 1 ms), x_a = x0 + h f0,
  x1 = x_a + (h/2 f_a - h/2 f0);
* references: the planner's own ``TrajectorySource`` at the sample instants k T (the
  outer loop's inputs) and ``motion.evaluate`` (the error), as ``simulate``;
* safety stops: ``simulate`` checks after every chunk of ``check_interval_s``; the first
  sample beyond the error bound or at a stopper ends the record there (same reason,
  joint, time), and so does a limit cycle at the DAC's limits
  (:mod:`scara_drake.limit_cycle`, fed every sample's DAC counts, the last sample's too;
  a bound and a limit cycle at the same sample: the bound, as ``simulate``). A corner
  whose state turns non-finite before its stop is decided is rerun on the Drake diagram
  (``via_drake``): divergence is Drake's to report.

Where the two differ, and by how much (measured, tests/test_batched.py and
scripts/bench_time_domain_worst_case.py): the matrix products, the inverse dynamics
(Drake: the articulated-body algorithm and ``InverseDynamics`` on the model plant; here
eqs. C.2/C.3, the regressor and a 3 x 3 cofactor solve) round differently, a few 1e-16
relative per step. Without encoder and DAC rounding the trajectories agree to 1.3e-14 rad
over motion 1 plus 1 s. With them, such a difference could flip an encoder or a DAC count
only where a value lies within about 1e-16 of a rounding boundary (after a flip the runs
would differ by that count's transient); none did: on the 8 test corners of motions 1 and
7 (two of them stopped at a 0.03 rad bound) and the benchmark's 8 + 12 checked corners of
motions 1 and 7, the encoder readings, the max errors per joint, statuses, joints and stop
times are bit-identical to Drake's (the tests allow one count). Cost: the 512 corners take
about 12 single Drake simulations of the motion on motion 1 (10.5 s against 0.86 s on the
loaded two-core machine) and 14.5 on motion 7 (21 corners stopped at the 0.05 rad bound),
250 MiB peak; a corner alone is no faster than Drake (numpy's per-call
overhead), so the path pays from a few corners on.

Not modelled (:data:`UNMODELLED_OPTIONS` must keep their defaults, else a ValueError
names them and the caller falls back to the Drake diagram): the reference-state or
inertia-only decoupler, the ``bps`` back end, the controlled vertical axis, a disturbance
torque, another integrator, outer loops with a static integrator (ki > 0) and the
decentralised loop; a Drake failure in the last partial period after the final sample.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass, fields
from typing import Any

import numpy as np

from . import dynamics
from .constants import DAC_MAX_COUNTS, DAC_MIN_COUNTS
from .diagrams import ClosedLoopOptions, build_closed_loop, fused_outer_loop, resolve_gains
from .limit_cycle import DacLimitCycle, reference_phase
from .outer_loops import check_gains_stable, needed_states
from .parameters import REVOLUTE_JOINTS, ScaraParameters
from .progress import ProgressLike, make_progress
from .simulation import LONG_RUN_S, MAX_DURATION_S, advance_times, plant_step_s, simulate
from .systems.flexible import FlexibleModel, default_flexible_model, make_flexible
from .systems.planner import make_reference_source
from .trajectory import check_servo_grid, motion_end, resolve_motion
from .validators import is_real_scalar

__all__ = ["BATCHED_OUTER_LOOPS", "UNMODELLED_OPTIONS", "CornerRuns", "simulate_corners",
           "unsupported"]

#: The structures the batched path models (decoupled, fused, without static integrator).
BATCHED_OUTER_LOOPS = ("pd", "pd_lowpass", "observer_corrector")
#: ClosedLoopOptions the batched path does not model: they must keep their defaults.
UNMODELLED_OPTIONS = ("decoupler_state", "inertia_only", "decoupler_backend", "vertical",
                      "log")
_DEFAULTS = {f.name: f.default for f in fields(ClosedLoopOptions)}


@dataclass(frozen=True, eq=False)
class CornerRuns:
    """Per corner (one row each, in the order given): what :func:`scara_drake.simulate`
    reports for that corner's own run.

    ``max_error_rad`` (n, 3): max |q_ref - q| per joint over the record (cut at a safety
    stop, as ``simulate`` cuts it); ``reason``: "completed", "error_bound", "joint_limit"
    or "diverged" (a non-finite state, or a limit cycle at the DAC's limits:
    :mod:`scara_drake.limit_cycle`); ``joint`` / ``time``: the stop's joint and time (None
    when completed);
    ``via_drake`` (n,): the corners rerun on the Drake diagram (a non-finite state before
    the stop was decided). ``q_true`` / ``q`` (n, samples, 3): the rigid angle and the
    encoder reading at every sample when asked for (``record=True``; NaN after a corner's
    record ends), else None.
    """

    max_error_rad: np.ndarray
    reason: tuple[str, ...]
    joint: tuple[str | None, ...]
    time: tuple[float | None, ...]
    via_drake: np.ndarray
    wall_time_s: float = 0.0
    t: np.ndarray | None = None
    q_true: np.ndarray | None = None
    q: np.ndarray | None = None

    def __post_init__(self) -> None:
        n = len(self.reason)
        if np.shape(self.max_error_rad) != (n, 3) or len(self.joint) != n \
                or len(self.time) != n or np.shape(self.via_drake) != (n,):
            raise ValueError(f"CornerRuns: max_error_rad must be ({n}, 3) and joint, time, "
                             f"via_drake have {n} entries (one per corner)")

    def __len__(self) -> int:
        return len(self.reason)

    def run(self, k: int) -> tuple[np.ndarray, str, str | None, float | None]:
        """Corner ``k`` as (max |e| per joint [rad], status reason, joint, time)."""
        return self.max_error_rad[k].copy(), self.reason[k], self.joint[k], self.time[k]


# ------------------------------------------------------------------------------ set-up
class _Product:
    """y = M x for the corners' columns of x, over M's nonzero columns only, with
    ``np.einsum`` (its own loops, no BLAS): each corner's result is the same bit for bit
    whatever the batch around it (BLAS kernels round differently with the batch's size;
    tests/test_batched.py checks the batch independence)."""

    def __init__(self, matrix: np.ndarray):
        m = np.asarray(matrix, dtype=float)
        self.rows = m.shape[0]
        keep = np.nonzero(np.any(m != 0.0, axis=0))[0]
        self.cols = None if keep.size == m.shape[1] else keep
        self.matrix = np.ascontiguousarray(m[:, keep])

    def __call__(self, x: np.ndarray) -> np.ndarray:
        """M @ x for x (columns, corners)."""
        if self.matrix.shape[1] == 0:
            return np.zeros((self.rows, x.shape[1]))
        if self.cols is not None:
            x = x[self.cols]
        return np.einsum("ij,jk->ik", self.matrix, x)


@dataclass
class _Setup:
    """What every corner shares: the discrete controller, the hardware, the plant, the
    sample instants and the references there."""

    times: np.ndarray           # (N + 1,) the sample instants k T (Drake's event times)
    chunk_last: np.ndarray      # index of the last sample of each safety-check chunk
    ref_inputs: np.ndarray      # (N + 1, 9) the planner's output at the samples
    q_ref: np.ndarray           # (N + 1, 3) motion.evaluate at the samples (the error)
    phase: np.ndarray           # (N + 1,) the reference's acceleration phase (limit_cycle)
    ref_cols: tuple[int, ...]   # the fused inputs' rows in [q_meas; reference]
    out: _Product               # [C; D] rows command, q_fb, qd_fb
    upd: _Product               # [A, B]
    xc0: np.ndarray
    flex_out: _Product          # [Cf, Df]
    flex_upd: _Product          # [Af, Bf]
    nf: int
    a_plant: np.ndarray
    q0: np.ndarray
    opts: ClosedLoopOptions
    q_limit: float
    kc: np.ndarray
    inv_ka: np.ndarray
    plant_step: float = 0.0     # simulate's fixed RK2 step (plant_step_s of the period)


def unsupported(outer_loop: str = "observer_corrector", gains: Any = None,
                **options: Any) -> list[str]:
    """What of a loop the batched path does not model (empty: :func:`simulate_corners`
    runs it), e.g. ``["inertia_only=True"]``, so that a caller can fall back to the Drake
    diagram before starting. Bad values (unknown options, wrong types) are not listed:
    :func:`simulate_corners` raises on them as ``build_closed_loop`` does."""
    if outer_loop not in BATCHED_OUTER_LOOPS:
        return [f"outer_loop={outer_loop!r}"]
    out = [f"{n}={options[n]!r}" for n in UNMODELLED_OPTIONS
           if n in options and options[n] != _DEFAULTS[n]]
    try:
        g = resolve_gains(outer_loop, gains)
    except ValueError:
        return out
    if np.any(np.asarray(g.ki) > 0):
        out.append(f"gains.ki={tuple(g.ki)!r} (the static integrator)")
    return out


def _check_options(options: dict[str, Any]) -> ClosedLoopOptions:
    unknown = sorted(set(options) - set(_DEFAULTS))
    if unknown:
        raise ValueError(f"unknown closed-loop option(s) {unknown}; valid: {sorted(_DEFAULTS)}")
    opts = ClosedLoopOptions(**options)
    off = [f"{n}={getattr(opts, n)!r}" for n in UNMODELLED_OPTIONS
           if getattr(opts, n) != _DEFAULTS[n]]
    if off:
        raise ValueError(f"the batched path does not model {', '.join(off)} (non-default "
                         f"{[n.split('=')[0] for n in off]}); simulate these on the Drake "
                         "diagram (simulate(build_closed_loop(...)))")
    return opts


def _chunks(times: np.ndarray, ends: list[float]) -> np.ndarray:
    """The last sample of each chunk ``simulate`` checks (its AdvanceTo times ``ends``)."""
    return np.searchsorted(times, np.array(ends), side="right") - 1


def _references(motion: Any, times: np.ndarray, period: float
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    src = make_reference_source(motion, sample_period=period)
    ctx = src.CreateDefaultContext()
    port = src.get_output_port(0)
    ref = np.empty((times.size, 9))
    for k, t in enumerate(times.tolist()):
        ctx.SetTime(t)
        ref[k] = port.Eval(ctx)
    q, _, qdd = motion.evaluate(times)
    q_ref = np.asarray(q, dtype=float).reshape(times.size, 3)
    return ref, q_ref, reference_phase(np.asarray(qdd, dtype=float).reshape(times.size, 3))


def _flexible(opts: ClosedLoopOptions, plant: ScaraParameters):
    fmodel = None
    if opts.flexible:
        fmodel = opts.flexible if isinstance(opts.flexible, FlexibleModel) \
            else default_flexible_model(plant)
    if fmodel is None or fmodel.is_empty:
        return np.zeros((3, 1)), np.zeros((3, 3)), np.zeros((1, 1)), np.zeros((1, 3))
    sys = make_flexible(fmodel, opts.period, delay_s=opts.delay_s)
    return sys.C(), sys.D(), sys.A(), sys.B()


def _setup(motion: Any, outer_loop: str, gains: Any, plant: ScaraParameters,
           duration: float, check: float, opts: ClosedLoopOptions) -> _Setup:
    T = opts.period
    gains = resolve_gains(outer_loop, gains)
    if np.any(np.asarray(gains.ki) > 0):
        raise ValueError("the batched path does not model the static integrator (gains.ki > "
                         "0); simulate it on the Drake diagram")
    check_gains_stable(outer_loop, gains, period=T, delay_s=opts.delay_s)  # as the builder
    fused = fused_outer_loop(outer_loop, gains, period=T)
    names = {"q": 0, "q_ref": 3, "qd_ref": 6, "qdd_ref": 9}
    if any(n not in names for n in fused.inputs):
        raise ValueError(f"the batched path models the outer-loop inputs {sorted(names)}, got "
                         f"{fused.inputs}")
    cols = tuple(names[n] + i for n in fused.inputs for i in range(3))
    m = fused.model
    n_times = int(math.floor(duration / T)) + 2
    times = np.arange(n_times, dtype=float) * T
    ends = advance_times(duration, check, T)     # the samples simulate's record holds
    times = times[times <= ends[-1]]
    ref, q_ref, phase = _references(motion, times, T)
    q0 = np.asarray(motion.evaluate(0.0)[0], dtype=float).reshape(3)
    step = 2 * math.pi / opts.encoder_counts_per_rev
    q_meas0 = np.floor(q0 / step + 0.5) * step if opts.quantize else q0
    Cf, Df, Af, Bf = _flexible(opts, plant)
    kc = np.asarray(opts.ktau2dac_controller, dtype=float)
    ka = kc if opts.ktau2dac_amplifier is None else np.asarray(opts.ktau2dac_amplifier,
                                                               dtype=float)
    keep = needed_states(m.A, m.C[:9])
    A, B, C = m.A[np.ix_(keep, keep)], m.B[keep], m.C[:9][:, keep]
    return _Setup(times=times, chunk_last=_chunks(times, ends), ref_inputs=ref,
                  q_ref=q_ref, phase=phase, ref_cols=cols, out=_Product(np.hstack([C, m.D[:9]])),
                  upd=_Product(np.hstack([A, B])), xc0=fused.rest_state(q_meas0)[keep],
                  flex_out=_Product(np.hstack([Cf, Df])),
                  flex_upd=_Product(np.hstack([Af, Bf])), nf=Af.shape[0],
                  a_plant=plant.bps(), q0=q0, opts=opts, q_limit=plant.q_limit, kc=kc[:, None],
                  inv_ka=(1.0 / ka)[:, None], plant_step=plant_step_s(T))


# ------------------------------------------------------------------------ the loop maths
def _finite(*arrays: np.ndarray) -> np.ndarray:
    """Per corner (the last axis): every entry of every array finite."""
    ok = np.ones(arrays[0].shape[-1], dtype=bool)
    for a in arrays:
        ok &= np.all(np.isfinite(a), axis=0)
    return ok


def _guarded(fn, *rows: np.ndarray):
    """``fn`` of joint-major (3, K) arrays handed to :mod:`scara_drake.dynamics` as (K, 3)
    views; a non-finite corner (which :mod:`dynamics` refuses) is evaluated at zero and
    named in the second return value (the caller hands it to Drake), else None."""
    try:
        return fn(*(r.T for r in rows)), None
    except ValueError:
        bad = ~_finite(*rows)
        return fn(*(np.where(bad, 0.0, r).T for r in rows)), bad


def _plant(q: np.ndarray, v: np.ndarray, a: np.ndarray):
    """Cofactors and determinant of M(q) (M^-1 r = cof r / det) and the bias h(q, v) (3, K)
    of the plant (eqs. C.2, C.3), and the non-finite corners (or None)."""
    (M, h), bad = _guarded(lambda qq, vv: (dynamics.mass_matrix(qq, a),
                                           dynamics.bias(qq, vv, a)), q, v)
    m00, m01, m02 = M[:, 0, 0], M[:, 0, 1], M[:, 0, 2]
    m11, m12, m22 = M[:, 1, 1], M[:, 1, 2], M[:, 2, 2]
    c00 = m11 * m22 - m12 * m12
    c01 = m02 * m12 - m01 * m22
    c02 = m01 * m12 - m02 * m11
    c11 = m00 * m22 - m02 * m02
    c12 = m01 * m02 - m00 * m12
    c22 = m00 * m11 - m01 * m01
    det = m00 * c00 + m01 * c01 + m02 * c02
    return (c00, c01, c02, c11, c12, c22, det), h.T, bad


def _solve(cof, r: np.ndarray) -> np.ndarray:
    """M^-1 r for joint-major r (3, K)."""
    c00, c01, c02, c11, c12, c22, det = cof
    r0, r1, r2 = r
    return np.stack([(c00 * r0 + c01 * r1 + c02 * r2) / det,
                     (c01 * r0 + c11 * r1 + c12 * r2) / det,
                     (c02 * r0 + c12 * r1 + c22 * r2) / det])


def _round(x: np.ndarray, low: float, high: float) -> np.ndarray:
    """x - wrap_to(x, low, high), the rounding of ``systems.hardware`` (WrapToSystem)."""
    rng = high - low
    return x - (x - rng * np.floor((x - low) / rng))


def _decouple(ahat: np.ndarray, q: np.ndarray, qd: np.ndarray, u: np.ndarray):
    """tau = Y(q, qd, u) a_hat (eqs. 2.3, 3.1) per corner, joint-major (3, K); ahat (6, K)."""
    Y, bad = _guarded(dynamics.regressor, q, qd, u)
    Y = Y.transpose(1, 2, 0)                         # (3, 6, K)
    tau = Y[:, 0] * ahat[0]
    for k in range(1, 6):
        tau += Y[:, k] * ahat[k]
    return tau, bad


def _dac(s: _Setup, tau_cmd: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """eq. 2.8 as ``systems.hardware.make_dac``: counts = sat(round(Kc tau)), tau = counts
    / Ka (joint-major); returns (tau, counts)."""
    counts = tau_cmd * s.kc
    if s.opts.dac:
        counts = np.clip(_round(counts, -0.5, 0.5), float(DAC_MIN_COUNTS),
                         float(DAC_MAX_COUNTS))
    return counts * s.inv_ka, counts


#: The per-corner records of :class:`_State` (the last axis is the corner).
_FIELDS = ("idx", "ahat", "q", "v", "z", "xf", "xc", "emax", "stop", "kind", "joint", "bad")


class _State:
    """The active corners' states, joint-major (rows: joints or states, last axis: the
    corners), and what is known of their runs."""

    def __init__(self, s: _Setup, ahat: np.ndarray):
        K = ahat.shape[0]
        self.idx = np.arange(K)
        self.ahat = np.ascontiguousarray(ahat.T)    # (6, K)
        self.q = np.tile(s.q0[:, None], (1, K))
        self.v = np.zeros((3, K))
        self.z = np.zeros((3, K))                    # the ZOH: torque held since (n-1) T
        self.xf = np.zeros((s.nf, K))
        self.xc = np.tile(s.xc0[:, None], (1, K))
        self.emax = np.zeros((3, K))
        self.stop = np.full(K, -1)                   # first sample beyond a bound
        self.kind = np.zeros(K, dtype=int)     # 1 joint_limit, 2 error_bound, 3 limit cycle
        self.joint = np.zeros(K, dtype=int)
        self.bad = np.zeros(K, dtype=bool)           # non-finite: Drake decides
        self.cycle = DacLimitCycle((3, K))           # kind 3: a limit cycle (diverged)

    def keep(self, cols: np.ndarray) -> None:
        for name in _FIELDS:
            setattr(self, name, getattr(self, name)[..., cols])
        self.cycle.select(cols)


def _sample(s: _Setup, st: _State, n: int):
    """The sample at nT (App. M): the encoder reading Tc before actuation, its error and
    the safety conditions; returns (cofactors, bias, q_meas, q_true), joint-major."""
    cof, h, bad = _plant(st.q, st.v, s.a_plant)
    acc = _solve(cof, st.z - h)
    tc = s.opts.delay_s
    q_true = st.q + (-tc) * st.v + (tc * tc / 2) * acc
    q_link = q_true + s.flex_out(np.vstack([st.xf, st.z]))
    if s.opts.quantize:
        d = 2 * math.pi / s.opts.encoder_counts_per_rev
        q_meas = _round(q_link, -d / 2, d / 2)
    else:
        q_meas = q_link
    ae = np.abs(s.q_ref[n][:, None] - q_meas)
    live = st.stop < 0
    st.emax = np.where(live, np.maximum(st.emax, ae), st.emax)
    limit = np.abs(q_true) >= s.q_limit
    err = ae > s.opts.error_bound_rad
    new = live & (limit | err).any(axis=0)
    if new.any():
        lim = limit[:, new].any(axis=0)
        st.stop[new] = n
        st.kind[new] = np.where(lim, 1, 2)
        st.joint[new] = np.where(lim, np.argmax(limit[:, new], axis=0),
                                 np.argmax(err[:, new], axis=0))
    if bad is not None or not np.isfinite(q_meas).all():
        st.bad |= ~_finite(q_true, q_meas)
        if bad is not None:
            st.bad |= bad
    return cof, h, q_meas, q_true


def _command(s: _Setup, st: _State, n: int, q_meas: np.ndarray
             ) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """The command computed from the sample at nT: the fused outer loop's output, the
    decoupler and the DAC; the DAC counts go to the limit-cycle rule (a corner not yet
    stopped stops there, kind 3: ``simulate``'s rule on the same logged counts). Returns
    (the outer loop's [state; input], the DAC's torque, the decoupler's non-finite
    corners or None)."""
    K = q_meas.shape[1]
    inp = np.vstack([q_meas, np.broadcast_to(s.ref_inputs[n][:, None], (9, K))])
    if s.ref_cols != tuple(range(12)):
        inp = inp[list(s.ref_cols)]
    xu = np.vstack([st.xc, inp])
    y = s.out(xu)
    tau_cmd, bad = _decouple(st.ahat, y[3:6], y[6:9], y[0:3])
    z_new, counts = _dac(s, tau_cmd)
    if s.opts.dac:                     # a limit cycle at the DAC's limits: simulate's rule
        found = st.cycle.update(float(s.times[n]), counts, s.phase[n])
        new = (st.stop < 0) & found.any(axis=0)
        if new.any():
            st.stop[new], st.kind[new] = n, 3
            st.joint[new] = np.argmax(found[:, new], axis=0)
    return xu, z_new, bad


def _step(s: _Setup, st: _State, n: int, cof, h: np.ndarray, q_meas: np.ndarray) -> None:
    """Controller and plant from nT to (n+1)T: the command (:func:`_command`) into the
    ZOH, the flexible modes, and one RK2 step under the held torque."""
    xu, z_new, bad = _command(s, st, n, q_meas)
    st.xc = s.upd(xu)
    st.xf = s.flex_upd(np.vstack([st.xf, st.z]))
    st.z = z_new
    for b in (bad, _rk2(s, st, n, cof, h, z_new)):
        if b is not None:
            st.bad |= b


def _rk2(s: _Setup, st: _State, n: int, cof, h: np.ndarray, z: np.ndarray):
    """The plant from nT to (n+1)T under the held torque ``z``: Drake's RK2 with the fixed
    step of :func:`scara_drake.simulation.plant_step_s` (one step per period up to 1 ms,
    else the period split into equal steps of at most 1 ms, as ``simulate``), the last
    step ending on the sample instant. Returns the non-finite corners (or None)."""
    t0, t1 = float(s.times[n]), float(s.times[n + 1])
    steps = max(1, round((t1 - t0) / s.plant_step))
    bad_any = None
    t = t0
    for i in range(steps):
        t_next = t1 if i == steps - 1 else t + s.plant_step
        dt = t_next - t
        if i:
            cof, h, bad = _plant(st.q, st.v, s.a_plant)
            bad_any = bad_any if bad is None else bad if bad_any is None else bad_any | bad
        f0 = _solve(cof, z - h)
        qa = st.q + dt * st.v
        va = st.v + dt * f0
        cof_a, h_a, bad_a = _plant(qa, va, s.a_plant)
        fa = _solve(cof_a, z - h_a)
        st.q = qa + (va * (dt / 2) + st.v * (-dt / 2))
        st.v = va + (fa * (dt / 2) + f0 * (-dt / 2))
        if bad_a is not None:
            bad_any = bad_a if bad_any is None else bad_any | bad_a
        t = t_next
    return bad_any


def _run(s: _Setup, ahat: np.ndarray, record: bool, report) -> dict[str, Any]:
    """Step all corners through the samples; per corner its record's max error, its stop
    (sample index, kind, joint) and whether Drake must decide it (non-finite state)."""
    K, N1 = ahat.shape[0], s.times.size
    out = {"emax": np.zeros((3, K)), "stop": np.full(K, -1), "kind": np.zeros(K, int),
           "joint": np.zeros(K, int), "bad": np.zeros(K, bool)}
    rec = {k: np.full((K, N1, 3), np.nan) for k in ("q_true", "q")} if record else None
    st = _State(s, ahat)
    ends = np.zeros(N1, dtype=bool)
    ends[s.chunk_last] = True
    ends[-1] = True
    with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
        for n in range(N1):
            cof, h, q_meas, q_true = _sample(s, st, n)
            if rec is not None:
                rec["q_true"][st.idx, n] = q_true.T
                rec["q"][st.idx, n] = q_meas.T
            if n == N1 - 1 and s.opts.dac:   # the last sample's command, which simulate
                _command(s, st, n, q_meas)   # logs and checks too (no step follows)
            done = st.bad | (st.stop >= 0) & ends[n] if n < N1 - 1 else \
                np.ones(st.idx.size, bool)
            if done.any():
                for key in out:
                    out[key][..., st.idx[done]] = getattr(st, key)[..., done]
                st.keep(~done)
                cof = tuple(c[~done] for c in cof)
                h, q_meas = h[:, ~done], q_meas[:, ~done]
            if ends[n]:
                report(float(s.times[n]), float(s.times[-1]))
            if st.idx.size == 0:
                break
            _step(s, st, n, cof, h, q_meas)
    out["emax"] = out["emax"].T
    if rec is not None:
        out.update(rec)
    return out


# ------------------------------------------------------------------------- public API
def _error_fraction(error: Any) -> float:
    """App. G's model error level as a float in [0, 1): any real scalar, numpy scalars and
    0-d arrays too (as :func:`~scara_drake.analysis.worst_case_decoupling` takes them), not
    a bool, text or a sequence; else a ValueError naming the value."""
    e = float(error) if is_real_scalar(error) else math.nan
    if not (math.isfinite(e) and 0.0 <= e < 1.0):
        raise ValueError(f"error must be a fraction in [0, 1) (0.07 = 7 %), got {error!r}")
    return e


def _models(models: Any, error: float | None, plant: ScaraParameters) -> list[ScaraParameters]:
    if error is not None:
        e = _error_fraction(error)
        try:
            signs = np.asarray(models, dtype=float)
        except (TypeError, ValueError):
            signs = np.zeros(0)
        if signs.ndim != 2 or signs.shape[0] == 0 or signs.shape[1] != 9 \
                or not np.all(np.isfinite(signs)):
            raise ValueError(f"with error=, models must be an (n, 9) array of finite signs "
                             f"(m1, I1, L1, m2, I2, L2, m3, I3, L3), got shape "
                             f"{np.shape(signs)}")
        return [plant.perturbed(e, row) for row in signs]
    if isinstance(models, ScaraParameters) or not isinstance(models, Sequence) \
            or len(models) == 0:
        raise ValueError("models must be a non-empty sequence of ScaraParameters (one "
                         "decoupler model per corner), or an (n, 9) sign array with error=")
    for k, p in enumerate(models):
        if not isinstance(p, ScaraParameters):
            raise ValueError(f"models[{k}] must be a ScaraParameters, got {type(p).__name__}")
    return list(models)


def _duration(duration: Any, motion: Any) -> float:
    if duration is None:
        return motion_end(motion) + 1.0
    d = float(duration) if isinstance(duration, int | float) and not isinstance(
        duration, bool) else math.nan
    if not (math.isfinite(d) and 0.0 < d <= MAX_DURATION_S):
        raise ValueError(f"duration must be a number of seconds in (0, {MAX_DURATION_S:g}], "
                         f"got {duration!r}")
    return d


def _check_motion(motion: Any, plant: ScaraParameters) -> None:
    q0, qd0, _ = (np.asarray(x, dtype=float) for x in motion.evaluate(0.0))
    if np.any(np.abs(qd0) > 1e-9):
        raise ValueError(f"the motion must start at rest at t = 0, got qd_ref(0) = "
                         f"{qd0.tolist()} rad/s")
    if np.any(np.abs(q0) >= plant.q_limit):           # at a stopper: the run's first stop
        raise ValueError(f"motion starts at or beyond the +/-{math.degrees(plant.q_limit):.0f} "
                         f"deg stoppers (a run stops there): q_start = {q0.tolist()}")


def simulate_corners(motion: Any, models: Sequence[ScaraParameters] | np.ndarray, *,
                     error: float | None = None, outer_loop: str = "observer_corrector",
                     gains: Any = None, plant_params: ScaraParameters | None = None,
                     duration: float | None = None, check_interval_s: float = 1.0,
                     record: bool = False, progress: ProgressLike = None,
                     **options: Any) -> CornerRuns:
    """Simulate ``motion`` once per decoupler model, all models together (App. G corners).

    Each row equals that model's own ``simulate(build_closed_loop(outer_loop=outer_loop,
    motion=motion, gains=gains, plant_params=plant_params, model_params=model, fused=True,
    **options), duration)`` (see the module docstring for where they differ, by how much).

    motion: a motion number 1-8 or a trajectory; models: one ScaraParameters per corner
    (the decoupler's model), or with ``error`` an (n, 9) array of signs for
    ``plant_params.perturbed(error, signs)`` (App. G.1); outer_loop: one of
    :data:`BATCHED_OUTER_LOOPS` (its Table I gains unless ``gains``); plant_params: the true
    robot (nominal); duration: as ``simulate`` (the motion plus 1 s); check_interval_s: as
    ``simulate``'s (the chunks after which the safety stops are checked); progress:
    ``progress(t_done, t_last_sample)`` after every chunk, True (a stderr line), False or
    None (the line on terminals for runs of at least 30 s times corners); record: keep
    q_true and q at every sample (memory: n x samples x 48 bytes); options:
    :class:`scara_drake.diagrams.ClosedLoopOptions` fields (e.g. ``error_bound_rad``),
    those in :data:`UNMODELLED_OPTIONS` only at their defaults.
    """
    if outer_loop not in BATCHED_OUTER_LOOPS:
        raise ValueError(f"outer_loop must be one of {BATCHED_OUTER_LOOPS} for the batched "
                         f"path, got {outer_loop!r}")
    opts = _check_options(options)
    plant = ScaraParameters.nominal() if plant_params is None else plant_params
    if not isinstance(plant, ScaraParameters):
        raise ValueError(f"plant_params must be a ScaraParameters, got {type(plant).__name__}")
    params = _models(models, error, plant)
    m = resolve_motion(motion, time_grid=opts.period)   # a number: on the loop's own grid
    check_servo_grid(m, opts.period)                    # as LoopConfig checks it
    _check_motion(m, plant)
    dur = _duration(duration, m)
    check = float(check_interval_s) if isinstance(check_interval_s, int | float) \
        and not isinstance(check_interval_s, bool) else math.nan
    if not (math.isfinite(check) and check > 0):
        raise ValueError(f"check_interval_s must be positive, got {check_interval_s!r}")
    wall0 = time.perf_counter()
    s = _setup(m, outer_loop, gains, plant, dur, check, opts)
    report = make_progress(progress, long=dur * len(params) >= LONG_RUN_S,
                           label=f"{len(params)} corners", unit="s simulated")
    out = _run(s, np.array([p.bps() for p in params]), bool(record), report)
    emax, reason, joint, stop_t = out["emax"], [], [], []
    for k in range(len(params)):
        if out["bad"][k]:
            r = simulate(build_closed_loop(outer_loop=outer_loop, motion=m, gains=gains,
                                           plant_params=plant, model_params=params[k],
                                           fused=True, **options), dur,
                         check_interval_s=check)
            emax[k] = np.max(np.abs(r.error), axis=0) if r.t.size else np.zeros(3)
            if record:                   # the corner's record is Drake's
                for key in ("q_true", "q"):
                    out[key][k] = np.nan
                    out[key][k, :r.t.size] = r.signals[key]
            reason.append(r.status.reason)
            joint.append(r.status.joint)
            stop_t.append(r.status.time)
        elif out["stop"][k] >= 0:
            if record:                   # cut at the stop, as simulate cuts its record
                for key in ("q_true", "q"):
                    out[key][k, out["stop"][k] + 1:] = np.nan
            reason.append({1: "joint_limit", 2: "error_bound", 3: "diverged"}[
                int(out["kind"][k])])
            joint.append(REVOLUTE_JOINTS[int(out["joint"][k])])
            stop_t.append(float(s.times[out["stop"][k]]))
        else:
            reason.append("completed")
            joint.append(None)
            stop_t.append(None)
    return CornerRuns(max_error_rad=emax, reason=tuple(reason), joint=tuple(joint),
                      time=tuple(stop_t), via_drake=out["bad"].copy(),
                      wall_time_s=time.perf_counter() - wall0,
                      t=s.times if record else None, q_true=out.get("q_true"),
                      q=out.get("q"))
