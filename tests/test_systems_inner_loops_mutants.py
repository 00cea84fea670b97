"""Tests for the surviving mutants of scara_drake/systems/inner_loops.py (issue 14,
docs/mutation.md).

Each asserts a value derived independently (a hand computation, an analytic formula, a
physical law). They live apart from the module's main test file so that mutmut re-tests
only the survivors when tests are added here: editing a test file resets every verdict of
the functions its tests cover (a full re-run of the module).
"""

from __future__ import annotations

import math
import re

import numpy as np
import pytest
from pydrake.systems.framework import DiagramBuilder

from scara_drake import dynamics
from scara_drake.gains import OuterLoopGains
from scara_drake.systems.actuators import DCMotorParameters
from scara_drake.systems.inner_loops import (
    INNER_LOOPS,
    make_inner_loop,
    passivity_gains,
    set_inner_loop_model,
)
from scara_drake.systems.lssvm import excitation_data, fit_lssvm

GAINS = OuterLoopGains(wd_hz=(10.0, 10.0, 10.0))
STATE = dict(q=[0.3, 2.0, 1.0], qd=[1.0, 0.5, -0.5], q_ref=[0.31, 2.0, 1.0],
             qd_ref=[1.0, 0.6, -0.5], qdd_ref=[2.0, -1.0, 3.0], u=[2.0, -1.0, 3.0],
             current=[0.5, 0.2, 0.1])


def _output(law, ctx=None):
    ctx = law.CreateDefaultContext() if ctx is None else ctx
    for i in range(law.num_input_ports()):
        port = law.get_input_port(i)
        port.FixValue(ctx, STATE[port.get_name()])
    return law.get_output_port(0).Eval(ctx)


def test_passivity_gains_by_hand():
    """Poles of s^2 + kd s + kp: zeta = 2 gives the real roots wd (2 -+ sqrt 3) (Lambda the
    slower, k_D the faster); zeta = 1 the double root wd; zeta = 0.5 (complex) wd on both;
    a discriminant of 0.5 (between 0 and 1) the roots (kd -+ sqrt 0.5) / 2."""
    wd = 2 * math.pi * np.array([10.0, 5.0, 3.0])
    lam, rate = passivity_gains(OuterLoopGains(wd_hz=(10.0, 5.0, 3.0), zeta=(2.0, 1.0, 0.5)))
    np.testing.assert_allclose(lam, [wd[0] * (2 - math.sqrt(3)), wd[1], wd[2]], rtol=1e-7)
    np.testing.assert_allclose(rate, [wd[0] * (2 + math.sqrt(3)), wd[1], wd[2]], rtol=1e-7)
    kd = math.sqrt(400.5)                        # kd^2 - 4 kp = 0.5 with kp = 100
    g = GAINS.replace(kp_override=(100.0, 100.0, 100.0), kd_override=(kd, 20.0, 30.0))
    lam, rate = passivity_gains(g)
    np.testing.assert_allclose(lam, [(kd - math.sqrt(0.5)) / 2, 10.0, 15 - math.sqrt(125)])
    np.testing.assert_allclose(rate, [(kd + math.sqrt(0.5)) / 2, 10.0, 15 + math.sqrt(125)])


def test_gain_checks_name_the_value():
    """kp and kd must each be positive (either alone fails); 0.5 is a valid gain."""
    with pytest.raises(ValueError, match=r"^gains must be OuterLoopGains \(the outer loop's "
                                         r"wd, zeta\), got dict"):
        make_inner_loop("passivity", None, gains={"wd_hz": 10})
    for override in ({"kp_override": (0.0, 1.0, 1.0)}, {"kd_override": (1.0, 0.0, 1.0)}):
        with pytest.raises(ValueError, match=r"^unstable gains: the error dynamics "
                                             r"e'' \+ kd e' \+ kp e = 0 need kp > 0 and kd > 0"):
            passivity_gains(GAINS.replace(**override))
    lam, rate = passivity_gains(GAINS.replace(kp_override=(0.5,) * 3, kd_override=(0.5,) * 3))
    np.testing.assert_allclose(lam, [math.sqrt(0.5)] * 3)           # complex: wn = sqrt kp
    assert make_inner_loop("passivity", None, gains=GAINS.replace(
        kp_override=(0.5,) * 3, kd_override=(0.5,) * 3)).get_name() == "decoupler"


