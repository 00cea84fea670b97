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


# -- an arm of my own from a file ------------------------------------------------------

_SDF = """<?xml version="1.0"?>
<sdf version="1.9"><model name="mine">
 <link name="base"><inertial><mass>5</mass>
  <inertia><ixx>0.1</ixx><iyy>0.1</iyy><izz>0.1</izz></inertia></inertial></link>
 <joint name="weld" type="fixed"><parent>world</parent><child>base</child></joint>
 <link name="l1"><inertial><pose>0.15 0 0 0 0 0</pose><mass>2.0</mass>{inertia}</inertial>
 </link>
 <joint name="j1" type="revolute"><parent>base</parent><child>l1</child>
  <axis><xyz>0 0 1</xyz></axis></joint>
 <link name="l2"><pose>0.3 0 0 0 0 0</pose><inertial><pose>0.1 0 0 0 0 0</pose>
  <mass>1.0</mass><inertia><ixx>0.001</ixx><iyy>0.01</iyy><izz>0.01</izz></inertia>
 </inertial></link>
 <joint name="j2" type="revolute"><parent>l1</parent><child>l2</child>
  <axis><xyz>0 0 1</xyz></axis></joint>
</model></sdf>
"""
_L1 = "<inertia><ixx>0.002</ixx><iyy>0.02</iyy><izz>0.02</izz></inertia>"


def _arm_file(tmp_path, inertia: str, suffix: str = ".sdf"):
    path = tmp_path / f"mine{suffix}"
    path.write_text(_SDF.format(inertia=inertia))
    return path


def test_my_two_link_arm_loads_and_its_loop_meets_the_6_db_rule(tmp_path):
    from scara_drake.analysis import open_loop
    from scara_drake.arm import load_arm

    arm = load_arm(_arm_file(tmp_path, _L1))
    assert arm.joint_names == ("j1", "j2")
    # the horizontal arm: M11(q2 = 0) = I1 + m1 lc1^2 + I2 + m2 (l1 + lc2)^2
    assert arm.mass_matrix([0.0, 0.0])[0, 0] == pytest.approx(0.02 + 2 * 0.15**2 + 0.01
                                                              + 1.0 * 0.4**2)
    la = open_loop([0.3, 0.5], plant_params=arm)
    assert [round(j.margins.sensitivity_peak_db, 2) for j in la.joints] == [6.0, 6.0]


@pytest.mark.parametrize("inertia, left_out", [
    ("", "ixx, iyy, izz"),                                       # <inertial><mass> only
    ("<inertia><ixx>0.002</ixx><iyy>0.02</iyy></inertia>", "izz"),
])
def test_an_sdf_link_without_its_inertia_is_refused_not_given_1_kg_m2(tmp_path, inertia,
                                                                      left_out):
    """SDFormat fills a left-out moment with 1 kg m^2: here 50 times the link's own, and
    the arm loaded silently (M11 = 1.17 instead of 0.235 kg m^2)."""
    from scara_drake.arm import load_arm

    with pytest.raises(ValueError, match=rf"mine\.sdf: link 'l1' moves but its <inertial> "
                                         rf"does not give {left_out} \(SDFormat"):
        load_arm(_arm_file(tmp_path, inertia))


def test_load_arm_refuses_one_joint_name_as_a_bare_string(tmp_path):
    """It was read letter by letter: "joint 'j' not found"."""
    from scara_drake.arm import load_arm

    with pytest.raises(ValueError, match=r"joints must be a sequence of joint names.*"
                                         r"string 'j1' \(one joint: \['j1'\]\)"):
        load_arm(_arm_file(tmp_path, _L1), joints="j1")


# -- the docs' table of assertions is what a user types ----------------------------------

@pytest.mark.parametrize("doc", ["README.md", "docs/testing.md"])
def test_the_assertion_table_gives_each_assertion_its_real_parameters(doc):
    """The table said ``assert_loop_margins(q, *, structure, ...)`` and
    ``assert_requirements(structure, ...)``: the parameter is ``outer_loop`` (``structure``
    only a deprecated alias)."""
    import inspect
    import re
    from pathlib import Path

    from scara_drake import testing

    text = (Path(__file__).resolve().parents[1] / doc).read_text()
    rows = re.findall(r"^\| `(assert_\w+)\(([^`]*)\)` \|", text, flags=re.M)
    assert {name for name, _ in rows} == {"assert_tracks", "assert_decoupled",
                                          "assert_loop_margins", "assert_requirements"}
    for name, args in rows:
        documented = [a.strip().split("=")[0] for a in args.split(",")]
        real = []
        for p in inspect.signature(getattr(testing, name)).parameters.values():
            if p.kind is p.KEYWORD_ONLY and "*" not in real:
                real.append("*")
            real.append("**" + p.name if p.kind is p.VAR_KEYWORD else p.name)
        assert documented == real, f"{doc}: {name}"


