"""Base parameters from clamped-joint spectra (report section 2.3, eqs. 2.6-2.7, App. H, L).

With the brakes of the other joints closed, joint i of the arm is a single inertia
``J_i = M_ii(q)`` (eq. 2.6): its torque-to-angle FRF is ``1 / (J_i s^2)`` at low
frequency, below the resonances. Measuring it in several configurations gives linear
equations in the base parameters (eq. 2.6):

    I11 = a1 + a5 + a6 - 2 a2 cos q2 + 2 a3 cos(q2 + q3) - 2 a4 cos q3
    I22 = a5 + a6 - 2 a4 cos q3
    I33 = a6

:func:`fit_spectra` fits ``J`` to each measurement's low-frequency band
(:func:`inertia_from_frf`) and solves these equations for a1..a6 by weighted least
squares over all measurements.

Which configurations determine what
-----------------------------------
The report's five measurements (eq. 2.7) are J_A (wrist, any q), J_B / J_C (elbow at
q3 = 0 / pi) and J_D / J_E (shoulder at q2 = q3 = pi / 0). They give five equations for
six unknowns: both shoulder configurations have cos(q2 + q3) = 1, so a1 and a3 enter only
as a1 + 2 a3 (null direction a1 : a3 = -2 : 1). The report closes the gap with
a3 = a4 (both are m3 L3 R_i and R1 = R2); :func:`fit_spectra` imposes the general
``a3 R2 = a4 R1`` (``r1_over_r2``) ONLY when the measurements leave exactly that gap, and
says so (``constraint``). A shoulder measurement with cos(q2 + q3) != 1 whose
(1, cos q2, cos(q2 + q3)) is independent of the other shoulder configurations' -- for
instance q = [0, 0, pi] (folded elbow, extended wrist) -- separates a3 from a4 and no
constraint is used.

eq. 2.7 as printed gives ``a2 = (J_D - J_E)/4 - 4 a4``; J_D - J_E = 4 a2 + 4 a4, so the
correct closed form is ``a2 = (J_D - J_E)/4 - a4`` (:func:`report_eq_2_7`).

Data conversions
----------------
App. H: the firmware delivers magnitude [dB] and phase [deg]; :func:`frf_from_magnitude_phase`
makes the complex ``a + bi`` form. App. L: its swept sine measures the VELOCITY "per
sample"; :func:`scara_drake.analysis.units.velocity_to_position_frf` (re-exported here)
converts it to position. :func:`scara_drake.identification.io.load_spectra_csv` reads
measurements from a CSV file.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..analysis.units import from_db, velocity_to_position_frf
from ..dynamics import mass_matrix
from ..parameters import REVOLUTE_JOINTS
from ..validators import as_float_array
from .model import BPS_NAMES, as_bps

__all__ = [
    "DEFAULT_BAND_HZ",
    "REPORT_SPECTRA_CONFIGURATIONS",
    "SpectraFit",
    "SpectrumMeasurement",
    "fit_spectra",
    "frf_from_magnitude_phase",
    "inertia_from_frf",
    "InertiaFit",
    "report_eq_2_7",
    "velocity_to_position_frf",
]

#: Low-frequency band [Hz] of the 1/(J s^2) fit: below the first resonance (27 Hz for the
#: elbow in our flexible model, section 2.4) and above the lowest Welch bins.
DEFAULT_BAND_HZ: tuple[float, float] = (1.0, 8.0)

_PI = math.pi
#: The five measurements of eq. 2.7: name -> (joint, q [rad]); J_A's q is arbitrary.
REPORT_SPECTRA_CONFIGURATIONS: dict[str, tuple[str, tuple[float, float, float]]] = {
    "J_A": ("wrist", (0.0, 0.0, 0.0)),
    "J_B": ("elbow", (0.0, 0.0, 0.0)),
    "J_C": ("elbow", (0.0, 0.0, _PI)),
    "J_D": ("shoulder", (0.0, _PI, _PI)),
    "J_E": ("shoulder", (0.0, 0.0, 0.0)),
}


def _joint_index(joint: Any) -> int:
    if isinstance(joint, str):
        name = joint.strip().lower()
        if name in REVOLUTE_JOINTS:
            return REVOLUTE_JOINTS.index(name)
        if name in ("1", "2", "3"):
            return int(name) - 1
    elif isinstance(joint, int | np.integer) and not isinstance(joint, bool) \
            and 0 <= int(joint) <= 2:
        return int(joint)
    raise ValueError(f"joint must be 'shoulder', 'elbow', 'wrist' or 0-2, got {joint!r}")


@dataclass(frozen=True, eq=False)
class SpectrumMeasurement:
    """One clamped-joint FRF (section 2.3): torque [N m] -> angle [rad] of ``joint``.

    ``joint``: "shoulder" / "elbow" / "wrist" (or 0-2); ``q``: the configuration [rad]
    with the other joints clamped; ``freqs_hz`` (n,) increasing and positive; ``frf`` (n,)
    complex [rad / (N m)]; ``coherence`` (n,) in [0, 1], optional (weights the fit);
    ``name`` a label.
    """

    joint: Any
    q: Any
    freqs_hz: Any
    frf: Any
    coherence: Any = None
    name: str = ""

    def __post_init__(self) -> None:
        j = _joint_index(self.joint)
        object.__setattr__(self, "joint", REVOLUTE_JOINTS[j])
        q = np.array(self.q, dtype=float)
        if q.shape != (3,) or not np.all(np.isfinite(q)):
            raise ValueError(f"SpectrumMeasurement.q must be 3 finite angles [rad], got "
                             f"{np.ravel(q).tolist()}")
        f = np.array(self.freqs_hz, dtype=float)
        G = np.array(self.frf, dtype=complex)
        if f.ndim != 1 or f.size < 2 or G.shape != f.shape:
            raise ValueError(f"SpectrumMeasurement: freqs_hz and frf must be 1-D of equal "
                             f"length >= 2, got {f.shape} and {G.shape}")
        if not (np.all(np.isfinite(f)) and np.all(f > 0) and np.all(np.diff(f) > 0)):
            raise ValueError("SpectrumMeasurement.freqs_hz must be finite, positive and "
                             "increasing")
        if not np.all(np.isfinite(G)):
            k = int(np.argmax(~np.isfinite(G)))
            raise ValueError(f"SpectrumMeasurement.frf has a non-finite value at "
                             f"{f[k]:g} Hz")
        if self.coherence is not None:
            c = np.array(self.coherence, dtype=float)
            if c.shape != f.shape or not np.all(np.isfinite(c)) or np.any(c < 0) \
                    or np.any(c > 1):
                raise ValueError("SpectrumMeasurement.coherence must have one value in "
                                 "[0, 1] per frequency")
            c.setflags(write=False)
            object.__setattr__(self, "coherence", c)
        for name, arr in (("q", q), ("freqs_hz", f), ("frf", G)):
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)

    @property
    def joint_index(self) -> int:
        return REVOLUTE_JOINTS.index(self.joint)


@dataclass(frozen=True)
class InertiaFit:
    """Low-frequency fit ``|G| = 1 / (J w^2) (1 + beta w^2)`` of one FRF.

    ``inertia`` J [kg m^2] and its standard error ``std``; ``compliance`` beta [s^2] (the
    quasi-static share of resonances above the band); ``slope`` the log-log slope of |G|
    in the band (-2 for a position FRF); ``n_points`` used.
    """

    inertia: float
    std: float
    compliance: float
    slope: float
    n_points: int


def _frf_arguments(freqs_hz: Any, frf: Any, coherence: Any
                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """inertia_from_frf's arrays: f and frf 1-D of one length and finite, the coherence a
    number or one per frequency in [0, 1] (a magnitude-squared coherence)."""
    f = as_float_array(freqs_hz, "freqs_hz")
    try:
        G = np.asarray(frf, dtype=complex)
    except (TypeError, ValueError):
        raise ValueError(f"frf must be complex numbers, got {frf!r}") from None
    if f.ndim != 1 or not np.all(np.isfinite(f)):
        raise ValueError(f"freqs_hz must be a 1-D array of finite frequencies [Hz], got "
                         f"shape {f.shape}")
    if G.shape != f.shape or not np.all(np.isfinite(G)):
        raise ValueError(f"frf must be finite with one value per frequency (shape "
                         f"{f.shape}), got shape {G.shape}")
    if coherence is None:
        return f, G, None
    c = as_float_array(coherence, "coherence")
    if c.ndim != 0 and c.shape != f.shape:
        raise ValueError(f"coherence must be a number or one value per frequency (shape "
                         f"{f.shape}), got shape {c.shape}")
    if not np.all((c >= 0) & (c <= 1)):
        bad = c if c.ndim == 0 else c[~((c >= 0) & (c <= 1))][0]
        raise ValueError(f"coherence must lie in [0, 1] (a magnitude-squared coherence), "
                         f"got {float(bad)!r}")
    return f, G, np.broadcast_to(c, f.shape)


def inertia_from_frf(freqs_hz: Any, frf: Any, *, band_hz: Sequence[float] = DEFAULT_BAND_HZ,
                     coherence: Any = None, compliance: bool = True) -> InertiaFit:
    """Fit the rigid line 1/(J s^2) to the low-frequency band of a torque -> angle FRF.

    ``x = 1 / (|G| w^2)`` is ``J`` for a rigid inertia; resonances above the band add a
    quasi-static compliance, ``|G| w^2 = (1 + beta w^2) / J``, fitted with ``compliance``.
    Least squares on ``|G| w^2`` with weights ``coherence / (1 - coherence)`` (the inverse
    relative variance of an FRF estimate; uniform without coherence). The standard error
    comes from the scatter about the fit.

    Raises ``ValueError`` naming the argument when ``freqs_hz``, ``frf`` or ``coherence``
    are not finite, of different lengths, or the coherence lies outside [0, 1]; when
    fewer than 3 points lie in the band, or when |G| falls like
    1/f (slope about -1): a velocity FRF, to be converted with
    :func:`velocity_to_position_frf` first (App. L).
    """
    f, G, coh = _frf_arguments(freqs_hz, frf, coherence)
    lo, hi = (float(x) for x in band_hz)
    if not (0 < lo < hi):
        raise ValueError(f"band_hz must be (low, high) with 0 < low < high, got {band_hz!r}")
    sel = (f >= lo) & (f <= hi) & (np.abs(G) > 0)
    if np.count_nonzero(sel) < 3:
        raise ValueError(f"fewer than 3 frequencies of the FRF lie in the band {lo:g}-{hi:g} "
                         f"Hz (the FRF covers {f.min():g}-{f.max():g} Hz)")
    w = 2 * math.pi * f[sel]
    mag = np.abs(G[sel])
    slope = float(np.polyfit(np.log(f[sel]), np.log(mag), 1)[0])
    if not -2.6 < slope < -1.4:
        hint = (" -- a velocity FRF? convert it with velocity_to_position_frf (App. L)"
                if -1.4 <= slope < -0.5 else "")
        raise ValueError(f"the FRF's magnitude falls with slope {slope:.2f} in {lo:g}-{hi:g} "
                         f"Hz; a clamped joint's torque -> angle FRF falls with -2 (1/(J s^2))"
                         + hint)
    y = mag * w ** 2                                   # = (1 + beta w^2) / J
    if coherence is None:
        wt = np.ones_like(y)
    else:
        c = np.minimum(coh[sel], 1.0 - 1e-9)
        wt = c / (1.0 - c)
        if not np.any(wt > 0):
            raise ValueError(f"the coherence is zero throughout the band {lo:g}-{hi:g} Hz")
    X = np.stack([np.ones_like(w), w ** 2], axis=1) if compliance else np.ones((w.size, 1))
    sw = np.sqrt(wt)
    coef, *_ = np.linalg.lstsq(X * sw[:, None], y * sw, rcond=None)
    r = (y - X @ coef) * sw
    dof = max(w.size - X.shape[1], 1)
    s2 = float(r @ r) / dof
    cov = s2 * np.linalg.inv((X * sw[:, None]).T @ (X * sw[:, None]))
    inv_j = float(coef[0])
    if inv_j <= 0:
        raise ValueError("the low-frequency fit gives a non-positive inertia; widen or lower "
                         "band_hz")
    J = 1.0 / inv_j
    std = float(math.sqrt(max(cov[0, 0], 0.0))) * J * J
    beta = float(coef[1] / coef[0]) if compliance else 0.0
    return InertiaFit(inertia=J, std=std, compliance=beta, slope=slope,
                      n_points=int(w.size))


def _design_row(joint: int, q: np.ndarray) -> np.ndarray:
    """d M_ii / d a at q (M is linear in a): the row of eq. 2.6."""
    return np.array([mass_matrix(q, np.eye(6)[k])[joint, joint] for k in range(6)])


@dataclass(frozen=True, eq=False)
class SpectraFit:
    """Result of :func:`fit_spectra`.

    ``bps`` a1..a6 [kg m^2] with standard errors ``std`` (propagated from the inertias'
    errors) and ``covariance``; ``inertias`` the per-measurement :class:`InertiaFit`;
    ``predicted`` the inertias the fitted bps give back; ``constraint`` None or the
    constraint the fit needed ("a3 R2 = a4 R1 with R1/R2 = ..."); ``rank`` of the
    measurement design (6 when the measurements alone determine a1..a6).
    """

    bps: np.ndarray
    std: np.ndarray
    covariance: np.ndarray
    inertias: tuple[InertiaFit, ...]
    predicted: np.ndarray
    constraint: str | None
    rank: int
    measurements: tuple[SpectrumMeasurement, ...] = field(repr=False)

    def relative_error(self, truth: Any) -> np.ndarray:

        a = as_bps(truth, "truth")
        return (self.bps - a) / a

    def table(self) -> list[dict[str, Any]]:
        """One row per measurement: joint, q, fitted J, its error, the J the bps predict."""
        return [{"name": m.name, "joint": m.joint, "q_rad": m.q.tolist(),
                 "inertia": fit.inertia, "std": fit.std, "predicted": float(p),
                 "compliance_s2": fit.compliance}
                for m, fit, p in zip(self.measurements, self.inertias, self.predicted,
                                     strict=True)]

    def as_dict(self) -> dict[str, Any]:
        return {"bps": dict(zip(BPS_NAMES, self.bps.tolist(), strict=True)),
                "std": dict(zip(BPS_NAMES, self.std.tolist(), strict=True)),
                "constraint": self.constraint, "rank": self.rank,
                "measurements": self.table()}


def _column_scaled(X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``X`` with unit columns, and the columns' norms.

    A column below 1e-12 of the largest is rounding (``cos(pi / 2)`` = 6e-17 in eq. 2.6's
    row), not a measured dependence: it is set to zero rather than scaled up to a unit one,
    and its scale is the largest norm, so that a null direction's coefficients in physical
    units (n / scale) keep the sizes of the scaled ones.
    """
    norms = np.linalg.norm(X, axis=0)
    top = max(float(np.max(norms, initial=0.0)), 1e-300)
    real = norms > 1e-12 * top
    scale = np.where(real, norms, top)
    return np.where(real, X, 0.0) / scale, scale


