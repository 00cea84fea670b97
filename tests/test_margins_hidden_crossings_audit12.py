"""Audit 12: crossings that hide inside one grid segment (analysis.hidden_crossings, used by
analysis.margins.refine_crossings), against an independent reference: a dense (1e5-point)
log sample of the exact loop, each sign change bisected on it. Before the fix a lightly
damped mode that lifted |L| through 0 dB between two grid points both below 0 dB (or
swung the phase through -180 + k 360 between two points on one side) was unseen: its two
crossings missing and the delay margin they set 7x too large."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.optimize import brentq, minimize_scalar

from scara_drake.analysis import open_loop
from scara_drake.analysis.loops import _diagonal_loop
from scara_drake.analysis.margins import loop_margins, refine_crossings
from scara_drake.calibration import twin_loop_options

T = 1e-3


def _pd_loop(modes, k_delay, fc, lowpass_hz=None, kd_scale=1.0):
    """PD (+ first-order lowpass) at 1 kHz on 1/s^2 with modes (f, zeta, participation),
    behind the ZOH and k_delay samples."""
    wc = 2 * math.pi * fc
    kp, kd = wc ** 2 / 3, 2 * wc / math.sqrt(3) * kd_scale

    def L(f):
        s = 2j * math.pi * np.asarray(f, dtype=float)
        z = np.exp(s * T)
        G = 1 / s ** 2
        for fn, zeta, p in modes:
            wn = 2 * math.pi * fn
            G = G * (1 + p * s * s / (s * s + 2 * zeta * wn * s + wn * wn))
        C = kp + kd * (1 - 1 / z) / T
        if lowpass_hz is not None:
            a = math.exp(-2 * math.pi * lowpass_hz * T)
            C = C * (1 - a) / (1 - a / z)
        return C * G * (1 - 1 / z) / (s * T) * z ** (-k_delay)
    return L


def _reference(L, f0, f1, n=100_000):
    """(unity crossings [(f, 180 + angle)], phase crossings [(f, -dB)]) from a dense log
    sample, each sign change solved with brentq on the exact loop."""
    f = np.geomspace(f0, f1, n)
    Lf = L(f)
    ph = np.degrees(np.unwrap(np.angle(Lf)))
    ph -= 360 * np.ceil((ph[0] - 90) / 360)
    lm = np.log(np.abs(Lf))

    def phase(x, i):
        return ph[i] + math.degrees(np.angle(L(np.array([x]))[0] / Lf[i]))
    unity = []
    for i in np.flatnonzero((lm[:-1] >= 0) != (lm[1:] >= 0)):
        x = brentq(lambda x: math.log(abs(L(np.array([x]))[0])), f[i], f[i + 1], xtol=1e-13)
        unity.append((x, phase(x, i) + 180.0))
    pcs = []
    for k in range(math.floor((ph.min() - 180) / 360), math.ceil((ph.max() - 180) / 360) + 1):
        lv = 180 + 360 * k
        for i in np.flatnonzero((ph[:-1] >= lv) != (ph[1:] >= lv)):
            x = brentq(lambda x, i=i, lv=lv: phase(x, i) - lv, f[i], f[i + 1], xtol=1e-13)
            pcs.append((x, -20 * math.log10(abs(L(np.array([x]))[0]))))
    return unity, sorted(pcs)


def _solved(L, f):
    Lg = L(f)
    return refine_crossings([loop_margins(Lg, f)], f, Lg[:, None], lambda x: L(x)[:, None])[0]


def test_a_mode_lifting_the_loop_through_0_db_inside_one_segment_is_seen():
    """PD + 322 Hz lowpass on 1/s^2, z^-1, modes at 345.9 Hz (zeta 0.0063) and 271.4 Hz: on
    500 log points the 346 Hz mode's peak pokes above 0 dB between two points: three
    crossings, and the delay margin (2.206 ms) is the mode's, not the crossover's 16 ms."""
    L = _pd_loop([(345.8661, 0.0063, 0.2275), (271.3973, 0.0251, 0.8109)], 1, 9.7344,
                 lowpass_hz=322.0, kd_scale=1.0333)
    f = np.geomspace(0.1, 480.0, 500)
    m = _solved(L, f)
    unity, _pcs = _reference(L, 0.1, 480.0)
    assert len(unity) == 3
    assert m.crossovers_hz == pytest.approx([u[0] for u in unity], rel=1e-9)
    assert m.phase_margins_deg == pytest.approx(
        [(pm + 180) % 360 - 180 for _f, pm in unity], abs=1e-6)
    dm = min((pm % 360) / (360 * fc) for fc, pm in unity)
    assert dm == pytest.approx(2.2064e-3, rel=1e-4)
    assert m.delay_margin_s == pytest.approx(dm, rel=1e-9)
    assert m.crossover_hz == pytest.approx(unity[0][0], rel=1e-9)


def test_a_phase_swing_through_a_level_inside_one_segment_is_seen():
    """A mode at 354.2 Hz (zeta 0.0055) swings the phase through -540 and back between two
    of 500 grid points: the two phase crossings (gain margins 26.45 and 21.90 dB) count."""
    L = _pd_loop([(354.2095, 0.0055, 0.4063), (246.0852, 0.0138, -0.7075),
                  (219.6838, 0.0317, 0.9975)], 3, 35.8409, lowpass_hz=370.5, kd_scale=1.1935)
    f = np.geomspace(0.1, 480.0, 500)
    m = _solved(L, f)
    _unity, pcs = _reference(L, 0.1, 480.0)
    assert len(pcs) == len(m.phase_crossovers_hz)
    assert m.phase_crossovers_hz == pytest.approx([p[0] for p in pcs], rel=1e-9)
    assert m.gain_margins_db == pytest.approx([p[1] for p in pcs], abs=1e-6)


def test_a_loop_with_no_crossing_on_the_grid_but_a_mode_above_0_db():
    """0.05 wn^2 / (s^2 + 2 zeta wn s + wn^2), 104 Hz, zeta 0.005: peak +14 dB, but both grid
    points around it (100 and 112 Hz) read below 0 dB: the grid has no crossing at all."""
    wn = 2 * math.pi * 104.0

    def L(f):
        s = 2j * math.pi * np.asarray(f, dtype=float)
        return 0.05 * wn ** 2 / (s * s + 2 * 0.005 * wn * s + wn * wn)
    f = np.geomspace(1.0, 1000.0, 61)
    assert loop_margins(L(f), f).crossovers_hz == ()
    m = _solved(L, f)
    unity, _ = _reference(L, 1.0, 1000.0)
    assert len(unity) == 2
    assert m.crossovers_hz == pytest.approx([u[0] for u in unity], rel=1e-9)
    assert m.crossover_hz == pytest.approx(unity[1][0], rel=1e-9)     # the downward one


@pytest.mark.parametrize("seed", range(6))
def test_random_flexible_pd_loops_match_the_dense_reference(seed):
    """Random PD / PD + lowpass on 1/s^2 behind ZOH + z^-k (k 0-3), 1-3 modes of zeta
    0.005-0.05: every crossing, phase margin, gain margin and the delay margin as the dense
    reference's (500 log points; 300 such loops checked in audit 12, all equal)."""
    rng = np.random.default_rng(1200 + seed)
    modes = [(rng.uniform(20, 400), 10 ** rng.uniform(-2.3, -1.3), rng.uniform(-0.9, 3))
             for _ in range(int(rng.integers(1, 4)))]
    L = _pd_loop(modes, int(rng.integers(0, 4)), rng.uniform(3, 40),
                 lowpass_hz=rng.choice([None, rng.uniform(100, 400)]),
                 kd_scale=rng.uniform(0.6, 1.5))
    f = np.geomspace(0.1, 480.0, 500)
    m = _solved(L, f)
    unity, pcs = _reference(L, 0.1, 480.0)
    assert m.crossovers_hz == pytest.approx([u[0] for u in unity], rel=1e-8)
    assert m.phase_crossovers_hz == pytest.approx([p[0] for p in pcs], rel=1e-8)
    assert m.gain_margins_db == pytest.approx([p[1] for p in pcs], abs=1e-5)
    if pcs:
        assert m.gain_margin_db == pytest.approx(min((p[1] for p in pcs), key=abs), abs=1e-5)
    if unity and unity[0][1] % 360 > 0 and (unity[0][1] + 180) % 360 - 180 > 0:
        dm = min((pm % 360) / (360 * fc) for fc, pm in unity)
        assert m.delay_margin_s == pytest.approx(dm, rel=1e-6)


