"""What ``loops``, ``tune``, ``requirements`` and ``export`` give for a command line (issue
26, the CLI's argument checks; docs/mutation.md): the parsers' defaults as ``--help``
documents them and each option at the edges of its range; ``loops``' margins against the
library's sampled-data open loop of section 4.2 (:func:`scara_drake.analysis.loops.open_loop`)
at the same configurations, gains, rate, delay and worst-case model (App. G), its text
table and its Bode, sensitivity and Nyquist figures (the curves of L, |S| = |1/(1 + L)| and
the 6 dB rule of section 4.2); ``export``'s coefficients, C header and JSON against
:func:`scara_drake.export.controller_coefficients` (eqs. 4.8, 4.12, 5.1-5.7); each refusal
on one line naming its option (exit 2)."""

from __future__ import annotations

import json
import struct
from pathlib import Path

import numpy as np
import pytest
from cli_capture import cli_error, cli_json
from test_arm_cli import TWO_LINK

from scara_drake import cli
from scara_drake.analysis import worst_case_model
from scara_drake.analysis.loops import decoupled_plant, open_loop, resonance_grid
from scara_drake.cli import design
from scara_drake.cli.app import _parse, build_parser
from scara_drake.constants import APP_G_ERROR, COMPUTATION_DELAY_S
from scara_drake.gains import FINAL_GAINS, REPORT_GAINS
from scara_drake.parameters import ScaraParameters

JOINTS = ("shoulder", "elbow", "wrist")
EXTENDED_RAD = (np.pi, np.pi, np.pi)   # App. B: the extended arm, 180 deg each
FOLDED = (0.0, 0.0, 0.0)


def _grid(rate: float, n: int, flexible: bool = True) -> np.ndarray:
    """loops' frequency grid: n log points 0.1 Hz .. 0.999 Nyquist plus the resonances."""
    return resonance_grid(decoupled_plant(EXTENDED_RAD, flexible=flexible), 0.5 * rate * 0.999, n)


def _library_joints(q_deg, *, structure="observer_corrector", gains=None, error=0.0,
                    rate=1000.0, delay=COMPUTATION_DELAY_S, flexible=True, n=20):
    q = np.radians(q_deg)
    nominal = ScaraParameters.nominal()
    model = None if error == 0 else worst_case_model(q, error, params=nominal)
    la = open_loop(q, outer_loop=structure, gains=gains, plant_params=nominal,
                   model_params=model, flexible=flexible, sample_rate_hz=rate,
                   delay_s=delay, freqs_hz=_grid(rate, n, flexible))
    return la


def _close(json_joints, la):
    """The JSON's per-joint margins equal the library's loop (None for a non-finite)."""
    assert [j["joint"] for j in json_joints] == list(JOINTS)
    for got, jl in zip(json_joints, la.joints, strict=True):
        want = jl.as_dict()
        assert set(got) == set(want)
        for k, v in want.items():
            if isinstance(v, float) and not np.isfinite(v):
                assert got[k] is None, k
            elif isinstance(v, float):
                assert got[k] == pytest.approx(v, rel=1e-12, abs=1e-15), k
            else:
                assert got[k] == v, k


# ------------------------------------------------------------------ the parsers' defaults
def test_the_design_parsers_defaults_are_the_documented_ones():
    a = _parse(build_parser(), ["loops"])
    assert (a.outer_loop, a.q, a.configs, a.n_freq, a.model_error, a.plot, a.force) == (
        "observer_corrector", None, None, 800, 0.0, None, False)
    assert (a.gains, a.sample_rate_hz, a.delay_ms, a.no_flexible, a.json, a.func) == (
        "report", 1000.0, None, False, False, design._cmd_loops)
    t = _parse(build_parser(), ["tune"])
    assert (t.outer_loop, t.model_error, t.limit_db, t.iterations, t.n_freq, t.func) == (
        "pd", APP_G_ERROR, 6.0, 14, 800, design._cmd_tune)
    r = _parse(build_parser(), ["requirements"])
    assert (r.outer_loop, r.error, r.min_bandwidth_hz, r.freq_hz, r.func) == (
        "observer_corrector", APP_G_ERROR, 10.0, 10.0, design._cmd_requirements)
    e = _parse(build_parser(), ["export"])
    assert (e.outer_loop, e.sample_rate_hz, e.header, e.json_file, e.force, e.func) == (
        "observer_corrector", 1000.0, None, None, False, design._cmd_export)
    assert (e.gains, e.wd_hz, e.json) == ("report", None, False)


