"""Tests of scara_drake.analysis.margins against closed-form loops (section 4.2)."""

from __future__ import annotations

import json
import math
import warnings

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402
from scipy.optimize import brentq  # noqa: E402

from scara_drake.analysis.margins import (  # noqa: E402
    SENSITIVITY_PEAK_LIMIT_DB,
    closed_loop_poles,
    loop_margins,
    nyquist_stable,
    plot_bode,
    plot_nyquist,
    plot_sensitivity,
    unwrapped_phase_deg,
)
from scara_drake.lti.model import LinearModel, freqs_log  # noqa: E402

F = freqs_log(1e-3, 1e3, 6000)


def _loop(num, den, **kw):
    return LinearModel.from_tf(num, den, **kw).frf(F)


def test_type1_second_order_loop():
    k, a = 400.0, 8.0  # L = k / (s (s + a))
    m = loop_margins(_loop([k], [1.0, a, 0.0]), F)
    wc = math.sqrt((math.sqrt(a**4 + 4 * k**2) - a**2) / 2)
    assert m.crossover_hz == pytest.approx(wc / (2 * math.pi), rel=1e-5)
    assert m.phase_margin_deg == pytest.approx(180 - 90 - math.degrees(math.atan(wc / a)), abs=1e-3)
    assert m.gain_margin_db == math.inf and m.phase_crossover_hz is None
    assert m.delay_margin_s == pytest.approx(m.phase_margin_deg / (360 * m.crossover_hz), rel=1e-12)
    # closed loop T = wn^2 / (s^2 + 2 zeta wn s + wn^2) with wn^2 = k, 2 zeta wn = a
    wn, zeta = math.sqrt(k), a / (2 * math.sqrt(k))
    wb = wn * math.sqrt(1 - 2 * zeta**2 + math.sqrt(4 * zeta**4 - 4 * zeta**2 + 2))
    assert m.bandwidth_hz == pytest.approx(wb / (2 * math.pi), rel=1e-4)
    mt = 1 / (2 * zeta * math.sqrt(1 - zeta**2))  # resonance peak, zeta < 1/sqrt 2
    assert m.complementary_peak_db == pytest.approx(20 * math.log10(mt), abs=1e-3)


def test_delayed_integrator_loop():
    k, tau = 60.0, 2e-3  # L = k e^{-s tau} / s
    m = loop_margins(_loop([k], [1.0, 0.0], input_delay_s=tau), F)
    assert 2 * math.pi * m.crossover_hz == pytest.approx(k, rel=1e-6)
    assert m.phase_margin_deg == pytest.approx(90 - math.degrees(k * tau), abs=1e-4)
    w180 = math.pi / (2 * tau)
    assert m.phase_crossover_hz == pytest.approx(w180 / (2 * math.pi), rel=1e-5)
    assert m.gain_margin_db == pytest.approx(20 * math.log10(w180 / k), abs=1e-4)
    # the next phase crossing (-540 deg at w = 5 w180) has a larger margin
    assert len(m.gain_margins_db) >= 2 and min(m.gain_margins_db) == m.gain_margin_db
    assert m.delay_margin_s == pytest.approx((math.pi / 2 - k * tau) / k, rel=1e-5)


