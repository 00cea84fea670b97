"""open_loop and check_requirements of a user's own wiring function (the ``outer_loop``
callable of build_closed_loop): the same LoopAnalysis / RequirementReport as the named
structures, every keyword honoured, checked against the library's own PD and against an
independent python-control computation of L = C P on the rigid 1/s^2 + ZOH + delay."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from pydrake.systems.framework import LeafSystem
from pydrake.systems.primitives import Adder, LinearSystem, MatrixGain
from wiring_helpers import my_pd, pd_blocks

import scara_drake as sd
from scara_drake.analysis import (
    CONFIGURATIONS,
    LoopAnalysis,
    RequirementReport,
    check_requirements,
    open_loop,
)
from scara_drake.analysis.wiring import wiring_controller
from scara_drake.outer_loops import OuterLoopPorts

GAINS = sd.REPORT_GAINS["pd"]                  # Table I.1: wd 3.2 / 1.3 / 4.0 Hz, zeta 1
KI = 50.0                                       # the PID's integral gain [1/s^3]
EXTENDED = CONFIGURATIONS["extended"]
TWO_LINK = str(Path(sd.__file__).resolve().parents[1] / "sdf" / "two_link.sdf")


def my_pid(builder, *, gains, period, q_meas, q_ref, qd_ref, qdd_ref):
    """my_pd plus a backward-Euler integrator of the position error of its own:
    y = KI (x[n-1] + T e[n]), i.e. KI T z / (z - 1) e."""
    u, qd = pd_blocks(builder, gains, period, q_meas, q_ref, qd_ref, qdd_ref)
    eye = np.eye(3)
    err, neg = builder.AddSystem(Adder(2, 3)), builder.AddSystem(MatrixGain(-eye))
    builder.Connect(q_meas, neg.get_input_port(0))
    builder.Connect(q_ref, err.get_input_port(0))
    builder.Connect(neg.get_output_port(0), err.get_input_port(1))
    integ = builder.AddSystem(LinearSystem(eye, period * eye, KI * eye, KI * period * eye,
                                           period))
    builder.Connect(err.get_output_port(0), integ.get_input_port(0))
    total = builder.AddSystem(Adder(2, 3))
    builder.Connect(u, total.get_input_port(0))
    builder.Connect(integ.get_output_port(0), total.get_input_port(1))
    return OuterLoopPorts(command=total.get_output_port(0), q_fb=q_meas, qd_fb=qd,
                          signals={})


# -- (a) the library's PD through a wiring function is the named "pd" ----------------------
def _worst_model():
    return sd.ScaraParameters.nominal().perturbed(0.07, [1, -1, 1, -1, 1, -1, 1, -1, 1])


@pytest.mark.parametrize("kw", [
    {},
    {"model_params": "worst"},
    {"flexible": False, "sample_rate_hz": 500.0, "delay_s": 5e-4},
    {"freqs_hz": np.geomspace(0.5, 400.0, 300)},
], ids=["default", "model_params", "rigid_500Hz_delay", "freqs_hz"])
def test_the_librarys_pd_as_a_wiring_function_is_the_named_pd(kw):
    kw = dict(kw, model_params=_worst_model()) if kw.get("model_params") == "worst" else kw
    mine = open_loop(EXTENDED, outer_loop=my_pd, gains=GAINS, **kw)
    named = open_loop(EXTENDED, outer_loop="pd", gains=GAINS, **kw)
    assert isinstance(mine, LoopAnalysis) and mine.outer_loop == "my_pd"
    assert mine.closed_loop_stable and named.closed_loop_stable
    np.testing.assert_array_equal(mine.freqs_hz, named.freqs_hz)
    np.testing.assert_allclose(mine.L, named.L, rtol=1e-9, atol=1e-12)
    for a, b in zip(mine.joints, named.joints, strict=True):
        da, db = a.as_dict(), b.as_dict()
        assert da.keys() == db.keys()
        for k, v in db.items():
            if isinstance(v, float) and math.isfinite(v):
                assert da[k] == pytest.approx(v, rel=1e-9, abs=1e-9), (a.joint, k)
            elif isinstance(v, list | tuple):
                np.testing.assert_allclose(da[k], v, rtol=1e-9, atol=1e-9)
            else:
                assert da[k] == v, (a.joint, k)
        assert a.own_loop_stable() and b.own_loop_stable()


def test_the_wiring_is_given_the_analysis_period():
    seen = []

    def spy(builder, **kw):
        seen.append(kw["period"])
        return my_pd(builder, **kw)

    open_loop(EXTENDED, outer_loop=spy, gains=GAINS, sample_rate_hz=2000.0,
              freqs_hz=[1.0, 10.0, 100.0])
    assert seen == [5e-4]


# -- (b) a PID against python-control on the rigid 1/s^2 behind ZOH + delay --------------
def _rigid_sampled_plant(T: float, tau: float):
    """1/s^2 behind a ZOH and an input delay tau < T, by hand: x = [q, qd, u[n-1]],
    x[n+1] = [[1, T], [0, 1]] x + Phi(T - tau) u[n] + (Phi(T) - Phi(T - tau)) u[n-1],
    Phi(t) = [t^2 / 2, t] (the integral of e^{As} B over [0, t])."""
    import control

    def phi(t):
        return np.array([t * t / 2, t])

    b0, b1 = phi(T - tau), phi(T) - phi(T - tau)
    A = np.array([[1.0, T, b1[0]], [0.0, 1.0, b1[1]], [0.0, 0.0, 0.0]])
    B = np.array([[b0[0]], [b0[1]], [1.0]])
    return control.ss(A, B, [[1.0, 0.0, 0.0]], [[0.0]], dt=T)


@pytest.mark.parametrize("rate, tau", [(1000.0, sd.constants.COMPUTATION_DELAY_S),
                                       (500.0, 0.6e-3)])
def test_a_pid_against_python_control(rate, tau):
    import control

    T = 1.0 / rate
    la = open_loop(EXTENDED, outer_loop=my_pid, gains=GAINS, flexible=False,
                   sample_rate_hz=rate, delay_s=tau)
    assert la.closed_loop_stable
    z = control.tf([1.0, 0.0], [1.0], dt=T)
    P = _rigid_sampled_plant(T, tau)
    for j, jl in enumerate(la.joints):
        kp, kd = GAINS.kp[j], GAINS.kd[j]
        # -C: the PID of the error e = -q, kd on the backward difference (1 - 1/z) / T
        Cneg = kp + kd * (z - 1) / (z * T) + KI * T * z / (z - 1)
        L = P * control.ss(Cneg)
        # method "frd": python-control's "poly" method finds spurious crossings on this
        # loop (68 deg off at 1 kHz; its tf route falls back to "frd" with a warning)
        gm, pm, sm, wpc, wgc, wms = control.stability_margins(L, method="frd")
        m = jl.margins
        assert m.phase_margin_deg == pytest.approx(pm, abs=1e-5), jl.joint
        assert m.crossover_hz == pytest.approx(wgc / (2 * math.pi), rel=1e-7), jl.joint
        assert m.sensitivity_peak_db == pytest.approx(-20 * math.log10(sm), abs=1e-6), \
            jl.joint
        # and the FRF itself on the analysis grid, python-control's and by hand
        zs = np.exp(2j * math.pi * la.freqs_hz * T)
        Ld = np.diagonal(la.L, axis1=1, axis2=2)[:, j]
        np.testing.assert_allclose(Ld, np.squeeze(L(zs)), rtol=1e-9)
        Pz = np.array([np.linalg.solve(x * np.eye(3) - P.A, P.B)[0, 0] for x in zs])
        Cz = kp + kd * (1 - 1 / zs) / T + KI * T * zs / (zs - 1)
        np.testing.assert_allclose(Ld, Pz * Cz, rtol=1e-11)
        # closed-loop poles: the roots of 1 + L
        poles = control.feedback(L, 1).poles()
        assert jl.own_loop_stable() == bool(np.all(np.abs(poles) < 1.0))


# -- (c) an unstable custom loop is reported unstable ------------------------------------
FAST_ELBOW = GAINS.replace(wd_hz=(3.2, 150.0, 4.0))     # 150 Hz on a 1 kHz servo: unstable


def test_an_unstable_custom_loop_is_reported_unstable():
    la = open_loop(CONFIGURATIONS["folded"], outer_loop=my_pd, gains=FAST_ELBOW)
    named = open_loop(CONFIGURATIONS["folded"], outer_loop="pd", gains=FAST_ELBOW)
    assert not la.closed_loop_stable and not named.closed_loop_stable
    assert [jl.own_loop_stable() for jl in la.joints] == [True, False, True]
    rep = check_requirements(my_pd, FAST_ELBOW,
                             configurations={"folded": CONFIGURATIONS["folded"]})
    assert isinstance(rep, RequirementReport)
    assert not rep.stable_everywhere and not rep.passed
    assert rep.unstable_configurations == {"folded": ("elbow",)}
    assert rep.min_bandwidth_hz == (0.0, 0.0, 0.0)


def test_check_requirements_of_a_wiring_function_is_the_named_structures():
    cfg = {"extended": EXTENDED}
    mine = check_requirements(my_pd, GAINS, configurations=cfg)
    named = check_requirements("pd", GAINS, configurations=cfg)
    assert mine.decoupled == named.decoupled
    assert mine.worst_decoupling_margin_db == named.worst_decoupling_margin_db
    np.testing.assert_allclose(mine.min_bandwidth_hz, named.min_bandwidth_hz, rtol=1e-9)
    assert mine.stable_everywhere and mine.unstable_configurations == {}


# -- (d) what cannot be honoured is a ValueError naming it -------------------------------
def returns_a_port(builder, *, gains, period, q_meas, q_ref, qd_ref, qdd_ref):
    return q_meas


def wrong_call(q):
    return q


def two_commands(builder, *, gains, period, q_meas, q_ref, qd_ref, qdd_ref):
    g = builder.AddSystem(MatrixGain(np.ones((2, 3))))
    builder.Connect(q_meas, g.get_input_port(0))
    return OuterLoopPorts(command=g.get_output_port(0), q_fb=None, qd_fb=None, signals={})


class _PythonGain(LeafSystem):
    """A plain Python block: no scalar conversion to AutoDiffXd."""

    def __init__(self):
        super().__init__()
        self.DeclareVectorInputPort("q", 3)
        self.DeclareVectorOutputPort("u", 3, lambda c, o: o.SetFromVector(
            -self.get_input_port(0).Eval(c)))


def python_block(builder, *, gains, period, q_meas, q_ref, qd_ref, qdd_ref):
    blk = builder.AddSystem(_PythonGain())
    builder.Connect(q_meas, blk.get_input_port(0))
    return OuterLoopPorts(command=blk.get_output_port(0), q_fb=q_meas, qd_fb=None, signals={})


def continuous_integrator(builder, *, gains, period, q_meas, q_ref, qd_ref, qdd_ref):
    eye = np.eye(3)
    blk = builder.AddSystem(LinearSystem(0 * eye, eye, -eye, 0 * eye))
    builder.Connect(q_meas, blk.get_input_port(0))
    return OuterLoopPorts(command=blk.get_output_port(0), q_fb=q_meas, qd_fb=None, signals={})


def slow_block(builder, *, gains, period, q_meas, q_ref, qd_ref, qdd_ref):
    eye = np.eye(3)
    blk = builder.AddSystem(LinearSystem(0 * eye, eye, -eye, 0 * eye, 2 * period))
    builder.Connect(q_meas, blk.get_input_port(0))
    return OuterLoopPorts(command=blk.get_output_port(0), q_fb=q_meas, qd_fb=None, signals={})


@pytest.mark.parametrize("wiring, match", [
    (returns_a_port, r"outer_loop 'returns_a_port' must return OuterLoopPorts .*got "
                     r"LeafOutputPort"),
    (wrong_call, r"outer_loop 'wrong_call' is not a wiring function: it is called as "
                 r"wrong_call\(builder, \*, gains, period, q_meas.*its signature is "
                 r"wrong_call\(q\)"),
    (two_commands, r"outer_loop 'two_commands': OuterLoopPorts.command must be an output "
                   r"port of 3 values .*of size 2"),
    (python_block, r"cannot linearise outer_loop 'python_block' \(.*_PythonGain.*does not "
                   r"support scalar conversion"),
    (continuous_integrator, r"outer_loop 'continuous_integrator' has continuous states \(3\)"),
    (slow_block, r"outer_loop 'slow_block': its discrete blocks update every \[0.002\] s; "
                 r".*servo period 0.001 s"),
])
def test_a_wiring_the_analysis_cannot_honour_is_named(wiring, match):
    with pytest.raises(ValueError, match=match):
        open_loop(EXTENDED, outer_loop=wiring, gains=GAINS)
    with pytest.raises(ValueError, match=match):
        check_requirements(wiring, GAINS, configurations={"extended": EXTENDED})


def test_the_named_structures_refusal_mentions_the_wiring_function():
    with pytest.raises(ValueError, match=r"outer_loop must be one of .* or a wiring function, "
                                         r"got 'pid'"):
        open_loop(EXTENDED, outer_loop="pid")


def test_a_wiring_function_on_an_arm_is_refused():
    from scara_drake.arm import load_arm

    arm = load_arm(TWO_LINK)
    with pytest.raises(ValueError, match=r"outer_loop 'my_pd': a wiring function's loop is "
                                         r"the SCARA's"):
        open_loop([0.0, 0.0], outer_loop=my_pd, plant_params=arm)
    with pytest.raises(ValueError, match=r"outer_loop 'my_pd': a wiring function's loop"):
        check_requirements(my_pd, plant_params=arm, configurations={"zero": [0, 0]})


def test_wiring_controller_is_the_pd_state_space():
    """q -> u of my_pd: -(kp + kd (1 - 1/z) / T) per joint, at any frequency."""
    T = 1e-3
    C = wiring_controller(my_pd, GAINS, T)
    f = np.array([0.3, 3.0, 30.0, 300.0])
    z = np.exp(2j * math.pi * f * T)
    Cf = C.frf(f)
    for j in range(3):
        want = -(GAINS.kp[j] + GAINS.kd[j] * (1 - 1 / z) / T)
        np.testing.assert_allclose(Cf[:, j, j], want, rtol=1e-12)
    off = Cf.copy()
    for j in range(3):
        off[:, j, j] = 0
    assert np.max(np.abs(off)) == 0.0
