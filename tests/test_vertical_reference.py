"""An independent reference for the vertical stage (report ch. 7, App. N).

The reference below is plain numpy: eq. 7.1 m z'' = u - m g - Ff with Ff = fc sgn(z') +
fv z' (eq. 7.2, the regularised sign of FrictionModel: clip(z' / 1 mm/s, -1, 1)),
integrated by a classical RK4 at 1/50 of the servo period; the MRAC of eqs. 7.3-7.8 with
phi' = -gamma v s by forward Euler at the servo rate; the PD of Table N.1 (kp = gain /
0.444 um, kd = kp / (2 pi zero)) behind the Tustin lowpass written out by hand (eqs.
5.4-5.7) with gravity compensation; the encoder read Tc before each actuation instant
(App. M, the Taylor form z - Tc z' + Tc^2 / 2 z'' under the held force, and the exact
state for the check of that form), rounded to 0.444 um counts; the DAC rounded half up to
1 N counts. Nothing in it calls the library. The cases are off the defaults: other lambda
and gamma, three learning rates, payloads, friction (95, 1100) and (0, 0) with model !=
plant, initial estimates != truth, 500 Hz / 2 kHz / 4 kHz, other delays, several moves in a
row. The library runs with a 40 us Runge-Kutta-2 step there (20 us where counts must
agree; integration_step_s), so the two integrators agree to their truncation error, not
to the 0.2 ms default's.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from scara_drake.vertical import (
    FrictionModel,
    build_vertical_loop,
    sequence_reference,
    simulate_vertical,
    step_reference,
)

G = 9.81
D_ENC = 0.444e-6
TC = 1.0 / 3000.0 - 0.5 / 4000.0      # App. M: Td = 1/3 ms = Tc + Ts / 2 at 4 kHz
M_STAGE = 20.5                         # section 7.1
EPS = 1e-3                             # FrictionModel.velocity_tolerance
Z0 = 0.44


def _accel(v: float, force: float, m: float, fc: float, fv: float) -> float:
    return (force - m * G - (fc * max(-1.0, min(1.0, v / EPS)) + fv * v)) / m


def _rk4(z, v, force, m, fc, fv, dt, n):
    if n <= 0 or dt <= 0.0:            # Tc = 0: nothing between the read and the sample
        return z, v
    h = dt / n
    for _ in range(n):
        k1 = (v, _accel(v, force, m, fc, fv))
        k2 = (v + h / 2 * k1[1], _accel(v + h / 2 * k1[1], force, m, fc, fv))
        k3 = (v + h / 2 * k2[1], _accel(v + h / 2 * k2[1], force, m, fc, fv))
        k4 = (v + h * k3[1], _accel(v + h * k3[1], force, m, fc, fv))
        z += h / 6 * (k1[0] + 2 * k2[0] + 2 * k3[0] + k4[0])
        v += h / 6 * (k1[1] + 2 * k2[1] + 2 * k3[1] + k4[1])
    return z, v


def reference_run(controller, ref, duration, *, m, lam=10.0, gamma=(30.0, 0.0, 0.0),
                  m0=20.5, plant=(100.0, 1200.0), model=(100.0, 1200.0), T=1e-3, tc=TC,
                  quantize=True, dac=True, pd=(1.0, 60.0, 400.0, 0.7), substeps=50,
                  exact_delay=False):
    """The loop above, samples n = 0 .. duration / T: t, z, zm, force, est."""
    n_samples = int(round(duration / T)) + 1
    fc, fv = plant
    z, v, held = Z0, 0.0, m * G        # at rest before t = 0, the hold balances the weight
    theta = np.array([m0, *model], dtype=float)
    g3 = np.asarray(gamma, dtype=float)
    quant = (lambda x: math.floor(x / D_ENC + 0.5) * D_ENC) if quantize else (lambda x: x)
    zm_prev, z_read = quant(Z0), Z0
    gain, zero, lp_hz, lp_zeta = pd
    kp = gain / D_ENC
    kd = kp / (2 * math.pi * zero)
    w, c = 2 * math.pi * lp_hz, 2.0 / T
    a0 = c * c + 2 * lp_zeta * w * c + w * w
    a1, a2 = (2 * w * w - 2 * c * c) / a0, (c * c - 2 * lp_zeta * w * c + w * w) / a0
    b = np.array([1.0, 2.0, 1.0]) * w * w / a0
    x_in, y_out = [0.0, 0.0], [0.0, 0.0]
    out = {k: [] for k in ("t", "z", "zm", "force", "est")}
    for n in range(n_samples):
        t = n * T
        if not exact_delay:            # App. M's form under the force held since (n-1)T
            z_read = z - tc * v + tc * tc / 2 * _accel(v, held, m, fc, fv)
        zm = quant(z_read)
        r, rd, rdd = (float(np.reshape(x, -1)[0]) for x in ref.evaluate(t))
        r += Z0
        zd = (zm - zm_prev) / T                                   # eq. 5.1
        if controller == "mrac":
            e, ed = zm - r, zd - rd                                # e = z - z_ref
            s = ed + lam * e                                       # eq. 7.5
            vv = np.array([rdd + G - 2 * lam * ed - lam * lam * e,
                           max(-1.0, min(1.0, zd / EPS)), zd])     # eq. 7.6
            u = float(theta @ vv)                                  # eq. 7.3
            out["est"].append(theta.copy())
            theta = theta - T * g3 * vv * s                        # eq. 7.8
        else:
            fb = kp * (r - zm) + kd * (rd - zd)
            y = b[0] * fb + b[1] * x_in[0] + b[2] * x_in[1] - a1 * y_out[0] - a2 * y_out[1]
            x_in, y_out = [fb, x_in[0]], [y, y_out[0]]
            u = m0 * G + y
        zm_prev = zm
        held = min(32767.0, max(-32768.0, math.floor(u + 0.5))) if dac else u
        for k, x in (("t", t), ("z", z), ("zm", zm), ("force", u)):
            out[k].append(x)
        k_read = round(substeps * (T - tc) / T)
        z_mid, v_mid = _rk4(z, v, held, m, fc, fv, T - tc, k_read)
        z_read = z_mid
        z, v = _rk4(z_mid, v_mid, held, m, fc, fv, tc, substeps - k_read)
    return {k: np.array(x) for k, x in out.items()}


SEQ = sequence_reference([(0.02, 0.18, 1.8), (-0.03, 0.09, 0.45), (0.015, 0.1, 1.0)],
                         dwell_s=0.2)
# the same moves on a 500 Hz loop's 2 ms grid (a 1 ms grid is refused there)
SEQ_2MS = sequence_reference([(0.02, 0.18, 1.8), (-0.03, 0.09, 0.45), (0.015, 0.1, 1.0)],
                             dwell_s=0.2, time_grid=2e-3)

# (controller, reference, duration, library keywords, reference keywords,
#  bound on |z_lib - z_ref| [m]): the bounds are 2.3-1000x the differences measured
#  (2.9e-10, 8.5e-14, 4.9e-9, 1.9e-9, 1.3e-10 m), i.e. RK2 at 40 us against RK4 at T / 50
#  (at 20 us, until 2026-12-24 and twice the run time: 1.1e-10, 2.4e-13, 8.4e-10, 7.8e-10,
#  1.0e-11 m) -- far below one 0.444 um count, while a wrong sign, gain, delay, rate or mass
#  moves z by micrometres within a few samples
CASES = [
    ("mrac", step_reference(0.01), 0.8,
     dict(lam=200.0, gamma=(50.0, 2.0, 30.0), initial_mass_kg=17.0, payload_kg=0.35,
          plant_friction=FrictionModel(95.0, 1100.0), model_friction=FrictionModel(0.0, 0.0)),
     dict(lam=200.0, gamma=(50.0, 2.0, 30.0), m0=17.0, m=M_STAGE + 0.35,
          plant=(95.0, 1100.0), model=(0.0, 0.0)), 3e-9),
    ("mrac", SEQ, 1.2,
     dict(lam=25.0, gamma=80.0, initial_mass_kg=22.0, plant_friction=FrictionModel(0.0, 0.0),
          model_friction=FrictionModel(95.0, 1100.0), sample_rate_hz=2000.0, delay_s=1e-4),
     dict(lam=25.0, gamma=(80.0, 0.0, 0.0), m0=22.0, m=M_STAGE, plant=(0.0, 0.0),
          model=(95.0, 1100.0), T=5e-4, tc=1e-4), 1e-10),
    ("mrac", SEQ_2MS, 1.2, dict(lam=40.0, gamma=10.0, sample_rate_hz=500.0, delay_s=0.0),
     dict(lam=40.0, gamma=(10.0, 0.0, 0.0), m=M_STAGE, T=2e-3, tc=0.0), 2e-8),
    ("pd", SEQ, 1.2, dict(initial_mass_kg=19.0, payload_kg=0.4,
                          plant_friction=FrictionModel(95.0, 1100.0)),
     dict(m0=19.0, m=M_STAGE + 0.4, plant=(95.0, 1100.0)), 2e-8),
    ("pd", step_reference(0.01), 0.4, dict(sample_rate_hz=4000.0, delay_s=5e-5),
     dict(m=M_STAGE, T=2.5e-4, tc=5e-5), 3e-10),
]


@pytest.mark.parametrize(("controller", "ref", "duration", "lib", "mine", "bound"), CASES)
def test_loop_matches_the_numpy_reference_off_the_defaults(controller, ref, duration, lib,
                                                           mine, bound):
    loop = build_vertical_loop(controller, ref, quantize=False, dac=False, **lib)
    assert loop.moved_mass_kg == pytest.approx(mine["m"], rel=1e-12)   # eq. G.1 on the stage
    r = simulate_vertical(loop, duration, integration_step_s=4e-5)
    R = reference_run(controller, ref, duration, quantize=False, dac=False, **mine)
    assert r.status.completed and r.t.size == R["t"].size
    assert np.max(np.abs(R["z"] - Z0)) > 5e-3                   # the runs do move
    np.testing.assert_allclose(r.z, R["z"], rtol=0, atol=bound)
    np.testing.assert_allclose(r.z_measured, R["zm"], rtol=0, atol=bound)
    # force: kp = 2.25e6 N/m (PD) or m lam^2 (MRAC) times the position bound, plus the
    # derivative's 1/T of it
    kp = 1 / D_ENC if controller == "pd" else 20.0 * max(lib.get("lam", 10.0), 1 / 2e-3) ** 2
    np.testing.assert_allclose(r.force, R["force"], rtol=0, atol=kp * bound * 20)
    if controller == "mrac":
        scale = np.maximum(np.abs(R["est"]).max(axis=0), 1.0)
        np.testing.assert_allclose(r.estimates / scale, R["est"] / scale, rtol=0, atol=1e-6)


def test_quantised_pd_with_dac_reads_the_same_counts_as_the_reference():
    """Encoder and DAC on, 2 kHz: the readings are equal count for count over three moves
    (no rounding tie is hit), the commands to the round-off of 2e6-count positions."""
    loop = build_vertical_loop("pd", SEQ, sample_rate_hz=2000.0)
    r = simulate_vertical(loop, 1.2, integration_step_s=2e-5)
    R = reference_run("pd", SEQ, 1.2, m=M_STAGE, T=5e-4)
    np.testing.assert_array_equal(np.round(r.z_measured / D_ENC), np.round(R["zm"] / D_ENC))
    np.testing.assert_allclose(r.force, R["force"], rtol=0, atol=1e-6)
    np.testing.assert_allclose(r.dac_counts, np.floor(R["force"] + 0.5), atol=0)


def test_the_read_before_actuation_is_the_true_position_tc_earlier():
    """App. M's Taylor form against the state actually integrated to nT - Tc: at 1 kHz with
    Tc = 5/24 ms the difference is Tc^3 / 6 times the jerk, measured 1.2e-8 m (the jerk
    of the regularised sign, 4900 / s times the acceleration); bound 5e-8 m, a tenth of a
    count."""
    loop = build_vertical_loop("mrac", SEQ, quantize=False, dac=False)
    r = simulate_vertical(loop, 1.0, integration_step_s=1e-5)
    R = reference_run("mrac", SEQ, 1.0, m=M_STAGE, quantize=False, dac=False, substeps=100,
                      exact_delay=True)
    np.testing.assert_allclose(r.z_measured, R["zm"], rtol=0, atol=5e-8)


def test_section_7_3_claims_on_the_library_and_the_reference():
    """Section 7.3 (lam 10, gamma 30, 0.01 m step; quantiser, DAC, 1 kHz, Tc): the 6 mm
    maximum error with the 17 kg start of README, and the estimate near 20.5 kg. At the
    default step the two are chaotic at the count level (a count flip re-routes the
    trajectory: measured 0.00615 / 0.00613 m, 20.46 / 20.40 kg after 4.2 s); the
    bounds hold for both."""
    ref = step_reference(0.01)
    loop = build_vertical_loop("mrac", ref, lam=10.0, gamma=30.0, initial_mass_kg=17.0)
    r = simulate_vertical(loop, 4.2)
    R = reference_run("mrac", ref, 4.2, m=M_STAGE, lam=10.0, m0=17.0, substeps=10)
    e_ref = np.abs(Z0 + ref.evaluate(R["t"])[0] - R["zm"])
    for max_e, m_hat in ((float(np.max(np.abs(r.error))), r.mass_estimate[-1]),
                         (float(np.max(e_ref)), R["est"][-1][0])):
        assert max_e == pytest.approx(0.006, abs=3e-4)
        assert m_hat == pytest.approx(20.5, abs=0.2)
    assert float(np.max(np.abs(r.error))) == pytest.approx(float(np.max(e_ref)), abs=5e-5)


@pytest.mark.parametrize("payload", [0.0, 0.2])
def test_lam_200_estimates_the_mass_and_the_payload(payload):
    """lam = 200: the reference and the library give 20.52 / 20.72 kg after 10 s (the
    report's 21.3 / 21.5 kg do not follow from its own model, README); the payload shows
    as +0.2 kg in both. Quantised runs differ at the count level only: 0.01 kg."""
    ref = step_reference(0.01)
    loop = build_vertical_loop("mrac", ref, lam=200.0, gamma=30.0, initial_mass_kg=17.0,
                               payload_kg=payload)
    r = simulate_vertical(loop, 10.0)
    R = reference_run("mrac", ref, 10.0, m=M_STAGE + payload, lam=200.0, m0=17.0,
                      substeps=10)
    assert R["est"][-1][0] == pytest.approx(20.52 + payload, abs=0.02)
    assert r.mass_estimate[-1] == pytest.approx(R["est"][-1][0], abs=0.01)


# ------------------------------------------------------------------ signs and energy
def _stage(force: float, fm: FrictionModel, payload: float = 0.0):
    """The SDF stage (make_plant, vertical free) with the library's friction block and a
    constant motor force [N] on the vertical actuator; no controller. Returns (diagram,
    plant, vertical velocity index, vertical position index)."""
    from pydrake.systems.framework import DiagramBuilder
    from pydrake.systems.primitives import ConstantVectorSource, MatrixGain

    from scara_drake.parameters import ScaraParameters
    from scara_drake.systems.plant import make_plant, scara_indices
    from scara_drake.systems.vertical import make_friction

    params = ScaraParameters.nominal()
    params = params.with_payload(payload, params.R3) if payload else params
    b = DiagramBuilder()
    plant = b.AddSystem(make_plant(params, vertical="free"))
    ix = scara_indices(plant)
    nq, nv, nu = plant.num_positions(), plant.num_velocities(), plant.num_actuators()
    u = np.zeros(nu)
    u[ix.u_vertical] = force
    b.Connect(b.AddSystem(ConstantVectorSource(u)).get_output_port(0),
              plant.get_actuation_input_port())
    fric = b.AddSystem(make_friction(fm, mass_kg=M_STAGE + payload, stiction=False))
    pick = np.zeros((1, nq + nv))
    pick[0, nq + ix.v_vertical] = 1.0
    sel = b.AddSystem(MatrixGain(pick))
    b.Connect(plant.get_state_output_port(), sel.get_input_port(0))
    b.Connect(sel.get_output_port(0), fric.GetInputPort("v"))
    b.ExportInput(fric.GetInputPort("f_drive"), "f_drive")
    col = np.zeros((nv, 1))
    col[ix.v_vertical, 0] = 1.0
    put = b.AddSystem(MatrixGain(col))
    b.Connect(fric.GetOutputPort("force"), put.get_input_port(0))
    b.Connect(put.get_output_port(0), plant.get_applied_generalized_force_input_port())
    return b.Build(), plant, ix


def _start(diagram, plant, ix, v0: float):
    ctx = diagram.CreateDefaultContext()
    diagram.GetInputPort("f_drive").FixValue(ctx, [0.0])
    pctx = plant.GetMyMutableContextFromRoot(ctx)
    q = np.zeros(plant.num_positions())
    q[ix.q_vertical] = Z0
    v = np.zeros(plant.num_velocities())
    v[ix.v_vertical] = v0
    plant.SetPositions(pctx, q)
    plant.SetVelocities(pctx, v)
    return ctx, pctx


@pytest.mark.parametrize("payload", [0.0, 0.3])
def test_gravity_pulls_down_and_friction_opposes_the_motion(payload):
    m = M_STAGE + payload
    # no motor force, at rest: z'' = -g (up is +z; no sliding friction at rest)
    d, plant, ix = _stage(0.0, FrictionModel(95.0, 1100.0), payload)
    _, pctx = _start(d, plant, ix, 0.0)
    acc = plant.get_generalized_acceleration_output_port().Eval(pctx)[ix.v_vertical]
    assert acc == pytest.approx(-G, rel=1e-12)
    # weight balanced, moving up / down at 0.05 m/s: friction alone, -Ff(v) / m, opposing v
    d, plant, ix = _stage(m * G, FrictionModel(95.0, 1100.0), payload)
    for v0 in (0.05, -0.05):
        _, pctx = _start(d, plant, ix, v0)
        acc = plant.get_generalized_acceleration_output_port().Eval(pctx)[ix.v_vertical]
        assert acc == pytest.approx(-(95.0 * np.sign(v0) + 1100.0 * v0) / m, rel=1e-12)
        assert acc * v0 < 0


def test_friction_coast_down_follows_the_closed_form_and_loses_energy():
    """Balanced weight, 0.08 m/s up: m v' = -fc - fv v while v > 1 mm/s, so
    v(t) = (v0 + fc / fv) exp(-fv t / m) - fc / fv and z(t) its integral (closed forms);
    the mechanical energy 1/2 m v^2 + m g z - u z falls by the friction's work."""
    from pydrake.systems.analysis import Simulator

    fc, fv, v0, m = 95.0, 1100.0, 0.08, M_STAGE
    d, plant, ix = _stage(m * G, FrictionModel(fc, fv))
    ctx, pctx = _start(d, plant, ix, v0)
    sim = Simulator(d, ctx)
    sim.get_mutable_integrator().set_target_accuracy(1e-10)
    sim.Initialize()
    r, vinf = fv / m, fc / fv
    t_stop = math.log((v0 + vinf) / vinf) / r          # v = 0: 17.6 ms
    energy = []
    for t in np.linspace(0.0, 0.9 * t_stop, 10):
        sim.AdvanceTo(float(t))
        z = plant.GetPositions(pctx)[ix.q_vertical]
        v = plant.GetVelocities(pctx)[ix.v_vertical]
        assert v == pytest.approx((v0 + vinf) * math.exp(-r * t) - vinf, abs=1e-9)
        z_cf = Z0 + (v0 + vinf) * (1 - math.exp(-r * t)) / r - vinf * t
        assert z == pytest.approx(z_cf, abs=1e-11)
        energy.append(0.5 * m * v * v)                 # gravity and the motor cancel
    assert np.all(np.diff(energy) < 0)
