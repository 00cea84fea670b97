"""Survivor tests of loop_config.py's fused refusal of a wiring function (review 24,
docs/mutation.md)."""

from __future__ import annotations

import pytest

from scara_drake.loop_config import LoopConfig

_RULE = ("needs one of the built-in outer loops ('pd', 'pd_lowpass', 'observer_corrector', "
         "'decentralized') (it compiles their blocks into one LinearSystem), not the wiring "
         "function {!r}: build it with fused=False")


def _my_wiring(builder, *, gains, period, q_meas, q_ref, qd_ref, qdd_ref):
    raise AssertionError("never wired")


class _Wiring:
    def __call__(self, builder, **kw):
        raise AssertionError("never wired")


def _refusal(outer_loop):
    with pytest.raises(ValueError) as err:
        LoopConfig(outer_loop=outer_loop, fused=True)
    return str(err.value)


def test_fused_with_a_wiring_function_is_refused_in_full():
    assert _refusal(_my_wiring) == "fused=True " + _RULE.format("_my_wiring")


def test_fused_with_a_callable_object_names_its_type():
    """A callable instance has no __name__ (or an empty one): its type names it."""
    assert _refusal(_Wiring()) == "fused=True " + _RULE.format("_Wiring")
    nameless = _Wiring()
    nameless.__name__ = ""
    assert _refusal(nameless) == "fused=True " + _RULE.format("_Wiring")


def test_a_wiring_function_without_fused_is_accepted():
    assert LoopConfig(outer_loop=_my_wiring).outer_loop is _my_wiring


@pytest.mark.parametrize(("kw", "name", "value", "message"), [
    ({"error_bound_rad": -1.0}, "error_bound_rad", -1.0,
     "error_bound_rad must be positive, got -1.0"),
    ({"error_bound_rad": 0.0}, "error_bound_rad", 0.0, "error_bound_rad must be positive, got 0.0"),
    ({"joint_stiffness": 3}, "joint_stiffness", "int",
     "joint_stiffness must be a JointStiffness or None, got int"),
    ({"joint_friction": 3}, "joint_friction", "int",
     "joint_friction must be a JointFriction or None, got int"),
    ({"decoupler_friction": "x"}, "decoupler_friction", "str",
     "decoupler_friction must be a JointFriction or None, got str"),
    ({"plant_params": 3}, "plant_params", "int", "plant_params must be a ScaraParameters, got int"),
    ({"flexible": 3}, "flexible", 3, "flexible must be True, False or a FlexibleModel, got 3"),
])
def test_the_scara_configs_field_refusals_in_full(kw, name, value, message):
    """Each refusal names its field and the bad value (a type's name where the type is the
    rule), in FieldError's attributes and its whole text."""
    from scara_drake.loop_config import FieldError

    with pytest.raises(FieldError) as err:
        LoopConfig(**kw)
    assert str(err.value) == message
    assert (err.value.name, err.value.value) == (name, value)
