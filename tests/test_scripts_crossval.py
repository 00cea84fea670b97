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


def _module():
    spec = importlib.util.spec_from_file_location("crossval_twin", SCRIPT)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_crossval_script_leaves_default_effects_out_and_refuses_others(monkeypatch, capsys):
    # the wires' rule compared the default model with the one without wires: --without
    # gives the 16 effects it ran with, in the default order
    from scara_drake import calibration
    mod = _module()
    seen = {}

    def fake(**kw):
        seen.update(kw)
        raise SystemExit(0)

    monkeypatch.setattr(calibration, "cross_validate", fake)
    wires = ["wire_shoulder", "wire_elbow", "wire_wrist"]
    monkeypatch.setattr(sys, "argv", ["crossval_twin.py", "--without", *wires])
    with pytest.raises(SystemExit):
        mod.main()
    assert seen["effects"] == tuple(e for e in calibration.DEFAULT_FIT_EFFECTS
                                    if e not in wires)
    assert len(seen["effects"]) == 16
    monkeypatch.setattr(sys, "argv", ["crossval_twin.py", "--without", "stribeck_elbow"])
    with pytest.raises(SystemExit) as err:
        mod.main()
    assert err.value.code == 2 and "stribeck_elbow" in capsys.readouterr().err
