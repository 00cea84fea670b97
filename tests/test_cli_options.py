"""The CLI's closed-loop options built from LoopConfig's fields (scara_drake.cli.options,
issue 27): one option per field, a flag sets exactly its field, a LoopConfig file given to
``simulate --config`` runs the same loop as the flags, bad files and flags give one line
naming the culprit with exit code 2, ``--structure`` is a deprecated alias of
``--outer-loop``, and the package never triggers its own deprecations."""

from __future__ import annotations

import dataclasses
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from scara_drake import LoopConfig
from scara_drake.analysis import worst_case_model
from scara_drake.cli import _parse, build_parser, main
from scara_drake.cli.options import FLAGS, NOT_FLAGS, SPECIAL, loop_config
from scara_drake.config import is_loop_config
from scara_drake.gains import FINAL_GAINS, REPORT_GAINS
from scara_drake.loop_config import (
    ActuatorConfig,
    HardwareConfig,
    InnerLoopConfig,
    VerticalConfig,
    config_fields,
)
from scara_drake.parameters import ScaraParameters
from scara_drake.systems.actuators import DCMotorParameters
from scara_drake.systems.friction import JointFriction
from scara_drake.systems.stiffness import JointStiffness
from scara_drake.systems.vertical import TABLE_N1_GAINS
from scara_drake.trajectory import motion

ROOT = Path(__file__).resolve().parents[1]
NOMINAL = ScaraParameters.nominal()
FIELDS = [f.name for f in config_fields()]


def _config(*argv: str) -> LoopConfig:
    """The LoopConfig that ``simulate argv`` would build (parsed as main() parses)."""
    return loop_config(_parse(build_parser(), ["simulate", *argv]))[0]


def _part(name: str, **kw) -> LoopConfig:
    cls = {"hardware": HardwareConfig, "inner": InnerLoopConfig, "actuators": ActuatorConfig,
           "vertical": VerticalConfig}[name]
    return LoopConfig(**{name: cls(**kw)})