def _null_names(XT: np.ndarray, T: np.ndarray, tol: float) -> tuple[list[str], str]:
    """The parameters a1..a6 = T b that the design ``XT`` (in b) leaves undetermined.

    a_i = T_i b is determined exactly when T_i lies in the row space of XT, that is when
    every null direction n of XT has (T n)_i = 0. Column scaling keeps which coefficients
    of a null direction are zero, so they are read in the column-scaled design (singular
    values below ``tol`` times the largest, as the rank test of :func:`fit_spectra`) and
    mapped through the pattern of T; the refusal names every a_i not determined and prints
    up to three null directions T n in a1..a6 (each scaled to a largest coefficient of +1).
    """
    scaled, scale = _column_scaled(XT)
    _, s, Vt = np.linalg.svd(scaled)
    s_full = np.r_[s, np.zeros(XT.shape[1] - s.size)]
    null = Vt[s_full < tol * max(s_full[0], 1e-300)]
    open_b = np.any(np.abs(null) > 1e-6 * np.max(np.abs(null), axis=1, keepdims=True), axis=0)
    undetermined = (T != 0) @ open_b
    names = [BPS_NAMES[i] for i in np.nonzero(undetermined)[0]]
    combos = []
    for n in null[:3]:
        v = T @ (n / scale)
        v = v / v[np.argmax(np.abs(v))]
        combos.append(" ".join(f"{c:+.3g} {BPS_NAMES[i]}" for i, c in enumerate(v)
                               if abs(c) > 1e-6))
    return names, "; ".join(combos)


