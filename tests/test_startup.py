"""``import scara_drake`` leaves the heavy libraries unloaded (issue 20 item 11).

python-control (1.4 s: it loads scipy.signal and matplotlib.pyplot), scipy.signal,
scipy.optimize and matplotlib are imported by the functions that use them, so that
``import scara_drake`` and ``scara-drake --help`` cost little more than pydrake itself
(scripts/bench_startup.py times it; this test is not timed).  Each check is a fresh
interpreter: the test process has long imported everything.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
HEAVY = ("control", "matplotlib", "matplotlib.pyplot", "scipy.signal", "scipy.optimize")


def _loaded_after(code: str) -> dict[str, bool]:
    probe = (f"import sys\n{code}\nimport json\n"
             f"print(json.dumps({{m: m in sys.modules for m in {list(HEAVY)!r}}}))")
    out = subprocess.run([sys.executable, "-c", probe], cwd=ROOT, check=True,
                         capture_output=True, text=True).stdout
    return json.loads(out.strip().splitlines()[-1])


@pytest.mark.parametrize("code", ["import scara_drake", "import scara_drake.cli"])
def test_import_does_not_load_heavy_libraries(code):
    loaded = _loaded_after(code)
    assert not any(loaded.values()), {m for m, v in loaded.items() if v}


def test_the_probe_sees_a_heavy_import():
    # the check can fail: python-control loaded explicitly is seen (with scipy.signal)
    loaded = _loaded_after("import scara_drake\nimport control")
    assert loaded["control"] and loaded["scipy.signal"]


def test_the_functions_still_load_them_when_used():
    # LinearModel.to_control imports python-control where it is needed
    loaded = _loaded_after("import scara_drake as sd\n"
                           "sd.lti.LinearModel.from_tf([1.0], [1.0, 1.0]).to_control()")
    assert loaded["control"]


def test_the_facade_loads_each_name_on_first_use():
    """``import scara_drake`` imports no pydrake (the names load on first use, PEP 562);
    every name of ``__all__`` is then the object its defining module holds, ``dir()``
    lists them, a subpackage is an attribute as with eager imports, and a wrong name is an
    AttributeError naming it."""
    import importlib

    probe = ("import sys, scara_drake\n"
             "print(sorted(m for m in sys.modules if m.startswith('pydrake')))")
    out = subprocess.run([sys.executable, "-c", probe], cwd=ROOT, check=True,
                         capture_output=True, text=True).stdout
    assert out.strip() == "[]"
    import scara_drake as sd

    for name in sd.__all__:
        module = importlib.import_module(sd._LAZY[name], "scara_drake")
        assert getattr(sd, name) is getattr(module, name), name
    assert set(sd.__all__) <= set(dir(sd))
    assert sd.lti.LinearModel is importlib.import_module("scara_drake.lti").LinearModel
    with pytest.raises(AttributeError, match="no_such_name"):
        sd.no_such_name  # noqa: B018


def test_top_level_help_is_the_parsers_and_imports_no_library():
    """``scara-drake --help`` is answered from cli.COMMAND_HELP without the commands'
    modules: the same text as the full parser's help, the same commands in the same
    order, and no pydrake (nor any scara_drake module beyond the facade) loaded."""
    from scara_drake import cli
    from scara_drake.cli import app

    parser = app.build_parser()
    assert cli.top_level_help() == parser.format_help()
    assert cli.COMMANDS == app.COMMANDS
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    assert {a.dest: a.help for a in sub._choices_actions} == cli.COMMAND_HELP
    probe = ("import sys\nfrom scara_drake.cli import main\ncode = main(['--help'])\n"
             "print(code, sorted(m for m in sys.modules if m.startswith(('pydrake', "
             "'scara_drake.'))))")
    out = subprocess.run([sys.executable, "-c", probe], cwd=ROOT, check=True,
                         capture_output=True, text=True).stdout
    assert out.strip().splitlines()[-1] == \
        "0 ['scara_drake._mplbackend', 'scara_drake.cli', 'scara_drake.cli.parsing']"
