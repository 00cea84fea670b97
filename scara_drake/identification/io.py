"""Reading users' identification data from CSV files (runs for eq. 2.5, spectra for 2.6).

Both formats have a header row; lines starting with ``#`` are comments; values are SI.

Run file (:func:`load_run_csv`, for :func:`~.least_squares.estimate_base_parameters`)
    ``t_s``, ``q_shoulder_rad``, ``q_elbow_rad``, ``q_wrist_rad`` (measured angles),
    ``tau_shoulder_Nm``, ``tau_elbow_Nm``, ``tau_wrist_Nm`` (applied torques). These are
    the names ``scara-drake simulate --csv`` writes, so a simulated run reads back as is;
    other columns are ignored.
Spectra file (:func:`load_spectra_csv`, for :func:`~.spectra.fit_spectra`)
    ``joint`` (shoulder / elbow / wrist or 1-3), ``q_shoulder_rad``, ``q_elbow_rad``,
    ``q_wrist_rad`` (the clamped configuration), ``freq_hz``, and the FRF torque [N m] ->
    angle [rad] as ``re``, ``im`` or as ``magnitude_db``, ``phase_deg`` (App. H);
    optionally ``coherence``. Consecutive rows with the same joint and configuration form
    one measurement.

Errors are ``ValueError`` with one line naming the file, the column and the row: missing
columns, a column named twice (which one is meant?), cells that are not numbers, NaN /
inf, too few rows, and in a run file a ``t_s`` that does not increase (decreasing or
repeated times).
"""

from __future__ import annotations

import csv
import math
import os
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from ..parameters import REVOLUTE_JOINTS
from .spectra import SpectrumMeasurement, frf_from_magnitude_phase, velocity_to_position_frf

__all__ = ["RUN_CSV_COLUMNS", "SPECTRA_CSV_COLUMNS", "load_run_csv", "load_spectra_csv",
           "run_csv_columns"]

#: Columns of a run file.
RUN_CSV_COLUMNS: tuple[str, ...] = ("t_s",) + tuple(f"q_{j}_rad" for j in REVOLUTE_JOINTS) \
    + tuple(f"tau_{j}_Nm" for j in REVOLUTE_JOINTS)
#: Required columns of a spectra file (plus re, im or magnitude_db, phase_deg).
SPECTRA_CSV_COLUMNS: tuple[str, ...] = ("joint",) + tuple(f"q_{j}_rad" for j in REVOLUTE_JOINTS) \
    + ("freq_hz",)


def _read_csv(path: str | os.PathLike) -> tuple[list[str], list[list[str]]]:
    p = Path(path)
    if not p.is_file():
        raise FileNotFoundError(f"data file not found: {str(p)!r}")
    try:
        with p.open(newline="") as fh:
            rows = [r for r in csv.reader(fh) if r and not r[0].lstrip().startswith("#")]
    except (OSError, UnicodeDecodeError, csv.Error) as err:
        raise ValueError(f"{p}: cannot read as CSV: {err}") from None
    if not rows:
        raise ValueError(f"{p}: the file is empty")
    header = [h.strip() for h in rows[0]]
    twice = sorted({h for h in header if h and header.count(h) > 1})
    if twice:
        raise ValueError(f"{p}: column(s) {', '.join(twice)} appear more than once in the "
                         "header; keep one of each")
    return header, rows[1:]


def _require(header: list[str], needed: Sequence[str], path) -> None:
    missing = [c for c in needed if c not in header]
    if missing:
        raise ValueError(f"{path}: missing column(s) {', '.join(missing)} (the file has: "
                         f"{', '.join(header)})")


def _numbers(header: list[str], rows: list[list[str]], name: str, path) -> np.ndarray:
    k = header.index(name)
    out = np.empty(len(rows))
    for i, r in enumerate(rows):
        cell = r[k].strip() if k < len(r) else ""
        try:
            v = float(cell)
        except ValueError:
            raise ValueError(f"{path}: row {i + 2}, column {name}: not a number: {cell!r}") \
                from None
        if not math.isfinite(v):
            raise ValueError(f"{path}: row {i + 2}, column {name}: non-finite value {cell!r}")
        out[i] = v
    return out


