"""Issue 25, the numerical and API parts: diverging loops give a status, not a crash;
Drake's assertions never reach the caller; limits and errors that name the right option.

Each test reproduces what the issue saw and states what the user needs instead.
"""


import numpy as np
import pytest

from scara_drake import build_closed_loop, simulate
from scara_drake.gains import OuterLoopGains

JOINTS = ("shoulder", "elbow", "wrist")
#: wd = 1 MHz on a 1 kHz servo: the discrete loop's poles are far outside the unit circle;
#: the state grows by orders of magnitude per sample and overflows the float range within a
#: few samples -- in the Python systems' plain-float arithmetic (``x**2`` raises
#: OverflowError) before Drake's plant sees a non-finite value.
HUGE = OuterLoopGains(wd_hz=(1e6, 1e6, 1e6))


# ------------------------------------------------------- 1. diverging loops: a status
LAWS = [("computed_torque", "drake"), ("computed_torque", "bps"), ("passivity", None),
        ("adaptive_passivity", None), ("adaptive_computed_torque", None),
        ("motor_dynamics", None)]


def _diverging(law: str, backend: str | None, **kw):
    opts = dict(outer_loop="pd", motion=1, gains=HUGE, dac=False, error_bound_rad=1e300,
                inner_loop=law, **kw)
    if backend is not None:
        opts["decoupler_backend"] = backend
    if law == "motor_dynamics":
        opts["actuators"] = "dc_motor"
    return build_closed_loop(**opts)


def _assert_diverged(r, cl):
    st = r.status
    assert not st.completed and st.reason == "diverged", str(st)
    assert st.joint in JOINTS and st.joint in st.message
    assert st.time is not None and f"{st.time:.4f}" in st.message
    # within a few servo periods of the last finite sample of the record
    assert r.t.size > 0 and np.all(np.isfinite(r.q_true))
    assert r.t[-1] <= st.time + 1e-12 < r.t[-1] + 3 * cl.period


@pytest.mark.parametrize(("law", "backend"), LAWS)
def test_every_law_and_backend_returns_diverged(law, backend):
    """Used to raise OverflowError from dynamics.py (bps decoupler, passivity, adaptive and
    motor laws); Drake's own decoupler already gave "diverged"."""
    cl = _diverging(law, backend)
    _assert_diverged(simulate(cl, duration=0.3), cl)


def test_bps_decoupler_with_a_nonsense_model_diverges():
    cl = build_closed_loop(outer_loop="pd", motion=1, decoupler_backend="bps", dac=False,
                           error_bound_rad=1e300)
    r = simulate(cl, duration=0.3, decoupler_bps=[-1.0] * 6)
    _assert_diverged(r, cl)


def test_a_python_bug_is_not_reported_as_divergence():
    """Only arithmetic out of range is divergence: other errors still reach the caller."""
    from scara_drake.simulation import _drake_failure

    assert _drake_failure(OverflowError("x")) is not None
    assert _drake_failure(ValueError("math domain error")) is not None
    assert _drake_failure(ValueError("something else")) is None
    assert _drake_failure(ZeroDivisionError("x")) is None
    assert _drake_failure(SystemExit(2)) is None