@pytest.mark.parametrize("command, texts", [
    ("loops", ["(default: observer_corrector)", "(default: 800)", "(default: 0.0)",
               "(default: 1000.0)", "(default: report)"]),
    ("tune", ["(default: pd)", "(default 0.07, as Tables I.1-I.3", "(default: 6.0)",
              "(default: 14)"]),
    ("requirements", ["(default: observer_corrector)", "model error fraction (default: 0.07)",
                      "bandwidth [Hz] (default: 10.0)", "margin [Hz] (default: 10.0)"]),
    ("export", ["(default: observer_corrector)", "(default: 1000.0)",
                f"(default: {design.DEFAULT_HEADER} when neither"]),
])
def test_the_help_says_the_defaults(command, texts, capsys):
    assert cli.main([command, "--help"]) == 0
    h = " ".join(capsys.readouterr().out.split())
    assert h.startswith(f"usage: scara-drake {command} ")
    for text in texts:
        assert text in h, text


_GAINS = ["--gains {report,final}", "--wd-hz A,B,C", "--observer-hz A,B,C",
          "--corrector-hz A,B,C", "--lowpass-hz A,B,C"]
_RATES = ["--sample-rate-hz HZ", "--delay-ms MS", "--no-flexible"]
_CONFIGS = ["--q A,B,C", "--configs {report}", "--n-freq N"]
_ALL = "{pd,pd_lowpass,observer_corrector,decentralized}"
_DEC = "{pd,pd_lowpass,observer_corrector}"


@pytest.mark.parametrize("command, options", [
    ("loops", [f"--outer-loop {_ALL}", f"--structure {_ALL}", *_CONFIGS,
               "--model-error FRACTION", *_GAINS, *_RATES, "--plot DIR", "--force"]),
    ("tune", [f"--outer-loop {_DEC}", f"--structure {_DEC}", *_CONFIGS,
              "--model-error FRACTION", "--limit-db DB", "--iterations N", *_GAINS, *_RATES]),
    ("requirements", [f"--outer-loop {_ALL}", f"--structure {_ALL}", *_CONFIGS,
                      "--error FRACTION", "--min-bandwidth-hz HZ", "--freq-hz HZ", *_GAINS,
                      *_RATES]),
    ("export", [f"--outer-loop {_ALL}", f"--structure {_ALL}", "--sample-rate-hz HZ",
                *_GAINS, "--header FILE", "--json-file FILE", "--force"]),
])
def test_the_usage_lists_each_option_with_its_unit(command, options, capsys):
    """The usage line: every option of the command, its value's unit or kind (HZ, DB,
    FRACTION, FILE, DIR), the arm option on the three loop commands only."""
    import re

    assert cli.main([command, "--help"]) == 0
    usage = " ".join(capsys.readouterr().out.split("\n\n")[0].split())
    arm = [] if command == "export" else ["--arm FILE"]
    assert re.findall(r"\[([^\[\]]+)\]", usage) == ["-h", *options, "--json", "--config FILE",
                                                     *arm]


@pytest.mark.parametrize("command, choices", [
    ("loops", ("pd", "pd_lowpass", "observer_corrector", "decentralized")),
    ("tune", ("pd", "pd_lowpass", "observer_corrector")),
    ("requirements", ("pd", "pd_lowpass", "observer_corrector", "decentralized")),
    ("export", ("pd", "pd_lowpass", "observer_corrector", "decentralized")),
])
def test_each_command_takes_its_outer_loops(command, choices):
    for c in choices:
        assert _parse(build_parser(), [command, "--outer-loop", c]).outer_loop == c
    if "decentralized" not in choices:
        with pytest.raises(SystemExit):
            _parse(build_parser(), [command, "--outer-loop", "decentralized"])


