"""The arm joint friction's optional Stribeck peak (systems/friction.py; issue 21's
"Coulomb, viscous, optional Stribeck"; the vertical stage's law of Fig. 7.1 per joint).

Independent references: the vertical stage's FrictionModel.force (its own scalar code) per
joint, the law's limits written out by hand (fs as the speed goes to 0, fc beyond a few
vs, fc + (fs - fc) / e at vs), its symmetry and dissipation, and the frictionless run of
the same loop for what an exact compensation must give back.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from pydrake.systems.framework import DiagramBuilder

from scara_drake.diagrams import build_closed_loop
from scara_drake.loop_config import LoopConfig
from scara_drake.simulation import simulate
from scara_drake.systems.friction import (
    JointFriction,
    make_friction_compensation,
    make_joint_friction,
)
from scara_drake.trajectory import motion

FC, FV = (0.8, 0.4, 0.1), (0.2, 0.1, 0.02)
FS, VS = (1.2, 0.9, 0.1), (0.05, 0.2, 0.1)          # a peak, a larger peak, none (fs = fc)
PEAKED = JointFriction(fc=FC, fv=FV, stribeck=(FS, VS))


def test_the_law_per_joint_is_the_vertical_stages():
    rng = np.random.default_rng(7)
    for _ in range(50):
        v = rng.normal(scale=[0.1, 0.5, 0.2])
        got = PEAKED.friction(v)
        for j, m in enumerate(PEAKED.models):
            assert got[j] == pytest.approx(m.force(float(v[j])), rel=1e-12, abs=1e-15)
            assert m.stribeck == (FS[j], VS[j]) and m.fc == FC[j] and m.fv == FV[j]
    np.testing.assert_allclose(PEAKED.torque(v), -PEAKED.friction(v), rtol=0)


def test_the_peak_at_rest_the_coulomb_level_in_motion():
    eps = PEAKED.velocity_tolerance
    fc, fv, fs, vs = (np.array(x) for x in (FC, FV, FS, VS))
    # beyond a few vs the peak has gone: fc + fv v
    far = 6 * vs
    np.testing.assert_allclose(PEAKED.friction(far), fc + fv * far, rtol=1e-12)
    # at vs: fc + (fs - fc) / e
    np.testing.assert_allclose(PEAKED.friction(vs), fc + (fs - fc) / math.e + fv * vs,
                               rtol=1e-12)
    # at the sign's tolerance the sign is 1 and the level fs less the peak's small decay
    at_eps = PEAKED.friction(np.full(3, eps))
    level = fc + (fs - fc) * np.exp(-(eps / vs) ** 2)
    np.testing.assert_allclose(at_eps, level + fv * eps, rtol=1e-12)
    assert at_eps[0] > fc[0] + 0.9 * (fs[0] - fc[0])
    # inside it the regularised sign scales the level linearly: continuous through 0
    np.testing.assert_allclose(PEAKED.friction(np.full(3, eps / 4)),
                               0.25 * fc + 0.25 * (fs - fc) * np.exp(-(eps / 4 / vs) ** 2)
                               + fv * eps / 4, rtol=1e-12)
    np.testing.assert_array_equal(PEAKED.friction(np.zeros(3)), np.zeros(3))
    assert PEAKED.static_friction == (1.2, 0.9, 0.1)


def test_odd_and_dissipative():
    rng = np.random.default_rng(11)
    v = rng.normal(scale=0.3, size=(200, 3))
    f = np.array([PEAKED.friction(x) for x in v])
    np.testing.assert_allclose(np.array([PEAKED.friction(-x) for x in v]), -f, rtol=1e-15)
    assert np.all(v * f >= 0)


def test_a_narrow_vs_is_allowed_where_there_is_no_peak_or_with_a_finer_sign():
    # fs = fc: no peak, vs does not matter; a finer sign resolves a narrower peak
    JointFriction(fc=FC, fv=FV, stribeck=(FC, (0.001, 0.001, 0.001)))
    fine = JointFriction(fc=FC, fv=FV, stribeck=(FS, (0.002, 0.2, 0.1)),
                         velocity_tolerance=1e-3)
    assert fine.friction(np.array([1e-3, 0.0, 0.0]))[0] > FC[0] + 0.7 * (FS[0] - FC[0])


def test_no_peak_is_coulomb_plus_viscous():
    plain = JointFriction(fc=FC, fv=FV)
    flat = JointFriction(fc=FC, fv=FV, stribeck=(FC, VS))      # fs = fc: no peak
    v = np.array([0.003, -0.04, 0.7])
    np.testing.assert_allclose(flat.friction(v), plain.friction(v), rtol=1e-15)
    assert plain.stribeck is None and plain.static_friction == FC
    # a static level below the Coulomb one dips at low speed; the largest at rest is fc
    dip = JointFriction(fc=FC, fv=FV, stribeck=((0.4, 0.4, 0.05), VS))
    assert dip.friction(np.full(3, 0.01))[0] < plain.friction(np.full(3, 0.01))[0]
    assert dip.static_friction == (0.8, 0.4, 0.1)


@pytest.mark.parametrize("stribeck, match", [
    ((1.0, 2.0), r"stribeck fs \(static friction \[N m\]\) must be 3 numbers"),
    (5.0, r"JointFriction.stribeck must be \(fs, vs\)"),
    (((1.0, 1.0, 1.0),), r"JointFriction.stribeck must be \(fs, vs\)"),
    (((1.0, -1.0, 1.0), VS), r"stribeck fs \(static friction \[N m\]\) must be non-negative"),
    ((FS, (0.1, 0.0, 0.1)), r"stribeck vs \(Stribeck velocity \[rad/s\]\) must be positive"),
    ((FS, (0.1, math.nan, 0.1)), r"stribeck vs \(Stribeck velocity \[rad/s\]\) must be "
     r"finite"),
    ((FS, (0.1, 0.1)), r"stribeck vs \(Stribeck velocity \[rad/s\]\) must be 3 numbers"),
    # a peak narrower than the sign's 1e-2 rad/s tolerance is never reached by the law
    ((FS, (0.1, 0.005, 0.1)), r"must be at least velocity_tolerance = 0.01 rad/s"),
])
def test_bad_peaks_are_named(stribeck, match):
    with pytest.raises(ValueError, match=match):
        JointFriction(fc=FC, fv=FV, stribeck=stribeck)


def test_the_plant_block_and_the_compensation_carry_the_peak():
    x = np.array([0.1, -0.3, 1.2, 0.02, -0.15, 0.4])          # [q; v]
    fr = make_joint_friction(PEAKED)
    ctx = fr.CreateDefaultContext()
    fr.get_input_port(0).FixValue(ctx, x)
    np.testing.assert_allclose(fr.get_output_port(0).Eval(ctx), PEAKED.torque(x[3:]),
                               rtol=1e-15)
    assert abs(PEAKED.torque(x[3:])[0]) > FC[0] + FV[0] * 0.02 + 0.1   # on the peak
    comp = make_friction_compensation(PEAKED)
    b = DiagramBuilder()
    b.AddSystem(comp)
    ctx = comp.CreateDefaultContext()
    comp.GetInputPort("tau").FixValue(ctx, np.array([1.0, 2.0, 3.0]))
    comp.GetInputPort("qd_ref").FixValue(ctx, x[3:])
    np.testing.assert_allclose(comp.get_output_port(0).Eval(ctx),
                               np.array([1.0, 2.0, 3.0]) + PEAKED.friction(x[3:]), rtol=1e-15)


def test_config_round_trip():
    cfg = LoopConfig(outer_loop="pd", motion=1, joint_friction=PEAKED)
    data = cfg.to_dict()
    assert data["joint_friction"]["stribeck"] == [list(FS), list(VS)]
    back = LoopConfig.from_dict(data)
    assert back == cfg and back.joint_friction.stribeck == (FS, VS)
    with pytest.raises(ValueError, match="joint_friction"):
        LoopConfig.from_dict({"outer_loop": "pd", "motion": 1,
                              "joint_friction": {"fc": list(FC),
                                                 "stribeck": [list(FS), [0.1, -1, 0.1]]}})


def test_exact_compensation_of_a_peaked_friction():
    """Motion 1 (observer-corrector, rigid arm): the plant's friction with its Stribeck
    peak, compensated with the same law on the reference velocity, leaves the largest error
    on the move within 5 % of the frictionless run's and the one after it below it
    (measured: 7.5e-5 and 1.1e-5 rad against 7.7e-5 and 3.8e-5 rad frictionless; without
    any compensation the run leaves 6.5e-3 rad). The same plant compensated without the
    peak leaves 1.9 times the exact compensation's error after the move (2.0e-5 rad), where
    the joints settle at the low speeds of the peak."""
    m = motion(1)

    def run(**kw):
        r = simulate(build_closed_loop(outer_loop="observer_corrector", motion=m,
                                       flexible=False, **kw), duration=m.t_end + 0.5)
        assert r.status.completed, r.status
        moving = r.t <= m.t_end
        e = np.abs(r.error)
        return e[moving].max(), e[~moving].max()

    free = run()
    comp = run(joint_friction=PEAKED, decoupler_friction=PEAKED)
    assert comp[0] <= 1.05 * free[0] and comp[1] <= free[1]
    no_peak = run(joint_friction=PEAKED, decoupler_friction=JointFriction(fc=FC, fv=FV))
    assert no_peak[1] > 1.5 * comp[1]


def test_the_command_line_takes_the_peak(capsys):
    """--joint-friction's JSON table takes ``stribeck`` as a LoopConfig file does: the same
    run as the library's, a bad Stribeck velocity named with the option (exit 2)."""
    import json

    from scara_drake.cli import main

    table = json.dumps({"fc": list(FC), "fv": list(FV), "stribeck": [list(FS), list(VS)]})
    assert main(["simulate", "--motion", "1", "--duration", "0.5", "--json",
                 "--joint-friction", table]) == 0
    out = json.loads(capsys.readouterr().out)
    # the command's defaults are LoopConfig's
    r = simulate(build_closed_loop(LoopConfig(motion=1, joint_friction=PEAKED)), duration=0.5)
    plain = simulate(build_closed_loop(LoopConfig(motion=1,
                                                  joint_friction=JointFriction(fc=FC, fv=FV))),
                     duration=0.5)
    got = out["metrics"]["shoulder"]["max_error_rad"]
    assert got == pytest.approx(r.metrics()["shoulder"]["max_error_rad"], rel=1e-9)
    assert got != pytest.approx(plain.metrics()["shoulder"]["max_error_rad"], rel=1e-6)
    bad = json.dumps({"fc": list(FC), "stribeck": [list(FS), [0.1, -1.0, 0.1]]})
    assert main(["simulate", "--joint-friction", bad]) == 2
    assert "--joint-friction" in capsys.readouterr().err
