"""The README's block diagram is the diagram the library builds (regenerate it with
``python scripts/draw_block_diagram.py`` when this fails)."""

from __future__ import annotations

import hashlib
import re
from pathlib import Path

import pytest

from scara_drake import build_closed_loop

DOCS = Path(__file__).resolve().parent.parent / "docs"


def _manifest() -> dict[str, str]:
    lines = (DOCS / "block_diagram.sha256").read_text().splitlines()
    return {name: digest for digest, name in (line.split() for line in lines)}


def test_block_diagram_source_is_current():
    cl = build_closed_loop(outer_loop="observer_corrector", motion=7, log=False)
    committed = (DOCS / "block_diagram.dot").read_text()
    assert cl.graphviz() == committed, (
        "docs/block_diagram.dot is stale: run python scripts/draw_block_diagram.py")


@pytest.mark.parametrize("name", ["block_diagram.dot", "block_diagram.png"])
def test_block_diagram_png_was_rendered_from_that_source(name):
    # the PNG and the .dot it was rendered from are recorded together by the script
    assert hashlib.sha256((DOCS / name).read_bytes()).hexdigest() == _manifest()[name], (
        f"docs/{name} does not match docs/block_diagram.sha256: rerun the script")


def test_graphviz_text_names_every_box_of_fig_5_2():
    dot = build_closed_loop(outer_loop="observer_corrector", motion=7, log=False).graphviz()
    for box in ("planner", "pd", "observer", "corrector", "decoupler", "dac", "zoh", "plant",
                "flexible", "delay", "quantizer"):
        assert re.search(rf"name={box}\s*<", dot), box


def test_readme_to_control_example_prints_what_it_says(capsys):
    """The README's LoopAnalysis.joints[j].to_control() example, run as written: its
    printed lines are the ones its comments promise."""
    readme = (DOCS.parent / "README.md").read_text()
    blocks = re.findall(r"```python\n(.*?)```", readme, flags=re.S)
    code = next(b for b in blocks if ".to_control()" in b and "joints[0]" in b)
    exec(compile(code, "README.md", "exec"), {})
    printed = capsys.readouterr().out.splitlines()
    promised = [c.lstrip("#").strip() for c in re.findall(r"#.*", code)][-2:]   # the output
    assert printed == promised == ["8 True", "73.6 73.6"]
