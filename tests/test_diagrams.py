"""build_closed_loop: structure, naming, scalar conversion, fused == blocks, bad input."""

import math

import numpy as np
import pytest
from reference_dynamics import inverse_dynamics_ref

from scara_drake import ScaraParameters, build_closed_loop, simulate
from scara_drake.diagrams import OUTER_LOOPS, make_outer_loop
from scara_drake.gains import OuterLoopGains
from scara_drake.trajectory import PointToPoint


@pytest.fixture(scope="module")
def short_move():
    return PointToPoint([0.2, 1.0, -0.5], [0.5, 1.3, -0.2], 4.0, 20.0)


EXPECTED = {
    "pd": {"planner", "pd", "decoupler", "differentiator", "dac", "zoh", "delay", "flexible",
           "quantizer", "plant"},
    "pd_lowpass": {"planner", "pd", "decoupler", "differentiator", "lowpass", "dac", "zoh",
                   "delay", "flexible", "quantizer", "plant"},
    "observer_corrector": {"planner", "pd", "decoupler", "differentiator", "observer",
                           "corrector", "dac", "zoh", "delay", "flexible", "quantizer",
                           "plant"},
    "decentralized": {"planner", "pd", "differentiator", "dac", "zoh", "delay", "flexible",
                      "quantizer", "plant"},
}


@pytest.mark.parametrize("outer_loop", OUTER_LOOPS)
def test_named_subsystems(outer_loop, short_move):
    cl = build_closed_loop(outer_loop=outer_loop, motion=short_move)
    names = {s.get_name() for s in cl.diagram.GetSystems()}
    assert EXPECTED[outer_loop] <= names
    if outer_loop == "decentralized":
        assert "decoupler" not in names
    assert cl.diagram.HasInputPort("tau_disturbance")


def test_motion_number_and_options(short_move):
    cl = build_closed_loop(outer_loop="pd", motion=7, delay_s=0.0, flexible=False,
                           quantize=False, dac=False)
    names = {s.get_name() for s in cl.diagram.GetSystems()}
    assert not {"flexible", "quantizer"} & names
    # Tc = 0: the delay block is the plain sample at nT (no acceleration term)
    assert not cl.subsystem("delay").HasInputPort("acceleration")
    np.testing.assert_allclose(cl.initial_q(), [0, 0, 0])
    cl4 = build_closed_loop(outer_loop="pd", motion=short_move, sample_rate_hz=4000.0)
    assert cl4.period == pytest.approx(2.5e-4)


def test_every_block_converts_to_autodiff_without_rounding(short_move):
    """Linearisable diagram: everything but the rounding blocks (small-signal identity)."""
    for outer_loop in OUTER_LOOPS:
        cl = build_closed_loop(outer_loop=outer_loop, motion=short_move, quantize=False,
                               dac=False, log=False)
        ad = cl.diagram.ToAutoDiffXd()
        assert ad.num_input_ports() == 1
    # the encoder/DAC rounding (WrapToSystem) has zero derivative and does not convert:
    # analyses build the loop without it (documented in scara_drake.systems.hardware)
    full = build_closed_loop(outer_loop="pd", motion=short_move, log=False)
    with pytest.raises(RuntimeError, match="scalar conversion"):
        full.diagram.ToAutoDiffXd()


@pytest.mark.parametrize("outer_loop", ["pd_lowpass", "observer_corrector", "decentralized"])
def test_fused_outer_loop_gives_identical_signals(outer_loop, short_move):
    gentle = PointToPoint([0.2, 1.0, -0.5], [0.3, 1.1, -0.4], 1.0, 2.0)
    kw = dict(outer_loop=outer_loop, motion=gentle)
    a = simulate(build_closed_loop(**kw), 0.4)
    b = simulate(build_closed_loop(**kw, fused=True), 0.4)
    assert a.status.completed and b.status.completed
    # the same signals under the same names: the fused loop logs its whole output as one
    # input and names rows, so a row slice off by one signal would show here
    assert set(b.signals) == set(a.signals)
    assert {"qd_raw", "tau_cmd", "q_true"} <= set(a.signals)
    for name in sorted(a.signals):
        np.testing.assert_allclose(b.signals[name], a.signals[name], rtol=0, atol=1e-9,
                                   err_msg=name)


