"""scara_drake.studies as a package (issue 27): one module per chapter, every former name
importable from the package, compare_controllers as checked stages, worst_case_model in the
analysis layer."""

from __future__ import annotations

import ast
import importlib
import io
import math
import tokenize
from pathlib import Path

import numpy as np
import pytest

import scara_drake.analysis as analysis
from scara_drake import studies
from scara_drake.analysis import decoupling as dec
from scara_drake.parameters import ScaraParameters
from scara_drake.studies.inner_laws import COMPARISON_GAINS, ComparisonPlan

PACKAGE = Path(studies.__file__).parent
#: The top-level names of the former single module scara_drake/studies.py that scripts,
#: tests and the report use (public ones, and report.py's _signs_text).
FORMER_NAMES = (
    "COMPARISON_GAINS", "CONTROLLERS", "FIG_7_3_CASES", "REPORT_SECTION_7_3",
    "REPORT_TABLE_4_1", "REPORT_TABLE_6_3", "REPORT_TABLE_6_3_MOTIONS", "REPORT_TABLE_6_4",
    "REPORT_TABLE_7_1", "REPORT_TABLE_J_2", "SECTION_7_3_INITIAL_MASS_KG", "STRIBECK", "Study",
    "TABLE_7_1_MOTIONS", "TimeDomainWorstCase", "chapter_7", "compare_controllers",
    "decoupling_beyond_the_report", "fig_4_2", "fig_7_3", "fig_7_4",
    "flexible_model_comparison", "identification_accuracy", "identify_routes", "new_figure",
    "persistence_of_excitation", "pick_and_move", "plot_fig_4_2", "plot_fig_7_3",
    "plot_fig_7_4", "plot_identification_accuracy", "section_7_3", "table_2_1_identification",
    "table_2_2_identification", "table_4_1", "table_6_3_identification", "table_6_4",
    "table_6_4_identification", "table_7_1", "table_j2", "tables_g", "tables_i",
    "time_domain_worst_case", "worst_case_decoupling_signs", "worst_case_model", "_signs_text",
)
#: Module -> a chapter, appendix or table its docstring must name.
CHAPTERS = {"study": "report", "model": "Ch. 2", "decoupling": "App. G",
            "loop_shaping": "App. I", "time_domain": "App. J", "vertical": "Ch. 7",
            "identification": "App. K", "inner_laws": "Ch. 3 and 8", "worst_case": "App. G",
            "plotting": "Fig", "__init__": "chapter"}


def _code_lines(path: Path) -> tuple[int, dict[str, int]]:
    """Non-blank lines of the module and code lines per function (docstrings, comments and
    blank lines not counted)."""
    src = path.read_text()
    tree = ast.parse(src)
    docs: set[int] = set()
    for node in ast.walk(tree):
        body = getattr(node, "body", None)
        if isinstance(node, ast.Module | ast.ClassDef | ast.FunctionDef) and body and \
                isinstance(body[0], ast.Expr) and isinstance(body[0].value, ast.Constant) \
                and isinstance(body[0].value.value, str):
            docs.update(range(body[0].lineno, body[0].end_lineno + 1))
    skip = {tokenize.COMMENT, tokenize.NL, tokenize.NEWLINE, tokenize.INDENT,
            tokenize.DEDENT, tokenize.ENDMARKER}
    code = {line for tok in tokenize.generate_tokens(io.StringIO(src).readline)
            if tok.type not in skip for line in range(tok.start[0], tok.end[0] + 1)} - docs
    functions = {f"{node.name}:{node.lineno}": sum(node.lineno <= n <= node.end_lineno
                                                    for n in code)
                 for node in ast.walk(tree) if isinstance(node, ast.FunctionDef)}
    return sum(1 for line in src.splitlines() if line.strip()), functions