def test_resonant_loop_crosses_three_times_and_the_first_crossing_counts():
    """L = k/s wr^2/(s^2 + 2 zeta wr s + wr^2): |L| falls through 1 near 10 Hz, the 50 Hz
    resonance (|L| = k/(2 zeta wr) = 10 there) lifts it above 1 again and it falls back
    near 54 Hz. Section 4.2's crossover is the first downward crossing; each crossing is
    the root of |L(jw)| = 1 from scipy's brentq on the closed form."""
    k, wr, zeta = 2 * math.pi * 10.0, 2 * math.pi * 50.0, 0.01

    def mag(f):
        w = 2 * math.pi * f
        return k / w * wr**2 / abs(complex(wr**2 - w**2, 2 * zeta * wr * w))

    roots = [brentq(lambda f: mag(f) - 1.0, lo, hi, xtol=1e-12)
             for lo, hi in ((1.0, 30.0), (30.0, 50.0), (50.0, 100.0))]
    m = loop_margins(_loop([k * wr**2], [1.0, 2 * zeta * wr, wr**2, 0.0]), F)
    assert roots[0] == pytest.approx(10.457, abs=1e-3)
    assert m.crossover_hz == pytest.approx(roots[0], rel=1e-5)
    np.testing.assert_allclose(m.crossovers_hz, roots, rtol=1e-4)
    w0 = 2 * math.pi * roots[0]
    pm = 90.0 - math.degrees(math.atan2(2 * zeta * wr * w0, wr**2 - w0**2))
    assert m.phase_margin_deg == pytest.approx(pm, abs=1e-3)
    assert m.phase_margins_deg[0] == pytest.approx(pm, abs=1e-3)
    # the delay margin is the smallest lag that brings ANY crossing onto -180 deg (a delay
    # leaves |L| alone), ((180 + angle L_k) mod 360) / (360 f_k) from the closed form
    lags = []
    for f in roots:
        w = 2 * math.pi * f
        phase = -90.0 - math.degrees(math.atan2(2 * zeta * wr * w, wr**2 - w**2))
        lags.append(((180.0 + phase) % 360.0) / (360.0 * f))
    assert min(lags) < pm / (360 * roots[0])        # a later crossing is the nearer one
    assert m.delay_margin_s == pytest.approx(min(lags), rel=1e-3)


def test_third_order_gain_margin():
    k = 2.0  # L = k / (s + 1)^3: -180 deg at w = sqrt 3, |L| = k / 8
    m = loop_margins(_loop([k], [1.0, 3.0, 3.0, 1.0]), F)
    assert 2 * math.pi * m.phase_crossover_hz == pytest.approx(math.sqrt(3), rel=1e-5)
    assert m.gain_margin_db == pytest.approx(20 * math.log10(8 / k), abs=1e-4)


def test_sensitivity_peak_against_brute_force():
    # PD on the decoupled 1/s^2 with the App. M delay (report-like loop)
    wd = 2 * math.pi * 10.0
    kp, kd, td = wd**2, 2 * 0.7 * wd, 1 / 3 * 1e-3
    L = _loop([kd, kp], [1.0, 0.0, 0.0], input_delay_s=td)
    m = loop_margins(L, F)
    # 200 000 log points in two calls (one call takes at most lti.MAX_FREQS = 100 000)
    model = LinearModel.from_tf([kd, kp], [1.0, 0.0, 0.0], input_delay_s=td)
    Ld = np.concatenate([model.frf(freqs_log(lo, hi, 100_000))[:, 0, 0]
                         for lo, hi in ((1.0, 10.0), (10.0, 100.0))])
    ms_true = np.max(-20 * np.log10(np.abs(1 + Ld)))
    assert m.sensitivity_peak_db == pytest.approx(ms_true, abs=0.01)
    assert m.modulus_margin == pytest.approx(10 ** (-ms_true / 20), rel=2e-3)
    assert 1.0 < m.sensitivity_peak_hz < 100.0
    assert m.meets_sensitivity_limit(SENSITIVITY_PEAK_LIMIT_DB)
    assert not m.meets_sensitivity_limit(m.sensitivity_peak_db - 0.1)


def test_no_crossover_and_dict():
    m = loop_margins(_loop([0.1], [1.0, 1.0]), F)
    assert m.crossover_hz is None and m.phase_margin_deg == math.inf
    assert m.gain_margin_db == math.inf and m.bandwidth_hz is None
    d = m.as_dict()
    assert set(d) >= {"crossover_hz", "phase_margin_deg", "gain_margin_db", "bandwidth_hz"}
    json.dumps(d)  # plain Python values


def test_input_checks():
    L = _loop([1.0], [1.0, 0.0])
    with pytest.raises(ValueError):
        loop_margins(L, F[::-1])
    with pytest.raises(ValueError):
        loop_margins(L, F[:-1])
    with pytest.raises(ValueError):
        loop_margins(np.ones((F.size, 2, 1)), F)
    np.testing.assert_allclose(  # [f] and [f, 1, 1] agree
        loop_margins(L[:, 0, 0], F).crossover_hz, loop_margins(L, F).crossover_hz
    )


