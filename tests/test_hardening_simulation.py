"""Issue 9, rows 1, 2, 9 and 12: runs that diverge, run too long, or do not move.

Each test reproduces a failure seen by a new user (the issue's table) and states what the
user needs instead.
"""

import json
import math

import numpy as np
import pytest

from scara_drake import build_closed_loop, cli, simulate
from scara_drake.gains import REPORT_GAINS
from scara_drake.parameters import ScaraParameters
from scara_drake.trajectory import PointToPoint

JOINTS = ("shoulder", "elbow", "wrist")
#: A decoupler model 1000 times the robot's (every mass, first moment and inertia): Table
#: I's observer-corrector acts with 1000 times its loop gain, the discrete loop is unstable
#: (its poles leave the unit circle), the state grows by orders of magnitude per sample and
#: turns non-finite within 0.1 s -- Drake's MultibodyPlant then fails an assertion
#: (AllFinite(q_v)). (Gains unstable on the decoupled plant itself, wd = 300 Hz, are refused
#: by the builder: test_row_1_cli_refuses_unstable_gains_in_one_line.)
UNSTABLE_MODEL = ScaraParameters.nominal().perturbed(999.0, np.ones(9))
#: The CLI's route to a diverging run: 40 Hz gains (stable on the decoupled plant) with
#: App. G's worst-case pattern at 90 % model error, no DAC, no error bound.
CLI_DIVERGING = ["simulate", "--wd-hz", "40", "--model-error", "0.9", "--no-dac", "--fused",
                 "--error-bound-rad", "1e300"]


# ---------------------------------------------------------------------------- row 2
@pytest.mark.parametrize("fused", [False, True])
def test_row_2_a_diverging_loop_returns_a_diverged_status(fused):
    """Drake's failed assertion used to escape as SystemExit (not catchable by ``except
    Exception``, so a batch study died). simulate() returns a status naming joint and
    time, and the record up to the failure."""
    cl = build_closed_loop(outer_loop="observer_corrector", motion=7,
                           model_params=UNSTABLE_MODEL, dac=False, fused=fused)
    r = simulate(cl)
    st = r.status
    assert not st.completed and st.reason == "diverged"
    assert st.joint in JOINTS
    # the loop blows up within a few tens of servo periods
    assert 0.0 < st.time < 0.1
    assert st.joint in st.message and f"{st.time:.4f}" in st.message
    # the record stops where the state was still finite, and shows the runaway
    assert r.t.size > 0 and r.t[-1] <= st.time + 1e-12
    assert np.all(np.isfinite(r.q_true))
    assert np.max(np.abs(r.error)) > cl.options.error_bound_rad
    assert r.metrics()[st.joint]["settling_time_s"] is None


def test_row_2_a_batch_of_runs_survives_a_diverging_one():
    """The reason it matters: a loop over designs keeps going."""
    statuses = []
    for model in (UNSTABLE_MODEL, None):
        cl = build_closed_loop(outer_loop="observer_corrector", motion=PointToPoint(
            [0, 0, 0], [0.05, 0, 0], 10.0, 10.0, time_grid=1e-3), model_params=model,
            gains=REPORT_GAINS["observer_corrector"], dac=False, fused=True)
        statuses.append(simulate(cl, 0.3).status.reason)
    assert statuses == ["diverged", "completed"]


# ---------------------------------------------------------------------------- row 1
def test_row_1_cli_prints_the_divergence_and_exits_non_zero(capsys):
    code = cli.main(CLI_DIVERGING)
    out = capsys.readouterr()
    assert code == cli.EXIT_DIVERGED != 0
    assert "diverged" in out.out.lower() and any(j in out.out for j in JOINTS)
    assert out.err == ""


def test_row_1_cli_json_reports_the_divergence(capsys):
    code = cli.main([*CLI_DIVERGING, "--json"])
    out = json.loads(capsys.readouterr().out)
    assert code == cli.EXIT_DIVERGED
    st = out["status"]
    # motion 7 lasts 1.122 s: the loop runs away before it ends
    assert st["reason"] == "diverged" and st["joint"] in JOINTS and 0 < st["time_s"] < 1.122


