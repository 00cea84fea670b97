"""The library's PD (eq. 5.2: backward-difference velocity) rebuilt from its blocks as a
user's wiring function (build_closed_loop's ``outer_loop`` callable), shared by the tests
of the loop analysis and the tuner of a wiring function."""

from __future__ import annotations

from scara_drake.outer_loops import OuterLoopPorts
from scara_drake.systems.pd import make_pd
from scara_drake.systems.velocity import make_differentiator


def pd_blocks(builder, gains, period, q_meas, q_ref, qd_ref, qdd_ref):
    """The differentiator and the PD wired to the loop's signals: (u, qd) output ports."""
    diff = builder.AddSystem(make_differentiator(period))
    builder.Connect(q_meas, diff.GetInputPort("q"))
    pd = builder.AddSystem(make_pd(gains, period))
    for name, src in (("q_ref", q_ref), ("qd_ref", qd_ref), ("qdd_ref", qdd_ref),
                      ("q", q_meas)):
        builder.Connect(src, pd.GetInputPort(name))
    builder.Connect(diff.GetOutputPort("qd"), pd.GetInputPort("qd"))
    return pd.GetOutputPort("u"), diff.GetOutputPort("qd")


def my_pd(builder, *, gains, period, q_meas, q_ref, qd_ref, qdd_ref):
    """The library's PD (eq. 5.2: backward-difference velocity) rebuilt from its blocks."""
    u, qd = pd_blocks(builder, gains, period, q_meas, q_ref, qd_ref, qdd_ref)
    return OuterLoopPorts(command=u, q_fb=q_meas, qd_fb=qd, signals={"qd_raw": qd})
