"""A period, rate or delay given as text ("1e-3") or a bool is refused with a ValueError
naming the value, at every public builder that takes one, as systems.hardware.check_period
refuses it (float() would take the string: a value read from a text field silently worked
in one place while failing in the next)."""

from __future__ import annotations

import numpy as np
import pytest

from scara_drake.export import controller_coefficients
from scara_drake.lti import LinearModel, sampled_plant, sampled_read_ahead
from scara_drake.systems.arm_blocks import ArmHardware
from scara_drake.systems.flexible import default_flexible_model, make_flexible
from scara_drake.systems.vertical import check_number
from scara_drake.vertical import build_vertical_loop, step_reference

BAD = ["1e-3", b"1e-3", True, False]
PLANT = LinearModel(np.zeros((2, 2)) + np.diag([1.0], 1), np.array([[0.0], [1.0]]),
                    np.array([[1.0, 0.0]]), np.zeros((1, 1)))


@pytest.mark.parametrize("bad", BAD)
def test_make_flexible(bad):
    fm = default_flexible_model()
    with pytest.raises(ValueError, match=f"period must be a positive number of seconds, "
                                         f"got {bad!r}".replace("(", r"\(")):
        make_flexible(fm, bad)
    with pytest.raises(ValueError, match=f"delay_s.*got {bad!r}"):
        make_flexible(fm, 1e-3, delay_s=bad)


@pytest.mark.parametrize("bad", BAD)
def test_lti_hold(bad):
    with pytest.raises(ValueError, match=f"period must be a positive number of seconds, "
                                         f"got {bad!r}"):
        sampled_read_ahead(PLANT, bad)
    with pytest.raises(ValueError, match=f"delay_s.*got {bad!r}"):
        sampled_read_ahead(PLANT, 1e-3, bad)
    with pytest.raises(ValueError, match=f"period={bad!r}"):
        sampled_plant(PLANT, bad)
    with pytest.raises(ValueError, match=f"delay_s={bad!r}"):
        sampled_plant(PLANT, 1e-3, bad)


def test_the_numbers_still_work():
    fm = default_flexible_model()
    a = make_flexible(fm, 1e-3, delay_s=2e-4)
    b = make_flexible(fm, np.float64(1e-3), delay_s=np.float32(2e-4))
    assert a.time_period() == b.time_period() == 1e-3
    np.testing.assert_allclose(a.A(), b.A(), rtol=1e-6)
    assert sampled_plant(PLANT, 1e-3).dt == sampled_plant(PLANT, np.float64(1e-3)).dt


@pytest.mark.parametrize("bad", ["4000", True])
def test_export_sample_rate(bad):
    with pytest.raises(ValueError, match=f"sample_rate_hz must be a positive number, got "
                                         f"{bad!r}"):
        controller_coefficients("pd", sample_rate_hz=bad)


@pytest.mark.parametrize("field, bad", [("servo_rate_hz", "1000"), ("servo_rate_hz", True),
                                        ("delay_s", "1e-4"), ("delay_s", False)])
def test_arm_hardware(field, bad):
    with pytest.raises(ValueError, match=f"{field} must .*got {bad!r}"):
        ArmHardware(**{field: bad})


@pytest.mark.parametrize("field, bad", [("sample_rate_hz", "1000"), ("delay_s", "1e-4"),
                                        ("delay_s", True)])
def test_vertical_loop(field, bad):
    with pytest.raises(ValueError, match=f"{field} must be a number, got {bad!r}"):
        build_vertical_loop("pd", step_reference(0.01), **{field: bad})


def test_vertical_check_number_refuses_text():
    with pytest.raises(ValueError, match="lam must be a number, got '10'"):
        check_number("lam", "10", positive=True)
    assert check_number("lam", np.float32(10.0), positive=True) == 10.0


