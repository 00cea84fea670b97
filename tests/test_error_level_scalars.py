"""App. G's model error level is one rule everywhere (session 25): a real scalar in [0, 1),
numpy scalars and 0-d arrays included (what ``np.mean`` or ``np.asarray(0.07)`` give), not
a bool, text or a sequence. Until then ``worst_case_model`` took np.array(0.07) while
``time_domain_worst_case`` refused it, and ``worst_case_decoupling`` took the text "0.07"
(float() reads it) and False (as 0 %) while the time-domain functions refused both."""

from __future__ import annotations

import math
import re

import numpy as np
import pytest

from scara_drake.analysis import worst_case_decoupling, worst_case_model
from scara_drake.batched import simulate_corners
from scara_drake.studies.worst_case import time_domain_worst_case
from scara_drake.validators import is_real_scalar

EXT = (0.0, math.pi, math.pi)
SCALARS = [0.07, 0, np.float32(0.07), np.float16(0.15), np.int64(0), np.array(0.07),
           np.array(0, dtype=np.int32), np.array(0, dtype=np.uint8), np.uint16(0)]
NOT_SCALARS = [True, False, np.bool_(True), "0.07", b"0.07", None, [0.07], (0.07,),
               np.array([0.07]), np.array(0.07 + 0j), 0.07 + 0j, np.array("0.07"),
               [[0.07], [0.07, 0.07]], np.array(True), np.array(0.07, dtype=object)]


@pytest.mark.parametrize("value", SCALARS, ids=repr)
def test_a_real_scalar_is_one(value):
    assert is_real_scalar(value)


@pytest.mark.parametrize("value", NOT_SCALARS, ids=repr)
def test_what_is_no_real_scalar(value):
    assert not is_real_scalar(value)


@pytest.mark.parametrize("error", [np.array(0.07), np.float32(0.07)], ids=repr)
def test_a_0d_error_level_gives_the_same_model_and_passes_every_entry(error):
    # the model of the 0-d array is the float's, bit for bit (float32's own rounding aside)
    assert worst_case_model(EXT, error) == worst_case_model(EXT, float(error))
    with pytest.raises(ValueError, match="^outer_loop must be a decoupled structure"):
        time_domain_worst_case(1, error=error, outer_loop="decentralized")
    with pytest.raises(ValueError, match="^with error=, models must be an"):
        simulate_corners(1, np.zeros((2, 8)), error=error)
    a = worst_case_decoupling(error, EXT)
    b = worst_case_decoupling(float(error), EXT)
    assert a.margin_db == b.margin_db


@pytest.mark.parametrize("bad", ["0.07", False, True, np.array([0.07]), [0.07], None],
                         ids=repr)
def test_text_bools_and_sequences_are_refused_by_every_entry(bad):
    for call in (lambda: worst_case_decoupling(bad, EXT), lambda: worst_case_model(EXT, bad)):
        with pytest.raises(ValueError, match=r"^error must be a real fraction \(e\.g\. 0\.07\), "
                                             r"got "):
            call()
    with pytest.raises(ValueError, match=r"^error must be a fraction in \[0, 1\)"):
        time_domain_worst_case(1, error=bad)


@pytest.mark.parametrize(("bad", "rule"), [(math.nan, "finite and non-negative"),
                                           (np.array(math.nan), "finite and non-negative"),
                                           (-0.01, "finite and non-negative"),
                                           (1.0, "< 1"), (np.array(1.5), "< 1")], ids=repr)
def test_a_number_out_of_range_is_named_with_its_rule(bad, rule):
    with pytest.raises(ValueError, match=rf"^error must be {re.escape(rule)}"):
        worst_case_decoupling(bad, EXT)


def test_the_parameter_sets_perturbation_takes_the_same_scalars():
    from scara_drake import ScaraParameters

    p = ScaraParameters.nominal()
    signs = np.ones(9)
    assert p.perturbed(np.array(0.07), signs) == p.perturbed(0.07, signs)
    for bad in ("0.07", True, [0.07], np.array([0.07])):
        with pytest.raises(ValueError, match=r"^fraction must be a real number, got "):
            p.perturbed(bad, signs)


def test_an_arm_from_a_file_takes_the_same_scalars():
    from scara_drake import default_sdf_path
    from scara_drake.arm import load_arm

    arm = load_arm(default_sdf_path(), joints=("shoulder", "elbow", "wrist"))
    signs = np.ones(len(arm.uncertain_parameters))
    np.testing.assert_array_equal(arm.corner_parameters(np.array(0.07), signs),
                                  arm.corner_parameters(0.07, signs))
    for bad in ("0.07", True, [0.07]):
        with pytest.raises(ValueError, match=r"^error must be a real number, got "):
            arm.corner_parameters(bad, signs)


def test_the_testing_assertions_take_the_same_scalars():
    from scara_drake.testing import assert_decoupled

    assert_decoupled(EXT, error=np.array(0.07), margin_db=np.array(7.0))   # 7.34 dB there
    with pytest.raises(AssertionError) as fail:
        assert_decoupled(EXT, error=np.array(0.07), margin_db=np.array(30.0))
    with pytest.raises(AssertionError) as same:
        assert_decoupled(EXT, error=0.07, margin_db=30.0)
    assert str(fail.value) == str(same.value)
    for bad in ("0.07", True, [0.07]):
        with pytest.raises(ValueError, match=r"^error must be a number, got "):
            assert_decoupled(EXT, error=bad)


def test_the_testing_assertions_name_a_bad_number_with_its_rule():
    from scara_drake.testing import assert_decoupled, assert_loop_margins

    assert_decoupled(EXT, error=0.07, margin_db=-5.0)        # a margin bound may be negative
    for bad in (math.nan, math.inf, np.array(math.nan)):
        with pytest.raises(ValueError) as err:
            assert_decoupled(EXT, error=0.07, margin_db=bad)
        assert str(err.value) == f"margin_db must be a finite number, got {bad!r}"
    for bad in (0, 0.0, -1.0, np.float64(-2.0)):
        with pytest.raises(ValueError) as err:
            assert_loop_margins(EXT, outer_loop="pd", sensitivity_peak_db=bad)
        assert str(err.value) == f"sensitivity_peak_db must be a positive number, got {bad!r}"