def test_nyquist_stable():
    k, a = 400.0, 8.0
    assert nyquist_stable(LinearModel.from_tf([k], [1.0, a, 0.0]))
    assert not nyquist_stable(LinearModel.from_tf([k], [1.0, a, 0.0, 0.0]))  # k/(s^3+a s^2)
    # discrete PD on a ZOH double integrator with one sample of delay (integer: absorbed)
    T = 1e-3
    plant = LinearModel([[0.0, 1.0], [0.0, 0.0]], [[0.0], [1.0]], [[1.0, 0.0]], [[0.0]])
    wd = 2 * math.pi * 10.0
    pd = LinearModel.from_tf([2 * 0.7 * wd + wd**2 * T, -2 * 0.7 * wd], [T, 0.0], dt=T)
    loop = plant.c2d(T).series(pd)
    delayed = LinearModel(loop.A, loop.B, loop.C, loop.D, dt=T, input_delay_s=T)
    assert nyquist_stable(delayed)
    # the FRF gain margin predicts where the closed loop goes unstable
    fd = freqs_log(0.1, 499.9, 20_000)
    gm = loop_margins(delayed.frf(fd), fd).gain_margin_db
    assert 0.0 < gm < 40.0
    for factor, stable in ((0.95, True), (1.05, False)):
        gain = LinearModel.from_tf([factor * 10 ** (gm / 20)], [1.0], dt=T)
        assert nyquist_stable(delayed.series(gain)) is stable


def test_plots_return_artists_and_do_not_show(monkeypatch):
    def _no_show(*args, **kwargs):
        raise AssertionError("plt.show() must not be called")

    monkeypatch.setattr(plt, "show", _no_show)
    L = _loop([400.0], [1.0, 8.0, 0.0])
    fig, (ax1, ax2, ax3, ax4) = plt.subplots(4, 1)
    try:
        lm, lp = plot_bode(ax1, ax2, F, L, label="L")
        assert lm.get_label() == "L" and len(lp.get_xdata()) == F.size
        assert np.asarray(lp.get_ydata())[0] == pytest.approx(-90.0, abs=0.1)
        arts = plot_sensitivity(ax3, F, L)
        assert len(arts) == 3
        arts = plot_nyquist(ax4, L[F > 0.1])
        assert len(arts) == 4
        fig.canvas.draw()
    finally:
        plt.close(fig)


# ------------------------------------------------------------------ edge cases and details
def _synthetic(mag, phase_deg):
    return np.asarray(mag, dtype=float) * np.exp(1j * np.radians(phase_deg))


def test_gain_margin_is_the_phase_crossing_of_smallest_margin():
    """Phase -180 + 30 sin(2 pi u), u = log10 f, crosses -180 at u = 0.5, 1, 1.5 where
    |L| = -20 + 10 u dB: margins 15, 10, 5 dB; the gain margin is the smallest (5 dB at
    10^1.5 Hz), not the first."""
    f = np.logspace(0.01, 1.99, 4001)
    u = np.log10(f)
    L = _synthetic(10 ** ((-20 + 10 * u) / 20), -180 + 30 * np.sin(2 * np.pi * u))
    m = loop_margins(L, f)
    np.testing.assert_allclose(m.phase_crossovers_hz, 10 ** np.array([0.5, 1.0, 1.5]),
                               rtol=1e-4)
    np.testing.assert_allclose(m.gain_margins_db, [15.0, 10.0, 5.0], atol=1e-3)
    assert m.gain_margin_db == pytest.approx(5.0, abs=1e-3)
    assert m.phase_crossover_hz == pytest.approx(10**1.5, rel=1e-4)


def test_crossings_exactly_on_grid_points_and_in_the_last_segment():
    """|L| exactly 1 at a grid point counts once, upward or downward, and a crossing in
    the last segment of a two-point grid is found."""
    f = np.array([1.0, 2.0, 4.0, 8.0, 16.0])
    m = loop_margins(_synthetic([0.5, 1.0, 2.0, 1.0, 0.5], -90.0), f)
    np.testing.assert_allclose(m.crossovers_hz, [2.0, 8.0], rtol=1e-12)
    assert m.crossover_hz == pytest.approx(8.0)           # the first downward one
    two = loop_margins(_synthetic([2.0, 0.5], -90.0), [1.0, 4.0])
    assert two.crossover_hz == pytest.approx(2.0, rel=1e-12)  # 0 dB halfway in log f / dB
    assert two.phase_margin_deg == pytest.approx(90.0)


