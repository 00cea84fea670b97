"""scripts/crossval_twin.py's options (the fold fits themselves run in the script, not
here)."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import pytest

SCRIPT = Path(__file__).resolve().parents[1] / "scripts" / "crossval_twin.py"


def test_crossval_script_refuses_a_non_optional_effect(monkeypatch, capsys):
    spec = importlib.util.spec_from_file_location("crossval_twin", SCRIPT)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    monkeypatch.setattr(sys, "argv", ["crossval_twin.py", "--with", "ktau_elbow"])
    with pytest.raises(SystemExit) as err:
        mod.main()
    assert err.value.code == 2
    assert "ktau_elbow" in capsys.readouterr().err