#: One command line per field and the LoopConfig it must give (built directly, not through
#: the CLI's code): the field set, every other field at its default.
SAMPLES = {
    "outer_loop": (["--outer-loop", "pd"], lambda: LoopConfig(outer_loop="pd")),
    "motion": (["--motion", "3"], lambda: LoopConfig(motion=3)),
    "gains": (["--outer-loop", "pd", "--gains", "final"],
              lambda: LoopConfig(outer_loop="pd", gains=FINAL_GAINS)),
    "fused": (["--fused"], lambda: LoopConfig(fused=True)),
    "flexible": (["--no-flexible"], lambda: LoopConfig(flexible=False)),
    "plant_params": (["--payload", "0.5"], lambda: LoopConfig(
        plant_params=NOMINAL.with_payload(0.5, NOMINAL.R3), model_params=NOMINAL)),
    "model_params": (["--model-error", "0.07"], lambda: LoopConfig(
        model_params=worst_case_model(motion(7).q_start, 0.07, params=NOMINAL))),
    "error_bound_rad": (["--error-bound-rad", "0.1"], lambda: LoopConfig(error_bound_rad=0.1)),
    "hardware.sample_rate_hz": (["--sample-rate-hz", "4000"],
                                lambda: _part("hardware", sample_rate_hz=4000.0)),
    "hardware.delay_s": (["--delay-ms", "0.1"], lambda: _part("hardware", delay_s=1e-4)),
    "hardware.quantize": (["--no-quantize"], lambda: _part("hardware", quantize=False)),
    "hardware.encoder_counts_per_rev": (["--encoder-counts-per-rev", "1e6"],
                                        lambda: _part("hardware", encoder_counts_per_rev=1e6)),
    "hardware.dac": (["--no-dac"], lambda: _part("hardware", dac=False)),
    "hardware.ktau2dac_controller": (["--ktau2dac-controller", "100,200,300"], lambda: _part(
        "hardware", ktau2dac_controller=(100.0, 200.0, 300.0))),
    "hardware.ktau2dac_amplifier": (["--ktau2dac-amplifier", "100,200,300"], lambda: _part(
        "hardware", ktau2dac_amplifier=(100.0, 200.0, 300.0))),
    "inner.law": (["--inner-loop", "passivity"], lambda: _part("inner", law="passivity")),
    "inner.options": (["--inner-options", '{"lam_hz": 5.0}'],
                      lambda: _part("inner", options={"lam_hz": 5.0})),
    "inner.state": (["--decoupler-state", "reference"],
                    lambda: _part("inner", state="reference")),
    "inner.inertia_only": (["--inertia-only"], lambda: _part("inner", inertia_only=True)),
    "inner.backend": (["--decoupler-backend", "bps"], lambda: _part("inner", backend="bps")),
    "actuators.kind": (["--actuators", "dc_motor"], lambda: _part("actuators", kind="dc_motor")),
    "actuators.motor": (
        ["--motor", '{"resistance_ohm": [1, 2, 3], "inductance_h": [0.001, 0.001, 0.001], '
                    '"torque_constant": [1, 1, 1], "back_emf": [1, 1, 1]}'],
        lambda: _part("actuators", motor=DCMotorParameters(
            resistance_ohm=(1.0, 2.0, 3.0), inductance_h=(1e-3, 1e-3, 1e-3),
            torque_constant=(1.0, 1.0, 1.0), back_emf=(1.0, 1.0, 1.0)))),
    "vertical.mode": (["--vertical", "controlled"], lambda: _part("vertical", mode="controlled")),
    "vertical.position_m": (["--vertical-position-m", "0.2"],
                            lambda: _part("vertical", position_m=0.2)),
    "vertical.gains": (["--vertical-gains", '{"gain": 2.0}'], lambda: _part(
        "vertical", gains=dataclasses.replace(TABLE_N1_GAINS, gain=2.0))),
    "vertical.error_bound_m": (["--vertical-error-bound-m", "0.01"],
                               lambda: _part("vertical", error_bound_m=0.01)),
    "joint_friction": (["--joint-friction", '{"fc": [1, 0.5, 0.2]}'], lambda: LoopConfig(
        joint_friction=JointFriction(fc=(1.0, 0.5, 0.2)))),
    "decoupler_friction": (["--decoupler-friction", '{"fv": [0.1, 0.2, 0.3]}'],
                           lambda: LoopConfig(decoupler_friction=JointFriction(
                               fv=(0.1, 0.2, 0.3)))),
    "joint_stiffness": (["--joint-stiffness", '{"stiffness": [0.3, 0.1, 0.02]}'],
                        lambda: LoopConfig(joint_stiffness=JointStiffness(
                            stiffness=(0.3, 0.1, 0.02)))),
}


# ------------------------------------------------------------------ one option per field
def test_every_config_field_has_an_option_or_a_reason():
    # derived from config_fields(): a field added to LoopConfig without a flag fails here
    assert set(FIELDS) == set(FLAGS) | set(NOT_FLAGS)
    assert not set(FLAGS) & set(NOT_FLAGS)
    assert set(SPECIAL) <= set(FLAGS)
    options = {o for a in build_parser()._scara_subparsers["simulate"]._actions
               for o in a.option_strings}
    missing = {name: flag for name, flag in FLAGS.items() if flag not in options}
    assert not missing


def test_the_help_text_is_the_field_doc():
    sub = build_parser()._scara_subparsers["simulate"]
    helps = {o: a.help for a in sub._actions for o in a.option_strings}
    for f in config_fields():
        if f.name in FLAGS and f.name not in SPECIAL:
            assert f.doc in helps[FLAGS[f.name]], f.name


def test_no_flag_gives_the_default_config():
    assert _config() == LoopConfig()


@pytest.mark.parametrize("name", FIELDS)
def test_a_flag_sets_its_field(name):
    if name in NOT_FLAGS:
        pytest.skip(NOT_FLAGS[name])
    assert set(SAMPLES) == set(FLAGS)               # a sample for every flag
    argv, expected = SAMPLES[name]
    got = _config(*argv)
    assert got == expected(), name
    assert got != LoopConfig()


