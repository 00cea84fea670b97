"""Review 24: a control engineer wiring their own controller diagram (findings turned tests)."""

from __future__ import annotations

from pathlib import Path

import pytest

from scara_drake.systems.arm_outer_loops import check_outer_loop

TWO_LINK = Path(__file__).resolve().parents[1] / "sdf" / "two_link.sdf"


def _my_wiring(builder, *, gains, period, q_meas, q_ref, qd_ref, qdd_ref):
    raise AssertionError("never wired")


def test_a_wiring_function_on_an_arm_is_refused_by_its_name_not_its_repr():
    """build_closed_loop(outer_loop=my_fn, plant_params=arm) said "got '<function ...
    at 0x7f...>'"; analysis.open_loop said why. Both now name the function and the reason."""
    with pytest.raises(ValueError) as err:
        check_outer_loop(_my_wiring)
    msg = str(err.value)
    assert "'_my_wiring'" in msg and "0x" not in msg
    assert "SCARA" in msg and "'pd', 'pd_lowpass' or 'observer_corrector'" in msg


def test_a_name_an_arm_lacks_is_still_refused_as_before():
    with pytest.raises(ValueError, match="must be one of .* for an arm, got 'lead_lag'"):
        check_outer_loop("lead_lag")
    assert check_outer_loop("pd") == "pd"


def test_build_closed_loop_refuses_a_wiring_function_on_an_arm_by_name():
    from scara_drake.arm import load_arm
    from scara_drake.diagrams import build_closed_loop
    from scara_drake.systems.arm_blocks import ArmMove

    arm = load_arm(TWO_LINK)
    with pytest.raises(ValueError, match="outer_loop '_my_wiring': a wiring function's loop is "
                                         "the SCARA's") as err:
        build_closed_loop(outer_loop=_my_wiring, motion=ArmMove((0.2, 0.5), (1.0, -0.4), 1.0),
                          plant_params=arm)
    assert "0x" not in str(err.value)


def _arm_plant():
    from pydrake.multibody.parsing import Parser
    from pydrake.multibody.plant import MultibodyPlant

    plant = MultibodyPlant(0.0)
    Parser(plant).AddModels(str(TWO_LINK))
    plant.Finalize()
    return plant


def test_the_scaras_blocks_refuse_another_plant_by_its_joints():
    """make_delay(plant) on a plant parsed from an arm's own file ended in Drake's
    "GetJointByName(): There is no Joint named 'shoulder'"; it is the SCARA's block, and
    the refusal says so, names the plant's joints and where an arm's loop is built."""
    from scara_drake.constants import COMPUTATION_DELAY_S
    from scara_drake.systems.hardware import make_delay

    with pytest.raises(ValueError) as err:
        make_delay(_arm_plant(), delay_s=COMPUTATION_DELAY_S)
    msg = str(err.value)
    assert "'shoulder', 'elbow', 'wrist'" in msg and "'elbow'" in msg
    assert "SCARA" in msg and "build_closed_loop(plant_params=arm)" in msg
    assert "GetJointByName" not in msg


def test_the_scaras_plant_still_maps():
    from scara_drake.systems.plant import make_plant, scara_indices

    ix = scara_indices(make_plant(vertical="clamped"))
    assert len(ix.q_revolute) == 3 and ix.q_vertical is None


