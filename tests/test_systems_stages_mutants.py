"""Survivor tests for scara_drake/systems/stages.py's mutation score (issue 26,
docs/mutation.md).

Yardsticks: eq. 2.8's DAC by hand (counts = sat(round(k_c tau)) in [-32768, 32767],
tau = counts / k_a) held from each sample kT; section 2.1's encoder rounding to the nearest
step; a one-body prismatic plant under gravity and a constant force, whose state and
acceleration give App. M's read-ahead z - Tc z' + Tc^2 / 2 z''; a logger's rows read back
per signal.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import PrismaticJoint, SpatialInertia
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource, TrajectorySource
from pydrake.trajectories import PiecewisePolynomial

from scara_drake.constants import DAC_MAX_COUNTS, DAC_MIN_COUNTS
from scara_drake.systems.stages import add_axis_sample, add_encoder, add_held_dac, add_logger


def _ramp_source(b: DiagramBuilder, values: np.ndarray, times: np.ndarray):
    traj = PiecewisePolynomial.FirstOrderHold(times, values.T)
    return b.AddSystem(TrajectorySource(traj)).get_output_port(0)


@pytest.mark.parametrize("quantize, saturate", [(True, True), (False, True), (True, False),
                                                (False, False)])
def test_held_dac_is_eq_2_8_held_from_each_sample(quantize, saturate):
    """tau_cmd ramps through the DAC's range; at t in [kT, (k+1) T) the hold gives the DAC's
    value of tau_cmd(kT): counts = sat(round(k_c tau)), tau = counts / k_a."""
    T = 0.01
    kc, ka = np.array([100.0, 2000.0]), np.array([80.0, 2500.0])
    times = np.array([0.0, 0.1])
    cmd = np.array([[-400.0, 400.0], [30.0, -30.0]])      # counts -40000 .. 40000
    b = DiagramBuilder()
    src = _ramp_source(b, cmd, times)
    dac, zoh = add_held_dac(b, kc, ka, size=2, period=T, quantize=quantize,
                            saturate=saturate, prefix="vertical_")
    assert dac.get_name() == "vertical_dac" and zoh.get_name() == "vertical_zoh"
    assert zoh.period() == T
    b.Connect(src, dac.GetInputPort("tau_cmd"))
    d = b.Build()
    sim = Simulator(d)
    ctx = sim.get_mutable_context()
    zctx = zoh.GetMyContextFromRoot(ctx)
    for k in range(9):
        t = k * T + 0.4 * T
        sim.AdvanceTo(t)
        tau_k = np.array([np.interp(k * T, times, cmd[:, j]) for j in range(2)])
        counts = kc * tau_k
        if quantize:
            counts = np.floor(counts + 0.5)
        if saturate:
            counts = np.clip(counts, DAC_MIN_COUNTS, DAC_MAX_COUNTS)
        np.testing.assert_allclose(zoh.get_output_port().Eval(zctx), counts / ka,
                                   rtol=1e-12, atol=1e-12)


def test_held_dac_default_amplifier_is_the_controllers_constants():
    b = DiagramBuilder()
    src = b.AddSystem(ConstantVectorSource([0.123456]))
    dac, zoh = add_held_dac(b, (1000.0,), size=1, period=1e-3, quantize=True,
                            saturate=True)
    assert dac.get_name() == "dac" and zoh.get_name() == "zoh"
    b.Connect(src.get_output_port(0), dac.GetInputPort("tau_cmd"))
    d = b.Build()
    sim = Simulator(d)
    sim.AdvanceTo(2.5e-3)
    y = zoh.get_output_port().Eval(zoh.GetMyContextFromRoot(sim.get_context()))
    np.testing.assert_allclose(y, [123.0 / 1000.0], rtol=1e-15)


@pytest.mark.parametrize("counts", [False, True])
def test_encoder_rounds_to_the_nearest_step(counts):
    step = 2 * math.pi / 4096
    q = np.array([0.3, -1.2345, 2.5 * step])
    b = DiagramBuilder()
    src = b.AddSystem(ConstantVectorSource(q))
    out = add_encoder(b, src.get_output_port(0), step, 3, name="my_quantizer", counts=counts)
    d = b.Build()
    assert d.HasSubsystemNamed("my_quantizer")
    enc = d.GetSubsystemByName("my_quantizer")
    assert enc.HasOutputPort("q_counts") is counts
    ctx = d.CreateDefaultContext()
    ref = np.floor(q / step + 0.5) * step
    np.testing.assert_allclose(out.Eval(out.get_system().GetMyContextFromRoot(ctx)), ref,
                               rtol=1e-15)
    assert out.get_name() == "q_quantized"


def test_encoder_default_name():
    b = DiagramBuilder()
    src = b.AddSystem(ConstantVectorSource([0.0]))
    add_encoder(b, src.get_output_port(0), 1e-6, 1)
    d = b.Build()
    assert d.HasSubsystemNamed("quantizer")
    assert not d.GetSubsystemByName("quantizer").HasOutputPort("q_counts")


def _slider(mass: float = 2.0):
    """A free block on a vertical prismatic joint, preceded by a revolute-free pendulum-less
    second body on a horizontal slider (so that q and v indices differ from 0)."""
    plant = MultibodyPlant(0.0)
    inertia = SpatialInertia.SolidBoxWithMass(mass, 0.1, 0.1, 0.1)
    a = plant.AddRigidBody("a", inertia)
    z = plant.AddRigidBody("z", inertia)
    plant.AddJoint(PrismaticJoint("x_slide", plant.world_frame(), a.body_frame(),
                                  [1.0, 0.0, 0.0]))
    plant.AddJoint(PrismaticJoint("z_slide", plant.world_frame(), z.body_frame(),
                                  [0.0, 0.0, 1.0]))
    plant.Finalize()
    return plant


@pytest.mark.parametrize("tc", [0.0, 3e-4])
def test_axis_sample_reads_the_axis_tc_before(tc):
    plant = _slider()
    b = DiagramBuilder()
    b.AddSystem(plant)
    force = b.AddSystem(ConstantVectorSource([0.0, 0.0]))
    b.Connect(force.get_output_port(0), plant.get_applied_generalized_force_input_port())
    ports = add_axis_sample(b, plant, q_index=1, v_index=1, delay_s=tc, prefix="ax_")
    d = b.Build()
    names = {"ax_measurement_inputs", "ax_measurement_split",
             "ax_delay" if tc > 0 else "ax_measurement"}
    assert all(d.HasSubsystemNamed(n) for n in names)
    assert not d.HasSubsystemNamed("ax_measurement" if tc > 0 else "ax_delay")
    ctx = d.CreateDefaultContext()
    pctx = plant.GetMyContextFromRoot(ctx)
    # x at 0.7 m moving at -3 m/s; z at 0.25 m moving at 1.5 m/s, falling at -9.81 m/s^2
    plant.SetPositions(pctx, [0.7, 0.25])
    plant.SetVelocities(pctx, [-3.0, 1.5])
    g = -9.81
    zd = 1.5

    def ev(name):
        port = ports[name]
        return port.Eval(port.get_system().GetMyContextFromRoot(ctx))[0]

    assert ev("z_measured") == pytest.approx(0.25 - tc * zd + tc * tc / 2 * g, rel=1e-12)
    assert ev("z_true") == 0.25 and ev("zd_true") == 1.5


def test_axis_sample_is_exact_for_a_uniform_acceleration():
    """Under gravity alone the axis' z(t - Tc) is the Taylor polynomial exactly: simulated
    for 0.1 s, the reading at t equals the closed form z0 + v0 s + g s^2 / 2, s = t - Tc."""
    plant = _slider()
    tc = 8e-4
    b = DiagramBuilder()
    b.AddSystem(plant)
    force = b.AddSystem(ConstantVectorSource([0.0, 0.0]))
    b.Connect(force.get_output_port(0), plant.get_applied_generalized_force_input_port())
    ports = add_axis_sample(b, plant, q_index=1, v_index=1, delay_s=tc)
    d = b.Build()
    sim = Simulator(d)
    pctx = plant.GetMyContextFromRoot(sim.get_mutable_context())
    plant.SetPositions(pctx, [0.0, 1.0])
    plant.SetVelocities(pctx, [0.0, 0.4])
    sim.AdvanceTo(0.1)
    port = ports["z_measured"]
    got = port.Eval(port.get_system().GetMyContextFromRoot(sim.get_context()))[0]
    s = 0.1 - tc
    assert got == pytest.approx(1.0 + 0.4 * s - 9.81 * s * s / 2, rel=1e-9)
    assert sim.get_context().get_time() == 0.1
    d.GetSubsystemByName("delay")          # Tc > 0: the block is the delay


def test_logger_rows_follow_the_signals_in_order():
    b = DiagramBuilder()
    a = b.AddSystem(ConstantVectorSource([1.0, 2.0])).get_output_port(0)
    c = b.AddSystem(ConstantVectorSource([3.0])).get_output_port(0)
    e = b.AddSystem(ConstantVectorSource([4.0, 5.0, 6.0])).get_output_port(0)
    logger, slices = add_logger(b, {"a": a, "c": c, "e": e}, 0.01)
    assert logger.get_name() == "log"
    assert slices == {"a": slice(0, 2), "c": slice(2, 3), "e": slice(3, 6)}
    d = b.Build()
    assert d.HasSubsystemNamed("log_signals")
    sim = Simulator(d)
    sim.AdvanceTo(0.05)
    log = logger.FindLog(sim.get_context())
    np.testing.assert_allclose(log.sample_times(), np.arange(6) * 0.01, atol=1e-12)
    data = log.data()
    assert data.shape == (6, 6)
    np.testing.assert_array_equal(data[slices["e"], -1], [4.0, 5.0, 6.0])
    np.testing.assert_array_equal(data[slices["a"], 0], [1.0, 2.0])
    np.testing.assert_array_equal(data[slices["c"], 3], [3.0])
