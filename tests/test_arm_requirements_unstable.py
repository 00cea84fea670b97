"""An arm's requirements name whose loop is unstable (as the SCARA's,
tests/test_requirements_unstable.py): each unstable configuration with the joints whose own
loop (the other joints held at rest) is unstable there, or the coupling when every own loop
is stable. Checked against python-control on loops built here: the ZOH double integrator in
closed form, T^2 (z + 1) / (2 (z - 1)^2), and the joint's diagonal (K_jj, (M^-1 M_hat)_jj)
discretised by control.c2d, under the PD C(z) = kp + kd (1 - 1/z) / T."""

from __future__ import annotations

import math

import control
import numpy as np
import pytest
from cli_capture import cli_json
from test_arm_cli import TWO_LINK

from scara_drake import cli
from scara_drake.analysis.arm_loops import (
    ArmRequirementReport,
    arm_check_requirements,
    arm_open_loop,
    decoupled_state_space,
)
from scara_drake.analysis.decoupling import worst_case_decoupling
from scara_drake.analysis.loops import RequirementReport
from scara_drake.arm import load_arm
from scara_drake.systems.arm_blocks import ArmGains

T = 1e-3
ARM = load_arm(TWO_LINK)
#: 20 % error at [0, 150] deg: its worst corner's M^-1 M_hat has eigenvalues 0.81 and 1.31,
#: diagonal 0.85 and 1.27 (measured)
COUPLED_Q = np.radians([0.0, 150.0])


def _pd(g: ArmGains, j: int) -> control.TransferFunction:
    return control.tf([g.kp[j] + g.kd[j] / T, -g.kd[j] / T], [1.0, 0.0], T)


def _stable(loop) -> bool:
    return bool(np.max(np.abs(control.feedback(loop, 1).poles())) < 1.0)


def _double_integrator() -> control.TransferFunction:
    return control.tf([T * T / 2, T * T / 2], [1.0, -2.0, 1.0], T)


def _diagonal_loop(model, q, g: ArmGains, j: int) -> control.TransferFunction:
    """Joint j alone: qdd_j = K_jj q_j + (M^-1 M_hat)_jj u_j, ZOH by python-control."""
    ss = decoupled_state_space(ARM, model, q)
    n = ARM.num_joints
    A = np.array([[0.0, 1.0], [ss.A[n + j, j], 0.0]])
    B = np.array([[0.0], [ss.B[n + j, j]]])
    P = control.c2d(control.ss(A, B, [[1.0, 0.0]], [[0.0]]), T, "zoh")
    return _pd(g, j) * control.tf(P)


def _mimo_stable(model, q, g: ArmGains) -> bool:
    ss = decoupled_state_space(ARM, model, q)
    P = control.c2d(control.ss(ss.A, ss.B, ss.C, ss.D), T, "zoh")
    C = control.append(*[control.ss(_pd(g, j)) for j in range(ARM.num_joints)])
    return bool(np.max(np.abs(control.feedback(P * C, np.eye(ARM.num_joints)).poles())) < 1.0)


def test_a_stable_arm_has_no_unstable_configuration():
    rep = arm_check_requirements(ARM, {"a": np.radians([20.0, 30.0]),
                                       "b": np.radians([0.0, 90.0])})
    assert rep.stable_everywhere and rep.unstable_configurations == {}
    assert rep.summary().endswith("stable in every configuration: yes")
    assert all("own_loop_stable" not in d for d in rep.details.values())


@pytest.mark.parametrize("wd", [(150.0, 60.0), (60.0, 150.0), (150.0, 150.0)])
def test_a_joint_past_its_gain_margin_is_named(wd):
    """Perfect model: each joint's own loop is the PD on the ZOH double integrator, which
    python-control finds unstable at 150 Hz and stable at 60 Hz (1 kHz servo)."""
    g = ArmGains(wd, (1.0, 1.0))
    want = tuple(n for j, n in enumerate(ARM.joint_names)
                 if not _stable(_pd(g, j) * _double_integrator()))
    assert want == tuple(n for n, w in zip(ARM.joint_names, wd, strict=True) if w > 100)
    rep = arm_check_requirements(ARM, {"zero": np.zeros(2)}, gains=g, error=0.0)
    assert not rep.stable_everywhere and rep.min_bandwidth_hz == (0.0, 0.0)
    assert rep.unstable_configurations == {"zero": want}
    assert rep.details["zero"]["own_loop_stable"] == [n not in want for n in ARM.joint_names]
    la = arm_open_loop(ARM, np.zeros(2), gains=g)
    for j, jl in enumerate(la.joints):      # perfect model: the own loop is L's column
        np.testing.assert_allclose(jl.model().frf(la.freqs_hz)[:, 0, 0], la.L[:, j],
                                   rtol=1e-9)
    assert rep.summary().endswith(
        f"stable in every configuration: NO (zero: the {' and '.join(want)}'s own loop "
        "unstable)")


def test_with_a_model_error_the_own_loop_is_the_joints_diagonal():
    """7 % worst corners at two configurations, shoulder 150 Hz, elbow 60 Hz: the own-loop
    verdicts are python-control's on each joint's diagonal plant; the MIMO verdict its
    closed loop of the whole plant."""
    g = ArmGains((150.0, 60.0), (1.0, 1.0))
    cfgs = {"a": np.radians([20.0, 30.0]), "b": np.radians([0.0, 90.0])}
    rep = arm_check_requirements(ARM, cfgs, gains=g)
    for name, q in cfgs.items():
        model = ARM.perturbed(0.07, worst_case_decoupling(0.07, q, params=ARM).signs)
        assert not _mimo_stable(model, q, g)
        own = [_stable(_diagonal_loop(model, q, g, j)) for j in range(2)]
        assert rep.details[name]["own_loop_stable"] == own == [False, True]
        assert rep.unstable_configurations[name] == ("shoulder",)


