"""Survivor tests of sim_record.py's mutation run (docs/mutation.md)."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from scara_drake.sim_record import before_first_stop, derived_signals


def _loop(q_limit=1.0, bound=0.5):
    return SimpleNamespace(plant_params=SimpleNamespace(q_limit=q_limit),
                           options=SimpleNamespace(error_bound_rad=bound))


def _sig(q_true, q_ref, q):
    return {"q_true": np.array(q_true, dtype=float), "q_ref": np.array(q_ref, dtype=float),
            "q": np.array(q, dtype=float)}


def test_a_record_without_a_stop_keeps_every_sample_as_a_bool_mask():
    """No stopper and no error beyond the bound: every one of the t.size samples, a bool
    mask that a keep mask can be and-ed with."""
    t = np.array([0.0, 1.0, 2.0])
    sig = _sig([[0.1, 0, 0]] * 3, [[0.2, 0, 0]] * 3, [[0.1, 0, 0]] * 3)
    keep = before_first_stop(_loop(), t, sig)
    assert keep.dtype == bool and keep.shape == (3,)
    assert keep.tolist() == [True, True, True]
    assert (np.ones(3, dtype=bool) & keep).tolist() == [True, True, True]


def test_a_sample_exactly_at_the_stopper_is_the_first_stop():
    """|q_true| >= q_limit: a sample exactly at q_limit is at the stopper (kept, the rest cut)."""
    t = np.arange(4.0)
    sig = _sig([[0, 0, 0], [0, -1.0, 0], [0, 2.0, 0], [0, 3.0, 0]], np.zeros((4, 3)),
               np.zeros((4, 3)))
    assert before_first_stop(_loop(q_limit=1.0), t, sig).tolist() == [True, True, False, False]


def test_an_error_exactly_at_the_bound_is_no_stop_one_beyond_it_is():
    """|q_ref - q| > error_bound_rad: exactly 0.5 rad is inside, 0.75 rad beyond."""
    t = np.arange(4.0)
    q_ref = [[0, 0, 0], [0, 0, 0.5], [0, 0, 0.75], [0, 0, 0.75]]
    sig = _sig(np.zeros((4, 3)), q_ref, np.zeros((4, 3)))
    assert before_first_stop(_loop(bound=0.5), t, sig).tolist() == [True, True, True, False]


@pytest.mark.parametrize("cfg", [None, SimpleNamespace(actuators=SimpleNamespace(
    kind="ideal", motor=None))])
def test_an_ideal_amplifiers_torque_is_counts_over_ktau2dac_even_with_a_current_signal(cfg):
    """Only section 3.3's DC motors give tau = K_t i; without them (no config, or the ideal
    amplifier) tau = dac_counts / Ktau2dac_amplifier even when a 'current' signal is logged."""
    loop = SimpleNamespace(options=SimpleNamespace(
        quantize=False, ktau2dac_amplifier=(2.0, 4.0, 8.0), ktau2dac_controller=(1.0, 1.0, 1.0)),
        config=cfg)
    sig = {"dac_counts": np.array([[2.0, 2.0, 2.0]]), "current": np.array([[9.0, 9.0, 9.0]])}
    out = derived_signals(loop, sig)
    assert out["tau"].tolist() == [[1.0, 0.5, 0.25]]
    assert set(out) == {"tau"}
