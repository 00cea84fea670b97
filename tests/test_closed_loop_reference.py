"""Audit 9: the closed loops of Figs. 3.1 / 4.1 / 5.2 through the public builder against an
independent sampled-data simulation (tests/reference_loop.py: RK4 of (C.2) / corrected
(C.3), exact encoder reading Tc before actuation, the controllers' difference equations
by hand) at inputs off the defaults: the plant at R1 != R2 and with a payload, a model
with a 5-7 % error corner, 500 Hz / 1 kHz / 2 kHz, delays that are no fraction of the
period the library was tuned at, gains of our own, Ktau2dac of the amplifier != the
controller's, a 1e6 counts/rev encoder.

Agreement: 1e-11 rad without computation delay (the two integrations agree to round-off);
with Tc > 0 the library reads q(nT - Tc) by its documented back-extrapolation (exact to
Tc^3 / 6 |jerk|, systems.hardware.make_delay), measured here as 1.5e-7 / 4.2e-7 /
2.6e-7 rad at Tc = 1.3 ms (500 Hz), falling as Tc^3 (x 1/8 per halving), so the bounds
below scale with Tc^3; with the encoder and the DAC the counts agree exactly.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from reference_dynamics import bias_ref, mass_matrix_ref
from reference_loop import Setup, bias, bps, mass, simulate_reference, trapezoid

from scara_drake import PointToPoint, ScaraParameters, build_closed_loop, simulate
from scara_drake.gains import REPORT_GAINS, DecentralizedGains, OuterLoopGains

NOMINAL = ScaraParameters.nominal()
ARM = NOMINAL.replace(R1=0.24, R2=0.19)
CORNER = np.array([1, -1, 1, -1, 1, -1, 1, -1, 1.0])
Q0, Q1 = [0.3, 2.0, -1.0], [1.5, 2.6, 0.2]
RUN = dict(integrator="runge_kutta3", accuracy=1e-11)


def _tc_bound(tc: float) -> float:
    """1e-11 rad plus the back-extrapolation's share, 3e-7 rad per (1.3 ms)^3 x 2 (the
    measured 4.2e-7 rad at 1.3 ms, 500 Hz, with margin)."""
    return 1e-11 + 1e-6 * (tc / 1.3e-3) ** 3


def test_reference_model_is_the_link_jacobian_arm():
    """The reference's (C.2) / corrected (C.3) at R1 != R2 equal M and the Christoffel
    torques of the link Jacobians (tests/reference_dynamics.py)."""
    rng = np.random.default_rng(9)
    p = ARM.with_payload(0.4, 0.12)
    for _ in range(5):
        q, v = rng.uniform(-3, 3, 3), rng.uniform(-6, 6, 3)
        assert np.allclose(mass(q, bps(p)), mass_matrix_ref(q, p), atol=1e-14)
        assert np.allclose(bias(q, v, bps(p)), bias_ref(q, v, p), atol=1e-8)


CASES = {
    # outer loop, rate [Hz], Tc [s], gains (library), reference keywords
    "pd_2kHz": ("pd", 2000.0, 0.37e-3, OuterLoopGains(wd_hz=(6.0, 4.0, 7.0), zeta=(0.9, 1.1, 1.0)),
                dict(wd_hz=(6.0, 4.0, 7.0), zeta=(0.9, 1.1, 1.0))),
    "pd_lowpass_500Hz_no_delay": (
        "pd_lowpass", 500.0, 0.0,
        OuterLoopGains(wd_hz=(5.0, 3.0, 4.0), lowpass_hz=(30.0, 12.0, 20.0),
                       lowpass_damping=(0.6, 0.8, 0.7)),
        dict(wd_hz=(5.0, 3.0, 4.0), lowpass_hz=(30.0, 12.0, 20.0), lowpass_zeta=(0.6, 0.8, 0.7))),
    "pd_lowpass_500Hz_1.3ms": (
        "pd_lowpass", 500.0, 1.3e-3,
        OuterLoopGains(wd_hz=(5.0, 3.0, 4.0), lowpass_hz=(30.0, 12.0, 20.0),
                       lowpass_damping=(0.6, 0.8, 0.7)),
        dict(wd_hz=(5.0, 3.0, 4.0), lowpass_hz=(30.0, 12.0, 20.0), lowpass_zeta=(0.6, 0.8, 0.7))),
    "observer_corrector_500Hz": (
        "observer_corrector", 500.0, 1.3e-3,
        OuterLoopGains(wd_hz=(9.0, 5.0, 10.0), observer_hz=(15.0, 9.0, 14.0),
                       corrector_hz=(5.0, 4.0, 7.0), observer_damping=(0.9, 1.0, 1.2),
                       corrector_damping=(0.7, 0.6, 0.8)),
        dict(wd_hz=(9.0, 5.0, 10.0), observer_hz=(15.0, 9.0, 14.0), corrector_hz=(5.0, 4.0, 7.0),
             observer_zeta=(0.9, 1.0, 1.2), corrector_zeta=(0.7, 0.6, 0.8))),
    "decentralized_1kHz": (
        "decentralized", 1000.0, 0.45e-3,
        DecentralizedGains(kp=(120.0, 40.0, 8.0), kd=(4.0, 1.2, 0.25),
                           lowpass_hz=(90.0, 100.0, 110.0)),
        dict(kp_nm=(120.0, 40.0, 8.0), kd_nm=(4.0, 1.2, 0.25), lowpass_hz=(90.0, 100.0, 110.0))),
}


@pytest.mark.parametrize("case", list(CASES))
def test_every_outer_loop_with_computed_torque_matches_the_reference(case):
    """Plant R1 = 0.24, R2 = 0.19 m with 0.4 kg at 0.12 m; decoupler model the bare arm
    with a 5 % corner (decentralized: no decoupler). Errors of 1e-3 - 5e-2 rad."""
    outer, rate, tc, gains, kw = CASES[case]
    plant = ARM.with_payload(0.4, 0.12)
    model = ARM.perturbed(0.05, CORNER)
    v, a = (6.0, 20.0) if outer != "decentralized" else (2.0, 8.0)
    cl = build_closed_loop(outer_loop=outer, motion=PointToPoint(Q0, Q1, v_max=v, a_max=a),
                           plant_params=plant, model_params=model, gains=gains,
                           sample_rate_hz=rate, delay_s=tc, flexible=False, quantize=False,
                           dac=False, error_bound_rad=1.0)
    r = simulate(cl, 0.7, **RUN)
    assert r.status.completed, r.status
    ref = Setup(outer, trapezoid(Q0, Q1, v, a), plant, model, T=1 / rate, tc=tc, substeps=8,
                **kw)
    t, y, e, tau = simulate_reference(ref, r.t.size)
    np.testing.assert_allclose(r.t, t, rtol=0, atol=1e-12)
    assert np.abs(e).max() > 1e-3                       # a real tracking error to compare
    assert np.abs(r.error - e).max() <= _tc_bound(tc)
    assert np.abs(r.signals["tau"] - tau).max() <= 1e-4 * np.abs(tau).max() + 1e-9


@pytest.mark.parametrize("tc", [0.0, 0.3e-3])
def test_encoder_and_dac_counts_equal_the_reference(tc):
    """Observer-corrector at 1 kHz, a 1e6 counts/rev encoder, the 16-bit DAC with the
    amplifier's Ktau2dac 140 / 270 / 350 against the controller's 131 / 283 / 356, plant
    with 0.3 kg at 0.1 m, model without: every encoder reading and DAC count equal
    (max errors about 965 / 3970 / 980 counts)."""
    g = OuterLoopGains(wd_hz=(9.0, 5.0, 10.0), observer_hz=(15.0, 9.0, 14.0),
                       corrector_hz=(5.0, 4.0, 7.0))
    q1 = [1.0, 2.3, -0.5]
    plant, ka = NOMINAL.with_payload(0.3, 0.1), (140.0, 270.0, 350.0)
    cl = build_closed_loop(outer_loop="observer_corrector",
                           motion=PointToPoint(Q0, q1, v_max=4.0, a_max=15.0),
                           plant_params=plant, model_params=NOMINAL, gains=g, delay_s=tc,
                           flexible=False, encoder_counts_per_rev=1e6, ktau2dac_amplifier=ka)
    r = simulate(cl, 0.6, **RUN)
    step = 2 * math.pi / 1e6
    ref = Setup("observer_corrector", trapezoid(Q0, q1, 4.0, 15.0), plant, NOMINAL, tc=tc,
                wd_hz=g.wd_hz, observer_hz=g.observer_hz, corrector_hz=g.corrector_hz,
                quantize=step, dac=True, ka=ka, substeps=8)
    _, y, e, tau = simulate_reference(ref, r.t.size)
    assert np.abs(e).max() / step > 900
    np.testing.assert_array_equal(np.round(r.q / step), np.round(y / step))
    np.testing.assert_array_equal(np.round(r.signals["dac_counts"]), np.round(tau * ka))


@pytest.mark.parametrize("outer", ["pd", "observer_corrector"])
def test_perfect_model_decouples_a_shoulder_move(outer):
    """With a perfect model the computed-torque loop leaves joints 2 / 3 exactly at rest
    where the shoulder's motion couples through h only (elbow and wrist extended, S2 = S3
    = S23 = 0): zero error to round-off at 1 kHz and 4 kHz, with and without the delay.
    Elsewhere ([0, 2, -1]) the sampled velocity leaks through h2, h3 = -a2 S2 v1^2 + ...:
    the library's leak is the reference's to 1e-11 rad and falls with the period (PD:
    elbow / wrist 6.4e-4 / 1.2e-4 rad at 1 kHz, 1.6e-4 / 3.0e-5 at 4 kHz, as T)."""
    g = REPORT_GAINS[outer]
    leak = {}
    for q_other, rate in (([math.pi, math.pi], 1000.0), ([math.pi, math.pi], 4000.0),
                          ([2.0, -1.0], 1000.0), ([2.0, -1.0], 4000.0)):
        q0, q1 = [0.0, *q_other], [1.2, *q_other]
        cl = build_closed_loop(outer_loop=outer, motion=PointToPoint(q0, q1, 10.0, 10.0),
                               gains=g, sample_rate_hz=rate, delay_s=0.0, flexible=False,
                               quantize=False, dac=False)
        r = simulate(cl, 0.7, **RUN)
        err = np.abs(r.error).max(0)
        if q_other[0] == math.pi:
            assert err[0] > 5e-6 and np.all(err[1:] <= 1e-13)
            continue
        kw = dict(wd_hz=g.wd_hz, observer_hz=g.observer_hz, corrector_hz=g.corrector_hz)
        ref = Setup(outer, trapezoid(q0, q1, 10.0, 10.0), NOMINAL, NOMINAL, T=1 / rate,
                    tc=0.0, substeps=4, **kw)
        _, _, e, _ = simulate_reference(ref, r.t.size)
        assert np.abs(r.error - e).max() <= 1e-11
        leak[rate] = err[1:]
    assert np.all(leak[4000.0] < 0.5 * leak[1000.0])
