"""Tests for the surviving mutants of scara_drake/config.py (issue 26, docs/mutation.md).

They live apart from the module's main test files so that mutmut re-tests only the
survivors when tests are added here: editing a test file resets every verdict of the
functions its tests cover (a full re-run of the module).
"""

from __future__ import annotations

import argparse

import pytest

from scara_drake import cli
from scara_drake.config import (
    ConfigError,
    _option_index,
    config_defaults,
    is_loop_config,
    load_config,
    normalize_key,
)


def _sub(name: str) -> argparse.ArgumentParser:
    return cli.build_parser()._scara_subparsers[name]


def test_keys_lose_only_their_leading_dashes_and_surrounding_space():
    assert normalize_key(" --sample-rate-hz ") == "sample_rate_hz"
    assert normalize_key("f-min-") == "f_min_"
    assert normalize_key("Xmotion") == "Xmotion"


def test_the_keys_a_section_accepts_are_its_long_options_dests_and_negated_flags():
    """Every ``--option`` and dest of the subcommand, plus X for each ``--no-X`` flag;
    never help, version or config (derived here from the parser's actions)."""
    parser = _sub("simulate")
    expected = set()
    for a in parser._actions:
        if not a.option_strings or a.dest in {"help", "version", "config", "func", "command"}:
            continue
        expected.add(a.dest)
        for opt in a.option_strings:
            if opt.startswith("--"):
                expected.add(opt[2:].replace("-", "_"))
                if opt.startswith("--no-") and a.nargs == 0:
                    expected.add(opt[5:].replace("-", "_"))
    index = _option_index(parser)
    assert set(index) == expected
    assert {"flexible", "dac", "quantize", "no_flexible", "sample_rate_hz"} <= expected
    assert "help" not in index and "config" not in index
    for key in ("help", "config"):
        with pytest.raises(ConfigError, match=f"unknown key '{key}' in \\[simulate\\]"):
            config_defaults(parser, {key: True}, section="simulate", source="c.toml")


def test_a_vertical_table_is_a_loop_config_only_with_loop_configs_vertical_keys(tmp_path):
    assert is_loop_config({"vertical": {"mode": "pd", "position_m": 0.1}}) is True
    assert is_loop_config({"vertical": {"controller": "pd", "move": [0, 0.05]}}) is False
    assert is_loop_config({"vertical": {"controller": "pd"}, "frf": {"n": 3}}) is False
    assert is_loop_config({"frf": {"n": 3}}) is False
    assert is_loop_config({"motion": 3}) is True
    assert is_loop_config([{"vertical": {"mode": "pd"}}]) is False
    assert is_loop_config("outer_loop") is False
    p = tmp_path / "v.toml"
    p.write_text('[vertical]\ncontroller = "pd"\n')
    assert load_config(p, cli.COMMANDS) == {"vertical": {"controller": "pd"}}
    p.write_text('[vertical]\nmode = "pd"\n')
    assert load_config(p, cli.COMMANDS, loop_config=True) == {}


def test_file_level_errors_are_the_documented_lines(tmp_path):
    p = tmp_path / "c.toml"
    p.write_text("motion = 1\n")
    with pytest.raises(ConfigError) as err:
        load_config(p, cli.COMMANDS)
    assert str(err.value) == (f"{p}: a LoopConfig file (outer_loop, motion, [hardware], ... at "
                              "the top) is read by simulate only; this command takes a table "
                              "of its options, e.g. [frf]")
    p.write_text("f-min = 1\n")
    with pytest.raises(ConfigError) as err:
        load_config(p, cli.COMMANDS)
    assert str(err.value) == (f"{p}: top-level key 'f-min' must be a table of options per "
                              "subcommand, e.g. [simulate]")
    p.write_text("[simulat]\nmotion = 1\n")
    with pytest.raises(ConfigError) as err:
        load_config(p, ["simulate", "frf"])
    assert str(err.value) == f"{p}: unknown section [simulat] (valid: simulate, frf)"
    p.write_text("[frf]\nf-min = 1\nf_min = 2\n")
    with pytest.raises(ConfigError) as err:
        load_config(p)
    assert str(err.value) == (f"{p}: [frf] f_min: given twice (dashes and underscores are "
                              "the same key)")


def test_a_yaml_file_that_is_not_a_table_is_refused(tmp_path):
    pytest.importorskip("yaml")
    p = tmp_path / "c.yaml"
    p.write_text("- simulate\n- frf\n")
    with pytest.raises(ConfigError) as err:
        load_config(p, cli.COMMANDS)
    assert str(err.value) == f"{p}: the file must hold one table per subcommand, e.g. [simulate]"


