"""The inner-loop registry: names, ports, scalar conversion, errors, and the linearised
sampled loops of every law (stability with the nominal plant, App. G cross-check)."""

from __future__ import annotations

import numpy as np
import pytest

from scara_drake.analysis.decoupling import REPORT_CONFIGURATIONS, worst_case_decoupling
from scara_drake.analysis.inner_loops import inner_loop_margins, inner_loop_model
from scara_drake.gains import OuterLoopGains
from scara_drake.systems.actuators import DEFAULT_MOTOR
from scara_drake.systems.inner_loops import (
    INNER_LOOP_NAMES,
    INNER_LOOPS,
    inner_loop_output,
    make_inner_loop,
    set_inner_loop_model,
)
from scara_drake.systems.lssvm import excitation_data, fit_lssvm

GAINS = OuterLoopGains(wd_hz=(10.0, 10.0, 10.0))
ALLOWED_INPUTS = {"q", "qd", "q_ref", "qd_ref", "qdd_ref", "u", "current"}


@pytest.fixture(scope="module")
def opts():
    from scara_drake import ScaraParameters

    model = fit_lssvm(excitation_data(ScaraParameters.nominal(), n_samples=300, seed=3),
                      sigmas=(20.0,), gammas=(1e9,))
    return {"lssvm": {"model": model}}


def test_registry_names_and_unknown_name(nominal):
    assert set(INNER_LOOPS) == {"computed_torque", "adaptive_computed_torque", "passivity",
                                "adaptive_passivity", "lssvm", "motor_dynamics"}
    with pytest.raises(ValueError, match="unknown inner loop 'sliding_mode'"):
        make_inner_loop("sliding_mode", nominal, gains=GAINS)
    with pytest.raises(ValueError, match="OuterLoopGains"):
        make_inner_loop("passivity", nominal, gains=None)


@pytest.mark.parametrize("name", INNER_LOOP_NAMES)
def test_every_law_is_a_named_scalar_convertible_system(name, nominal, opts):
    law = make_inner_loop(name, nominal, gains=GAINS, **opts.get(name, {}))
    assert law.get_name() == "decoupler"
    inputs = {law.get_input_port(i).get_name() for i in range(law.num_input_ports())}
    assert inputs <= ALLOWED_INPUTS and {"q", "qd"} <= inputs
    assert inner_loop_output(law) == ("voltage" if name == "motor_dynamics" else "tau")
    assert law.HasOutputPort("bps_estimate") == name.startswith("adaptive")
    assert law.ToAutoDiffXdMaybe() is not None


@pytest.mark.parametrize("name", INNER_LOOP_NAMES)
def test_every_law_stabilises_the_nominal_sampled_arm(name, nominal, opts):
    """Linearised sampled loop (hold, 5/24 ms delay, exact state feedback, perfect model) at
    the four configurations of Table G.1: every eigenvalue inside the unit circle, except
    the adaptive estimates' pure integrators (eigenvalue 1, uncoupled at rest: six)."""
    motor = DEFAULT_MOTOR if name == "motor_dynamics" else None
    for q in REPORT_CONFIGURATIONS.values():
        law = make_inner_loop(name, nominal, gains=GAINS, **opts.get(name, {}))
        lin = inner_loop_model(law, q, plant_params=nominal, gains=GAINS, motor=motor)
        eig = np.linalg.eigvals(lin.A)
        unit = np.abs(eig - 1.0) < 1e-9
        assert unit.sum() == (6 if name.startswith("adaptive") else 0)
        assert np.abs(eig[~unit]).max() < 0.999, (name, q)


def test_open_loop_margin_is_app_g_and_closed_loop_margins(nominal):
    """The open-loop margin of computed torque from the sampled loop equals App. G's
    continuous-time worst case (7 %, extended, 7.3 dB: eq. G's M^-1 M_hat); with a perfect
    model computed torque decouples the closed loop exactly (> 150 dB), the passivity law,
    whose damping K_D acts per joint, does not (the sampled loop's tracking error couples
    through M^-1: below 60 dB)."""
    q = REPORT_CONFIGURATIONS["extended [pi pi pi]"]
    wc = worst_case_decoupling(0.07, q, check_interior=False, executor="serial")
    model = nominal.perturbed(0.07, wc.signs)
    m = inner_loop_margins(lambda: make_inner_loop("computed_torque", model, gains=GAINS), q,
                           plant_params=nominal, gains=GAINS)
    assert m.open_loop.min() == pytest.approx(wc.margin_db, abs=0.05)
    perfect = {name: inner_loop_margins(lambda n=name: make_inner_loop(n, nominal, gains=GAINS),
                                        q, plant_params=nominal, gains=GAINS)
               for name in ("computed_torque", "passivity")}
    assert perfect["computed_torque"].worst > 150
    assert perfect["passivity"].worst < 60 and perfect["passivity"].open_loop is None


