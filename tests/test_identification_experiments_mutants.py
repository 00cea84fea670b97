"""Survivor tests for scara_drake/identification/experiments.py's mutation score (issue 26,
docs/mutation.md).

The clamped-joint experiment's logs (caught on their way to the closed-loop estimator) are
checked against an independent simulation of the rigid joint 1 / (J s^2) under the held
torque (q and qd advanced by the exact polynomial of a constant torque, the angle read Tc
before each actuation), J against Drake-independent eq. 2.6 (``dynamics.mass_matrix``),
the PD that holds the joint, the encoder's and the DAC's resolution and range.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from scara_drake import ScaraParameters, constants
from scara_drake.dynamics import mass_matrix
from scara_drake.identification import closed_loop as closed_loop_module
from scara_drake.identification import experiments
from scara_drake.identification.spectra import inertia_from_frf

P = ScaraParameters.nominal()
T0, TC0 = constants.SERVO_PERIOD_S, constants.COMPUTATION_DELAY_S


@pytest.fixture
def logs(monkeypatch):
    """The (v, tau, y, options, estimate) that each run hands to closed_loop_frf."""
    seen = []

    def spy(v, u, y, **kw):
        est = closed_loop_module.closed_loop_frf(v, u, y, **kw)
        seen.append((np.array(v), np.array(u), np.array(y), kw, est))
        return est

    monkeypatch.setattr(experiments, "closed_loop_frf", spy)
    return seen


def _rigid_angles(tau, J, T, tc):
    """The angle at k T - tc of 1/(J s^2) from rest under tau[k] held on [k T, (k+1) T)."""
    q = qd = 0.0
    y = np.zeros(tau.size)
    for k in range(1, tau.size):
        u, r = tau[k - 1], T - tc
        y[k] = q + qd * r + u * r * r / (2 * J)
        q, qd = q + qd * T + u * T * T / (2 * J), qd + u * T / J
    return y


def _J(joint, q, p=P):
    j = ("shoulder", "elbow", "wrist").index(joint)
    return mass_matrix(np.array(q, dtype=float), p.bps())[j, j]


def test_clamped_logs_are_the_rigid_joint_under_its_hold(logs):
    # no quantiser and no DAC: the logged angle is exactly that of 1/(J s^2) under the logged
    # torque, read Tc before each actuation; the torque is the noise minus the weak PD
    q = (0.0, 0.4, -1.1)
    for joint, T, tc, hold in (("elbow", T0, TC0, 0.3), ("shoulder", 0.5e-3, 0.1e-3, 0.5)):
        m = experiments.simulate_clamped_spectrum(joint, q, duration_s=3.0, nperseg=512,
                                                  quantize=False, dac=False, seed=4,
                                                  sample_period=T, delay_s=tc, hold_hz=hold)
        v, tau, y, kw, est = logs[-1]
        J = _J(joint, q)
        n = int(round(3.0 / T))
        assert v.size == tau.size == y.size == n
        assert kw["sample_period"] == T and kw["nperseg"] == 512
        np.testing.assert_allclose(y, _rigid_angles(tau, J, T, tc), rtol=1e-9,
                                   atol=1e-9 * np.abs(y).max())
        wd = 2 * math.pi * hold
        pd = J * wd ** 2 * y + 1.4 * J * wd * np.diff(y, prepend=0.0) / T
        np.testing.assert_allclose(tau, v - pd, rtol=1e-12, atol=1e-12 * np.abs(v).max())
        # white noise of 30 rad/s^2 times J by default
        assert np.std(v) == pytest.approx(30 * J, rel=0.05) and abs(np.mean(v)) < 3 * J
        # what the estimator gives back is the measurement
        assert m.joint == joint and m.q.tolist() == list(q)
        np.testing.assert_array_equal(m.frf, est.plant)
        np.testing.assert_array_equal(m.freqs_hz, est.freqs_hz)
        np.testing.assert_array_equal(m.coherence, est.coherence_y)
        assert m.name == f"{joint} at q = [0.0, 0.4, -1.1]"


def test_encoder_and_dac_resolution_and_range(logs):
    q = (0.0, 0.0, 0.0)
    J = _J("wrist", q)
    step = 2 * math.pi / constants.ENCODER_COUNTS_PER_REV
    experiments.simulate_clamped_spectrum("wrist", q, duration_s=2.0, nperseg=256, seed=1,
                                          name="w")
    v, tau, y, _, _ = logs[-1]
    k = constants.KTAU2DAC_FINAL[2]
    assert np.max(np.abs(y / step - np.round(y / step))) < 1e-6      # whole counts
    assert np.max(np.abs(tau * k - np.round(tau * k))) < 1e-6        # whole DAC counts
    # the angle read is the true one rounded to the nearest count
    assert np.max(np.abs(y - _rigid_angles(tau, J, T0, TC0))) <= 0.5 * step * (1 + 1e-6)
    wd = 2 * math.pi * 0.3
    u = v - J * wd ** 2 * y - 1.4 * J * wd * np.diff(y, prepend=0.0) / T0
    assert np.max(np.abs(tau - u)) <= 0.5 / k * (1 + 1e-9)
    # another Ktau2dac, and a torque that saturates the 16-bit DAC
    experiments.simulate_clamped_spectrum("wrist", q, duration_s=2.0, nperseg=256, seed=1,
                                          ktau2dac=50.0, torque_std_nm=400.0)
    _, tau, _, _, _ = logs[-1]
    counts = tau * 50.0
    assert np.max(np.abs(counts - np.round(counts))) < 1e-6
    assert counts.max() == constants.DAC_MAX_COUNTS and counts.min() == constants.DAC_MIN_COUNTS
    assert 0.002 < np.mean(np.abs(counts) == -constants.DAC_MIN_COUNTS) + \
        np.mean(counts == constants.DAC_MAX_COUNTS)


def test_flexible_modes_and_the_default_ktau2dac(logs):
    from scara_drake.systems.flexible import default_flexible_model
    q = (0.0, 0.0, math.pi)
    kw = dict(duration_s=2.0, nperseg=256, seed=2, quantize=False)
    experiments.simulate_clamped_spectrum("elbow", q, flexible=True, **kw)
    _, tau_true, y_true, _, _ = logs[-1]
    experiments.simulate_clamped_spectrum("elbow", q, flexible=default_flexible_model(P),
                                          **kw)
    _, tau_model, y_model, _, _ = logs[-1]
    np.testing.assert_array_equal(y_true, y_model)
    # the modes (27 Hz and up) move the angle by some 1e-4 rad from the rigid joint's under
    # the same torque (which matches to 1e-9, test above)
    J = _J("elbow", q)
    assert np.max(np.abs(y_true - _rigid_angles(tau_true, J, T0, TC0))) > 1e-4
    # the DAC's default resolution is the joint's Table 6.2 Ktau2dac
    k = constants.KTAU2DAC_FINAL[1]
    counts = tau_true * k
    assert np.max(np.abs(counts - np.round(counts))) < 1e-6
    assert np.max(np.abs(tau_true * 131.0 - np.round(tau_true * 131.0))) > 0.1


def test_clamped_spectrum_refusals_name_the_value():
    with pytest.raises(ValueError, match=r"^q must be 3 finite angles \[rad\], got \(0\.0, "
                                         r"1\.0\)$"):
        experiments.simulate_clamped_spectrum("wrist", (0.0, 1.0))
    with pytest.raises(ValueError, match=r"q must be 3 finite angles"):
        experiments.simulate_clamped_spectrum("wrist", (0.0, 1.0, math.nan))
    # two Welch segments of 256 samples need more than 0.512 s at 1 kHz
    with pytest.raises(ValueError, match=r"^duration_s = 0\.512 holds fewer than two Welch "
                                         r"segments of 256 samples$"):
        experiments.simulate_clamped_spectrum("wrist", (0, 0, 0), duration_s=0.512,
                                              nperseg=256)
    with pytest.raises(ValueError, match=r"^duration_s = inf holds fewer"):
        experiments.simulate_clamped_spectrum("wrist", (0, 0, 0), duration_s=math.inf)
    m = experiments.simulate_clamped_spectrum("wrist", (0, 0, 0), duration_s=0.52,
                                              nperseg=256, seed=np.int64(3))
    assert m.freqs_hz.size > 3
    for seed in (True, 1.5):
        with pytest.raises(ValueError, match=rf"^seed must be an integer, got {seed!r}$"):
            experiments.simulate_clamped_spectrum("wrist", (0, 0, 0), seed=seed)
    with pytest.raises(ValueError, match=r"^joint must be"):
        experiments.simulate_clamped_spectrum("knee", (0, 0, 0))
    # the same seed gives the same measurement, another seed another
    a = experiments.simulate_clamped_spectrum("wrist", (0, 0, 0), duration_s=0.6,
                                              nperseg=256, seed=5)
    b = experiments.simulate_clamped_spectrum("wrist", (0, 0, 0), duration_s=0.6,
                                              nperseg=256, seed=5)
    c = experiments.simulate_clamped_spectrum("wrist", (0, 0, 0), duration_s=0.6,
                                              nperseg=256, seed=6)
    np.testing.assert_array_equal(a.frf, b.frf)
    assert not np.allclose(a.frf, c.frf)


def test_clamped_inertia_is_eq_2_6_of_the_plant_given():
    p = ScaraParameters.nominal().replace(L3=0.05)
    for joint, q in (("shoulder", (0.0, 0.7, -0.4)), ("elbow", (0.3, 0.0, 2.0)),
                     (2, (0.0, 1.0, 1.0)), ("1", (0.0, math.pi, 0.0))):
        name = joint if isinstance(joint, str) and not joint.isdigit() else \
            ("shoulder", "elbow", "wrist")[int(joint) - (1 if isinstance(joint, str) else 0)]
        assert experiments.clamped_inertia(p, joint, q) == pytest.approx(_J(name, q, p),
                                                                         rel=1e-10)


def test_default_clamped_experiment(logs):
    # 40 s of white noise of 30 rad/s^2 times J, seed 0, a 0.3 Hz hold, quantised encoder and
    # 16-bit DAC at the joint's Ktau2dac, Welch segments of 4096, named by joint and q
    q = (0, 0, 0)
    m = experiments.simulate_clamped_spectrum("wrist", q)
    v, tau, y, kw, _ = logs[-1]
    J = _J("wrist", q)
    assert v.size == 40000 and kw["nperseg"] == 4096 and kw["sample_period"] == T0
    assert np.std(v) == pytest.approx(30 * J, rel=0.01)
    np.testing.assert_array_equal(v, 30 * J * np.random.default_rng(0).standard_normal(40000))
    step = 2 * math.pi / constants.ENCODER_COUNTS_PER_REV
    k = constants.KTAU2DAC_FINAL[2]
    assert np.max(np.abs(y / step - np.round(y / step))) < 1e-6
    assert np.max(np.abs(tau * k - np.round(tau * k))) < 1e-6
    wd = 2 * math.pi * 0.3
    u = v - J * wd ** 2 * y - 1.4 * J * wd * np.diff(y, prepend=0.0) / T0
    assert np.max(np.abs(tau - u)) <= 0.5 / k * (1 + 1e-9)
    assert m.name == "wrist at q = [0.0, 0.0, 0.0]"          # q given as integers
    # the measured inertia (1-8 Hz) is the joint's to 1 %
    fit = inertia_from_frf(m.freqs_hz, m.frf, coherence=m.coherence)
    assert fit.inertia == pytest.approx(J, rel=0.01)


def test_labels_and_the_true_robot(logs):
    from scara_drake.systems.flexible import default_flexible_model
    m = experiments.simulate_clamped_spectrum("elbow", (0.1, 0.123456, 2.0), duration_s=0.6,
                                              nperseg=256, name="B")
    assert m.name == "B"
    m = experiments.simulate_clamped_spectrum("elbow", (0.1, 0.123456, 2.0), duration_s=0.6,
                                              nperseg=256)
    assert m.name == "elbow at q = [0.1, 0.1235, 2.0]"
    # the robot given (heavier links), with its own modes by default
    heavy = ScaraParameters.nominal().replace(m3=1.5 * ScaraParameters.nominal().m3)
    kw = dict(duration_s=0.6, nperseg=256, seed=1, quantize=False, dac=False)
    experiments.simulate_clamped_spectrum("elbow", (0, 0, 1.0), plant_params=heavy, **kw)
    _, tau, y, _, _ = logs[-1]
    np.testing.assert_allclose(y, _rigid_angles(tau, _J("elbow", (0, 0, 1.0), heavy), T0, TC0),
                               rtol=1e-9, atol=1e-9 * np.abs(y).max())
    experiments.simulate_clamped_spectrum("elbow", (0, 0, 1.0), plant_params=heavy,
                                          flexible=True, **kw)
    _, _, y_default, _, _ = logs[-1]
    experiments.simulate_clamped_spectrum("elbow", (0, 0, 1.0), plant_params=heavy,
                                          flexible=default_flexible_model(heavy), **kw)
    np.testing.assert_array_equal(y_default, logs[-1][2])


def test_two_welch_segments_at_an_exact_rate():
    # T = 2^-10 s: 0.5 s is exactly 512 samples, two segments of 256: more are needed
    T = 2.0 ** -10
    with pytest.raises(ValueError, match=r"^duration_s = 0\.5 holds fewer than two"):
        experiments.simulate_clamped_spectrum("wrist", (0, 0, 0), duration_s=0.5, nperseg=256,
                                              sample_period=T, delay_s=0.2e-3)
    m = experiments.simulate_clamped_spectrum("wrist", (0, 0, 0), duration_s=0.5 + 4 * T,
                                              nperseg=256, sample_period=T, delay_s=0.2e-3)
    assert m.freqs_hz[-1] < 0.5 / T


def _loop_q(motion, duration, **kw):
    """The measured angles of build_closed_loop's run itself (what the run must log)."""
    from scara_drake.diagrams import build_closed_loop
    from scara_drake.simulation import simulate
    return simulate(build_closed_loop(motion=motion, **kw), duration).signals["q"]