@pytest.mark.parametrize("extra, stacked", [
    ({}, True),
    (dict(decoupler_state="reference"), False),      # the decoupler reads the planner's
    (dict(inertia_only=True), False),                # [q; 0]: the Multiplexer stays
    (dict(decoupler_backend="bps"), False),          # the Python law reads q, qd apart
])
def test_fused_loop_feeds_the_drake_decoupler_one_stacked_state(extra, stacked):
    """The fused outer loop emits [q_fb; qd_fb] side by side: a Drake decoupler on the
    measured state reads them as one port (no state_mux), the outer loop's split has two
    ports (command, state) and the logger reads the loop's whole output; every other
    decoupler keeps q and qd apart. Both forms equal the named blocks."""
    gentle = PointToPoint([0.2, 1.0, -0.5], [0.3, 1.1, -0.4], 1.0, 2.0)
    kw = dict(outer_loop="pd", motion=gentle, **extra)
    fused = build_closed_loop(**kw, fused=True)
    dec, split = fused.subsystem("decoupler"), fused.subsystem("outer_loop_outputs")
    assert dec.HasInputPort("state") == stacked
    assert [split.get_output_port(k).size() for k in range(split.num_output_ports())] == \
        ([3, 6, 3] if stacked else [3, 3, 3, 3])
    log_in = fused.subsystem("log_signals").get_input_port(0)
    assert log_in.size() == fused.subsystem("outer_loop").get_output_port(0).size()
    if stacked:
        assert not any(s.get_name() == "state_mux" for s in dec.GetSystems())
    a, b = simulate(build_closed_loop(**kw), 0.4), simulate(fused, 0.4)
    assert a.status.completed and b.status.completed
    for name in ("q", "tau", "u", "tau_cmd"):
        np.testing.assert_allclose(getattr(b, name), getattr(a, name), rtol=0, atol=1e-9)


@pytest.mark.parametrize("extra", [dict(decoupler_state="reference"),
                                   dict(gains=OuterLoopGains(wd_hz=(8.0, 6.0, 10.0),
                                                             ki=(200.0, 100.0, 300.0)))])
def test_fused_loop_splits_the_reference_only_where_a_stage_needs_its_parts(extra):
    """The reference-state decoupler (Kostic) and the integrator gate read q_ref / qd_ref
    separately: the fused loop then gets the planner_outputs split too, and still equals
    the named blocks (a split wired to the wrong part would move every signal)."""
    gentle = PointToPoint([0.2, 1.0, -0.5], [0.3, 1.1, -0.4], 1.0, 2.0)
    kw = dict(outer_loop="pd", motion=gentle, **extra)
    blocks, fused = build_closed_loop(**kw), build_closed_loop(**kw, fused=True)
    assert blocks.has_subsystem("planner_outputs") and fused.has_subsystem("planner_outputs")
    ctx = fused.create_context()
    ctx.SetTime(0.3)                                        # mid-move: all three nonzero
    split = fused.subsystem("planner_outputs")
    sub = split.GetMyContextFromRoot(ctx)
    for k, expected in enumerate(gentle.evaluate(0.3)):
        np.testing.assert_allclose(split.get_output_port(k).Eval(sub),
                                   np.asarray(expected).ravel(), rtol=1e-12, atol=1e-12)
    a, b = simulate(blocks, 0.4), simulate(fused, 0.4)
    assert a.status.completed and b.status.completed
    for name in ("q", "tau", "dac_counts"):
        np.testing.assert_allclose(getattr(b, name), getattr(a, name), rtol=0, atol=1e-9)


def test_outer_loop_diagram_ports():
    d = make_outer_loop("observer_corrector")
    ins = [d.get_input_port(i).get_name() for i in range(d.num_input_ports())]
    outs = [d.get_output_port(i).get_name() for i in range(d.num_output_ports())]
    assert ins == ["q", "q_ref", "qd_ref", "qdd_ref"]
    assert {"command", "q_fb", "qd_fb", "qd_raw", "q_observed", "qd_observed"} <= set(outs)
    assert d.num_continuous_states() == 0