def fit_spectra(measurements: Sequence[SpectrumMeasurement], *,
                band_hz: Sequence[float] = DEFAULT_BAND_HZ, r1_over_r2: float = 1.0,
                compliance: bool = True, rank_tol: float = 1e-9) -> SpectraFit:
    """Base parameters a1..a6 from clamped-joint spectra (eqs. 2.6-2.7).

    Each measurement's inertia J_i (with standard error sigma_i) is fitted in ``band_hz``
    (:func:`inertia_from_frf`); a1..a6 then solve ``row(q_i) a = J_i`` (eq. 2.6) by least
    squares weighted with 1/sigma_i. When the measurements leave exactly the a1 / a3 gap of
    the report's five configurations, ``a3 R2 = a4 R1`` (``r1_over_r2`` = R1/R2, 1 on this
    robot; the report's a3 = a4) is imposed and named in ``constraint``; any other gap
    raises ``ValueError`` naming the undetermined parameters. See the module docstring.
    """
    ms = tuple(measurements)
    if not ms:
        raise ValueError("fit_spectra needs at least one SpectrumMeasurement")
    for k, m in enumerate(ms):
        if not isinstance(m, SpectrumMeasurement):
            raise ValueError(f"measurement {k} must be a SpectrumMeasurement, got "
                             f"{type(m).__name__}")
    ratio = float(r1_over_r2)
    if not (math.isfinite(ratio) and ratio > 0):
        raise ValueError(f"r1_over_r2 must be finite and > 0, got {r1_over_r2!r}")
    fits = []
    for m in ms:
        try:
            fits.append(inertia_from_frf(m.freqs_hz, m.frf, band_hz=band_hz,
                                         coherence=m.coherence, compliance=compliance))
        except ValueError as err:
            label = m.name or f"{m.joint} at q = {np.round(m.q, 4).tolist()}"
            raise ValueError(f"measurement {label}: {err}") from None
    J = np.array([f.inertia for f in fits])
    sig = np.array([f.std for f in fits])
    floor = 1e-9 * float(np.max(J))
    sig = np.maximum(sig, floor)              # noise-free data: equal weights, not infinite
    X = np.stack([_design_row(m.joint_index, m.q) for m in ms])
    W = 1.0 / sig
    Xw, yw = X * W[:, None], J * W
    rank = int(np.linalg.matrix_rank(_column_scaled(Xw)[0], tol=rank_tol * 10))
    constraint = None
    if rank == 6:
        T = np.eye(6)
    else:
        # a3 = ratio * a4: substitute, five unknowns (a1, a2, a4, a5, a6)
        T = np.zeros((6, 5))
        T[[0, 1, 3, 4, 5], [0, 1, 2, 3, 4]] = 1.0
        T[2, 2] = ratio
        XT = Xw @ T
        if np.linalg.matrix_rank(_column_scaled(XT)[0], tol=rank_tol * 10) < 5:
            names, combos = _null_names(XT, T, rank_tol * 10)
            raise ValueError(
                f"the measurements do not determine {', '.join(names) or 'a1..a6'} even with "
                f"a3 R2 = a4 R1 (design rank {rank} of 6; undetermined: {combos}). The "
                f"report's five configurations J_A..J_E need the wrist, the elbow at "
                f"q3 = 0 and pi, and the shoulder at q2 = q3 = 0 and pi")
        constraint = f"a3 R2 = a4 R1 (R1/R2 = {ratio:g}): the measurements leave a1 / a3 open"
    XT = Xw @ T
    bT, *_ = np.linalg.lstsq(XT, yw, rcond=None)
    bps = T @ bT
    covT = np.linalg.inv(XT.T @ XT)          # sigma_i are the inertias' standard errors
    cov = T @ covT @ T.T
    std = np.sqrt(np.clip(np.diag(cov), 0.0, None))
    return SpectraFit(bps=bps, std=std, covariance=cov, inertias=tuple(fits),
                      predicted=X @ bps, constraint=constraint, rank=rank, measurements=ms)