def test_excitation_run_is_the_final_controllers_loop():
    from scara_drake.gains import FINAL_GAINS, REPORT_GAINS
    from scara_drake.trajectory import PointToPoint
    move = PointToPoint((0.0, 0.0, 0.0), (0.2, -0.3, 0.4), 1.0, 5.0)
    run = experiments.simulate_excitation_run(move, duration_s=0.6)
    assert run.t[-1] == pytest.approx(0.6) and run.status.completed
    assert run.tau_shift_s == pytest.approx(TC0 + 0.5 * T0)
    # Table 6.1's final PD, the default resonances, the fused outer loop
    np.testing.assert_array_equal(run.q, _loop_q(move, 0.6, outer_loop="pd", gains=FINAL_GAINS,
                                                 flexible=True, fused=True))
    # Table I.1's gains when given, another decoupler model, no resonances, no quantiser
    heavy = ScaraParameters.nominal().replace(m3=1.5 * ScaraParameters.nominal().m3)
    other = experiments.simulate_excitation_run(move, duration_s=0.6, gains=REPORT_GAINS["pd"],
                                                model_params=heavy, flexible=False,
                                                quantize=False)
    np.testing.assert_array_equal(other.q, _loop_q(move, 0.6, outer_loop="pd",
                                                   gains=REPORT_GAINS["pd"],
                                                   model_params=heavy, flexible=False,
                                                   quantize=False))
    assert np.max(np.abs(other.q - run.q)) > 1e-5
    # the logged torque: DAC counts over the controller's Ktau2dac, or the one given
    k = np.array(constants.KTAU2DAC_FINAL)
    assert np.max(np.abs(run.tau * k - np.round(run.tau * k))) < 1e-6
    ones = experiments.simulate_excitation_run(move, duration_s=0.6, ktau2dac=[1, 1, 1])
    np.testing.assert_allclose(ones.tau, run.tau * k, rtol=1e-12, atol=1e-9)
    # a safety stop is an error naming it
    with pytest.raises(RuntimeError, match=r"^the excitation run stopped: error_bound"):
        experiments.simulate_excitation_run(move, duration_s=0.6, error_bound_rad=1e-6)