def test_row_1_cli_refuses_unstable_gains_in_one_line(capsys):
    """wd = 300 Hz on a 1 kHz servo is unstable on the decoupled plant itself (the
    observer-corrector's wrist loop has a pole at |z| = 3.8): refused before the run."""
    code = cli.main(["simulate", "--wd-hz", "300", "--no-dac", "--fused"])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1
    assert "unstable gains" in err and "wd = 300 Hz" in err and "|z| = " in err


# ---------------------------------------------------------------------------- row 9
def test_row_9_a_duration_beyond_the_documented_limit_is_refused():
    from scara_drake.simulation import MAX_DURATION_S

    cl = build_closed_loop(outer_loop="pd", motion=PointToPoint(
        [0, 0, 0], [0.01, 0, 0], 10.0, 10.0, time_grid=1e-3), fused=True)
    with pytest.raises(ValueError, match=r"duration .*1e\+07.* limit"):
        simulate(cl, 1e7)
    with pytest.raises(ValueError, match="duration"):
        simulate(cl, MAX_DURATION_S * 1.001)


def test_row_9_cli_refuses_the_duration_in_one_line(capsys):
    code = cli.main(["simulate", "--duration", "1e7"])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1
    assert err.startswith("scara-drake simulate: error: argument --duration") and "600" in err


def test_row_9_long_runs_report_progress(capsys):
    """Progress comes at the safety checks (no per-step callback): monotone, ends at the
    duration; ``progress=True`` writes one rewritten line on stderr."""
    cl = build_closed_loop(outer_loop="pd", motion=PointToPoint(
        [0, 0, 0], [0.01, 0, 0], 10.0, 10.0, time_grid=1e-3), fused=True, flexible=False)
    calls = []
    simulate(cl, 2.5, check_interval_s=0.5, progress=lambda d, n: calls.append((d, n)))
    done = [d for d, _ in calls]
    assert done == sorted(done) and len(done) >= 5
    assert calls[-1] == pytest.approx((2.5, 2.5))
    capsys.readouterr()
    simulate(cl, 1.0, progress=True)
    err = capsys.readouterr().err
    assert "simulate: 1/1 s simulated" in err and err.endswith("\n")
    simulate(cl, 1.0)                     # automatic: short run, stderr no terminal
    assert capsys.readouterr().err == ""


# ---------------------------------------------------------------------------- row 12
@pytest.mark.parametrize("kwargs", [dict(time_grid=1e-3), {}, dict(j_max=100.0, time_grid=1e-3),
                                    dict(j_max=100.0)])
def test_row_12_a_vanishing_move_is_a_valid_move(kwargs):
    """[0,0,0] -> [1e-300,0,0]: its time-optimal duration (1e-150 s) is below what a float
    clock resolves. On a servo grid the move takes whole periods within its limits; without
    one it is a step at t_start. Either way it starts and ends at rest at its end points."""
    q1 = np.array([1e-300, 0.0, 0.0])
    m = PointToPoint([0, 0, 0], q1, 10, 10, **kwargs)
    t = np.linspace(-0.01, m.t_end + 0.01, 2001)
    q, qd, qdd = m.evaluate(t)
    assert np.all(np.isfinite(q)) and np.all(np.isfinite(qd)) and np.all(np.isfinite(qdd))
    assert np.array_equal(m.evaluate(m.t_end)[0], q1) and np.array_equal(q[0], [0, 0, 0])
    assert np.all(np.abs(qd) <= 10.0) and np.all(np.abs(qdd) <= 10.0)
    np.testing.assert_array_equal(m.evaluate(m.t_end)[1], 0.0)
    if "time_grid" in kwargs:
        k = m.duration / 1e-3
        assert 0 < m.duration <= 4e-3 and abs(k - round(k)) < 1e-9


