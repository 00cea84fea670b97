"""calibration.tune_twin returns the 6 dB rule's scale, not its bracket's top (review of
2026-12-24: it bisected on [0.05, 8] x Table I and returned about 8x when the top still met
the rule, as analysis.loops.tune did before its fix)."""

from __future__ import annotations

import pytest

from scara_drake.analysis.loops import CONFIGURATIONS, open_loop, scaled_gains
from scara_drake.calibration import options_for
from scara_drake.calibration.targets import tune_twin
from scara_drake.gains import REPORT_GAINS

#: First modes at the effects' upper bound, nearly without participation: the elbow's PD
#: then meets the rule beyond 8 x Table I's 1.3 Hz.
STIFF = {f"{k}_{n}": v for n in ("shoulder", "elbow", "wrist")
         for k, v in (("mode_hz", 150.0), ("mode_part", -0.02))}


def _worst_peak(gains, opts) -> float:
    """The elbow's sensitivity peak over Table I's four configurations by open_loop (its
    own grid and peak refinement; the twin's plant, decoupler model and modes)."""
    return max(open_loop(q, outer_loop="pd", gains=gains, plant_params=opts["plant_params"],
                         model_params=opts["model_params"], flexible=opts["flexible"]
                         ).joints[1].margins.sensitivity_peak_db
               for q in CONFIGURATIONS.values())


def test_a_bracket_top_that_meets_the_rule_is_widened():
    out = tune_twin("pd", STIFF)
    base = REPORT_GAINS["pd"]
    scale = out["elbow.wd"] / base.wd_hz[1]
    assert scale > 8.0                        # the old bracket's top
    opts = options_for(STIFF)
    # the elbow's amplifier Ktau2dac is at its start, the controller's 283: no gain error to
    # add to open_loop's elbow loop (the decoupled joints: the other joints' gains do not
    # enter it)
    assert opts["ktau2dac_amplifier"][1] == pytest.approx(283.0)
    at = _worst_peak(scaled_gains("pd", base, 1, scale), opts)
    above = _worst_peak(scaled_gains("pd", base, 1, scale * 1.02), opts)
    assert at <= 6.0 + 0.02 and above > 6.0   # the bisection's 0.5 % step, read on another grid
    assert at == pytest.approx(6.0, abs=0.15)
