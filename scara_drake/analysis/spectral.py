"""The report's route to the decoupled dynamics: simulate, excite with noise, estimate spectra.

App. G identifies the decoupled plant by simulation (one open-loop identification per sign
corner), section 4.1 by closed-loop identification: white noise ``v`` is injected between
the PD controller and the decoupler, ``u = Kp e + Kd e' + v`` (eq. 4.1), the sensitivity is
``S = u / v = 1 / (1 + C G)`` (eq. 4.2) and the plant follows from it (eq. 4.3). This module
does the same on a NONLINEAR Drake simulation, to validate the linearised FRFs of
:mod:`scara_drake.analysis.decoupling`:

* continuous plant (vertical axis clamped) + computed-torque decoupler (``backend="bps"``)
  with its own model parameters;
* a weak PD holding the arm near the configuration ``q`` (section 4.1: small gains so the
  controller does not attenuate the excitation), sampled with the 1 kHz servo rate
  (section 5.2): ``u[n] = v[n] + Kp (q0 - q(t_n)) - Kd qd(t_n)`` held by a ZOH;
* ``v`` seeded white noise (``numpy.random.default_rng(seed)``), fed through a
  ``TrajectorySource`` (first-order hold through the samples, so the ZOH latches exactly
  ``v[n]``; no ``RandomSource`` in the diagram);
* Welch spectra with Hann windows and 50 % overlap (``scipy.signal.csd``), computed on the
  second difference of ``q`` (``prewhiten=True``): an exact LTI operator ``(1 - z^-1)^2``
  that is divided out afterwards. It flattens the ``1/s^2`` slope, whose leakage through
  the window would otherwise give errors of order ``2 df / f`` (~1 dB at 1-2 Hz with
  4 s segments); with it the estimate matches the sampled linearisation to ~0.01 dB.

Estimators (``method``):

``"indirect"`` (default)
    ``G = Phi_yv Phi_uv^-1``: with ``S = Phi_uv Phi_vv^-1`` (eq. 4.2, u/v) and the process
    sensitivity ``G S = Phi_yv Phi_vv^-1``, ``G = (G S) S^-1`` -- eq. 4.3 without needing a
    model of the sampled PD, and unbiased in closed loop because ``v`` is uncorrelated with
    everything else. With all three inputs excited (``input_joint=None``) this is the full
    3 x 3 MIMO estimate; with one input excited, the column ``Phi_{y v_i} / Phi_{u_i v_i}``
    (the report's per-joint procedure). Its off-diagonal entries are biased by the PD acting
    on the other joints (by their sensitivity ``S_j``; a few tenths of a dB at 1-2 Hz with
    a 0.5 Hz PD); its diagonal entry is not.
``"h1"``
    ``G = Phi_yu Phi_uu^-1`` between the plant input ``u`` and the output ``q`` (exact for a
    noise-free simulation; biased in closed loop once there is measurement noise).

Because the loop is sampled, the estimate is that of the ZOH-sampled plant
``G_zoh(e^{jwT})``; for the rigid decoupled plant (``c / s^2`` in every entry) it differs
from ``G(jw)`` by ``cos(wT/2) ((wT/2) / sin(wT/2))^2`` in magnitude (-0.15 dB at 100 Hz)
and half a sample of delay. ``LinearModel.c2d(T)`` of the linearisation is the exact
reference. In the MIMO estimate, entries far below their column's diagonal inherit the
small relative errors of the large entries through the matrix inversion: within ~20 dB of
the diagonal they agree to ~0.15 dB, at -30 dB to ~1 dB, and the -50 to -60 dB wrist-input
couplings are not resolved.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from pydrake.systems.analysis import ResetIntegratorFromFlags, Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import (
    Adder,
    ConstantVectorSource,
    LogVectorOutput,
    MatrixGain,
    TrajectorySource,
    ZeroOrderHold,
)
from pydrake.trajectories import PiecewisePolynomial

from ..constants import SERVO_PERIOD_S
from ..parameters import ScaraParameters
from ..validators import as_q, number_or_nan
from .decoupling import _add_decoupled_scara, _as_input_joint, _as_params

__all__ = ["SpectralEstimate", "estimate_decoupled_frf_by_simulation"]

_SAMPLE_PERIOD = SERVO_PERIOD_S  # 1 kHz servo (section 5.2)


@dataclass(frozen=True, eq=False)
class SpectralEstimate:
    """Result of :func:`estimate_decoupled_frf_by_simulation`.

    ``frf`` [f, 3, 3] (output, input) at ``freqs_hz``; columns of inputs that were not
    excited are NaN. ``coherence`` [f, 3, 3] the multiple coherence of each output with the
    excitation (ordinary coherence of ``y_j`` with ``v_i`` for a single input). ``bin_hz`` is
    the Welch resolution, ``n_segments`` the number of averaged segments, ``sim_seconds``
    the wall time of the Drake simulation and ``max_deviation_rad`` the largest excursion of
    any joint from ``q`` (small-signal check).
    """

    freqs_hz: np.ndarray
    frf: np.ndarray
    coherence: np.ndarray
    input_joint: int | None
    method: str
    sample_period: float
    bin_hz: float
    n_segments: int
    sim_seconds: float
    max_deviation_rad: float


def _check_positive(name: str, value: Any) -> float:
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a positive number, got {value!r}") from None
    if not (math.isfinite(x) and x > 0.0):
        raise ValueError(f"{name} must be finite and > 0, got {value!r}")
    return x


def simulate_white_noise_run(q0: np.ndarray, plant_params: ScaraParameters,
                             model_params: ScaraParameters, v: np.ndarray, pd_hz: float,
                             pd_damping: float, T: float):
    """Run the decoupled nonlinear closed loop with the noise ``v`` [rad/s^2] injected
    between PD and decoupler (section 4.1); returns (t, v, u, q) at the servo instants."""

    n = v.shape[0]
    builder = DiagramBuilder()
    plant, dec, demux = _add_decoupled_scara(builder, plant_params, model_params)
    wd = 2.0 * math.pi * pd_hz
    kp, kd = wd * wd, 2.0 * pd_damping * wd                       # eq. 3.4 style PD
    times = np.arange(n) * T
    traj = PiecewisePolynomial.FirstOrderHold(times, v.T)
    src = builder.AddNamedSystem("excitation", TrajectorySource(traj))
    pd = builder.AddNamedSystem(
        "pd", MatrixGain(np.hstack([-kp * np.eye(3), -kd * np.eye(3)])))
    ref = builder.AddNamedSystem("pd_reference", ConstantVectorSource(kp * q0))
    add = builder.AddNamedSystem("sum", Adder(3, 3))
    zoh = builder.AddNamedSystem("servo_zoh", ZeroOrderHold(T, 3))
    builder.Connect(plant.get_state_output_port(), pd.get_input_port(0))
    builder.Connect(src.get_output_port(0), add.get_input_port(0))
    builder.Connect(pd.get_output_port(0), add.get_input_port(1))
    builder.Connect(ref.get_output_port(0), add.get_input_port(2))
    builder.Connect(add.get_output_port(0), zoh.get_input_port(0))
    builder.Connect(zoh.get_output_port(0), dec.GetInputPort("u"))
    # u[n] is the sum at t_n: exactly what the ZOH latches at t_n for [t_n, t_n+1)
    log_u = LogVectorOutput(add.get_output_port(0), builder, T)
    log_q = LogVectorOutput(demux.get_output_port(0), builder, T)
    with np.errstate(invalid="ignore"):  # symbolic inspection of the Python decoupler
        diagram = builder.Build()
    sim = Simulator(diagram)
    ctx = sim.get_mutable_context()
    plant_ctx = diagram.GetMutableSubsystemContext(plant, ctx)
    plant.SetPositions(plant_ctx, q0)
    plant.SetVelocities(plant_ctx, np.zeros(3))
    integrator = ResetIntegratorFromFlags(sim, "runge_kutta3", T)
    integrator.set_fixed_step_mode(True)
    sim.Initialize()
    sim.AdvanceTo((n - 1) * T)
    lu = log_u.FindLog(ctx)
    lq = log_q.FindLog(ctx)
    tu, u = lu.sample_times(), lu.data().T
    tq, q = lq.sample_times(), lq.data().T
    # one sample per servo instant (drop a duplicate initialisation publish if present)
    def pick(ts, x):
        k = np.rint(ts / T).astype(int)
        keep = np.r_[k[1:] != k[:-1], True]
        out = np.full((n, 3), np.nan)
        out[k[keep]] = x[keep]
        return out
    return times, v, pick(tu, u), pick(tq, q)


def interp_log(f_bins: np.ndarray, H: np.ndarray, f: np.ndarray) -> np.ndarray:
    """Interpolate [bins, ...] complex H at f: log|H| and unwrapped phase linear in log f."""
    lf, lfi = np.log(f_bins), np.log(f)
    with np.errstate(divide="ignore"):  # an exactly zero response (perfect decoupling)
        mag = np.log(np.abs(H))
    ph = np.unwrap(np.angle(H), axis=0)
    flat_m = mag.reshape(len(f_bins), -1)
    flat_p = ph.reshape(len(f_bins), -1)
    out_m = np.stack([np.interp(lfi, lf, flat_m[:, c]) for c in range(flat_m.shape[1])], -1)
    out_p = np.stack([np.interp(lfi, lf, flat_p[:, c]) for c in range(flat_p.shape[1])], -1)
    return (np.exp(out_m) * np.exp(1j * out_p)).reshape((len(f),) + H.shape[1:])


def _cross_spectra(ref: np.ndarray, yw: np.ndarray, u: np.ndarray, excited: list[int],
                   nperseg: int, T: float) -> tuple[np.ndarray, ...]:
    """Welch (cross) spectra, DC dropped: bins fb and Phi_yr, Phi_ur [f, 3, r], Phi_rr
    [f, r, r], Phi_yy [f, 3] of the reference ``ref`` (v or u), output and input (eq. 4.2)."""
    import scipy.signal
    kw = dict(fs=1.0 / T, window="hann", nperseg=nperseg, noverlap=nperseg // 2,
              detrend="constant")

    def csd(a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return scipy.signal.csd(a, b, **kw)

    fb = csd(ref[:, excited[0]], ref[:, excited[0]])[0]
    nb, nr = fb.size, len(excited)
    # Phi_xr[f, a, c] = E[R_c^* X_a] (scipy's csd(r, x))
    phi_yr = np.empty((nb, 3, nr), dtype=complex)
    phi_ur = np.empty((nb, 3, nr), dtype=complex)
    phi_rr = np.empty((nb, nr, nr), dtype=complex)
    for c, k in enumerate(excited):
        for a in range(3):
            phi_yr[:, a, c] = csd(ref[:, k], yw[:, a])[1]
            phi_ur[:, a, c] = csd(ref[:, k], u[:, a])[1]
        for c2, k2 in enumerate(excited):
            phi_rr[:, c2, c] = csd(ref[:, k], ref[:, k2])[1]
    phi_yy = np.stack([csd(yw[:, a], yw[:, a])[1].real for a in range(3)], axis=-1)
    sel = slice(1, None)  # drop DC
    fb, phi_yr, phi_ur, phi_rr, phi_yy = (fb[sel], phi_yr[sel], phi_ur[sel], phi_rr[sel],
                                          phi_yy[sel])
    return fb, phi_yr, phi_ur, phi_rr, phi_yy


def _frf_and_coherence(phi_yr: np.ndarray, phi_ur: np.ndarray, phi_rr: np.ndarray,
                       phi_yy: np.ndarray, ij: int | None) -> tuple[np.ndarray, np.ndarray]:
    """G [f, 3, 3] from ``G Phi_ur = Phi_yr`` (eqs. 4.2-4.3; one column for one excited
    input ``ij``, NaN elsewhere) and the (multiple) coherence of each output."""
    nb = phi_yr.shape[0]
    if ij is None:
        # G Phi_ur = Phi_yr  (indirect: r = v, eqs. 4.2-4.3; h1: r = u)
        G = np.swapaxes(np.linalg.solve(np.swapaxes(phi_ur, 1, 2), np.swapaxes(phi_yr, 1, 2)),
                        1, 2)
        with np.errstate(divide="ignore", invalid="ignore"):
            gyr = np.einsum("fak,fkl,fal->fa", phi_yr.conj(), np.linalg.inv(phi_rr),
                            phi_yr).real / phi_yy
        coh = np.repeat(gyr[:, :, None], 3, axis=2)
    else:
        G = np.full((nb, 3, 3), np.nan, dtype=complex)
        G[:, :, ij] = phi_yr[:, :, 0] / phi_ur[:, ij, 0][:, None]
        coh = np.full((nb, 3, 3), np.nan)
        with np.errstate(divide="ignore", invalid="ignore"):  # an output that never moves
            coh[:, :, ij] = (np.abs(phi_yr[:, :, 0]) ** 2
                             / (phi_rr[:, 0, 0].real[:, None] * phi_yy))
    return G, coh


def _check_segments(f: np.ndarray, nperseg: Any, dur: float, settle_s: float, T: float,
                    n_excited: int = 1) -> tuple[int, float]:
    """``nperseg`` as an int and the Welch bin width [Hz]; the record after ``settle_s``
    (and after the two samples the second difference needs: the one the estimator
    analyses) must hold a segment -- ``n_excited`` of them for a MIMO estimate, whose
    ``Phi_uv`` has rank <= the number of segments -- and ``f`` lie between two bins and
    450 Hz."""
    x = number_or_nan(nperseg)
    if not (math.isfinite(x) and x == int(x) and x >= 16):
        raise ValueError(f"nperseg must be an integer >= 16, got {nperseg!r}")
    nperseg = int(x)
    n_used = int(round(dur / T)) + 1 - max(int(round(settle_s / T)), 2)
    if n_used < nperseg:
        raise ValueError(f"duration - settle = {dur - settle_s:g} s holds {n_used} samples "
                         f"for the spectra, fewer than nperseg = {nperseg}")
    n_seg = 1 + (n_used - nperseg) // (nperseg - nperseg // 2)
    if n_seg < n_excited:
        raise ValueError(f"input_joint=None ({n_excited} excited inputs) needs at least "
                         f"{n_excited} Welch segments, got {n_seg} (duration {dur:g} s, settle "
                         f"{settle_s:g} s, nperseg = {nperseg}): lengthen the run")
    df = 1.0 / (nperseg * T)
    if np.any(f < 2.0 * df) or np.any(f > 0.45 / T):
        raise ValueError(f"freqs_hz must lie in [{2 * df:g}, {0.45 / T:g}] Hz for nperseg = "
                         f"{nperseg}, got [{f.min():g}, {f.max():g}]")
    return nperseg, df


def estimate_decoupled_frf_by_simulation(
    q: Sequence[float],
    freqs_hz: Any,
    *,
    plant_params: ScaraParameters | None = None,
    model_params: ScaraParameters | None = None,
    input_joint: int | str | None = None,
    amplitude: float = 0.05,
    duration: float = 16.0,
    seed: int = 0,
    nperseg: int = 4096,
    settle: float = 2.0,
    pd_hz: float = 0.5,
    pd_damping: float = 0.7,
    method: str = "indirect",
    prewhiten: bool = True,
) -> SpectralEstimate:
    """Estimate the decoupled FRF u [rad/s^2] -> q [rad] from a noise-excited simulation.

    See the module docstring (eqs. 4.1-4.3, App. G). Parameters: ``q`` the configuration
    [rad]; ``freqs_hz`` where to report the estimate (within the Welch bins, between
    ``2 / (nperseg T)`` and 450 Hz); ``plant_params`` the true robot, ``model_params`` the
    decoupler's model (nominal / = plant when None); ``input_joint`` the excited input (None:
    all three, independent noises); ``amplitude`` the noise standard deviation [rad/s^2];
    ``duration`` the simulated time [s] of which the first ``settle`` seconds are dropped;
    ``seed`` the numpy Generator seed; ``nperseg`` the Welch segment length [samples]; the PD
    has natural frequency ``pd_hz`` and damping ``pd_damping`` on every joint; ``method``
    and ``prewhiten`` as in the module docstring.

    Raises ``ValueError`` (naming the argument) for a bad configuration, frequency grid,
    amplitude, duration, settle time, seed, segment length, PD or method.
    """
    q0 = as_q(q)
    f = np.asarray(freqs_hz, dtype=float)
    if f.ndim != 1 or f.size == 0 or not np.all(np.isfinite(f)):
        raise ValueError(f"freqs_hz must be a non-empty 1-D array of finite frequencies, "
                         f"got shape {f.shape}")
    plant = _as_params(plant_params, "plant_params")
    model = plant if model_params is None else _as_params(model_params, "model_params")
    ij = _as_input_joint(input_joint)
    amp = _check_positive("amplitude", amplitude)
    dur = _check_positive("duration", duration)
    settle_s = number_or_nan(settle)
    if not (math.isfinite(settle_s) and 0.0 <= settle_s < dur):
        raise ValueError(f"settle must lie in [0, duration), got {settle!r}")
    pd_f = _check_positive("pd_hz", pd_hz)
    pd_z = _check_positive("pd_damping", pd_damping)
    if method not in ("indirect", "h1"):
        raise ValueError(f"method must be 'indirect' or 'h1', got {method!r}")
    s_num = number_or_nan(seed)
    if not (math.isfinite(s_num) and s_num == int(s_num)):
        raise ValueError(f"seed must be an integer, got {seed!r}")
    T = _SAMPLE_PERIOD
    nperseg, df = _check_segments(f, nperseg, dur, settle_s, T, 3 if ij is None else 1)

    rng = np.random.default_rng(int(s_num))
    n = int(round(dur / T)) + 1
    v = np.zeros((n, 3))
    excited = [0, 1, 2] if ij is None else [ij]
    v[:, excited] = amp * rng.standard_normal((n, len(excited)))
    t0 = time.perf_counter()
    _, v, u, y = simulate_white_noise_run(q0, plant, model, v, pd_f, pd_z, T)
    sim_s = time.perf_counter() - t0
    if not (np.all(np.isfinite(u)) and np.all(np.isfinite(y))):
        raise RuntimeError("the simulation log has gaps or non-finite values")
    n_seg = 1 + (n - max(int(round(settle_s / T)), 2) - nperseg) // (nperseg - nperseg // 2)
    start = max(int(round(settle_s / T)), 2)
    dev = float(np.max(np.abs(y[start:] - q0)))
    if prewhiten:
        # second difference y[n] - 2 y[n-1] + y[n-2]: an exact LTI operator D(z) on the
        # samples, divided out below; it flattens the 1/s^2 slope, which would otherwise
        # leak through the Hann window into the low-frequency bins (errors ~ 2 df / f).
        yw = y[start:] - 2.0 * y[start - 1:-1] + y[start - 2:-2]
    else:
        yw = y[start:] - q0
    v, u = v[start:], u[start:]

    ref = v if method == "indirect" else u
    fb, phi_yr, phi_ur, phi_rr, phi_yy = _cross_spectra(ref, yw, u, excited, nperseg, T)
    G, coh = _frf_and_coherence(phi_yr, phi_ur, phi_rr, phi_yy, ij)
    if prewhiten:
        G = G / ((1.0 - np.exp(-2j * np.pi * fb * T)) ** 2)[:, None, None]
    coh = np.clip(coh, 0.0, 1.0)
    out = np.full((f.size, 3, 3), np.nan, dtype=complex)
    cols_out = [0, 1, 2] if ij is None else [ij]
    for c in cols_out:
        out[:, :, c] = interp_log(fb, G[:, :, c], f)
    coh_out = np.full((f.size, 3, 3), np.nan)
    for c in cols_out:
        for a in range(3):
            coh_out[:, a, c] = np.interp(np.log(f), np.log(fb), coh[:, a, c])
    return SpectralEstimate(freqs_hz=f, frf=out, coherence=coh_out, input_joint=ij,
                            method=method, sample_period=T, bin_hz=df, n_segments=n_seg,
                            sim_seconds=sim_s, max_deviation_rad=dev)
