"""Every example of README.md and docs/*.md runs and prints what its text claims (issue 20,
item 1).

Each ```python block runs in one namespace per section (a block may use the previous blocks
of its heading); each ``scara-drake ...`` line of a code block runs in-process
(``scara_drake.cli.main``, always with ``--json``, optional ``[...]`` parts left out) in a
fresh folder. The numbers the text states next to an example are the data of ``CLAIMS``,
each with the line it is read from. An example shown twice (docs/ repeats README sections)
runs once. Shortened runs (``SHORTENED``) are those whose text claims no number or names
the setting that gives it.
"""

from __future__ import annotations

import contextlib
import io
import json
import re
import shlex
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

from scara_drake import ScaraParameters, dynamics, report
from scara_drake.cli import main

ROOT = Path(__file__).resolve().parents[1]
DOCS = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]


@dataclass(frozen=True)
class Block:
    file: str
    line: int          # the opening fence's line (1-based)
    lang: str
    text: str


def _sections() -> dict[str, list[Block]]:
    """{"file#heading": its code blocks in order}: the examples of every document."""
    out: dict[str, list[Block]] = {}
    for path in DOCS:
        heading, fence, lines = "top", None, []
        for n, raw in enumerate(path.read_text().splitlines(), start=1):
            if fence is None and raw.startswith("```"):
                fence, lang, lines = n, raw[3:].strip(), []
            elif fence is not None and raw.startswith("```"):
                key = f"{path.name}#{heading}"
                out.setdefault(key, []).append(Block(path.name, fence, lang, "\n".join(lines)))
                fence = None
            elif fence is not None:
                lines.append(raw)
            elif raw.startswith("#"):
                heading = raw.lstrip("#").strip()
    return out


def _commands(block: Block) -> list[list[str]]:
    """The ``scara-drake`` command lines of a block, continuation lines joined, comments and
    optional ``[...]`` parts dropped, as argv lists (without the program name)."""
    text = block.text.replace("\\\n", " ")
    cmds = []
    for line in text.splitlines():
        k = line.find("scara-drake ")
        if k < 0:
            continue
        cmd = re.sub(r"\[[^\]]*\]", " ", line[k:].split(" #")[0])
        cmds.append(shlex.split(cmd)[1:])
    return cmds


SECTIONS = _sections()
PYTHON_RUNNABLE = {"python"}


def _examples() -> list[tuple[str, tuple[Block, ...]]]:
    """(section id, its runnable blocks), each distinct example once: a section whose
    blocks all ran in an earlier section (docs/ repeats README's) is not run again."""
    seen: set[str] = set()
    out = []
    for sid, blocks in SECTIONS.items():
        run = tuple(b for b in blocks if b.lang in PYTHON_RUNNABLE or _commands(b))
        texts = {b.text for b in run}
        if run and not texts <= seen:
            seen |= texts
            out.append((sid, run))
    return out


def _approx(value, target):
    """``target``: a number (1 % relative), (number, "abs"/"rel", tolerance) or True/False."""
    if isinstance(target, bool):
        return bool(value) is target
    if isinstance(target, str):           # printed text: exactly (pytest 9.2's approx
        return value == target            # refuses a str)
    if isinstance(target, tuple):
        t, kind, tol = target
        return value == pytest.approx(t, **{kind: tol})
    return value == pytest.approx(target, rel=0.01)


