"""Issue 21's independent check: the calibrated twin's held-out numbers measured from outside.

Only the public API runs the twin (``calibration.twin_options()``, ``build_closed_loop``,
``simulate``, the result's ``t``, ``q``, ``q_ref``, ``qd_ref``; for Table I
``analysis.decoupled_plant`` / ``sampled_plant`` and the controller ``analysis.open_loop``
returns); every measure is this file's own, from the report's definitions, and none of
``scara_drake.calibration``'s or ``studies``' measurement helpers is imported:

* Table 6.4 (section 6.3): max |q_ref - q| in encoder counts (4e6 per rev) over the record
  (and, separately, while any command moves: the same for every motion here); settling
  from the first sample at which every joint's commanded velocity is zero (the motion's
  joints move in step, so for a single-axis motion it is the moved joint's) until
  |e| < 8e-5 rad ("until the error is smaller than 8e-5 rad") for the rest of the record;
  also the first entry into the band, the other reading of "until ... within".
* Table J.2 (App. J): decentralised PD, max |e| in counts during the motion.
* Table I (section 4.2): per joint the largest wd whose SISO sensitivity peak |1 / (1 + L_jj)|
  stays <= 6 dB in the four configurations with the MIMO loop stable; a 25-point log scan of
  0.2-8 times Table I's wd, then 12 bisection steps at the last passing point; for the
  observer-corrector the observer and corrector frequencies scale with wd (the observer
  "faster than the closed loop poles", 4.2.1); the twin's amplifier gain on the decoupler's
  torque (Ktau2dac_controller / Ktau2dac_amplifier) through ``decoupled_plant(dac_gain=)``:
  ``open_loop`` takes no amplifier gain, so its own sampled FRF (20000 log points, 0.5-499
  Hz) and closed-loop poles are computed here.

``PYTHONPATH=. python scripts/twin_outside.py`` prints ours (``calibration.evaluate``, the
numbers of ``studies.twin_validation()`` and docs/calibration.md) beside the outside
reading for every held-out target (and the fitted Table 6.4 motions); ``--no-table-i`` skips
the slowest part (about 2 min). tests/test_twin_outside.py pins the agreement.
"""

from __future__ import annotations

import argparse
import math
import sys

import numpy as np

from scara_drake import build_closed_loop, calibration, simulate
from scara_drake.analysis import decoupled_plant, open_loop, sampled_plant
from scara_drake.configurations import CONFIGURATIONS
from scara_drake.constants import COMPUTATION_DELAY_S, KTAU2DAC_FINAL
from scara_drake.gains import DECENTRALIZED_GAINS, FINAL_GAINS, REPORT_GAINS
from scara_drake.trajectory import PointToPoint

JOINTS = ("shoulder", "elbow", "wrist")
COUNTS_PER_RAD = 4_000_000 / (2 * math.pi)      # section 2.1
BAND_RAD = 8e-5                                  # sections 6.3, 6.4
TAIL_S = 2.0                                     # simulated after the stop (as the fit's)
MOVE_S = 2 * math.sqrt(math.pi / 10.0)           # a pi move at 10 rad/s, 10 rad/s^2
T = 1e-3


def _settle(t: np.ndarray, e: np.ndarray, i_stop: int) -> tuple[float | None, float | None]:
    """(stays inside, first entry) [s] from sample ``i_stop`` for |e| [rad]."""
    a = np.abs(e[i_stop:])
    outside = np.flatnonzero(a >= BAND_RAD)
    if outside.size == 0:
        stays = 0.0
    elif outside[-1] == a.size - 1:
        stays = None
    else:
        stays = float(t[i_stop + outside[-1] + 1] - t[i_stop])
    inside = np.flatnonzero(a < BAND_RAD)
    first = float(t[i_stop + inside[0]] - t[i_stop]) if inside.size else None
    return stays, first