def test_two_parameter_sets(short_move, nominal):
    model = nominal.perturbed(0.07, np.ones(9))
    cl = build_closed_loop(outer_loop="pd", motion=short_move, model_params=model)
    assert cl.plant_params == nominal and cl.model_params == model


@pytest.mark.parametrize("kwargs, match", [
    (dict(outer_loop="pid"), "outer_loop"),
    (dict(outer_loop="pd", frobnicate=1), "unknown option"),
    (dict(outer_loop="pd", motion=9), "integer 1-8"),
    (dict(outer_loop="pd", motion="seven"), "motion"),
    (dict(outer_loop="pd", delay_s=2e-3), "delay_s"),
    (dict(outer_loop="pd", sample_rate_hz=-1.0), "sample_rate_hz"),
    (dict(outer_loop="pd", decoupler_state="estimated"), "decoupler_state"),
    (dict(outer_loop="pd", plant_params="nominal"), "plant_params"),
    (dict(outer_loop="pd", error_bound_rad=0.0), "error_bound_rad"),
])
def test_bad_input_raises_naming_it(kwargs, match):
    kwargs.setdefault("motion", 1)
    with pytest.raises(ValueError, match=match):
        build_closed_loop(**kwargs)


def test_motion_beyond_joint_limits_raises():
    with pytest.raises(ValueError, match="320"):
        PointToPoint([0, 0, 0], [math.radians(330), 0, 0], 1.0, 1.0)


def test_vertical_axis_controlled_holds_position(short_move):
    cl = build_closed_loop(outer_loop="pd", motion=short_move, vertical="controlled",
                           flexible=False)
    r = simulate(cl, 0.5)
    assert r.status.completed
    ctx = cl.plant.num_positions()
    assert ctx == 4
    # the arm's tracking is unaffected by the vertical axis (block-diagonal mass matrix)
    ref = simulate(build_closed_loop(outer_loop="pd", motion=short_move, flexible=False), 0.5)
    np.testing.assert_allclose(r.q, ref.q, atol=1e-9)


def test_kostic_reference_state_variant(short_move, nominal):
    r = simulate(build_closed_loop(outer_loop="pd", motion=short_move,
                                   decoupler_state="reference"), 0.6)
    assert r.status.completed
    assert max(m["max_error_rad"] for m in r.metrics().values()) < 5e-3


def test_parameters_must_be_scara(short_move):
    with pytest.raises(ValueError, match="model_params"):
        build_closed_loop(outer_loop="pd", motion=short_move, model_params=3.0)
    assert isinstance(ScaraParameters.nominal(), ScaraParameters)


def test_vertical_axis_holds_against_gravity_to_the_encoder_resolution():
    hold = PointToPoint([0.2, 1.0, -0.5], [0.2, 1.0, -0.5], 1.0, 1.0)
    cl = build_closed_loop(outer_loop="pd", motion=hold, vertical="controlled")
    assert cl.has_subsystem("vertical_quantizer")
    r = simulate(cl, 1.0)
    assert r.status.completed
    # gravity compensated with the model's 20.5 kg: the PD holds z within an encoder count
    assert abs(r.z[0, 0] - 0.44) < 1e-12
    assert np.max(np.abs(r.z[:, 0] - 0.44)) < 0.444e-6
    # a 2 % heavier model over-compensates gravity: Table N.1's PD's offset is dm g / kp
    # (the DAC off: its 1 N counts would round the 4 N excess, section 7.1)
    heavy = cl.plant_params.replace(m_carriage=cl.plant_params.m_carriage + 0.41)
    r2 = simulate(build_closed_loop(outer_loop="pd", motion=hold, vertical="controlled",
                                    model_params=heavy, quantize=False, dac=False), 1.0)
    kp = 1.0 / 0.444e-6          # Table N.1: 1 DAC count (1 N) per 0.444 um encoder count
    assert r2.z[-1, 0] - 0.44 == pytest.approx(0.41 * 9.81 / kp, rel=1e-3)