def test_phase_margin_of_a_long_delay_is_wrapped():
    """L = k e^{-s tau}/s with k tau = 6 rad: PM = 90 - 343.77 deg, wrapped: 106.23 deg."""
    k, tau = 60.0, 0.1
    m = loop_margins(_loop([k], [1.0, 0.0], input_delay_s=tau), F)
    pm = 90.0 - math.degrees(k * tau) + 360.0
    assert 2 * math.pi * m.crossover_hz == pytest.approx(k, rel=1e-5)
    assert m.phase_margin_deg == pytest.approx(pm, abs=1e-2)


def test_bandwidth_needs_t_above_minus_3_db_at_the_start():
    """|T| starting below -3 dB (here -20 dB), rising to -1 dB and falling again: no
    bandwidth in the report's sense (None), not the later downward crossing."""
    f = np.logspace(0, 2, 400)
    t_db = np.where((f > 5) & (f < 50), -1.0, -20.0)
    T = 10 ** (t_db / 20)
    L = T / (1 - T)                                       # real, so T = L / (1 + L) exactly
    m = loop_margins(L.astype(complex), f)
    assert m.bandwidth_hz is None


def test_complementary_peak_and_dict_of_the_resonant_loop():
    """T's peak sits at the 50 Hz resonance of the three-crossing loop; as_dict gives
    floats and lists of floats."""
    k, wr, zeta = 2 * math.pi * 10.0, 2 * math.pi * 50.0, 0.01
    m = loop_margins(_loop([k * wr**2], [1.0, 2 * zeta * wr, wr**2, 0.0]), F)
    assert m.complementary_peak_hz == pytest.approx(50.0, rel=2e-3)
    d = m.as_dict()
    assert d["crossovers_hz"] == [float(x) for x in m.crossovers_hz]
    assert isinstance(d["phase_crossovers_hz"], list)
    assert d["crossover_hz"] == m.crossover_hz and d["bandwidth_hz"] == m.bandwidth_hz
    assert m.meets_sensitivity_limit(m.sensitivity_peak_db)   # "at most": equality passes


def test_a_zero_in_the_loop_raises_no_warning():
    import warnings

    f = np.array([1.0, 2.0, 4.0])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        m = loop_margins(np.array([2.0, 0.0, 0.5], dtype=complex), f)
    assert m.crossover_hz is not None


@pytest.mark.parametrize("phase0, start", [(100.0, -260.0), (90.0, 90.0), (90.5, -269.5),
                                           (-179.0, -179.0), (0.0, 0.0)])
def test_unwrapped_phase_starts_in_minus_270_to_90(phase0, start):
    ph = unwrapped_phase_deg(np.exp(1j * np.radians([phase0, phase0 - 1.0, phase0 - 2.0])))
    np.testing.assert_allclose(ph, [start, start - 1.0, start - 2.0], atol=1e-9)
    # the branch is chosen from the first point, not the second
    ph = unwrapped_phase_deg(np.exp(1j * np.radians([89.9, 90.1, 90.3])))
    np.testing.assert_allclose(ph, [89.9, 90.1, 90.3], atol=1e-9)


def test_closed_loop_poles_of_k_over_s_s_plus_a():
    k, a = 400.0, 8.0
    poles = closed_loop_poles(LinearModel.from_tf([k], [1.0, a, 0.0]))
    np.testing.assert_allclose(np.sort_complex(poles), np.sort_complex(np.roots([1, a, k])),
                               rtol=1e-10)
    mimo = LinearModel(np.zeros((1, 1)), np.ones((1, 2)), np.ones((1, 1)), np.zeros((1, 2)))
    with pytest.raises(ValueError, match="^closed_loop_poles needs a SISO loop$"):
        closed_loop_poles(mimo)
    with pytest.raises(ValueError, match="^nyquist_stable needs a SISO loop$"):
        nyquist_stable(mimo)


