"""Tests for survivors of scara_drake/cli/options.py found after its tests file was recorded
by mutmut (issue 26, docs/mutation.md): kept apart so that writing them reset no verdict."""

from __future__ import annotations

import pytest

from scara_drake.cli import _parse, build_parser
from scara_drake.cli.options import loop_config
from scara_drake.cli.shared import CliError


def test_a_payload_that_rounds_the_link_inertia_away_is_refused_by_its_option():
    # eq. G.3: I3p = I3 + m3 L3^2 + mp Lp^2 - m3p L3p^2 is lost to rounding for a 1e20 kg
    # payload; ScaraParameters refuses the zero inertia and --payload is blamed for it
    args = _parse(build_parser(), ["simulate", "--payload", "1e20"])
    with pytest.raises(CliError) as err:
        loop_config(args)
    msg = str(err.value)
    assert msg.startswith("--payload: ") and "I3" in msg and "\n" not in msg
