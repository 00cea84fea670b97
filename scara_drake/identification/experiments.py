"""The report's identification experiments, run on our simulated robot.

Each function produces the DATA a user would log on the real machine, from a robot whose
parameters the estimator is not told, with the servo's hardware effects (1 kHz sampling,
computation delay Tc, encoder quantisation, 16-bit DAC with its Ktau2dac):

* :func:`simulate_clamped_spectrum` -- section 2.3 / 2.4: one joint free, the others
  clamped, white-noise torque, FRF torque -> angle (a :class:`SpectrumMeasurement`);
* :func:`simulate_excitation_run` -- section 2.3 / eq. 2.5: the closed loop of
  :func:`scara_drake.build_closed_loop` following an excitation trajectory; returns the
  logged (t, q, tau) and the loop delay that aligns them;
* :func:`simulate_push_test` -- App. D: the joint held by the final controller (with its
  static integrator) while a known force pushes at 0.21 m; returns the DAC records.

The clamped spectrum is simulated exactly in discrete time (numpy): with the other joints
clamped, joint i is the linear system ``1 / (J s^2)`` (J = M_ii(q) from Drake's
``CalcMassMatrix`` of the true plant, independent of :mod:`scara_drake.dynamics`) plus that
joint's flexible modes (section 2.4), behind the zero-order hold and read Tc before each
actuation (:func:`scara_drake.lti.hold.sampled_read_ahead`). A weak PD holds
the joint near q (an open-loop 1/s^2 would drift); the FRF is the indirect estimate
``Phi_qv / Phi_tau v`` against the injected noise v (:func:`.closed_loop.closed_loop_frf`),
unbiased in that loop.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from .. import constants
from ..diagrams import build_closed_loop
from ..gains import FINAL_GAINS, OuterLoopGains
from ..lti.hold import sampled_read_ahead
from ..lti.model import LinearModel
from ..parameters import REVOLUTE_JOINTS, ScaraParameters
from ..simulation import simulate
from ..systems.flexible import FlexibleModel, default_flexible_model
from ..systems.plant import make_plant
from ..trajectory import PointToPoint
from .closed_loop import closed_loop_frf
from .spectra import SpectrumMeasurement, _joint_index

__all__ = ["ExcitationRun", "clamped_inertia", "simulate_clamped_spectrum",
           "simulate_excitation_run", "simulate_push_test"]


def clamped_inertia(params: ScaraParameters, joint: Any, q: Sequence[float]) -> float:
    """M_ii(q) [kg m^2] of the plant ``params`` from Drake's ``CalcMassMatrix``."""
    j = _joint_index(joint)
    plant = make_plant(params, vertical="clamped")
    ctx = plant.CreateDefaultContext()
    plant.SetPositions(ctx, np.asarray(q, dtype=float))
    return float(plant.CalcMassMatrix(ctx)[j, j])


def _siso_model(J: float, joint: int, flexible: FlexibleModel | None) -> LinearModel:
    rigid = LinearModel(np.array([[0.0, 1.0], [0.0, 0.0]]), np.array([[0.0], [1.0 / J]]),
                        np.array([[1.0, 0.0]]), np.zeros((1, 1)))
    if flexible is None or flexible.is_empty:
        return rigid
    flex = flexible.linear_model().select(outputs=[joint], inputs=[joint])
    return rigid.parallel(flex)