def test_the_twins_shoulder_loop_grazing_0_db_at_its_180_hz_mode():
    """The twin's shoulder PD loop at (0.4, 1.1, -0.7), scaled so that its 180 Hz mode lifts
    |L| 0.01 dB above 0 dB: the pair (0.35 Hz apart) sits in one segment of open_loop's own
    resonance grid (steps of zeta f / 2 = 1.8 Hz there); before audit 12 it was unseen and
    the delay margin read 1.96 ms, its own is 1.29 ms (a 0.002 dB excess on the elbow's
    140 Hz mode was missed the same way)."""
    la = open_loop([0.4, 1.1, -0.7], outer_loop="pd", **twin_loop_options())
    Lat, f = _diagonal_loop(la.plant, la.controller), la.freqs_hz

    def L(x):
        return Lat(np.atleast_1d(x))[:, 0]
    pk = minimize_scalar(lambda x: -abs(L(x)[0]), bounds=(170.0, 190.0), method="bounded",
                         options={"xatol": 1e-10})
    c = 10 ** ((0.01 - 20 * math.log10(-pk.fun)) / 20)
    Lg = c * L(f)
    m = refine_crossings([loop_margins(Lg, f)], f, Lg[:, None], lambda x: c * L(x)[:, None])[0]
    assert len(m.crossovers_hz) == 5
    lo, hi = m.crossovers_hz[3:]
    assert lo < pk.x < hi and hi - lo == pytest.approx(0.351, abs=0.002)
    assert np.searchsorted(f, lo) == np.searchsorted(f, hi)          # one grid segment
    for x in (lo, hi):
        ref = math.exp(brentq(lambda y: math.log(c * abs(L(math.exp(y))[0])),
                              math.log(x) - 1e-3, math.log(x) + 1e-3 if x == hi
                              else math.log(pk.x), xtol=1e-14))
        assert x == pytest.approx(ref, rel=1e-9)
    dm = min((pm % 360) / (360 * fc) for fc, pm in zip(m.crossovers_hz, m.phase_margins_deg,
                                                        strict=True))
    assert m.delay_margin_s == pytest.approx(dm, rel=1e-12)
    assert m.delay_margin_s == pytest.approx(1.2878e-3, rel=1e-3)