def test_set_model_equals_building_with_it(nominal):
    """A law built with the nominal model and given the 7 % model in its context computes
    the same command as one built with the 7 % model (one system serves every corner:
    Python systems in pydrake diagrams are never freed, Drake #22515)."""
    other = nominal.perturbed(0.07, np.ones(9))
    vals = dict(q=[0.3, 2.0, 1.0], qd=[1.0, 0.5, -0.5], q_ref=[0.31, 2.0, 1.0],
                qd_ref=[1.0, 0.6, -0.5], qdd_ref=[2.0, -1.0, 3.0], u=[2.0, -1.0, 3.0],
                current=[0.5, 0.2, 0.1])
    for name, o in (("passivity", {}), ("adaptive_passivity", {}),
                    ("adaptive_computed_torque", {}), ("motor_dynamics", {}),
                    ("computed_torque", {"backend": "bps"})):
        out = []
        for model, set_to in ((nominal, other), (other, None)):
            law = make_inner_loop(name, model, gains=GAINS, **o)
            ctx = law.CreateDefaultContext()
            for i in range(law.num_input_ports()):
                port = law.get_input_port(i)
                port.FixValue(ctx, vals[port.get_name()])
            before = law.get_output_port(0).Eval(ctx).copy()
            if set_to is not None:
                set_inner_loop_model(law, ctx, set_to)
                assert not np.allclose(before, law.get_output_port(0).Eval(ctx))
            out.append(law.get_output_port(0).Eval(ctx))
        np.testing.assert_allclose(out[0], out[1], rtol=1e-12, err_msg=name)
    with pytest.raises(ValueError, match="no settable model"):
        set_inner_loop_model(make_inner_loop("computed_torque", nominal, gains=GAINS),
                             None, other)


@pytest.mark.filterwarnings("error::RuntimeWarning")
@pytest.mark.parametrize("name", INNER_LOOP_NAMES + ("computed_torque_bps",))
def test_every_output_follows_every_input_state_and_parameter_change(name, nominal, opts):
    """Each law declares what its outputs read (so that Build() needs no symbolic probe,
    whose numpy warnings users used to see): an output cached in a context must be
    recomputed after any input, state or parameter change. After each change the cached
    context gives what a fresh context with the same values gives; building the law
    raises no RuntimeWarning."""
    law_name, extra = (("computed_torque", {"backend": "bps"}) if name == "computed_torque_bps"
                       else (name, opts.get(name, {})))
    law = make_inner_loop(law_name, nominal, gains=GAINS, **extra)
    rng = np.random.default_rng(7)
    ctx = law.CreateDefaultContext()
    values = {}

    def fix(k):
        port = law.get_input_port(k)
        values[k] = rng.uniform(-2.0, 2.0, port.size()) + (1.0 if port.size() == 3 else 0.0)
        if port.get_name() == "bps":
            values[k] = nominal.bps() * rng.uniform(0.9, 1.1, 6)
        port.FixValue(ctx, values[k])

    def outputs(c):
        return [law.get_output_port(j).Eval(c).copy() for j in range(law.num_output_ports())]

    def check(what):
        fresh = law.CreateDefaultContext()
        fresh.SetTimeStateAndParametersFrom(ctx)
        for k, v in values.items():
            law.get_input_port(k).FixValue(fresh, v)
        for got, want in zip(outputs(ctx), outputs(fresh), strict=True):
            np.testing.assert_allclose(got, want, rtol=1e-13, atol=1e-13,
                                       err_msg=f"{name}: stale output after {what}")

    for k in range(law.num_input_ports()):
        fix(k)
    first = outputs(ctx)
    for k in range(law.num_input_ports()):
        fix(k)
        check(f"input {law.get_input_port(k).get_name()!r}")
    if ctx.num_discrete_state_groups():
        xd = ctx.get_mutable_discrete_state_vector()
        xd.SetFromVector(xd.CopyToVector() * 1.05 + 0.01)
        check("a discrete state change")
    for i in range(ctx.num_numeric_parameter_groups()):
        p = ctx.get_mutable_numeric_parameter(i)
        p.SetFromVector(p.CopyToVector() * 1.1)
        check(f"numeric parameter {i}")
    # and the changes did change the outputs (the checks above compare real values)
    assert any(not np.allclose(a, b) for a, b in zip(first, outputs(ctx), strict=True))