# ------------------------------------------------------------------ ranges at their edges
@pytest.mark.parametrize("argv, dest, value", [
    (["loops", "--model-error", "0.999"], "model_error", 0.999),
    (["loops", "--model-error", "0"], "model_error", 0.0),
    (["loops", "--plot", "figs"], "plot", "figs"),
    (["loops", "--force"], "force", True),
    (["loops", "--n-freq", "16"], "n_freq", 16),
    (["tune", "--model-error", "0"], "model_error", 0.0),
    (["tune", "--model-error", "0.999"], "model_error", 0.999),
    (["tune", "--limit-db", "1e-9"], "limit_db", 1e-9),
    (["tune", "--iterations", "1"], "iterations", 1),
    (["tune", "--iterations", "60"], "iterations", 60),
    (["requirements", "--error", "0"], "error", 0.0),
    (["requirements", "--error", "0.999"], "error", 0.999),
    (["requirements", "--min-bandwidth-hz", "1e6"], "min_bandwidth_hz", 1e6),
    (["requirements", "--freq-hz", "1e6"], "freq_hz", 1e6),
    (["requirements", "--freq-hz", "1e-9"], "freq_hz", 1e-9),
    (["export", "--sample-rate-hz", "1e-9"], "sample_rate_hz", 1e-9),
    (["export", "--sample-rate-hz", "4e6"], "sample_rate_hz", 4e6),
    (["export", "--header", "a.h"], "header", "a.h"),
    (["export", "--json-file", "a.json"], "json_file", "a.json"),
    (["export", "--force"], "force", True),
])
def test_values_just_inside_the_ranges_are_taken(argv, dest, value):
    assert getattr(_parse(build_parser(), argv), dest) == value


@pytest.mark.parametrize("argv, shown", [
    (["loops", "--model-error", "1"], "--model-error: must be a fraction in [0, 1)"),
    (["loops", "--model-error", "-0.01"], "--model-error: must be a fraction in [0, 1)"),
    (["loops", "--n-freq", "15"], "--n-freq: must be an integer 16..100000"),
    (["tune", "--model-error", "1"], "--model-error: must be a fraction in [0, 1)"),
    (["tune", "--limit-db", "0"], "--limit-db: must be positive, got '0'"),
    (["tune", "--iterations", "0"], "--iterations: must be an integer 1-60, got '0'"),
    (["tune", "--iterations", "61"], "--iterations: must be an integer 1-60, got '61'"),
    (["requirements", "--error", "1"], "--error: must be a fraction in [0, 1)"),
    (["requirements", "--min-bandwidth-hz", "0"], "--min-bandwidth-hz: must be positive"),
    (["requirements", "--min-bandwidth-hz", "1.1e6"], "--min-bandwidth-hz: at most 1e+06 Hz"),
    (["requirements", "--freq-hz", "0"], "--freq-hz: must be positive, got '0'"),
    (["requirements", "--freq-hz", "2e6"], "--freq-hz: at most 1e+06 Hz"),
    (["export", "--sample-rate-hz", "0"], "--sample-rate-hz: must be positive, got '0'"),
    (["export", "--sample-rate-hz", "-1000"], "--sample-rate-hz: must be positive"),
])
def test_values_just_outside_the_ranges_are_one_line_naming_the_option(argv, shown, capsys):
    err = cli_error(capsys, *argv)
    assert err.startswith(f"scara-drake {argv[0]}: error: argument ")
    assert shown in err, err


# ------------------------------------------------------------------ loops
def test_loops_json_is_the_librarys_open_loop_at_each_configuration(capsys):
    doc = cli_json(capsys, "loops", "--q", "0,0,0", "--q", "90,90,-90", "--n-freq", "20")
    assert doc["command"] == "loops" and doc["plots"] == []
    s = doc["settings"]
    assert s["structure"] == "observer_corrector" and s["model_error"] == 0.0
    assert (s["flexible"], s["sample_rate_hz"], s["n_freq"]) == (True, 1000.0, 20)
    assert s["delay_s"] == pytest.approx(COMPUTATION_DELAY_S, rel=1e-15)
    assert s["gains"]["wd_hz"] == list(REPORT_GAINS["observer_corrector"].wd_hz)
    assert s["gains"]["observer_hz"] == list(REPORT_GAINS["observer_corrector"].observer_hz)
    names = [c["name"] for c in doc["configurations"]]
    assert names == ["[0,0,0]", "[90,90,-90]"]
    for c, q in zip(doc["configurations"], (FOLDED, (90.0, 90.0, -90.0)), strict=True):
        assert c["q_rad"] == pytest.approx(np.radians(q), abs=1e-15)
        la = _library_joints(q)
        assert c["closed_loop_stable"] is True is bool(la.closed_loop_stable)
        _close(c["joints"], la)