@pytest.mark.xfail(strict=True, reason="left open in audit 12: an antiresonance between two "
                   "grid points (|L| dipping below 0 dB, |T| below -3 dB) is not searched; "
                   "searching it (branch wt/antires, session 25) makes an undamped zero of an "
                   "arm's joint loop broken with the other joints OPEN (the two-link arm at "
                   "(20, 30) deg under its 7 % worst model: 0.52151750 Hz, the elbow swinging "
                   "with the shoulder locked) its crossover and bandwidth and flips the "
                   "two-link's and the README PUMA's requirements to FAILED; with the other "
                   "joints closed by their PDs (arm_open_loop(others='closed'), session 25) "
                   "there is no notch (103.71 Hz, 213.58 Hz) -- which loop an arm's "
                   "per-joint numbers describe by default is to decide first")
def test_an_antiresonance_dipping_through_0_db_and_minus_3_db_inside_one_segment():
    """A PD on 1/s^2 (30 Hz crossover) with a notch at 10.3 Hz (zeros zeta 0.0002, poles
    0.01) on 101 log points 1-1000 Hz: |L| dips below 0 dB and |T| to -20.7 dB between the
    points at 10.0 and 10.7 Hz. Before audit 12 neither pair was seen and the bandwidth read
    42.83 Hz; the loop's own first -3 dB point is 10.29 Hz."""
    wz, wc = 2 * math.pi * 10.3, 2 * math.pi * 30.0

    def L(f):
        s = 2j * math.pi * np.asarray(f, dtype=float)
        return (wc ** 2 / 3 + 2 * wc / math.sqrt(3) * s) / s ** 2 \
            * (s * s + 2 * 0.0002 * wz * s + wz * wz) / (s * s + 2 * 0.01 * wz * s + wz * wz)
    f = np.geomspace(1.0, 1000.0, 101)
    m = _solved(L, f)
    unity, _ = _reference(L, 1.0, 1000.0)
    assert len(unity) == 3
    assert m.crossovers_hz == pytest.approx([u[0] for u in unity], rel=1e-9)
    assert m.crossover_hz == pytest.approx(unity[0][0], rel=1e-9)     # the notch's
    x = np.geomspace(1.0, 1000.0, 100_000)
    T = 20 * np.log10(np.abs(L(x) / (1 + L(x)))) + 10 * math.log10(2)
    i = int(np.flatnonzero((T[:-1] >= 0) & (T[1:] < 0))[0])
    bw = brentq(lambda y: 20 * math.log10(abs(L(y) / (1 + L(y)))) + 10 * math.log10(2),
                x[i], x[i + 1], xtol=1e-13)
    assert bw == pytest.approx(10.2899, abs=1e-4)
    assert m.bandwidth_hz == pytest.approx(bw, rel=1e-9)


@pytest.mark.xfail(strict=True, reason="left open in audit 12: the undamped zero of the "
                   "two-link arm's shoulder loop (0.5215 Hz) is its crossover and bandwidth "
                   "only when a grid point lands in its 2.5 mHz band")
