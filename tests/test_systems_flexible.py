"""Tests of scara_drake.systems.flexible (modal flexibility on the diagonal, section 2.4).

A mode adds c / (J (s^2 + 2 zeta w s + w^2)) to a joint's torque-to-angle response (the
module's documented assumption). The sampled model is checked against a tight-tolerance
continuous integration (scipy ``solve_ivp``) of the modal ODE under a torque that switches
Tc after each sample, i.e. independently of the matrix-exponential formulas.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.signal
from pydrake.systems.primitives import LinearSystem
from scipy.integrate import solve_ivp

from scara_drake.lti import LinearModel, sampled_read_ahead
from scara_drake.parameters import ScaraParameters
from scara_drake.systems.flexible import (
    DEFAULT_MODES,
    FITTED_MODES,
    TABLE_I_MODES,
    FlexibleMode,
    FlexibleModel,
    default_flexible_model,
    fitted_flexible_model,
    make_flexible,
    table_i_flexible_model,
)
from scara_drake.systems.plant import make_plant, scara_indices

T = 1e-3
JOINTS = ("shoulder", "elbow", "wrist")


def _model(**overrides):
    modes = {
        "shoulder": (FlexibleMode(65.0, 0.03, -0.3), FlexibleMode(180.0, 0.02, 0.6)),
        "elbow": (FlexibleMode(27.0, 0.05, -0.2),),
        "wrist": (FlexibleMode(80.0, 0.03, 0.4),),
    }
    modes.update(overrides)
    return FlexibleModel(modes=modes,
                         reference_inertia={"shoulder": 1.2, "elbow": 0.4, "wrist": 0.03})


def _mode_tf(mode, J, s):
    w = 2 * math.pi * mode.freq_hz
    return mode.participation / (J * (s * s + 2 * mode.damping * w * s + w * w))


# ------------------------------------------------------------------ continuous model
def test_frf_is_the_sum_of_modal_terms():
    fm = _model()
    freqs = np.array([1.0, 20.0, 27.0, 65.0, 100.0, 180.0, 400.0])
    G = fm.frf(freqs)
    assert G.shape == (freqs.size, 3, 3)
    s = 2j * math.pi * freqs
    for i, name in enumerate(JOINTS):
        J = fm.reference_inertia[name]
        expect = sum(_mode_tf(m, J, s) for m in fm.modes[name])
        np.testing.assert_allclose(G[:, i, i], expect, rtol=1e-12)
        for k in range(3):
            if k != i:
                assert np.all(G[:, i, k] == 0)  # flexibility on the diagonal only


def test_mode_peak_dc_and_high_frequency_asymptote():
    """Peak |c| / (2 zeta) above the rigid line 1/(J w^2) at w; c / (J s^2) far above w."""
    mode = FlexibleMode(50.0, 0.02, -0.3)
    J = 0.5
    fm = FlexibleModel(modes={"wrist": (mode,)},
                       reference_inertia={"shoulder": 1.0, "elbow": 1.0, "wrist": J})
    w = 2 * math.pi * 50.0
    g_peak = fm.frf([50.0])[0, 2, 2]
    assert abs(g_peak) * J * w * w == pytest.approx(0.3 / (2 * 0.02), rel=1e-12)
    assert np.angle(g_peak) == pytest.approx(math.pi / 2, abs=1e-12)  # -c * (-j) / (2 zeta)
    g_dc = fm.frf([1e-4])[0, 2, 2]
    assert g_dc.real == pytest.approx(-0.3 / (J * w * w), rel=1e-6)
    g_hi = fm.frf([5e4])[0, 2, 2]
    wh = 2 * math.pi * 5e4
    assert (g_hi * J * -(wh**2)).real == pytest.approx(-0.3, rel=1e-5)
    assert fm.linear_model().n_states == 2
    assert not fm.is_empty


def test_linear_model_structure():
    lin = _model().linear_model()
    assert lin.n_states == 8 and lin.n_inputs == 3 and lin.n_outputs == 3
    assert lin.dt is None
    assert lin.input_names == ("tau_shoulder", "tau_elbow", "tau_wrist")
    assert lin.output_names == ("q_flex_shoulder", "q_flex_elbow", "q_flex_wrist")
    w = 2 * math.pi * np.array([65.0, 180.0, 27.0, 80.0])
    z = np.array([0.03, 0.02, 0.05, 0.03])
    expect = np.concatenate([np.roots([1, 2 * zz * ww, ww * ww]) for ww, zz in zip(w, z,
                                                                                  strict=True)])
    np.testing.assert_allclose(np.sort_complex(lin.poles()), np.sort_complex(expect),
                               rtol=1e-10)


def test_default_model_reference_inertia_is_the_extended_diagonal(nominal):
    fm = default_flexible_model(nominal)
    p = nominal
    # eq. 2.4 by hand
    a1 = p.I1 + p.m1 * p.L1**2 + (p.m2 + p.m3) * p.R1**2
    a2 = (p.m2 * p.L2 + p.m3 * p.R2) * p.R1
    a3 = p.m3 * p.L3 * p.R1
    a4 = p.m3 * p.L3 * p.R2
    a5 = p.I2 + p.m2 * p.L2**2 + p.m3 * p.R2**2
    a6 = p.I3 + p.m3 * p.L3**2
    # (C.2) at q = [pi, pi, pi]: c2 = c3 = -1, c23 = 1
    expect = {"shoulder": a1 + a5 + a6 + 2 * a2 + 2 * a3 + 2 * a4,
              "elbow": a5 + a6 + 2 * a4, "wrist": a6}
    for name in JOINTS:
        assert fm.reference_inertia[name] == pytest.approx(expect[name], rel=1e-12)
    # the extended shoulder inertia of the nominal arm is about 1.3 kg m^2 (Table 2.2 a's)
    assert 1.0 < fm.reference_inertia["shoulder"] < 1.6
    assert fm.modes == DEFAULT_MODES
    for modes in DEFAULT_MODES.values():
        assert modes[0].participation < 0 < modes[1].participation  # non-collocated first
        assert modes[0].freq_hz < modes[1].freq_hz


def test_default_model_follows_the_parameters(nominal):
    heavy = nominal.with_payload(0.5, 0.1)
    assert (default_flexible_model(heavy).reference_inertia["wrist"]
            > default_flexible_model(nominal).reference_inertia["wrist"])
    assert default_flexible_model().reference_inertia == \
        default_flexible_model(nominal).reference_inertia


# ------------------------------------------------------------------ validation
@pytest.mark.parametrize(
    ("args", "match"),
    [
        ((0.0, 0.03, 0.1), "freq_hz"),
        ((-5.0, 0.03, 0.1), "freq_hz"),
        ((math.nan, 0.03, 0.1), "freq_hz"),
        ((50.0, 0.0, 0.1), "damping"),
        ((50.0, -0.1, 0.1), "damping"),
        ((50.0, 0.03, -1.0), "participation"),
        ((50.0, 0.03, -1.5), "participation"),
        ((50.0, 0.03, math.inf), "participation"),
        ((50.0, 0.03, -2.0), r"^FlexibleMode\.participation must be finite and > -1 \(the "),
    ],
)
def test_flexible_mode_validation(args, match):
    with pytest.raises(ValueError, match=match):
        FlexibleMode(*args)


def test_flexible_mode_accepts_boundary_values():
    FlexibleMode(1e-3, 1e-6, -0.999)  # just above -1: the high-frequency inertia stays positive


def test_flexible_model_validation():
    ok = {"shoulder": 1.0, "elbow": 1.0, "wrist": 1.0}
    with pytest.raises(ValueError, match="vertical"):
        FlexibleModel(modes={"vertical": ()}, reference_inertia=ok)
    with pytest.raises(ValueError, match="elbow"):
        FlexibleModel(modes={}, reference_inertia={"shoulder": 1.0, "elbow": 0.0, "wrist": 1.0})
    with pytest.raises(ValueError, match="wrist"):
        FlexibleModel(modes={}, reference_inertia={"shoulder": 1.0, "elbow": 1.0})
    assert FlexibleModel(modes={}, reference_inertia=ok).is_empty
    # a bare mode instead of a sequence, or a mode that is no FlexibleMode, is named at
    # construction (it raised a TypeError in linear_model, far from the mistake)
    mode = FlexibleMode(50.0, 0.01, 0.3)
    for bad in (mode, [mode, (50.0, 0.01, 0.3)], "mode"):
        with pytest.raises(ValueError, match=r"modes\['elbow'\] must be a sequence of "
                                             r"FlexibleMode"):
            FlexibleModel(modes={"elbow": bad}, reference_inertia=ok)
    assert FlexibleModel(modes={"elbow": [mode]}, reference_inertia=ok).linear_model() \
        .n_states == 2
    with pytest.raises(ValueError, match=r"reference_inertia\['wrist'\] must be positive, "
                                         r"got '1'"):
        FlexibleModel(modes={}, reference_inertia={**ok, "wrist": "1"})


@pytest.mark.parametrize("delay", [-1e-4, 1e-3, 2e-3, math.nan])
def test_sampled_matrices_reject_bad_delay(delay):
    with pytest.raises(ValueError, match="delay"):
        sampled_read_ahead(_model().linear_model(), T, delay)


# ------------------------------------------------------------------ exact sampling
def _continuous(lin, u, period, delay, n):
    """Integrate x' = A x + B tau with tau = u[k] on [kT, (k+1)T); return the states at the
    actuation instants kT and the outputs at the sampling instants (k+1)T - Tc."""
    A, B = lin.A, lin.B
    x = np.zeros(lin.n_states)
    xs, ys = [x.copy()], []
    scale = 1.0 / max(1.0, np.max(np.abs(B)))
    for k in range(n):
        def f(t, y, tau=u[k]):
            return A @ y + B @ tau
        sol = solve_ivp(f, (0.0, period), x, method="DOP853", rtol=1e-13,
                        atol=1e-17 * scale, dense_output=True)
        ys.append(lin.C @ sol.sol(period - delay))
        x = sol.y[:, -1]
        xs.append(x.copy())
    return np.array(xs), np.array(ys)


@pytest.mark.parametrize("delay", [0.0, 2.0833e-4, 0.7e-3])
def test_sampled_recursion_is_exact(delay, rng):
    lin = _model().linear_model()
    n = 25
    u = rng.standard_normal((n, 3)) * np.array([50.0, 20.0, 2.0])
    x_ref, y_ref = _continuous(lin, u, T, delay, n)
    Ad, Bd, Cd, Dd = sampled_read_ahead(lin, T, delay)
    x = np.zeros(lin.n_states)
    xs, ys = [x.copy()], []
    for k in range(n):
        ys.append(Cd @ x + Dd @ u[k])
        x = Ad @ x + Bd @ u[k]
        xs.append(x.copy())
    np.testing.assert_allclose(np.array(xs), x_ref, rtol=0, atol=1e-9 * np.max(np.abs(x_ref)))
    np.testing.assert_allclose(np.array(ys), y_ref, rtol=0, atol=1e-9 * np.max(np.abs(y_ref)))


def test_state_update_is_the_zoh_equivalent():
    lin = _model().linear_model()
    Ad, Bd, Cd, Dd = sampled_read_ahead(lin, T, 0.0)
    Ad_ref, Bd_ref, *_ = scipy.signal.cont2discrete((lin.A, lin.B, lin.C, lin.D), T,
                                                    method="zoh")
    np.testing.assert_allclose(Ad, Ad_ref, rtol=1e-10, atol=1e-14)
    np.testing.assert_allclose(Bd, Bd_ref, rtol=1e-10, atol=1e-16)
    # with no delay the output is the deflection at the next actuation instant
    np.testing.assert_allclose(Cd, lin.C @ Ad_ref, rtol=1e-10, atol=1e-14)
    np.testing.assert_allclose(Dd, lin.C @ Bd_ref, rtol=1e-10, atol=1e-16)


def test_drake_block_matches_the_continuous_model(rng):
    delay = 0.3e-3
    fm = _model()
    lin = fm.linear_model()
    block = make_flexible(fm, T, delay_s=delay)
    # one discrete LinearSystem leaf (no wrapper diagram: it costs the simulation a context):
    # input 0 the held torque tau (3), output 0 the deflection q_flex (3), period T
    assert isinstance(block, LinearSystem) and block.time_period() == T
    assert (block.num_input_ports(), block.num_output_ports()) == (1, 1)
    assert block.get_input_port(0).size() == block.get_output_port(0).size() == 3
    n = 25
    u = rng.standard_normal((n, 3)) * 10.0
    _, y_ref = _continuous(lin, u, T, delay, n)
    ctx = block.CreateDefaultContext()
    ys = []
    for k in range(n):
        block.get_input_port(0).FixValue(ctx, u[k])
        ys.append(block.get_output_port(0).Eval(ctx).copy())
        block.ExecuteForcedEvents(ctx, publish=False)
    np.testing.assert_allclose(np.array(ys), y_ref, rtol=0, atol=1e-9 * np.max(np.abs(y_ref)))


def test_drake_block_dc_response():
    """A constant torque settles at the modal static deflection c tau / (J w^2) per joint."""
    fm = _model()
    block = make_flexible(fm, T, delay_s=0.2e-3)
    model = LinearModel.from_drake(block)
    dc = model.C @ np.linalg.solve(np.eye(model.n_states) - model.A, model.B) + model.D
    expect = np.zeros((3, 3))
    for i, name in enumerate(JOINTS):
        expect[i, i] = sum(m.participation / (fm.reference_inertia[name]
                                              * (2 * math.pi * m.freq_hz) ** 2)
                           for m in fm.modes[name])
    np.testing.assert_allclose(dc, expect, rtol=1e-8, atol=1e-15)


def test_empty_model_gives_zero_output():
    fm = FlexibleModel(modes={}, reference_inertia={n: 1.0 for n in JOINTS})
    block = make_flexible(fm, T, delay_s=1e-4)
    assert block.get_name() == "flexible"                    # the box's name in Fig. 4.1
    ctx = block.CreateDefaultContext()
    block.get_input_port(0).FixValue(ctx, np.ones(3))
    for _ in range(3):
        np.testing.assert_array_equal(block.get_output_port(0).Eval(ctx), 0.0)
        block.ExecuteForcedEvents(ctx, publish=False)


def test_make_flexible_accepts_a_linear_model_and_converts():
    lin = _model().linear_model()
    block = make_flexible(lin, T)
    model = LinearModel.from_drake(block)
    Ad_ref, Bd_ref, *_ = scipy.signal.cont2discrete((lin.A, lin.B, lin.C, lin.D), T)
    np.testing.assert_allclose(model.A, Ad_ref, rtol=1e-10, atol=1e-14)
    np.testing.assert_allclose(model.B, Bd_ref, rtol=1e-10, atol=1e-16)
    assert model.dt == T
    assert block.ToAutoDiffXdMaybe() is not None
    with pytest.raises(ValueError, match="delay"):
        make_flexible(lin, T, delay_s=T)


@pytest.mark.parametrize("factory, modes", [(table_i_flexible_model, TABLE_I_MODES),
                                            (fitted_flexible_model, FITTED_MODES),
                                            (default_flexible_model, DEFAULT_MODES)])
def test_named_mode_sets_take_the_robots_extended_inertia(factory, modes):
    """Each named model is its mode set with reference inertias M_ii of the GIVEN robot in
    the extended configuration, read here from Drake's mass matrix of that robot's plant
    (an R1 != R2, heavier arm, so nominal inertias would not do); None means nominal."""
    p = ScaraParameters.nominal().replace(R1=0.25, R2=0.18).perturbed(0.07, np.ones(9))
    plant = make_plant(p, vertical="clamped")
    ctx = plant.CreateDefaultContext()
    ix = scara_indices(plant)
    q = np.zeros(plant.num_positions())
    q[list(ix.q_revolute)] = math.pi
    plant.SetPositions(ctx, q)
    M = plant.CalcMassMatrix(ctx)
    fm = factory(p)
    assert fm.modes == modes
    for k, name in enumerate(JOINTS):
        i = ix.v_revolute[k]
        assert fm.reference_inertia[name] == pytest.approx(M[i, i], rel=1e-10)
    nominal = factory()
    assert nominal.reference_inertia["shoulder"] == pytest.approx(
        factory(ScaraParameters.nominal()).reference_inertia["shoulder"], rel=1e-14)
    assert nominal.reference_inertia["shoulder"] < 0.95 * fm.reference_inertia["shoulder"]