def test_vertical_axis_first_force_is_the_weight_of_a_resting_stage():
    """At rest before t = 0 the held force carries the weight: the first reading (Tc
    before actuation) is the start, e = e' = 0, and Table N.1's PD with gravity
    compensation commands exactly the model's weight m g (eq. 7.1) -- not the PD's reaction
    to a free fall of g Tc^2 / 2 under a zero initial hold (0.64 N)."""
    hold = PointToPoint([0.2, 1.0, -0.5], [0.2, 1.0, -0.5], 1.0, 1.0)
    cl = build_closed_loop(outer_loop="pd", motion=hold, vertical="controlled",
                           quantize=False, dac=False)
    ctx = cl.create_context()
    pd = cl.subsystem("vertical_pd")
    force = pd.GetOutputPort("force").Eval(pd.GetMyContextFromRoot(ctx))[0]
    p = cl.model_params
    assert force == pytest.approx((p.m_carriage + p.m1 + p.m2 + p.m3) * 9.81, rel=1e-13)


def test_custom_outer_loop_drops_into_the_builder(short_move):
    """A user's wiring function replaces the outer loop; here it rebuilds the PD structure
    from the library blocks, so it must reproduce the built-in "pd" exactly."""
    from scara_drake.diagrams import wire_outer_loop
    from scara_drake.gains import REPORT_GAINS

    def my_pd(builder, *, gains, period, q_meas, q_ref, qd_ref, qdd_ref):
        return wire_outer_loop(builder, outer_loop="pd", gains=REPORT_GAINS["pd"],
                               period=period, q_meas=q_meas, q_ref=q_ref, qd_ref=qd_ref,
                               qdd_ref=qdd_ref)

    a = simulate(build_closed_loop(outer_loop=my_pd, motion=short_move), 0.5)
    b = simulate(build_closed_loop(outer_loop="pd", motion=short_move), 0.5)
    assert a.closed_loop.outer_loop == "my_pd"
    np.testing.assert_array_equal(a.q, b.q)
    with pytest.raises(ValueError, match="OuterLoopPorts"):
        build_closed_loop(outer_loop=lambda b, **kw: None, motion=short_move)
    with pytest.raises(ValueError, match="fused"):
        build_closed_loop(outer_loop=my_pd, motion=short_move, fused=True)


BOXES = ("planner", "decoupler", "dac", "zoh", "delay", "quantizer", "flexible", "plant")


@pytest.mark.parametrize("fused", [False, True])
def test_every_box_of_fig_4_1_keeps_its_name_in_both_modes(fused):
    cl = build_closed_loop(outer_loop="observer_corrector", motion=7, fused=fused)
    for name in BOXES:
        assert cl.subsystem(name).get_name() == name
    blocks = ("pd", "observer", "corrector", "differentiator")
    if fused:
        assert cl.has_subsystem("outer_loop")
        assert not any(cl.has_subsystem(n) for n in blocks)
    else:
        assert all(cl.has_subsystem(n) for n in blocks)
    # the boxes carry the report's port names
    assert cl.subsystem("dac").HasOutputPort("counts")
    assert cl.subsystem("quantizer").HasOutputPort("q_quantized")
    assert cl.subsystem("delay").HasInputPort("acceleration")
    # single-leaf boxes are the Drake leaf itself (a wrapper diagram would cost every period
    # a context): the planner plays [q_ref; qd_ref; qdd_ref], the flexible modes are one
    # discrete LinearSystem at the servo period
    assert cl.subsystem("planner").get_output_port(0).size() == 9
    assert cl.subsystem("flexible").time_period() == cl.period
    # the fused loop takes the stacked reference whole; the blocks need its parts
    assert cl.has_subsystem("planner_outputs") != fused


def test_fused_rest_state_is_the_blocks_rest_state():
    # the fused loop's own rest map gives the state the block initialisation gives:
    # differentiator memory q, observer [q, 0] per joint, filters at zero
    from scara_drake.diagrams import fused_outer_loop

    fused = fused_outer_loop("observer_corrector")
    q = np.array([0.3, -1.2, 2.5])
    x = fused.rest_state(q)
    assert x.shape == (fused.model.n_states,)
    # at rest with the loop's inputs held (q measured, q_ref = q, no motion) the state is a
    # fixed point of the fused dynamics and the command is zero
    u = np.concatenate([q, q, np.zeros(3), np.zeros(3)])
    m = fused.model
    np.testing.assert_allclose(m.A @ x + m.B @ u, x, atol=1e-12)
    cmd = fused.outputs.index("command")
    np.testing.assert_allclose((m.C @ x + m.D @ u)[3 * cmd:3 * cmd + 3], 0.0, atol=1e-9)