@pytest.mark.parametrize("call, match", [
    (lambda: loop_margins(np.ones((F.size, 2, 2)), F), r"^loop FRF must be SISO; got shape"),
    (lambda: loop_margins(np.ones((2, 3, 1, 1)), F[:2]), r"^loop FRF must have shape \[f\]"),
    (lambda: loop_margins(np.ones(3), [1.0, 2.0]), "^freqs_hz must be 1-D with 3 entries"),
    (lambda: loop_margins(np.ones(3), [-3.0, -2.0, -1.0]),
     "^freqs_hz must be finite and positive$"),
    (lambda: loop_margins(np.ones(3), [0.0, 1.0, 2.0]), "^freqs_hz must be finite and positive$"),
    (lambda: loop_margins(np.ones(3), [1.0, 1.0, 2.0]), "^freqs_hz must be strictly increasing$"),
    (lambda: loop_margins(np.ones(1), [1.0]), "^need at least 2 frequencies$"),
    (lambda: loop_margins(np.array([1.0, np.nan]), [1.0, 2.0]),
     "^L_frf has non-finite entries$"),
    (lambda: plot_bode(None, None, [1.0, 2.0], np.ones((2, 2))),
     r"^FRF must have shape \[f\] or \[f, out, in\], got \(2, 2\)"),
])
def test_bad_loop_data_is_named(call, match):
    with pytest.raises(ValueError, match=match):
        call()


def test_plot_bode_draws_the_selected_channel(monkeypatch):
    G = np.zeros((F.size, 2, 2), dtype=complex)
    G[:, 1, 0] = _loop([400.0], [1.0, 8.0, 0.0])[:, 0, 0]
    fig, (ax1, ax2, ax3) = plt.subplots(3, 1)
    try:
        lm, lp = plot_bode(ax1, ax2, F[::-1], G[::-1], "G21", output=1, input=0, color="r",
                           unwrap=False)
        np.testing.assert_allclose(lm.get_ydata(), 20 * np.log10(np.abs(G[::-1, 1, 0])))
        np.testing.assert_allclose(lp.get_ydata(), np.degrees(np.angle(G[::-1, 1, 0])))
        assert lm.get_label() == lp.get_label() == "G21" and lm.get_color() == "r"
        assert ax1.get_xscale() == "log" and ax2.get_xscale() == "log"
        assert (ax1.get_ylabel(), ax2.get_ylabel(), ax2.get_xlabel()) == (
            "magnitude [dB]", "phase [deg]", "frequency [Hz]")
        _, none = plot_bode(ax3, None, F, G[:, 1, 0])
        assert none is None and ax3.get_xlabel() == "frequency [Hz]"
        assert ax1.xaxis.get_gridlines()[0].get_visible()
    finally:
        plt.close(fig)


def test_plot_sensitivity_and_nyquist_draw_s_t_and_the_6_db_circle():
    L = _loop([400.0], [1.0, 8.0, 0.0])[:, 0, 0]
    fig, (ax1, ax2, ax3, ax4) = plt.subplots(4, 1)
    try:
        s, t, limit = plot_sensitivity(ax1, F, L, label="pd", color="b")
        np.testing.assert_allclose(s.get_ydata(), -20 * np.log10(np.abs(1 + L)))
        np.testing.assert_allclose(t.get_ydata(), 20 * np.log10(np.abs(L / (1 + L))))
        assert (s.get_label(), t.get_label()) == ("S pd", "T pd")
        assert t.get_linestyle() == "--" and s.get_color() == "b"
        np.testing.assert_allclose(limit.get_ydata(), [6.0, 6.0])
        assert limit.get_label() == "6 dB limit"
        assert (ax1.get_xlabel(), ax1.get_ylabel(), ax1.get_xscale()) == (
            "frequency [Hz]", "magnitude [dB]", "log")
        only = plot_sensitivity(ax2, F, L, complementary=False, limit_db=None)
        assert len(only) == 1 and only[0].get_label() == "S"
        curve, mirror, minus_one, circle = plot_nyquist(ax3, L[F > 0.1], label="L")
        np.testing.assert_allclose(curve.get_xdata(), L[F > 0.1].real)
        np.testing.assert_allclose(mirror.get_ydata(), -L[F > 0.1].imag)
        assert mirror.get_linestyle() == "--" and mirror.get_alpha() == 0.5
        assert mirror.get_color() == curve.get_color() and curve.get_label() == "L"
        np.testing.assert_allclose([minus_one.get_xdata()[0], minus_one.get_ydata()[0]],
                                   [-1.0, 0.0])
        r = np.hypot(np.asarray(circle.get_xdata()) + 1.0, circle.get_ydata())
        np.testing.assert_allclose(r, 10 ** (-6 / 20), rtol=1e-12)     # Ms = 6 dB: 0.501
        assert (ax3.get_xlabel(), ax3.get_ylabel()) == ("Re L", "Im L")
        assert len(plot_nyquist(ax4, L, mirror=False, ms_circle_db=None)) == 2
    finally:
        plt.close(fig)


