"""Tests of scara_drake.lti (linearize, hold) (discrete AutoDiff linearisation, sampled plant,
continuous Taylor approximation).

References: hand series composition of discrete state-space blocks, the ZOH equivalent of
1/s^2 (A = [[1, T], [0, 1]], B = [[T^2/2], [T]]), closed-form piecewise-polynomial
integration of a double integrator under a held, delayed input (App. M: the torque computed
at t_n acts on [t_n + Tc, t_(n+1) + Tc)), and M(q)^-1 of the rigid-body model at rest.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.signal
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import Adder, Integrator, LinearSystem, ZeroOrderHold

from scara_drake import dynamics
from scara_drake.lti import (
    LinearModel,
    get_all_discrete,
    linearize_continuous,
    linearize_discrete,
    sampled_plant,
)
from scara_drake.systems.decoupler import make_decoupler
from scara_drake.systems.plant import make_plant

T = 1e-3


def _random_discrete(rng, n, m, p):
    A = rng.standard_normal((n, n))
    A *= 0.9 / max(abs(np.linalg.eigvals(A)))
    return A, rng.standard_normal((n, m)), rng.standard_normal((p, n)), rng.standard_normal((p, m))


def _series_chain(rng, *, hold: bool):
    """LinearSystem 1 -> [ZOH ->] LinearSystem 2, all at period T (one group per block)."""
    A1, B1, C1, D1 = _random_discrete(rng, 2, 2, 2)
    A2, B2, C2, D2 = _random_discrete(rng, 3, 2, 1)
    b = DiagramBuilder()
    s1 = b.AddSystem(LinearSystem(A1, B1, C1, D1, T))
    port = s1.get_output_port(0)
    if hold:
        zoh = b.AddSystem(ZeroOrderHold(T, 2))
        b.Connect(port, zoh.get_input_port(0))
        port = zoh.get_output_port(0)
    s2 = b.AddSystem(LinearSystem(A2, B2, C2, D2, T))
    b.Connect(port, s2.get_input_port(0))
    b.ExportInput(s1.get_input_port(0), "u")
    b.ExportOutput(s2.get_output_port(0), "y")
    b.ExportOutput(s1.get_output_port(0), "y1")
    diagram = b.Build()
    return diagram, (A1, B1, C1, D1), (A2, B2, C2, D2)


def _check_frf(model, blocks, extra_delay):
    freqs = np.array([1.0, 37.0, 210.0, 480.0])
    G = model.frf(freqs)
    for k, zk in enumerate(np.exp(2j * math.pi * freqs * T)):
        (A1, B1, C1, D1), (A2, B2, C2, D2) = blocks
        g1 = C1 @ np.linalg.solve(zk * np.eye(2) - A1, B1) + D1
        g2 = C2 @ np.linalg.solve(zk * np.eye(3) - A2, B2) + D2
        np.testing.assert_allclose(G[k], g2 @ g1 / zk**extra_delay, rtol=1e-10)


def test_linearize_discrete_series_composition(rng):
    diagram, (A1, B1, C1, D1), (A2, B2, C2, D2) = _series_chain(rng, hold=False)
    ctx = diagram.CreateDefaultContext()
    assert ctx.num_discrete_state_groups() == 2  # Drake's Linearize refuses this
    model = linearize_discrete(diagram, ctx, input_ports=["u"], output_ports=["y"], period=T)
    assert model.dt == T and model.n_states == 5
    # hand composition, states [x1; x2] (the order the systems were added), u2 = C1 x1 + D1 u
    Z = np.zeros
    np.testing.assert_allclose(model.A, np.block([[A1, Z((2, 3))], [B2 @ C1, A2]]), atol=1e-14)
    np.testing.assert_allclose(model.B, np.vstack([B1, B2 @ D1]), atol=1e-14)
    np.testing.assert_allclose(model.C, np.hstack([D2 @ C1, C2]), atol=1e-14)
    np.testing.assert_allclose(model.D, D2 @ D1, atol=1e-14)
    _check_frf(model, ((A1, B1, C1, D1), (A2, B2, C2, D2)), 0)  # G2(z) G1(z)


def test_linearize_discrete_series_composition_with_a_hold(rng):
    diagram, (A1, B1, C1, D1), (A2, B2, C2, D2) = _series_chain(rng, hold=True)
    ctx = diagram.CreateDefaultContext()
    assert ctx.num_discrete_state_groups() == 3
    model = linearize_discrete(diagram, ctx, input_ports=["u"], output_ports=["y"], period=T)
    assert model.dt == T and model.n_states == 7
    # states [x1; z; x2]: x1+ = A1 x1 + B1 u; z+ = C1 x1 + D1 u (the hold latches y1);
    # x2+ = A2 x2 + B2 z; y = C2 x2 + D2 z
    _check_frf(model, ((A1, B1, C1, D1), (A2, B2, C2, D2)), 1)  # G2(z) z^-1 G1(z)
    Z = np.zeros
    A = np.block([[A1, Z((2, 2)), Z((2, 3))], [C1, Z((2, 2)), Z((2, 3))],
                  [Z((3, 2)), B2, A2]])
    np.testing.assert_allclose(model.A, A, atol=1e-14)
    np.testing.assert_allclose(model.B, np.vstack([B1, D1, Z((3, 2))]), atol=1e-14)
    np.testing.assert_allclose(model.C, np.hstack([Z((1, 2)), D2, C2]), atol=1e-14)


def test_linearize_discrete_several_outputs_and_feedthrough(rng):
    diagram, (A1, B1, C1, D1), _ = _series_chain(rng, hold=False)
    model = linearize_discrete(diagram, input_ports=["u"], output_ports=["y1", "y"], period=T)
    assert model.n_outputs == 3
    np.testing.assert_allclose(model.C[:2], np.hstack([C1, np.zeros((2, 3))]), atol=1e-14)
    np.testing.assert_allclose(model.D[:2], D1, atol=1e-14)  # y1 has direct feedthrough


def test_linearize_discrete_uses_the_context_state_and_inputs(nominal):
    """A stateless nonlinear block: the tangent map at the operating point of the context."""
    dec = make_decoupler(nominal, backend="bps")
    ctx = dec.CreateDefaultContext()
    q, qd, u = np.array([0.4, 2.0, -1.0]), np.array([1.0, -0.5, 2.0]), np.array([2.0, 1.0, 0.5])
    dec.GetInputPort("q").FixValue(ctx, q)
    dec.GetInputPort("qd").FixValue(ctx, qd)
    dec.GetInputPort("u").FixValue(ctx, u)
    model = linearize_discrete(dec, ctx, input_ports=["u", "qd"], output_ports=["tau"], period=T)
    assert model.n_states == 0
    M = dynamics.mass_matrix(q, nominal.bps())
    np.testing.assert_allclose(model.D[:, :3], M, rtol=1e-12)
    h = 1e-6
    for k in range(3):
        e = np.zeros(3)
        e[k] = h
        dh = (dynamics.bias(q, qd + e, nominal.bps())
              - dynamics.bias(q, qd - e, nominal.bps())) / (2 * h)
        np.testing.assert_allclose(model.D[:, 3 + k], dh, rtol=1e-6, atol=1e-9)


def test_linearize_discrete_around_a_nonzero_state(rng):
    """The operating point comes from the context's discrete state (all groups)."""
    diagram, *_ = _series_chain(rng, hold=False)
    ctx = diagram.CreateDefaultContext()
    x0 = rng.standard_normal(5)
    ctx.SetDiscreteState(0, x0[:2])
    ctx.SetDiscreteState(1, x0[2:])
    np.testing.assert_array_equal(get_all_discrete(ctx), x0)
    m0 = linearize_discrete(diagram, input_ports=["u"], output_ports=["y"], period=T)
    m1 = linearize_discrete(diagram, ctx, input_ports=["u"], output_ports=["y"], period=T)
    np.testing.assert_allclose(m1.A, m0.A, atol=1e-14)  # linear: the same tangent map
    np.testing.assert_allclose(m1.B, m0.B, atol=1e-14)