def test_row_12_huge_limits_on_a_servo_grid():
    """The same degenerate profile from the other side: a_max = 1e30 rad/s^2."""
    m = PointToPoint([0, 0, 0], [1.0, 0, 0], 1e30, 1e30, time_grid=1e-3)
    assert m.duration == pytest.approx(2e-3)
    assert np.array_equal(m.evaluate(m.t_end)[0], [1.0, 0, 0])


def test_row_12_a_zero_length_move_runs_in_the_closed_loop():
    m = PointToPoint([0.1, 0.2, 0.3], [0.1, 0.2, 0.3], 10, 10, time_grid=1e-3)
    assert m.duration == 0.0
    r = simulate(build_closed_loop(outer_loop="observer_corrector", motion=m, fused=True), 0.3)
    assert r.status.completed
    # holding still with a perfect model: the error stays within an encoder count or two
    assert np.max(np.abs(r.error)) < 5 * 2 * math.pi / 4e6


class _NanFromLog:
    """A logger whose log turns ``signal`` non-finite from sample ``k`` on (a loop whose
    logged state blows up within a chunk while Drake goes on): the real log otherwise."""

    def __init__(self, logger, rows: slice, k: int):
        self.logger, self.rows, self.k = logger, rows, k

    def FindLog(self, context):
        log, rows, k = self.logger.FindLog(context), self.rows, self.k

        class _Log:
            def sample_times(self):
                return log.sample_times()

            def data(self):
                d = np.array(log.data())
                d[rows, k:] = np.nan
                return d

        return _Log()


@pytest.mark.parametrize("signal", ["q_true", "q"])
def test_row_2_the_record_ends_before_the_first_non_finite_sample(signal):
    """A logged state that turns NaN at sample k (the plant's ``q_true`` or the measured
    ``q`` alone): the run is ``diverged`` at sample k's time and the record holds exactly
    the k finite samples before it -- not the NaN sample at the stop time, nor any later."""
    import dataclasses

    cl = build_closed_loop(outer_loop="pd", motion=PointToPoint(
        [0, 0, 0], [0.01, 0, 0], 10.0, 10.0, time_grid=1e-3), fused=True, flexible=False)
    k = 40
    bad = dataclasses.replace(cl, logger=_NanFromLog(cl.logger, cl.signal_slices[signal], k))
    r = simulate(bad, 0.2, check_interval_s=0.1)
    assert r.status.reason == "diverged"
    assert r.status.time == pytest.approx(k * cl.period, abs=1e-9)
    assert r.t.size == k and r.t[-1] == pytest.approx((k - 1) * cl.period, abs=1e-9)
    assert np.all(np.isfinite(r.q_true)) and np.all(np.isfinite(r.signals["q"]))
    # the same loop without the fault runs to the end: the stop is the NaN's
    ok = simulate(cl, 0.2, check_interval_s=0.1)
    assert ok.status.completed and ok.t.size > k


class _Terminal:
    """A stderr that says it is a terminal."""

    def __init__(self):
        self.text = []

    def isatty(self):
        return True

    def write(self, s):
        self.text.append(s)

    def flush(self):
        pass


def test_row_9_the_automatic_progress_line_starts_at_long_run_s(monkeypatch):
    """progress=None on a terminal: the stderr line for runs of at least LONG_RUN_S
    (monkeypatched from 30 s to 0.3 s), none for a shorter run."""
    from scara_drake import simulation

    cl = build_closed_loop(outer_loop="pd", motion=PointToPoint(
        [0, 0, 0], [0.01, 0, 0], 10.0, 10.0, time_grid=1e-3), fused=True, flexible=False)
    monkeypatch.setattr(simulation, "LONG_RUN_S", 0.3)
    err = _Terminal()
    monkeypatch.setattr("sys.stderr", err)
    simulate(cl, 0.3)                      # exactly LONG_RUN_S: "at least"
    assert "simulate: 0.3/0.3 s simulated" in "".join(err.text)
    err.text.clear()
    simulate(cl, 0.29)
    assert err.text == []
