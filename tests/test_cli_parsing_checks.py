"""Survivor tests of cli/parsing.py's mutation run (issue 26): the parser classes.

What a user gets from the CLI's argparse layer: ``scara-drake --help`` and ``--version``,
a command's ``--help`` with each default as documented (lists as 1,2,3, nothing for None
or False, no repeat when the help names its default), a refusal as one line
``<prog>: error: <message>`` with exit code 2, and negative numbers and triples taken as
values (``--q -90,0,0``, ``-.5``)."""

from __future__ import annotations

import argparse
import importlib.metadata
import re

import pytest

from scara_drake import __version__, cli
from scara_drake.cli.parsing import EXIT_USAGE, _Formatter, _Parser, top_parser

DESCRIPTION = ("Model, simulate and analyse the direct-drive SCARA of the report "
               "'MIMO Controller Design for a SCARA Robot'.")
EPILOG = "Run 'scara-drake <command> --help' for a command's options."
CONFIG_HELP = "configuration file for the command (as <command> --config)"


def _help_lines(text: str) -> dict[str, str]:
    """Each option's help, whitespace folded, by its first flag (argparse's two layouts:
    the help on the flag's line or on the next, indented, lines)."""
    out: dict[str, str] = {}
    key = None
    for line in text.splitlines():
        m = re.match(r"^  (-{1,2}[\w-]+|[a-z][\w-]*)(?:[ ,]|$)", line)
        if m:
            key = m.group(1)
            out[key] = line[m.end():]
        elif key and line.startswith("      "):
            out[key] += " " + line
        else:
            key = None
    return {k: " ".join(v.split()) for k, v in out.items()}


def _top_help(capsys) -> str:
    assert cli.main(["--help"]) == 0
    return capsys.readouterr().out


def test_top_help_names_the_program_the_report_and_how_to_get_a_commands_options(capsys):
    text = _top_help(capsys)
    assert text.startswith("usage: scara-drake [-h] [--version] [--config FILE] <command>")
    lines = text.splitlines()
    assert DESCRIPTION in lines  # raw description: one line, as written
    assert lines[-1] == EPILOG
    helps = _help_lines(text)
    assert helps["--config"] == f"FILE {CONFIG_HELP}"  # None default: nothing added
    assert helps["--version"] == "show program's version number and exit"


def test_top_parser_alone_has_the_same_prog_description_and_epilog():
    parser = top_parser()
    assert (parser.prog, parser.description, parser.epilog) == ("scara-drake", DESCRIPTION,
                                                                 EPILOG)
    assert parser.formatter_class is _Formatter


def test_version_prints_the_installed_distributions_version(capsys):
    version = importlib.metadata.version("scara-drake")  # pyproject's, at install time
    assert version == __version__
    assert cli.main(["--version"]) == 0
    out = capsys.readouterr()
    assert out.out == f"scara-drake {version}\n" and out.err == ""


def test_global_config_is_stored_as_global_config_with_metavar_file():
    parser = top_parser()
    (action,) = [a for a in parser._actions if "--config" in a.option_strings]
    assert action.option_strings == ["--config"]
    assert (action.dest, action.metavar, action.default) == ("global_config", "FILE", None)
    assert action.help == CONFIG_HELP
    assert parser.parse_args(["--config", "run.toml"]).global_config == "run.toml"
    assert parser.parse_args([]).global_config is None


def test_a_commands_help_shows_its_defaults_as_documented(capsys):
    assert cli.main(["frf", "--help"]) == 0
    helps = _help_lines(capsys.readouterr().out)
    assert helps["--q"] == "A,B,C configuration [deg] (default: 180,180,180)"  # a tuple, :g
    assert helps["--at"].endswith("(default: 1,10,100)")  # a list, :g
    assert helps["--f-max"].endswith("highest frequency [Hz] (default: 500.0)")
    assert helps["--n"].endswith("(default: 200)")
    assert "default" not in helps["--flexible"]  # False: nothing shown
    assert "default" not in helps["--csv"]  # None: nothing shown
    assert helps["--force"].endswith("(refused otherwise)")
    assert "default" not in helps["-h"]