def table_6_4(n: int, tail_s: float = TAIL_S) -> dict[str, dict[str, float | None]]:
    """Table 6.4 motion ``n`` on the twin (Table 6.1's final gains), measured here."""
    loop = build_closed_loop(outer_loop="pd", motion=n, gains=FINAL_GAINS,
                             **calibration.twin_options())
    r = simulate(loop, math.ceil(MOVE_S * 1000) / 1000 + 0.01 + tail_s)
    t, e, qd = r.t, r.q_ref - r.q, r.qd_ref
    moving = np.flatnonzero(np.any(qd != 0.0, axis=1))
    i_stop = int(moving[-1]) + 1                     # every command at rest from here
    if not r.status.completed or t[-1] - t[i_stop] < tail_s - 0.02:
        raise RuntimeError(f"motion {n}: {r.status}, record ends {t[-1] - t[i_stop]:.3f} s "
                           "after the stop")
    cut = np.searchsorted(t, t[i_stop] + tail_s + 1e-9)   # the same tail for every motion
    t, e = t[:cut], e[:cut]
    out = {}
    for j, name in enumerate(JOINTS):
        stays, first = _settle(t, e[:, j], i_stop)
        out[name] = {"error": float(np.max(np.abs(e[:, j]))) * COUNTS_PER_RAD,
                     "error_moving": float(np.max(np.abs(e[: i_stop + 1, j]))) * COUNTS_PER_RAD,
                     "settling": stays, "settling_first": first,
                     "t_stop": float(t[i_stop])}
    return out


J2_MOTIONS = {  # App. J: folded -> extended; three links 2 rad/s, 2 rad/s^2; two links 5, 10
    "three_link": PointToPoint((0.0,) * 3, (math.pi,) * 3, 2.0, 2.0, time_grid=T),
    "two_link": PointToPoint((0.0,) * 3, (0.0, math.pi, math.pi), 5.0, 10.0, time_grid=T),
}


def table_j2(case: str) -> dict[str, float]:
    """Table J.2 ``case`` on the twin: decentralised PD (Table J.1), max |e| [counts] while
    the reference moves."""
    loop = build_closed_loop(outer_loop="decentralized", motion=J2_MOTIONS[case],
                             gains=DECENTRALIZED_GAINS, error_bound_rad=0.5,
                             **calibration.twin_options())
    r = simulate(loop)
    if not r.status.completed:
        raise RuntimeError(f"J.2 {case}: {r.status}")
    e = np.abs(r.q_ref - r.q) * COUNTS_PER_RAD
    i_end = int(np.flatnonzero(np.any(r.qd_ref != 0.0, axis=1))[-1]) + 1
    return {name: float(np.max(e[: i_end + 1, j])) for j, name in enumerate(JOINTS)}


def _frf(m, z: np.ndarray) -> np.ndarray:
    eye = np.eye(m.A.shape[0])
    return np.array([m.C @ np.linalg.solve(zz * eye - m.A, m.B) + m.D for zz in z])


def _stable(p, c) -> bool:
    """Poles of u = C y, y = P u (C carries the loop's minus sign) inside the unit circle."""
    m = np.linalg.inv(np.eye(p.D.shape[0]) - c.D @ p.D)
    u_xp, u_xc = m @ c.D @ p.C, m @ c.C
    a = np.block([[p.A + p.B @ u_xp, p.B @ u_xc],
                  [c.B @ (p.C + p.D @ u_xp), c.A + c.B @ p.D @ u_xc]])
    return bool(np.max(np.abs(np.linalg.eigvals(a))) < 1.0)