# ------------------------------------------------------------------ the claims, as data
#: Per example: {"README.md:<line of the command or block>": {what: expected}}; ``what`` is a
#: JSON path ("metrics.max_error_m", "cases.mrac.payload_estimate_kg") for commands, a
#: Python expression in the section's namespace for blocks, "stdout" for printed lines
#: and "exit" for the exit code. The comment names where the text states the number.
CLAIMS: dict[str, dict[str, object]] = {
    # README "Using it": "completed {'max_error_rad': 0.0158, ..." (the print's comment)
    "Using it/0": {"result.status.completed": True,
                   "result.metrics()['elbow']['max_error_rad']": (0.0158, "rel", 0.02)},
    # README "Architecture": the LoopConfig example's '# True 9.3e-05' (motion 6, PD, 4 kHz)
    "Architecture/0": {"result.status.completed": True,
                       "result.metrics()['wrist']['max_error_rad']": (9.3e-5, "rel", 0.02)},
    # README "Architecture": the printed '# 8 True' and '# 73.6 73.6'
    "Architecture/1": {"stdout": "8 True\n73.6 73.6\n"},
    # README "The calibrated twin": the shipped twin's motion 4 elbow error, printed
    "The calibrated twin (`scara_drake.calibration`)/0": {
        "stdout": "912 counts; the robot's 709\n",
        "r.status.completed": True},
    # README "A complete example": the test functions pass (run below with stand-in fixtures)
    "A complete example/0": {"_complete_example_passes(ns)": True},
    # README "Inner laws": the adaptive passivity run completes, estimates a1..a6 per sample
    "Inner laws: every decoupler of chapter 3 and the passivity controllers of chapter 8/0":
        {"r.status.completed": True, "r.bps_estimate.shape[1]": 6},
    # README "Restricted state feedback": r.gamma -> (1, 1, 1); evaluate_law == M w + h
    "Restricted state feedback (section 3.2, App. F)/0": {
        "tuple(r.gamma) == (1, 1, 1)": True,
        "_law_is_computed_torque(r, q, qd, w)": True},
    # README "The vertical stage", the block's comments: 0.0062 m, -0.0003 m, 20.46 kg;
    # and "Fig. 7.4 ... PD (Table N.1) max 215 counts"
    "The loop/0": {"res.metrics()['max_error_m']": (0.0062, "rel", 0.03),
                   "res.metrics()['final_error_m']": (-0.0003, "abs", 1e-4),
                   "res.metrics()['final_mass_estimate_kg']": (20.46, "abs", 0.02),
                   "float(np.max(np.abs(simulate_vertical(pd).error_counts)))":
                       (215.0, "rel", 0.02)},
    # README "Least squares on a run": "condition number 1.2"; the table's least squares
    # "below 0.004 %" with the default fitted modes
    "Least squares on a run (eq. 2.5)/0": {
        "round(est.condition_number, 1)": 1.2,
        "float(np.max(np.abs(est.bps / robot.bps() - 1)))": (0.0, "abs", 4e-5)},
    # README "Command line" of the arm: App. G's worst case "7.3 dB at 7 % in the extended
    # configuration" (Linearised decoupling of any law); requirements: Table I.2's gains fail
    # ("the elbow's closed-loop bandwidth is 7.0 Hz", Testing your controller) -> exit 1
    "Command line/sweep": {"margin_db": (7.3, "abs", 0.05)},
    "Command line/requirements": {"exit": 1, "passed": False,
                                  "min_bandwidth_hz.1": (7.0, "abs", 0.15)},
    "Command line/simulate": {"status.completed": True},
    "Command line/export": {"exit": 0},
    # README "The vertical stage", Command line: "max error 6.2 mm, final error -0.3 mm,
    # estimate 20.46 kg"; "Fig. 7.4's PD ... (max 215 counts)"; "lift estimate 0.501 kg"
    "The loop/vertical/mrac": {"metrics.max_error_m": (0.0062, "rel", 0.03),
                               "metrics.final_error_m": (-0.0003, "abs", 1e-4),
                               "metrics.final_mass_estimate_kg": (20.46, "abs", 0.02)},
    "The loop/vertical/pd": {"metrics.max_error_counts": (215.0, "rel", 0.02)},
    "The loop/pick-and-move": {"cases.mrac.payload_estimate_kg": (0.501, "abs", 0.002)},
    # README identification "Command line": the JSON keys it lists
    # README identification "Command line": "the simulated arm's base parameters to 0.004 %"
    "Command line/identify/tau-shift": {"_bps_error(out) < 4e-5": True},
    "Command line/identify": {"_has(out, 'bps', 'std', 'table_2_2')": True,
                              "_has(out['settings'], 'method', 'data')": True},
    # README "Any arm from a file": the block's printed '# 2 ...' and '# 64 10.47'; the
    # PUMA's "2^18 = 262144 corners ... 8.87 dB"; report --arm's "13 files", "from 6.00 to
    # 7.03 dB", "lowest bandwidth 208.2 Hz", "4 of 64 ... at most 0.123 mrad of elbow error"
    "Any arm from a file/0": {"stdout": "2 ('shoulder', 'elbow') 6\n64 10.47\n"},
    "Any arm from a file/sweep": {"margin_db": (8.87, "abs", 0.005), "n_corners": 262144},
    "Any arm from a file/report": {
        "n_files": 13, "settings.arm": "sdf/two_link.sdf", "requirements.0.passed": True,
        "tables.arm_loop_shaping.rows.1.6": (6.00, "abs", 0.005),
        "tables.arm_loop_shaping.rows.3.6": (7.03, "abs", 0.005),
        "tables.arm_requirements.rows.0.1": (208.2, "abs", 0.05),
        "tables.arm_time_domain_worst_case.rows.1.1": (1.23e-4, "abs", 5e-7),
        "tables.arm_time_domain_corners.rows.3.4": "completed"},     # the 4th corner run
    # the block's '# (3, 2) 7.38' and '# 4 {...}'; loops --arm: "107.7 Hz crossover, 39.4 deg
    # phase and 8.53 dB gain margin, a 6.00 dB sensitivity peak and 221 Hz bandwidth";
    # requirements --arm: "(the PUMA: 8.87 dB) ... (209-229 Hz), passed"; identify --arm:
    # "the two-link arm's base parameters come back within 0.01 %"
    "Any arm from a file/1": {"stdout": "(3, 2) 7.38\n4 {'shoulder': 4, 'elbow': 4}\n"},
    # "the observer-corrector tracks the move below one encoder count, the lowpass's lag
    # costs ten times the pd's error": the block's three printed lines
    "Any arm from a file/2": {"stdout": "pd 50.78 6.0 2e-05\npd_lowpass 18.51 6.0 "
                              "0.00018\nobserver_corrector 53.88 6.0 3.8e-06\n"},
    "Any arm from a file/loops": {
        "configurations.0.joints.0.crossover_hz": (107.7, "abs", 0.05),
        "configurations.0.joints.1.phase_margin_deg": (39.4, "abs", 0.05),
        "configurations.0.joints.0.gain_margin_db": (8.53, "abs", 0.005),
        "configurations.0.joints.1.sensitivity_peak_db": (6.00, "abs", 0.005),
        "configurations.0.joints.0.bandwidth_hz": (221.0, "abs", 0.5)},
    "Any arm from a file/requirements": {
        "passed": True, "worst_decoupling_margin_db": (8.87, "abs", 0.005),
        "min_bandwidth_hz.joint6": (209.0, "abs", 0.5),      # the lowest
        "min_bandwidth_hz.joint5": (229.0, "abs", 0.5)},     # the highest
    "Any arm from a file/simulate": {"status.completed": True},
    "Any arm from a file/identify/tau-shift": {"_arm_bps_error(out) < 1e-4": True},
}

