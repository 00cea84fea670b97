"""The size rule of the package (README, "Architecture"; issue 27): no module over 800
non-blank lines, no function over 80 code lines (docstrings, comments and blank lines not
counted), checked on the source."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

import scara_drake

ROOT = Path(scara_drake.__file__).parent
MAX_MODULE_LINES = 800
MAX_FUNCTION_LINES = 80
#: Modules allowed over the limits: none since issue 27 (a new entry needs a reason here).
ALLOWED: set[str] = set()


def _docstring_lines(node: ast.AST) -> set[int]:
    if not isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef | ast.ClassDef):
        return set()
    body = node.body
    if body and isinstance(body[0], ast.Expr) and isinstance(body[0].value, ast.Constant) \
            and isinstance(body[0].value.value, str):
        return set(range(body[0].lineno, body[0].end_lineno + 1))
    return set()


def code_lines(source: str, fn: ast.FunctionDef | ast.AsyncFunctionDef) -> int:
    """Lines of ``fn`` (nested definitions included) holding code: not blank, not only a
    comment, not part of a docstring of ``fn`` or of anything defined inside it."""
    lines = set(range(fn.lineno, fn.end_lineno + 1))
    for node in ast.walk(fn):
        lines -= _docstring_lines(node)
    text = source.splitlines()
    return sum(1 for n in lines if text[n - 1].strip() and not text[n - 1].strip().startswith("#"))


def _modules() -> list[Path]:
    return sorted(p for p in ROOT.rglob("*.py") if p.relative_to(ROOT).as_posix() not in ALLOWED)


@pytest.mark.parametrize("path", _modules(), ids=lambda p: str(p.relative_to(ROOT)))
def test_module_and_function_size(path):
    source = path.read_text()
    n = sum(1 for line in source.splitlines() if line.strip())
    assert n <= MAX_MODULE_LINES, f"{path.relative_to(ROOT)}: {n} non-blank lines"
    for fn in ast.walk(ast.parse(source)):
        if isinstance(fn, ast.FunctionDef | ast.AsyncFunctionDef):
            c = code_lines(source, fn)
            assert c <= MAX_FUNCTION_LINES, (
                f"{path.relative_to(ROOT)}:{fn.lineno} {fn.name}() has {c} code lines")


def test_the_counter_skips_docstrings_and_comments():
    src = 'def f(x):\n    """Doc\n    string."""\n    # comment\n\n    y = x  # inline\n' \
          '    def g():\n        """Inner."""\n        return y\n    return g\n'
    fn = ast.parse(src).body[0]
    assert code_lines(src, fn) == 5          # def f, y = x, def g, return y, return g


def test_the_allow_list_names_existing_modules():
    # an entry for a module that no longer exists (or was renamed) must be removed
    assert all((ROOT / name).exists() for name in ALLOWED)