def test_linearize_discrete_unfixed_inputs_default_to_zero():
    b = DiagramBuilder()
    add = b.AddSystem(Adder(2, 1))
    sys = b.AddSystem(LinearSystem([[0.5]], [[1.0]], [[2.0]], [[0.0]], T))
    b.ExportInput(add.get_input_port(0), "u")
    b.ExportInput(add.get_input_port(1), "d")
    b.Connect(add.get_output_port(0), sys.get_input_port(0))
    b.ExportOutput(sys.get_output_port(0), "y")
    diagram = b.Build()
    model = linearize_discrete(diagram, input_ports=["u"], output_ports=["y"], period=T)
    np.testing.assert_allclose([model.A[0, 0], model.B[0, 0], model.C[0, 0]], [0.5, 1.0, 2.0])


def test_linearize_discrete_fixed_other_input_is_used():
    b = DiagramBuilder()
    add = b.AddSystem(Adder(2, 1))
    sys = b.AddSystem(LinearSystem([[0.5]], [[1.0]], [[2.0]], [[0.0]], T))
    b.ExportInput(add.get_input_port(0), "u")
    b.ExportInput(add.get_input_port(1), "d")
    b.Connect(add.get_output_port(0), sys.get_input_port(0))
    b.ExportOutput(sys.get_output_port(0), "y")
    diagram = b.Build()
    ctx = diagram.CreateDefaultContext()
    diagram.GetInputPort("d").FixValue(ctx, [3.0])
    model = linearize_discrete(diagram, ctx, input_ports=[0], output_ports=[0], period=T)
    np.testing.assert_allclose([model.A[0, 0], model.B[0, 0], model.C[0, 0], model.D[0, 0]],
                               [0.5, 1.0, 2.0, 0.0])


