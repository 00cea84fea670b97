"""Survivor tests for scara_drake/systems/friction.py's mutation score (issue 26,
docs/mutation.md): created empty before the module's first run, so that tests written for
its survivors re-open only the survivors.

Independent references: the law sgn_eps(v) (fc + (fs - fc) exp(-(v / vs)^2)) + fv v
written out here per joint (module docstring, the vertical stage's eq. 7.2 with Fig. 7.1's
peak), its symmetry, its dissipation v tau_f <= 0, its limits (v >> vs: fc + fv v; v = 0:
0), the blocks' ports evaluated against that law, and the refusals naming the bad value.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from scara_drake.systems.friction import (
    JointFriction,
    make_friction_compensation,
    make_joint_friction,
)

FC, FV = (0.8, 0.4, 0.1), (0.2, 0.1, 0.02)
FS, VS = (1.2, 0.9, 0.3), (0.05, 0.2, 0.1)          # a peak on every joint
EPS = 1e-2


def _law(v, fc, fv, fs=None, vs=None, eps=EPS):
    """The law written out per joint (scalar arithmetic, not numpy's broadcasting)."""
    out = []
    for j in range(3):
        sgn = max(-1.0, min(1.0, v[j] / eps))
        level = fc[j] if fs is None else fc[j] + (fs[j] - fc[j]) * math.exp(-(v[j] / vs[j]) ** 2)
        out.append(sgn * level + fv[j] * v[j])
    return np.array(out)


def test_the_law_written_out_on_every_joint_odd_and_dissipative():
    peaked = JointFriction(fc=FC, fv=FV, stribeck=(FS, VS))
    rng = np.random.default_rng(3)
    for v in rng.normal(scale=[0.08, 0.3, 0.15], size=(40, 3)):
        f = peaked.friction(v)
        np.testing.assert_allclose(f, _law(v, FC, FV, FS, VS), rtol=1e-13, atol=1e-16)
        np.testing.assert_allclose(peaked.friction(-v), -f, rtol=1e-15)
        np.testing.assert_allclose(peaked.torque(v), -f, rtol=0)
        assert np.all(v * peaked.torque(v) <= 0)                  # it dissipates
    # far beyond vs: fc + fv v on every joint, the wrist's too
    v = np.array([2.0, -3.0, 1.5])
    np.testing.assert_allclose(peaked.friction(v), np.sign(v) * FC + np.array(FV) * v,
                               rtol=1e-12)
    # at rest: 0; inside the tolerance a straight line through 0 of slope level / eps + fv
    np.testing.assert_array_equal(peaked.friction([0.0, 0.0, 0.0]), [0.0, 0.0, 0.0])
    small = np.array([2e-3, -5e-3, 1e-3])
    np.testing.assert_allclose(peaked.friction(small), _law(small, FC, FV, FS, VS),
                               rtol=1e-13)
    # a plain list is accepted as velocities
    assert peaked.friction([0.5, 0.5, 0.5]).shape == (3,)


def test_coulomb_plus_viscous_and_a_given_tolerance():
    # lists, integers and arrays are kept as tuples of floats
    fr = JointFriction(fc=[3, 2, 1], fv=np.array([0.5, 0.25, 0.125]), velocity_tolerance=0.1)
    assert fr.velocity_tolerance == 0.1 and type(fr.velocity_tolerance) is float
    assert type(fr.fc) is tuple and type(fr.fv) is tuple
    v = np.array([0.05, -0.2, 0.1])
    np.testing.assert_allclose(fr.friction(v), _law(v, fr.fc, fr.fv, eps=0.1), rtol=1e-14)
    np.testing.assert_allclose(fr.friction(v), [1.5 + 0.025, -2.0 - 0.05, 1.0 + 0.0125])
    assert fr.fc == (3.0, 2.0, 1.0) and all(type(x) is float for x in fr.fc + fr.fv)
    assert fr.static_friction == (3.0, 2.0, 1.0)
    # the defaults: no friction, the 1e-2 rad/s tolerance, no peak
    zero = JointFriction()
    assert zero.fc == zero.fv == (0.0, 0.0, 0.0) and zero.velocity_tolerance == 1e-2
    assert zero.stribeck is None
    np.testing.assert_array_equal(zero.friction([1.0, -1.0, 0.3]), [0.0, 0.0, 0.0])
    # integer and numpy tolerances are numbers
    one = JointFriction(velocity_tolerance=1).velocity_tolerance
    assert one == 1.0 and type(one) is float
    fine = JointFriction(velocity_tolerance=np.float64(0.02)).velocity_tolerance
    assert fine == 0.02 and type(fine) is float


def test_the_stribeck_peak_is_kept_as_given_and_its_models():
    peaked = JointFriction(fc=FC, fv=FV, stribeck=([1.2, 0.9, 0.3], np.array(VS)))
    assert peaked.stribeck == (FS, VS)
    assert all(type(x) is float for x in peaked.stribeck[0] + peaked.stribeck[1])
    assert peaked.static_friction == FS
    models = peaked.models
    assert [m.stribeck for m in models] == [(1.2, 0.05), (0.9, 0.2), (0.3, 0.1)]
    assert [m.fc for m in models] == list(FC) and [m.fv for m in models] == list(FV)
    assert all(m.velocity_tolerance == EPS for m in models)
    plain = JointFriction(fc=FC, fv=FV, velocity_tolerance=0.05)
    assert [m.stribeck for m in plain.models] == [None, None, None]
    assert all(m.velocity_tolerance == 0.05 for m in plain.models)
    # peaks only on some joints: the static level max(fc, fs) joint by joint
    mixed = JointFriction(fc=FC, fv=FV, stribeck=((0.5, 0.9, 0.1), VS))
    assert mixed.static_friction == (0.8, 0.9, 0.1)


def test_vs_equal_to_the_tolerance_is_resolved_and_every_joint_is_checked():
    JointFriction(fc=FC, fv=FV, stribeck=(FS, (EPS, EPS, EPS)))          # vs = eps: allowed
    for j in range(3):
        vs = [0.1, 0.1, 0.1]
        vs[j] = 0.005
        with pytest.raises(ValueError) as err:
            JointFriction(fc=FC, fv=FV, stribeck=(FS, vs))
        assert str(err.value) == (
            f"JointFriction.stribeck vs (Stribeck velocity [rad/s]) {tuple(vs)!r} must be at "
            f"least velocity_tolerance = 0.01 rad/s: a narrower peak lies inside the "
            f"regularised sign's band and is not resolved")
        # the same vs without a peak on that joint (fs = fc) is allowed
        fs = list(FS)
        fs[j] = FC[j]
        JointFriction(fc=FC, fv=FV, stribeck=(fs, vs))


@pytest.mark.parametrize("kwargs, message", [
    (dict(fc=(-1.0, 0.0, 0.0)), "JointFriction.fc must be non-negative (friction "
     "dissipates), got (-1.0, 0.0, 0.0)"),
    (dict(fv=(0.0, 0.0, -0.5)), "JointFriction.fv must be non-negative (friction "
     "dissipates), got (0.0, 0.0, -0.5)"),
    (dict(fv=(0.0, math.nan, 0.0)), "JointFriction.fv must be finite, got (0.0, nan, 0.0)"),
    (dict(fc=(0.0, math.inf, 0.0)), "JointFriction.fc must be finite, got (0.0, inf, 0.0)"),
    (dict(fc=(1.0, 1.0)), "JointFriction.fc must be 3 numbers (shoulder, elbow, wrist), "
     "got (1.0, 1.0)"),
    (dict(fc="abc"), "JointFriction.fc must be 3 numbers (shoulder, elbow, wrist), "
     "got 'abc'"),
    (dict(fv=None), "JointFriction.fv must be 3 numbers (shoulder, elbow, wrist), got None"),
    (dict(fc=[1.0, None, 2.0]), "JointFriction.fc must be finite, got [1.0, None, 2.0]"),
    (dict(velocity_tolerance=0.0), "JointFriction.velocity_tolerance must be positive "
     "[rad/s], got 0.0"),
    (dict(velocity_tolerance=-0.01), "JointFriction.velocity_tolerance must be positive "
     "[rad/s], got -0.01"),
    (dict(velocity_tolerance=math.nan), "JointFriction.velocity_tolerance must be positive "
     "[rad/s], got nan"),
    (dict(velocity_tolerance=True), "JointFriction.velocity_tolerance must be positive "
     "[rad/s], got True"),
    (dict(velocity_tolerance="0.01"), "JointFriction.velocity_tolerance must be positive "
     "[rad/s], got '0.01'"),
    (dict(stribeck=5.0), "JointFriction.stribeck must be (fs, vs): the static friction fs "
     "[N m] and the Stribeck velocity vs [rad/s] per joint, or None, got 5.0"),
    (dict(stribeck=(FS, VS, VS)), "JointFriction.stribeck must be (fs, vs): the static "
     "friction fs [N m] and the Stribeck velocity vs [rad/s] per joint, or None, got "
     f"({FS!r}, {VS!r}, {VS!r})"),
    (dict(stribeck=((1.0, -1.0, 1.0), VS)), "JointFriction.stribeck fs (static friction "
     "[N m]) must be non-negative (friction dissipates), got (1.0, -1.0, 1.0)"),
    (dict(stribeck=(FS, (0.1, 0.1))), "JointFriction.stribeck vs (Stribeck velocity "
     "[rad/s]) must be 3 numbers (shoulder, elbow, wrist), got (0.1, 0.1)"),
    (dict(stribeck=(FS, (0.1, 0.0, 0.1))), "JointFriction.stribeck vs (Stribeck velocity "
     "[rad/s]) must be positive, got (0.1, 0.0, 0.1)"),
])
def test_refusals_name_the_bad_value(kwargs, message):
    base = dict(fc=FC, fv=FV)
    base.update(kwargs)
    with pytest.raises(ValueError) as err:
        JointFriction(**base)
    assert str(err.value) == message


def test_zero_fc_fs_and_fv_are_allowed():
    fr = JointFriction(fc=(0.0, 0.0, 0.0), fv=(0.0, 0.0, 0.0),
                       stribeck=((0.0, 0.0, 0.0), (0.1, 0.1, 0.1)))
    np.testing.assert_array_equal(fr.friction([0.3, -0.3, 0.05]), [0.0, 0.0, 0.0])


def test_the_plant_block_places_the_torque_at_the_revolute_velocities():
    peaked = JointFriction(fc=FC, fv=FV, stribeck=(FS, VS))
    # a plant with 4 positions and 4 velocities, the revolute joints at v = 0, 2, 3
    block = make_joint_friction(peaked, n_positions=4, n_velocities=4, v_index=(0, 2, 3))
    assert block.get_name() == "joint_friction"
    assert block.num_input_ports() == 1 and block.num_output_ports() == 1
    assert block.GetInputPort("state").size() == 8 and block.GetOutputPort("tau").size() == 4
    x = np.array([0.1, 0.2, 0.3, 0.4, 0.03, -7.0, -0.15, 0.4])
    ctx = block.CreateDefaultContext()
    block.GetInputPort("state").FixValue(ctx, x)
    tau = block.GetOutputPort("tau").Eval(ctx)
    v = x[[4, 6, 7]]
    expected = np.zeros(4)
    expected[[0, 2, 3]] = -_law(v, FC, FV, FS, VS)
    np.testing.assert_allclose(tau, expected, rtol=1e-13)
    assert tau[1] == 0.0
    assert np.all(v * tau[[0, 2, 3]] < 0)                           # against the motion
    # the default: the SCARA's [q; v] of 3 + 3, its own name
    named = make_joint_friction(peaked, name="wrist_friction")
    assert named.get_name() == "wrist_friction"
    assert named.GetInputPort("state").size() == 6 and named.GetOutputPort("tau").size() == 3


def test_the_compensation_adds_the_law_on_the_reference_velocity():
    plain = JointFriction(fc=(2.0, 1.0, 0.3), fv=(1.0, 0.5, 0.1))
    comp = make_friction_compensation(plain)
    assert comp.get_name() == "friction_compensation"
    assert comp.num_input_ports() == 2 and comp.num_output_ports() == 1
    assert comp.GetInputPort("tau").size() == comp.GetInputPort("qd_ref").size() == 3
    assert comp.get_input_port(0).get_name() == "tau"
    assert comp.get_input_port(1).get_name() == "qd_ref"
    ctx = comp.CreateDefaultContext()
    comp.GetInputPort("tau").FixValue(ctx, np.array([1.0, -2.0, 0.5]))
    qd = np.array([0.5, -0.2, 0.004])
    comp.GetInputPort("qd_ref").FixValue(ctx, qd)
    out = comp.GetOutputPort("tau_compensated").Eval(ctx)
    # the motor adds what friction takes: + (sgn fc + fv v), in the direction of qd_ref
    np.testing.assert_allclose(out, [1.0 + 2.0 + 0.5, -2.0 - 1.0 - 0.1, 0.5 + 0.12 + 0.0004],
                               rtol=1e-13)
    assert np.all((out - [1.0, -2.0, 0.5]) * qd > 0)
    # at rest the compensation is zero
    comp.GetInputPort("qd_ref").FixValue(ctx, np.zeros(3))
    np.testing.assert_array_equal(comp.GetOutputPort("tau_compensated").Eval(ctx),
                                  [1.0, -2.0, 0.5])
    assert make_friction_compensation(plain, name="comp").get_name() == "comp"


def test_the_blocks_refuse_what_is_not_a_joint_friction():
    with pytest.raises(ValueError) as err:
        make_joint_friction({"fc": 1.0})
    assert str(err.value) == "joint_friction must be a JointFriction, got dict"
    with pytest.raises(ValueError) as err:
        make_friction_compensation(1.0)
    assert str(err.value) == "decoupler_friction must be a JointFriction, got float"