def simulate_clamped_spectrum(joint: Any, q: Sequence[float], *,
                              plant_params: ScaraParameters | None = None,
                              flexible: bool | FlexibleModel = False,
                              duration_s: float = 40.0, torque_std_nm: float | None = None,
                              hold_hz: float = 0.3, seed: int = 0,
                              sample_period: float = constants.SERVO_PERIOD_S,
                              delay_s: float = constants.COMPUTATION_DELAY_S,
                              quantize: bool = True, dac: bool = True,
                              ktau2dac: float | None = None, nperseg: int = 4096,
                              name: str = "") -> SpectrumMeasurement:
    """A clamped-joint FRF torque [N m] -> angle [rad] measured on the simulated robot.

    ``joint`` free, the others clamped at ``q`` [rad]; ``plant_params`` the true robot
    (nominal when None); ``flexible``: add the joint's section-2.4 modes (True: the default
    model); white-noise torque of ``torque_std_nm`` (default: 30 rad/s^2 times the joint's
    inertia) for ``duration_s`` seconds, seeded; a PD of ``hold_hz`` keeps the joint near
    q; encoder quantisation (4e6 counts/rev) and a 16-bit DAC with ``ktau2dac`` counts
    per N m (the final Table 6.2 value of the joint by default). Welch segments of
    ``nperseg`` samples (Hann, 50 %).
    """
    j = _joint_index(joint)
    p = ScaraParameters.nominal() if plant_params is None else plant_params
    qv = np.asarray(q, dtype=float)
    if qv.shape != (3,) or not np.all(np.isfinite(qv)):
        raise ValueError(f"q must be 3 finite angles [rad], got {q!r}")
    T = float(sample_period)
    if not (math.isfinite(duration_s) and duration_s * 1 / T > 2 * nperseg):
        raise ValueError(f"duration_s = {duration_s!r} holds fewer than two Welch segments of "
                         f"{nperseg} samples")
    if isinstance(seed, bool) or int(seed) != seed:
        raise ValueError(f"seed must be an integer, got {seed!r}")
    J = clamped_inertia(p, j, qv)
    fm = default_flexible_model(p) if flexible is True else (flexible or None)
    model = _siso_model(J, j, fm)
    Ad, Bd, Cd, Dd = sampled_read_ahead(model, T, delay_s)
    n = int(round(duration_s / T))
    std = 30.0 * J if torque_std_nm is None else float(torque_std_nm)
    v = std * np.random.default_rng(int(seed)).standard_normal(n)
    wd = 2 * math.pi * float(hold_hz)
    kp, kd = J * wd * wd, J * 2 * 0.7 * wd                  # a weak PD, in torque units
    step = 2 * math.pi / constants.ENCODER_COUNTS_PER_REV
    k_dac = constants.KTAU2DAC_FINAL[j] if ktau2dac is None else float(ktau2dac)
    x = np.zeros(Ad.shape[0])
    y_next = 0.0
    meas_prev = 0.0
    y_log = np.empty(n)
    tau_log = np.empty(n)
    Cd0, Dd0, Bd0 = Cd[0], float(Dd[0, 0]), Bd[:, 0]
    for k in range(n):
        meas = math.floor(y_next / step + 0.5) * step if quantize else y_next
        u = v[k] - kp * meas - kd * (meas - meas_prev) / T
        if dac:
            counts = min(max(math.floor(u * k_dac + 0.5), constants.DAC_MIN_COUNTS),
                         constants.DAC_MAX_COUNTS)
            u = counts / k_dac
        y_log[k], tau_log[k] = meas, u
        y_next = float(Cd0 @ x) + Dd0 * u                   # read at (k+1)T - Tc
        x = Ad @ x + Bd0 * u
        meas_prev = meas
    # the weak PD closes a loop: the indirect estimate against the injected v
    # (closed_loop_frf, eqs. 4.1-4.3) is unbiased by it
    est = closed_loop_frf(v, tau_log, y_log, sample_period=T, nperseg=nperseg)
    f, G, coh = est.freqs_hz, est.plant, est.coherence_y
    label = name or f"{REVOLUTE_JOINTS[j]} at q = {np.round(qv, 4).tolist()}"
    return SpectrumMeasurement(REVOLUTE_JOINTS[j], qv, f, G, coh, name=label)


@dataclass(frozen=True, eq=False)
class ExcitationRun:
    """Logged data of an excitation run: ``t`` [s], ``q`` measured [rad] (N, 3), ``tau``
    [N m] (N, 3) = DAC counts / the Ktau2dac the user believes, ``tau_shift_s`` the loop
    delay Tc + T/2 between an angle sample and its torque sample (App. M), and the
    simulation's ``status``."""

    t: np.ndarray
    q: np.ndarray
    tau: np.ndarray
    tau_shift_s: float
    status: Any


