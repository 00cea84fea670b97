"""check_flexible_model and fit_flexible_model (identification/flexible_fit.py, section 2.4)
on inputs other than their defaults: the check on a model other than the library's default,
on configurations other than the extended one, and with the 7 % worst-case decoupler of
App. G against the nominal one; the search on a robot with a payload, at its default slack
and participation limit.

The default flexible model of every loop is the fitted one, so a check that forgot to pass
its model on would still agree with the fitted model; here the model has first modes at
45 Hz (damping 0.05, participation -0.3) on all three joints, which moves the
observer-corrector's and the PD + lowpass's peaks by 0.1-0.3 dB from the fitted model's.
With a model error of 0, the per-joint sensitivity peaks of the observer-corrector and
PD + lowpass loops behind the decoupler agree with those of the SISO loops of
:func:`joint_loop` (measured: 0.002 dB; the chapter-6 PD's on the fitted model 0.031 dB).
"""

from __future__ import annotations

import numpy as np
import pytest
from test_identification_flexible_fit_search import _siso_peaks as _siso
from test_identification_flexible_fit_search import (  # noqa: F401 (the fixture)
    dense_joint_loop,
    extended_check,
)

from scara_drake import ScaraParameters
from scara_drake.analysis.loops import CONFIGURATIONS, open_loop, scaled_gains
from scara_drake.gains import DECENTRALIZED_GAINS, FINAL_GAINS, REPORT_GAINS
from scara_drake.identification.flexible_fit import (
    check_flexible_model,
    fit_flexible_model,
    joint_loop,
)
from scara_drake.parameters import REVOLUTE_JOINTS
from scara_drake.systems.flexible import (
    FITTED_MODES,
    TABLE_I_MODES,
    FlexibleMode,
    FlexibleModel,
    fitted_flexible_model,
)

EXT = CONFIGURATIONS["extended"]
LOW_MODES = {n: (FlexibleMode(45.0, 0.05, -0.3), FITTED_MODES[n][1]) for n in REVOLUTE_JOINTS}


def _low_model() -> FlexibleModel:
    return FlexibleModel(modes=LOW_MODES,
                         reference_inertia=fitted_flexible_model().reference_inertia)


def test_the_check_analyses_the_model_it_is_given():
    check = check_flexible_model(_low_model(), model_error=0.0,
                                 configurations={"extended": EXT})
    oc = _siso("observer_corrector", REPORT_GAINS["observer_corrector"], EXT, LOW_MODES)
    lp = _siso("pd_lowpass", REPORT_GAINS["pd_lowpass"], EXT, LOW_MODES)
    np.testing.assert_allclose(check.observer_corrector_peak_db, oc, atol=0.01)
    np.testing.assert_allclose(check.pd_lowpass_peak_db, lp, atol=0.01)
    # ... which the fitted model's loops would not give
    fitted_oc = _siso("observer_corrector", REPORT_GAINS["observer_corrector"], EXT,
                      FITTED_MODES)
    fitted_lp = _siso("pd_lowpass", REPORT_GAINS["pd_lowpass"], EXT, FITTED_MODES)
    assert np.max(np.abs(oc - fitted_oc)) > 0.1 and np.max(np.abs(lp - fitted_lp)) > 0.2
    # (T): the tuned PD is the largest meeting 6 dB on this model's MIMO loop (on the
    # fitted model the tuned wd is 3.20 / 1.28 / 4.04 Hz; here 3.51 / 3.13 / 3.50 Hz).
    # The MIMO loop is not the SISO one here: a mode is driven by the joint's torque
    # M(q) u, so the other joints' commands reach it through M's off-diagonal terms,
    # and the elbow's loop goes unstable 10 % above its tuned wd, where its SISO loop
    # is stable with a 5.9 dB peak.
    model = _low_model()
    rep = REPORT_GAINS["pd"].wd_hz
    assert abs(check.tuned_pd_wd_hz[1] / 1.28 - 1) > 0.5
    for j in range(3):
        w = check.tuned_pd_wd_hz[j]
        at = open_loop(EXT, outer_loop="pd", flexible=model,
                       gains=scaled_gains("pd", REPORT_GAINS["pd"], j, w / rep[j]))
        up = open_loop(EXT, outer_loop="pd", flexible=model,
                       gains=scaled_gains("pd", REPORT_GAINS["pd"], j, 1.1 * w / rep[j]))
        assert at.closed_loop_stable and at.joints[j].sensitivity_peak_db <= 6.0 + 1e-9
        assert not up.closed_loop_stable or up.joints[j].sensitivity_peak_db > 6.0