def test_a_negative_phase_margin_keeps_its_sign_in_the_assertion(monkeypatch):
    """A lead-lag outer loop (15 Hz crossover) whose elbow loop the first flexible mode lifts
    through 0 dB again at 79 Hz: open_loop's ``phase_margins_deg`` there is -31.9 deg and
    python-control's ``stability_margins`` says -31.95; assert_loop_margins said "phase
    margin 31.9 deg at the 79.1 Hz crossover". The bound still reads |PM| (the distance of
    that crossing to -1), the message gives the signed margin beside it."""
    import scara_drake.testing as st
    from scara_drake.analysis.margins import LoopMargins

    m = LoopMargins(crossover_hz=15.07, phase_margin_deg=49.29, delay_margin_s=0.008,
                    gain_margin_db=9.47, phase_crossover_hz=75.5, sensitivity_peak_db=5.0,
                    sensitivity_peak_hz=78.5, modulus_margin=0.56,
                    complementary_peak_db=6.2, complementary_peak_hz=78.8,
                    bandwidth_hz=26.7, crossovers_hz=(15.07, 79.05, 80.77),
                    phase_margins_deg=(49.29, -31.95, -126.56),
                    phase_crossovers_hz=(75.5,), gain_margins_db=(9.47,))
    monkeypatch.setattr(st, "_loop", lambda q, o, g, f: st._Loop(True, (m, m, m),
                                                                 (26.7,) * 3, 500.0))
    with pytest.raises(AssertionError) as err:
        st.assert_loop_margins("extended", outer_loop="pd", min_phase_margin_deg=35.0)
    msg = str(err.value)
    assert "phase margin -31.9 deg (|PM| 31.9 deg) at the 79.0 Hz crossover" in msg
    assert "the smallest |PM| of its 3 unity-gain crossings" in msg
    # the bound reads |PM|: 31.95 passes a 30 deg floor
    st.assert_loop_margins("extended", outer_loop="pd", min_phase_margin_deg=30.0)


def _command_only(builder, *, gains, period, q_meas, q_ref, qd_ref, qdd_ref):
    """A wiring function returning the command alone: u = qdd_ref (no feedback signals)."""
    from scara_drake.diagrams import OuterLoopPorts

    return OuterLoopPorts(command=qdd_ref, q_fb=None, qd_fb=None, signals={})


def test_a_wiring_function_without_feedback_signals_is_told_what_the_decoupler_reads():
    """OuterLoopPorts(q_fb=None, qd_fb=None) under the measured-state decoupler said
    "inner_loop='computed_torque' has an input 'q' that no stage provides"; it names the
    outer loop's field and the two ways out. With decoupler_state='reference' it builds."""
    from scara_drake.diagrams import build_closed_loop

    with pytest.raises(ValueError) as err:
        build_closed_loop(outer_loop=_command_only, motion=6)
    msg = str(err.value)
    assert "outer loop '_command_only' gives no q_fb" in msg
    assert "decoupler_state='reference'" in msg and "OuterLoopPorts" in msg
    build_closed_loop(outer_loop=_command_only, motion=6, decoupler_state="reference")


def test_fused_with_a_wiring_function_names_the_function():
    """It said "fused needs one of the built-in outer loops, got True"."""
    from scara_drake.loop_config import LoopConfig

    with pytest.raises(ValueError) as err:
        LoopConfig(outer_loop=_command_only, motion=6, fused=True)
    msg = str(err.value)
    assert "got True" not in msg and "wiring function '_command_only'" in msg
    assert "fused=False" in msg and "'observer_corrector'" in msg


def test_the_loop_analysis_plant_and_controller_carry_signal_names():
    """LinearModel.to_control says "Channel names carry over", but LoopAnalysis.plant and
    .controller had none (python-control's u[0], y[0]) while each joint's loop has
    u_<joint>: the plant is u_<joint> -> q_<joint>, the controller q_<joint> -> u_<joint>."""
    import control
    import numpy as np

    from scara_drake.analysis import open_loop

    la = open_loop([1.5708, 1.5708, -1.5708], outer_loop="pd", flexible=False)
    P, C = la.plant.to_control(), la.controller.to_control()
    joints = ("shoulder", "elbow", "wrist")
    assert P.input_labels == [f"u_{j}" for j in joints]
    assert P.output_labels == [f"q_{j}" for j in joints]
    assert C.input_labels == P.output_labels and C.output_labels == P.input_labels
    L = -(C * P)                                   # the README's loop, unchanged numbers
    w = 2 * np.pi * np.geomspace(1.0, 400.0, 4000)
    pm = control.stability_margins(control.frd(L[0, 0], w))[1]
    assert pm == pytest.approx(la.joints[0].margins.phase_margin_deg, abs=0.05)


