"""What ``loops --arm`` and ``requirements --arm`` give for a command line (issue 26, the
CLI's argument checks; docs/mutation.md): the arm's sampled-data loop of section 4.2
(:func:`~scara_drake.analysis.arm_loops.arm_open_loop`) and section 1.1's requirements
(:func:`~scara_drake.analysis.arm_loops.arm_check_requirements`) of the same configurations,
hardware, gains and worst model as the library's, the text as printed, each refusal's
option on one line (exit 2) and the failed requirements' exit code 1."""

from __future__ import annotations

import argparse
import dataclasses

import numpy as np
import pytest
from cli_capture import cli_error, cli_json
from test_arm_cli import TWO_LINK

from scara_drake import cli
from scara_drake.analysis.arm_loops import arm_check_requirements, arm_open_loop
from scara_drake.analysis.decoupling import worst_case_decoupling
from scara_drake.arm import load_arm
from scara_drake.cli import arm_design
from scara_drake.systems.arm_blocks import ArmGains, ArmHardware, equal_bandwidth_gains
from scara_drake.systems.arm_outer_loops import default_gains, gains_at

ARM = load_arm(TWO_LINK)


def worst_model(arm, q, error):
    """App. G's worst corner of ``error`` at q (eq. G.4's signs), as a perturbed arm."""
    return arm.perturbed(error, worst_case_decoupling(error, q, params=arm).signs)


def _same_joints(got: list[dict], la) -> None:
    keys = ("crossover_hz", "phase_margin_deg", "gain_margin_db", "sensitivity_peak_db",
            "bandwidth_hz", "delay_margin_s")
    for g, j in zip(got, la.joints, strict=True):
        want = j.as_dict()
        assert g["joint"] == want["joint"]
        assert [g[k] for k in keys] == pytest.approx([want[k] for k in keys], rel=1e-12)


def test_loops_default_is_the_arms_default_q_at_1_khz_without_delay(capsys):
    out = cli_json(capsys, "loops", "--arm", TWO_LINK)
    assert out["settings"] == {"arm": TWO_LINK, "outer_loop": "pd", "sample_rate_hz": 1000.0,
                               "delay_s": 0.0, "wd_hz": None, "model_error": 0.0,
                               "n_freq": 800}
    (cfg,) = out["configurations"]
    assert cfg["name"] == "[0,0]" and cfg["q_rad"] == [0.0, 0.0]
    la = arm_open_loop(ARM, np.zeros(2), hardware=ArmHardware(), n_freqs=800)
    assert cfg["closed_loop_stable"] is la.closed_loop_stable is True
    assert cfg["wd_hz"] == list(la.gains.wd_hz) == list(equal_bandwidth_gains(2).wd_hz)
    _same_joints(cfg["joints"], la)


def test_loops_options_reach_the_loop(capsys):
    """Two configurations, 2 kHz, 0.2 ms, pd_lowpass, the 5 % worst model of each one."""
    out = cli_json(capsys, "loops", "--arm", TWO_LINK, "--q", "10,20", "--q", "30,40",
                "--sample-rate-hz", "2000", "--delay-ms", "0.2", "--model-error", "0.05",
                "--n-freq", "300", "--outer-loop", "pd_lowpass")
    s = out["settings"]
    assert s == {"arm": TWO_LINK, "outer_loop": "pd_lowpass", "sample_rate_hz": 2000.0,
                 "delay_s": pytest.approx(2e-4, rel=1e-12), "wd_hz": None,
                 "model_error": 0.05, "n_freq": 300}
    hw = ArmHardware(servo_rate_hz=2000.0, delay_s=2e-4)
    assert [c["name"] for c in out["configurations"]] == ["[10,20]", "[30,40]"]
    for cfg, deg in zip(out["configurations"], ([10.0, 20.0], [30.0, 40.0]), strict=True):
        q = np.radians(deg)
        assert cfg["q_rad"] == pytest.approx(q, rel=1e-15)
        la = arm_open_loop(ARM, q, model=worst_model(ARM, q, 0.05), hardware=hw,
                           n_freqs=300, outer_loop="pd_lowpass")
        assert cfg["wd_hz"] == pytest.approx(la.gains.wd_hz, rel=1e-15)
        _same_joints(cfg["joints"], la)
    # the gains of --wd-hz reach the loop and the settings
    out = cli_json(capsys, "loops", "--arm", TWO_LINK, "--wd-hz", "40", "--n-freq", "100")
    assert out["settings"]["wd_hz"] == [40.0, 40.0]
    assert out["configurations"][0]["wd_hz"] == [40.0, 40.0]