def test_an_arms_undamped_notch_does_not_depend_on_the_grid():
    """The two-link arm at (20, 30) deg with its 7 % worst-case model: on the default grid
    the shoulder's crossover is 103.6 Hz, bandwidth 213.7 Hz; add the one point 0.5215 Hz and
    both read 0.5215 Hz, the delay margin -0.95 s (arm_check_requirements then fails)."""
    from test_arm_cli import TWO_LINK

    from scara_drake.analysis.arm_loops import arm_open_loop
    from scara_drake.analysis.decoupling import worst_case_decoupling
    from scara_drake.arm import load_arm

    arm, q = load_arm(TWO_LINK), np.radians([20.0, 30.0])
    model = arm.perturbed(0.07, worst_case_decoupling(0.07, q, params=arm).signs)
    a = arm_open_loop(arm, q, model=model)
    b = arm_open_loop(arm, q, model=model,
                      freqs_hz=np.unique(np.concatenate([a.freqs_hz, [0.52151716]])))
    assert b.joints[0].bandwidth_hz == pytest.approx(a.joints[0].bandwidth_hz, rel=1e-6)
    assert b.joints[0].margins.crossover_hz == pytest.approx(
        a.joints[0].margins.crossover_hz, rel=1e-6)


def test_the_arms_notch_is_the_open_other_joints_and_closing_it_removes_it():
    """Why the two-link arm's shoulder has its 0.5215 Hz notch (session 25): arm_open_loop
    breaks the shoulder with the elbow OPEN, P11 of the sampled decoupled plant, whose zero
    is the elbow swinging with the shoulder locked, s^2 = K22 - K12 B21 / B11 for
    qdd = K q + B u (our own K, B from the continuous model); with the elbow closed by its
    own PD, P11 - P12 C2 P21 / (1 + C2 P22), no notch: |L1| >= 60 dB over 0.3-1 Hz, the
    first crossover 103.71 Hz and the bandwidth 213.58 Hz (against 103.64 and 213.71 Hz
    with the elbow open, on the default grid; arm_loops' docstring states them)."""
    from test_arm_cli import TWO_LINK

    from scara_drake.analysis.arm_loops import arm_open_loop, decoupled_state_space
    from scara_drake.analysis.decoupling import worst_case_decoupling
    from scara_drake.arm import load_arm

    arm, q = load_arm(TWO_LINK), np.radians([20.0, 30.0])
    model = arm.perturbed(0.07, worst_case_decoupling(0.07, q, params=arm).signs)
    a = arm_open_loop(arm, q, model=model)
    ss = decoupled_state_space(arm, model, q)          # x = [q; qd], u: 2
    K, B = ss.A[2:, :2], ss.B[2:, :]
    w2 = -(K[1, 1] - K[0, 1] * B[1, 0] / B[0, 0])
    f_zero = math.sqrt(w2) / (2 * math.pi)
    assert f_zero == pytest.approx(0.52151750, abs=1e-7)
    T, g = a.hardware.period, a.gains

    def loops(x):
        x = np.atleast_1d(np.asarray(x, dtype=float))
        z = np.exp(2j * math.pi * x * T)
        C = [g.kp[j] + g.kd[j] * (1 - 1 / z) / T for j in range(2)]
        P = a.plant.frf(x)
        opened = C[0] * P[:, 0, 0]
        closed = C[0] * (P[:, 0, 0] - P[:, 0, 1] * C[1] * P[:, 1, 0] / (1 + C[1] * P[:, 1, 1]))
        return opened, closed

    opened, _ = loops(f_zero)
    assert abs(opened[0]) < 1e-2                        # the open elbow's zero, undamped
    x = np.linspace(0.3, 1.0, 20001)
    assert 20 * np.log10(np.abs(loops(x)[1])).min() >= 60.0
    fc = brentq(lambda y: math.log(abs(loops(y)[1][0])), 50.0, 150.0, xtol=1e-12)
    assert fc == pytest.approx(103.71, abs=0.01)
    assert a.joints[0].margins.crossover_hz == pytest.approx(103.64, abs=0.01)

    def t_db(y):
        L = loops(y)[1][0]
        return 20 * math.log10(abs(L / (1 + L))) + 10 * math.log10(2)     # 0 at -3 dB
    xs = np.geomspace(1.0, 400.0, 4001)
    k = int(np.flatnonzero(np.array([t_db(y) for y in xs]) < 0)[0])
    bw = brentq(t_db, xs[k - 1], xs[k], xtol=1e-12)
    assert bw == pytest.approx(213.58, abs=0.01)
    assert a.joints[0].bandwidth_hz == pytest.approx(213.71, abs=0.01)