# -- the vertical axis's sample: a delay of a period or more refused as make_delay does -----
def _slider_builder():
    from pydrake.multibody.plant import MultibodyPlant
    from pydrake.multibody.tree import PrismaticJoint, SpatialInertia
    from pydrake.systems.framework import DiagramBuilder

    plant = MultibodyPlant(0.0)
    body = plant.AddRigidBody("carriage", SpatialInertia.SolidBoxWithMass(1.0, 0.1, 0.1, 0.1))
    plant.AddJoint(PrismaticJoint("z", plant.world_frame(), body.body_frame(), [0, 0, 1]))
    plant.Finalize()
    b = DiagramBuilder()
    b.AddSystem(plant)
    return b, plant


@pytest.mark.parametrize("tc, period", [(1e-3, 1e-3), (1.5e-3, 1e-3), (2e-3, 2e-3),
                                        (5e-4, 5e-4)])
def test_axis_sample_refuses_a_delay_of_a_period_or_more(tc, period):
    from scara_drake.systems.stages import add_axis_sample

    b, plant = _slider_builder()
    with pytest.raises(ValueError) as info:
        add_axis_sample(b, plant, q_index=0, v_index=0, delay_s=tc, period=period)
    assert str(info.value) == (
        f"delay_s = {tc:g} s must lie below the servo period = {period:g} s: the read-back "
        "z - Tc z' + Tc^2/2 z'' assumes the force held over the last period (a delay of a "
        "period or more is not supported)")


@pytest.mark.parametrize("bad", [-1e-4, float("nan"), "1e-4", True, None])
def test_axis_sample_refuses_what_is_no_delay(bad):
    from scara_drake.systems.stages import add_axis_sample

    b, plant = _slider_builder()
    with pytest.raises(ValueError, match=r"delay_s must be a non-negative number of seconds, "
                                         rf"got {bad!r}"):
        add_axis_sample(b, plant, q_index=0, v_index=0, delay_s=bad, period=1e-3)
    with pytest.raises(ValueError, match="period must be a positive number of seconds"):
        add_axis_sample(b, plant, q_index=0, v_index=0, delay_s=0.0, period="1e-3")


def test_axis_sample_below_a_period_is_built():
    from scara_drake.systems.stages import add_axis_sample

    b, plant = _slider_builder()
    ports = add_axis_sample(b, plant, q_index=0, v_index=0, delay_s=4.99e-4, period=5e-4)
    assert set(ports) == {"z_measured", "z_true", "zd_true"}


def test_vertical_builders_refuse_a_delay_of_a_period():
    """build_vertical_loop (ch. 7) and the arm's vertical axis (build_closed_loop) at 2 kHz:
    0.5 ms is one period."""
    import scara_drake as sd

    with pytest.raises(ValueError, match=r"delay_s must lie in \[0, 0.0005\) s"):
        build_vertical_loop("pd", step_reference(0.01), sample_rate_hz=2000.0, delay_s=5e-4)
    with pytest.raises(ValueError, match=r"delay_s"):
        sd.build_closed_loop(outer_loop="pd", motion=1, sample_rate_hz=2000.0, delay_s=5e-4)


@pytest.mark.parametrize("kw, msg", [
    (dict(sample_rate_hz="1000"), "sample_rate_hz must be positive, got '1000'"),
    (dict(sample_rate_hz=True), "sample_rate_hz must be positive, got True"),
    (dict(delay_s="2e-4"), r"delay_s must lie in \[0, period = 0.001 s\), got '2e-4'"),
    (dict(delay_s=True), r"delay_s must lie in \[0, period = 0.001 s\), got True"),
    (dict(delay_s=1e-3), r"delay_s must lie in \[0, period = 0.001 s\), got 0.001"),
])
def test_open_loop_refuses_text_rates_and_delays(kw, msg):
    from scara_drake.analysis import CONFIGURATIONS, open_loop

    with pytest.raises(ValueError, match=msg):
        open_loop(CONFIGURATIONS["extended"], outer_loop="pd", freqs_hz=[1.0, 10.0], **kw)
