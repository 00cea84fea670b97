"""Computed-torque decoupler (report eq. 3.1): tau = M_hat(q) u + h_hat(q, qd).

The decoupler carries its OWN model parameters, so it can hold the 7 % worst-case error of
App. G or ignore a payload while the plant keeps the truth. Two interchangeable back ends:

``backend="drake"`` (default)
    Drake's C++ ``InverseDynamics`` on a model plant built from the model parameters (fast,
    converts to AutoDiffXd / Expression). The model plant is kept alive inside the diagram
    (``SharedPointerSystem``, see DRAKE_NOTES on the controller-plant lifetime).
``backend="bps"``
    The analytic base-parameter model (eq. 2.3, App. C) as a scalar-convertible Python
    system whose base parameter set a1..a6 is a numeric parameter of the context
    (:func:`set_decoupler_bps`) or, with ``bps_input=True``, an input port: the model can
    change during a run (payload estimation, adaptive computed torque; ROADMAP).

Options: ``inertia_only=True`` compensates inertia only, tau = M_hat(q) u (section 4.1, the
open-loop identification after decoupling). Feeding the ``q``/``qd`` ports from the
reference instead of the measurement gives the Kostic variant of section 8.2; that is a
wiring choice made by :func:`scara_drake.diagrams.build_closed_loop`.

Ports (all size 3, joint order [shoulder, elbow, wrist]):
    inputs  ``q`` [rad], ``qd`` [rad/s], ``u`` [rad/s^2] (outer-loop acceleration command),
            and ``bps`` (6) when ``bps_input=True``;
    output  ``tau`` [N m].
"""

from __future__ import annotations

from typing import Any

import numpy as np
from pydrake.systems.controllers import InverseDynamics
from pydrake.systems.framework import (
    BasicVector_,
    Context,
    Diagram,
    DiagramBuilder,
    LeafSystem_,
    System,
)
from pydrake.systems.primitives import ConstantVectorSource, Multiplexer, SharedPointerSystem
from pydrake.systems.scalar_conversion import TemplateSystem

from .. import dynamics
from ..parameters import ScaraParameters
from ..plant import make_plant

__all__ = ["ComputedTorque", "ComputedTorque_", "add_decoupler", "make_decoupler",
           "set_decoupler_bps"]


@TemplateSystem.define("ComputedTorque_")
def ComputedTorque_(T):
    class Impl(LeafSystem_[T]):
        """tau = M(q; a) u + h(q, qd; a) with the base parameter set a (eqs. 2.3, 3.1)."""

        def _construct(self, bps, inertia_only=False, bps_input=False, converter=None):
            LeafSystem_[T].__init__(self, converter)
            self._bps0 = np.array(bps, dtype=float)
            self._inertia_only = bool(inertia_only)
            self._bps_input = bool(bps_input)
            self._q = self.DeclareVectorInputPort("q", 3)
            self._qd = self.DeclareVectorInputPort("qd", 3)
            self._u = self.DeclareVectorInputPort("u", 3)
            self._a_port = self.DeclareVectorInputPort("bps", 6) if bps_input else None
            self._a_param = self.DeclareNumericParameter(BasicVector_[T](self._bps0))
            self.DeclareVectorOutputPort("tau", 3, self._calc_tau)

        def _construct_copy(self, other, converter=None):
            Impl._construct(self, other._bps0, other._inertia_only, other._bps_input,
                            converter=converter)

        def _calc_tau(self, context, output):
            q = self._q.Eval(context)
            u = self._u.Eval(context)
            if self._bps_input:
                a = self._a_port.Eval(context)
            else:
                a = context.get_numeric_parameter(self._a_param).CopyToVector()
            tau = dynamics.mass_matrix(q, a) @ u
            if not self._inertia_only:
                tau = tau + dynamics.bias(q, self._qd.Eval(context), a)
            output.SetFromVector(tau)

    return Impl


ComputedTorque = ComputedTorque_[None]


