"""The exit codes and error lines of :func:`scara_drake.cli.app._run` (issue 26, the
CLI's argument checks; docs/mutation.md): a ``SystemExit``'s code as the shell sees it,
a command's own exit code, the command named in every error line, never an empty line.

Real command lines go through :func:`scara_drake.cli.main`; the cases no command reaches
today (a ``SystemExit`` without a code or with a message) replace the parse or the command
by a stub, as ``main``'s contract covers any command."""

from __future__ import annotations

import argparse

import pytest

from scara_drake import cli
from scara_drake.cli import app


def test_help_exits_0_and_prints_the_commands(capsys):
    # argparse's --help is SystemExit(0): 0 is not None, yet a success
    assert cli.main(["--help"]) == 0
    out = capsys.readouterr().out
    assert "simulate" in out and "pick-and-move" in out
    assert cli.main(["vertical", "--help"]) == 0
    assert "--stribeck" in capsys.readouterr().out


def test_a_usage_error_is_exit_2_and_a_missing_command_too(capsys):
    assert cli.main(["vertical", "--lam"]) == 2
    err = capsys.readouterr().err
    assert "--lam" in err and "Traceback" not in err
    # no command at all: argparse's usage error, not a StopIteration from the lookup
    assert cli.main([]) == 2
    assert "command" in capsys.readouterr().err


def test_a_commands_exit_code_is_the_processes():
    """A diverged vertical run is exit 4 (EXIT_DIVERGED), not folded to 0."""
    argv = ["vertical", "--lam", "1e6", "--gamma", "1e9", "--no-dac", "--error-bound-m",
            "1e300", "--duration", "2", "--json"]
    assert cli.main(argv) == cli.EXIT_DIVERGED == 4


def test_a_commands_refusal_names_the_command(capsys):
    assert cli.main(["vertical", "--gamma", "1,2"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("scara-drake vertical: error: --gamma: expected one value or "
                          "three (mass,fc,fv), got 2")
    assert err.count("\n") == 1


def _stub(monkeypatch, func=None, exc: BaseException | None = None) -> None:
    """``_parse`` replaced: raising ``exc``, or returning a ``tune`` namespace whose
    command is ``func``."""
    def parse(parser, argv):
        if exc is not None:
            raise exc
        return argparse.Namespace(command="tune", func=func)
    monkeypatch.setattr(app, "_parse", parse)


@pytest.mark.parametrize(("code", "expected"), [(None, 0), (0, 0), (3, 3), ("bad", 2)])
def test_a_system_exit_while_parsing_is_its_code_none_is_0_a_message_2(
        monkeypatch, code, expected):
    _stub(monkeypatch, exc=SystemExit(code))
    assert app._run(app.build_parser(), ["tune"]) == ("tune", expected, None)


@pytest.mark.parametrize(("code", "expected"), [(5, 5), ("bad", 2), (None, 2)])
def test_a_system_exit_inside_a_command_is_its_int_code_else_2(monkeypatch, code, expected):
    def func(args):
        raise SystemExit(code)
    _stub(monkeypatch, func)
    assert app._run(app.build_parser(), ["tune"]) == ("tune", expected, None)


@pytest.mark.parametrize("returned", [None, 0, 1, 3])
def test_a_commands_return_value_is_the_exit_code(monkeypatch, returned):
    _stub(monkeypatch, lambda args: returned)
    assert app._run(app.build_parser(), ["tune"]) == ("tune", returned or 0, None)


@pytest.mark.parametrize(("err", "line"), [
    (cli.CliError("  --x:\n bad   value "), "--x: bad value"),
    (cli.CliError(""), "CliError"), (ValueError("   "), "ValueError"),
    (FileNotFoundError(2, "No such file or directory", "a.csv"),
     "[Errno 2] No such file or directory: 'a.csv'")])
def test_an_error_is_one_line_and_never_empty(monkeypatch, capsys, err, line):
    def func(args):
        raise err
    _stub(monkeypatch, func)
    assert app._run(app.build_parser(), ["tune"]) == ("tune", 2, line)
    assert cli.main(["tune"]) == 2
    assert capsys.readouterr().err == f"scara-drake tune: error: {line}\n"
