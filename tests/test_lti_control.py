"""python-control as the LTI core's partner: conversions both ways, and python-control's own
tools on our exact sampled-data loops giving our numbers."""

from __future__ import annotations

import math

import control
import numpy as np
import pytest

from scara_drake.analysis import open_loop
from scara_drake.lti import LinearModel, sampled_plant

F = np.geomspace(0.5, 400.0, 60)


def _second_order(wn=2 * math.pi * 20, zeta=0.3, **kw):
    return LinearModel.from_tf([wn * wn], [1.0, 2 * zeta * wn, wn * wn], **kw)


def test_continuous_round_trip_keeps_response_and_names():
    m = LinearModel(_second_order().A, _second_order().B, _second_order().C,
                    _second_order().D, input_names=("tau",), output_names=("q",))
    sys = m.to_control()
    assert isinstance(sys, control.StateSpace) and sys.dt == 0
    assert sys.input_labels == ["tau"] and sys.output_labels == ["q"]
    np.testing.assert_allclose(sys(2j * np.pi * F).reshape(-1), m.frf(F)[:, 0, 0], rtol=1e-12)
    back = LinearModel.from_control(sys)
    assert back.dt is None and back.input_names == ("tau",)
    np.testing.assert_allclose(back.frf(F), m.frf(F), rtol=1e-12)


def test_discrete_model_keeps_dt_and_absorbs_whole_sample_delays():
    T = 1e-3
    m = LinearModel(*(getattr(_second_order().c2d(T), k) for k in "ABCD"), dt=T,
                    input_delay_s=2 * T)
    sys = m.to_control()
    assert sys.dt == T and sys.nstates == m.n_states + 2        # z^-2 as two states
    z = np.exp(2j * np.pi * F * T)
    np.testing.assert_allclose(sys(z).reshape(-1), m.frf(F)[:, 0, 0], rtol=1e-10)
    # the delay is exactly z^-2 of the delay-free model
    free = LinearModel(m.A, m.B, m.C, m.D, dt=T)
    np.testing.assert_allclose(sys(z).reshape(-1), free.frf(F)[:, 0, 0] * z ** -2, rtol=1e-10)
    np.testing.assert_allclose(LinearModel.from_control(sys).frf(F), m.frf(F), rtol=1e-10)


def test_fractional_discrete_delay_is_refused_by_name():
    m = LinearModel(*(getattr(_second_order().c2d(1e-3), k) for k in "ABCD"), dt=1e-3,
                    output_delay_s=0.25e-3)
    with pytest.raises(ValueError, match="fractional delays.*0.00025"):
        m.to_control()


def test_continuous_delay_needs_a_pade_order_and_then_matches_at_low_frequency():
    tau = 1 / 3000  # App. M: Td = 1/3 ms
    m = LinearModel(*(getattr(_second_order(), k) for k in "ABCD"), input_delay_s=tau)
    with pytest.raises(ValueError, match="pade_order"):
        m.to_control()
    with pytest.raises(ValueError, match="pade_order"):
        m.to_control(pade_order=0)
    sys = m.to_control(pade_order=4)
    assert sys.nstates == m.n_states + 4
    f = F[F < 200]
    # a 4th-order Pade of 1/3 ms is exact to far better than 1e-6 below 200 Hz
    np.testing.assert_allclose(sys(2j * np.pi * f).reshape(-1), m.frf(f)[:, 0, 0],
                               rtol=1e-6)


@pytest.mark.parametrize("order", [6, 8, 10])
def test_high_order_pade_of_mimo_delays_is_exact_where_the_approximant_is(order):
    """A 3 x 2 model with per-channel input and output delays (0 to 3 ms): every channel
    of to_control(pade_order=...) is the analytic e^{-j w tau_out} G(jw) e^{-j w tau_in},
    G = C (jwI - A)^-1 B + D solved here, to rounding below 40 Hz (w tau <= 0.75, where a
    Pade approximant of order >= 6 is exact to 1e-12). The companion form of
    control.pade(0.5 ms, 8) has coefficients up to 1e26: realised that way, the series
    connection gave a response 115 % off."""
    rng = np.random.default_rng(3)
    A = rng.normal(size=(5, 5)) - 3 * np.eye(5)
    B, C, D = rng.normal(size=(5, 2)), rng.normal(size=(3, 5)), rng.normal(size=(3, 2))
    d_in, d_out = np.array([1e-3, 3e-3]), np.array([0.0, 2e-3, 5e-4])
    m = LinearModel(A, B, C, D, input_delay_s=d_in, output_delay_s=d_out)
    f = np.array([0.3, 1.0, 7.0, 40.0])
    ref = np.array([np.exp(-1j * w * d_out)[:, None]
                    * (C @ np.linalg.solve(1j * w * np.eye(5) - A, B) + D)
                    * np.exp(-1j * w * d_in)[None, :] for w in 2 * np.pi * f])
    for minimal in (False, True):
        sys = m.to_control(pade_order=order, minimal=minimal)
        assert sys.nstates == 5 + 4 * order
        got = np.array([np.asarray(sys(1j * w)).reshape(3, 2) for w in 2 * np.pi * f])
        assert np.max(np.abs(got - ref)) < 1e-10 * np.max(np.abs(ref))