def simulate_excitation_run(motion: Any, *, plant_params: ScaraParameters | None = None,
                            model_params: ScaraParameters | None = None,
                            gains: OuterLoopGains | None = None,
                            outer_loop: str = "pd", flexible: bool | FlexibleModel = True,
                            ktau2dac: Sequence[float] | None = None,
                            duration_s: float | None = None, fused: bool = True,
                            **options: Any) -> ExcitationRun:
    """Follow ``motion`` (e.g. :func:`~.excitation.excitation_trajectory`) in closed loop
    and log what the servo logs.

    The decoupler uses ``model_params`` (the model being improved; nominal when None), the
    robot is ``plant_params``; ``gains`` default to the final controller of Table 6.1
    (``outer_loop="pd"``). ``ktau2dac``: the counts-per-N m the user converts the logged DAC
    counts with (default the controller's, ``ktau2dac_controller``). ``options`` go to
    :func:`scara_drake.build_closed_loop` (``quantize``, ``dac``, ``ktau2dac_amplifier``,
    ...). The run is checked: a safety stop raises ``RuntimeError`` with its status.
    """
    g = FINAL_GAINS if gains is None and outer_loop == "pd" else gains
    cl = build_closed_loop(outer_loop=outer_loop, motion=motion, plant_params=plant_params,
                           model_params=model_params, gains=g, flexible=flexible,
                           fused=fused, **options)
    res = simulate(cl, duration_s)
    if not res.status.completed:
        raise RuntimeError(f"the excitation run stopped: {res.status}")
    k = np.asarray(cl.options.ktau2dac_controller if ktau2dac is None else ktau2dac,
                   dtype=float)
    tau = res.signals["dac_counts"] / k
    shift = cl.options.delay_s + 0.5 * cl.period
    return ExcitationRun(t=res.t, q=res.signals["q"], tau=tau, tau_shift_s=shift,
                         status=res.status)


def simulate_push_test(joint: Any, forces_n: Sequence[float], *,
                       q: Sequence[float] = (0.0, 0.0, 0.0), radius_m: float = 0.21,
                       plant_params: ScaraParameters | None = None,
                       ktau2dac_amplifier: Sequence[float] | None = None,
                       duration_s: float = 3.0, record_s: float = 1.0,
                       flexible: bool | FlexibleModel = True,
                       **options: Any) -> list[np.ndarray]:
    """App. D on the simulated robot: DAC records [counts] while ``joint`` is pushed.

    For each force F [N] a constant torque F * ``radius_m`` acts on ``joint`` (positive
    along the joint) while the final controller (Table 6.1, static integrator) holds the
    configuration ``q``; the robot's amplifier turns counts into torque with
    ``ktau2dac_amplifier`` (the truth the test measures; default the final Table 6.2
    values). Returns the joint's DAC counts over the last ``record_s`` seconds of each
    ``duration_s`` run. ``flexible``: the robot's resonances (True: the default, fitted
    modes, with which the Table 6.1 gains are stable).
    """
    j = _joint_index(joint)
    if not 0 < record_s < duration_s:
        raise ValueError(f"record_s must lie in (0, duration_s), got {record_s!r}")
    hold = PointToPoint(q, q, 1.0, 1.0)
    out = []
    for F in forces_n:
        d = np.zeros(3)
        d[j] = float(F) * float(radius_m)
        cl = build_closed_loop(outer_loop="pd", motion=hold, plant_params=plant_params,
                               gains=FINAL_GAINS, ktau2dac_amplifier=ktau2dac_amplifier,
                               flexible=flexible, **options)
        res = simulate(cl, duration_s, disturbance_torque=d)
        if not res.status.completed:
            raise RuntimeError(f"push test with F = {F} N stopped: {res.status}")
        keep = res.t >= res.t[-1] - record_s
        out.append(np.asarray(res.signals["dac_counts"][keep, j], dtype=float))
    return out
