"""Tests of scara_drake.systems.vertical: friction, MRAC, App. N PD, payload model.

Expected values come from the report's equations worked by hand (eq. 7.2 friction, eqs.
7.3-7.8 MRAC, Table N.1 PD read in counts, eqs. G.1-G.3 payload), from Newton's law for a
mass under constant force and viscous friction, and from an independent decoupler (Drake's
InverseDynamics on a plant carrying the payload).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from pydrake.systems.analysis import ResetIntegratorFromFlags, Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource, LogVectorOutput, MatrixGain

from scara_drake.constants import VERTICAL_M_PER_COUNT
from scara_drake.parameters import ScaraParameters
from scara_drake.systems.decoupler import make_decoupler
from scara_drake.systems.plant import make_plant, scara_indices
from scara_drake.systems.vertical import (
    TABLE_N1_GAINS,
    FrictionModel,
    VerticalPdGains,
    friction_force,
    initialize_vertical_pd,
    make_friction,
    make_mrac,
    make_payload_model,
    make_vertical_pd,
    payload_bps_matrices,
)

T = 1e-3
G = 9.81


# ------------------------------------------------------------------ friction law (eq. 7.2)
@pytest.mark.parametrize("model", [FrictionModel(), FrictionModel(95.0, 1100.0),
                                   FrictionModel(stribeck=(150.0, 0.01))])
def test_friction_is_odd_and_continuous(model):
    v = np.linspace(-0.1, 0.1, 4001)
    f = model.force(v)
    np.testing.assert_allclose(model.force(-v), -f, atol=1e-12)
    # continuous: no jump larger than the Lipschitz bound (fs / eps + fv) dv anywhere,
    # in particular not at v = 0 where an unregularised sign jumps by 2 fc
    lip = model.static_force / model.velocity_tolerance + model.fv + \
        2 * model.static_force / 0.01
    assert np.max(np.abs(np.diff(f))) <= lip * (v[1] - v[0]) * 1.001
    assert model.force(0.0) == 0.0


def test_friction_values_by_hand():
    m = FrictionModel()
    assert m.force(0.05) == pytest.approx(100 + 1200 * 0.05)          # eq. 7.2, sliding
    assert m.force(-0.08) == pytest.approx(-(100 + 1200 * 0.08))      # Fig. 7.1's 196 N
    eps = m.velocity_tolerance
    assert m.force(eps / 4) == pytest.approx(100 / 4 + 1200 * eps / 4)  # inside the band
    s = FrictionModel(stribeck=(150.0, 0.01))
    assert s.static_force == 150.0
    v = 0.01
    assert s.force(v) == pytest.approx(100 + 50 * math.exp(-1) + 1200 * v)
    assert s.force(1.0) == pytest.approx(100 + 1200, rel=1e-9)        # the peak has decayed
    assert float(m.force(np.array([0.05]))[0]) == pytest.approx(m.force(0.05))


@pytest.mark.parametrize("kwargs, name", [
    (dict(fc=-1.0), "fc"), (dict(fv=float("nan")), "fv"),
    (dict(stribeck=(150.0, 0.0)), "vs"), (dict(stribeck=(-1.0, 0.01)), "fs"),
    (dict(stribeck=150.0), "stribeck"), (dict(velocity_tolerance=0.0), "velocity_tolerance"),
])
def test_friction_model_rejects_bad_values(kwargs, name):
    with pytest.raises(ValueError, match=name):
        FrictionModel(**kwargs)


def test_plant_friction_law_stick_slip_and_odd():
    m = FrictionModel()
    kw = dict(mass_kg=20.5, stick_time_s=2e-3)
    # at rest below the static force: friction balances the drive exactly (stick)
    assert friction_force(m, 0.0, 60.0, **kw) == pytest.approx(60.0)
    # above it: breakaway against the drive with the full Coulomb force
    assert friction_force(m, 0.0, 160.0, **kw) == pytest.approx(100.0)
    # sliding: the law of eq. 7.2 with the exact sign
    assert friction_force(m, 0.05, 0.0, **kw) == pytest.approx(160.0)
    rng = np.random.default_rng(7)
    for v, f in zip(rng.normal(0, 0.01, 200), rng.normal(0, 150, 200), strict=True):
        assert friction_force(m, -v, -f, **kw) == pytest.approx(-friction_force(m, v, f, **kw))
    assert friction_force(m, 0.002, 0.0, stiction=False, **kw) == pytest.approx(m.force(0.002))


def _stage_under_force(force, *, seconds, friction=None, stiction=True, step=T):
    """The SDF stage with friction under a constant motor force [N]; returns (t, z, zd, f)."""
    b = DiagramBuilder()
    plant = b.AddSystem(make_plant(ScaraParameters.nominal(), vertical="free"))
    ix = scara_indices(plant)
    nq, nv = plant.num_positions(), plant.num_velocities()
    u = np.zeros(plant.num_actuators())
    u[ix.u_vertical] = force
    src = b.AddSystem(ConstantVectorSource(u))
    b.Connect(src.get_output_port(0), plant.get_actuation_input_port())
    drive = b.AddSystem(ConstantVectorSource([force - 20.5 * G]))
    fr = b.AddSystem(make_friction(friction or FrictionModel(), mass_kg=20.5, stiction=stiction))
    pick = np.zeros((1, nq + nv))
    pick[0, nq + ix.v_vertical] = 1.0
    vel = b.AddSystem(MatrixGain(pick))
    b.Connect(plant.get_state_output_port(), vel.get_input_port(0))
    b.Connect(vel.get_output_port(0), fr.GetInputPort("v"))
    b.Connect(drive.get_output_port(0), fr.GetInputPort("f_drive"))
    to = np.zeros((nv, 1))
    to[ix.v_vertical, 0] = 1.0
    gen = b.AddSystem(MatrixGain(to))
    b.Connect(fr.get_output_port(0), gen.get_input_port(0))
    b.Connect(gen.get_output_port(0), plant.get_applied_generalized_force_input_port())
    log = LogVectorOutput(plant.get_state_output_port(), b, T)
    flog = LogVectorOutput(fr.get_output_port(0), b, T)
    d = b.Build()
    ctx = d.CreateDefaultContext()
    q = np.zeros(nq)
    q[ix.q_vertical] = 0.44
    plant.SetPositions(plant.GetMyMutableContextFromRoot(ctx), q)
    sim = Simulator(d, ctx)
    ResetIntegratorFromFlags(sim, "runge_kutta2", step)
    sim.AdvanceTo(seconds)
    data = log.FindLog(ctx).data()
    return (log.FindLog(ctx).sample_times(), data[ix.q_vertical], data[nq + ix.v_vertical],
            flog.FindLog(ctx).data()[0])


def test_held_load_stays_held_without_chatter():
    # motor force 50 N short of gravity: static friction (100 N) holds the stage
    t, z, zd, f = _stage_under_force(20.5 * G - 50.0, seconds=1.0)
    assert np.max(np.abs(z - 0.44)) < 1e-12
    assert np.max(np.abs(zd)) < 1e-12
    # friction supplies the missing 50 N upwards at every sample: no sign flips
    np.testing.assert_allclose(f, 50.0, atol=1e-9)


def test_breakaway_follows_newton_with_coulomb_and_viscous_friction():
    # 150 N beyond gravity: m v' = 150 - 100 - 1200 v -> v = 50/1200 (1 - exp(-1200 t / m))
    t, z, zd, _ = _stage_under_force(20.5 * G + 150.0, seconds=0.3)
    v = 50.0 / 1200.0 * (1 - np.exp(-1200.0 * t / 20.5))
    np.testing.assert_allclose(zd, v, atol=2e-4)       # RK2 at 1 ms on a 17 ms time constant
    assert zd[-1] == pytest.approx(50.0 / 1200.0, rel=1e-3)


def test_without_stiction_a_resting_load_creeps():
    # the memoryless regularised law holds nothing at rest: the same 50 N imbalance makes
    # the stage creep down at the band's slope, v = -50 / (fc / eps + fv) (the reason
    # make_friction adds stiction); its stiff slope needs a step below m eps / fc = 0.2 ms
    t, z, zd, _ = _stage_under_force(20.5 * G - 50.0, seconds=0.2, stiction=False,
                                     step=1e-4)
    assert zd[-1] == pytest.approx(-50.0 / (100.0 / 1e-3 + 1200.0), rel=1e-6)
    assert z[-1] < 0.44 - 5e-5


# ------------------------------------------------------------------ MRAC (eqs. 7.3-7.8)
def _mrac(**kw):
    args = dict(lam=10.0, gamma=30.0, initial_mass_kg=18.0, model_friction=FrictionModel(),
                period=T)
    args.update(kw)
    return make_mrac(**args)


def test_mrac_force_and_update_by_hand():
    lam, gam = 10.0, (30.0, 5.0, 50.0)
    sys = _mrac(lam=lam, gamma=gam)
    assert [sys.get_input_port(i).get_name() for i in range(4)] == [
        "z", "z_ref", "zd_ref", "zdd_ref"]
    assert {sys.get_output_port(i).get_name() for i in range(4)} == {
        "force", "mass_estimate", "estimates", "s"}
    ctx = sys.CreateDefaultContext()
    z_prev, z, z_ref, zd_ref, zdd_ref = 0.44, 0.44002, 0.441, 0.01, 0.3
    ctx.SetDiscreteState(0, [z_prev, 18.0, 100.0, 1200.0])
    for name, val in (("z", z), ("z_ref", z_ref), ("zd_ref", zd_ref), ("zdd_ref", zdd_ref)):
        sys.GetInputPort(name).FixValue(ctx, [val])
    zd = (z - z_prev) / T                                      # 0.02 m/s
    e, ed = z - z_ref, zd - zd_ref
    v1 = zdd_ref + G - 2 * lam * ed - lam ** 2 * e
    sgn = 1.0                                                  # 0.02 m/s beyond 1 mm/s
    u = 18.0 * v1 + 100.0 * sgn + 1200.0 * zd                  # eq. 7.3
    assert sys.GetOutputPort("force").Eval(ctx)[0] == pytest.approx(u, rel=1e-12)
    s = ed + lam * e                                           # eq. 7.5
    assert sys.GetOutputPort("s").Eval(ctx)[0] == pytest.approx(s, rel=1e-12)
    sys.ExecuteForcedEvents(ctx, publish=False)
    x = ctx.get_discrete_state(0).value()
    expected = np.array([18.0, 100.0, 1200.0]) - T * np.array(gam) * np.array([v1, sgn, zd]) * s
    np.testing.assert_allclose(x[1:], expected, rtol=1e-12)    # eq. 7.8
    assert x[0] == z


def test_mrac_scalar_gamma_adapts_the_mass_only():
    sys = _mrac(gamma=30.0)
    ctx = sys.CreateDefaultContext()
    ctx.SetDiscreteState(0, [0.44, 18.0, 100.0, 1200.0])
    for name, val in (("z", 0.4401), ("z_ref", 0.441), ("zd_ref", 0.02), ("zdd_ref", 0.0)):
        sys.GetInputPort(name).FixValue(ctx, [val])
    sys.ExecuteForcedEvents(ctx, publish=False)
    x = ctx.get_discrete_state(0).value()
    assert x[1] != 18.0 and x[2] == 100.0 and x[3] == 1200.0


@pytest.mark.parametrize("kwargs, name", [
    (dict(lam=0.0), "lam"), (dict(lam=-5.0), "lam"), (dict(gamma=-1.0), "gamma"),
    (dict(gamma=(1.0, 2.0)), "gamma"), (dict(gamma=float("inf")), "gamma"),
    (dict(initial_mass_kg=-20.5), "initial_mass_kg"), (dict(initial_mass_kg=0.0),
                                                       "initial_mass_kg"),
    (dict(period=0.0), "period"),
])
def test_mrac_rejects_bad_values(kwargs, name):
    with pytest.raises(ValueError, match=name):
        _mrac(**kwargs)


# ------------------------------------------------------------------ PD (App. N)
def test_table_n1_gains_in_counts():
    g = TABLE_N1_GAINS
    assert (g.gain, g.zero_hz, g.lowpass_hz, g.lowpass_damping) == (1.0, 60.0, 400.0, 0.7)
    # gain 1: one DAC count (1 N) per encoder count (0.444 um)
    assert g.kp == pytest.approx(1.0 / 0.444e-6)
    assert g.kd == pytest.approx(g.kp / (2 * math.pi * 60.0))
    assert VerticalPdGains(ki_counts=0.01).ki(T) == pytest.approx(0.01 / 0.444e-6 / T)
    with pytest.raises(ValueError, match="gain"):
        VerticalPdGains(gain=-1.0)


def test_pd_static_response_is_one_count_per_count_plus_gravity():
    pd = make_vertical_pd(TABLE_N1_GAINS, period=T, model_mass_kg=20.5)
    ctx = pd.CreateDefaultContext()
    z0 = 0.44
    initialize_vertical_pd(pd, ctx, z0)
    for name, val in (("z", z0), ("z_ref", z0 + 3 * VERTICAL_M_PER_COUNT), ("zd_ref", 0.0),
                      ("zdd_ref", 0.0)):
        pd.GetInputPort(name).FixValue(ctx, [val])
    out = []
    for _ in range(200):                      # the 400 Hz lowpass settles within 200 ms
        out.append(pd.GetOutputPort("force").Eval(ctx)[0])
        pd.ExecuteForcedEvents(ctx, publish=False)
    assert out[-1] == pytest.approx(20.5 * G + 3.0, abs=1e-9)  # 3 counts error -> 3 N
    # first sample: the Tustin lowpass passes b0 = w^2 / (K^2 + 2 zeta w K + w^2), K = 2/T,
    # of the PD's 3 N (worked by hand from eqs. 5.4-5.5)
    w, K = 2 * math.pi * 400.0, 2.0 / T
    b0 = w * w / (K * K + 2 * 0.7 * w * K + w * w)
    assert out[0] == pytest.approx(20.5 * G + 3.0 * b0, abs=1e-9)


def test_pd_integrator_needs_the_reference():
    with pytest.raises(ValueError, match="reference"):
        make_vertical_pd(VerticalPdGains(ki_counts=0.01), period=T, model_mass_kg=20.5)


# ------------------------------------------------------------------ payload (eqs. G.1-G.3)
@pytest.mark.parametrize("mp", [0.0, 0.2, 0.5, 2.3])
def test_payload_model_equals_with_payload(nominal, mp):
    lp = 0.25
    sys = make_payload_model(nominal, distance_m=lp)
    ctx = sys.CreateDefaultContext()
    sys.GetInputPort("mass_estimate").FixValue(ctx, [nominal.vertical_mass + mp])
    np.testing.assert_allclose(sys.GetOutputPort("bps").Eval(ctx),
                               nominal.with_payload(mp, lp).bps(), rtol=1e-12, atol=1e-15)
    a0, da = payload_bps_matrices(nominal, lp)
    np.testing.assert_allclose(a0 + mp * da, nominal.with_payload(mp, lp).bps(), rtol=1e-12)


# building a bps-input decoupler evaluates it once on NaN inputs (systems.decoupler)
@pytest.mark.filterwarnings("ignore:invalid value encountered:RuntimeWarning")
def test_runtime_decoupler_model_equals_a_decoupler_built_with_the_payload(nominal):
    # the estimate, fed at run time through the payload model, gives the same torques as
    # Drake's InverseDynamics on a model plant built with with_payload (independent code)
    mp, lp = 0.5, 0.25
    b = DiagramBuilder()
    pm = b.AddSystem(make_payload_model(nominal, distance_m=lp))
    dec = b.AddSystem(make_decoupler(nominal, backend="bps", bps_input=True))
    b.Connect(pm.GetOutputPort("bps"), dec.GetInputPort("bps"))
    b.ExportInput(pm.GetInputPort("mass_estimate"), "mass_estimate")
    for n in ("q", "qd", "u"):
        b.ExportInput(dec.GetInputPort(n), n)
    b.ExportOutput(dec.GetOutputPort("tau"), "tau")
    runtime = b.Build()
    ref = make_decoupler(nominal.with_payload(mp, lp), backend="drake")
    rng = np.random.default_rng(3)
    c1, c2 = runtime.CreateDefaultContext(), ref.CreateDefaultContext()
    runtime.GetInputPort("mass_estimate").FixValue(c1, [nominal.vertical_mass + mp])
    for _ in range(5):
        q, qd, u = rng.uniform(-3, 3, 3), rng.normal(0, 2, 3), rng.normal(0, 10, 3)
        for n, val in (("q", q), ("qd", qd), ("u", u)):
            runtime.GetInputPort(n).FixValue(c1, val)
            ref.GetInputPort(n).FixValue(c2, val)
        np.testing.assert_allclose(runtime.GetOutputPort("tau").Eval(c1),
                                   ref.GetOutputPort("tau").Eval(c2), rtol=1e-9, atol=1e-9)
    # and the unaware decoupler differs: the payload matters
    runtime.GetInputPort("mass_estimate").FixValue(c1, [nominal.vertical_mass])
    assert not np.allclose(runtime.GetOutputPort("tau").Eval(c1),
                           ref.GetOutputPort("tau").Eval(c2), rtol=1e-3)


def test_a_several_axis_trajectory_is_refused_as_vertical_reference(nominal):
    """A three-joint point-to-point move passed as the vertical reference used to be read
    silently as its first joint; both the system and the loop builder now refuse it."""
    from scara_drake.systems.vertical import make_reference_source
    from scara_drake.trajectory import PointToPoint
    from scara_drake.vertical import build_vertical_loop

    move = PointToPoint([0.0, 0.0, 0.0], [0.01, 0.02, 0.03], 0.5, 2.0)
    with pytest.raises(ValueError, match=r"^a vertical reference gives one z, zd and zdd at "
                                         r"each time; evaluate\(0\.0\) gave sizes \[3, 3, 3\]$"):
        make_reference_source(move, start_m=0.2)
    with pytest.raises(ValueError, match=r"one z, zd and zdd per time: evaluate\(\) at \d+ "
                                         r"times gave \d+, \d+, \d+ values"):
        build_vertical_loop("pd", move, start_m=0.2)
    with pytest.raises(ValueError, match=r"^reference must have evaluate\(t\) -> \(z, zd, zdd\), "
                                         r"got object$"):
        make_reference_source(object(), start_m=0.2)