def test_from_control_refuses_unspecified_sampling_time_and_reads_transfer_functions():
    with pytest.raises(ValueError, match="dt=True"):
        LinearModel.from_control(control.ss([[0.5]], [[1.0]], [[1.0]], [[0.0]], True))
    g = control.tf([1.0], [1.0, 0.0, 0.0])
    m = LinearModel.from_control(g)
    np.testing.assert_allclose(m.frf([10.0])[0, 0, 0], 1 / (2j * np.pi * 10) ** 2, rtol=1e-12)
    with pytest.raises(TypeError):
        LinearModel.from_control("not a system")


@pytest.mark.parametrize("dt", [None, 0.01])
def test_from_control_reads_a_mimo_transfer_function_without_slycot(dt):
    """A 2 x 2 TransferFunction (python-control's own MIMO tf2ss needs slycot): every
    entry's response is its polynomial ratio N_ij(x) / D_ij(x) at x = jw or e^{jwT},
    evaluated here with numpy.polyval; dt and the signal names are kept."""
    num = [[[1.0], [2.0, 1.0]], [[3.0], [1.0, 0.0]]]
    den = [[[1.0, 2.0], [1.0, 3.0, 2.0]], [[1.0, 5.0], [1.0, 4.0, 4.0]]]
    tf = control.tf(num, den, 0 if dt is None else dt, inputs=["a", "b"], outputs=["x", "y"])
    m = LinearModel.from_control(tf)
    assert m.dt == dt and m.input_names == ("a", "b") and m.output_names == ("x", "y")
    f = np.array([0.3, 1.0, 7.0, 33.0])
    x = 2j * np.pi * f if dt is None else np.exp(2j * np.pi * f * dt)
    ref = np.array([[[np.polyval(num[i][j], xi) / np.polyval(den[i][j], xi)
                      for j in range(2)] for i in range(2)] for xi in x])
    np.testing.assert_allclose(m.frf(f), ref, rtol=1e-12)


@pytest.mark.parametrize("structure", ["pd", "observer_corrector"])
def test_python_control_margins_on_our_sampled_data_loop(structure):
    """python-control on L = -C P built from LoopAnalysis.plant / .controller: its own
    frequency response (what bode_plot draws) and stability_margins give our section-4.2
    numbers. (Its 'poly' margin method is unreliable on these loops -- the MIMO product keeps
    every joint's double integrator, repeated poles at z = 1 -- so margins go through its
    frequency-response data, as python-control itself falls back to.)"""
    q = [math.pi] * 3
    f = np.geomspace(0.1, 499.0, 4000)
    la = open_loop(q, outer_loop=structure, flexible=False, freqs_hz=f)
    L = -(la.controller.to_control() * la.plant.to_control())
    for j, joint in enumerate(la.joints):
        resp = control.frequency_response(L[j, j], 2 * np.pi * f)
        np.testing.assert_allclose(np.asarray(resp.complex).reshape(-1), la.L[:, j, j],
                                   rtol=1e-8)
        gm, pm, sm, wpc, wgc, wms = control.stability_margins(control.frd(L[j, j],
                                                                          2 * np.pi * f))
        m = joint.margins
        assert wgc / (2 * math.pi) == pytest.approx(m.crossover_hz, rel=1e-6)
        assert wpc / (2 * math.pi) == pytest.approx(m.phase_crossover_hz, rel=1e-4)
        assert pm == pytest.approx(m.phase_margin_deg, abs=1e-3)
        assert 20 * math.log10(gm) == pytest.approx(m.gain_margin_db, abs=1e-3)
        # the stability margin is the modulus margin, 1 / sensitivity peak
        assert -20 * math.log10(sm) == pytest.approx(m.sensitivity_peak_db, abs=1e-3)


def test_sampled_plant_converts_with_its_delay_states():
    T, tc = 1e-3, 5 / 24 * 1e-3
    d = sampled_plant(LinearModel.from_tf([1.0], [1.0, 0.0, 0.0]), T, tc)
    sys = d.to_control()
    assert sys.dt == T
    z = np.exp(2j * np.pi * F * T)
    np.testing.assert_allclose(sys(z).reshape(-1), d.frf(F)[:, 0, 0], rtol=1e-10)