def test_loops_text(capsys):
    assert cli.main(["loops", "--arm", TWO_LINK, "--q", "10,20", "--sample-rate-hz", "2000",
                     "--delay-ms", "0.2", "--model-error", "0.05", "--n-freq", "300"]) == 0
    lines = capsys.readouterr().out.splitlines()
    hw = ArmHardware(servo_rate_hz=2000.0, delay_s=2e-4)
    q = np.radians([10.0, 20.0])
    la = arm_open_loop(ARM, q, model=worst_model(ARM, q, 0.05), hardware=hw, n_freqs=300)
    assert lines[0] == (f"loops pd on two_link.sdf (2 joints: shoulder, elbow): 2000 Hz, "
                        f"delay 0.2 ms, wd {la.gains.wd_hz[0]:.4g} Hz, rigid model, 0.05 "
                        "worst-case model")
    assert lines[1] == "" and lines[2] == "q = [10,20] deg: closed loop stable"
    assert lines[3].split() == ["joint", "crossover", "[Hz]", "PM", "[deg]", "GM", "[dB]",
                                "Ms", "[dB]", "bandwidth", "[Hz]"]
    for line, jl in zip(lines[4:6], la.joints, strict=True):
        j = argparse.Namespace(**jl.as_dict())
        assert line.split() == [j.joint, f"{j.crossover_hz:.4g}", f"{j.phase_margin_deg:.1f}",
                                f"{j.gain_margin_db:.2f}", f"{j.sensitivity_peak_db:.2f}",
                                f"{j.bandwidth_hz:.4g}"]
    assert cli.main(["loops", "--arm", TWO_LINK]) == 0
    first = capsys.readouterr().out.splitlines()[0]
    assert first.endswith(": 1000 Hz, delay 0 ms, wd 50.78 Hz, rigid model, perfect model")


def test_an_unstable_loop_says_so(capsys):
    # wd at the servo rate: the sampled loop is unstable
    assert cli.main(["loops", "--arm", TWO_LINK, "--wd-hz", "1000"]) == 0
    assert "q = [0,0] deg: closed loop UNSTABLE" in capsys.readouterr().out


@pytest.mark.parametrize(("argv", "start"), [
    (["loops", "--delay-ms", "1"], "--delay-ms: delay_s must lie in [0, the servo period"),
    (["requirements", "--delay-ms", "0.5", "--sample-rate-hz", "2000"], "--delay-ms: "),
    (["loops", "--error", "0.1"], "unrecognized arguments: --error 0.1"),
    (["requirements", "--model-error", "0.1"], "unrecognized arguments: --model-error")])
def test_refusals_name_their_option(capsys, argv, start):
    err = cli_error(capsys, argv[0], "--arm", TWO_LINK, *argv[1:])
    assert err.startswith(f"scara-drake {argv[0]}: error: {start}"), err


def test_a_delay_just_below_one_period_is_accepted(capsys):
    out = cli_json(capsys, "loops", "--arm", TWO_LINK, "--delay-ms", "0.999", "--n-freq", "100")
    assert out["settings"]["delay_s"] == pytest.approx(0.999e-3, rel=1e-12)


