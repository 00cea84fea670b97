"""ArmGains refuses what is not numbers by the field's name and the value given.

Found by the mutation work of issue 26: None, text or a table in a per-joint field raised
numpy's or float()'s TypeError ("float() argument must be ... not 'NoneType'") naming no
field, and ``wd_hz=None`` read as NaN ("got array([nan])").
"""

from __future__ import annotations

import pytest

from scara_drake.systems.arm_blocks import ArmGains

BASE = {"wd_hz": (10.0, 12.0), "zeta": (0.7, 0.8)}
FIELDS = ("zeta", "lowpass_hz", "lowpass_damping", "observer_hz", "observer_damping",
          "corrector_hz", "corrector_damping")


@pytest.mark.parametrize("field", FIELDS)
@pytest.mark.parametrize("bad", ["0.7", {"shoulder": 1.0}, object(), [1.0, None]])
def test_a_per_joint_field_that_is_not_numbers_is_named(field, bad):
    with pytest.raises(ValueError) as err:
        ArmGains(**dict(BASE, **{field: bad}))
    text = str(err.value)
    assert text.startswith(f"{field} must be a positive number or 2 positive numbers, got ")
    assert text.endswith(repr(bad))


@pytest.mark.parametrize("field", ["zeta", "lowpass_damping", "observer_damping",
                                   "corrector_damping"])
def test_none_is_refused_where_the_field_has_no_unset_state(field):
    with pytest.raises(ValueError, match=rf"^{field} must be a positive number .* got None$"):
        ArmGains(**dict(BASE, **{field: None}))


@pytest.mark.parametrize("bad", [None, "10", {"j1": 10.0}])
def test_wd_hz_that_is_not_numbers_is_named(bad):
    with pytest.raises(ValueError, match=r"^wd_hz must be a positive number or one per joint"):
        ArmGains(**dict(BASE, wd_hz=bad))


def test_numbers_are_taken_per_joint_or_for_every_joint():
    g = ArmGains(wd_hz=(10.0, 12.0), zeta=0.7, lowpass_hz=[50.0, 60.0], observer_hz=None)
    assert g.zeta == (0.7, 0.7) and g.lowpass_hz == (50.0, 60.0) and g.observer_hz is None
    assert ArmGains(wd_hz=5, zeta=1).wd_hz == (5.0,)