def test_loops_with_a_worst_case_model_pd_final_gains_and_other_hardware(capsys):
    argv = ("loops", "--outer-loop", "pd", "--gains", "final", "--q", "30,60,-45",
            "--model-error", "0.05", "--sample-rate-hz", "2000", "--delay-ms", "0.3",
            "--no-flexible", "--n-freq", "24")
    doc = cli_json(capsys, *argv)
    s = doc["settings"]
    assert (s["structure"], s["model_error"], s["flexible"], s["sample_rate_hz"]) == (
        "pd", 0.05, False, 2000.0)
    assert s["delay_s"] == pytest.approx(3e-4, rel=1e-12) and s["n_freq"] == 24
    assert s["gains"]["kp"] == pytest.approx(list(FINAL_GAINS.kp))
    la = _library_joints((30.0, 60.0, -45.0), structure="pd", gains=FINAL_GAINS, error=0.05,
                         rate=2000.0, delay=3e-4, flexible=False, n=24)
    (c,) = doc["configurations"]
    _close(c["joints"], la)
    # the worst-case model moves the margins: a perfect model's loop is another one
    perfect = _library_joints((30.0, 60.0, -45.0), structure="pd", gains=FINAL_GAINS,
                              rate=2000.0, delay=3e-4, flexible=False, n=24)
    assert abs(c["joints"][0]["sensitivity_peak_db"]
               - perfect.joints[0].as_dict()["sensitivity_peak_db"]) > 1e-3
    # the text: its header line and the table of the same numbers
    assert cli.main(list(argv)) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0] == "loops pd (final gains), 2000 Hz, delay 0.3 ms, 0.05 worst-case model"
    assert lines[1:3] == ["", "[30,60,-45] (q = [30,60,-45] deg): closed loop stable"]
    assert lines[3].split() == ["joint", "crossover", "[Hz]", "PM", "[deg]", "GM", "[dB]",
                                "Ms", "[dB]", "bandwidth", "[Hz]"]
    for line, j in zip(lines[4:7], c["joints"], strict=True):
        assert line.split() == [j["joint"], f"{j['crossover_hz']:.3g}",
                                f"{j['phase_margin_deg']:.1f}", f"{j['gain_margin_db']:.1f}",
                                f"{j['sensitivity_peak_db']:.2f}", f"{j['bandwidth_hz']:.3g}"]
    assert len(lines) == 7


