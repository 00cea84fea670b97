"""The command line end to end, in a subprocess."""

import subprocess
import sys


def _run(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "scara_drake.cli", *args], capture_output=True,
                          text=True, cwd=cwd, timeout=300)


def test_report_quick_writes_tables_and_figure(tmp_path):
    out = tmp_path / "rep"
    res = _run("report", "--quick", "--out", str(out))
    assert res.returncode == 0, res.stderr
    assert str(out.resolve()) in res.stdout
    for name in ("report.md", "table_2_2_bps.csv", "inertia_map.png",
                 "mass_matrix_folded.csv", "mass_matrix_extended.csv", "mass_matrix_90.csv"):
        assert (out / name).is_file(), name
    assert (out / "inertia_map.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    # the printed BPS row a1 carries the report's 0.4052 beside ours
    line = next(ln for ln in res.stdout.splitlines() if ln.strip().startswith("a1"))
    assert "0.4052" in line and "0.405" in line.split("0.4428")[1]
    # the extended mass matrix is printed: I11 = a1+a5+a6+2(a2+a3+a4) = 1.082 kg m^2
    assert "1.082" in res.stdout


def test_unknown_subcommand_exit_2():
    res = _run("frobnicate")
    assert res.returncode == 2
    assert "invalid choice" in res.stderr