#: Commands run shortened, and why that is allowed (their text claims no number).
SHORTENED = {
    # "beside Tables I.1-I.3": no number; the bisection is minutes over four configurations
    "tune": ["--q", "180,180,180", "--iterations", "3", "--n-freq", "200"],
    # "loops --configs report --plot plots/": no number; fewer frequencies
    "loops": ["--n-freq", "200"],
}
#: ``report`` runs with its two fast sections: its text states only run times (minutes).
REPORT_SECTIONS = ("section_parameters", "section_assumptions")


def _bps_error(out) -> float:
    """Largest relative error of an ``identify`` JSON's a1..a6 against the nominal arm."""
    got = np.array([out["bps"][f"a{i}"] for i in range(1, 7)])
    return float(np.max(np.abs(got / ScaraParameters.nominal().bps() - 1)))


def _arm_bps_error(out) -> float:
    """Largest relative error of an ``identify --arm`` JSON's base parameters against the
    two-link arm's own (those above 1e-3; the others are zero in the file)."""
    from scara_drake.arm import load_arm
    base = load_arm(ROOT / "sdf" / "two_link.sdf").base_parameters()
    got = np.array([out["bps"][n] for n in base.names])
    big = np.abs(base.values) > 1e-3
    return float(np.max(np.abs(got[big] / base.values[big] - 1)))


def _has(out, *keys) -> bool:
    return set(keys) <= set(out)


def _law_is_computed_torque(r, q, qd, w) -> bool:
    a = ScaraParameters.nominal().bps()
    tau = dynamics.mass_matrix(np.asarray(q), a) @ np.asarray(w) + dynamics.bias(
        np.asarray(q), np.asarray(qd), a)
    return np.allclose(np.asarray(r.evaluate_law(q, qd, w), dtype=float), tau, rtol=1e-9,
                       atol=1e-12)


def _complete_example_passes(ns) -> bool:
    """Call the README's test functions as pytest would (fixtures: the plugin's, plainly)."""
    from scara_drake.analysis import worst_case_model
    from scara_drake.diagrams import build_closed_loop

    params = ScaraParameters.nominal()
    ns["test_meets_the_mission_requirements"]()
    ns["test_meets_the_loop_shaping_rule"]()
    ns["test_decoupled_along_the_move"]()
    ns["test_an_unknown_payload_breaks_the_decoupling"](params)
    for error in (0.0, 0.07):
        ns["test_tracks_the_move"](lambda **kw: build_closed_loop(**kw),
                                   lambda q, e=0.07: worst_case_model(q, e), error)
    return True


def _claim_key(sid: str, argv: list[str]) -> str:
    heading = sid.split("#", 1)[1]
    if argv[0] == "vertical":
        return f"{heading}/vertical/{argv[argv.index('--controller') + 1]}"
    if argv[0] == "identify" and "--tau-shift-ms" in argv:
        return f"{heading}/identify/tau-shift"
    return f"{heading}/{argv[0]}"