def test_the_tuner_sees_only_the_configurations_given():
    # folded: a mode's participation scales with M_jj(0) / M_jj(pi) < 1 for the shoulder
    # and the elbow (the wrist's M_33 does not change), so their PD may be faster there
    fold = check_flexible_model(fitted_flexible_model(), model_error=0.0,
                                configurations={"folded": CONFIGURATIONS["folded"]})
    ext = extended_check(0.0)
    # extended, perfect decoupler: the fitted participations put Table I's PD at 6 dB
    np.testing.assert_allclose(ext.tuned_pd_wd_hz, REPORT_GAINS["pd"].wd_hz, rtol=0.03)
    assert fold.tuned_pd_wd_hz[0] > 2.0 * ext.tuned_pd_wd_hz[0]
    assert fold.tuned_pd_wd_hz[1] > 1.1 * ext.tuned_pd_wd_hz[1]
    assert fold.tuned_pd_wd_hz[2] == pytest.approx(ext.tuned_pd_wd_hz[2], rel=1e-9)
    assert set(fold.final_stable) == {"folded"}


@pytest.mark.usefixtures("dense_joint_loop")
def test_the_worst_case_decoupler_lowers_the_tuned_pd_and_raises_the_peaks():
    nominal = extended_check(0.0)
    worst = extended_check()
    # App. G's 7 % lowers the shoulder's and the elbow's largest 6 dB PD (Table I.1-I.3's
    # "7 % worst case" column): measured 3.05 / 1.17 Hz against 3.19 / 1.27 Hz
    assert worst.tuned_pd_wd_hz[0] < 0.97 * nominal.tuned_pd_wd_hz[0]
    assert worst.tuned_pd_wd_hz[1] < 0.95 * nominal.tuned_pd_wd_hz[1]
    # the final-gain row takes the worst of the nominal and the worst-case decoupler: the
    # elbow's 9.40 dB against its nominal SISO 8.35 dB (the loop's peak, as open_loop's)
    pd = _siso("pd", FINAL_GAINS, EXT, FITTED_MODES)
    assert worst.final_peak_db[1] > pd[1] + 0.5
    np.testing.assert_allclose(nominal.final_peak_db, pd, atol=1e-3)
    # the PD + lowpass row is taken with the worst-case decoupler (elbow 13.2 against 11.5)
    lp = _siso("pd_lowpass", REPORT_GAINS["pd_lowpass"], EXT, FITTED_MODES)
    assert worst.pd_lowpass_peak_db[1] > lp[1] + 1.0
    np.testing.assert_allclose(nominal.pd_lowpass_peak_db, lp, atol=1e-3)


def test_the_default_configurations_are_the_four_of_table_i():
    check = check_flexible_model(fitted_flexible_model(), tune_iterations=1)
    for verdicts in (check.final_stable, check.final_worst_case_stable,
                     check.decentralized_stable):
        assert set(verdicts) == set(CONFIGURATIONS) and all(verdicts.values())
    assert len(CONFIGURATIONS) == 4


# ------------------------------------------------------------------ the search's inputs
PAYLOAD = ScaraParameters.nominal().with_payload(2.0, 0.05)


def test_the_search_judges_the_robot_it_is_given():
    """A 2 kg payload lowers App. J's decentralised elbow peak with a 75 Hz / 0.01 mode from
    6.40 dB (nominal, 0.07 dB over its rigid 3.33 dB + the default 3 dB slack) to 5.08 dB
    (rigid 3.26 dB): the search takes 75 Hz for that robot and 80 Hz for the nominal one."""
    grid = dict(freqs_hz=(75, 80, 85), dampings=(0.01,))
    nominal = fit_flexible_model(**grid)
    assert nominal == FITTED_MODES
    loaded = fit_flexible_model(params=PAYLOAD, **grid)
    assert loaded["elbow"][0] == FlexibleMode(75.0, 0.01, -0.316)
    assert loaded["wrist"] == FITTED_MODES["wrist"]


def test_the_slack_is_over_the_given_robots_rigid_peak():
    """The shoulder keeps its Table I modes when App. J's peak with them stays within the
    slack of the rigid loop's, both of the given robot (2 kg payload: 3.300 dB and
    2.493 dB; nominal rigid 2.511 dB). With a slack halfway between 3.300 - 2.493 and
    3.300 - 2.511 dB they are refused, and no mode on a 20 Hz grid replaces them."""
    def worst(modes, params):
        return max(joint_loop("decentralized", DECENTRALIZED_GAINS, 0, q, modes,
                              params=params)[1] for q in CONFIGURATIONS.values())

    with_modes = worst(TABLE_I_MODES["shoulder"], PAYLOAD)
    rigid = worst([], PAYLOAD)
    rigid_nominal = worst([], ScaraParameters.nominal())
    assert rigid_nominal - rigid > 0.015
    slack = with_modes - 0.5 * (rigid + rigid_nominal)
    with pytest.raises(ValueError, match="the shoulder on the grid"):
        fit_flexible_model(params=PAYLOAD, freqs_hz=(20,), dampings=(0.03,),
                           peak_slack_db=slack)


def test_the_default_participation_limit_is_one_half():
    # 80 Hz / 0.02 needs c = -0.687 (stable, within the 100 dB slack given): refused by the
    # default 0.5, so the lighter damped 80 Hz / 0.01 (c = -0.353) is taken
    got = fit_flexible_model(freqs_hz=(80,), dampings=(0.02, 0.01), peak_slack_db=100.0)
    assert got["elbow"][0] == FITTED_MODES["elbow"][0]