def test_linearize_discrete_rejects_continuous_and_unknown_ports(rng):
    b = DiagramBuilder()
    integ = b.AddSystem(Integrator(1))
    b.ExportInput(integ.get_input_port(0), "u")
    b.ExportOutput(integ.get_output_port(0), "y")
    with pytest.raises(ValueError, match="continuous"):
        linearize_discrete(b.Build(), input_ports=["u"], output_ports=["y"], period=T)
    diagram, *_ = _series_chain(rng, hold=False)
    with pytest.raises(ValueError, match="no input port 'tau'.*'u'"):
        linearize_discrete(diagram, input_ports=["tau"], output_ports=["y"], period=T)
    with pytest.raises(ValueError, match="no output port 'q'"):
        linearize_discrete(diagram, input_ports=["u"], output_ports=["q"], period=T)


# ------------------------------------------------------------------ sampled plant
def _double_integrator():
    return LinearModel([[0.0, 1.0], [0.0, 0.0]], [[0.0], [1.0]], [[1.0, 0.0]], [[0.0]])


def test_sampled_double_integrator_without_delay_is_the_zoh_closed_form():
    d = sampled_plant(_double_integrator(), T, 0.0)
    assert d.dt == T
    np.testing.assert_allclose(d.A, [[1.0, T], [0.0, 1.0]], rtol=1e-14, atol=1e-18)
    np.testing.assert_allclose(d.B, [[T * T / 2], [T]], rtol=1e-12)
    np.testing.assert_array_equal(d.C, [[1.0, 0.0]])
    np.testing.assert_array_equal(d.D, [[0.0]])


def _held_delayed_double_integrator(u, period, delay, x0=(0.0, 0.0)):
    """Exact samples of y'' = tau, tau = u[n-1] on [t_n, t_n + Tc), u[n] on [t_n + Tc, t_n+1)."""
    y, v = x0
    ys = []
    for n in range(len(u)):
        ys.append(y)
        u_prev = u[n - 1] if n >= 1 else 0.0
        for h, tau in ((delay, u_prev), (period - delay, u[n])):
            y += v * h + tau * h * h / 2
            v += tau * h
    return np.array(ys)


@pytest.mark.parametrize("delay", [1e-4, 1.0 / 3000.0 - 1.25e-4, 0.5e-3, 0.95e-3])
def test_sampled_plant_with_delay_matches_exact_integration(delay, rng):
    n = 200
    u = rng.standard_normal(n)
    d = sampled_plant(_double_integrator(), T, delay)
    assert d.n_states == 3  # [x; u_prev]
    x = np.zeros(3)
    ys = []
    for k in range(n):
        ys.append((d.C @ x + d.D @ [u[k]])[0])
        x = d.A @ x + d.B @ [u[k]]
    ref = _held_delayed_double_integrator(u, T, delay)
    np.testing.assert_allclose(ys, ref, rtol=0, atol=1e-12 * max(1.0, np.max(np.abs(ref))))


def test_sampled_plant_delay_hand_matrices():
    # x[n+1] = Phi x + G1 u[n-1] + G0 u[n]; for 1/s^2, with r = T - Tc:
    #   G0 = [r^2/2, r]; G1 = Phi(r) [Tc^2/2, Tc] = [Tc^2/2 + r Tc, Tc]
    tc = 0.3e-3
    r = T - tc
    d = sampled_plant(_double_integrator(), T, tc)
    np.testing.assert_allclose(d.A[:2, :2], [[1, T], [0, 1]], atol=1e-15)
    np.testing.assert_allclose(d.A[:2, 2], [tc * tc / 2 + r * tc, tc], rtol=1e-12)
    np.testing.assert_allclose(d.A[2], 0.0)
    np.testing.assert_allclose(d.B[:, 0], [r * r / 2, r, 1.0], rtol=1e-12)
    # G0 + G1 = ZOH Gamma: a constant input does not care about the switching time
    np.testing.assert_allclose(d.A[:2, 2] + d.B[:2, 0], [T * T / 2, T], rtol=1e-12)


