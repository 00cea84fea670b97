"""Issue 9: the whole configuration space in seconds, exactly; defaults that work anywhere.

The batched margin evaluation uses the closed form of the linearisation at rest, G(jw) =
(G_flex(jw) - M(q)^-1 / w^2) M_hat(q); these tests hold it to Drake's own per-corner
linearisation (AutoDiff, and FirstOrderTaylorApproximation) to 1e-9 dB, and check that
the default executor runs in a plain script without a ``__main__`` guard.
"""

import math
import os
import subprocess
import sys
import textwrap
from concurrent.futures import ProcessPoolExecutor, ThreadPoolExecutor
from pathlib import Path

import numpy as np
import pytest

from scara_drake import ScaraParameters
from scara_drake.analysis import decoupling as dec
from scara_drake.analysis import sweeps
from scara_drake.lti.model import freqs_log

#: the checkout whose scara_drake the subprocesses import
ROOT_DIR = Path(__file__).resolve().parents[1]

PI = math.pi
TOL_DB = 1e-9


@pytest.fixture(scope="module")
def nom():
    return ScaraParameters.nominal()


# ---------------------------------------------------------------------------- exactness
def test_margin_map_equals_per_point_drake_linearisation(rng):
    """Random grid points of a 72 x 72 map: all 512 corner margins, the worst one and its
    signs as the per-corner Drake AutoDiff linearisation gives them."""
    grid = np.linspace(-PI, PI, 72, endpoint=False)
    pick = rng.choice(72, size=(3, 2))
    g2, g3 = grid[pick[:, 0]], grid[pick[:, 1]]
    mm = dec.margin_map(0.07, g2, g3, q1=0.4)          # a 3 x 3 piece of the 72 x 72 map
    for a, b in ((0, 0), (1, 1), (2, 2)):
        q = (0.4, g2[a], g3[b])
        r = dec.worst_case_decoupling(0.07, q, check_interior=False, method="drake")
        assert abs(mm.margins_db[a, b] - r.margin_db) < TOL_DB
        np.testing.assert_array_equal(mm.signs[a, b], r.signs)
    # every corner, at one of them
    rb = dec.worst_case_decoupling(0.07, q, check_interior=False)
    np.testing.assert_allclose(rb.all_per_input_margins_db, r.all_per_input_margins_db,
                               rtol=0, atol=TOL_DB)


def test_batched_equals_drake_with_flexible_modes_payload_and_frequencies(nom):
    """Flexible modes, a payload the decoupler does not know and a frequency grid: the pair
    margins and the frequencies where they occur."""
    f = freqs_log(1.0, 1000.0, 25)
    plant = nom.with_payload(0.3, dec.DEFAULT_PAYLOAD_DISTANCE)
    q = (1.0, 2.2, -0.7)
    kw = dict(freq_hz=f, params=plant, model_params=nom, flexible=True,
              check_interior=False)
    rd = dec.worst_case_decoupling(0.05, q, method="drake", **kw)
    rb = dec.worst_case_decoupling(0.05, q, **kw)
    np.testing.assert_allclose(rb.all_per_input_margins_db, rd.all_per_input_margins_db,
                               rtol=0, atol=TOL_DB)
    assert rb.gains_freq_hz == rd.gains_freq_hz
    mm = dec.margin_map(0.05, [q[1]], [q[2]], q1=q[0], freq_hz=f, params=plant,
                        model_params=nom, flexible=True)
    assert abs(mm.margins_db[0, 0] - rd.margin_db) < TOL_DB


def test_batched_equals_drakes_taylor_approximation(nom, rng):
    """An independent Drake route: FirstOrderTaylorApproximation of the double diagram."""
    q = rng.uniform(-PI, PI, 3)
    f = np.array([3.0, 10.0, 60.0])
    signs = dec.corner_signs()[rng.choice(512, 4)]
    bps = np.array([nom.perturbed(0.07, s).bps() for s in signs])
    G = dec._batched_frf(q[None], nom, bps, f, None)[0]
    for k, s in enumerate(signs):
        lm = dec.decoupled_linear_model(q, model_params=nom.perturbed(0.07, s),
                                        method="taylor")
        Gt = lm.frf(f)
        np.testing.assert_allclose(G[k], Gt, rtol=1e-11, atol=1e-11 * np.abs(Gt).max())


def test_a_configuration_does_not_depend_on_its_task(nom):
    """Chunking changes transport only: one configuration alone or among many, serial or on
    threads, gives the same bits."""
    grid = np.linspace(-PI, PI, 9)
    serial = dec.margin_map(0.07, grid, grid, executor="serial")
    with ThreadPoolExecutor(2) as ex:
        threaded = dec.margin_map(0.07, grid, grid, executor=ex)
    np.testing.assert_array_equal(serial.margins_db, threaded.margins_db)
    one = dec.margin_map(0.07, grid[3:4], grid[5:6], executor="serial")
    assert one.margins_db[0, 0] == serial.margins_db[3, 5]