def report_eq_2_7(J_A: float, J_B: float, J_C: float, J_D: float, J_E: float) -> np.ndarray:
    """The closed form of eq. 2.7 with a3 = a4 (a2 corrected: (J_D - J_E)/4 - a4).

    Returns a1..a6 from the five inertias of :data:`REPORT_SPECTRA_CONFIGURATIONS`.
    """
    a6 = J_A
    a4 = (J_C - J_B) / 4.0
    a5 = J_B - a6 + 2.0 * a4
    a3 = a4
    a2 = (J_D - J_E) / 4.0 - a4
    a1 = J_E + 2.0 * a4 + 2.0 * a2 - 2.0 * a3 - a5 - a6
    return np.array([a1, a2, a3, a4, a5, a6])


def frf_from_magnitude_phase(magnitude_db: Any, phase_deg: Any) -> np.ndarray:
    """App. H: magnitude [dB] and phase [deg] to the complex form ``a + bi``."""
    m = np.asarray(magnitude_db, dtype=float)
    p = np.asarray(phase_deg, dtype=float)
    if m.shape != p.shape:
        raise ValueError(f"magnitude_db and phase_deg must have the same shape, got {m.shape} "
                         f"and {p.shape}")
    return from_db(m) * np.exp(1j * np.radians(p))