def test_requirements_json_is_the_librarys_check(capsys):
    out = cli_json(capsys, "requirements", "--arm", TWO_LINK, "--q", "20,30", "--q", "0,90",
                "--error", "0.05", "--min-bandwidth-hz", "12", "--freq-hz", "2",
                "--sample-rate-hz", "2000", "--delay-ms", "0.1", "--n-freq", "300")
    cfgs = {"[20,30]": np.radians([20.0, 30.0]), "[0,90]": np.radians([0.0, 90.0])}
    hw = ArmHardware(servo_rate_hz=2000.0, delay_s=1e-4)
    rep = arm_check_requirements(ARM, cfgs, error=0.05, hardware=hw, min_bandwidth_hz=12.0,
                                 freq_hz=2.0, n_freqs=300, outer_loop="pd")
    s = out["settings"]
    assert s["error"] == 0.05 and s["min_bandwidth_hz"] == 12.0 and s["freq_hz"] == 2.0
    assert s["sample_rate_hz"] == 2000.0 and s["delay_s"] == pytest.approx(1e-4, rel=1e-12)
    assert s["configurations"] == {k: pytest.approx(v, rel=1e-15) for k, v in cfgs.items()}
    assert out["passed"] is rep.passed is True
    assert out["decoupled"] is rep.decoupled and out["bandwidth_ok"] is rep.bandwidth_ok
    assert out["stable_everywhere"] is rep.stable_everywhere
    assert out["worst_decoupling_margin_db"] == pytest.approx(rep.worst_decoupling_margin_db,
                                                              rel=1e-12)
    assert out["worst_decoupling_configuration"] == rep.worst_decoupling_configuration
    assert out["min_bandwidth_hz"] == pytest.approx(
        dict(zip(rep.joint_names, rep.min_bandwidth_hz, strict=True)), rel=1e-12)
    assert out["worst_bandwidth_configuration"] == dict(zip(
        rep.joint_names, rep.worst_bandwidth_configuration, strict=True))
    assert out["summary"] == rep.summary()
    assert set(out["details"]) == set(cfgs)


def test_requirements_failed_is_exit_1_with_the_verdict(capsys):
    out = cli_json(capsys, "requirements", "--arm", TWO_LINK, "--error", "0.3", code=1)
    assert out["passed"] is False and out["decoupled"] is False
    assert out["settings"]["error"] == 0.3
    assert cli.main(["requirements", "--arm", TWO_LINK, "--error", "0.3"]) == 1
    lines = capsys.readouterr().out.splitlines()
    rep = arm_check_requirements(ARM, {"[0,0]": np.zeros(2)}, error=0.3)
    assert lines == [("requirements pd on two_link.sdf (2 joints: shoulder, elbow), 0.3 "
                      "model error, bandwidth > 10 Hz: FAILED"), rep.summary()]
    assert cli.main(["requirements", "--arm", TWO_LINK]) == 0
    assert capsys.readouterr().out.splitlines()[0].endswith(
        "0.07 model error, bandwidth > 10 Hz: PASSED")


# ---------------------------------------------------------------- added after the first run
def test_scara_only_options_are_refused_with_an_arm(capsys, tmp_path):
    """``--plot``, ``--no-flexible``, ``--gains`` and ``--configs`` belong to the SCARA's
    loop: with ``--arm`` each is refused by name, with the reason (nothing written)."""
    why = ("not available with --arm (an arm's loop is its outer loop + computed torque on "
           "its rigid model, ArmHardware)")
    for cmd, extra, option in (("loops", ["--plot", str(tmp_path / "p")], "--plot"),
                               ("loops", ["--configs", "report"], "--configs"),
                               ("requirements", ["--no-flexible"], "--no-flexible"),
                               ("requirements", ["--gains", "final"], "--gains")):
        assert cli_error(capsys, cmd, "--arm", TWO_LINK, *extra) == (
            f"scara-drake {cmd}: error: {option}: {why}")
    assert not (tmp_path / "p").exists()


def test_a_filter_without_wd_takes_the_default_gains_of_the_given_hardware(capsys):
    """``--lowpass-hz`` alone: the pd_lowpass default gains of the 2 kHz, 0.2 ms hardware
    (the 6 dB rule's wd depends on the period and delay), its lowpass replaced."""
    out = cli_json(capsys, "loops", "--arm", TWO_LINK, "--outer-loop", "pd_lowpass",
                   "--lowpass-hz", "300", "--sample-rate-hz", "2000", "--delay-ms", "0.2",
                   "--n-freq", "200")
    hw = ArmHardware(servo_rate_hz=2000.0, delay_s=2e-4)
    g = dataclasses.replace(default_gains("pd_lowpass", 2, hw), lowpass_hz=(300.0, 300.0))
    assert out["command"] == "loops"
    assert out["settings"]["wd_hz"] == pytest.approx(g.wd_hz, rel=1e-12)
    assert g.wd_hz != pytest.approx(default_gains("pd_lowpass", 2).wd_hz, rel=1e-3)
    la = arm_open_loop(ARM, np.zeros(2), gains=g, hardware=hw, n_freqs=200,
                       outer_loop="pd_lowpass")
    _same_joints(out["configurations"][0]["joints"], la)


