"""A control engineer's first hour with the library (review 23): a PID of my own behind the
decoupler, wired with the library's blocks; its system-level tests with the testing
plugin; and the mistakes a first user makes, each of which must fail early, naming the
value."""

from __future__ import annotations

import numpy as np
import pytest
from pydrake.systems.primitives import Adder, LinearSystem, MatrixGain

import scara_drake as sd
from scara_drake.outer_loops import OuterLoopPorts
from scara_drake.systems.decoupler import make_decoupler
from scara_drake.systems.pd import make_decentralized_pd, make_pd
from scara_drake.systems.velocity import make_differentiator
from scara_drake.testing import assert_loop_margins, assert_tracks

#: the integral gain of my PID [1/s^3]: small against Table I.1's kp (404 1/s^2 at 3.2 Hz)
KI = 50.0


def my_pid(builder, *, gains, period, q_meas, q_ref, qd_ref, qdd_ref):
    """Eq. 5.2's PD (backward-difference velocity) plus an ungated backward-Euler
    integrator of the position error, built from the library's blocks and Drake's."""
    diff = builder.AddSystem(make_differentiator(period))
    builder.Connect(q_meas, diff.GetInputPort("q"))
    pd = builder.AddSystem(make_pd(gains, period))
    for name, src in (("q_ref", q_ref), ("qd_ref", qd_ref), ("qdd_ref", qdd_ref),
                      ("q", q_meas)):
        builder.Connect(src, pd.GetInputPort(name))
    builder.Connect(diff.GetOutputPort("qd"), pd.GetInputPort("qd"))
    eye = np.eye(3)
    err = builder.AddSystem(Adder(2, 3))
    neg = builder.AddSystem(MatrixGain(-eye))
    builder.Connect(q_meas, neg.get_input_port(0))
    builder.Connect(q_ref, err.get_input_port(0))
    builder.Connect(neg.get_output_port(0), err.get_input_port(1))
    integ = builder.AddSystem(LinearSystem(eye, period * eye, KI * eye, KI * period * eye,
                                           period))
    builder.Connect(err.get_output_port(0), integ.get_input_port(0))
    total = builder.AddSystem(Adder(2, 3))
    builder.Connect(pd.GetOutputPort("u"), total.get_input_port(0))
    builder.Connect(integ.get_output_port(0), total.get_input_port(1))
    qd = diff.GetOutputPort("qd")
    return OuterLoopPorts(command=total.get_output_port(0), q_fb=q_meas, qd_fb=qd,
                          signals={"qd_raw": qd})


GAINS = sd.REPORT_GAINS["pd"]


def test_my_pid_tracks_motion_1_with_the_worst_case_model(closed_loop, worst_case_model):
    m = sd.motion(1)
    loop = closed_loop(outer_loop=my_pid, motion=m, gains=GAINS,
                       model_params=worst_case_model(m.q_end))
    result = sd.simulate(loop)
    # Table I.1's PD is slow (elbow 1.3 Hz): about 0.04 rad of elbow error on motion 1
    assert_tracks(result, max_error_rad={"shoulder": 2e-3, "elbow": 0.045, "wrist": 8e-3})
    shipped = sd.simulate(closed_loop(outer_loop="pd", motion=m, gains=GAINS,
                                      model_params=worst_case_model(m.q_end)))
    mine, theirs = result.metrics(), shipped.metrics()
    assert mine["shoulder"]["max_error_rad"] < theirs["shoulder"]["max_error_rad"]


def test_my_pid_keeps_table_i1_loop_shape_in_the_folded_arm():
    assert_loop_margins("folded", outer_loop=my_pid, gains=GAINS, sensitivity_peak_db=6.3)


def test_my_pid_misses_the_6_db_rule_where_the_report_pd_just_meets_it():
    with pytest.raises(AssertionError, match=r"elbow at extended .*sensitivity peak 6\.2"):
        assert_loop_margins("extended", outer_loop=my_pid, gains=GAINS)


# -- the two PDs' gains are in different units: the wrong kind must not build silently --

def test_make_pd_refuses_decentralized_gains_in_torque_units():
    with pytest.raises(ValueError, match=r"make_pd: gains must be OuterLoopGains.*got "
                                         r"DecentralizedGains.*make_decentralized_pd"):
        make_pd(sd.DECENTRALIZED_GAINS, 1e-3)


def test_make_pd_names_a_gains_dict():
    with pytest.raises(ValueError, match=r"make_pd: gains must be OuterLoopGains.*got dict"):
        make_pd({"wd_hz": 3.0}, 1e-3)


def test_make_decentralized_pd_refuses_outer_loop_gains_in_1_per_s2():
    with pytest.raises(ValueError, match=r"make_decentralized_pd: gains must be "
                                         r"DecentralizedGains.*got OuterLoopGains"):
        make_decentralized_pd(sd.REPORT_GAINS["pd"], 1e-3)


def test_both_pds_still_build_from_their_own_gains():
    assert make_pd(sd.REPORT_GAINS["pd"], 1e-3).HasOutputPort("u")
    assert make_decentralized_pd(sd.DECENTRALIZED_GAINS, 1e-3).HasOutputPort("tau")


@pytest.mark.parametrize("bad", ["nominal", np.ones(6)])
def test_make_decoupler_names_a_model_that_is_no_scara_parameters(bad):
    with pytest.raises(ValueError, match=r"model_params must be a ScaraParameters or None"):
        make_decoupler(bad)