def table_i(structure: str, n_freqs: int = 20000, joints=JOINTS) -> dict[str, float]:
    """Table I row ``structure`` on the twin: the largest wd per joint meeting the 6 dB rule."""
    opts = calibration.twin_options()
    g = np.asarray(KTAU2DAC_FINAL, dtype=float) / np.asarray(opts["ktau2dac_amplifier"])
    f = np.geomspace(0.5, 499.0, n_freqs)
    z = np.exp(2j * np.pi * f * T)
    plants = []
    for q in CONFIGURATIONS.values():
        p = sampled_plant(decoupled_plant(q, plant_params=opts["plant_params"],
                                          model_params=opts["model_params"],
                                          flexible=opts["flexible"], dac_gain=g),
                          T, COMPUTATION_DELAY_S)
        plants.append((p, _frf(p, z)))
    base = REPORT_GAINS[structure]
    scaled = ("wd_hz", "observer_hz", "corrector_hz") if structure == "observer_corrector" \
        else ("wd_hz",)

    def at(gains, j, wd):
        s = wd / base.wd_hz[j]
        kw = {}
        for field in scaled:
            x = list(getattr(gains, field))
            x[j] = getattr(base, field)[j] * s
            kw[field] = tuple(x)
        return gains.replace(**kw)

    def worst(gains, j):
        c = open_loop(CONFIGURATIONS["folded"], outer_loop=structure, gains=gains,
                      flexible=False, freqs_hz=[1.0, 2.0], solve_crossings=False).controller
        cf, w = _frf(c, z), -math.inf
        for p, pf in plants:
            if not _stable(p, c):
                return math.inf
            s = 1.0 / (1.0 - np.einsum("fk,fk->f", cf[:, j, :], pf[:, :, j]))
            w = max(w, 20 * math.log10(float(np.max(np.abs(s)))))
        return w

    gains, out = base, {}
    for j, name in enumerate(JOINTS):
        if name not in joints:
            continue
        grid = base.wd_hz[j] * np.geomspace(0.2, 8.0, 25)
        ok = [worst(at(gains, j, w), j) <= 6.0 for w in grid]
        if not any(ok):
            out[name] = math.nan
            continue
        i = max(k for k, o in enumerate(ok) if o)
        lo, hi = grid[i], grid[min(i + 1, grid.size - 1)]
        for _ in range(12):
            mid = math.sqrt(lo * hi)
            lo, hi = (mid, hi) if worst(at(gains, j, mid), j) <= 6.0 else (lo, mid)
        gains, out[name] = at(gains, j, lo), lo
    return out


def outside_values(table_i_rows: bool = True) -> dict[str, float]:
    """Every held-out target (and the fitted Table 6.4 motions), measured here, by name."""
    out: dict[str, float] = {}
    for n in (1, 3, 4, 5, 6, 7, 8):
        for name, m in table_6_4(n).items():
            out[f"table_6_4.m{n}.{name}.error"] = m["error"]
            out[f"table_6_4.m{n}.{name}.settling"] = math.inf if m["settling"] is None \
                else m["settling"]
            out[f"first_entry.m{n}.{name}"] = math.inf if m["settling_first"] is None \
                else m["settling_first"]
    for case in ("three_link", "two_link"):
        for name, x in table_j2(case).items():
            if case == "three_link" or name != "shoulder":
                out[f"table_j2.{case}.{name}.error"] = x
    if table_i_rows:
        for s in ("pd_lowpass", "observer_corrector"):
            for name, x in table_i(s).items():
                out[f"table_i.{s}.{name}.wd"] = x
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--no-table-i", action="store_true", help="skip Table I (the slow part)")
    a = ap.parse_args(argv)
    outside = outside_values(not a.no_table_i)
    names = [k for k in outside if not k.startswith("first_entry")]
    ours = calibration.evaluate(calibration.targets_named(names), calibration.twin_values())
    print(f"{'target':42s} {'ours':>10s} {'outside':>10s} {'first entry':>12s}")
    worst = 0.0
    for k in names:
        o, x = ours[k], outside[k]
        fe = outside.get("first_entry." + k.split(".", 1)[1].rsplit(".", 1)[0]) \
            if k.endswith("settling") else None
        rel = abs(o - x) if k.endswith("settling") else abs(o / x - 1)
        worst = max(worst, rel) if not k.endswith("settling") else worst
        print(f"{k:42s} {o:10.4g} {x:10.4g} {'' if fe is None else f'{fe:12.3f}'}"
              f"{'  DIFFERS' if rel > (1e-9 if k.endswith('settling') else 5e-3) else ''}")
    print(f"largest relative difference of a non-settling target: {worst:.2e}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