def test_loops_text_of_a_fast_servo_with_two_wds(capsys):
    """1 MHz with wd 5000 / 6000 Hz: crossovers and bandwidths above 1e4 Hz print in
    ``.4g``'s exponent form (lower case), the header shows the first joint's wd."""
    assert cli.main(["loops", "--arm", TWO_LINK, "--sample-rate-hz", "1e6", "--wd-hz",
                     "5000,6000", "--n-freq", "300"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0] == ("loops pd on two_link.sdf (2 joints: shoulder, elbow): 1e+06 Hz, "
                        "delay 0 ms, wd 5000 Hz, rigid model, perfect model")
    a, b = gains_at("pd", 5000.0, 1), gains_at("pd", 6000.0, 1)
    g = _two_joint_gains(a, b)
    la = arm_open_loop(ARM, np.zeros(2), gains=g, hardware=ArmHardware(servo_rate_hz=1e6),
                       n_freqs=300)
    pms = []
    for line, jl in zip(lines[4:6], la.joints, strict=True):
        j = argparse.Namespace(**jl.as_dict())
        assert j.crossover_hz > 1e4 and j.bandwidth_hz > 1e4
        assert line.split() == [j.joint, f"{j.crossover_hz:.4g}", f"{j.phase_margin_deg:.1f}",
                                f"{j.gain_margin_db:.2f}", f"{j.sensitivity_peak_db:.2f}",
                                f"{j.bandwidth_hz:.4g}"]
        assert "e+04" in line
        pms.append(j.phase_margin_deg)
    assert any(f"{p:.1f}" != f"{p:.4g}" for p in pms)       # one decimal, not 4 digits


def _two_joint_gains(a, b):
    """ArmGains of two joints from the one-joint gains ``a`` and ``b`` (what --wd-hz A,B
    sets: each joint's wd and damping)."""
    return ArmGains((a.wd_hz[0], b.wd_hz[0]), (a.zeta[0], b.zeta[0]))


def test_a_library_refusal_names_q_in_loops_and_error_in_requirements(capsys, monkeypatch):
    def bad(*a, **k):
        raise ValueError("no loop here")
    monkeypatch.setattr(arm_design, "arm_open_loop", bad)
    monkeypatch.setattr(arm_design, "arm_check_requirements", bad)
    assert cli_error(capsys, "loops", "--arm", TWO_LINK) == (
        "scara-drake loops: error: --q: no loop here")
    assert cli_error(capsys, "requirements", "--arm", TWO_LINK) == (
        "scara-drake requirements: error: --error: no loop here")


def test_requirements_take_the_outer_loop_and_its_gains(capsys):
    """pd_lowpass at wd 30 Hz (its lowpass by the rule): the library's check of the same
    outer loop and gains, the settings naming both."""
    out = cli_json(capsys, "requirements", "--arm", TWO_LINK, "--outer-loop", "pd_lowpass",
                   "--wd-hz", "30", "--min-bandwidth-hz", "5", "--n-freq", "200")
    g = gains_at("pd_lowpass", 30.0, 2)
    rep = arm_check_requirements(ARM, {"[0,0]": np.zeros(2)}, error=0.07, gains=g,
                                 min_bandwidth_hz=5.0, n_freqs=200, outer_loop="pd_lowpass")
    ref = arm_check_requirements(ARM, {"[0,0]": np.zeros(2)}, error=0.07, gains=g,
                                 min_bandwidth_hz=5.0, n_freqs=200, outer_loop="pd")
    assert out["command"] == "requirements"
    assert out["settings"]["outer_loop"] == "pd_lowpass"
    assert out["settings"]["wd_hz"] == [30.0, 30.0]
    assert out["min_bandwidth_hz"] == pytest.approx(
        dict(zip(rep.joint_names, rep.min_bandwidth_hz, strict=True)), rel=1e-12)
    assert rep.min_bandwidth_hz != pytest.approx(ref.min_bandwidth_hz, rel=1e-3)
    assert out["summary"] == rep.summary()
