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


def _captured(monkeypatch) -> tuple:
    """The script module and a dict that receives cross_validate's keywords (the fake
    stops the script there)."""
    from scara_drake import calibration
    seen: dict = {}

    def fake(**kw):
        seen.update(kw)
        raise SystemExit(0)

    monkeypatch.setattr(calibration, "cross_validate", fake)
    return _module(), seen


def test_crossval_script_adds_optional_and_leaves_default_effects_out(monkeypatch, capsys):
    # the wires' rule scored the default effects with the wires added (--with); --without
    # leaves default effects out, in the default order; either refuses the other kind
    from scara_drake import calibration
    mod, seen = _captured(monkeypatch)
    wires = ["wire_shoulder", "wire_elbow", "wire_wrist"]
    monkeypatch.setattr(sys, "argv", ["crossval_twin.py", "--with", *wires])
    with pytest.raises(SystemExit):
        mod.main()
    assert seen["effects"] == tuple(calibration.DEFAULT_FIT_EFFECTS) + tuple(wires)
    assert len(seen["effects"]) == 19
    monkeypatch.setattr(sys, "argv", ["crossval_twin.py", "--without", "plant_blend"])
    with pytest.raises(SystemExit):
        mod.main()
    assert seen["effects"] == tuple(e for e in calibration.DEFAULT_FIT_EFFECTS
                                    if e != "plant_blend")
    monkeypatch.setattr(sys, "argv", ["crossval_twin.py", "--without", "stribeck_elbow"])
    with pytest.raises(SystemExit) as err:
        mod.main()
    assert err.value.code == 2 and "stribeck_elbow" in capsys.readouterr().err


def test_crossval_script_holds_the_stick_slip_law_fixed(monkeypatch, capsys):
    from scara_drake import calibration
    mod, seen = _captured(monkeypatch)
    monkeypatch.setattr(sys, "argv", ["crossval_twin.py", "--stick-slip", "1"])
    with pytest.raises(SystemExit):
        mod.main()
    assert seen["fixed"] == {"stick_slip": 1.0}
    assert seen["effects"] == tuple(calibration.DEFAULT_FIT_EFFECTS)
    monkeypatch.setattr(sys, "argv", ["crossval_twin.py"])
    with pytest.raises(SystemExit):
        mod.main()
    assert seen["fixed"] == {}                  # the regularised law: nothing held
    for bad in ("0", "1.5", "-0.2"):
        monkeypatch.setattr(sys, "argv", ["crossval_twin.py", "--stick-slip", bad])
        with pytest.raises(SystemExit) as err:
            mod.main()
        assert err.value.code == 2
        assert f"--stick-slip must be in (0, 1], got {float(bad)!r}" in capsys.readouterr().err