def set_decoupler_bps(decoupler: System, context: Context, bps) -> None:
    """Change the base parameter set a1..a6 of a ``backend="bps"`` decoupler in ``context``.

    ``context`` is the decoupler's own context (``diagram.GetMutableSubsystemContext``).
    """
    a = np.asarray(bps.bps() if isinstance(bps, ScaraParameters) else bps, dtype=float)
    if a.shape != (6,) or not np.all(np.isfinite(a)):
        raise ValueError(f"bps must be 6 finite numbers a1..a6, got {a.tolist()}")
    leaf = decoupler
    if isinstance(decoupler, Diagram):
        leaf = decoupler.GetSubsystemByName("computed_torque")
        context = decoupler.GetMutableSubsystemContext(leaf, context)
    context.get_mutable_numeric_parameter(0).SetFromVector(a)


def add_decoupler(builder: DiagramBuilder, model_params: ScaraParameters | None = None, *,
                  backend: str = "drake", inertia_only: bool = False,
                  bps_input: bool = False, prefix: str = "") -> dict[str, Any]:
    """Add the decoupler's systems to ``builder`` directly; see :func:`make_decoupler`.

    Returns {"q": [ports], "qd": [ports], "u": [ports], ("bps": [ports],) "tau": port}; a
    port list may be empty (``qd`` with ``inertia_only`` on the Drake back end).
    """
    if backend not in ("drake", "bps"):
        raise ValueError(f"backend must be 'drake' or 'bps', got {backend!r}")
    if bps_input and backend != "bps":
        raise ValueError("bps_input=True needs backend='bps' (the model changes at run time)")
    params = ScaraParameters.nominal() if model_params is None else model_params
    if backend == "bps":
        ct = builder.AddNamedSystem(f"{prefix}computed_torque",
                                    ComputedTorque(params.bps(), inertia_only, bps_input))
        ports = {name: [ct.GetInputPort(name)]
                 for name in ("q", "qd", "u") + (("bps",) if bps_input else ())}
        ports["tau"] = ct.get_output_port(0)
        return ports
    model = make_plant(params, vertical="clamped")
    model.set_name(f"{prefix}model_plant")
    builder.AddNamedSystem(f"{prefix}model_plant_owner", SharedPointerSystem(model))
    inv = builder.AddNamedSystem(f"{prefix}inverse_dynamics", InverseDynamics(model))
    mux = builder.AddNamedSystem(f"{prefix}state_mux", Multiplexer([3, 3]))
    builder.Connect(mux.get_output_port(0), inv.get_input_port_estimated_state())
    ports = {"q": [mux.get_input_port(0)], "u": [inv.get_input_port_desired_acceleration()],
             "tau": inv.get_output_port_generalized_force()}
    if inertia_only:
        zero = builder.AddNamedSystem(f"{prefix}zero_velocity",
                                      ConstantVectorSource(np.zeros(3)))
        builder.Connect(zero.get_output_port(0), mux.get_input_port(1))
        ports["qd"] = []
    else:
        ports["qd"] = [mux.get_input_port(1)]
    return ports


def make_decoupler(model_params: ScaraParameters | None = None, *, backend: str = "drake",
                   inertia_only: bool = False, bps_input: bool = False) -> Diagram:
    """The computed-torque decoupler of eq. 3.1 as a Diagram named ``decoupler``.

    ``model_params`` are the controller's model (nominal when None). See the module
    docstring for ``backend``, ``inertia_only`` and ``bps_input`` and the ports.
    """
    builder = DiagramBuilder()
    ports = add_decoupler(builder, model_params, backend=backend, inertia_only=inertia_only,
                          bps_input=bps_input)
    for name in ("q", "qd", "u", "bps"):
        if name not in ports:
            continue
        if ports[name]:
            builder.ExportInput(ports[name][0], name)
            for p in ports[name][1:]:
                builder.ConnectInput(name, p)
        else:
            # keep the qd port so every decoupler has the same interface (unused)
            sink = builder.AddNamedSystem(f"{name}_unused", Multiplexer([3]))
            builder.ExportInput(sink.get_input_port(0), name)
    builder.ExportOutput(ports["tau"], "tau")
    diagram = builder.Build()
    diagram.set_name("decoupler")
    return diagram