def test_map_semantics_perfect_model_and_input_joint(nom):
    """A perfect model decouples exactly (infinite margin); one input's margin is at least
    the all-input one."""
    grid = [0.5, 2.0]
    perfect = dec.margin_map(0.0, grid, grid)
    assert np.all(perfect.margins_db > 200)
    all_in = dec.margin_map(0.07, grid, grid)
    for i in range(3):
        one = dec.margin_map(0.07, grid, grid, input_joint=i)
        assert np.all(one.margins_db >= all_in.margins_db - 1e-12)
    with pytest.raises(ValueError, match="method"):
        dec.margin_map(0.07, grid, grid, method="fast")


# ---------------------------------------------------------------------------- executors
def test_auto_executor_is_serial_for_small_jobs_and_checks_the_script():
    assert sweeps.resolve_executor(None, n_tasks=10, task_seconds=0.05) == "serial"
    assert sweeps.resolve_executor("auto") == "serial"
    assert sweeps.resolve_executor("threads") == "threads"
    # a large job under pytest (whose main module only defines things): the process pool
    big = sweeps.resolve_executor(None, n_tasks=512, task_seconds=0.2)
    assert isinstance(big, ProcessPoolExecutor) == sweeps.processes_are_safe()
    assert sweeps.processes_are_safe()
    with pytest.raises(ValueError, match="executor"):
        sweeps.resolve_executor("gpu")
    with pytest.raises(ValueError, match="task_seconds"):
        sweeps.map_tasks(abs, [1], task_seconds=-1.0)


@pytest.mark.parametrize(("source", "safe"), [
    ("import math\nX = 3\n'''doc'''\ndef f():\n    pass\n"
     "if __name__ == '__main__':\n    f()\n", True),
    ("import math\nif '__main__' == __name__:\n    print(1)\n", True),
    ("import math\nprint('side effect')\n", False),
    ("import numpy as np\nGRID = np.linspace(0, 1, 3)\n", False),
    ("if __name__ == '__main__':\n    pass\nelse:\n    pass\nx = f()\n", False),
])
def test_a_script_is_import_safe_only_when_it_only_defines_things(tmp_path, source, safe):
    p = tmp_path / "script.py"
    p.write_text(source)
    assert sweeps._import_is_inert(str(p), p.stat().st_mtime) is safe


def _run_script(tmp_path, body):
    script = tmp_path / "user_script.py"
    script.write_text(textwrap.dedent(body))
    return subprocess.run([sys.executable, str(script)], capture_output=True, text=True,
                          timeout=240, cwd=tmp_path)


def test_defaults_work_in_a_plain_script_without_a_main_guard(tmp_path):
    """The issue's reproduction: a user script without ``if __name__ == "__main__":``. A job
    large enough for processes runs in the script's own process instead of crashing in
    multiprocessing's bootstrapping (the workers would re-run the script)."""
    res = _run_script(tmp_path, f"""
        import sys
        sys.path.insert(0, {str(sweeps.__file__.rsplit("/scara_drake/", 1)[0])!r})
        import math
        from scara_drake.analysis import decoupling as dec, sweeps
        mm = dec.margin_map(0.07, [math.pi], [math.pi])
        print("margin", round(float(mm.margins_db[0, 0]), 6))
        print("big", sweeps.resolve_executor(None, n_tasks=512, task_seconds=1.0))
        print(sweeps.map_tasks(abs, [-1, -2], task_seconds=100.0))
    """)
    assert res.returncode == 0, res.stderr[-2000:]
    lines = res.stdout.splitlines()
    assert lines[0].startswith("margin 7.") and lines[1] == "big serial"
    assert lines[2] == "[1, 2]"
    assert "bootstrapping" not in res.stderr


def test_a_package_run_with_python_m_is_safe_for_worker_processes(tmp_path):
    """``python -m pkg`` runs pkg/__main__.py unguarded, as scara_drake.cli's does; workers
    never re-import a ``*.__main__`` module, so the pool is safe there (issue 24: the
    report under ``python -m scara_drake.cli`` ran every sweep serially before)."""
    pkg = tmp_path / "userpkg"
    pkg.mkdir()
    (pkg / "__init__.py").write_text("")
    (pkg / "__main__.py").write_text(
        "import sys\nfrom scara_drake.analysis import sweeps\n"
        "print('safe', sweeps.processes_are_safe())\n")
    (tmp_path / "plain.py").write_text(
        "import sys\nfrom scara_drake.analysis import sweeps\n"
        "print('safe', sweeps.processes_are_safe())\n")
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(tmp_path), str(ROOT_DIR)]))
    out = [subprocess.run([sys.executable, *args], capture_output=True, text=True, env=env,
                          cwd=tmp_path, timeout=120).stdout.split()[-1]
           for args in (["-m", "userpkg"], ["plain.py"])]
    # the package's __main__ is safe; an unguarded plain script is not
    assert out == ["True", "False"]
