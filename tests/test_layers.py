"""The layering rule of the package (README, "Architecture"), checked on the source.

Bottom to top: the LTI core and the machine's constants; the model (parameters, dynamics,
kinematics, trajectories, gains); ``systems/`` (every block of Figs. 3.1, 4.1, 5.2); diagram
assembly; simulation; analysis; studies, report, CLI, export. A module imports only from its
own layer or below, at module level; a function-level import only for an optional
dependency.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

import scara_drake

ROOT = Path(scara_drake.__file__).parent
PACKAGE = "scara_drake"

#: Layer of each top-level module or subpackage (the package's own __init__ is the facade).
LAYERS = {
    "constants": 0, "configurations": 0, "validators": 0, "lti": 0, "progress": 0,
    "outputs": 0, "datafile": 0, "_mplbackend": 0, "limit_cycle": 0,
    "parameters": 1, "dynamics": 1, "kinematics": 1, "trajectory": 1, "gains": 1, "arm": 1,
    "systems": 2,
    "diagrams": 3, "loop_config": 3, "outer_loops": 3, "arm_loop": 3,
    "settling": 2,
    "simulation": 4, "sim_record": 4, "vertical": 4, "batched": 4,
    "analysis": 5, "identification": 5,
    "studies": 6, "calibration": 6, "report": 6, "report_twin": 6, "arm_report": 6,
    "cli": 6, "export": 6,
    "config": 6, "testing": 6,
    "__init__": 6,
}
#: Optional dependencies a function may import lazily.
OPTIONAL = {"yaml", "dask", "distributed", "tqdm"}
#: Heavy dependencies imported where they are used, not at import time (issue 20 item 11:
#: python-control, scipy.signal/linalg/optimize and matplotlib cost about 2 s of
#: ``import scara_drake``; tests/test_startup.py checks that they stay out).
HEAVY = {"control", "scipy", "matplotlib"}
#: Standard-library modules as costly (importlib.metadata: 0.1 s of email and zipfile
#: parsing, needed only to check an unusual MPLBACKEND).
HEAVY |= {"importlib"}
#: In the CLI, a command body (and the package facade's main) may import the package's
#: own modules where it needs them, so that ``scara-drake --help`` and the other commands
#: do not pay for them (the layer rule still holds for these imports: the layer-order
#: test walks function bodies too).


def _modules() -> list[Path]:
    return sorted(p for p in ROOT.rglob("*.py"))


def _name(path: Path) -> str:
    rel = path.relative_to(ROOT.parent).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def _top(module: str) -> str:
    """The layer key of a dotted scara_drake module name."""
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else "__init__"


def _resolve(path: Path, node: ast.ImportFrom | ast.Import) -> list[str]:
    """The scara_drake modules an import statement loads (empty for other packages)."""
    if isinstance(node, ast.Import):
        return [a.name for a in node.names if a.name.split(".")[0] == PACKAGE]
    here = _name(path).split(".")
    if node.level:
        base = here if path.name == "__init__.py" else here[:-1]
        base = base[:len(base) - (node.level - 1)]
        mod = ".".join(base + ([node.module] if node.module else []))
    else:
        mod = node.module or ""
    if mod.split(".")[0] != PACKAGE:
        return []
    out = []
    for alias in node.names:
        sub = f"{mod}.{alias.name}"
        is_module = (ROOT.parent / Path(*sub.split("."))).with_suffix(".py").exists() or \
            (ROOT.parent / Path(*sub.split("."))).is_dir()
        out.append(sub if is_module else mod)
    return out


@pytest.mark.parametrize("path", _modules(), ids=lambda p: str(p.relative_to(ROOT)))
def test_imports_flow_downward(path):
    me = _top(_name(path))
    assert me in LAYERS, f"{path.relative_to(ROOT)} is in no layer: add it to LAYERS"
    tree = ast.parse(path.read_text())
    for node in ast.walk(tree):
        if not isinstance(node, ast.Import | ast.ImportFrom):
            continue
        for target in _resolve(path, node):
            other = _top(target)
            assert LAYERS[other] <= LAYERS[me], (
                f"{path.relative_to(ROOT)}:{node.lineno} imports {target} "
                f"(layer {LAYERS[other]}) from layer {LAYERS[me]}")


@pytest.mark.parametrize("path", _modules(), ids=lambda p: str(p.relative_to(ROOT)))
def test_imports_at_module_level(path):
    tree = ast.parse(path.read_text())
    for fn in ast.walk(tree):
        if not isinstance(fn, ast.FunctionDef | ast.AsyncFunctionDef):
            continue
        for node in ast.walk(fn):
            if isinstance(node, ast.Import | ast.ImportFrom):
                names = [a.name for a in node.names] if isinstance(node, ast.Import) \
                    else [node.module or ""]
                if path.relative_to(ROOT).parts[0] == "cli" and \
                        isinstance(node, ast.ImportFrom) and node.level >= 1:
                    continue
                assert all(n.split(".")[0] in OPTIONAL | HEAVY for n in names), (
                    f"{path.relative_to(ROOT)}:{node.lineno} imports {names} inside "
                    f"{fn.name}(); only optional or heavy dependencies "
                    f"({sorted(OPTIONAL | HEAVY)}) may")


def test_systems_know_nothing_of_the_layers_above():
    # the rule the issue states explicitly, on top of the general one
    banned = {"analysis", "diagrams", "simulation", "studies", "report", "cli", "export"}
    for path in (ROOT / "systems").rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Import | ast.ImportFrom):
                for target in _resolve(path, node):
                    assert _top(target) not in banned, f"{path.name} imports {target}"


def test_the_checker_catches_an_upward_import(tmp_path):
    # the rule must be able to fail: an analysis import inside systems/ is reported
    fake = ROOT / "systems" / "velocity.py"
    node = ast.parse("from ..analysis import loops").body[0]
    assert _top(_resolve(fake, node)[0]) == "analysis"
    node = ast.parse("from .. import constants").body[0]
    assert _resolve(fake, node) == ["scara_drake.constants"]


def test_the_studies_package_sits_above_the_analysis_layer():
    # studies/ is a package (one module per chapter) in layer 6; analysis/uncertainty.py
    # (worst_case_model) in layer 5: importing studies from there is the upward import
    assert {_top(_name(p)) for p in (ROOT / "studies").glob("*.py")} == {"studies"}
    assert _top(_name(ROOT / "analysis" / "uncertainty.py")) == "analysis"
    node = ast.parse("from ..studies import worst_case_model").body[0]
    target = _resolve(ROOT / "analysis" / "uncertainty.py", node)[0]
    assert LAYERS[_top(target)] > LAYERS["analysis"]
    node = ast.parse("from .. import identification").body[0]
    assert _resolve(ROOT / "studies" / "identification.py", node) == \
        ["scara_drake.identification"]


def test_every_subpackage_is_listed_for_installation():
    """pyproject.toml lists the packages explicitly (sdf/ is mapped in as scara_drake.sdf):
    a subpackage missing there works in an editable checkout but not in an installed
    wheel, so every folder with an __init__.py must be on the list."""
    import tomllib
    listed = set(tomllib.loads((ROOT.parent / "pyproject.toml").read_text())
                 ["tool"]["setuptools"]["packages"])
    found = {_name(p) for p in ROOT.rglob("__init__.py")}
    assert found - listed == set()
    assert listed - found == {"scara_drake.sdf"}
