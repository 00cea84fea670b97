"""Tests of scara_drake.systems.decoupler (computed torque, eq. 3.1, both back ends).

The reference model (``tests/reference_dynamics.py``) is built independently of the library:
the mass matrix from the link Jacobians of the geometry of eq. 2.9 (M = sum m J_v^T J_v +
I J_w^T J_w) and the Coriolis/centrifugal torques from its Christoffel symbols (central
differences). It is also compared with ``scara_drake.dynamics`` (the analytic BPS model of
App. C).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from pydrake.autodiffutils import AutoDiffXd, ExtractGradient, ExtractValue
from pydrake.systems.framework import DiagramBuilder
from reference_dynamics import bias_ref, mass_matrix_ref

from scara_drake import dynamics
from scara_drake.systems.decoupler import make_decoupler, set_decoupler_bps
from scara_drake.systems.plant import make_plant

BACKENDS = ("drake", "bps")


def _tau(decoupler, q, qd, u, bps=None, context=None):
    ctx = decoupler.CreateDefaultContext() if context is None else context
    decoupler.GetInputPort("q").FixValue(ctx, q)
    decoupler.GetInputPort("qd").FixValue(ctx, qd)
    decoupler.GetInputPort("u").FixValue(ctx, u)
    if bps is not None:
        decoupler.GetInputPort("bps").FixValue(ctx, bps)
    return decoupler.GetOutputPort("tau").Eval(ctx).copy()


@pytest.fixture(scope="module")
def perturbed_params():
    from scara_drake import ScaraParameters

    nominal = ScaraParameters.nominal()
    signs = np.array([1, -1, 1, -1, -1, 1, 1, -1, 1], dtype=float)
    return [nominal.perturbed(0.07, signs), nominal.perturbed(0.2, -signs),
            nominal.with_payload(0.5, 0.1)]


def test_reference_model_agrees_with_the_analytic_bps_model(nominal, rng):
    # guards the reference itself: two independent derivations of the same robot
    for _ in range(5):
        q, qd = rng.uniform(-math.pi, math.pi, 3), rng.uniform(-4, 4, 3)
        np.testing.assert_allclose(mass_matrix_ref(q, nominal),
                                   dynamics.mass_matrix(q, nominal.bps()), rtol=1e-12,
                                   atol=1e-14)
        np.testing.assert_allclose(bias_ref(q, qd, nominal), dynamics.bias(q, qd, nominal.bps()),
                                   rtol=1e-6, atol=1e-8)


# ------------------------------------------------------------------ tau = M u + h
@pytest.mark.parametrize("backend", BACKENDS)
def test_computed_torque_equals_rigid_body_model(backend, perturbed_params, rng):
    for params in perturbed_params:
        dec = make_decoupler(params, backend=backend)
        assert dec.get_name() == "decoupler"
        ctx = dec.CreateDefaultContext()
        for _ in range(4):
            q = rng.uniform(-5.5, 5.5, 3)
            qd = rng.uniform(-6.0, 6.0, 3)
            u = rng.uniform(-20.0, 20.0, 3)
            tau = _tau(dec, q, qd, u, context=ctx)
            expect = mass_matrix_ref(q, params) @ u + bias_ref(q, qd, params)
            np.testing.assert_allclose(tau, expect, rtol=1e-7, atol=1e-7)
            np.testing.assert_allclose(tau, dynamics.inverse_dynamics(q, qd, u, params.bps()),
                                       rtol=1e-10, atol=1e-10)


@pytest.mark.parametrize("backend", BACKENDS)
def test_default_model_is_nominal(backend, nominal):
    q, qd, u = np.array([0.3, 2.0, -1.0]), np.array([1.0, -2.0, 0.5]), np.array([3.0, 1.0, -2.0])
    expect = mass_matrix_ref(q, nominal) @ u + bias_ref(q, qd, nominal)
    np.testing.assert_allclose(_tau(make_decoupler(backend=backend), q, qd, u), expect,
                               rtol=1e-7, atol=1e-8)


def test_backends_agree_with_each_other(perturbed_params, rng):
    p = perturbed_params[0]
    d1, d2 = make_decoupler(p, backend="drake"), make_decoupler(p, backend="bps")
    for _ in range(10):
        q, qd, u = rng.uniform(-6, 6, 3), rng.uniform(-10, 10, 3), rng.uniform(-50, 50, 3)
        np.testing.assert_allclose(_tau(d1, q, qd, u), _tau(d2, q, qd, u), rtol=1e-11,
                                   atol=1e-10)


def test_payload_adds_a_point_mass(nominal):
    """G.1-G.3: the payload model equals the nominal arm plus m_p J_p^T J_p at the payload."""
    mp, lp = 0.5, 0.1
    q = np.array([0.4, 2.1, -0.7])
    tau = _tau(make_decoupler(nominal.with_payload(mp, lp)), q, np.zeros(3), np.eye(3)[0])
    # the payload point: wrist + lp along link 3
    t1, t12, t123 = q[0], q[0] + q[1], q.sum()
    Jp = np.array([[-nominal.R1 * math.sin(t1) + nominal.R2 * math.sin(t12)
                    - lp * math.sin(t123), nominal.R2 * math.sin(t12) - lp * math.sin(t123),
                    -lp * math.sin(t123)],
                   [nominal.R1 * math.cos(t1) - nominal.R2 * math.cos(t12)
                    + lp * math.cos(t123), -nominal.R2 * math.cos(t12) + lp * math.cos(t123),
                    lp * math.cos(t123)]])
    M = mass_matrix_ref(q, nominal) + mp * Jp.T @ Jp
    np.testing.assert_allclose(tau, M[:, 0], rtol=1e-10)


# ------------------------------------------------------------------ inertia only
@pytest.mark.parametrize("backend", BACKENDS)
def test_inertia_only_gives_M_u(backend, perturbed_params, rng):
    p = perturbed_params[1]
    dec = make_decoupler(p, backend=backend, inertia_only=True)
    assert [dec.get_input_port(i).get_name() for i in range(3)] == ["q", "qd", "u"]
    for _ in range(4):
        q, qd, u = rng.uniform(-6, 6, 3), rng.uniform(-10, 10, 3), rng.uniform(-30, 30, 3)
        np.testing.assert_allclose(_tau(dec, q, qd, u), mass_matrix_ref(q, p) @ u,
                                   rtol=1e-10, atol=1e-10)


# ------------------------------------------------------------------ runtime model (bps)
def test_set_decoupler_bps_changes_the_model_in_a_context(nominal, perturbed_params):
    dec = make_decoupler(nominal, backend="bps")
    ctx = dec.CreateDefaultContext()
    q, qd, u = np.array([1.0, -2.0, 0.5]), np.array([2.0, 1.0, -3.0]), np.array([4.0, -1.0, 2.0])
    tau_nominal = _tau(dec, q, qd, u, context=ctx)
    new = perturbed_params[2]  # payload model
    set_decoupler_bps(dec, ctx, new)
    tau_new = _tau(dec, q, qd, u, context=ctx)
    np.testing.assert_allclose(tau_new, mass_matrix_ref(q, new) @ u + bias_ref(q, qd, new),
                               rtol=1e-7, atol=1e-8)
    assert np.max(np.abs(tau_new - tau_nominal)) > 1e-2
    # a raw a1..a6 vector works too; a fresh context still has the construction-time model
    set_decoupler_bps(dec, ctx, nominal.bps())
    np.testing.assert_allclose(_tau(dec, q, qd, u, context=ctx), tau_nominal, rtol=1e-13)
    np.testing.assert_allclose(_tau(dec, q, qd, u), tau_nominal, rtol=1e-13)


def test_set_decoupler_bps_inside_a_larger_diagram(nominal, perturbed_params):
    b = DiagramBuilder()
    dec = b.AddSystem(make_decoupler(nominal, backend="bps"))
    for name in ("q", "qd", "u"):
        b.ExportInput(dec.GetInputPort(name), name)
    b.ExportOutput(dec.GetOutputPort("tau"), "tau")
    root = b.Build()
    root_ctx = root.CreateDefaultContext()
    set_decoupler_bps(dec, dec.GetMyMutableContextFromRoot(root_ctx), perturbed_params[0].bps())
    q, qd, u = np.array([0.2, 0.3, 0.4]), np.array([1.0, 1.0, 1.0]), np.array([1.0, 2.0, 3.0])
    expect = dynamics.inverse_dynamics(q, qd, u, perturbed_params[0].bps())
    np.testing.assert_allclose(_tau(root, q, qd, u, context=root_ctx), expect, rtol=1e-12)


@pytest.mark.parametrize("bad", [np.ones(5), np.ones(7), [1, 2, 3, 4, 5, math.nan]])
def test_set_decoupler_bps_rejects_bad_vectors(bad):
    dec = make_decoupler(backend="bps")
    with pytest.raises(ValueError, match="bps"):
        set_decoupler_bps(dec, dec.CreateDefaultContext(), bad)


def test_bps_input_port(nominal, perturbed_params, rng):
    dec = make_decoupler(nominal, backend="bps", bps_input=True)
    assert dec.HasInputPort("bps") and dec.GetInputPort("bps").size() == 6
    for p in perturbed_params:
        q, qd, u = rng.uniform(-3, 3, 3), rng.uniform(-3, 3, 3), rng.uniform(-9, 9, 3)
        np.testing.assert_allclose(_tau(dec, q, qd, u, bps=p.bps()),
                                   mass_matrix_ref(q, p) @ u + bias_ref(q, qd, p),
                                   rtol=1e-7, atol=1e-8)
    # inertia only with a port: M(q; a) u
    dec = make_decoupler(nominal, backend="bps", bps_input=True, inertia_only=True)
    p = perturbed_params[0]
    q, u = np.array([0.1, 1.5, -2.0]), np.array([1.0, 0.0, -1.0])
    np.testing.assert_allclose(_tau(dec, q, np.ones(3) * 5, u, bps=p.bps()),
                               mass_matrix_ref(q, p) @ u, rtol=1e-10)


def test_stacked_state_form_gives_the_same_torques_bit_for_bit(nominal, perturbed_params,
                                                                rng):
    """make_decoupler(stacked_state=True) reads [q; qd] as one port (the fused loop's form,
    no Multiplexer): the torques equal the q/qd form exactly and the link-Jacobian
    reference to 1e-9 relative, for the nominal, perturbed and payload models."""
    for p in [nominal, *perturbed_params]:
        _check_stacked(p, rng)


def _check_stacked(p, rng):
    split, stacked = make_decoupler(p), make_decoupler(p, stacked_state=True)
    assert [stacked.get_input_port(k).get_name() for k in range(2)] == ["state", "u"]
    assert stacked.num_input_ports() == 2 and stacked.GetInputPort("state").size() == 6
    assert "state_mux" not in {s.get_name() for s in stacked.GetSystems()}
    for _ in range(10):
        q, qd, u = rng.uniform(-3, 3, 3), rng.uniform(-5, 5, 3), rng.uniform(-50, 50, 3)
        a = _tau(split, q, qd, u)
        ctx = stacked.CreateDefaultContext()
        stacked.GetInputPort("state").FixValue(ctx, np.r_[q, qd])
        stacked.GetInputPort("u").FixValue(ctx, u)
        b = stacked.GetOutputPort("tau").Eval(ctx)
        np.testing.assert_array_equal(b, a)
        expect = mass_matrix_ref(q, p) @ u + bias_ref(q, qd, p)
        np.testing.assert_allclose(b, expect, rtol=1e-9, atol=1e-9 * np.max(np.abs(expect)))


def test_invalid_options():
    with pytest.raises(ValueError, match="backend"):
        make_decoupler(backend="pinocchio")
    with pytest.raises(ValueError, match=r"^bps_input=True needs backend='bps'"):
        make_decoupler(backend="drake", bps_input=True)
    with pytest.raises(ValueError, match=r"^stacked_state=True needs backend='drake' .* got "
                                         r"backend='bps', inertia_only=False$"):
        make_decoupler(backend="bps", stacked_state=True)
    with pytest.raises(ValueError, match=r"got backend='drake', inertia_only=True$"):
        make_decoupler(inertia_only=True, stacked_state=True)


@pytest.mark.parametrize("inertia_only", [False, True])
def test_drake_backend_inner_blocks_are_named_and_the_model_plant_is_held(nominal,
                                                                           inertia_only):
    """The inner boxes carry their names (Graphviz pictures, GetSubsystemByName); the model
    plant is owned by the diagram, so it outlives make_decoupler (DRAKE_NOTES: InverseDynamics
    does not keep its plant alive)."""
    import gc

    dec = make_decoupler(nominal.with_payload(0.3, 0.2), inertia_only=inertia_only)
    gc.collect()
    names = {dec.GetSystems()[i].get_name() for i in range(len(dec.GetSystems()))}
    expect = {"model_plant_owner", "inverse_dynamics", "state_mux"}
    if inertia_only:
        expect |= {"zero_velocity", "qd_unused"}
    assert names == expect
    # (not SharedPointerSystem.get(): in pydrake 1.51 dropping the reference it returns
    # frees the held plant)
    others = [make_plant() for _ in range(2)]      # would reuse a freed plant's memory
    q, qd, u = np.array([0.4, 2.0, -1.0]), np.array([1.0, -2.0, 0.5]), np.array([3.0, -1.0, 2.0])
    expect_tau = mass_matrix_ref(q, nominal.with_payload(0.3, 0.2)) @ u
    if not inertia_only:
        expect_tau = expect_tau + bias_ref(q, qd, nominal.with_payload(0.3, 0.2))
    np.testing.assert_allclose(_tau(dec, q, qd, u), expect_tau, rtol=1e-7, atol=1e-8)
    assert all(o.is_finalized() for o in others)


# ------------------------------------------------------------------ AutoDiff
def _ad(values, offset, n):
    eye = np.eye(n)
    return np.array([AutoDiffXd(float(v), eye[offset + k]) for k, v in enumerate(values)],
                    dtype=object)


@pytest.mark.parametrize("backend", BACKENDS)
def test_autodiff_derivatives(backend, perturbed_params):
    p = perturbed_params[0]
    dec = make_decoupler(p, backend=backend)
    ad = dec.ToAutoDiffXd()
    ctx = ad.CreateDefaultContext()
    q, qd, u = np.array([0.7, -2.4, 1.1]), np.array([1.5, -0.5, 2.0]), np.array([3.0, 1.0, 2.0])
    ad.GetInputPort("q").FixValue(ctx, _ad(q, 0, 9))
    ad.GetInputPort("qd").FixValue(ctx, _ad(qd, 3, 9))
    ad.GetInputPort("u").FixValue(ctx, _ad(u, 6, 9))
    tau = ad.GetOutputPort("tau").Eval(ctx)
    J = ExtractGradient(tau)
    np.testing.assert_allclose(ExtractValue(tau).ravel(),
                               mass_matrix_ref(q, p) @ u + bias_ref(q, qd, p), rtol=1e-7)
    # d tau / d u = M(q)
    np.testing.assert_allclose(J[:, 6:], mass_matrix_ref(q, p), rtol=1e-10, atol=1e-12)
    # d tau / d qd and d tau / d q against central differences of the reference
    h = 1e-5
    for k in range(3):
        e = np.zeros(3)
        e[k] = h
        d_qd = (bias_ref(q, qd + e, p) - bias_ref(q, qd - e, p)) / (2 * h)
        np.testing.assert_allclose(J[:, 3 + k], d_qd, rtol=1e-5, atol=1e-6)
        tq = (mass_matrix_ref(q + e, p) @ u + bias_ref(q + e, qd, p)
              - mass_matrix_ref(q - e, p) @ u - bias_ref(q - e, qd, p)) / (2 * h)
        np.testing.assert_allclose(J[:, k], tq, rtol=1e-5, atol=1e-5)


@pytest.mark.parametrize("backend", BACKENDS)
def test_coriolis_has_zero_velocity_gradient_at_rest(backend, nominal):
    ad = make_decoupler(nominal, backend=backend).ToAutoDiffXd()
    ctx = ad.CreateDefaultContext()
    ad.GetInputPort("q").FixValue(ctx, _ad([0.3, 1.0, 2.0], 0, 9))
    ad.GetInputPort("qd").FixValue(ctx, _ad(np.zeros(3), 3, 9))
    ad.GetInputPort("u").FixValue(ctx, _ad(np.zeros(3), 6, 9))
    J = ExtractGradient(ad.GetOutputPort("tau").Eval(ctx))
    np.testing.assert_allclose(J[:, 3:6], 0.0, atol=1e-12)  # h is quadratic in qd
    np.testing.assert_allclose(J[:, 0:3], 0.0, atol=1e-12)  # no gravity on vertical axes