@pytest.mark.parametrize("fused", [False, True])
def test_start_off_the_encoder_grid_reads_the_nearest_count(fused):
    """q0 = (n + 0.7) counts: the encoders report n + 1 counts (round, not floor), the
    differentiator's memory holds the same reading, so the first raw velocity is exactly 0."""
    step = 2 * math.pi / 4e6                                   # 4e6 counts/rev (2.1)
    n = np.array([123456.0, -987654.0, 2000000.0])
    q0 = (n + 0.7) * step
    hold = PointToPoint(q0, q0, 1.0, 1.0)
    cl = build_closed_loop(outer_loop="pd", motion=hold, fused=fused)
    np.testing.assert_array_equal(cl.quantize(q0), np.round(q0 / step) * step)
    np.testing.assert_allclose(cl.quantize(q0) / step, n + 1, rtol=0, atol=1e-6)
    r = simulate(cl, 0.003)
    np.testing.assert_allclose(r.q[0], (n + 1) * step, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(r.qd_raw[0], 0.0)


@pytest.mark.parametrize("backend", ["drake", "bps"])
@pytest.mark.parametrize("fused", [False, True])
def test_the_loops_decoupler_computes_the_models_inverse_dynamics(fused, backend, nominal,
                                                                  short_move, rng):
    """The ``decoupler`` box of a built loop carries model_params, not the plant's: fed
    fixed q, qd, u it gives M_model(q) u + h_model(q, qd) of the link-Jacobian reference
    (tests/reference_dynamics.py, from the model's m, I, L, R), which differs from the
    plant's inverse dynamics by far more than the tolerance. The fused loop's Drake
    decoupler reads [q; qd] as one ``state`` port (the outer loop emits them side by side);
    every other loop's has ``q`` and ``qd`` apart."""
    model = nominal.perturbed(0.07, np.ones(9))
    cl = build_closed_loop(outer_loop="observer_corrector", motion=short_move,
                           model_params=model, fused=fused, decoupler_backend=backend)
    dec = cl.subsystem("decoupler")
    stacked = fused and backend == "drake"
    assert dec.HasInputPort("state") == stacked and dec.HasInputPort("q") != stacked
    ctx = dec.CreateDefaultContext()
    for _ in range(3):
        q, qd, u = rng.uniform(-3, 3, 3), rng.uniform(-5, 5, 3), rng.uniform(-20, 20, 3)
        fixed = (("state", np.r_[q, qd]), ("u", u)) if stacked else \
            (("q", q), ("qd", qd), ("u", u))
        for port, value in fixed:
            dec.GetInputPort(port).FixValue(ctx, value)
        tau = dec.GetOutputPort("tau").Eval(ctx)
        expect = inverse_dynamics_ref(q, qd, u, model)
        np.testing.assert_allclose(tau, expect, rtol=1e-7, atol=1e-7)
        plant_tau = inverse_dynamics_ref(q, qd, u, nominal)
        assert np.max(np.abs(plant_tau - expect)) > 1e-3 * np.max(np.abs(expect))


@pytest.mark.parametrize("fused", [False, True])
def test_decoupler_bps_set_per_run_equals_a_loop_built_with_that_model(fused, nominal):
    """simulate(decoupler_bps=) changes the bps decoupler's model in the run's context, in
    both modes (the fused loop's decoupler is the same box): a loop whose model is the
    nominal one, run with the true robot's a1..a6, tracks exactly as a loop built with the
    true robot as its model."""
    true = nominal.perturbed(0.07, np.array([1, -1, 1, 1, -1, 1, -1, 1, 1]))
    gentle = PointToPoint([0.2, 1.0, -0.5], [0.5, 1.4, -0.1], 2.0, 8.0)
    kw = dict(outer_loop="pd", motion=gentle, plant_params=true, decoupler_backend="bps",
              fused=fused)
    set_per_run = simulate(build_closed_loop(**kw, model_params=nominal), 0.3,
                           decoupler_bps=true.bps())
    built = simulate(build_closed_loop(**kw, model_params=true), 0.3)
    unaware = simulate(build_closed_loop(**kw, model_params=nominal), 0.3)
    np.testing.assert_allclose(set_per_run.q, built.q, rtol=0, atol=1e-12)
    assert np.max(np.abs(unaware.q - built.q)) > 1e-7       # the model matters here


def test_controlled_vertical_axis_is_table_n1s_pd_through_its_own_dac_and_hold():
    """The arm's controlled vertical axis is the stage's loop of ch. 7 / App. N: Table N.1's
    PD (gain 1 DAC count per encoder count, zero at 60 Hz, 400 Hz / 0.7 lowpass), read from
    the built diagram and checked against the table's numbers (not the library constant)."""
    hold = PointToPoint([0.2, 1.0, -0.5], [0.2, 1.0, -0.5], 1.0, 1.0)
    cl = build_closed_loop(outer_loop="pd", motion=hold, vertical="controlled")
    T = cl.period
    for name in ("vertical_delay", "vertical_quantizer", "vertical_pd", "vertical_dac",
                 "vertical_zoh"):
        assert cl.has_subsystem(name), name
    pd = cl.subsystem("vertical_pd")
    # u = kp (z_ref - z) + kd (zd_ref - z'): 1 N per 0.444 um count (sections 2.1, 7.1)
    kp = 1.0 / 0.444e-6
    kd = kp / (2 * math.pi * 60.0)
    law = pd.GetSubsystemByName("pd_law").D()
    np.testing.assert_allclose(law, [[-kp, kp, kd, 0.0, -kd]], rtol=1e-12)
    # the lowpass: Tustin's map of the 400 Hz, damping 0.7 poles, z = (1 + sT/2)/(1 - sT/2)
    w, zeta = 2 * math.pi * 400.0, 0.7
    s_pole = complex(-zeta * w, w * math.sqrt(1 - zeta ** 2))
    z_pole = (1 + s_pole * T / 2) / (1 - s_pole * T / 2)
    lp = pd.GetSubsystemByName("lowpass")
    poles = np.linalg.eigvals(lp.A())
    np.testing.assert_allclose(sorted(poles, key=lambda p: p.imag),
                               [z_pole.conjugate(), z_pole], rtol=1e-12)
    # gravity compensation with the model's moved mass (20.5 kg, section 7.1)
    source = pd.GetSubsystemByName("gravity_compensation")
    ctx = source.CreateDefaultContext()             # alive while its value is read
    mg = float(source.get_source_value(ctx).GetAtIndex(0))
    assert mg == pytest.approx(cl.model_params.vertical_mass * 9.81, rel=1e-3)
    assert cl.model_params.vertical_mass == pytest.approx(20.5, abs=0.05)
    # the DAC carries 1 count = 1 N (section 7.1): its scaling gain is 1
    dac = cl.subsystem("vertical_dac")
    np.testing.assert_array_equal(dac.GetSubsystemByName("tau_to_counts").D(), [[1.0], [1.0]])


def test_the_stage_and_the_arm_share_one_vertical_pd():
    """One PD (systems.vertical.make_vertical_pd) in both loops: the same blocks, the same
    gains, in the stage's own loop and the arm's controlled axis."""
    from scara_drake.vertical import build_vertical_loop, step_reference

    stage = build_vertical_loop("pd", step_reference(0.01)).subsystem("pd")
    hold = PointToPoint([0.2, 1.0, -0.5], [0.2, 1.0, -0.5], 1.0, 1.0)
    arm = build_closed_loop(outer_loop="pd", motion=hold, vertical="controlled")
    arm_pd = arm.subsystem("vertical_pd")
    names = sorted(s.get_name() for s in stage.GetSystems())
    assert names == sorted(s.get_name() for s in arm_pd.GetSystems())
    for block in ("pd_law", "lowpass"):
        for m in ("D",) if block == "pd_law" else ("A", "B", "C", "D"):
            np.testing.assert_array_equal(getattr(stage.GetSubsystemByName(block), m)(),
                                          getattr(arm_pd.GetSubsystemByName(block), m)())