def _pd_by_hand(builder, *, gains, period, q_meas, q_ref, qd_ref, qdd_ref):
    """Eq. 5.2's PD on the backward-difference velocity, wired from the library's blocks."""
    from scara_drake.diagrams import OuterLoopPorts
    from scara_drake.gains import REPORT_GAINS
    from scara_drake.systems.pd import make_pd
    from scara_drake.systems.velocity import make_differentiator

    pd = builder.AddSystem(make_pd(REPORT_GAINS["pd"] if gains is None else gains, period))
    diff = builder.AddSystem(make_differentiator(period))
    builder.Connect(q_meas, diff.GetInputPort("q"))
    for name, src in (("q_ref", q_ref), ("qd_ref", qd_ref), ("qdd_ref", qdd_ref),
                      ("q", q_meas), ("qd", diff.GetOutputPort("qd"))):
        builder.Connect(src, pd.GetInputPort(name))
    return OuterLoopPorts(command=pd.GetOutputPort("u"), q_fb=q_meas,
                          qd_fb=diff.GetOutputPort("qd"), signals={})


def test_a_hand_wired_loop_is_open_loops_plant_and_controller_in_feedback():
    """README, "Building your own controller diagram": with u = C q + d on the command, the
    small-signal response d -> q of a loop wired by hand (planner at rest, perfect
    decoupler, no rounding, rigid) is control.feedback(P, C, sign=+1) of open_loop's."""
    import control
    import numpy as np
    from pydrake.systems.analysis import Simulator
    from pydrake.systems.framework import DiagramBuilder
    from pydrake.systems.primitives import Adder, ConstantVectorSource, LogVectorOutput

    import scara_drake as sd
    from scara_drake.analysis import open_loop
    from scara_drake.constants import COMPUTATION_DELAY_S
    from scara_drake.systems.decoupler import make_decoupler
    from scara_drake.systems.hardware import make_dac, make_delay, make_zoh
    from scara_drake.systems.planner import make_planner

    T, q0 = 1e-3, np.array([1.5708, 1.5708, -1.5708])
    b = DiagramBuilder()
    plant, _ = sd.add_scara(b, vertical="clamped")
    planner = b.AddSystem(make_planner(sd.PointToPoint(q0, q0, v_max=1, a_max=1,
                                                       time_grid=T), sample_period=T))
    dac = b.AddSystem(make_dac(quantize=False, saturate=False))
    zoh = b.AddSystem(make_zoh(T))
    b.Connect(dac.GetOutputPort("tau"), zoh.get_input_port())
    b.Connect(zoh.get_output_port(), plant.get_actuation_input_port())
    delay = b.AddSystem(make_delay(plant, delay_s=COMPUTATION_DELAY_S))
    b.Connect(plant.get_state_output_port(), delay.GetInputPort("state"))
    b.Connect(plant.get_generalized_acceleration_output_port(),
              delay.GetInputPort("acceleration"))
    q_meas = delay.GetOutputPort("q_link")
    ports = _pd_by_hand(b, gains=None, period=T, q_meas=q_meas,
                        q_ref=planner.GetOutputPort("q_ref"),
                        qd_ref=planner.GetOutputPort("qd_ref"),
                        qdd_ref=planner.GetOutputPort("qdd_ref"))
    d = b.AddSystem(ConstantVectorSource(np.array([1e-3, 0.0, 0.0])))   # rad/s^2
    u = b.AddSystem(Adder(2, 3))
    b.Connect(ports.command, u.get_input_port(0))
    b.Connect(d.get_output_port(), u.get_input_port(1))
    dec = b.AddSystem(make_decoupler())
    b.Connect(ports.q_fb, dec.GetInputPort("q"))
    b.Connect(ports.qd_fb, dec.GetInputPort("qd"))
    b.Connect(u.get_output_port(), dec.GetInputPort("u"))
    b.Connect(dec.GetOutputPort("tau"), dac.GetInputPort("tau_cmd"))
    log = LogVectorOutput(q_meas, b, T)
    diagram = b.Build()
    ctx = diagram.CreateDefaultContext()
    plant.SetPositions(plant.GetMyMutableContextFromRoot(ctx), q0)
    diagram.GetSubsystemByName("differentiator").GetMyMutableContextFromRoot(
        ctx).get_mutable_discrete_state(0).SetFromVector(q0)     # at rest at q0
    sim = Simulator(diagram, ctx)
    sim.get_mutable_integrator().set_target_accuracy(1e-10)
    n = 200
    sim.AdvanceTo((n - 1) * T + 1e-9)
    y = log.FindLog(ctx).data()[0] - q0[0]
    la = open_loop(q0, outer_loop=_pd_by_hand, flexible=False)
    S = control.feedback(la.plant.to_control(), la.controller.to_control(), sign=+1)
    ref = np.asarray(control.forced_response(S[0, 0], T=np.arange(n) * T,
                                             U=1e-3 * np.ones(n)).outputs).ravel()
    assert np.max(np.abs(ref)) > 1e-8
    np.testing.assert_allclose(y[:n], ref, rtol=0, atol=1e-6 * np.max(np.abs(ref)))


