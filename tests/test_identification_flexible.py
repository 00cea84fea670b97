"""The flexible-model fit (identification.flexible_fit) against the report's facts.

(T) Table I's PD is the largest meeting the 6 dB rule; (F) the Table 6.1 gains tuned on the
robot were stable; (J) the decentralised PD of Table J.1 was stable in every configuration;
(O) Table I's observer-corrector meets the rule. The Table I model (our first default) honours
only (T); the fitted one all four.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from scara_drake import build_closed_loop, simulate
from scara_drake.analysis.loops import CONFIGURATIONS, open_loop, scaled_gains
from scara_drake.gains import DECENTRALIZED_GAINS, FINAL_GAINS, REPORT_GAINS
from scara_drake.identification.flexible_fit import joint_loop, participation_for_limit
from scara_drake.systems.flexible import (
    FITTED_MODES,
    TABLE_I_MODES,
    fitted_flexible_model,
    table_i_flexible_model,
)
from scara_drake.trajectory import motion

JOINTS = ("shoulder", "elbow", "wrist")
EXT = CONFIGURATIONS["extended"]


def _pd_peak(joint, modes, scale):
    g = scaled_gains("pd", REPORT_GAINS["pd"], joint, scale)
    return joint_loop("pd", g, joint, EXT, modes)[1]


@pytest.mark.parametrize("joint", range(3))
def test_fitted_model_keeps_table_i_pd_at_the_6_db_limit(joint):
    modes = FITTED_MODES[JOINTS[joint]]
    assert _pd_peak(joint, modes, 1.0) == pytest.approx(6.0, abs=0.3)
    assert _pd_peak(joint, modes, 1.2) > 6.0                  # 20 % more gain breaks it
    assert _pd_peak(joint, (), 1.0) < 2.0                     # the rigid loop alone: no limit
    for q in CONFIGURATIONS.values():
        assert joint_loop("pd", FINAL_GAINS, joint, q, modes)[0]
        assert joint_loop("decentralized", DECENTRALIZED_GAINS, joint, q, modes)[0]
    assert joint_loop("observer_corrector", REPORT_GAINS["observer_corrector"], joint, EXT,
                      modes)[1] <= 6.0


def test_table_i_model_conflicts_with_the_robots_gains():
    # the Table I model's elbow mode (27 Hz) breaks the chapter-6 gains, its wrist mode (80 Hz)
    # the decentralised PD in the extended configuration
    assert not joint_loop("pd", FINAL_GAINS, 1, EXT, TABLE_I_MODES["elbow"])[0]
    assert not joint_loop("decentralized", DECENTRALIZED_GAINS, 2, EXT,
                          TABLE_I_MODES["wrist"])[0]
    # and this is forced by (T) for that mode shape: damping 0.03, participation -0.3 put
    # Table I's PD at the limit only with the mode at about 27 Hz
    c = participation_for_limit(1, 27.0, 0.03, other_modes=TABLE_I_MODES["elbow"][1:])
    assert c == pytest.approx(-0.30, abs=0.02)
    # a mode of that shape high enough for (F) is too weak to be Table I's limit
    c65 = participation_for_limit(1, 65.0, 0.03, other_modes=TABLE_I_MODES["elbow"][1:])
    assert c65 < -0.7


def test_mimo_loops_with_the_fitted_model_are_stable_everywhere():
    fitted, table_i = fitted_flexible_model(), table_i_flexible_model()
    for q in CONFIGURATIONS.values():
        assert open_loop(q, outer_loop="pd", gains=FINAL_GAINS, flexible=fitted
                         ).closed_loop_stable
        assert open_loop(q, outer_loop="decentralized", gains=DECENTRALIZED_GAINS,
                         flexible=fitted).closed_loop_stable
    assert not open_loop(EXT, outer_loop="pd", gains=FINAL_GAINS, flexible=table_i
                         ).closed_loop_stable
    # the modes act above the report's lowpass cut-offs (section 4.4: "a lowpass filter
    # before the first resonance": Table I's 25 / 7 / 10 Hz)
    for j, name in enumerate(JOINTS):
        assert FITTED_MODES[name][0].freq_hz > REPORT_GAINS["pd_lowpass"].lowpass_hz[j]
    ref = fitted.reference_inertia
    assert ref == table_i.reference_inertia and math.isfinite(ref["shoulder"])


def test_table_6_1_gains_run_motion_7_with_the_fitted_modes():
    m = motion(7)
    ok = simulate(build_closed_loop(outer_loop="pd", motion=m, gains=FINAL_GAINS,
                                    flexible=fitted_flexible_model(), fused=True))
    assert ok.status.completed
    err = np.array([ok.metrics()[j]["max_error_counts"] for j in JOINTS])
    assert np.all(err < 1000)               # a perfect model: hundreds of counts, no growth
    bad = simulate(build_closed_loop(outer_loop="pd", motion=m, gains=FINAL_GAINS,
                                     flexible=table_i_flexible_model(), fused=True))
    assert not bad.status.completed          # the Table I model's elbow mode diverges
