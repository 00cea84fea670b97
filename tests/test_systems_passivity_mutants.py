"""Tests for the surviving mutants of scara_drake/systems/passivity.py (issue 14,
docs/mutation.md): the Slotine-Li law's terms by hand and against Drake's inverse dynamics.

Each asserts a value derived independently (a hand computation, Drake's multibody
dynamics). They live apart from test_systems_passivity.py so that mutmut re-tests only the
survivors when tests are added here: editing a test file resets every verdict of the
functions its tests cover (a full re-run of the module).
"""

from __future__ import annotations

import numpy as np
import pytest
from pydrake.multibody.tree import MultibodyForces

from scara_drake import dynamics
from scara_drake.systems.passivity import make_adaptive_passivity, make_passivity
from scara_drake.systems.plant import make_plant

_MODEL_KW = dict(period=1e-3, Lambda=(40.0, 50.0, 60.0), damping_rate=(70.0, 80.0, 90.0))


def _tau_at(law, ctx=None, **vals):
    ctx = law.CreateDefaultContext() if ctx is None else ctx
    for name in ("q", "qd", "q_ref", "qd_ref", "qdd_ref"):
        law.GetInputPort(name).FixValue(ctx, np.asarray(vals.get(name, np.zeros(3)), float))
    return law.GetOutputPort("tau").Eval(ctx), ctx


@pytest.mark.parametrize("factory", [make_passivity, make_adaptive_passivity])
def test_on_the_reference_the_law_is_drakes_inverse_dynamics(nominal, factory):
    """On the reference (q = q_ref, q' = q'_ref: q~ = s = 0, q'_r = q', q''_r = q''_ref) the
    law is the model's inverse dynamics M q''_ref + C(q, q') q': Drake's CalcInverseDynamics
    of the model's plant. A Coriolis term of the wrong sign shows only at speed."""
    model = nominal.perturbed(0.07, np.ones(9))
    law = factory(model_params=model, **_MODEL_KW)
    q, qd, qdd = np.array([0.3, 1.9, -0.8]), np.array([2.0, -3.0, 4.0]), np.array([5.0, -2, 1])
    tau, _ = _tau_at(law, q=q, qd=qd, q_ref=q, qd_ref=qd, qdd_ref=qdd)
    plant = make_plant(model, vertical="clamped")
    ctx = plant.CreateDefaultContext()
    plant.SetPositionsAndVelocities(ctx, np.concatenate([q, qd]))
    expected = plant.CalcInverseDynamics(ctx, qdd, MultibodyForces(plant))
    np.testing.assert_allclose(tau, expected, rtol=1e-9, atol=1e-9)


def test_position_error_term_by_hand_with_the_model_in_the_context(nominal):
    """At rest on a resting reference with a position error q~: q'_r = -Lambda q~,
    q''_r = 0, s = Lambda q~ and C(q, 0) = 0, so tau = -K_D Lambda q~ exactly, with
    K_D = k_D diag M(q; a) of the model IN THE CONTEXT (here set after building to another
    model), or the constant ``kd``."""
    other = nominal.perturbed(0.07, -np.ones(9))
    q, dq = np.array([0.4, 2.2, -1.3]), np.array([1e-3, -2e-3, 3e-3])
    lam, rate = np.array(_MODEL_KW["Lambda"]), np.array(_MODEL_KW["damping_rate"])
    diag_other = np.diag(dynamics.mass_matrix(q, other.bps()))
    diag_nominal = np.diag(dynamics.mass_matrix(q, nominal.bps()))
    assert np.abs(diag_other / diag_nominal - 1).min() > 0.01   # the two models differ
    for factory in (make_passivity, make_adaptive_passivity):
        law = factory(model_params=nominal, **_MODEL_KW)
        ctx = law.CreateDefaultContext()
        ctx.get_mutable_numeric_parameter(0).SetFromVector(other.bps())
        tau, _ = _tau_at(law, ctx, q=q + dq, q_ref=q)
        # K_D is evaluated at the measured q = q_ref + dq
        np.testing.assert_allclose(
            tau, -rate * np.diag(dynamics.mass_matrix(q + dq, other.bps())) * lam * dq,
            rtol=1e-12, err_msg=factory.__name__)
        # the design's K_D without a model argument: the model it was built with
        np.testing.assert_allclose(law.design.K_D(q), np.diag(rate * diag_nominal), rtol=1e-12)
    kd = np.array([30.0, 20.0, 10.0])
    for factory in (make_passivity, make_adaptive_passivity):
        law = factory(model_params=nominal, period=1e-3, Lambda=_MODEL_KW["Lambda"], kd=kd)
        tau, _ = _tau_at(law, q=q + dq, q_ref=q)
        np.testing.assert_allclose(tau, -kd * lam * dq, rtol=1e-12, err_msg=factory.__name__)
        np.testing.assert_allclose(law.design.K_D(q), np.diag(kd))