def test_push_test_records_and_refusals():
    # the last second of a 3 s hold, both ends included: the static integrator's torque
    # F r at Table 6.2's elbow Ktau2dac, against the push
    (rec,) = experiments.simulate_push_test("elbow", [5.0])
    assert rec.size == 1001 and rec.dtype == np.float64
    assert np.mean(rec) == pytest.approx(-283.0 * 5.0 * 0.21, rel=5e-3)
    assert np.ptp(rec) <= 10                   # settled: a few counts of rounding, no rise
    assert np.all(rec == np.round(rec))                               # whole DAC counts
    (far,) = experiments.simulate_push_test("elbow", [5.0], radius_m=0.3, duration_s=2.0,
                                            record_s=0.5)
    assert far.size == 501
    assert np.mean(far) == pytest.approx(-283.0 * 5.0 * 0.3, rel=5e-3)
    # the robot given, its resonances by default, the loop's options
    kw = dict(duration_s=1.5, record_s=0.3)
    (base,) = experiments.simulate_push_test("elbow", [5.0], **kw)
    (flex,) = experiments.simulate_push_test("elbow", [5.0], flexible=True, **kw)
    np.testing.assert_array_equal(base, flex)
    (rigid,) = experiments.simulate_push_test("elbow", [5.0], flexible=False, **kw)
    assert not np.array_equal(base, rigid)
    heavy = ScaraParameters.nominal().replace(m3=1.5 * ScaraParameters.nominal().m3)
    (h,) = experiments.simulate_push_test("elbow", [5.0], plant_params=heavy, **kw)
    assert not np.array_equal(base, h)
    (nodac,) = experiments.simulate_push_test("elbow", [5.0], dac=False, **kw)
    assert np.any(nodac != np.round(nodac))
    for r in (0.0, -0.1, 1.5, 2.0):
        with pytest.raises(ValueError, match=rf"^record_s must lie in \(0, duration_s\), got "
                                             rf"{r!r}$"):
            experiments.simulate_push_test("elbow", [5.0], **dict(kw, record_s=r))
    with pytest.raises(RuntimeError, match=r"^push test with F = 3000\.0 N stopped: "
                                           r"error_bound"):
        experiments.simulate_push_test("elbow", [3000.0], **kw)
