"""check_requirements names whose loop is unstable: each unstable configuration with the
joints whose own loop (the others open) is unstable there, or the coupling when every own
loop is stable. Every joint's bandwidth stays 0 Hz there (an unstable loop has none)."""

from __future__ import annotations

import numpy as np
import pytest

from scara_drake.analysis import check_requirements
from scara_drake.analysis.decoupling import worst_case_decoupling
from scara_drake.analysis.loops import CONFIGURATIONS, RequirementReport, open_loop
from scara_drake.gains import OuterLoopGains
from scara_drake.parameters import REVOLUTE_JOINTS, ScaraParameters


def _own_stable_by_control(jl) -> bool:
    """python-control's closed-loop poles of the joint's minimal transfer function."""
    import control

    return bool(np.max(np.abs(control.feedback(jl.to_control(), 1).poles())) < 1.0)


def test_an_unstable_design_names_the_joints_whose_own_loop_is_unstable():
    """A 60 Hz shoulder PD (Table I's is 3.2 Hz) and a 6 Hz elbow on the flexible plant:
    the MIMO loop is unstable in all four configurations, through the shoulder's and the
    elbow's own loops (their flexible modes); the wrist's 5 Hz loop is stable."""
    gains = OuterLoopGains(wd_hz=(60.0, 6.0, 5.0))
    rep = check_requirements("pd", gains)
    assert not rep.stable_everywhere and not rep.passed
    assert rep.min_bandwidth_hz == (0.0, 0.0, 0.0)
    assert set(rep.unstable_configurations) == set(CONFIGURATIONS)
    for name, joints in rep.unstable_configurations.items():
        own = rep.details[name]["own_loop_stable"]
        # the same verdict from python-control on the joint's own transfer function, at the
        # configuration's worst-case model (the one the report analysed)
        p = ScaraParameters.nominal()
        wc = worst_case_decoupling(0.07, CONFIGURATIONS[name], freq_hz=10.0, params=p,
                                   check_interior=False, executor="serial")
        la = open_loop(CONFIGURATIONS[name], outer_loop="pd", gains=gains, plant_params=p,
                       model_params=p.perturbed(0.07, wc.signs))
        assert own == [_own_stable_by_control(jl) for jl in la.joints]
        assert joints == tuple(n for n, ok in zip(REVOLUTE_JOINTS, own, strict=True)
                               if not ok)
    assert rep.unstable_configurations["extended"] == ("shoulder", "elbow")
    assert "extended: the shoulder and elbow's own loop unstable" in rep.summary()


def test_a_stable_design_has_no_unstable_configuration():
    rep = check_requirements("observer_corrector")
    assert rep.stable_everywhere and rep.unstable_configurations == {}
    assert rep.summary().endswith("stable in every configuration: yes")
    assert all("own_loop_stable" not in d for d in rep.details.values())


def test_the_summary_blames_the_coupling_when_every_own_loop_is_stable():
    rep = RequirementReport(
        decoupled=True, worst_decoupling_margin_db=8.0, worst_decoupling_configuration="a",
        bandwidth_ok=False, min_bandwidth_hz=(0.0, 0.0, 0.0),
        worst_bandwidth_configuration=("a", "a", "a"), stable_everywhere=False,
        unstable_configurations={"a": (), "b": ("wrist",)})
    assert rep.summary().endswith(
        "stable in every configuration: NO (a: every joint's own loop stable, unstable "
        "through the coupling; b: the wrist's own loop unstable)")


@pytest.mark.parametrize("wd", [(3.2, 1.3, 4.0), (60.0, 6.0, 5.0)])
def test_own_loop_stability_is_python_controls(wd):
    la = open_loop(CONFIGURATIONS["folded"], outer_loop="pd", gains=OuterLoopGains(wd_hz=wd))
    assert [jl.own_loop_stable() for jl in la.joints] == \
        [_own_stable_by_control(jl) for jl in la.joints]


def _impulse_decays(jl, n: int = 4000) -> bool:
    """The joint's closed loop e = r - y around its NON-minimal open loop (every state of
    the MIMO loop, the other joints' integrators on the unit circle included, never
    excited from u_j), driven by an impulse: True if the output dies out, False if it
    grows. No minimal realisation, no pole computation."""
    m = jl.model()
    A, B, C, D = (np.asarray(v, dtype=float) for v in (m.A, m.B, m.C, m.D))
    x, ys = np.zeros(A.shape[0]), []
    for k in range(n):
        r = 1.0 if k == 0 else 0.0
        e = (r - C[0] @ x) / (1.0 + D[0, 0])
        ys.append(abs(C[0] @ x + D[0, 0] * e))
        x = A @ x + B[:, 0] * e
    ys = np.asarray(ys)
    early, late = np.max(ys[: n // 4]), np.max(ys[-n // 4:])
    assert late < 1e-3 * early or late > 10.0 * early, "neither decays nor grows"
    return bool(late < 1e-3 * early)


@pytest.mark.parametrize(("outer_loop", "gains"), [
    ("pd", OuterLoopGains(wd_hz=(60.0, 6.0, 5.0))),
    ("pd", None),
    ("observer_corrector", None),
    ("pd_lowpass", None),
])
def test_own_loop_stability_is_the_impulse_response_of_the_non_minimal_loop(outer_loop,
                                                                           gains):
    la = open_loop(CONFIGURATIONS["extended"], outer_loop=outer_loop, gains=gains)
    assert [jl.own_loop_stable() for jl in la.joints] == \
        [_impulse_decays(jl) for jl in la.joints]
