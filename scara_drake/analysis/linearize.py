"""Linearisation of Drake diagrams, including the sampled-data ones Drake's ``Linearize`` refuses.

Drake's ``Linearize`` handles only all-continuous or all-discrete diagrams with one discrete
state group (DRAKE_NOTES). Our route:

* :func:`linearize_continuous` -- ``FirstOrderTaylorApproximation`` of a continuous diagram
  (no equilibrium check) between named ports.
* :func:`linearize_discrete` -- an all-discrete diagram (every state updated at one period,
  any number of systems) by AutoDiff of its forced discrete update and outputs: exact for
  the LTI blocks (ZOH, filters, observer) and the tangent map of nonlinear ones.
* :func:`sampled_plant` -- a continuous LTI plant driven through the servo loop's hold:
  ZOH-exact, with the computation delay Tc < T applied exactly (the torque computed at t_n
  acts on [t_n + Tc, t_{n+1} + Tc)), i.e. the modified z-transform of ZOH(s) e^{-s Tc} P(s).

The three meet in :mod:`scara_drake.analysis.loops`, which closes sampled-data loops in the
z-domain.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import scipy.linalg
from pydrake.autodiffutils import AutoDiffXd, ExtractGradient
from pydrake.systems.framework import Context, System
from pydrake.systems.primitives import FirstOrderTaylorApproximation

from .linear import LinearModel

__all__ = [
    "get_all_discrete",
    "linearize_continuous",
    "linearize_discrete",
    "port_indices",
    "sampled_plant",
]


def _port_index(system: System, name_or_index, kind: str) -> int:
    if not isinstance(name_or_index, str):
        return int(name_or_index)
    getter = system.GetInputPort if kind == "input" else system.GetOutputPort
    has = system.HasInputPort if kind == "input" else system.HasOutputPort
    if not has(name_or_index):
        names = [p.get_name() for p in (
            [system.get_input_port(i) for i in range(system.num_input_ports())]
            if kind == "input" else
            [system.get_output_port(i) for i in range(system.num_output_ports())])]
        raise ValueError(f"{system.get_name()!r} has no {kind} port {name_or_index!r}; "
                         f"it has {names}")
    return getter(name_or_index).get_index()


def port_indices(system: System, names: Sequence, kind: str) -> list[int]:
    return [_port_index(system, n, kind) for n in names]


def linearize_continuous(system: System, context: Context, *, input_port, output_port
                         ) -> LinearModel:
    """First-order Taylor approximation of a continuous system between two ports.

    All other input ports keep the values fixed in ``context``.
    """
    from pydrake.systems.framework import InputPortIndex, OutputPortIndex

    lin = FirstOrderTaylorApproximation(
        system, context,
        input_port_index=InputPortIndex(_port_index(system, input_port, "input")),
        output_port_index=OutputPortIndex(_port_index(system, output_port, "output")))
    return LinearModel(lin.A(), lin.B(), lin.C(), lin.D())


def linearize_discrete(system: System, context: Context | None = None, *,
                       input_ports: Sequence, output_ports: Sequence,
                       period: float) -> LinearModel:
    """Exact tangent linear model of an all-discrete diagram around ``context``.

    x[n+1] = f(x[n], u[n]), y[n] = g(x[n], u[n]) with u the stacked ``input_ports`` and y the
    stacked ``output_ports``; other inputs keep their values from ``context`` (or zero).
    Works for any number of discrete groups as long as every state is updated once per
    ``period`` at the same offset (``EvalUniquePeriodicDiscreteUpdate``).
    """
    if system.num_continuous_states() != 0:
        raise ValueError(f"{system.get_name()!r} has continuous states; use "
                         "linearize_continuous or sampled_plant")
    if context is None:
        context = system.CreateDefaultContext()
    in_idx = port_indices(system, input_ports, "input")
    out_idx = port_indices(system, output_ports, "output")
    ad = system.ToAutoDiffXd()
    ctx = ad.CreateDefaultContext()
    ctx.SetTimeStateAndParametersFrom(context)
    x0 = get_all_discrete(context)
    sizes = [system.get_input_port(i).size() for i in in_idx]
    u0 = []
    for i in in_idx:
        port = system.get_input_port(i)
        u0.append(port.Eval(context) if port.HasValue(context) else np.zeros(port.size()))
    nx, nu = x0.size, int(sum(sizes))
    nz = nx + nu
    eye = np.eye(nz)

    def ad_vec(values: np.ndarray, offset: int) -> np.ndarray:
        return np.array([AutoDiffXd(float(v), eye[offset + k]) for k, v in enumerate(values)],
                        dtype=object)

    # fixed values for inputs that are not linearised (zero where the context has none)
    for i in range(system.num_input_ports()):
        if i in in_idx:
            continue
        port = system.get_input_port(i)
        val = port.Eval(context) if port.HasValue(context) else np.zeros(port.size())
        ad.get_input_port(i).FixValue(ctx, np.array([AutoDiffXd(float(v)) for v in val],
                                                    dtype=object))
    off = nx
    for i, u in zip(in_idx, u0, strict=True):
        ad.get_input_port(i).FixValue(ctx, ad_vec(np.asarray(u, dtype=float), off))
        off += len(u)
    if nx:
        _set_all_discrete(ctx, ad_vec(x0, 0))
        try:
            # every periodic update at one period and offset (ZOH, DiscreteTimeDelay and
            # LinearSystem alike)
            upd = ad.EvalUniquePeriodicDiscreteUpdate(ctx)
        except RuntimeError:
            # e.g. blocks with different offsets: fall back to the forced update, which
            # LinearSystem and our blocks implement (not Drake's ZeroOrderHold)
            upd = ad.AllocateDiscreteVariables()
            ad.CalcForcedDiscreteVariableUpdate(ctx, upd)
        xn = np.concatenate([upd.get_vector(g).CopyToVector()
                             for g in range(upd.num_groups())])
        J = ExtractGradient(xn).reshape(nx, nz) if nx else np.zeros((0, nz))
        A, B = J[:, :nx], J[:, nx:]
    else:
        A, B = np.zeros((0, 0)), np.zeros((0, nu))
    ys = [ad.get_output_port(i).Eval(ctx) for i in out_idx]
    y = np.concatenate(ys)
    Jy = np.zeros((y.size, nz))
    for k, yk in enumerate(y):
        g = yk.derivatives()
        Jy[k, :g.size] = g
    return LinearModel(A, B, Jy[:, :nx], Jy[:, nx:], dt=period)


def get_all_discrete(context: Context) -> np.ndarray:
    """All discrete state groups of a context, concatenated in group order."""
    groups = [context.get_discrete_state(g).CopyToVector()
              for g in range(context.num_discrete_state_groups())]
    return np.concatenate(groups) if groups else np.zeros(0)


def _set_all_discrete(ctx, values) -> None:
    off = 0
    for g in range(ctx.num_discrete_state_groups()):
        n = ctx.get_discrete_state(g).size()
        ctx.SetDiscreteState(g, values[off:off + n])
        off += n


def sampled_plant(plant: LinearModel, period: float, delay_s: float = 0.0) -> LinearModel:
    """Exact discrete equivalent of a continuous plant behind the servo hold and delay.

    The input u[n] computed at t_n acts on [t_n + Tc, t_{n+1} + Tc) (ZOH plus computation
    delay Tc = ``delay_s`` < T, App. M). States [x; u_prev]:

        x[n+1] = Phi x[n] + G1 u[n-1] + G0 u[n],   y[n] = C x[n] + D u[n-1]

    with G1 = e^{A (T - Tc)} int_0^Tc e^{A s} ds B and G0 = int_0^(T-Tc) e^{A s} ds B. For
    Tc = 0 this is the ZOH equivalent (no extra states). y is sampled at t_n.
    """
    if plant.dt is not None:
        raise ValueError("sampled_plant needs a continuous plant")
    T = float(period)
    tc = float(delay_s)
    if not (T > 0 and 0.0 <= tc < T):
        raise ValueError(f"need 0 <= delay_s < period, got delay_s={delay_s!r}, "
                         f"period={period!r}")
    A, B, C, D = plant.A, plant.B, plant.C, plant.D
    n, m = B.shape

    def phi_gamma(tau: float):
        big = np.zeros((n + m, n + m))
        big[:n, :n] = A * tau
        big[:n, n:] = B * tau
        e = scipy.linalg.expm(big)
        return e[:n, :n], e[:n, n:]

    phi_T, gam_T = phi_gamma(T)
    if tc == 0.0:
        return LinearModel(phi_T, gam_T, C, D, dt=T, input_names=plant.input_names,
                           output_names=plant.output_names)
    phi_rest, g0 = phi_gamma(T - tc)
    _, g_tc = phi_gamma(tc)
    g1 = phi_rest @ g_tc
    Ad = np.block([[phi_T, g1], [np.zeros((m, n)), np.zeros((m, m))]])
    Bd = np.vstack([g0, np.eye(m)])
    Cd = np.hstack([C, D])
    Dd = np.zeros_like(D)
    return LinearModel(Ad, Bd, Cd, Dd, dt=T, input_names=plant.input_names,
                       output_names=plant.output_names)