def test_flags_override_a_loop_config_file_at_their_dotted_names(tmp_path):
    path = tmp_path / "loop.toml"
    LoopConfig(outer_loop="pd", motion=6, hardware=HardwareConfig(sample_rate_hz=4000.0,
                                                                   dac=False)).write(path)
    got = _config("--config", str(path), "--motion", "3", "--delay-ms", "0.1")
    assert got == LoopConfig(outer_loop="pd", motion=3, hardware=HardwareConfig(
        sample_rate_hz=4000.0, dac=False, delay_s=1e-4))


def test_gain_flags_change_a_files_gains_table(tmp_path):
    path = tmp_path / "loop.toml"
    base = REPORT_GAINS["observer_corrector"].replace(observer_hz=(20.0, 20.0, 20.0))
    LoopConfig(gains=base).write(path)
    got = _config("--config", str(path), "--wd-hz", "5,5,5")
    assert got == LoopConfig(gains=base.replace(wd_hz=(5.0, 5.0, 5.0)))
    assert _config("--config", str(path), "--gains", "report") == LoopConfig(
        gains=REPORT_GAINS["observer_corrector"])            # --gains: a new base table


# ------------------------------------------------------------------ files
def test_a_loop_config_file_runs_the_same_loop_as_the_flags(tmp_path, capsys):
    path = tmp_path / "loop.toml"
    cfg = LoopConfig(outer_loop="pd", motion=6, flexible=False,
                     hardware=HardwareConfig(sample_rate_hz=4000.0, quantize=False))
    cfg.write(path)
    assert LoopConfig.from_file(path) == cfg
    a, b = tmp_path / "file.csv", tmp_path / "flags.csv"
    assert main(["simulate", "--config", str(path), "--duration", "0.15", "--csv", str(a),
                 "--json"]) == 0
    from_file = json.loads(capsys.readouterr().out)
    assert main(["simulate", "--outer-loop", "pd", "--motion", "6", "--no-flexible",
                 "--sample-rate-hz", "4000", "--no-quantize", "--duration", "0.15",
                 "--csv", str(b), "--json"]) == 0
    from_flags = json.loads(capsys.readouterr().out)
    assert a.read_bytes() == b.read_bytes()                  # bit-identical time series
    assert from_file["metrics"] == from_flags["metrics"]
    assert from_file["settings"] == from_flags["settings"]
    assert from_file["settings"]["sample_rate_hz"] == 4000.0


