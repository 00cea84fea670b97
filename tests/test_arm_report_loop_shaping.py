"""arm_report.py's loop-shaping section (section 4.2 per joint, section 1.1's verdict) against
the SCARA path's own analysis (``analysis.loops.open_loop`` / ``check_requirements`` with the
arm as plant), as tests/test_arm_cli.py's quick report checks its CSV (issue 26,
docs/mutation.md). Kept in a file of its own: the section runs eight loops, 8 s.
"""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
from test_arm_report_mutants import TWO_LINK, _writer

from scara_drake import arm_report as ar
from scara_drake.analysis import worst_case_decoupling
from scara_drake.arm import load_arm
from scara_drake.systems.arm_blocks import ArmHardware


def test_the_loop_shaping_section_is_section_4_2_per_joint(tmp_path):
    from scara_drake.analysis.loops import check_requirements, open_loop
    from scara_drake.systems.arm_blocks import equal_bandwidth_gains

    arm = load_arm(TWO_LINK)
    cfgs = {"a": np.zeros(2), "b": np.radians([30.0, 60.0])}
    w = _writer(tmp_path)
    w.outer_loop = "pd"
    ar.section_loop_shaping(w, arm, cfgs)
    header, rows, caption = w.raw["arm_loop_shaping"]
    assert header == ["configuration", "model", "joint", "crossover [Hz]",
                      "phase margin [deg]", "gain margin [dB]", "sensitivity peak [dB]",
                      "bandwidth [Hz]", "stable"]
    assert [r[:3] for r in rows] == [[c, m, j] for c in cfgs for m in ("perfect", "0.07 worst")
                                     for j in arm.joint_names]
    for r in rows:
        q = cfgs[r[0]]
        model = None if r[1] == "perfect" else arm.perturbed(
            0.07, worst_case_decoupling(0.07, q, params=arm).signs)
        la = open_loop(q, plant_params=arm, model_params=model)
        m = la.joints[arm.joint_names.index(r[2])].margins
        np.testing.assert_allclose(r[3:8], [m.crossover_hz, m.phase_margin_deg,
                                            m.gain_margin_db, m.sensitivity_peak_db,
                                            m.bandwidth_hz], atol=6e-4)
        assert r[8] == "yes"
    g, hw = equal_bandwidth_gains(2), ArmHardware()
    assert caption.startswith(f"pd + computed torque, {hw.servo_rate_hz:g} Hz with ZOH and "
                              f"{hw.delay_s * 1e3:g} ms delay, rigid arm at rest at q; "
                              f"equal-bandwidth gains wd = {g.wd_hz[0]:.4g} Hz, zeta = "
                              f"{g.zeta[0]:g} (the 6 dB rule on 1/s^2)")
    rep = check_requirements("pd", plant_params=arm, configurations=cfgs)
    header, req, caption = w.raw["arm_requirements"]
    assert header == ["joint", "lowest bandwidth [Hz]", "at configuration"]
    assert [r[0] for r in req] == list(arm.joint_names)
    np.testing.assert_allclose([r[1] for r in req], rep.min_bandwidth_hz, atol=6e-4)
    assert [r[2] for r in req] == list(rep.worst_bandwidth_configuration)
    assert f"bandwidth > {rep.min_bandwidth_limit_hz:g} Hz" in caption
    assert f"worst decoupling margin {rep.worst_decoupling_margin_db:.2f} dB at" in caption
    assert w.texts[-1].startswith("Requirements (PASSED): ")
    assert (w.out_dir / "arm_loops.png").is_file()


def test_the_loop_shaping_tables_of_an_unstable_loop_and_a_failed_verdict(tmp_path,
                                                                          monkeypatch):
    """The section's tables and figure from analyses written by hand: a loop that is not
    closed-loop stable, per-joint gains, a 0.5 ms delay, a failed verdict; each call gets
    the writer's outer loop, and the figure shows the worst-case model's loops."""
    arm = load_arm(TWO_LINK)
    calls, figures = [], []
    margins = SimpleNamespace(crossover_hz=1.23456, phase_margin_deg=None,
                              gain_margin_db=np.inf, sensitivity_peak_db=7.89012,
                              bandwidth_hz=23.45678)
    gains = SimpleNamespace(wd_hz=np.array([18.5, 22.25]), zeta=np.array([0.9, 0.7]),
                            lowpass_hz=np.array([77.0, 55.0]))

    def open_loop(plant, q, *, model, outer_loop):
        calls.append(("open", model, outer_loop))
        return SimpleNamespace(
            freqs_hz=np.array([1.0, 2.0]), L=np.full((2, 2, 2), len(calls)),
            closed_loop_stable=model is None, gains=gains,
            hardware=SimpleNamespace(servo_rate_hz=500.0, delay_s=5e-4),
            joints=[SimpleNamespace(joint=j, margins=margins) for j in arm.joint_names])

    rep = SimpleNamespace(
        details={"a": {"signs": np.ones(6)}}, joint_names=arm.joint_names,
        min_bandwidth_hz=np.array([12.34567, 8.5]), worst_bandwidth_configuration=("a", "a"),
        min_bandwidth_limit_hz=10.0, worst_decoupling_margin_db=-1.234,
        worst_decoupling_configuration="a", passed=False, summary=lambda: "elbow too slow")

    def check(plant, cfgs, *, error, outer_loop):
        calls.append(("check", error, outer_loop))
        return rep

    def plot(title, loops, *, joints):
        figures.append((title, loops, joints))
        import matplotlib.pyplot as plt
        return plt.figure(), None

    monkeypatch.setattr(ar, "arm_open_loop", open_loop)
    monkeypatch.setattr(ar, "arm_check_requirements", check)
    monkeypatch.setattr(ar, "plot_loops", plot)
    w = _writer(tmp_path)
    w.outer_loop = "pd_lowpass"
    ar.section_loop_shaping(w, arm, {"a": np.zeros(2)})
    assert calls[0] == ("check", 0.07, "pd_lowpass")
    assert [c[0] for c in calls[1:]] == ["open", "open"] and calls[1][1] is None
    assert calls[2][1] is not None and all(c[2] == "pd_lowpass" for c in calls[1:])
    _, rows, caption = w.raw["arm_loop_shaping"]
    assert [r[8] for r in rows] == ["yes", "yes", "NO", "NO"]
    assert rows[0][3:8] == [1.235, None, np.inf, 7.89, 23.457]
    assert caption == ("pd_lowpass + computed torque, 500 Hz with ZOH and 0.5 ms delay, rigid "
                       "arm at rest at q; equal-bandwidth gains wd = 18.5 Hz, zeta = 0.9, "
                       "lowpass 77 Hz (the 6 dB rule on 1/s^2); each joint's loop broken at "
                       "its command, the others open")
    _, req, caption = w.raw["arm_requirements"]
    assert req == [[arm.joint_names[0], 12.346, "a"], [arm.joint_names[1], 8.5, "a"]]
    assert caption.endswith("bandwidth > 10 Hz, worst decoupling margin -1.23 dB at a")
    assert w.texts == ["Requirements (FAILED): elbow too slow."]
    (title, loops, joints), = figures
    assert title == "two_link.sdf: equal-bandwidth gains, 0.07 worst-case model"
    assert list(loops) == ["a"] and np.all(loops["a"][1] == 3)      # the worst model's loop
    assert joints == arm.joint_names
    fig = [i.payload for i in w.items if i.kind == "figure"]
    assert fig[0]["caption"].endswith("with the 0.07 worst-case decoupler model")
    assert [i.payload["text"] for i in w.items if i.kind == "heading"] == \
        ["Loop shaping (section 4.2)"]