def test_sampled_plant_feedthrough_acts_with_the_previous_input(rng):
    """G = (s + 3)/(s + 1) = 1 + 2/(s + 1): y(t_n) = x(t_n) * 2 + 1 * tau(t_n) = ... u[n-1]."""
    plant = LinearModel([[-1.0]], [[1.0]], [[2.0]], [[1.0]])
    tc = 0.4e-3
    d = sampled_plant(plant, T, tc)
    n = 50
    u = rng.standard_normal(n)
    x, xd, ys, ref = 0.0, np.zeros(2), [], []
    for k in range(n):
        u_prev = u[k - 1] if k else 0.0
        ref.append(2 * x + u_prev)  # the torque acting at t_n is still u[n-1]
        ys.append((d.C @ xd + d.D @ [u[k]])[0])
        xd = d.A @ xd + d.B @ [u[k]]
        for h, tau in ((tc, u_prev), (T - tc, u[k])):  # exact first-order step
            x = math.exp(-h) * x + (1 - math.exp(-h)) * tau
    np.testing.assert_allclose(ys, ref, rtol=1e-12, atol=1e-14)


def test_sampled_plant_mimo_zoh_matches_scipy(rng):
    A = rng.standard_normal((4, 4)) - 3 * np.eye(4)
    B, C, D = rng.standard_normal((4, 2)), rng.standard_normal((3, 4)), rng.standard_normal((3, 2))
    plant = LinearModel(A, B, C, D, input_names=("a", "b"), output_names=("x", "y", "z"))
    d = sampled_plant(plant, 2e-3)
    Ad, Bd, Cd, Dd, _ = scipy.signal.cont2discrete((A, B, C, D), 2e-3, method="zoh")
    np.testing.assert_allclose(d.A, Ad, rtol=1e-10, atol=1e-14)
    np.testing.assert_allclose(d.B, Bd, rtol=1e-10, atol=1e-14)
    np.testing.assert_array_equal(d.D, D)
    assert d.input_names == ("a", "b") and d.output_names == ("x", "y", "z")
    dd = sampled_plant(plant, 2e-3, 0.5e-3)
    assert dd.n_states == 6
    # at DC the delay does not matter
    dc = lambda m: m.C @ np.linalg.solve(np.eye(m.n_states) - m.A, m.B) + m.D  # noqa: E731
    np.testing.assert_allclose(dc(dd), dc(d), rtol=1e-9)
    np.testing.assert_allclose(dc(d), D - C @ np.linalg.solve(A, B), rtol=1e-9)


def test_sampled_plant_frequency_response_has_the_extra_delay_phase():
    """At low frequency the delay adds about -360 Tc f degrees to the ZOH-equivalent phase."""
    tc = 0.4e-3
    f = np.array([1.0, 2.0, 5.0])
    g0 = sampled_plant(_double_integrator(), T, 0.0).frf(f)[:, 0, 0]
    g1 = sampled_plant(_double_integrator(), T, tc).frf(f)[:, 0, 0]
    dphi = np.degrees(np.angle(g1 / g0))
    np.testing.assert_allclose(dphi, -360 * tc * f, rtol=1e-3)
    np.testing.assert_allclose(np.abs(g1 / g0), 1.0, atol=1e-5)


@pytest.mark.parametrize(("period", "delay"), [(T, T), (T, -1e-4), (T, 2e-3), (0.0, 0.0),
                                               (-T, 0.0)])
def test_sampled_plant_rejects_bad_timing(period, delay):
    with pytest.raises(ValueError, match="delay_s"):
        sampled_plant(_double_integrator(), period, delay)


def test_sampled_plant_rejects_discrete_plants():
    with pytest.raises(ValueError, match="continuous"):
        sampled_plant(sampled_plant(_double_integrator(), T), T)


# ------------------------------------------------------------------ continuous linearisation
@pytest.fixture(scope="module")
def clamped_plant():
    from scara_drake import ScaraParameters

    return make_plant(ScaraParameters.nominal(), vertical="clamped")


