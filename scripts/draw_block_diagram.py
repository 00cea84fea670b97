"""Render the observer-corrector closed loop's block diagram (Drake's Graphviz output).

Writes docs/block_diagram.dot and, if Graphviz's `dot` is installed, docs/block_diagram.png.
"""

from __future__ import annotations

import argparse
import shutil
import subprocess
from pathlib import Path

from scara_drake import build_closed_loop


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--out", default="docs", help="output folder")
    ap.add_argument("--outer-loop", default="observer_corrector")
    args = ap.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    cl = build_closed_loop(outer_loop=args.outer_loop, motion=7, log=False)
    dot = cl.diagram.GetGraphvizString(max_depth=1)
    (out / "block_diagram.dot").write_text(dot)
    if shutil.which("dot"):
        subprocess.run(["dot", "-Tpng", "-Gdpi=70", "-o", str(out / "block_diagram.png"),
                        str(out / "block_diagram.dot")], check=True)
        print(f"wrote {out / 'block_diagram.png'}")
    else:
        print(f"wrote {out / 'block_diagram.dot'} (install Graphviz to render it)")


if __name__ == "__main__":
    main()
