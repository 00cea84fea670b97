"""Tests of scara_drake.vertical: the vertical stage's closed loop (ch. 7, App. N).

Independent facts, not our own outputs: the Lyapunov function of eq. 7.9 (V' = -lam m s^2,
eq. 7.10), parameter convergence with gravity as the persistent excitation of the mass
(section 7.2), the payload of eq. G.1 in the moved mass, the static-error bound of a PD
against stiction (|e| <= fs / kp), the stroke of section 2.1 and the closed-form
second-order step and trapezoid.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from scara_drake.constants import VERTICAL_M_PER_COUNT
from scara_drake.vertical import (
    FrictionModel,
    VerticalPdGains,
    build_vertical_loop,
    lyapunov,
    move_reference,
    sequence_reference,
    simulate_vertical,
    step_reference,
)

M = 20.5
G = 9.81


# ------------------------------------------------------------------ references
@pytest.mark.parametrize("damping", [0.5, 1.0, 2.0])
def test_step_reference_solves_its_ode(damping):
    ref = step_reference(0.01, natural_hz=1.0, damping=damping)
    w = 2 * math.pi
    t = np.linspace(0.0, 3.0, 3001)
    z, zd, zdd = ref.evaluate(t)
    # z'' = w^2 (step - z) - 2 zeta w z', from rest, and the derivatives are consistent
    np.testing.assert_allclose(zdd, w * w * (0.01 - z) - 2 * damping * w * zd, atol=1e-12)
    assert z[0] == 0.0 and zd[0] == 0.0
    np.testing.assert_allclose(np.gradient(z, t)[1:-1], zd[1:-1], atol=2e-6)
    assert ref.evaluate(ref.duration)[0] == pytest.approx(0.01, rel=1e-6)
    assert ref.evaluate(-1.0) == (0.0, 0.0, 0.0)
    # at t = 0 the step acts: the ODE's right-hand side from rest is w^2 step, for a scalar
    # t as for an array (the loop's reference source evaluates scalars, its log arrays)
    assert ref.evaluate(0.0) == (0.0, 0.0, pytest.approx(w * w * 0.01, rel=1e-15))


def test_mrac_first_force_feeds_the_steps_acceleration_forward():
    """Eq. 7.3 at the first sample of a resting stage (e = e' = z' = 0) on the 0.01 m,
    2 Hz step: u = m^ (zdd_ref(0) + g) with zdd_ref(0) = step w^2, not m^ g."""
    step, f_hz, m0 = 0.01, 2.0, 18.0
    loop = build_vertical_loop("mrac", step_reference(step, f_hz), initial_mass_kg=m0,
                               quantize=False, dac=False)
    r = simulate_vertical(loop, 0.005)
    assert r.force[0] == pytest.approx(m0 * (step * (2 * math.pi * f_hz) ** 2 + G), rel=1e-12)
    assert r.zdd_ref[0] == pytest.approx(step * (2 * math.pi * f_hz) ** 2, rel=1e-12)


def test_move_reference_trapezoid():
    ref = move_reference(0.2, 0.09, 0.45)
    # 0.2 s ramps at 0.45 m/s^2 to 0.09 m/s, cruise 0.2 / 0.09 - 0.2 s
    assert ref.duration == pytest.approx(0.2 / 0.09 + 0.2, abs=2e-3)
    t = np.linspace(0, ref.duration, 2000)
    z, zd, zdd = ref.evaluate(t)
    assert np.max(zd) == pytest.approx(0.09, rel=1e-3)
    assert np.max(np.abs(zdd)) <= 0.45 + 1e-12
    assert ref.evaluate(ref.duration + 1.0)[0] == pytest.approx(0.2, abs=1e-12)
    seq = sequence_reference([(0.05, 0.1, 1.0), (-0.05, 0.2, 2.0)], dwell_s=0.3)
    assert seq.moves[1].t_start == pytest.approx(seq.moves[0].duration + 0.3)
    assert seq.evaluate(seq.duration + 0.1)[0] == pytest.approx(0.0, abs=1e-12)


# ------------------------------------------------------------------ structure
def test_loop_names_its_blocks():
    loop = build_vertical_loop("mrac", step_reference(0.01), encoder_noise_counts=1.0)
    for name in ("reference", "mrac", "friction", "stage", "dac", "zoh", "delay",
                 "quantizer", "encoder_noise"):
        assert loop.diagram.HasSubsystemNamed(name), name
    pd = build_vertical_loop("pd", step_reference(0.01))
    assert pd.diagram.HasSubsystemNamed("pd") and not pd.diagram.HasSubsystemNamed("mrac")
    assert loop.moved_mass_kg == pytest.approx(M)
    # the payload rides on the vertical axis (eq. G.1): the moved mass grows by it
    assert build_vertical_loop("mrac", step_reference(0.01), payload_kg=0.2).moved_mass_kg \
        == pytest.approx(M + 0.2)


# ------------------------------------------------------------------ MRAC theory (7.9-7.10)
def test_lyapunov_function_does_not_increase():
    # exact friction (the memoryless law of the proof), mass-only adaptation, ideal
    # hardware: V = m s^2 / 2 + phi^2 / (2 gamma) must not grow (eq. 7.10: V' = -lam m s^2)
    loop = build_vertical_loop("mrac", step_reference(0.01), lam=10.0, gamma=30.0,
                               initial_mass_kg=18.0, stiction=False, quantize=False,
                               dac=False, delay_s=0.0)
    r = simulate_vertical(loop, 1.5)
    V = lyapunov(r)
    assert V[0] == pytest.approx(0.5 * 2.5 ** 2 / 30.0)       # phi = -2.5 kg, s = 0 at rest
    dV = np.diff(V)
    # discretisation tolerance: the ZOH'd force, the backward-difference velocity (half a
    # sample late) and forward-Euler adaptation make single steps rise by up to 1.4e-4 V0
    # (measured); a wrong sign in eq. 7.8 or in s makes V grow by orders more
    assert np.max(dV) < 1e-3 * V[0]
    assert np.sum(dV[dV > 0]) < 0.02 * V[0]
    assert V[-1] < 0.01 * V[0]


def test_estimate_converges_to_the_true_mass_with_gravity_as_excitation():
    # holding still, the regressor v1 = g never vanishes: the mass is persistently excited
    for payload in (0.0, 0.7):
        loop = build_vertical_loop("mrac", step_reference(0.0), lam=50.0, gamma=100.0,
                                   initial_mass_kg=18.0, stiction=False, payload_kg=payload)
        r = simulate_vertical(loop, 1.5)
        # time constant lam m / (gamma g^2) = 0.1 s: 15 of them. Tolerance 0.05 kg: the
        # estimate keeps wandering by about 0.03 kg (the compensation's regularised sign is
        # a 1e5 N s/m damper acting on a velocity measured half a sample late), and the DAC's
        # 1 N resolution is 0.05 kg of m g
        assert r.mass_estimate[-1] == pytest.approx(M + payload, abs=0.05)
        assert r.status.completed


def test_payload_of_0_2_kg_moves_the_estimate_by_0_2_kg():
    # section 7.3: "a payload of 0.2 kg" is still estimated; a 0.1 m lift with the
    # experiment's lam = gamma = 200 (section 7.4) on the stage with stiction and encoder
    ref = move_reference(0.1, 0.1, 1.0)
    est = {}
    for mp in (0.0, 0.2):
        loop = build_vertical_loop("mrac", ref, lam=200.0, gamma=200.0, payload_kg=mp,
                                   start_m=0.2, stiction=True)
        r = simulate_vertical(loop, ref.duration)
        est[mp] = r.mass_estimate[-1]
    # tolerance 0.02 kg (10 %): stiction at the start and the ramp's end disturb s
    assert est[0.2] - est[0.0] == pytest.approx(0.2, abs=0.02)


def test_without_friction_compensation_the_estimate_is_wrong_or_slow():
    # Fig. 7.3: the same step with the friction model (100, 1200) or none (0, 0)
    err = {}
    for name, fm in (("exact", FrictionModel()), ("none", FrictionModel(0.0, 0.0))):
        loop = build_vertical_loop("mrac", step_reference(0.01), initial_mass_kg=17.0,
                                   model_friction=fm, stiction=False)
        r = simulate_vertical(loop, 2.5)
        k = np.searchsorted(r.t, 1.5)
        err[name] = np.max(np.abs(r.mass_estimate[k:] - M))
    # measured: exact within 0.6 kg after 1.5 s, none still 30 kg off (it peaks at 34 kg
    # and needs more than 10 s to come back, as Fig. 7.3's fc = fv = 0 curve)
    assert err["exact"] < 1.0
    assert err["none"] > 5 * err["exact"]


# ------------------------------------------------------------------ PD (App. N)
def test_pd_static_error_is_bounded_by_stiction_and_removed_by_the_integrator():
    ref = move_reference(0.01, 0.09, 0.45)
    final = {}
    for ki in (0.0, 0.02):
        loop = build_vertical_loop("pd", ref, pd_gains=VerticalPdGains(ki_counts=ki),
                                   stiction=True)
        r = simulate_vertical(loop, ref.duration + 0.6)
        assert r.mass_estimate is None and r.metrics()["final_mass_estimate_kg"] is None
        final[ki] = abs(r.error_counts[-1])
    # at rest stiction holds any force below fs = 100 N: |e| <= fs / kp = 100 counts
    assert final[0.0] <= 100.0 + 1.0
    assert final[0.02] <= 2.0


# ------------------------------------------------------------------ noise and safety
def test_encoder_noise_is_seeded():
    runs = []
    for seed in (1, 1, 2):
        loop = build_vertical_loop("pd", step_reference(0.0), encoder_noise_counts=2.0,
                                   seed=seed)
        runs.append(simulate_vertical(loop, 0.2).z_measured)
    np.testing.assert_array_equal(runs[0], runs[1])
    assert not np.array_equal(runs[0], runs[2])
    # about 2 counts of scatter around the resting position
    assert 1.0 < np.std(runs[0] - 0.44) / VERTICAL_M_PER_COUNT < 3.0


def test_safety_stops():
    # a PD compensating gravity for 1 kg instead of 20.5: it sags by 190 N / kp = 85 um
    low = build_vertical_loop("pd", step_reference(0.0), initial_mass_kg=1.0, start_m=5e-5)
    r = simulate_vertical(low, 0.5)
    assert not r.status.completed and r.status.reason == "joint_limit"
    assert r.status.joint == "vertical" and "stroke" in r.status.message
    assert r.t[-1] == pytest.approx(r.status.time)
    tight = build_vertical_loop("pd", step_reference(0.0), initial_mass_kg=1.0,
                                error_bound_m=1e-5)
    r = simulate_vertical(tight, 0.5)
    assert r.status.reason == "error_bound" and not r.metrics()["completed"]


@pytest.mark.parametrize("kwargs, name", [
    (dict(lam=-1.0), "lam"), (dict(lam=0.0), "lam"), (dict(gamma=-30.0), "gamma"),
    (dict(initial_mass_kg=-20.5), "initial_mass_kg"), (dict(payload_kg=-0.2), "payload_kg"),
    (dict(payload_kg=float("nan")), "payload_kg"), (dict(sample_rate_hz=0.0), "sample_rate"),
    (dict(delay_s=2e-3), "delay_s"), (dict(start_m=1.0), "start_m"),
    (dict(error_bound_m=0.0), "error_bound_m"), (dict(quantize=1), "quantize"),
    (dict(encoder_noise_counts=-1.0), "encoder_noise_counts"),
    (dict(model_friction=(100, 1200)), "model_friction"),
])
def test_bad_loop_inputs_name_the_value(kwargs, name):
    with pytest.raises(ValueError, match=name):
        build_vertical_loop("mrac", step_reference(0.01), **kwargs)


class _NanReference:
    duration = 1.0

    def evaluate(self, t):
        t = np.asarray(t, dtype=float)
        return np.full_like(t, np.nan), np.zeros_like(t), np.zeros_like(t)


def test_bad_references_name_the_value():
    with pytest.raises(ValueError, match="step_m"):
        step_reference(float("nan"))
    with pytest.raises(ValueError, match="stroke"):
        step_reference(1.0)
    with pytest.raises(ValueError, match="natural_hz"):
        step_reference(0.01, natural_hz=-1.0)
    with pytest.raises(ValueError, match="v_max"):
        move_reference(0.1, 0.0, 1.0)
    # a step that fits the stroke but not from the start position
    with pytest.raises(ValueError, match="stroke"):
        build_vertical_loop("mrac", step_reference(0.5), start_m=0.44)
    with pytest.raises(ValueError, match="not finite"):
        build_vertical_loop("mrac", _NanReference())
    with pytest.raises(ValueError, match="controller"):
        build_vertical_loop("lqr", step_reference(0.01))
    with pytest.raises(ValueError, match="duration"):
        simulate_vertical(build_vertical_loop("mrac", step_reference(0.01)), -1.0)


# ------------------------------------------------------------------ the estimate at run time
def test_decoupler_model_set_at_run_time_equals_a_loop_built_with_it(nominal):
    from scara_drake.diagrams import build_closed_loop
    from scara_drake.simulation import simulate

    plant = nominal.with_payload(0.5, nominal.R3)
    kw = dict(outer_loop="pd", motion=7, flexible=False, plant_params=plant,
              decoupler_backend="bps")
    unaware = build_closed_loop(model_params=nominal, **kw)
    built = build_closed_loop(model_params=plant, **kw)
    a = simulate(unaware, 0.3, decoupler_bps=plant)        # eqs. G.1-G.3 set in the context
    b = simulate(built, 0.3)
    np.testing.assert_array_equal(a.q, b.q)
    c = simulate(unaware, 0.3)                             # the unaware model tracks worse
    assert np.max(np.abs(c.error)) > 2 * np.max(np.abs(a.error))
    with pytest.raises(ValueError, match="bps"):
        simulate(build_closed_loop(outer_loop="pd", motion=7, flexible=False), 0.1,
                 decoupler_bps=plant)


# ------------------------------------------------------------------ command line
def test_cli_vertical(capsys):
    import json

    from scara_drake.cli import main

    assert main(["vertical", "--controller", "pd", "--step", "0.001", "--duration", "0.3",
                 "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["command"] == "vertical" and out["schema_version"] == 1
    assert out["final_estimates"] is None and out["status"]["completed"]
    assert out["settings"]["reference"] == {"kind": "step", "step_m": 0.001,
                                            "natural_hz": 1.0, "damping": 1.0}
    for argv, word in ((["--step", "2"], "stroke"), (["--lam", "-3"], "--lam"),
                       (["--gamma", "1,2"], "--gamma"), (["--payload", "nan"], "--payload"),
                       (["--start", "0.875"], "stroke")):
        assert main(["vertical", *argv]) == 2
        err = capsys.readouterr().err.strip()
        assert err.startswith("scara-drake vertical: error:") and word in err
        assert "\n" not in err


# ------------------------------------------------------------------ the encoder's timing (App. M)
def _position_tc_before_each_sample(t, z, zd, tc):
    """z(nT - Tc) of the TRUE trajectory from its own samples (z, z') at (n-1)T and nT, by
    cubic Hermite interpolation: independent of the loop's Taylor read-ahead, exact to
    T^4 / 384 z'''' (about 1e-14 m here, the stage being smooth within a period)."""
    T = float(t[1] - t[0])
    s = (T - tc) / T
    h00, h10 = 2 * s**3 - 3 * s**2 + 1, s**3 - 2 * s**2 + s
    h01, h11 = -2 * s**3 + 3 * s**2, s**3 - s**2
    return h00 * z[:-1] + h10 * T * zd[:-1] + h01 * z[1:] + h11 * T * zd[1:]


@pytest.mark.parametrize(("controller", "quantize", "stiction"),
                         [("mrac", False, False), ("mrac", True, True), ("pd", False, True)])
def test_encoder_reads_the_true_position_tc_before_each_actuation(controller, quantize,
                                                                  stiction):
    """The controller's reading at nT is the stage's position at nT - Tc (App. M, the
    arm's delay block), not at nT (no delay) nor nT + Tc (a read-ahead of the wrong
    sign: 2 Tc v = 1e-4 m, 229 counts, at 0.24 m/s): to 1e-7 m (the integrator's error
    within a period), plus half a count when the encoder quantises."""
    from scara_drake.constants import COMPUTATION_DELAY_S as tc

    loop = build_vertical_loop(controller, move_reference(0.05, 0.24, 2.4), quantize=quantize,
                               stiction=stiction)
    r = simulate_vertical(loop)
    assert r.status.completed
    assert np.max(np.abs(r.zd)) > 0.2                  # the move runs at speed
    z_before = _position_tc_before_each_sample(r.t, r.z, r.zd, tc)
    tol = 1e-7 + (VERTICAL_M_PER_COUNT / 2 if quantize else 0.0)
    assert np.max(np.abs(r.z_measured[1:] - z_before)) <= tol
    # ... and the reading is not the position at the sample itself: the delay is visible
    assert np.max(np.abs(r.z_measured - r.z)) > 0.9 * tc * 0.2


@pytest.mark.parametrize("disturbance", [0.0, 30.0])
def test_first_reading_of_a_resting_stage_is_its_start(disturbance):
    """At rest before t = 0 (z' = z'' = 0 in eq. 7.1) the stage is where it starts: the
    first reading, Tc before the first actuation, is start_m (no free fall of
    g Tc^2 / 2 = 0.82 um, two counts, under a zero initial hold), and the MRAC's first force
    is eq. 7.3 with e = e' = z' = 0: u = m^ (zdd_ref(0) + g), zdd_ref(0) = a_max of the
    trapezoid (no servo-grid rounding of its switch times)."""
    tc, z0, a_max, m0 = 0.41e-3, 0.3, 1.8, 18.0
    ref = move_reference(0.05, 0.18, a_max, time_grid=None)     # exactly a_max from t = 0
    loop = build_vertical_loop("mrac", ref, lam=25.0, gamma=60.0, initial_mass_kg=m0,
                               payload_kg=0.4, delay_s=tc, start_m=z0, quantize=False,
                               dac=False)
    r = simulate_vertical(loop, 0.005, disturbance_force=disturbance)
    assert r.z_measured[0] == pytest.approx(z0, abs=1e-12)
    assert r.force[0] == pytest.approx(m0 * (a_max + G), rel=1e-12)
    # with the encoder: the start's own count, not the one below (z0 / d = 675675.68)
    loop = build_vertical_loop("pd", ref, delay_s=tc, start_m=z0)
    r = simulate_vertical(loop, 0.005, disturbance_force=disturbance)
    assert r.z_measured[0] == pytest.approx(round(z0 / VERTICAL_M_PER_COUNT)
                                            * VERTICAL_M_PER_COUNT, abs=1e-12)