def _increasing(t: np.ndarray, path) -> None:
    """``t_s`` strictly increases; a decreasing or repeated time names its row."""
    dt = np.diff(t)
    if np.all(dt > 0):
        return
    k = int(np.argmax(dt <= 0))
    if np.all(dt < 0):
        raise ValueError(f"{path}: column t_s is decreasing ({t[0]:g} s to {t[-1]:g} s); the "
                         "samples must be in increasing time")
    what = "repeats" if dt[k] == 0 else "decreases"
    raise ValueError(f"{path}: column t_s {what} at row {k + 3} ({t[k]:g} s, then "
                     f"{t[k + 1]:g} s); the samples must be in increasing time")


def run_csv_columns(joints: Sequence[str] = REVOLUTE_JOINTS) -> tuple[str, ...]:
    """The columns of a run file for ``joints`` (the SCARA's three by default; an arm's
    ``joint_names``): ``t_s``, ``q_<joint>_rad``, ``tau_<joint>_Nm``."""
    names = tuple(str(j) for j in joints)
    return ("t_s",) + tuple(f"q_{j}_rad" for j in names) + tuple(f"tau_{j}_Nm" for j in names)


def load_run_csv(path: str | os.PathLike, *, joints: Sequence[str] = REVOLUTE_JOINTS
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(t [s] (N,), q [rad] (N, n), tau [N m] (N, n))`` from a run file (module docstring),
    n = len(joints): the SCARA's three, or an arm's ``joint_names`` (issue 23; what
    ``scara-drake simulate --arm FILE --csv`` writes; SI, so m and N on a prismatic joint
    under the same column names)."""
    header, rows = _read_csv(path)
    columns = run_csv_columns(joints)
    _require(header, columns, path)
    if len(rows) < 3:
        raise ValueError(f"{path}: too few samples: {len(rows)} rows")
    cols = {c: _numbers(header, rows, c, path) for c in columns}
    t = cols["t_s"]
    _increasing(t, path)
    q = np.stack([cols[f"q_{j}_rad"] for j in joints], axis=1)
    tau = np.stack([cols[f"tau_{j}_Nm"] for j in joints], axis=1)
    return t, q, tau


def load_spectra_csv(path: str | os.PathLike, *, velocity_sample_rate_hz: float | None = None
                     ) -> list[SpectrumMeasurement]:
    """Clamped-joint FRFs from a spectra file (module docstring).

    ``velocity_sample_rate_hz``: the file holds the firmware's velocity spectra "per
    sample" at this rate; they are converted to position (App. L, L.1-L.2).
    """
    header, rows = _read_csv(path)
    _require(header, SPECTRA_CSV_COLUMNS, path)
    if "re" in header or "im" in header:
        _require(header, ("re", "im"), path)
        G = _numbers(header, rows, "re", path) + 1j * _numbers(header, rows, "im", path)
    elif "magnitude_db" in header or "phase_deg" in header:
        _require(header, ("magnitude_db", "phase_deg"), path)
        G = frf_from_magnitude_phase(_numbers(header, rows, "magnitude_db", path),
                                     _numbers(header, rows, "phase_deg", path))
    else:
        raise ValueError(f"{path}: missing column(s): the FRF as re, im or as magnitude_db, "
                         f"phase_deg (the file has: {', '.join(header)})")
    if len(rows) < 3:
        raise ValueError(f"{path}: too few samples: {len(rows)} rows (at least 3 frequencies "
                         f"per measurement)")
    k_joint = header.index("joint")
    joints = [r[k_joint].strip() if k_joint < len(r) else "" for r in rows]
    q = np.stack([_numbers(header, rows, c, path) for c in SPECTRA_CSV_COLUMNS[1:4]], axis=1)
    f = _numbers(header, rows, "freq_hz", path)
    coh = _numbers(header, rows, "coherence", path) if "coherence" in header else None
    out: list[SpectrumMeasurement] = []
    start = 0
    for k in range(1, len(rows) + 1):
        if k < len(rows) and joints[k] == joints[start] and np.array_equal(q[k], q[start]):
            continue
        sl = slice(start, k)
        try:
            Gk = G[sl]
            if velocity_sample_rate_hz is not None:
                Gk = velocity_to_position_frf(Gk, f[sl], sample_rate_hz=velocity_sample_rate_hz)
            out.append(SpectrumMeasurement(joints[start], q[start], f[sl], Gk,
                                           None if coh is None else coh[sl],
                                           name=f"rows {start + 2}-{k + 1}"))
        except ValueError as err:
            raise ValueError(f"{path}: rows {start + 2}-{k + 1}: {err}") from None
        start = k
    return out