def test_every_former_name_is_importable_from_the_package():
    missing = [n for n in FORMER_NAMES if not hasattr(studies, n)]
    assert not missing
    assert set(studies.__all__) == {n for n in FORMER_NAMES if not n.startswith("_")}


def test_worst_case_model_lives_in_the_analysis_layer():
    assert studies.worst_case_model is analysis.worst_case_model
    assert studies.worst_case_model.__module__ == "scara_drake.analysis.uncertainty"
    assert studies.worst_case_decoupling_signs is analysis.worst_case_decoupling_signs


@pytest.mark.parametrize("name", sorted(CHAPTERS))
def test_each_module_says_what_it_holds_and_stays_small(name):
    path = PACKAGE / f"{name}.py"
    doc = ast.get_docstring(ast.parse(path.read_text())) or ""
    assert CHAPTERS[name].lower() in doc.lower(), f"{name}.py's docstring names no chapter"
    lines, functions = _code_lines(path)
    assert lines <= 800, f"{name}.py has {lines} non-blank lines"
    long = {f: n for f, n in functions.items() if n > 80}
    assert not long, f"{name}.py: functions over 80 code lines {long}"


def test_the_size_counter_counts_code_not_docstrings(tmp_path):
    # the rule must be able to fail: 81 statements are too many, a long docstring is not
    body = "\n".join(f"    x{k} = {k}  # note" for k in range(81))
    src = 'def f():\n    """Doc.\n\n' + "    text\n" * 50 + '    """\n' + body + "\n"
    (tmp_path / "m.py").write_text(src)
    assert _code_lines(tmp_path / "m.py")[1]["f:1"] == 82          # the def line and 81


def test_the_package_modules_import_standalone():
    for name in CHAPTERS:
        if name != "__init__":
            importlib.import_module(f"scara_drake.studies.{name}")


def test_comparison_plan_defaults_and_errors():
    quick = ComparisonPlan.of(True, COMPARISON_GAINS, None, 0, None, None, None)
    assert (quick.motions, quick.corners, quick.moves) == ((1, 7), 4, 3)
    full = ComparisonPlan.of(False, COMPARISON_GAINS, None, 0, None, None, None)
    assert (full.motions, full.corners, full.moves) == (tuple(range(1, 9)), 512, 6)
    assert full.labels == tuple(studies.CONTROLLERS)
    with pytest.raises(ValueError, match=r"unknown law\(s\) \['pid'\]"):
        ComparisonPlan.of(True, COMPARISON_GAINS, ["pid"], 0, None, None, None)
    for kw, bad in ((dict(corners=513), "513"), (dict(moves=1), "1"), (dict(motions=()), "()")):
        args = dict(motions=None, corners=None, moves=None) | kw
        with pytest.raises(ValueError, match=f"got .*{bad}"):
            ComparisonPlan.of(True, COMPARISON_GAINS, None, 0, args["motions"],
                              args["corners"], args["moves"])


def test_worst_case_model_is_the_worst_of_the_corners_it_is_drawn_from():
    # App. G: the model error pattern with the smallest 10 Hz margin at q (all inputs);
    # checked against other corners of the same box by an independent FRF evaluation
    q = dec.REPORT_CONFIGURATIONS["extended [pi pi pi]"]
    nominal = ScaraParameters.nominal()
    signs = studies.worst_case_decoupling_signs(q)
    assert studies.worst_case_model(q) == nominal.perturbed(0.07, signs)

    def margin(model):
        g = dec.decoupled_frf(q, [10.0], plant_params=nominal, model_params=model)
        return float(np.min(dec.decoupling_margins_db(g)))

    worst = margin(studies.worst_case_model(q))
    corners = dec.corner_signs()
    rng = np.random.default_rng(3)
    for k in [0, len(corners) - 1, *rng.choice(len(corners), 6, replace=False)]:
        assert worst <= margin(nominal.perturbed(0.07, corners[k])) + 1e-9
    assert math.isfinite(worst) and worst < margin(nominal)
