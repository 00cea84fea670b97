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

Ports (size 3 unless said, joint order [shoulder, elbow, wrist]):
    inputs  ``q`` [rad], ``qd`` [rad/s], ``u`` [rad/s^2] (outer-loop acceleration command),
            and ``bps`` (6) when ``bps_input=True``;
    output  ``tau`` [N m].
With ``stacked_state=True`` (Drake back end) the inputs are ``state`` = [q; qd] (6) and
``u``: the fused loop's variant, whose outer loop emits q and qd side by side, so that
``InverseDynamics`` reads them without a Multiplexer (one system and its per-step
bookkeeping less; the same torques bit for bit).
"""

from __future__ import annotations

import numpy as np
from pydrake.systems.controllers import InverseDynamics
from pydrake.systems.framework import (
    BasicVector_,
    Context,
    Diagram,
    DiagramBuilder,
    LeafSystem_,
    NumericParameterIndex,
    System,
)
from pydrake.systems.primitives import ConstantVectorSource, Multiplexer, SharedPointerSystem
from pydrake.systems.scalar_conversion import TemplateSystem

from .. import dynamics
from ..parameters import ScaraParameters
from .plant import make_plant

__all__ = ["ComputedTorque", "ComputedTorque_", "make_decoupler", "set_decoupler_bps"]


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
            # what tau reads, declared: Build() then knows the feedthrough without
            # evaluating the law symbolically (which raised numpy RuntimeWarnings)
            used = [self._q, self._u] + ([] if inertia_only else [self._qd])
            deps = {p.ticket() for p in used}
            deps.add(self._a_port.ticket() if bps_input
                     else self.numeric_parameter_ticket(NumericParameterIndex(self._a_param)))
            self.DeclareVectorOutputPort("tau", 3, self._calc_tau, prerequisites_of_calc=deps)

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


def make_decoupler(model_params: ScaraParameters | None = None, *, backend: str = "drake",
                   inertia_only: bool = False, bps_input: bool = False,
                   stacked_state: bool = False, name: str = "decoupler") -> Diagram:
    """The computed-torque decoupler of eq. 3.1 as a Diagram named ``decoupler``.

    ``model_params`` are the controller's model (nominal when None). See the module
    docstring for ``backend``, ``inertia_only``, ``bps_input``, ``stacked_state`` and the
    ports; every variant but ``stacked_state`` has the inputs ``q``, ``qd``, ``u`` (``qd``
    unused with ``inertia_only`` on the Drake back end, kept so that every decoupler has the
    same interface).
    """
    if backend not in ("drake", "bps"):
        raise ValueError(f"backend must be 'drake' or 'bps', got {backend!r}")
    if bps_input and backend != "bps":
        raise ValueError("bps_input=True needs backend='bps' (the model changes at run time)")
    if stacked_state and (backend != "drake" or inertia_only):
        raise ValueError("stacked_state=True needs backend='drake' without inertia_only (the "
                         f"stacked [q; qd] feeds InverseDynamics directly), got backend="
                         f"{backend!r}, inertia_only={inertia_only!r}")
    if model_params is not None and not isinstance(model_params, ScaraParameters):
        raise ValueError(f"model_params must be a ScaraParameters or None (nominal), got "
                         f"{type(model_params).__name__} {model_params!r:.60}")
    params = ScaraParameters.nominal() if model_params is None else model_params
    b = DiagramBuilder()
    if backend == "bps":
        ct = b.AddNamedSystem("computed_torque",
                              ComputedTorque(params.bps(), inertia_only, bps_input))
        for port in ("q", "qd", "u") + (("bps",) if bps_input else ()):
            b.ExportInput(ct.GetInputPort(port), port)
        b.ExportOutput(ct.get_output_port(0), "tau")
    else:
        model = make_plant(params, vertical="clamped")
        model.set_name("model_plant")
        b.AddNamedSystem("model_plant_owner", SharedPointerSystem(model))
        inv = b.AddNamedSystem("inverse_dynamics", InverseDynamics(model))
        if stacked_state:
            b.ExportInput(inv.get_input_port_estimated_state(), "state")
        else:
            mux = b.AddNamedSystem("state_mux", Multiplexer([3, 3]))
            b.Connect(mux.get_output_port(0), inv.get_input_port_estimated_state())
            b.ExportInput(mux.get_input_port(0), "q")
            if inertia_only:
                zero = b.AddNamedSystem("zero_velocity", ConstantVectorSource(np.zeros(3)))
                b.Connect(zero.get_output_port(0), mux.get_input_port(1))
                sink = b.AddNamedSystem("qd_unused", Multiplexer([3]))
                b.ExportInput(sink.get_input_port(0), "qd")
            else:
                b.ExportInput(mux.get_input_port(1), "qd")
        b.ExportInput(inv.get_input_port_desired_acceleration(), "u")
        b.ExportOutput(inv.get_output_port_generalized_force(), "tau")
    diagram = b.Build()
    diagram.set_name(name)
    return diagram