def test_references_and_lyapunov_function_by_hand(nominal):
    """q'_r = q'_ref - Lambda q~, q''_r = q''_ref - Lambda q~', s = q~' + Lambda q~ (numbers
    worked by hand), and V = 1/2 s^T M s + 1/2 a~^T Gamma^-1 a~ with Gamma = 500 diag(a)^2
    (the default rate) for the adaptive law, Gamma = I for the fixed one."""
    law = make_adaptive_passivity(model_params=nominal, **_MODEL_KW)
    qd_r, qdd_r, s = law.design.references(
        np.array([1.0, 2.0, 3.0]), np.array([0.5, 0.0, -1.0]), np.array([0.9, 2.0, 3.1]),
        np.array([0.2, 0.1, -1.0]), np.array([1.0, 1.0, 1.0]))
    # q~ = (0.1, 0, -0.1), q~' = (0.3, -0.1, 0), Lambda = (40, 50, 60)
    np.testing.assert_allclose(qd_r, [0.2 - 4.0, 0.1, -1.0 + 6.0])
    np.testing.assert_allclose(qdd_r, [1.0 - 12.0, 1.0 + 5.0, 1.0])
    np.testing.assert_allclose(s, [0.3 + 4.0, -0.1, -6.0])
    a = nominal.bps()
    np.testing.assert_allclose(law.design.gamma, 500.0 * a**2)
    s2 = np.array([[1.0, -2.0, 0.5], [0.0, 0.0, 0.0]])
    M2 = np.stack([np.diag([2.0, 3.0, 4.0]), np.eye(3)])
    a_hat = np.stack([a, a * 1.1])
    V = law.design.lyapunov(s2, M2, a_hat, a)
    np.testing.assert_allclose(V, [0.5 * (2 + 12 + 1), 0.5 * 6 * 0.01 / 500.0], rtol=1e-12)
    fixed = make_passivity(model_params=nominal, **_MODEL_KW)
    np.testing.assert_allclose(fixed.design.lyapunov(s2[1], np.eye(3), a + 0.1, a),
                               [0.5 * 6 * 0.01], rtol=1e-12)


def test_names_warm_start_and_messages(nominal):
    """Default name "decoupler" (the diagram's stage name); ``initial_estimate`` starts
    a_hat there while K_D keeps the model; each bad gain is named first in its message."""
    assert make_passivity(model_params=nominal, **_MODEL_KW).get_name() == "decoupler"
    law = make_adaptive_passivity(model_params=nominal, initial_estimate=1.1 * nominal.bps(),
                                  **_MODEL_KW)
    assert law.get_name() == "decoupler"
    ctx = law.CreateDefaultContext()
    np.testing.assert_allclose(law.GetOutputPort("bps_estimate").Eval(ctx), 1.1 * nominal.bps())
    np.testing.assert_allclose(law.design.a_design, nominal.bps())
    kw = dict(model_params=nominal, period=1e-3)
    with pytest.raises(ValueError, match=r"^Lambda must be positive"):
        make_passivity(Lambda=[-1, 1, 1], damping_rate=10, **kw)
    with pytest.raises(ValueError, match=r"^damping_rate must be positive"):
        make_passivity(Lambda=10, damping_rate=[1, 0, 1], **kw)
    with pytest.raises(ValueError, match=r"^kd must be positive"):
        make_adaptive_passivity(Lambda=10, kd=[1, -1, 1], **kw)
    with pytest.raises(ValueError, match=r"^give exactly one of damping_rate \[1/s\] "
                                         r"\(K_D = k_D diag M\(q\)\) and kd"):
        make_passivity(Lambda=10, damping_rate=10, kd=10, **kw)