def test_an_arm_joints_loop_goes_to_python_control_as_the_scaras_does():
    """The SCARA's JointLoop has to_control() (README's python-control example); an arm's
    ArmJointLoop had only model(). Its to_control() is the minimal model, named u_<joint>,
    and python-control's margins on it are the library's (two_link: 39.4 deg, 8.53 dB)."""
    import control
    import numpy as np

    from scara_drake.analysis.arm_loops import arm_open_loop
    from scara_drake.arm import load_arm

    la = arm_open_loop(load_arm(TWO_LINK), np.radians([20, 30]))
    for j in la.joints:
        L = j.to_control()
        assert L.input_labels == [f"u_{j.joint}"] and L.dt == pytest.approx(1e-3)
        assert L.nstates == j.model().minimal().n_states
        assert max(abs(control.feedback(L, 1).poles())) < 1
        w = 2 * np.pi * np.geomspace(1.0, 499.0, 20000)
        gm, pm, *_ = control.stability_margins(control.frd(L, w))
        assert pm == pytest.approx(j.margins.phase_margin_deg, abs=0.05)
        assert 20 * np.log10(gm) == pytest.approx(j.margins.gain_margin_db, abs=0.05)


def test_tune_of_a_wiring_function_without_its_gains_names_it():
    """tune(my_wiring) said "outer_loop must be one of (...), got <function ... at 0x...>".
    A wiring function is tuned when it is given base_gains and tuned_fields
    (tests/test_tune_wiring.py); without them the refusal names the function and what is
    missing."""
    from scara_drake.analysis import tune

    with pytest.raises(ValueError) as err:
        tune(_command_only)
    msg = str(err.value)
    assert "'_command_only'" in msg and "0x" not in msg and "needs base_gains" in msg
    with pytest.raises(ValueError, match="must be one of .*, got 'lead_lag'"):
        tune("lead_lag")


def test_the_time_domain_worst_case_refuses_a_wiring_function_with_the_way_round():
    """It said "outer_loop must be a decoupled structure (...): the model error is the
    decoupler's; got <function ... at 0x...>" (a wiring function is decoupled too)."""
    from scara_drake.studies import time_domain_worst_case

    with pytest.raises(ValueError) as err:
        time_domain_worst_case(6, outer_loop=_command_only, corners=1)
    msg = str(err.value)
    assert "'_command_only'" in msg and "0x" not in msg
    assert "build_closed_loop(outer_loop=" in msg and "perturbed(" in msg