def _minor_grid(axis):
    ticks = axis.get_minor_ticks()
    return bool(ticks) and all(t.gridline.get_visible() for t in ticks)


def test_plot_styles_the_report_figures_use():
    """What the figures show besides the data: x on the frequency grid (given in either
    order), log axes with major and minor grid at alpha 0.3, the dotted black 6 dB limit of
    width 1, the red '+' at -1 (size 10) and the closed red dotted Ms circle from angle 0;
    line keywords reach every line; the default Bode phase is unwrapped; no warnings for
    L = 0 or L = -1 on the grid."""
    import warnings

    f = np.logspace(0, 3, 301)
    G = LinearModel.from_tf([1.0], [1.0, 0.0, 0.0], input_delay_s=2e-3).frf(f)[:, 0, 0]
    L = LinearModel.from_tf([400.0], [1.0, 8.0, 0.0]).frf(f)[:, 0, 0]
    fig, axes = plt.subplots(5, 1)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            lm, lp = plot_bode(axes[0], axes[1], f, G, color="g")
            plot_bode(axes[4], None, [1.0, 2.0], np.array([0.0, 1.0]))
            plot_sensitivity(axes[4], [2.0, 1.0], np.array([-1.0, 0.5]))
        np.testing.assert_allclose(lm.get_xdata(), f)
        np.testing.assert_allclose(lp.get_xdata(), f)
        assert lp.get_color() == "g"
        assert np.min(lp.get_ydata()) < -400.0              # unwrapped: the delay's phase
        _, wrapped = plot_bode(axes[4], axes[4], f, G, unwrap=False)
        np.testing.assert_allclose(wrapped.get_ydata(), np.degrees(np.angle(G)))
        for ax in axes[:2]:
            assert ax.xaxis.get_gridlines()[0].get_alpha() == 0.3
            assert _minor_grid(ax.xaxis)
        s, t, limit = plot_sensitivity(axes[2], f[::-1], L[::-1], color="m")
        np.testing.assert_allclose(s.get_xdata(), f[::-1])
        np.testing.assert_allclose(t.get_xdata(), f[::-1])
        assert t.get_label() == "T" and t.get_color() == "m"
        assert (limit.get_color(), limit.get_linestyle(), limit.get_linewidth()) == (
            "k", ":", 1.0)
        assert axes[2].xaxis.get_gridlines()[0].get_alpha() == 0.3 and _minor_grid(
            axes[2].xaxis)
        curve, mirror, minus_one, circle = plot_nyquist(axes[3], L[f > 0.1], color="c")
        assert curve.get_color() == "c"
        np.testing.assert_allclose(mirror.get_xdata(), L[f > 0.1].real)
        assert (minus_one.get_marker(), minus_one.get_color(), minus_one.get_markersize()) == (
            "+", "r", 10)
        x, y = np.asarray(circle.get_xdata()), np.asarray(circle.get_ydata())
        assert x.size == 181
        np.testing.assert_allclose([x[0], y[0]], [-1.0 + 10 ** (-6 / 20), 0.0], atol=1e-15)
        np.testing.assert_allclose([x[-1], y[-1]], [x[0], y[0]], atol=1e-12)   # closed
        assert np.ptp(y) == pytest.approx(2 * 10 ** (-6 / 20), rel=1e-3)      # whole circle
        assert (circle.get_color(), circle.get_linestyle(), circle.get_linewidth()) == (
            "r", ":", 1.0)
        grid = axes[3].xaxis.get_gridlines()[0]
        assert grid.get_alpha() == 0.3 and grid.get_visible()
    finally:
        plt.close(fig)