def test_open_loop_takes_one_configuration_not_a_list_of_them():
    """[[0, 0, 0]] was accepted (flattened for the plant, kept (1, 3) as ``la.q``)."""
    from scara_drake.analysis import open_loop

    with pytest.raises(ValueError, match=r"q must have shape \(3,\).*got \(1, 3\)"):
        open_loop([[0.0, 0.0, 0.0]], outer_loop="pd")
    assert open_loop((0.0, 0.0, 0.0), outer_loop="pd").q.shape == (3,)


def test_check_requirements_names_configurations_given_as_a_list():
    """It was AttributeError: 'list' object has no attribute 'items'."""
    from scara_drake.analysis import check_requirements

    with pytest.raises(ValueError, match=r"configurations must be a mapping name -> q.*got "
                                         r"list \[\[0, 0, 0\]\]"):
        check_requirements("pd", configurations=[[0, 0, 0]])


# -- fixed after the first hour (were strict xfails) --------------------------------------

def test_open_loop_of_my_own_wiring_function():
    """open_loop and check_requirements take my wiring function as build_closed_loop and
    assert_loop_margins do (tests/test_open_loop_wiring.py checks the numbers)."""
    from scara_drake.analysis import CONFIGURATIONS, check_requirements, open_loop

    la = open_loop(CONFIGURATIONS["folded"], outer_loop=my_pid,
                   gains=GAINS)
    assert la.closed_loop_stable and la.outer_loop == "my_pid"
    assert all(jl.own_loop_stable() for jl in la.joints)
    named = open_loop(CONFIGURATIONS["folded"], outer_loop="pd", gains=GAINS)
    # the integrator's phase lag costs a little margin
    for mine, theirs in zip(la.joints, named.joints, strict=True):
        assert mine.margins.phase_margin_deg < theirs.margins.phase_margin_deg
    rep = check_requirements(my_pid, GAINS, configurations={"folded": CONFIGURATIONS["folded"]})
    assert rep.stable_everywhere and not rep.bandwidth_ok      # Table I.1's elbow: 1.3 Hz


def test_an_arm_loop_beyond_the_files_joint_limits_is_refused(tmp_path):
    from scara_drake.analysis import open_loop
    from scara_drake.arm import load_arm
    from scara_drake.loop_config import LoopConfig
    from scara_drake.systems.arm_blocks import ArmMove

    urdf = tmp_path / "lim.urdf"
    link = ('<link name="{n}"><inertial><origin xyz="0.1 0 0"/><mass value="1"/><inertia '
            'ixx="0.001" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial></link>')
    joint = ('<joint name="{n}" type="revolute"><parent link="{p}"/><child link="{c}"/>'
             '<origin xyz="0.3 0 0"/><axis xyz="0 0 1"/><limit lower="-1" upper="1" '
             'effort="10" velocity="5"/></joint>')
    urdf.write_text('<robot name="lim">' + link.format(n="base") + link.format(n="a")
                    + link.format(n="b") + joint.format(n="j1", p="base", c="a")
                    + joint.format(n="j2", p="a", c="b") + "</robot>")
    arm = load_arm(urdf)
    # as build_closed_loop refuses a move: the joint, the value and the file's limits
    with pytest.raises(ValueError, match=r"^q: joint 'j2' at 143\.2 deg is beyond the limits "
                                         r"of lim\.urdf \[-57\.3 deg, 57\.3 deg\]$"):
        open_loop([0.3, 2.5], plant_params=arm)
    with pytest.raises(ValueError, match=r"q: joint 'j1' at -68\.75 deg is beyond"):
        open_loop([-1.2, 0.0], plant_params=arm)
    assert open_loop([1.0, -1.0], plant_params=arm).closed_loop_stable   # on the limits
    with pytest.raises(ValueError, match=r"motion.q_end: joint 'j2' at 143\.2 deg is beyond "
                                         r"the limits of lim\.urdf"):
        sd.build_closed_loop(LoopConfig(outer_loop="pd", plant_params=arm,
                                        motion=ArmMove([0.3, 0.0], [0.3, 2.5], 1.0)))
