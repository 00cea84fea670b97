"""Independent references for the sampled-data blocks (report sections 4.2, 5.2, 2.1, eq. 2.8).

Every expected value is computed here from the report's equations -- hand-written difference
equations, scipy.signal's bilinear transform and lfilter, the characteristic polynomial of
eq. 4.8 -- never from the library, at rates other than the default 1 kHz (500 Hz, 2 kHz,
4 kHz), non-default damping and cut-offs close to Nyquist. Bad inputs (NaN, negative,
zero, at or beyond Nyquist) must be refused with an error naming the value.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.signal

from scara_drake.systems.hardware import make_dac, make_quantizer
from scara_drake.systems.velocity import (
    corrector_model,
    make_corrector,
    make_differentiator,
    make_lowpass,
    make_observer,
    observer_discrete,
    observer_model,
    second_order_lowpass,
    tustin_lowpass_coefficients,
)
from scara_drake.systems.vertical import VerticalPdGains, make_vertical_pd

RATES = (500.0, 2000.0, 4000.0)
N = 600


def _run(system, inputs: dict[str, np.ndarray], output: str) -> np.ndarray:
    """Step a discrete diagram sample by sample: fix the inputs, read ``output``, then apply
    the forced discrete update (y[n] from x[n] and u[n]; x[n+1] from both)."""
    ctx = system.CreateDefaultContext()
    n = next(iter(inputs.values())).shape[0]
    out = []
    for k in range(n):
        for port, u in inputs.items():
            system.GetInputPort(port).FixValue(ctx, np.atleast_1d(u[k]))
        out.append(system.GetOutputPort(output).Eval(ctx).copy())
        x = system.AllocateDiscreteVariables()
        system.CalcForcedDiscreteVariableUpdate(ctx, x)
        ctx.SetDiscreteState(x)
    return np.array(out)


def _tustin_difference_equation(u: np.ndarray, f_hz: float, zeta: float, T: float
                                ) -> np.ndarray:
    """Eqs. 5.4-5.7 by hand: s = 2/T (z - 1)/(z + 1) in w^2 / (s^2 + 2 zeta w s + w^2),
    multiplied out with c = 2/T, then y[n] from the difference equation (zero initial)."""
    w, c = 2 * math.pi * f_hz, 2.0 / T
    a0 = c * c + 2 * zeta * w * c + w * w
    a1 = 2 * w * w - 2 * c * c
    a2 = c * c - 2 * zeta * w * c + w * w
    y = np.zeros_like(u)
    for n in range(u.size):
        u1, u2 = (u[n - 1] if n > 0 else 0.0), (u[n - 2] if n > 1 else 0.0)
        y1, y2 = (y[n - 1] if n > 0 else 0.0), (y[n - 2] if n > 1 else 0.0)
        y[n] = (w * w * (u[n] + 2 * u1 + u2) - a1 * y1 - a2 * y2) / a0
    return y


# ------------------------------------------------------------------ Tustin lowpass
@pytest.mark.parametrize("rate", RATES)
@pytest.mark.parametrize(("f_frac", "zeta"), [(0.1, 1.5), (0.45, 0.3), (0.49, 0.7)])
def test_lowpass_is_the_hand_written_tustin_difference_equation(rate, f_frac, zeta):
    T = 1.0 / rate
    f = f_frac * rate                   # up to 0.49 fs: just below Nyquist
    u = np.random.default_rng(int(rate + 100 * f_frac)).standard_normal(N)
    y = _run(make_lowpass(f, zeta, T, n=1), {"qd_raw": u[:, None]}, "qd_filtered")[:, 0]
    # unit-variance input, O(1) coefficients, 600 samples: round-off stays near 1e-14
    np.testing.assert_allclose(y, _tustin_difference_equation(u, f, zeta, T), atol=1e-12)
    b, a = tustin_lowpass_coefficients(f, zeta, T)
    np.testing.assert_allclose(scipy.signal.lfilter(b, a, u),
                               _tustin_difference_equation(u, f, zeta, T), atol=1e-12)


@pytest.mark.parametrize("rate", RATES)
def test_backward_difference_derivative(rate):
    T = 1.0 / rate
    q = np.random.default_rng(7).standard_normal(N)
    v = _run(make_differentiator(T, n=1), {"q": q[:, None]}, "qd")[:, 0]
    # eq. 5.1 from a zero memory; |q| ~ 1, so (q[n] - q[n-1]) / T carries ~1e-16 rate
    np.testing.assert_allclose(v, np.diff(np.r_[0.0, q]) * rate, atol=1e-11 * rate)


# ------------------------------------------------------------------ observer (eq. 4.8)
@pytest.mark.parametrize("rate", RATES)
@pytest.mark.parametrize(("fo", "xo"), [(30.0, 0.7), (80.0, 1.3), (12.0, 0.4)])
def test_observer_poles_and_exact_estimate_of_a_held_double_integrator(rate, fo, xo):
    T = 1.0 / rate
    w = 2 * math.pi * fo
    k1, k2 = 2 * xo * w, w * w                       # eq. 4.8
    poles = np.exp(np.roots([1.0, k1, k2]) * T)
    A = observer_discrete(fo, xo, T).A
    np.testing.assert_allclose(np.sort_complex(np.linalg.eigvals(A)), np.sort_complex(poles),
                               atol=1e-12)
    # a ZOH-driven 1/s^2 integrated exactly by hand; the estimate starts 1 cm off
    rng = np.random.default_rng(int(rate + fo))
    u = 50.0 * rng.standard_normal(N)
    theta = np.zeros(N)
    x, v = 0.01, 0.0
    for k in range(N):
        theta[k] = x
        x, v = x + v * T + u[k] * T * T / 2, v + u[k] * T
    y = _run(make_observer(fo, xo, T, n=1), {"q": theta[:, None], "u": u[:, None]},
             "q_observed")[:, 0]
    # the error obeys e[n+1] = A e[n]: its decay is the slowest pole's |z|^n
    decay = float(np.max(np.abs(poles))) ** np.arange(N)
    assert abs(y[0] - theta[0]) == pytest.approx(0.01, rel=1e-12)
    assert np.all(np.abs(y - theta) <= 0.01 * 10 * decay * (1 + np.arange(N)) + 1e-13)


# ------------------------------------------------------------------ corrector (4.11-4.15)
@pytest.mark.parametrize("rate", RATES)
@pytest.mark.parametrize(("f_frac", "xc"), [(None, 1 / math.sqrt(2)), (0.45, 0.3)])
def test_corrector_and_substitute_signal_against_scipy_bilinear(rate, f_frac, xc):
    T = 1.0 / rate
    fc = 6.5 if f_frac is None else f_frac * rate
    rng = np.random.default_rng(int(rate) + 3)
    th, tho, vo = (rng.standard_normal(N) for _ in range(3))
    block = make_corrector(fc, xc, T, n=1)
    ins = {"q": th[:, None], "q_observed": tho[:, None], "qd_observed": vo[:, None]}
    out = {p: _run(block, ins, p)[:, 0] for p in ("q_correction", "q_substitute",
                                                  "qd_substitute")}
    w = 2 * math.pi * fc
    r = th - tho                                                 # eq. 4.11
    thc = scipy.signal.lfilter(*scipy.signal.bilinear([w * w], [1, 2 * xc * w, w * w],
                                                      fs=rate), r)
    dthc = scipy.signal.lfilter(*scipy.signal.bilinear([w * w, 0.0], [1, 2 * xc * w, w * w],
                                                       fs=rate), r)
    # a slow corrector (6.5 Hz at 4 kHz) has coefficients ~1e-5 and poles near 1: the
    # state-space and transfer-function round-offs differ by ~1e-13 over 600 samples
    np.testing.assert_allclose(out["q_correction"], thc, atol=1e-12)
    # theta_s = theta_o + theta_c: Fig. 4.1's "+ +", not eq. 4.15's printed "-"
    np.testing.assert_allclose(out["q_substitute"], tho + thc, atol=1e-12)
    np.testing.assert_allclose(out["qd_substitute"], vo + dthc,
                               atol=1e-12 * max(1.0, float(np.max(np.abs(dthc)))))


# ------------------------------------------------------------------ quantiser and DAC
def test_vertical_encoder_rounds_to_the_nearest_0_444_um_count():
    d = 0.444e-6
    q = make_quantizer(d, 1)
    ctx = q.CreateDefaultContext()
    rng = np.random.default_rng(11)
    # the stroke and beyond, both signs; values a floating tie away from a half count
    xs = np.r_[rng.uniform(-0.9, 0.9, 3000), rng.uniform(-50, 50, 300) * d]
    xs = xs[np.abs(xs / d - np.floor(xs / d) - 0.5) > 1e-6]
    for x in xs:
        q.GetInputPort("q").FixValue(ctx, [x])
        y = q.GetOutputPort("q_quantized").Eval(ctx)[0]
        # d floor(x / d + 1/2), exact to the round-off of 2e6 counts (2e6 * eps * d)
        assert abs(y - math.floor(x / d + 0.5) * d) <= 1e-15


def test_dac_rounds_half_up_saturates_at_16_bits_and_scales_by_the_amplifier():
    kc, ka = np.array([131.0, 283.0, 356.0]), np.array([118.0, 292.0, 408.0])
    dac = make_dac(kc, ka, size=3)
    ctx = dac.CreateDefaultContext()
    rng = np.random.default_rng(5)
    taus = np.r_[rng.standard_normal((500, 3)) * [80.0, 40.0, 150.0],
                 [[0.5 / 131, -0.5 / 283, 1.5 / 356], [300.0, -200.0, 1e9]]]
    for tau in taus:
        dac.GetInputPort("tau_cmd").FixValue(ctx, tau)
        counts = np.clip(np.floor(tau * kc + 0.5), -32768, 32767)      # eq. 2.8
        np.testing.assert_array_equal(dac.GetOutputPort("counts").Eval(ctx), counts)
        np.testing.assert_allclose(dac.GetOutputPort("tau").Eval(ctx), counts / ka,
                                   rtol=1e-15)


# ------------------------------------------------------------------ bad inputs
T1 = 1e-3
BAD = [
    # (call, what the message must start with, the value it must show)
    (lambda: tustin_lowpass_coefficients(-400.0, 0.7, T1), "lowpass freq_hz", "-400"),
    (lambda: tustin_lowpass_coefficients(400.0, -0.7, T1), "lowpass damping", "-0.7"),
    (lambda: tustin_lowpass_coefficients(math.nan, 0.7, T1), "lowpass freq_hz", "nan"),
    (lambda: tustin_lowpass_coefficients(0.0, 0.7, T1), "lowpass freq_hz", "0.0"),
    (lambda: tustin_lowpass_coefficients(500.0, 0.7, T1), "lowpass freq_hz", "500"),
    (lambda: tustin_lowpass_coefficients(400.0, 0.7, math.nan), "period", "nan"),
    (lambda: tustin_lowpass_coefficients(400.0, 0.7, -1e-3), "period", "-0.001"),
    (lambda: make_lowpass(700.0, 0.7, T1), "lowpass freq_hz", "700"),
    (lambda: make_lowpass(300.0, 0.7, 1 / 500), "lowpass freq_hz", "300"),
    (lambda: make_observer(600.0, 0.7, T1), "observer freq_hz", "600"),
    (lambda: make_corrector(500.0, 0.7, T1), "corrector freq_hz", "500"),
    (lambda: observer_discrete(-5.0, 0.7, T1), "observer freq_hz", "-5"),
    (lambda: observer_discrete(5.0, -0.7, T1), "observer damping", "-0.7"),
    (lambda: observer_discrete(math.nan, 0.7, T1), "observer freq_hz", "nan"),
    (lambda: observer_model(-5.0, 1.0), "observer freq_hz", "-5"),
    (lambda: corrector_model(5.0, -1.0), "corrector damping", "-1"),
    (lambda: second_order_lowpass(0.0, 0.7), "lowpass freq_hz", "0"),
    (lambda: make_vertical_pd(VerticalPdGains(), period=1 / 500, model_mass_kg=20.5),
     "VerticalPdGains.lowpass_hz", "400"),
]


@pytest.mark.parametrize(("call", "name", "value"), BAD)
def test_bad_filter_inputs_are_refused_naming_the_value(call, name, value):
    """Before: a negative frequency or damping gave a Tustin lowpass with poles at
    |z| = 2.30 (400 Hz, 1 kHz) and an observer at |z| = 1.022 (5 Hz), silently; NaN gave
    numpy's LinAlgError, 0 Hz an AttributeError; cut-offs at or beyond Nyquist (700 Hz at
    1 kHz, Table N.1's 400 Hz at 500 Hz) were folded by the Tustin map onto slower filters
    (400 Hz at 500 Hz acts at 190 Hz) without a word."""
    with pytest.raises(ValueError, match=f"^{name} ") as err:
        call()
    assert value in str(err.value)


@pytest.mark.parametrize("rate", RATES)
def test_a_cut_off_just_below_nyquist_is_accepted(rate):
    T = 1.0 / rate
    b, a = tustin_lowpass_coefficients(0.499 * rate, 0.7, T)
    assert np.all(np.abs(np.roots(a)) < 1.0)
    assert sum(b) / sum(a) == pytest.approx(1.0, rel=1e-12)
    make_lowpass(0.499 * rate, 0.7, T, n=1)
    make_corrector(0.499 * rate, 0.7, T, n=1)
    make_observer(0.499 * rate, 0.7, T, n=1)