def test_options_reach_every_law(nominal):
    """Options given to make_inner_loop reach the law: the adaptation rate (Gamma^-1 or
    Gamma = rate diag(a)^2), the name, the motor and K_c, computed torque's inertia-only
    variant (tau = M u, no bias h at speed)."""
    a = nominal.bps()
    law = make_inner_loop("adaptive_computed_torque", nominal, gains=GAINS,
                          adaptation_rate=50.0)
    np.testing.assert_allclose(law.design.gamma_inv, 50.0 * a**2)
    law = make_inner_loop("adaptive_passivity", nominal, gains=GAINS, adaptation_rate=70.0)
    np.testing.assert_allclose(law.design.gamma, 70.0 * a**2)
    # (make_inner_loop's own first argument is called name: the registry takes the law's)
    assert INNER_LOOPS["passivity"](nominal, gains=GAINS, period=1e-3,
                                    name="pb").get_name() == "pb"
    motor = DCMotorParameters(resistance_ohm=2.0, inductance_h=0.01, torque_constant=4.0)
    law = make_inner_loop("motor_dynamics", nominal, gains=GAINS, motor=motor,
                          current_gain_ohm=(5.0, 6.0, 7.0))
    assert law.law.R == (2.0,) * 3 and law.law.Kc == (5.0, 6.0, 7.0)
    q, qd, u = (np.array(STATE[k]) for k in ("q", "qd", "u"))
    full = _output(make_inner_loop("computed_torque", nominal, gains=GAINS))
    np.testing.assert_allclose(full, dynamics.inverse_dynamics(q, qd, u, a), rtol=1e-9)
    inertia = _output(make_inner_loop("computed_torque", nominal, gains=GAINS,
                                      inertia_only=True))
    np.testing.assert_allclose(inertia, dynamics.mass_matrix(q, a) @ u, rtol=1e-9)


def test_lssvm_from_training_data():
    """inner_loop='lssvm' with training_data fits the LS-SVM on it: at a training sample the
    near-interpolating fit (gamma up to 1e9) returns the sample's torque (Drake's inverse
    dynamics of the robot); the period is checked and the name passed on."""
    data = excitation_data(None, n_samples=60, seed=4)
    law = INNER_LOOPS["lssvm"](None, gains=GAINS, period=1e-3, training_data=data,
                               name="learned")
    assert law.get_name() == "learned"
    ctx = law.CreateDefaultContext()
    for name, x in (("q", data.q[7]), ("qd", data.qd[7]), ("u", data.qdd[7])):
        law.GetInputPort(name).FixValue(ctx, x)
    tau = law.GetOutputPort("tau").Eval(ctx)
    np.testing.assert_allclose(tau, data.tau[7], atol=1e-3 * np.abs(data.tau).max())
    model = fit_lssvm(data, sigmas=(20.0,), gammas=(1e9,))
    with pytest.raises(ValueError, match="period"):
        make_inner_loop("lssvm", None, gains=GAINS, period=-1e-3, model=model)
    with pytest.raises(ValueError, match=re.escape(
            "inner_loop='lssvm' needs training data: pass model=fit_lssvm(...) or "
            "training_data=excitation_data(...) (section 3.4: the inverse dynamics are "
            "learned from the robot's data, not its model)")):
        INNER_LOOPS["lssvm"](None, gains=GAINS)


def test_set_model_checks_and_a_subcontext(nominal):
    """set_inner_loop_model takes a raw a1..a6 array and a law's own subcontext in a
    diagram (not a root context) as well; bad models and laws without a model are named."""
    other = nominal.perturbed(0.07, np.ones(9))
    law = make_inner_loop("passivity", nominal, gains=GAINS)
    ctx = law.CreateDefaultContext()
    set_inner_loop_model(law, ctx, other.bps())               # an array, not parameters
    np.testing.assert_allclose(_output(law, ctx),
                               _output(make_inner_loop("passivity", other, gains=GAINS)),
                               rtol=1e-12)
    b = DiagramBuilder()
    inner = b.AddSystem(make_inner_loop("passivity", nominal, gains=GAINS))
    for i in range(inner.num_input_ports()):
        b.ExportInput(inner.get_input_port(i))
    diagram = b.Build()
    root = diagram.CreateDefaultContext()
    sub = inner.GetMyMutableContextFromRoot(root)
    set_inner_loop_model(inner, sub, other.bps())
    np.testing.assert_allclose(sub.get_numeric_parameter(0).CopyToVector(), other.bps())
    for bad in (other.bps()[:5], np.r_[other.bps()[:5], np.nan]):
        with pytest.raises(ValueError, match=r"^bps must be 6 finite numbers a1\.\.a6"):
            set_inner_loop_model(law, ctx, bad)
    drake_ct = make_inner_loop("computed_torque", nominal, gains=GAINS)
    with pytest.raises(ValueError, match=r"^'decoupler' has no settable model \(Drake-backend "
                                         r"computed torque: rebuild it, or use backend='bps'\)"):
        set_inner_loop_model(drake_ct, drake_ct.CreateDefaultContext(), other)
    model = fit_lssvm(excitation_data(None, n_samples=40, seed=3), sigmas=(20.0,),
                      gammas=(1e9,))
    learned = make_inner_loop("lssvm", None, gains=GAINS, model=model)
    with pytest.raises(ValueError, match="^" + re.escape(type(learned).__name__)
                       + " has no settable model a1..a6"):
        set_inner_loop_model(learned, learned.CreateDefaultContext(), other)