def test_plot_bode_wraps_the_phase_only_when_asked_and_nyquist_has_a_grid():
    """A pure delay of 10 ms, G = exp(-j 2 pi f 0.01), has phase -3.6 f degrees: unwrapped it
    falls below -180 deg from 50 Hz on; wrapped (unwrap=False) it stays in (-180, 180]. The
    Nyquist axes carry the grid like the Bode axes."""
    G = np.exp(-2j * np.pi * F * 0.01)
    fig, (ax1, ax2, ax3) = plt.subplots(3, 1)
    try:
        _, wrapped = plot_bode(ax1, ax2, F, G, unwrap=False)
        _, unwrapped = plot_bode(ax1, ax2, F, G)
        assert np.all(np.asarray(wrapped.get_ydata()) > -180.0)
        assert np.all(np.asarray(wrapped.get_ydata()) <= 180.0)
        np.testing.assert_allclose(unwrapped.get_ydata(), -3.6 * F, rtol=1e-9, atol=1e-9)
        assert F.max() > 60.0                          # the grid does reach past -180 deg
        with warnings.catch_warnings():
            warnings.simplefilter("error")             # matplotlib warns on a contradictory grid
            plot_nyquist(ax3, G)
        assert ax3.xaxis.get_gridlines()[0].get_visible()
    finally:
        plt.close(fig)


def _sharp_loop(f):
    """L(jw) = g w0^2 / (s^2 + 2 zeta w0 s + w0^2): 1 + L has its zeros at
    w0 sqrt(1 + g) with damping zeta / sqrt(1 + g), a sensitivity peak far narrower than
    a 200-point log grid's 2.3 % steps."""
    s = 2j * np.pi * np.asarray(f, dtype=float)
    w0, zeta, g = 2 * np.pi * 37.0, 0.002, 0.8
    return g * w0**2 / (s**2 + 2 * zeta * w0 * s + w0**2)


def test_refine_sensitivity_peak_finds_the_peak_between_grid_points():
    from scara_drake.analysis.margins import refine_sensitivity_peak
    f = np.geomspace(1.0, 100.0, 200)
    L = _sharp_loop(f)
    m = loop_margins(L, f)
    r = refine_sensitivity_peak(m, f, L, _sharp_loop)
    # independent: |S| on 2e6 points across the closed loop's resonance
    fd = np.linspace(37.0 * math.sqrt(1.8) * 0.97, 37.0 * math.sqrt(1.8) * 1.03, 2_000_001)
    sd = -20 * np.log10(np.abs(1 + _sharp_loop(fd)))
    k = int(np.argmax(sd))
    assert r.sensitivity_peak_db > m.sensitivity_peak_db + 1.0          # the grid's miss
    assert r.sensitivity_peak_db == pytest.approx(sd[k], abs=1e-3)
    assert r.sensitivity_peak_db <= sd[k] + 1e-9
    assert r.sensitivity_peak_hz == pytest.approx(fd[k], rel=1e-4)
    assert r.modulus_margin == pytest.approx(10 ** (-r.sensitivity_peak_db / 20), rel=1e-12)
    # everything else is the grid's
    assert (r.crossover_hz, r.phase_margin_deg, r.bandwidth_hz) == \
        (m.crossover_hz, m.phase_margin_deg, m.bandwidth_hz)


def test_refining_several_loops_at_once_is_refining_each():
    from scara_drake.analysis.margins import refine_sensitivity_peak, refine_sensitivity_peaks
    f = np.geomspace(1.0, 100.0, 200)

    def two(x):
        return np.stack([_sharp_loop(x), 0.5 * _sharp_loop(1.3 * np.asarray(x))], axis=1)

    Ld = two(f)
    ms = [loop_margins(Ld[:, j], f) for j in range(2)]
    both = refine_sensitivity_peaks(ms, f, Ld, two)
    for j in range(2):
        one = refine_sensitivity_peak(ms[j], f, Ld[:, j], lambda x, j=j: two(x)[:, j])
        assert both[j] == one
    assert both[0].sensitivity_peak_db != both[1].sensitivity_peak_db


def test_a_peak_the_grid_holds_is_kept():
    """A smooth loop's peak on a fine grid: the search finds nothing higher than 1e-6 dB
    above it, and a peak at the grid's end (no inner maximum) is left as it is."""
    from scara_drake.analysis.margins import refine_sensitivity_peak

    def smooth(x):
        s = 2j * np.pi * np.asarray(x, dtype=float)
        return 400.0 / (s * (s + 30.0))

    f = np.geomspace(0.1, 100.0, 4000)
    m = loop_margins(smooth(f), f)
    r = refine_sensitivity_peak(m, f, smooth(f), smooth)
    assert r.sensitivity_peak_db == pytest.approx(m.sensitivity_peak_db, abs=1e-6)
    f2 = np.geomspace(0.1, 1.0, 50)                    # |S| still rising at the end
    m2 = loop_margins(smooth(f2), f2)
    assert refine_sensitivity_peak(m2, f2, smooth(f2), smooth) is m2