def _demo_parser() -> argparse.ArgumentParser:
    p = _Parser(prog="demo")
    p.add_argument("--num", type=float, default=2.5, help="a number [m]")
    p.add_argument("--name", default="pd", help="a name")
    p.add_argument("--triple", default=(0.5, -90.0, 1e-6), help="a triple [deg]")
    p.add_argument("--freqs", default=[1.0, 10.0, 250.0], help="frequencies [Hz]")
    p.add_argument("--none", default=None, help="nothing by default")
    p.add_argument("--flag", action="store_true", help="a switch")
    p.add_argument("--keep", action="store_false", help="an inverse switch")
    p.add_argument("--hidden", default=argparse.SUPPRESS, help="a suppressed default")
    p.add_argument("--named", type=int, default=7, help="a count (default 7, sec. 6.3)")
    p.add_argument("--zero", type=int, default=0, help="a zero")
    p.add_argument("--nohelp", default=3)
    p.add_argument("where", nargs="?", default="here", help="a place")
    return p


def test_the_formatter_shows_each_default_except_empty_or_named_ones():
    helps = _help_lines(_demo_parser().format_help())
    assert helps["--num"] == "NUM a number [m] (default: 2.5)"
    assert helps["--name"] == "NAME a name (default: pd)"
    assert helps["--triple"] == "TRIPLE a triple [deg] (default: 0.5,-90,1e-06)"
    assert helps["--freqs"] == "FREQS frequencies [Hz] (default: 1,10,250)"
    assert helps["--none"] == "NONE nothing by default"
    assert helps["--flag"] == "a switch"
    assert helps["--keep"] == "an inverse switch (default: True)"
    assert helps["--hidden"] == "HIDDEN a suppressed default"
    assert helps["--named"] == "NAMED a count (default 7, sec. 6.3)"
    assert helps["--zero"] == "ZERO a zero (default: 0)"
    assert helps["--nohelp"] == "NOHELP"
    assert helps["where"] == "a place"  # positional: argparse's own rule, no default shown


def test_the_formatter_direct_call_on_each_kind_of_action():
    fmt = _Formatter("demo")
    actions = {a.dest: a for a in _demo_parser()._actions}
    got = {k: fmt._get_help_string(a) for k, a in actions.items()}
    assert got["freqs"] == "frequencies [Hz] (default: 1,10,250)"
    assert got["flag"] == "a switch"
    assert got["hidden"] == "a suppressed default"
    assert got["where"] == "a place"


def test_an_error_is_one_line_with_the_prog_and_exit_code_2(capsys):
    p = _demo_parser()
    with pytest.raises(SystemExit) as exc:
        p.error("bad\n   value\t here  ")
    assert exc.value.code == EXIT_USAGE == 2
    out = capsys.readouterr()
    assert out.out == "" and out.err == "demo: error: bad value here\n"
    with pytest.raises(SystemExit) as exc:
        p.parse_args(["--num", "x"])
    assert exc.value.code == 2
    assert capsys.readouterr().err == "demo: error: argument --num: invalid float value: 'x'\n"


def test_a_commands_error_through_main_is_one_line(capsys):
    assert cli.main(["frf", "--bogus", "a   b"]) == 2
    out = capsys.readouterr()
    assert out.out == ""
    assert out.err == "scara-drake frf: error: unrecognized arguments: --bogus a b\n"


def test_negative_numbers_and_triples_are_values():
    p = _demo_parser()
    args = p.parse_args(["--triple", "-90,0,0", "--num", "-.5", "--name", "-3"])
    assert (args.triple, args.num, args.name) == ("-90,0,0", -0.5, "-3")
    assert p.parse_args(["-.5"]).where == "-.5"
    with pytest.raises(SystemExit):
        p.parse_args(["--num", "-x"])  # not a number: an option, so --num lacks its value


def test_a_command_takes_a_negative_triple_and_reads_minus_point_5_as_a_value(capsys):
    from scara_drake.cli.app import build_parser

    args = build_parser().parse_args(["frf", "--q", "-90,0,0"])
    assert tuple(args.q) == (-90.0, 0.0, 0.0)
    # -.5 reaches --payload's own range check (not "expected one argument")
    assert cli.main(["frf", "--payload", "-.5"]) == 2
    assert capsys.readouterr().err == (
        "scara-drake frf: error: argument --payload: must be non-negative, got '-.5'\n")


def test_the_parser_passes_positional_and_keyword_arguments_on():
    p = _Parser("positional-prog", "usage: here")
    assert (p.prog, p.usage) == ("positional-prog", "usage: here")
    assert p.formatter_class is _Formatter
    q = _Parser(prog="kw", formatter_class=argparse.HelpFormatter)
    assert q.formatter_class is argparse.HelpFormatter
