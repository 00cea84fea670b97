"""Review 29: the paths session 25's grid rule and error-level rule left behind.

* ``time_domain_worst_case`` resolved a motion NUMBER on the 1 ms grid before its loops
  (batched or per corner) saw their period: at 500 Hz ``time_domain_worst_case(3,
  sample_rate_hz=500)`` was refused ("time_grid = 0.001 s is not a multiple of the servo
  period 0.002 s ... build the motion with time_grid=0.002") where ``build_closed_loop``
  and ``simulate_corners`` take the number on the 2 ms grid.
* the command line's ``--model-error`` read a file's motion table without the file's
  servo rate: a 4 kHz file with a 0.25 ms grid move (valid, and taken without the flag)
  was refused as off a 1 ms period.
* ``is_real_scalar`` refused a ``decimal.Decimal`` (not a ``numbers.Real``) that
  ``float()`` used to take at worst_case_decoupling, ``perturbed`` and an Arm's error,
  with the message "must be a real fraction (e.g. 0.07), got Decimal('0.07')".
"""

from __future__ import annotations

import math
from decimal import Decimal
from fractions import Fraction

import numpy as np
import pytest

from scara_drake import ScaraParameters, build_closed_loop, simulate
from scara_drake.analysis import worst_case_decoupling, worst_case_model
from scara_drake.batched import simulate_corners
from scara_drake.cli import _parse, build_parser
from scara_drake.cli.options import loop_config
from scara_drake.cli.shared import CliError
from scara_drake.studies.worst_case import time_domain_worst_case
from scara_drake.validators import is_real_scalar

EXT = (0.0, math.pi, math.pi)
OPTS = dict(sample_rate_hz=500.0, delay_s=3e-4, flexible=False)


@pytest.mark.parametrize("batched", [True, False])
def test_the_time_domain_worst_case_plays_a_number_on_its_loops_grid(batched):
    r = time_domain_worst_case(3, error=0.07, corners=1, duration=0.3, batched=batched,
                               executor="serial", **OPTS)
    signs = r.frequency_signs[None, :]
    ref = simulate_corners(3, signs, error=0.07, duration=0.3, **OPTS)
    got = r.corner_max_error_rad[0]
    np.testing.assert_allclose(got, ref.max_error_rad[0], rtol=1e-6)
    model = ScaraParameters.nominal().perturbed(0.07, signs[0])
    d = simulate(build_closed_loop(outer_loop="observer_corrector", motion=3,
                                   model_params=model, **OPTS), 0.3)
    np.testing.assert_allclose(got, np.abs(d.error).max(0), rtol=1e-6)


P2P = ('[motion]\ntype = "PointToPoint"\nq_start = [0.0, 0.0, 0.0]\n'
       'q_end = [0.5, 0.5, 0.5]\nv_max = 10.0\na_max = 10.0\n')


@pytest.mark.parametrize(("rate", "grid"), [(4000, 0.00025), (2000, 0.0015)])
def test_model_error_reads_a_files_motion_at_the_files_rate(tmp_path, rate, grid):
    path = tmp_path / "loop.toml"
    path.write_text(f"[hardware]\nsample_rate_hz = {rate}\ndelay_s = 0.0001\n"
                    f"{P2P}time_grid = {grid}\n")
    plain = loop_config(_parse(build_parser(), ["simulate", "--config", str(path)]))[0]
    cfg = loop_config(_parse(build_parser(), ["simulate", "--config", str(path),
                                              "--model-error", "0.07",
                                              "--model-error-at", "end"]))[0]
    assert cfg.motion.time_grid == plain.motion.time_grid == grid
    np.testing.assert_array_equal(cfg.motion.q_end, plain.motion.q_end)
    assert cfg.model_params == worst_case_model((0.5, 0.5, 0.5), 0.07)


def test_model_error_reads_a_files_motion_at_a_fast_flag_rate_whatever_the_delay(tmp_path):
    """Session 25, after review 29: the file's motion table was re-read with the rate alone,
    so the default 0.21 ms delay lay beyond an 8 kHz period and ``--model-error`` failed
    with "--config: hardware.delay_s must lie in [0, 0.000125) s" although the flags gave
    ``--delay-ms 0.05``; a grid off the flag's period is still refused, named by --config."""
    path = tmp_path / "loop.toml"
    path.write_text(f"{P2P}time_grid = 0.001\n")
    argv = ["simulate", "--config", str(path), "--sample-rate-hz", "8000", "--delay-ms", "0.05"]
    plain = loop_config(_parse(build_parser(), argv))[0]
    cfg = loop_config(_parse(build_parser(), [*argv, "--model-error", "0.07"]))[0]
    assert cfg.motion.time_grid == plain.motion.time_grid == 0.001
    np.testing.assert_array_equal(cfg.motion.q_end, plain.motion.q_end)
    assert cfg.hardware.sample_rate_hz == 8000.0
    assert cfg.model_params == worst_case_model((0.0, 0.0, 0.0), 0.07)
    bad = [*argv[:3], "--sample-rate-hz", "500", "--delay-ms", "0.3", "--model-error", "0.07"]
    with pytest.raises(CliError) as err:
        loop_config(_parse(build_parser(), bad))
    assert str(err.value).startswith("--config: motion.time_grid = 0.001: motion: time_grid "
                                     "= 0.001 s is not a multiple of the servo period 0.002 s")


@pytest.mark.parametrize("value", [Decimal("0.07"), Fraction(7, 100)], ids=repr)
def test_a_decimal_or_fraction_error_level_is_the_floats(value):
    assert is_real_scalar(value)
    assert worst_case_model(EXT, value) == worst_case_model(EXT, 0.07)
    nominal = ScaraParameters.nominal()
    assert nominal.perturbed(value, np.ones(9)) == nominal.perturbed(0.07, np.ones(9))
    assert worst_case_decoupling(value, EXT).margin_db == \
        worst_case_decoupling(0.07, EXT).margin_db


def test_a_decimal_nan_is_refused_by_the_finite_rule():
    with pytest.raises(ValueError, match="^error must be finite and non-negative"):
        worst_case_decoupling(Decimal("NaN"), EXT)
