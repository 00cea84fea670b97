"""Tests for the surviving mutants of scara_drake/vertical.py's build_vertical_loop (issue 26,
docs/mutation.md).

Kept apart from the module's other test files (created empty before the builder's first
mutmut run) so that adding tests here re-tests only the survivors.
"""

from __future__ import annotations

import numpy as np
import pytest

from scara_drake.constants import VERTICAL_M_PER_COUNT
from scara_drake.vertical import FrictionModel, build_vertical_loop, step_reference

M = 20.5          # the stage's moved mass [kg] (ch. 7)
T = 1e-3          # the servo period [s]


def test_the_default_loop_is_section_7_3s_mrac_design():
    # section 7.3's simulation: lambda = 10 1/s, gamma = 30 on the mass only
    loop = build_vertical_loop("mrac", step_reference(0.01), log=False)
    assert loop.lam == 10.0
    np.testing.assert_array_equal(loop.gamma, [30.0, 0.0, 0.0])
    assert loop.moved_mass_kg == pytest.approx(M, rel=1e-12)


def test_default_encoder_noise_is_the_first_draws_of_seed_0_in_counts():
    # sample n of the noise is the n-th draw of numpy.random.default_rng(seed), seed 0 by
    # default, scaled by the standard deviation in counts of 0.444 um
    sigma = 3.0
    expected = sigma * VERTICAL_M_PER_COUNT * np.random.default_rng(0).standard_normal(8)
    for loop in (build_vertical_loop("pd", step_reference(0.0), encoder_noise_counts=sigma,
                                     log=False),
                 build_vertical_loop("pd", step_reference(0.0), encoder_noise_counts=sigma,
                                     seed=0, log=False)):
        noise = loop.subsystem("encoder_noise")
        ctx = noise.CreateDefaultContext()
        got = []
        for n in range(8):
            ctx.SetTime(n * T)
            got.append(noise.get_output_port(0).Eval(ctx)[0])
        np.testing.assert_allclose(got, expected, rtol=1e-12, atol=0.0)


@pytest.mark.parametrize(("kwargs", "name"), [
    (dict(lam=0.0), "lam"), (dict(lam=-10.0), "lam"),
    (dict(payload_kg=-0.2), "payload_kg"), (dict(quantize="yes"), "quantize"),
    (dict(encoder_noise_counts=-1.0), "encoder_noise_counts"),
    (dict(model_friction=(100.0, 1200.0)), "model_friction"),
])
def test_a_pd_loop_refuses_bad_inputs_naming_the_value_first(kwargs, name):
    # the PD does not use lam, yet a negative or zero gain is refused whatever the controller
    with pytest.raises(ValueError, match=f"^{name} "):
        build_vertical_loop("pd", step_reference(0.0), log=False, **kwargs)


def test_a_refused_friction_model_or_arm_names_the_type_given():
    with pytest.raises(ValueError, match=r"^model_friction must be a FrictionModel, got tuple$"):
        build_vertical_loop("pd", step_reference(0.0), model_friction=(100.0, 1200.0))
    with pytest.raises(ValueError, match=r"^plant_params must be ScaraParameters, got dict$"):
        build_vertical_loop("pd", step_reference(0.0), plant_params={"m3": 1.0})


@pytest.mark.parametrize("payload", [0.0, 0.5])
def test_stiction_stops_the_axis_within_the_given_stick_time(payload):
    # eq. 7.2 with stiction (systems.vertical.make_friction): inside the stick band
    # |v| <= fs tau / m, friction supplies f_drive + m v / tau (the force that stops the axis
    # within tau); outside it, the sliding law fc + fv |v| against the motion
    tau, fs, fv = 0.01, 100.0, 1200.0
    m = M + payload
    loop = build_vertical_loop("pd", step_reference(0.0), stiction=True, stick_time_s=tau,
                               payload_kg=payload, log=False)
    friction = loop.subsystem("friction")
    ctx = friction.CreateDefaultContext()

    def force(v, f_drive):
        friction.GetInputPort("v").FixValue(ctx, [v])
        friction.GetInputPort("f_drive").FixValue(ctx, [f_drive])
        return friction.GetOutputPort("force").Eval(ctx)[0]

    v_band = fs * tau / m                        # 0.049 m/s (20.5 kg), 0.048 m/s (21 kg)
    assert force(0.02, 10.0) == pytest.approx(-(10.0 + m * 0.02 / tau), rel=1e-12)
    assert force(-0.02, -10.0) == pytest.approx(10.0 + m * 0.02 / tau, rel=1e-12)
    v_out = 1.05 * v_band
    assert force(v_out, 0.0) == pytest.approx(-(fs + fv * v_out), rel=1e-12)
    # a push the static force cannot hold slides the resting axis
    assert force(0.0, 150.0) == pytest.approx(-fs, rel=1e-12)
    assert FrictionModel().static_force == fs