def test_a_loop_config_files_move_sequence_runs_and_reports_its_last_stop(tmp_path, capsys):
    """simulate --config with a MoveSequence (what LoopConfig.write puts in the file for
    one): it ran, then raised AttributeError (a MoveSequence has no v_max of its own) with
    a traceback. Now exit 0, no limits in settings.motion, and the metrics those of the
    same loop through the API: the settling time from the second move's end, where the
    commanded velocity last becomes zero (1.0 rad at 3 rad/s, 8 rad/s^2: a triangle of
    2 sqrt(1 / 8) s, 3^2 / 8 > 1 rad; then 1.2 rad at 2 rad/s, 9 rad/s^2: a trapezoid of
    1.2 / 2 + 2 / 9 s; 0.3 s apart, from t = 0.2 s)."""
    import math

    from scara_drake import MoveSequence, PointToPoint, build_closed_loop, simulate

    m1 = PointToPoint([0, 0, 0], [1.0, -0.5, 0.3], [3, 4, 5], [8, 12, 20], t_start=0.2)
    m2 = PointToPoint([1.0, -0.5, 0.3], [1.0, 0.7, 0.3], 2.0, 9.0)
    seq = MoveSequence([m1, m2], dwell=0.3)
    first = 0.2 + 2 * math.sqrt(1.0 / 8)
    ends = [first, first + 0.3 + 1.2 / 2 + 2 / 9]
    assert seq.commanded_velocity_zero_time() == pytest.approx(ends, abs=1e-12)
    cfg = LoopConfig(outer_loop="pd", motion=seq, flexible=False)
    path = tmp_path / "loop.toml"
    cfg.write(path)
    assert main(["simulate", "--config", str(path), "--duration", "3.2", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    motion_settings = out["settings"]["motion"]
    assert motion_settings["v_max_rad_s"] is None and motion_settings["a_max_rad_s2"] is None
    assert motion_settings["duration_s"] == pytest.approx(ends[1] - 0.2, abs=1e-12)
    r = simulate(build_closed_loop(cfg), 3.2)
    thr = 8e-5                                   # Table 6.4's band (section 6.4)
    for j, name in enumerate(("shoulder", "elbow", "wrist")):
        assert out["metrics"][name] == pytest.approx(r.metrics()[name])
        e = np.abs(r.error[:, j])
        late = np.nonzero((r.t >= ends[1] - 1e-12) & (e >= thr))[0]
        assert late.size == 0 or late[-1] + 1 < r.t.size         # settled in the record
        own = 0.0 if late.size == 0 else float(r.t[late[-1] + 1] - ends[1])
        assert out["metrics"][name]["settling_time_s"] == pytest.approx(own, abs=1e-12)
    assert main(["simulate", "--config", str(path), "--duration", "2.4"]) == 0
    assert "the file's motion MoveSequence" in capsys.readouterr().out


def test_model_error_and_payload_act_on_the_files_arm(tmp_path):
    """A LoopConfig file of a non-nominal arm (R1 0.25, R2 0.18, m3 2.6 kg, R3 0.12 m):
    --model-error E perturbs THAT arm (App. G: R1, R2 exact, each of the nine inertial
    parameters scaled by 1 +/- E) -- it gave the nominal arm's worst case, R1 = R2 =
    0.21 m, a far larger error than E; --payload puts the mass at the file's R3 (eqs.
    G.1-G.3: m3 + mp, (m3 L3 + mp R3) / (m3 + mp)), not at the nominal 0.25 m; and a
    file's motion table (a MoveSequence) takes --model-error (it was refused as 'got
    dict')."""
    from scara_drake import MoveSequence, PointToPoint
    from scara_drake.parameters import INERTIAL_FIELDS

    arm = NOMINAL.replace(R1=0.25, R2=0.18, m3=2.6, R3=0.12)
    seq = MoveSequence([PointToPoint([0, 0, 0], [1.0, -0.5, 0.3], 3.0, 8.0),
                        PointToPoint([1.0, -0.5, 0.3], [1.0, 0.7, 0.3], 2.0, 9.0)], dwell=0.3)
    path = tmp_path / "loop.toml"
    LoopConfig(outer_loop="pd", motion=seq, plant_params=arm).write(path)
    got = _config("--config", str(path), "--model-error", "0.07", "--model-error-at", "end")
    assert got.plant_params == arm
    model = got.model_params
    assert (model.R1, model.R2, model.R3) == (0.25, 0.18, 0.12)
    for name in INERTIAL_FIELDS:
        ratio = getattr(model, name) / getattr(arm, name)
        assert min(abs(ratio - 0.93), abs(ratio - 1.07)) < 1e-12, name
    got = _config("--config", str(path), "--payload", "0.3")
    m3, L3 = arm.m3 + 0.3, (arm.m3 * arm.L3 + 0.3 * 0.12) / (arm.m3 + 0.3)
    assert got.plant_params.m3 == pytest.approx(m3, rel=1e-15)
    assert got.plant_params.L3 == pytest.approx(L3, rel=1e-15)
    assert got.model_params == arm                    # the payload unknown to the model
    got = _config("--config", str(path), "--payload", "0.3", "--model-error", "0.05")
    assert got.model_params.m3 / arm.m3 == pytest.approx(1.05) or \
        got.model_params.m3 / arm.m3 == pytest.approx(0.95)
    assert got.model_params.R1 == 0.25


@pytest.mark.parametrize("text, names", [
    ("[hardware]\nbogus = 1\n", "hardware.bogus"),                       # unknown key
    ("[hardware]\nsample_rate_hz = \"fast\"\n", "hardware.sample_rate_hz"),  # wrong type
    ("[hardware]\ndelay_s = 0.5\n", "hardware.delay_s"),                 # out of range
    ("outer_loop = \"pid\"\n", "outer_loop"),
    ("[vertical]\nmode = \"floating\"\n", "vertical.mode"),
])
def test_a_bad_loop_config_file_is_one_line_naming_the_key(tmp_path, capsys, text, names):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    assert main(["simulate", "--config", str(path)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("scara-drake simulate: error: --config")
    assert names in err and str(path) in err


@pytest.mark.parametrize("argv, option", [
    (["--sample-rate-hz", "8000"], "--sample-rate-hz"),  # the default delay beyond 1/8 ms
    (["--delay-ms", "2"], "--delay-ms"),
    (["--vertical", "controlled", "--vertical-position-m", "2"], "--vertical-position-m"),
    (["--inner-options", "[1]"], "--inner-options"),
    (["--motor", '{"ohm": 1}'], "--motor"),
])
def test_a_bad_flag_is_one_line_naming_the_option(capsys, argv, option):
    assert main(["simulate", *argv]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and option in err.split("error:")[1].split(":")[0]


def test_the_two_kinds_of_file_are_told_apart_by_their_top_level(tmp_path, capsys):
    assert not is_loop_config({"simulate": {"motion": 3}, "frf": {"q": [0, 0, 0]}})
    assert not is_loop_config({"vertical": {"start": 0.2}})      # the vertical command's
    assert is_loop_config({"vertical": {"mode": "controlled"}})  # LoopConfig's [vertical]
    assert is_loop_config({"outer_loop": "pd"}) and is_loop_config({"hardware": {}})
    path = tmp_path / "loop.toml"
    LoopConfig().write(path)
    assert main(["frf", "--config", str(path)]) == 2             # simulate's only
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "LoopConfig file" in err


# ------------------------------------------------------------------ --structure
@pytest.mark.parametrize("command", ["loops", "tune", "requirements", "export"])
def test_structure_is_a_deprecated_alias_of_outer_loop(command, capsys):
    parser = build_parser()
    args = parser.parse_args([command, "--structure", "pd"])
    assert args.outer_loop == "pd"
    err = capsys.readouterr().err
    assert err == f"scara-drake {command}: warning: --structure is deprecated; use " \
                  "--outer-loop\n"
    args = parser.parse_args([command, "--outer-loop", "pd"])
    assert args.outer_loop == "pd" and capsys.readouterr().err == ""


def test_the_package_never_triggers_its_own_deprecations(tmp_path):
    script = f"""
import scara_drake.studies as studies
from scara_drake.cli import main
from scara_drake.analysis.loops import open_loop, tune
assert main(["simulate", "--outer-loop", "pd", "--motion", "6", "--duration", "0.05"]) == 0
assert main(["loops", "--outer-loop", "pd", "--q", "180,180,180", "--n-freq", "40"]) == 0
assert main(["export", "--outer-loop", "pd", "--header", r"{tmp_path / 'c.h'}",
             "--json-file", r"{tmp_path / 'c.json'}"]) == 0
la = open_loop([3.14, 3.14, 3.14], outer_loop="pd", freqs_hz=[5.0, 20.0])
assert la.outer_loop == "pd"
studies.tables_g()
"""
    run = subprocess.run([sys.executable, "-W", "error::DeprecationWarning", "-c", script],
                         cwd=ROOT, capture_output=True, text=True, timeout=900)
    assert run.returncode == 0, run.stderr[-2000:]


def test_joint_friction_flags_reach_the_plant_and_the_decoupler(capsys):
    """--joint-friction puts Coulomb + viscous friction into the plant (section 8.2) and
    --decoupler-friction compensates it: the compensated run tracks motion 1 at least ten
    times better than the uncompensated one, a bad value names the option (exit 2)."""
    import json

    from scara_drake.cli import main

    table = '{"fc": [1.0, 0.5, 0.2], "fv": [0.1, 0.1, 0.1]}'
    runs = {}
    for name, extra in (("plain", []), ("compensated", ["--decoupler-friction", table])):
        assert main(["simulate", "--motion", "1", "--duration", "0.5", "--json",
                     "--joint-friction", table, *extra]) == 0
        out = json.loads(capsys.readouterr().out)
        runs[name] = max(out["metrics"][j]["max_error_rad"] for j in ("shoulder", "elbow"))
    assert runs["compensated"] * 10 < runs["plain"]
    assert main(["simulate", "--joint-friction", '{"fc": [-1.0, 0.5, 0.2]}']) == 2
    assert "--joint-friction" in capsys.readouterr().err