def test_linearize_continuous_scara_at_rest(clamped_plant, nominal, rng):
    plant = clamped_plant
    ctx = plant.CreateDefaultContext()
    for _ in range(3):
        q = rng.uniform(-math.pi, math.pi, 3)
        plant.SetPositions(ctx, q)
        plant.SetVelocities(ctx, np.zeros(3))
        plant.get_actuation_input_port().FixValue(ctx, np.zeros(3))
        m = linearize_continuous(plant, ctx, input_port="actuation", output_port="state")
        Minv = np.linalg.inv(dynamics.mass_matrix(q, nominal.bps()))
        np.testing.assert_allclose(m.B[3:], Minv, rtol=1e-9, atol=1e-12)
        np.testing.assert_allclose(m.B[:3], 0.0, atol=1e-14)
        # at rest and without gravity on vertical axes: a pure double integrator per joint
        expect_A = np.block([[np.zeros((3, 3)), np.eye(3)], [np.zeros((3, 3)),
                                                             np.zeros((3, 3))]])
        np.testing.assert_allclose(m.A, expect_A, atol=1e-10)
        np.testing.assert_allclose(m.C, np.eye(6), atol=1e-14)
        np.testing.assert_allclose(m.D, 0.0, atol=1e-14)
    # port indices work as well as names
    m2 = linearize_continuous(plant, ctx, input_port=plant.get_actuation_input_port().get_index(),
                              output_port=plant.get_state_output_port().get_index())
    np.testing.assert_allclose(m2.B, m.B, rtol=1e-14)


def test_linearize_continuous_moving_scara(clamped_plant, nominal):
    """With qd != 0 the velocity block is -M^-1 dh/dqd (no equilibrium needed)."""
    plant = clamped_plant
    ctx = plant.CreateDefaultContext()
    q, qd = np.array([0.2, 1.9, -0.8]), np.array([1.5, -2.0, 0.7])
    plant.SetPositions(ctx, q)
    plant.SetVelocities(ctx, qd)
    plant.get_actuation_input_port().FixValue(ctx, np.zeros(3))
    m = linearize_continuous(plant, ctx, input_port="actuation", output_port="state")
    a = nominal.bps()
    h = 1e-6
    for k in range(3):
        e = np.zeros(3)
        e[k] = h
        dq = (dynamics.forward_dynamics(q, qd + e, np.zeros(3), a)
              - dynamics.forward_dynamics(q, qd - e, np.zeros(3), a)) / (2 * h)
        np.testing.assert_allclose(m.A[3:, 3 + k], dq, rtol=1e-6, atol=1e-7)


def test_linearize_continuous_unknown_port(clamped_plant):
    ctx = clamped_plant.CreateDefaultContext()
    with pytest.raises(ValueError, match="no input port 'torque'"):
        linearize_continuous(clamped_plant, ctx, input_port="torque", output_port="state")


def test_sampled_data_route_agrees_with_drakes_linearize_where_drake_can(nominal):
    """A sampled-data loop with a single discrete group (the exact sampled plant as one
    LinearSystem, a static feedback gain): Drake's Linearize works there and must agree with
    our AutoDiff route and with the state-space feedback composition."""
    from pydrake.systems.framework import DiagramBuilder
    from pydrake.systems.primitives import Adder, Linearize, LinearSystem, MatrixGain

    from scara_drake.analysis.decoupling import decoupled_linear_model
    from scara_drake.lti import linearize_discrete, sampled_plant
    from scara_drake.lti.model import LinearModel

    T = 1e-3
    cont = decoupled_linear_model([0.3, 1.2, -0.4], plant_params=nominal,
                                  model_params=nominal.perturbed(0.07, np.ones(9)))
    P = sampled_plant(cont, T, 5 / 24 * 1e-3)
    K = np.diag([400.0, 150.0, 600.0])
    b = DiagramBuilder()
    plant = b.AddSystem(LinearSystem(P.A, P.B, P.C, P.D, T))
    gain = b.AddSystem(MatrixGain(-K))
    total = b.AddSystem(Adder(2, 3))
    b.ExportInput(total.get_input_port(0), "r")
    b.Connect(plant.get_output_port(0), gain.get_input_port(0))
    b.Connect(gain.get_output_port(0), total.get_input_port(1))
    b.Connect(total.get_output_port(0), plant.get_input_port(0))
    b.ExportOutput(plant.get_output_port(0), "q")
    d = b.Build()
    ctx = d.CreateDefaultContext()
    d.get_input_port(0).FixValue(ctx, np.zeros(3))
    drake = Linearize(d, ctx)
    ours = linearize_discrete(d, ctx, input_ports=["r"], output_ports=["q"], period=T)
    for name in ("A", "B", "C", "D"):
        np.testing.assert_allclose(getattr(ours, name), getattr(drake, name)(), atol=1e-12)
    fb = P.feedback(LinearModel(np.zeros((0, 0)), np.zeros((0, 3)), np.zeros((3, 0)), K,
                                dt=T))
    f = np.geomspace(0.5, 400, 50)
    np.testing.assert_allclose(ours.frf(f), fb.frf(f), rtol=1e-9, atol=1e-14)