@pytest.mark.parametrize("value,message", [
    (float("inf"), "c.toml: [simulate] duration: must be finite, got inf"),
    ([[1.0], 2.0], "c.toml: [simulate] duration: expected numbers, got a nested list [[1.0], 2.0]"),
    ({"a": 1}, "c.toml: [simulate] duration: unsupported value {'a': 1}"),
    ([1.0, True], "c.toml: [simulate] duration: expected a value, got the boolean True"),
])
def test_values_a_command_line_cannot_hold_name_the_key(value, message):
    with pytest.raises(ConfigError) as err:
        config_defaults(_sub("simulate"), {"duration": value}, section="simulate",
                        source="c.toml")
    assert str(err.value) == message


def test_an_invalid_choice_lists_every_choice():
    parser = _sub("simulate")
    action = _option_index(parser)["outer_loop"][0]
    choices = ", ".join(repr(c) for c in action.choices)
    assert "'pd'" in choices and "'pd_lowpass'" in choices
    with pytest.raises(ConfigError) as err:
        config_defaults(parser, {"outer-loop": "pid"}, section="simulate", source="c.toml")
    assert str(err.value) == (f"c.toml: [simulate] outer-loop: invalid choice 'pid' "
                              f"(choose from {choices})")


def test_an_unknown_key_lists_the_valid_option_names_with_dashes():
    parser = _sub("frf")
    valid = sorted({a.option_strings[-1].lstrip("-") for a in parser._actions
                    if a.option_strings and a.dest not in {"help", "config"}})
    assert "f-min" in valid
    with pytest.raises(ConfigError) as err:
        config_defaults(parser, {"bogus": 1}, section="frf", source="c.toml")
    assert str(err.value) == f"c.toml: unknown key 'bogus' in [frf] (valid: {', '.join(valid)})"


def _parser() -> argparse.ArgumentParser:
    """Every kind of option config_defaults documents, beyond those the CLI has today."""
    p = argparse.ArgumentParser()
    p.add_argument("--fast", dest="speedy", action="store_true")
    p.add_argument("--at", type=float, nargs="+")
    p.add_argument("--maybe", type=float, nargs="*")
    p.add_argument("--one", type=float, nargs=1)
    p.add_argument("--pair", type=float, nargs=2)
    p.add_argument("--tag", type=int, action="append")
    p.add_argument("--n", type=int)
    return p


def test_flags_by_dest_arrays_by_nargs_and_repeatable_options():
    d = config_defaults(_parser(), {"speedy": True}, section="s", source="x")
    assert d == {"speedy": True}
    assert config_defaults(_parser(), {"fast": True}, section="s", source="x") == {"speedy": True}
    d = config_defaults(_parser(), {"speedy": False}, section="s", source="x")
    assert d == {"speedy": False}
    d = config_defaults(_parser(), {"at": [1, 2.5], "n": 3}, section="s", source="x")
    assert d == {"at": [1.0, 2.5], "n": 3}
    d = config_defaults(_parser(), {"at": 4, "maybe": [], "one": [7], "tag": 5},
                        section="s", source="x")
    assert d == {"at": [4.0], "maybe": [], "one": [7.0], "tag": [5]}
    assert config_defaults(_parser(), {"tag": []}, section="s", source="x") == {"tag": []}
    with pytest.raises(ConfigError) as err:
        config_defaults(_parser(), {"at": []}, section="s", source="x")
    assert str(err.value) == "x: [s] at: expected at least one value"
    with pytest.raises(ConfigError, match=r"^x: \[s\] one: expected 1 values, got 2$"):
        config_defaults(_parser(), {"one": [1, 2]}, section="s", source="x")
    with pytest.raises(ConfigError, match=r"^x: \[s\] pair: expected 2 values, got 3$"):
        config_defaults(_parser(), {"pair": [1, 2, 3]}, section="s", source="x")


def test_a_bad_entry_of_an_array_names_the_key():
    with pytest.raises(ConfigError, match=r"^x: \[s\] at: .*'abc'"):
        config_defaults(_parser(), {"at": [1, "abc"]}, section="s", source="x")
    with pytest.raises(ConfigError) as err:
        config_defaults(_parser(), {"at": [1, True]}, section="s", source="x")
    assert str(err.value) == "x: [s] at: expected a value, got the boolean True"
