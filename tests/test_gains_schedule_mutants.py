"""Survivor tests of the gains' stability check and the run's chunk schedule (docs/mutation.md).

Created empty before the first mutation run of ``outer_loops`` (``_loop_radius``,
``_gains_loop_radii``, ``_filters_text``, ``check_gains_stable``), ``simulation``
(``advance_times``, ``_drake_failure``, ``_arm_diverged``) and ``systems/arm_outer_loops``
(``_joint_model``, ``check_gains_stable``), so that its tests re-open only the survivors.
"""

from __future__ import annotations

import pytest
from test_gains_stability import TC, T, _hand_radius

from scara_drake import build_closed_loop
from scara_drake.gains import OuterLoopGains
from scara_drake.outer_loops import _gains_loop_radii


# ------------------------------------------------------------ outer_loops: the gains' check
def test_an_integrator_on_some_joints_only_is_checked_on_those():
    """Table 6.1's integrator is one block of three channels: a joint with ki = 0 beside
    another's ki > 0 keeps an accumulator that nothing reads (a mode at exactly z = 1 the
    command never shows). It is no pole of the loop: the standstill radius is the largest
    of the joints' hand-derived loops, the PD alone where ki = 0 (the check refused such
    gains as 'the outer loop's own dynamics ... |z| = 1')."""
    g = OuterLoopGains(wd_hz=(20.0, 12.0, 30.0), ki=(3e3, 0.0, 1e4))
    kp, kd = g.kp, g.kd
    hand = [_hand_radius(kp[0], kd[0], 3e3), _hand_radius(kp[1], kd[1]),
            _hand_radius(kp[2], kd[2], 1e4)]
    (r_move, j_move), (r_still, j_still) = _gains_loop_radii("pd", g, T, TC)
    assert r_still == pytest.approx(max(hand), rel=1e-9)
    assert j_still == int(max(range(3), key=hand.__getitem__))
    assert r_move == pytest.approx(max(_hand_radius(kp[j], kd[j]) for j in range(3)), rel=1e-9)
    build_closed_loop(outer_loop="pd", motion=1, gains=g)
    # and an unstable integrator beside switched-off ones is still refused, by its joint
    bad = g.replace(ki=(0.0, 0.0, 3e7))
    assert _hand_radius(kp[2], kd[2], 3e7) > 1.0
    with pytest.raises(ValueError, match=r"the wrist's loop .* at standstill, with the static "
                       r"integrator ki = \(0\.0, 0\.0, 30000000\.0\)"):
        build_closed_loop(outer_loop="pd", motion=1, gains=bad)
