"""`simulate --config FILE` with a gains table: a frequency flag changes the file's gains,
checked against the file's gains, not the report's table (issue 26's cli/options work found
`--lowpass-hz` refused on Table 6.1's final gains, whose feedback lowpass the pd structure
has)."""

from __future__ import annotations

import pytest

from scara_drake.cli.shared import CliError
from scara_drake.gains import FINAL_GAINS, REPORT_GAINS
from scara_drake.loop_config import LoopConfig
from tests.test_cli_options_mutants import _config


def _file(tmp_path, gains):
    path = tmp_path / "final.toml"
    LoopConfig(outer_loop="pd", motion=3, gains=gains).write(path)
    return str(path)


def test_lowpass_hz_changes_the_files_final_gains(tmp_path):
    cfg, _ = _config("--config", _file(tmp_path, FINAL_GAINS), "--lowpass-hz", "100")
    assert cfg.gains.lowpass_hz == (100.0, 100.0, 100.0)
    assert cfg.gains.lowpass_on == "feedback"
    # the rest of Table 6.1's final PD is the file's: its counts PD and integrator
    assert cfg.gains.replace(lowpass_hz=FINAL_GAINS.lowpass_hz) == FINAL_GAINS


def test_wd_hz_on_the_files_final_gains_replaces_its_counts_pd_only(tmp_path):
    cfg, _ = _config("--config", _file(tmp_path, FINAL_GAINS), "--wd-hz", "5,2,6")
    assert cfg.gains.wd_hz == (5.0, 2.0, 6.0)
    assert cfg.gains.kp_override is None and cfg.gains.kd_override is None
    assert cfg.gains.lowpass_hz == FINAL_GAINS.lowpass_hz
    assert cfg.gains.ki == FINAL_GAINS.ki


def test_a_filter_the_files_gains_do_not_have_is_refused_by_its_flag(tmp_path):
    path = _file(tmp_path, REPORT_GAINS["pd"])
    with pytest.raises(CliError, match=r"^--lowpass-hz: the pd structure has no lowpass"):
        _config("--config", path, "--lowpass-hz", "100")
    with pytest.raises(CliError, match=r"^--observer-hz: only the observer_corrector"):
        _config("--config", path, "--observer-hz", "40")


def test_lowpass_hz_changes_a_decentralized_files_own_pd(tmp_path):
    # a file's Table J.1-style PD with its own kp and kd: --lowpass-hz changes only the
    # lowpass, the file's torque-unit PD is kept (not Table J.1's)
    import dataclasses

    from scara_drake.gains import DECENTRALIZED_GAINS

    own = dataclasses.replace(DECENTRALIZED_GAINS, kp=(700.0, 200.0, 150.0),
                              kd=(20.0, 7.0, 5.0))
    path = tmp_path / "dec.toml"
    LoopConfig(outer_loop="decentralized", motion=3, gains=own).write(path)
    cfg, _ = _config("--config", str(path), "--lowpass-hz", "90")
    assert cfg.gains == dataclasses.replace(own, lowpass_hz=(90.0, 90.0, 90.0))