def test_an_arm_unstable_through_the_coupling_blames_no_joint():
    """20 % worst corner at [0, 150] deg, both joints' PD at 92.5 Hz: the ZOH double
    integrator's PD stays stable up to a loop gain k_max between the elbow's diagonal gain
    (M^-1 M_hat)_22 = 1.27 and the matrix's larger eigenvalue 1.31, so each joint alone is
    stable and the two together are not (the decoupler's error mixes the joints)."""
    err, wd = 0.2, 92.5
    wc = worst_case_decoupling(err, COUPLED_Q, params=ARM)
    model = ARM.perturbed(err, wc.signs)
    g = ArmGains((wd, wd), (1.0, 1.0))
    ss = decoupled_state_space(ARM, model, COUPLED_Q)
    Bu = ss.B[2:]
    lo, hi = 1.0, 2.0                       # k_max of k C P0 by bisection on control's poles
    for _ in range(40):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if _stable(mid * _pd(g, 0) * _double_integrator()) else (lo, mid)
    assert max(Bu[0, 0], Bu[1, 1]) < lo < max(np.linalg.eigvals(Bu).real)
    assert not _mimo_stable(model, COUPLED_Q, g)
    assert all(_stable(_diagonal_loop(model, COUPLED_Q, g, j)) for j in range(2))
    rep = arm_check_requirements(ARM, {"c": COUPLED_Q}, gains=g, error=err)
    assert rep.unstable_configurations == {"c": ()}
    assert rep.details["c"]["own_loop_stable"] == [True, True]
    assert rep.summary().endswith(
        "stable in every configuration: NO (c: every joint's own loop stable, unstable "
        "through the coupling)")
    # 95 Hz: the elbow's own loop is past k_max too
    rep = arm_check_requirements(ARM, {"c": COUPLED_Q}, gains=ArmGains((95.0,) * 2, (1.0,) * 2),
                                 error=err)
    assert rep.unstable_configurations == {"c": ("elbow",)}


def test_the_summary_is_the_scaras_wording():
    kw = dict(decoupled=True, worst_decoupling_margin_db=8.0,
              worst_decoupling_configuration="a", bandwidth_ok=False,
              stable_everywhere=False, unstable_configurations={"a": (), "b": ("wrist",)})
    arm = ArmRequirementReport(joint_names=("j1",), error=0.07, min_bandwidth_limit_hz=10.0,
                               min_bandwidth_hz=(0.0,), worst_bandwidth_configuration=("a",),
                               **kw)
    scara = RequirementReport(min_bandwidth_hz=(0.0, 0.0, 0.0),
                              worst_bandwidth_configuration=("a", "a", "a"), **kw)
    tail = ("stable in every configuration: NO (a: every joint's own loop stable, unstable "
            "through the coupling; b: the wrist's own loop unstable)")
    assert arm.summary().endswith(tail) and scara.summary().endswith(tail)


def test_requirements_arm_json_and_text_name_the_unstable_joint(capsys):
    out = cli_json(capsys, "requirements", "--arm", TWO_LINK, "--wd-hz", "150,60", code=1)
    assert out["stable_everywhere"] is False
    assert out["unstable_configurations"] == {"[0,0]": ["shoulder"]}
    assert out["summary"].endswith("([0,0]: the shoulder's own loop unstable)")
    assert cli.main(["requirements", "--arm", TWO_LINK, "--wd-hz", "150,60"]) == 1
    assert capsys.readouterr().out.splitlines()[1] == out["summary"]
    ok = cli_json(capsys, "requirements", "--arm", TWO_LINK)
    assert ok["unstable_configurations"] == {}


def test_an_own_loop_needs_its_analysis():
    from scara_drake.analysis.arm_loops import ArmJointLoop
    jl = arm_open_loop(ARM, np.zeros(2)).joints[0]
    with pytest.raises(ValueError, match="take it from arm_open_loop"):
        ArmJointLoop(jl.joint, jl.margins).model()
    assert math.isfinite(jl.margins.gain_margin_db) and jl.own_loop_stable()


def test_an_open_loop_with_its_own_loops_still_pickles():
    """arm_open_loop's joints carry their own loops, built when first asked; a closure there
    made the result unpicklable ("Can't pickle local object 'arm_open_loop.<locals>...'"),
    which it was before (a process pool's result). Pickled unbuilt or built, the copy's
    own loops are the original's."""
    import pickle

    g = ArmGains((150.0, 60.0), (1.0, 1.0))
    q = np.radians([20.0, 30.0])
    model = ARM.perturbed(0.07, worst_case_decoupling(0.07, q, params=ARM).signs)
    la = arm_open_loop(ARM, q, model=model, gains=g)
    copy = pickle.loads(pickle.dumps(la))                      # before any own loop is built
    assert [jl.own_loop_stable() for jl in copy.joints] == \
        [jl.own_loop_stable() for jl in la.joints] == [False, True]
    for a, b in zip(la.joints, pickle.loads(pickle.dumps(la)).joints, strict=True):
        np.testing.assert_array_equal(a.model().frf(la.freqs_hz), b.model().frf(la.freqs_hz))
    np.testing.assert_array_equal(copy.L, la.L)
