"""Closed-loop identification of a decoupled joint (report section 4.1, eqs. 4.1-4.3).

White noise v is injected between the PD and the decoupler, ``u = Kp e + Kd e' + v``
(eq. 4.1). Because v is uncorrelated with the loop's disturbances, cross spectra with v
are unbiased even in closed loop:

    S = u / v = Phi_uv / Phi_vv = 1 / (1 + C G)            (eq. 4.2)
    G = (1/S - 1) / C,   C(w) = kp + j w kd                  (eq. 4.3)
    G = (G S) / S = Phi_yv / Phi_uv                          (indirect, no model of C)

:func:`closed_loop_frf` computes these from logged data (v, u, y of one joint, sampled at
the servo period) -- the route for a real robot -- with the coherences of u and y with v.
:func:`identify_closed_loop` runs the experiment on our simulated robot (nonlinear Drake
plant + computed-torque decoupler with its own model, sampled PD; the simulation of
:mod:`scara_drake.analysis.spectral`) with the report's gain choice: a small PD on the
identified joint (so the loop does not attenuate its excitation) and stiff ones on the
others (so they hold their configuration).

Eq. 4.3 assumes the continuous PD; the sampled loop differs by the hold (half a sample of
phase), so ``plant_eq_4_3`` deviates from ``plant`` at high frequency, while the indirect
estimate is exact for the sampled loop. Spectra: Welch, Hann windows, 50 % overlap; the
angle is pre-whitened by its second difference (an exact LTI operator, divided out
afterwards) so that the 1/s^2 slope does not leak through the window.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..analysis.spectral import interp_log, simulate_white_noise_run
from ..constants import SERVO_PERIOD_S
from ..parameters import REVOLUTE_JOINTS, ScaraParameters
from ..validators import number_or_nan
from .spectra import _joint_index

__all__ = ["ClosedLoopFRF", "closed_loop_frf", "identify_closed_loop"]


@dataclass(frozen=True, eq=False)
class ClosedLoopFRF:
    """Closed-loop estimate of one joint (eqs. 4.1-4.3), at ``freqs_hz``.

    ``sensitivity`` S = u/v; ``plant`` G = Phi_yv / Phi_uv [rad per unit of u];
    ``plant_eq_4_3`` (1/S - 1)/C when the PD (kp, kd) is known, else None;
    ``coherence_u`` / ``coherence_y``: squared coherence of u and y with v;
    ``bin_hz`` the Welch resolution, ``n_segments`` the averaged segments, ``joint`` the
    joint's name, ``max_deviation_rad`` (simulation only) the joint's largest excursion.
    """

    freqs_hz: np.ndarray
    sensitivity: np.ndarray
    plant: np.ndarray
    plant_eq_4_3: np.ndarray | None
    coherence_u: np.ndarray
    coherence_y: np.ndarray
    bin_hz: float
    n_segments: int
    joint: str = ""
    max_deviation_rad: float = math.nan


def _signal(name: str, x: Any) -> np.ndarray:
    arr = np.asarray(x, dtype=float)
    if arr.ndim != 1:
        raise ValueError(f"{name} must be a 1-D time series, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} has a non-finite value at sample "
                         f"{int(np.argmax(~np.isfinite(arr)))}")
    return arr


def closed_loop_frf(v: Any, u: Any, y: Any, *, sample_period: float, kp: float | None = None,
                    kd: float | None = None, nperseg: int = 4096,
                    freqs_hz: Any = None, prewhiten: bool = True,
                    joint: str = "") -> ClosedLoopFRF:
    """S, G and coherence from logged closed-loop data of one joint (eqs. 4.1-4.3).

    ``v`` the injected noise, ``u`` the decoupler's input (PD output + v), ``y`` the
    measured angle [rad], equal-length series at ``sample_period`` [s]; ``kp`` [1/s^2] and
    ``kd`` [1/s] the joint's PD for eq. 4.3 (optional). ``freqs_hz``: where to report
    (interpolated, log-magnitude and unwrapped phase); default the Welch bins from 2 bins
    up to 0.45 / sample_period.
    """
    import scipy.signal
    vv, uu, yy = _signal("v", v), _signal("u", u), _signal("y", y)
    if not (vv.size == uu.size == yy.size):
        raise ValueError(f"v, u and y must have equal lengths, got {vv.size}, {uu.size}, "
                         f"{yy.size}")
    T = number_or_nan(sample_period)
    if not (math.isfinite(T) and T > 0):
        raise ValueError(f"sample_period must be finite and > 0, got {sample_period!r}")
    pd = {}
    for name, val in (("kp", kp), ("kd", kd)):
        if val is not None:
            pd[name] = number_or_nan(val)
            if not math.isfinite(pd[name]):
                raise ValueError(f"{name} must be a finite number (the PD of eq. 4.3), got "
                                 f"{val!r}")
    if pd and not any(pd.values()):
        raise ValueError(f"kp and kd are both zero: eq. 4.3 divides by C = kp + j w kd, got "
                         f"kp = {kp!r}, kd = {kd!r}")
    if isinstance(nperseg, bool) or int(nperseg) != nperseg or nperseg < 16:
        raise ValueError(f"nperseg must be an integer >= 16, got {nperseg!r}")
    nperseg = int(nperseg)
    if vv.size < nperseg + 2:
        raise ValueError(f"too few samples: {vv.size} for segments of nperseg = {nperseg}")
    if not np.any(vv != 0):
        raise ValueError("v is zero: no excitation")
    if prewhiten:
        yw = yy[2:] - 2.0 * yy[1:-1] + yy[:-2]
        vv, uu = vv[2:], uu[2:]
    else:
        yw = yy - yy.mean()
    kw = dict(fs=1.0 / T, window="hann", nperseg=nperseg, noverlap=nperseg // 2,
              detrend="constant")
    fb, pvv = scipy.signal.csd(vv, vv, **kw)
    _, puv = scipy.signal.csd(vv, uu, **kw)
    _, pyv = scipy.signal.csd(vv, yw, **kw)
    _, puu = scipy.signal.csd(uu, uu, **kw)
    _, pyy = scipy.signal.csd(yw, yw, **kw)
    sel = slice(1, None)
    fb, pvv, puv, pyv, puu, pyy = (x[sel] for x in (fb, pvv, puv, pyv, puu, pyy))
    S = puv / pvv.real
    G = pyv / puv
    if prewhiten:
        G = G / (1.0 - np.exp(-2j * np.pi * fb * T)) ** 2
    with np.errstate(divide="ignore", invalid="ignore"):
        coh_u = np.clip(np.abs(puv) ** 2 / (pvv.real * puu.real), 0.0, 1.0)
        coh_y = np.clip(np.abs(pyv) ** 2 / (pvv.real * pyy.real), 0.0, 1.0)
    df = float(fb[1] - fb[0]) if fb.size > 1 else 1.0 / (nperseg * T)
    n_seg = 1 + (vv.size - nperseg) // (nperseg - nperseg // 2)
    if freqs_hz is None:
        keep = (fb >= 2 * df) & (fb <= 0.45 / T)
        f_out = fb[keep]
        S_o, G_o, cu, cy = S[keep], G[keep], coh_u[keep], coh_y[keep]
    else:
        f_out = np.asarray(freqs_hz, dtype=float)
        if f_out.ndim != 1 or f_out.size == 0 or not np.all(np.isfinite(f_out)) \
                or np.any(f_out < fb[0]) or np.any(f_out > fb[-1]):
            raise ValueError(f"freqs_hz must be 1-D within the Welch bins [{fb[0]:g}, "
                             f"{fb[-1]:g}] Hz")
        S_o = interp_log(fb, S, f_out)
        G_o = interp_log(fb, G, f_out)
        cu = np.interp(np.log(f_out), np.log(fb), coh_u)
        cy = np.interp(np.log(f_out), np.log(fb), coh_y)
    G43 = None
    if pd:
        C = pd.get("kp", 0.0) + 2j * np.pi * f_out * pd.get("kd", 0.0)
        G43 = (1.0 / S_o - 1.0) / C
    return ClosedLoopFRF(freqs_hz=f_out, sensitivity=S_o, plant=G_o, plant_eq_4_3=G43,
                         coherence_u=cu, coherence_y=cy, bin_hz=df, n_segments=int(n_seg),
                         joint=joint)


def identify_closed_loop(q: Sequence[float], *, joint: Any,
                         plant_params: ScaraParameters | None = None,
                         model_params: ScaraParameters | None = None,
                         pd_hz: float = 0.5, hold_pd_hz: float = 5.0,
                         pd_damping: float = 0.7, amplitude: float = 0.05,
                         duration: float = 16.0, settle: float = 2.0, seed: int = 0,
                         nperseg: int = 4096, freqs_hz: Any = None) -> ClosedLoopFRF:
    """Section 4.1's closed-loop identification of joint ``joint`` at configuration ``q``,
    on the simulated robot.

    The identified joint gets a small PD (natural frequency ``pd_hz``), the others stiff
    ones (``hold_pd_hz``) that hold them; seeded white noise of standard deviation
    ``amplitude`` [rad/s^2] enters the identified joint's decoupler input (eq. 4.1).
    ``plant_params`` is the true robot, ``model_params`` the decoupler's model (nominal
    and = plant when None). Returns :func:`closed_loop_frf` of the joint, G in
    rad / (rad/s^2) (1/s^2 with a perfect model; -71.93 dB at 10 Hz, section 6.1).
    """
    j = _joint_index(joint)
    q0 = np.asarray(q, dtype=float)
    if q0.shape != (3,) or not np.all(np.isfinite(q0)):
        raise ValueError(f"q must be 3 finite angles [rad], got {q!r}")
    # numbers as number_or_nan reads them: numpy scalars taken, a bool or text refused
    for name, val in (("pd_hz", pd_hz), ("hold_pd_hz", hold_pd_hz),
                      ("pd_damping", pd_damping), ("amplitude", amplitude),
                      ("duration", duration)):
        x = number_or_nan(val)
        if not (math.isfinite(x) and x > 0):
            raise ValueError(f"{name} must be a positive number, got {val!r}")
    pd_hz, hold_pd_hz, pd_damping, amplitude, duration = (
        float(pd_hz), float(hold_pd_hz), float(pd_damping), float(amplitude), float(duration))
    st = number_or_nan(settle)
    if not (math.isfinite(st) and 0 <= st < duration):
        raise ValueError(f"settle must lie in [0, duration), got {settle!r}")
    settle = st
    sd = number_or_nan(seed)
    if not (math.isfinite(sd) and sd == math.floor(sd) and sd >= 0):
        raise ValueError(f"seed must be an integer >= 0, got {seed!r}")
    plant = ScaraParameters.nominal() if plant_params is None else plant_params
    model = plant if model_params is None else model_params
    T = SERVO_PERIOD_S
    n = int(round(duration / T)) + 1
    v = np.zeros((n, 3))
    v[:, j] = amplitude * np.random.default_rng(int(seed)).standard_normal(n)
    f_pd = np.full(3, float(hold_pd_hz))
    f_pd[j] = float(pd_hz)
    _, v, u, y = simulate_white_noise_run(q0, plant, model, v, f_pd, float(pd_damping), T)
    start = int(round(settle / T))
    wd = 2 * math.pi * f_pd[j]
    out = closed_loop_frf(v[start:, j], u[start:, j], y[start:, j], sample_period=T,
                          kp=wd * wd, kd=2 * pd_damping * wd, nperseg=nperseg,
                          freqs_hz=freqs_hz, joint=REVOLUTE_JOINTS[j])
    dev = float(np.max(np.abs(y[start:, j] - q0[j])))
    return ClosedLoopFRF(**{**out.__dict__, "max_deviation_rad": dev})