def _json_path(out, path: str):
    for part in path.split("."):
        out = out[int(part)] if isinstance(out, list) else out[part]
    return out


def _setup_identify_files(folder: Path) -> None:
    """run.csv and spectra.csv as the identify commands expect (a user's measurements),
    unless an example wrote them: an excitation's exact torques and the clamped inertias'
    1/(J s^2) spectra."""
    if (folder / "spectra.csv").exists():
        return
    from scara_drake.identification import (
        REPORT_SPECTRA_CONFIGURATIONS,
        RUN_CSV_COLUMNS,
        clamped_inertia,
        excitation_trajectory,
    )

    truth = ScaraParameters.nominal()
    exc = excitation_trajectory(10.0, candidates=4, refine=False, seed=2)
    t = np.arange(0.0, 10.0 + 5e-4, 1e-3)
    q, qd, qdd = exc.evaluate(t)
    tau = dynamics.inverse_dynamics(q, qd, qdd, truth.bps())
    np.savetxt(folder / "run.csv", np.hstack([t[:, None], q, tau]), delimiter=",",
               comments="", header=",".join(RUN_CSV_COLUMNS), fmt="%.12g")
    lines = ["joint,q_shoulder_rad,q_elbow_rad,q_wrist_rad,freq_hz,re,im"]
    for joint, qc in REPORT_SPECTRA_CONFIGURATIONS.values():
        J = clamped_inertia(truth, joint, qc)
        for fk in np.geomspace(0.5, 30.0, 40):
            g = 1.0 / (J * (2j * np.pi * fk) ** 2)
            lines.append(",".join([joint, *(repr(float(x)) for x in (*qc, fk, g.real,
                                                                      g.imag))]))
    (folder / "spectra.csv").write_text("\n".join(lines) + "\n")


def _run_command(argv: list[str], capsys) -> tuple[int, dict]:
    argv = [*argv, *SHORTENED.get(argv[0], [])]
    if "--json" not in argv:
        argv.append("--json")
    code = main(argv)
    out = capsys.readouterr().out
    return code, (json.loads(out) if out.strip() else {})


def _check(claims: dict, get, where: str) -> None:
    for what, target in claims.items():
        value = get(what)
        assert _approx(value, target), f"{where}: {what} = {value!r}, the text says {target!r}"


EXAMPLES = _examples()


@pytest.mark.parametrize("sid, blocks", EXAMPLES, ids=[s for s, _ in EXAMPLES])
def test_example(sid, blocks, capsys, monkeypatch, tmp_path):
    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(report, "SECTIONS",
                        [getattr(report, name) for name in REPORT_SECTIONS])
    heading = sid.split("#", 1)[1]
    if any("sdf/" in b.text for b in blocks):     # the shipped arms' files, as in the repo
        (tmp_path / "sdf").symlink_to(ROOT / "sdf")
    ns: dict = {"np": np, "_has": _has, "_bps_error": _bps_error,
                "_arm_bps_error": _arm_bps_error,
                "_law_is_computed_torque": _law_is_computed_torque,
                "_complete_example_passes": _complete_example_passes}
    ns["ns"] = ns
    k = 0
    for block in blocks:
        where = f"{block.file}:{block.line}"
        if block.lang == "python":
            buf = io.StringIO()
            with contextlib.redirect_stdout(buf):
                exec(compile(block.text, where, "exec"), ns)   # noqa: S102 (the docs' code)
            claims = CLAIMS.get(f"{heading}/{k}", {})
            k += 1
            _check(claims, lambda w, b=buf: b.getvalue() if w == "stdout" else eval(w, ns),  # noqa: S307
                   where)
            continue
        for argv in _commands(block):
            if argv[0] == "identify":
                _setup_identify_files(tmp_path)
            code, out = _run_command(argv, capsys)
            claims = dict(CLAIMS.get(_claim_key(sid, argv), {}))
            assert code == claims.pop("exit", 0), f"{where}: {' '.join(argv)} exited {code}"
            assert out.get("command") == argv[0]
            _check(claims, lambda w, o=out: (eval(w, {**ns, "out": o}) if w.startswith("_")  # noqa: S307
                                             else _json_path(o, w)), where)


def test_every_claim_has_its_example():
    """A claim whose example was renamed or removed is a stale claim."""
    keys = set()
    for sid, blocks in EXAMPLES:
        heading = sid.split("#", 1)[1]
        keys |= {f"{heading}/{k}" for k in range(sum(b.lang == "python" for b in blocks))}
        keys |= {_claim_key(sid, a) for b in blocks for a in _commands(b)}
    assert set(CLAIMS) <= keys, set(CLAIMS) - keys
