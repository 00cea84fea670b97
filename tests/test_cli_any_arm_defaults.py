"""``--arm FILE`` without ``--q`` / ``--move``: the default configuration inside every joint's
range and the default move in each joint's own unit; a bad ``--delay-ms`` named (issue 26:
three defects found by the survivors of scara_drake/cli/any_arm.py's mutation run,
docs/mutation.md).

Yardsticks: the files' own limits (a range [0.5 rad, inf) and (-inf, -0.2 rad] written
into sdf/two_link.sdf; sdf/scara.sdf's 0.88 m stroke) and arm_report's rule for the same
default (:func:`scara_drake.arm_report.default_configurations`).
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from scara_drake import cli
from scara_drake.arm import load_arm
from scara_drake.arm_report import default_configurations
from scara_drake.cli.any_arm import ARM_DEFAULT_STEP_M, arm_loop_config, default_q
from scara_drake.cli.app import _parse, build_parser

ROOT = Path(__file__).resolve().parent.parent
SCARA = str(ROOT / "sdf" / "scara.sdf")


def _half_infinite(tmp_path: Path) -> str:
    """sdf/two_link.sdf with the shoulder in [0.5, inf) rad and the elbow in (-inf, -0.2]."""
    text = (ROOT / "sdf" / "two_link.sdf").read_text()
    old = "<lower>-3.14159</lower><upper>3.14159</upper>"
    assert text.count(old) == 2
    text = text.replace(old, "<lower>0.5</lower><upper>inf</upper>", 1)
    text = text.replace(old, "<lower>-inf</lower><upper>-0.2</upper>", 1)
    path = tmp_path / "half_infinite.sdf"
    path.write_text(text, encoding="utf-8")
    return str(path)


def test_a_joint_with_one_infinite_limit_starts_at_its_finite_limit(tmp_path, capsys):
    """Zero is outside both ranges and their middles are infinite: each joint starts at its
    finite limit (before the fix, at 0: outside the range), as arm_report's q_a does."""
    path = _half_infinite(tmp_path)
    arm = load_arm(path)
    np.testing.assert_allclose(default_q(arm), [math.degrees(0.5), math.degrees(-0.2)],
                               rtol=1e-15)
    np.testing.assert_allclose(np.radians(default_q(arm)), default_configurations(arm)["q_a"],
                               rtol=1e-15)
    assert cli.main(["frf", "--arm", path, "--n", "2", "--json"]) == 0
    q = json.loads(capsys.readouterr().out)["settings"]["q_rad"]
    np.testing.assert_allclose(q, [0.5, -0.2], rtol=1e-15)


def test_the_default_move_of_a_prismatic_joint_is_5_cm_inside_its_stroke(capsys):
    """simulate --arm without --move: 20 deg on each revolute joint and 0.05 m on each
    prismatic one (before the fix, 20 m: -20 m from sdf/scara.sdf's 0 m, far outside its
    0-0.88 m stroke, a 37.5 s move), printed in deg and m."""
    args = _parse(build_parser(), ["simulate", "--arm", SCARA])
    m = arm_loop_config(args).motion
    assert ARM_DEFAULT_STEP_M == 0.05
    np.testing.assert_allclose(m.q_end, [0.05] + [math.radians(20.0)] * 3, rtol=1e-15)
    assert m.q_start == (0.0, 0.0, 0.0, 0.0)
    assert 0.0 <= m.q_end[0] <= 0.88
    assert cli.main(["simulate", "--arm", SCARA, "--duration", "0.05"]) == 0
    first = capsys.readouterr().out.splitlines()[0]
    assert "move [0,0,0,0] -> [0.05,20,20,20] deg; m in " in first, first


def test_a_delay_beyond_the_servo_period_is_blamed_on_delay_ms(capsys):
    """App. M: Tc in [0, 1/f); simulate --arm named --sample-rate-hz for a bad --delay-ms
    (tune --arm already named --delay-ms)."""
    for cmd in (["simulate", "--move", "0,0", "1,1"], ["tune"]):
        rc = cli.main([cmd[0], "--arm", str(ROOT / "sdf" / "two_link.sdf"), *cmd[1:],
                       "--delay-ms", "2"])
        err = capsys.readouterr().err
        assert rc == 2 and err == (f"scara-drake {cmd[0]}: error: --delay-ms: delay_s must lie "
                                   "in [0, the servo period 0.001 s), got 0.002\n"), err


def test_a_rate_too_low_for_the_default_gains_is_blamed_on_its_option(capsys):
    """The 6 dB rule (eq. 4.4, App. I) on the sampled loop has no wd above 0.1 Hz at a
    0.001 Hz servo rate: simulate --arm without gain options computed the default gains
    inside the build and named no option; tune --arm named --limit-db for a bad rate.
    Each option is blamed when it alone is off its default, both when both are."""
    two = str(ROOT / "sdf" / "two_link.sdf")
    cases = [(["simulate", "--arm", two, "--move", "0,0", "1,1", "--sample-rate-hz", "0.001"],
              "--sample-rate-hz", "6.0 dB rule at 0.001 Hz"),
             (["simulate", "--arm", two, "--outer-loop", "pd_lowpass", "--sample-rate-hz",
               "0.001"], "--sample-rate-hz", "at 0.001 Hz"),
             (["tune", "--arm", two, "--sample-rate-hz", "0.001"], "--sample-rate-hz",
              "6.0 dB rule at 0.001 Hz"),
             (["tune", "--arm", two, "--limit-db", "0.001"], "--limit-db",
              "0.001 dB rule at 1000 Hz"),
             (["tune", "--arm", two, "--limit-db", "0.001", "--sample-rate-hz", "0.01"],
              "--sample-rate-hz, --limit-db", "0.001 dB rule at 0.01 Hz")]
    for argv, blamed, tail in cases:
        rc = cli.main(argv)
        err = capsys.readouterr().err
        assert rc == 2 and err.startswith(f"scara-drake {argv[0]}: error: {blamed}: "), err
        assert tail in err and err.count("\n") == 1, err
    # a rate the rule can meet still runs: 200 Hz gives the default gains of that rate
    assert cli.main(["tune", "--arm", two, "--sample-rate-hz", "200", "--json"]) == 0