def _ripple_and_sharp_loop(f):
    """1 + L = 1 / g with g = |S| given: five smooth ripples of 0.8 dB (five inner maxima on
    any grid) and one sharp peak at 23 Hz, 0.01 Hz wide, 12 dB high: the grid sees it lower
    than its true height but still as its largest maximum."""
    f = np.asarray(f, dtype=float)
    g = 1.0 + 0.1 * np.sin(2.5 * np.log(f)) ** 2 + 3.0 / (1.0 + ((f - 23.0) / 0.01) ** 2)
    return 1.0 / g - 1.0


def test_the_largest_maxima_are_refined_when_the_grid_has_more_than_three():
    from scara_drake.analysis.margins import REFINED_MAXIMA, refine_sensitivity_peak
    f = np.geomspace(1.0, 1000.0, 600)
    L = _ripple_and_sharp_loop(f)
    s = -20 * np.log10(np.abs(1 + L))
    inner = np.flatnonzero((s[1:-1] >= s[:-2]) & (s[1:-1] >= s[2:])) + 1
    assert inner.size > REFINED_MAXIMA and f[inner[np.argmax(s[inner])]] == \
        pytest.approx(23.0, rel=0.02)
    m = loop_margins(L, f)
    r = refine_sensitivity_peak(m, f, L, _ripple_and_sharp_loop)
    true_db = 20 * math.log10(4.0 + 0.1 * math.sin(2.5 * math.log(23.0)) ** 2)
    assert m.sensitivity_peak_db < true_db - 1.0                  # the grid reads it low
    assert r.sensitivity_peak_db == pytest.approx(true_db, abs=1e-4)
    assert r.sensitivity_peak_hz == pytest.approx(23.0, abs=1e-3)


def test_a_loop_through_minus_one_refines_to_an_infinite_peak_without_a_warning():
    """|1 + L| = 0 at the searched points (the loop passes through -1: Ms = inf, modulus
    margin 0): no divide-by-zero RuntimeWarning from the grid, the stages or the vertex."""
    from scara_drake.analysis.margins import refine_sensitivity_peak
    f = np.geomspace(1.0, 100.0, 200)
    L = _sharp_loop(f)
    m = loop_margins(L, f)
    for through_at in (0, 1, 2):               # the first stage, the second, the vertex
        calls = []

        def L_at(x, through_at=through_at, calls=calls):
            calls.append(1)
            out = _sharp_loop(x)
            return np.full_like(out, -1.0) if len(calls) - 1 == through_at else out

        with warnings.catch_warnings():
            warnings.simplefilter("error")
            r = refine_sensitivity_peak(m, f, L, L_at)
        assert len(calls) == (3 if through_at == 2 else 2)   # inf everywhere: no vertex
        assert r.sensitivity_peak_db == math.inf and r.modulus_margin == 0.0
    grid = L.copy()
    grid[np.argmax(-np.abs(1 + L))] = -1.0     # the grid itself through -1
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        r = refine_sensitivity_peak(loop_margins(L, f), f, grid, _sharp_loop)
    assert math.isfinite(r.sensitivity_peak_db)     # refined where the real loop is


def test_the_refinement_checks_its_grid_and_ranks_a_nan_lowest():
    from scara_drake.analysis.margins import refine_sensitivity_peak, refine_sensitivity_peaks
    f = np.geomspace(1.0, 100.0, 200)
    L = _sharp_loop(f)
    m = loop_margins(L, f)
    with pytest.raises(ValueError):
        refine_sensitivity_peak(m, f[:100], L, _sharp_loop)            # grid shorter than L
    with pytest.raises(ValueError, match=r"L_diag must be \[frequencies, 2 loops\]"):
        refine_sensitivity_peaks([m, m], f, L[:, None], lambda x: _sharp_loop(x)[:, None])
    good = refine_sensitivity_peak(m, f, L, _sharp_loop)

    def one_nan(x):                    # a NaN at a stage's first point: the others still count
        out = _sharp_loop(x)
        if x.size >= 17:
            out[0] = np.nan
        return out

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        r = refine_sensitivity_peak(m, f, L, one_nan)
    assert r.sensitivity_peak_db == pytest.approx(good.sensitivity_peak_db, abs=1e-9)
