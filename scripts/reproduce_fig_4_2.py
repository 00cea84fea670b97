"""Fig. 4.2: raw, lowpass, observed and substitute shoulder velocity against the true one.

Writes fig_4_2.png and fig_4_2.csv into the folder given by --out (default: current folder).
"""

import argparse
from pathlib import Path

import numpy as np

from scara_drake import studies


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--out", default=".", help="output folder")
    args = ap.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    data = studies.fig_4_2()
    fig = studies.plot_fig_4_2(data)
    fig.savefig(out / "fig_4_2.png", dpi=110)
    names = list(data)
    np.savetxt(out / "fig_4_2.csv", np.column_stack([data[n] for n in names]), delimiter=",",
               header=",".join(names), comments="")
    true = data["true"]
    for name in ("raw", "lowpass", "observed", "substitute"):
        err = data[name] - true
        print(f"{name:>10}: rms deviation from the true velocity {np.sqrt(np.mean(err**2)):.4f}"
              f" rad/s, max {np.max(np.abs(err)):.4f} rad/s")
    print(f"wrote {out / 'fig_4_2.png'} and {out / 'fig_4_2.csv'}")


if __name__ == "__main__":
    main()
