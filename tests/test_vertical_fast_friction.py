"""The vertical stage's friction in C++ (issue 24): bit for bit the Python law.

``make_friction`` is a diagram of Drake built-ins (a SymbolicVectorSystem of the law); the
reference is :func:`scara_drake.systems.vertical.friction_force`, the Python function of
eqs. 7.1-7.2 with stiction, and a Python leaf system around it (the implementation before
issue 24). Both must agree exactly -- at single points on both sides of every branch
(stick band edge, direction tolerance, saturation of the regularised sign, Stribeck peak)
and along whole closed-loop runs.
"""

from __future__ import annotations

import numpy as np
import pytest
from pydrake.systems.analysis import ResetIntegratorFromFlags, Simulator
from pydrake.systems.framework import BasicVector, Context, LeafSystem

import scara_drake.vertical as vertical_module
from scara_drake.systems.vertical import FrictionModel, friction_force, make_friction
from scara_drake.vertical import (
    build_vertical_loop,
    move_reference,
    simulate_vertical,
    step_reference,
)

M, TAU = 20.5, 2e-3


class _PythonFriction(LeafSystem):
    """The Python leaf the C++ diagram replaced (same ports, same law)."""

    def __init__(self, model: FrictionModel, *, mass_kg: float, stick_time_s: float = TAU,
                 direction_tolerance: float = 1e-6, stiction: bool = True,
                 name: str = "friction") -> None:
        super().__init__()
        self._args = dict(mass_kg=mass_kg, stick_time_s=stick_time_s,
                          direction_tolerance=direction_tolerance, stiction=stiction)
        self._model = model
        self._v = self.DeclareVectorInputPort("v", 1)
        self._f = self.DeclareVectorInputPort("f_drive", 1)
        self.DeclareVectorOutputPort("force", 1, self._calc)
        self.set_name(name)

    def _calc(self, context: Context, output: BasicVector) -> None:
        output.SetAtIndex(0, -friction_force(self._model, self._v.Eval(context)[0],
                                             self._f.Eval(context)[0], **self._args))


MODELS = [FrictionModel(), FrictionModel(stribeck=(150.0, 0.01)),
          FrictionModel(fc=0.0, fv=0.0), FrictionModel(fc=95.0, fv=1100.0,
                                                       velocity_tolerance=2e-3)]


def _points(model: FrictionModel) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(3)
    band = model.static_force * TAU / M
    eps = model.velocity_tolerance
    v_edges = [0.0, -0.0, 1e-6, -1e-6, 5e-7, -5e-7, eps, -eps, band, -band,
               np.nextafter(band, 1.0), -np.nextafter(band, 1.0), 0.05]
    v = np.r_[v_edges, rng.normal(0.0, 1e-2, 600), rng.normal(0.0, eps, 600),
              rng.normal(0.0, 1e-6, 200)]
    f = np.r_[rng.normal(0.0, 200.0, 800), rng.normal(0.0, 1.0, v.size - 800)]
    # the drive that puts need = f + m v / tau exactly on +-fs
    f[:len(v_edges)] = [model.static_force - M * x / TAU for x in v_edges]
    return v, f


@pytest.mark.parametrize("stiction", [False, True])
@pytest.mark.parametrize("model", MODELS, ids=["report", "stribeck", "none", "fig7_3"])
def test_the_cpp_law_is_the_python_law_bit_for_bit(model, stiction):
    sysd = make_friction(model, mass_kg=M, stiction=stiction)
    ctx = sysd.CreateDefaultContext()
    v, f = _points(model)
    got, want = np.empty(v.size), np.empty(v.size)
    for k in range(v.size):
        sysd.GetInputPort("v").FixValue(ctx, [v[k]])
        sysd.GetInputPort("f_drive").FixValue(ctx, [f[k]])
        got[k] = sysd.GetOutputPort("force").Eval(ctx)[0]
        want[k] = -friction_force(model, v[k], f[k], mass_kg=M, stick_time_s=TAU,
                                  stiction=stiction)
    np.testing.assert_array_equal(got, want)
    # the points reach every branch: stick, slip both ways, the sign's linear zone
    if stiction and model.fc > 0:
        assert np.any(got == -(f + M * v / TAU)) and np.any(np.abs(got) > model.fc)
    if not stiction and model.fc > 0:
        assert np.any((np.abs(v) < model.velocity_tolerance) & (v != 0))


@pytest.mark.parametrize("stiction", [False, True])
def test_a_closed_loop_run_is_the_python_leafs_run(monkeypatch, stiction):
    ref = move_reference(0.01, 0.05, 0.5)
    kw = dict(stiction=stiction, lam=10.0, gamma=30.0, initial_mass_kg=17.0,
              plant_friction=FrictionModel(stribeck=(150.0, 0.01)) if stiction else
              FrictionModel())
    fast = simulate_vertical(build_vertical_loop("mrac", ref, **kw), 0.6)
    monkeypatch.setattr(vertical_module, "make_friction", _PythonFriction)
    slow_loop = build_vertical_loop("mrac", ref, **kw)
    assert isinstance(slow_loop.subsystem("friction"), _PythonFriction)
    slow = simulate_vertical(slow_loop, 0.6)
    assert fast.status.completed and slow.status.completed
    for name in ("z", "zd", "z_measured", "force", "estimates"):
        np.testing.assert_array_equal(getattr(fast, name), getattr(slow, name), err_msg=name)
    # the run moved the stage through the friction's band (a test that can fail)
    assert np.max(np.abs(fast.zd)) > 0.03 and np.max(fast.z) > 0.449


def test_the_unused_state_stays_zero():
    loop = build_vertical_loop("mrac", step_reference(0.01))
    law = loop.subsystem("friction").GetSubsystemByName("friction_law")
    ctx = loop.create_context()
    sim = Simulator(loop.diagram, ctx)
    ResetIntegratorFromFlags(sim, "runge_kutta2", loop.integration_step_s)
    sim.AdvanceTo(0.05)
    x = law.GetMyContextFromRoot(ctx).get_continuous_state_vector().CopyToVector()
    np.testing.assert_array_equal(x, [0.0])