def test_loops_text_of_the_default_hardware_and_an_unstable_loop(capsys):
    assert cli.main(["loops", "--q", "10.12345,0,0", "--n-freq", "16"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0] == ("loops observer_corrector (report gains), 1000 Hz, delay 0.2083 ms, "
                        "flexible modes")
    assert lines[2] == "[10.1235,0,0] (q = [10.123,0,0] deg): closed loop stable"
    doc = cli_json(capsys, "loops", "--outer-loop", "pd", "--wd-hz", "60,60,60", "--q",
                   "0,0,0", "--n-freq", "16")
    assert doc["configurations"][0]["closed_loop_stable"] is False
    assert cli.main(["loops", "--outer-loop", "pd", "--wd-hz", "60,60,60", "--q", "0,0,0",
                     "--n-freq", "16"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[2] == "[0,0,0] (q = [0,0,0] deg): closed loop UNSTABLE"


def test_loops_without_q_analyses_the_reports_four_configurations(capsys, monkeypatch):
    seen = []

    def spy(q, **kw):
        seen.append((np.asarray(q, dtype=float), kw))
        return open_loop(q, **kw)

    monkeypatch.setattr(design, "open_loop", spy)
    doc = cli_json(capsys, "loops", "--n-freq", "16", "--no-flexible")
    assert [c["name"] for c in doc["configurations"]] == [
        "extended", "folded", "[90,90,-90]", "[45,45,45]"]
    assert seen[0][0] == pytest.approx(EXTENDED_RAD) and not seen[1][0].any()
    assert seen[0][1]["model_params"] is None and seen[0][1]["outer_loop"] == \
        "observer_corrector"
    assert seen[0][1]["plant_params"] == ScaraParameters.nominal()


def test_only_the_decentralized_structure_refuses_a_model_error(capsys):
    err = cli_error(capsys, "loops", "--outer-loop", "decentralized", "--model-error",
                    "0.05", "--q", "0,0,0", "--n-freq", "16")
    assert err == ("scara-drake loops: error: --model-error: the decentralized structure "
                   "has no decoupler")
    doc = cli_json(capsys, "loops", "--outer-loop", "decentralized", "--q", "0,0,0",
                   "--n-freq", "16")
    assert doc["settings"]["structure"] == "decentralized"
    assert len(doc["configurations"][0]["joints"]) == 3
    doc = cli_json(capsys, "loops", "--outer-loop", "pd_lowpass", "--model-error", "0.05",
                   "--q", "0,0,0", "--n-freq", "16")
    la = _library_joints(FOLDED, structure="pd_lowpass", error=0.05, n=16)
    _close(doc["configurations"][0]["joints"], la)


def test_a_pose_the_loop_refuses_is_blamed_on_q(capsys, monkeypatch):
    def refuse(q, **kw):
        raise ValueError("q: not a pose of this arm")

    monkeypatch.setattr(design, "open_loop", refuse)
    err = cli_error(capsys, "loops", "--q", "0,0,0", "--n-freq", "16")
    assert err == "scara-drake loops: error: --q: q: not a pose of this arm"


def test_loops_with_an_arm_goes_to_the_arms_command(capsys, monkeypatch):
    calls = []

    def spy(args, actions):
        calls.append((args, actions))
        return 7

    monkeypatch.setattr(design.arm_design, "cmd_loops", spy)
    assert cli.main(["loops", "--arm", TWO_LINK]) == 7
    (args, actions), = calls
    assert args._arm.joint_names and actions is args._sub_actions
    assert any("--model-error" in a.option_strings for a in actions)
    monkeypatch.setattr(design, "open_loop", lambda *a, **k: pytest.fail("SCARA loop ran"))
    assert cli.main(["loops", "--arm", TWO_LINK, "--json"]) == 7


# ------------------------------------------------------------------ loops --plot
def _png_size(path: Path) -> tuple[int, int]:
    data = path.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    return struct.unpack(">II", data[16:24])


def test_loops_plots_are_the_loops_curves_with_the_6_db_rule(capsys, tmp_path, monkeypatch):
    from matplotlib.figure import Figure

    figures = []
    save = Figure.savefig

    def keep(fig, *a, **k):
        figures.append(fig)
        return save(fig, *a, **k)

    monkeypatch.setattr(Figure, "savefig", keep)
    out = tmp_path / "a" / "b"
    doc = cli_json(capsys, "loops", "--q", "0,0,0", "--n-freq", "16", "--plot", str(out))
    names = ["bode_0_0_0.png", "sensitivity_0_0_0.png", "nyquist_0_0_0.png"]
    assert doc["plots"] == [str(out / n) for n in names]
    assert sorted(p.name for p in out.iterdir()) == sorted(names)
    assert [_png_size(out / n) for n in names] == [(700, 600), (700, 400), (600, 600)]
    bode, sens, nyq = figures
    la = _library_joints(FOLDED, n=16)
    L = la.L
    # Bode: magnitude and phase of each joint's L_jj, sharing the frequency axis
    ax_m, ax_p = bode.axes
    assert ax_m.get_title() == "open loop L, observer_corrector, [0,0,0]"
    assert ax_m.get_shared_x_axes().joined(ax_m, ax_p)
    assert [t.get_text() for t in ax_m.get_legend().get_texts()] == list(JOINTS)
    for j, (lm, lp) in enumerate(zip(ax_m.get_lines(), ax_p.get_lines(), strict=True)):
        assert lm.get_label() == lp.get_label() == JOINTS[j]
        np.testing.assert_allclose(lm.get_xdata(), la.freqs_hz, rtol=1e-12)
        np.testing.assert_allclose(lm.get_ydata(), 20 * np.log10(np.abs(L[:, j, j])),
                                   rtol=1e-9, atol=1e-9)
        assert len(lp.get_ydata()) == len(la.freqs_hz)
    # sensitivity: |S| = |1/(1 + L_jj)| in dB, no |T|, the 6 dB limit once (the wrist's)
    (ax,) = sens.axes
    assert ax.get_title() == "sensitivity, observer_corrector, [0,0,0]"
    lines = ax.get_lines()
    assert [ln.get_label() for ln in lines] == ["S shoulder", "S elbow", "S wrist",
                                                "6 dB limit"]
    for j in range(3):
        np.testing.assert_allclose(lines[j].get_ydata(),
                                   -20 * np.log10(np.abs(1 + L[:, j, j])), rtol=1e-9)
    assert list(lines[3].get_ydata()) == [6.0, 6.0]
    assert [t.get_text() for t in ax.get_legend().get_texts()] == [
        "S shoulder", "S elbow", "S wrist", "6 dB limit"]
    # Nyquist: L_jj and its mirror, -1, the circle |S| = 6 dB (radius 10^(-6/20)) once
    (ax,) = nyq.axes
    assert ax.get_title() == "Nyquist, observer_corrector, [0,0,0]"
    assert ax.get_xlim() == (-3.0, 1.0) and ax.get_ylim() == (-2.0, 2.0)
    curves = [ln for ln in ax.get_lines() if ln.get_label() in JOINTS]
    assert [c.get_label() for c in curves] == list(JOINTS)
    for j, c in enumerate(curves):
        np.testing.assert_allclose(c.get_xdata() + 1j * c.get_ydata(), L[:, j, j], rtol=1e-9)
    circles = [ln for ln in ax.get_lines() if "circle" in ln.get_label()]
    assert len(circles) == 1
    x, y = circles[0].get_xdata(), circles[0].get_ydata()
    np.testing.assert_allclose(np.hypot(x + 1, y), 10 ** (-6 / 20), rtol=1e-12)
    assert [t.get_text() for t in ax.get_legend().get_texts()] == list(JOINTS)
    # the text names each file written
    assert cli.main(["loops", "--q", "0,0,0", "--n-freq", "16", "--plot", str(out),
                     "--force"]) == 0
    text = capsys.readouterr().out.splitlines()
    assert text[-3:] == [f"wrote {out / n}" for n in names]


def test_loops_plot_into_an_existing_folder_and_its_write_errors(capsys, tmp_path):
    out = tmp_path / "p"
    out.mkdir()
    (out / "notes.txt").write_text("mine")
    doc = cli_json(capsys, "loops", "--q", "0,0,0", "--n-freq", "16", "--plot", str(out))
    assert len(doc["plots"]) == 3 and (out / "notes.txt").read_text() == "mine"
    # a plot's name taken by a folder: replaced with --force is impossible, one line
    (out / "bode_0_0_0.png").unlink()
    (out / "bode_0_0_0.png").mkdir()
    err = cli_error(capsys, "loops", "--q", "0,0,0", "--n-freq", "16", "--plot", str(out),
                    "--force")
    assert "--plot" in err and "bode_0_0_0.png" in err


def test_the_plot_folders_creation_and_a_figures_write_failing_name_plot(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    with pytest.raises(cli.CliError) as e:
        design._loop_plots({}, blocker / "sub", "pd")
    assert str(e.value) == f"--plot: cannot create {blocker / 'sub'}: Not a directory"
    from matplotlib.figure import Figure

    class Failing:
        def __init__(self, err):
            self.err = err

        def savefig(self, *a, **k):
            raise self.err

    target = tmp_path / "d.png"
    for err, shown in ((PermissionError(13, "Permission denied"), "Permission denied"),
                       (OSError("disk gone"), "disk gone")):
        with pytest.raises(cli.CliError) as e:
            design._save(Failing(err), target)
        assert str(e.value) == f"--plot: cannot write {target}: {shown}"
    assert not target.exists()
    import matplotlib

    fig = Figure(figsize=(1, 1))
    # 100 dots per inch whatever the user's matplotlibrc says
    with matplotlib.rc_context({"savefig.dpi": 50, "figure.dpi": 72}):
        assert design._save(fig, target) == str(target)
    assert _png_size(target) == (100, 100)


# ------------------------------------------------------------------ export
def _coefficients(structure: str, gains, rate: float = 1000.0) -> dict:
    """The library's coefficients as the JSON holds them (numbers, null for non-finite)."""
    from scara_drake.cli.shared import _clean
    from scara_drake.export import controller_coefficients

    return json.loads(json.dumps(_clean(controller_coefficients(structure, gains,
                                                                sample_rate_hz=rate))))


def test_export_json_is_the_librarys_coefficients_and_writes_no_file(capsys, tmp_path,
                                                                     monkeypatch):
    monkeypatch.chdir(tmp_path)
    doc = cli_json(capsys, "export")
    assert (doc["command"], doc["header"], doc["json_file"]) == ("export", None, None)
    assert doc["settings"]["structure"] == "observer_corrector"
    assert doc["settings"]["sample_rate_hz"] == 1000.0
    assert doc["settings"]["gains"]["observer_hz"] == list(
        REPORT_GAINS["observer_corrector"].observer_hz)
    assert doc["coefficients"] == _coefficients("observer_corrector",
                                                REPORT_GAINS["observer_corrector"])
    assert list(tmp_path.iterdir()) == []


def test_plain_export_writes_the_default_header_of_the_library(capsys, tmp_path,
                                                              monkeypatch):
    from scara_drake.export import controller_coefficients, write_c_header

    monkeypatch.chdir(tmp_path)
    assert cli.main(["export"]) == 0
    out = capsys.readouterr()
    assert out.out.splitlines() == [
        "export observer_corrector at 1000 Hz (T = 0.001 s): PD, observer, corrector, "
        "Ktau2dac", f"wrote {design.DEFAULT_HEADER} (C header)"]
    # the report's gains miss the bandwidth requirement: a warning, the export still done
    assert out.err.startswith("warning: the exported observer_corrector gains FAIL the "
                              "requirements: ")
    ref = tmp_path / "ref"
    ref.mkdir()
    coeffs = controller_coefficients("observer_corrector", REPORT_GAINS["observer_corrector"])
    write_c_header(coeffs, ref / design.DEFAULT_HEADER)
    assert (tmp_path / design.DEFAULT_HEADER).read_text() == \
        (ref / design.DEFAULT_HEADER).read_text()
    # a second plain export refuses to replace it, --force replaces it
    err = cli_error(capsys, "export")
    assert err.startswith("scara-drake export: error: --header") and "exists" in err
    assert cli.main(["export", "--force"]) == 0


def test_export_pd_final_at_4_khz_into_a_header_and_a_json_file(capsys, tmp_path,
                                                                monkeypatch):
    from scara_drake.export import controller_coefficients, write_c_header

    monkeypatch.chdir(tmp_path)
    argv = ["export", "--outer-loop", "pd", "--gains", "final", "--sample-rate-hz", "4000",
            "--header", "c.h", "--json-file", "c.json"]
    assert cli.main(argv) == 0
    out = capsys.readouterr()
    assert out.out.splitlines() == [
        "export pd at 4000 Hz (T = 0.00025 s): PD, static integrator, feedback lowpass, "
        "Ktau2dac", "wrote c.h (C header)", "wrote c.json (JSON)"]
    assert out.err == ""          # Table 6.1's gains meet the requirements: no warning
    want = _coefficients("pd", FINAL_GAINS, 4000.0)
    assert json.loads((tmp_path / "c.json").read_text()) == want
    assert want["period_s"] == 2.5e-4 and want["integrator"]["enabled"] is True
    (tmp_path / "ref").mkdir()
    write_c_header(controller_coefficients("pd", FINAL_GAINS, sample_rate_hz=4000.0),
                   tmp_path / "ref" / "c.h")
    assert (tmp_path / "c.h").read_text() == (tmp_path / "ref" / "c.h").read_text()
    # with --json: both files again (--force), their paths and the same coefficients
    doc = cli_json(capsys, *argv, "--force")
    assert (doc["header"], doc["json_file"]) == ("c.h", "c.json")
    assert doc["coefficients"] == want and doc["settings"]["sample_rate_hz"] == 4000.0
    assert doc["settings"]["structure"] == "pd"


@pytest.mark.parametrize("structure, parts", [
    ("pd_lowpass", "PD, velocity lowpass, Ktau2dac"),
    ("decentralized", "PD, feedback lowpass, Ktau2dac"),
])
def test_export_names_the_parts_of_each_structure(structure, parts, capsys, tmp_path,
                                                  monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert cli.main(["export", "--outer-loop", structure, "--json-file", "x.json"]) == 0
    assert capsys.readouterr().out.splitlines() == [
        f"export {structure} at 1000 Hz (T = 0.001 s): {parts}", "wrote x.json (JSON)"]
    assert not (tmp_path / design.DEFAULT_HEADER).exists()


def test_an_export_write_failing_names_its_option_and_the_reason(capsys, tmp_path,
                                                                 monkeypatch):
    monkeypatch.chdir(tmp_path)

    def fail(coeffs, path):
        raise PermissionError(13, "Permission denied")

    monkeypatch.setattr(design, "write_json", fail)
    err = cli_error(capsys, "export", "--json-file", "c.json")
    assert err == "scara-drake export: error: --json-file: cannot write c.json: Permission " \
                  "denied"
    monkeypatch.setattr(design, "write_c_header", lambda c, p: (_ for _ in ()).throw(
        OSError("disk gone")))
    err = cli_error(capsys, "export", "--header", "c.h")
    assert err == "scara-drake export: error: --header: cannot write c.h: disk gone"


def test_a_rate_the_controller_refuses_is_blamed_on_the_sample_rate(capsys, tmp_path,
                                                                    monkeypatch):
    monkeypatch.chdir(tmp_path)
    err = cli_error(capsys, "export", "--sample-rate-hz", "26", "--header", "c.h")
    assert err.startswith("scara-drake export: error: --sample-rate-hz: sample_rate_hz 26 Hz")
    assert list(tmp_path.iterdir()) == []
    assert cli.main(["export", "--sample-rate-hz", "27", "--header", "c.h"]) == 0


def test_a_kilohertz_loop_prints_its_frequencies_in_exponent_form(capsys):
    """PD at wd = 1.5 kHz, 200 kHz sampling, rigid: L = (kd s + kp) / s^2 with kp = wd^2,
    kd = 2 wd crosses |L| = 1 at wd sqrt(2 + sqrt(5)) = 2.058 wd (3.09 kHz; the hold and
    the 1 us delay move it 1 %); the table's .3g then prints 3.12e+03."""
    argv = ["loops", "--outer-loop", "pd", "--wd-hz", "1500,1500,1500", "--sample-rate-hz",
            "200000", "--delay-ms", "0.001", "--no-flexible", "--q", "0,0,0", "--n-freq", "200"]
    doc = cli_json(capsys, *argv)
    joints = doc["configurations"][0]["joints"]
    for j in joints:
        assert j["crossover_hz"] == pytest.approx(1500 * np.sqrt(2 + np.sqrt(5)), rel=0.02)
        assert j["bandwidth_hz"] > 1000.0
    assert cli.main(argv) == 0
    rows = capsys.readouterr().out.splitlines()[4:7]
    for line, j in zip(rows, joints, strict=True):
        cells = line.split()
        assert cells[1] == f"{j['crossover_hz']:.3g}" and "e+03" in cells[1]
        assert cells[5] == f"{j['bandwidth_hz']:.3g}" and "e+03" in cells[5]


# ------------------------------------------------------------------ --help's JSON keys
@pytest.mark.parametrize("argv", [
    ["loops", "--q", "0,0,0", "--n-freq", "16", "--no-flexible"],
    ["tune", "--q", "0,0,0", "--n-freq", "16", "--no-flexible", "--iterations", "1",
     "--model-error", "0"],
    ["requirements", "--q", "0,0,0", "--n-freq", "16", "--no-flexible"],
    ["export"],
])
def test_the_help_lists_the_keys_the_json_prints(argv, capsys, tmp_path, monkeypatch):
    """The epilog 'JSON (--json, schema_version 1): command, ..., settings, <keys>.' names
    exactly the keys of the object --json prints, in its order."""
    import re

    monkeypatch.chdir(tmp_path)
    assert cli.main([argv[0], "--help"]) == 0
    flat = " ".join(capsys.readouterr().out.split())
    m = re.search(r"JSON \(--json, schema_version 1\): (.*?)\. Joint angles", flat)
    code = 1 if argv[0] == "requirements" else 0      # the report's gains fail it
    doc = cli_json(capsys, *argv, code=code)
    assert m and m.group(1).split(", ") == list(doc)


def test_the_command_list_and_each_description_say_what_the_command_does(capsys):
    """Each parser's one-line help is the one the fast top-level --help prints
    (cli.COMMAND_HELP, built without the commands' modules); each --help has its
    description paragraph."""
    import argparse

    sub = next(a for a in build_parser()._actions
               if isinstance(a, argparse._SubParsersAction))
    helps = {a.dest: a.help for a in sub._choices_actions}
    for command in ("loops", "tune", "requirements", "export"):
        assert helps[command] == cli.COMMAND_HELP[command], command
        assert cli.main([command, "--help"]) == 0
        paragraphs = capsys.readouterr().out.split("\n\n")
        assert paragraphs[1].strip() and paragraphs[2].startswith("options:"), command
