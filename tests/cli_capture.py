"""Shared helpers of the CLI check tests: run ``scara_drake.cli.main`` in process and read
what a user sees (the JSON object; a refusal's one error line)."""

from __future__ import annotations

import json

from scara_drake import cli


def cli_json(capsys, *argv: str, code: int = 0) -> dict:
    """``argv`` with ``--json``: its exit code must be ``code``; the printed object."""
    assert cli.main([*argv, "--json"]) == code
    return json.loads(capsys.readouterr().out)


def cli_error(capsys, *argv: str) -> str:
    """A refused command line: exit code 2, nothing on stdout, one line on stderr."""
    assert cli.main(list(argv)) == 2
    out = capsys.readouterr()
    assert out.out == "" and out.err.count("\n") == 1, out.err
    return out.err.strip()
