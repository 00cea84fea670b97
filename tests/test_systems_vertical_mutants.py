"""Tests for the surviving mutants of scara_drake/systems/vertical.py (issue 14, docs/mutation.md).

Each asserts a value derived independently (a hand computation, an analytic formula, a
physical law). They live apart from the module's main test file so that mutmut re-tests
only the survivors when tests are added here: editing a test file resets every verdict of
the functions its tests cover (a full re-run of the module).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator
from pydrake.systems.primitives import AffineSystem

from scara_drake.constants import VERTICAL_M_PER_COUNT
from scara_drake.parameters import ScaraParameters
from scara_drake.systems.vertical import (
    FrictionModel,
    VerticalPdGains,
    check_number,
    friction_force,
    initialize_mrac,
    initialize_vertical_pd,
    make_encoder_noise,
    make_friction,
    make_mrac,
    make_payload_model,
    make_reference_source,
    make_vertical_pd,
    payload_bps_matrices,
)

T = 1e-3


class _Ramp:
    """z = v (t - t0) after t0 (zero before): zd = v, zdd = 0; a reference object."""

    def __init__(self, v: float, t0: float) -> None:
        self.v, self.t0 = v, t0

    def evaluate(self, t):
        t = np.asarray(t, dtype=float)
        moving = t > self.t0
        return (np.where(moving, self.v * (t - self.t0), 0.0), np.where(moving, self.v, 0.0),
                np.zeros_like(t))


def test_check_number_messages():
    assert check_number("x", 3) == 3.0 and isinstance(check_number("x", 3), float)
    assert check_number("x", 0.0, nonnegative=True) == 0.0
    for bad in (True, "a", None):
        with pytest.raises(ValueError, match=r"^x must be a number, got"):
            check_number("x", bad)
    with pytest.raises(ValueError, match=r"^x must be finite, got inf"):
        check_number("x", math.inf)
    with pytest.raises(ValueError, match=r"^x must be positive, got 0"):
        check_number("x", 0, positive=True)
    with pytest.raises(ValueError, match=r"^x must be non-negative, got -1e-09"):
        check_number("x", -1e-9, nonnegative=True)


def test_friction_model_parts_by_hand():
    """magnitude fc + (fs - fc) exp(-(v / vs)^2) (even in v), sgn_eps = clip(v / eps),
    floats stored; replace() validates like the constructor."""
    m = FrictionModel(fc=80, fv=1000, stribeck=(120, 0.02), velocity_tolerance=2e-3)
    assert m.stribeck == (120.0, 0.02) and isinstance(m.stribeck[0], float)
    assert isinstance(m.fc, float) and m.velocity_tolerance == 2e-3
    v = np.array([-0.04, -0.02, 0.0, 0.001, 0.02])
    np.testing.assert_allclose(m.magnitude(v), 80 + 40 * np.exp(-(v / 0.02) ** 2))
    np.testing.assert_allclose(FrictionModel().magnitude(v), 100.0)
    np.testing.assert_allclose(m.regularized_sign(v), [-1, -1, 0, 0.5, 1])
    np.testing.assert_allclose(m.force(v), m.regularized_sign(v) * m.magnitude(v) + 1000 * v)
    assert m.force(0.001) == pytest.approx(0.5 * (80 + 40 * math.exp(-(0.05) ** 2)) + 1.0)
    assert m.static_force == 120.0
    assert FrictionModel(fc=130, stribeck=(120, 0.02)).static_force == 130.0
    assert m.replace(fc=90).fc == 90.0
    with pytest.raises(ValueError, match=r"^FrictionModel.fc \(Coulomb friction \[N\]\)"):
        m.replace(fc=-1)
    with pytest.raises(ValueError, match=r"^FrictionModel.fv \(viscous friction \[N s/m\]\)"):
        FrictionModel(fv=-1)
    with pytest.raises(ValueError, match=r"^FrictionModel.velocity_tolerance \[m/s\] must be"):
        FrictionModel(velocity_tolerance=-1)
    with pytest.raises(ValueError, match=r"^FrictionModel.stribeck must be \(peak force fs"):
        FrictionModel(stribeck=(1.0, 2.0, 3.0))
    with pytest.raises(ValueError, match=r"^FrictionModel.stribeck peak force fs \[N\]"):
        FrictionModel(stribeck=(-1.0, 0.01))
    with pytest.raises(ValueError, match=r"^FrictionModel.stribeck velocity vs \[m/s\]"):
        FrictionModel(stribeck=(1.0, 0.0))


def test_friction_direction_below_the_tolerance_and_the_system():
    """Breakaway from (nearly) rest: below direction_tolerance the sign is that of the force
    that would stop the axis (f + m v / tau), not of v; the system outputs -Ff."""
    m = FrictionModel()
    kw = dict(mass_kg=20.5, stick_time_s=2e-3)
    # v = -5e-7 m/s (below 1e-6), drive 160 N > fs: slips upwards with the drive
    assert friction_force(m, -5e-7, 160.0, **kw) == pytest.approx(100.0 - 1200 * 5e-7)
    # with a tolerance below |v| the sign of v decides
    assert friction_force(m, -5e-7, 160.0, direction_tolerance=1e-7, **kw) == \
        pytest.approx(-100.0 - 1200 * 5e-7)
    # stick band edge |v| = fs tau / m: still stuck, just beyond it: slip
    edge = 100.0 * 2e-3 / 20.5
    assert friction_force(m, edge, -100 + 1e-6 - 20.5 * edge / 2e-3, **kw) == \
        pytest.approx(-100 + 1e-6)
    fr = make_friction(m, mass_kg=20.5, direction_tolerance=1e-7)
    assert fr.get_name() == "friction"
    ctx = fr.CreateDefaultContext()
    fr.GetInputPort("v").FixValue(ctx, [-5e-7])
    fr.GetInputPort("f_drive").FixValue(ctx, [160.0])
    assert fr.GetOutputPort("force").Eval(ctx)[0] == pytest.approx(100.0 + 1200 * 5e-7)
    free = make_friction(m, mass_kg=20.5, stiction=False)
    ctx = free.CreateDefaultContext()
    free.GetInputPort("v").FixValue(ctx, [5e-4])
    free.GetInputPort("f_drive").FixValue(ctx, [1e4])           # ignored without stiction
    assert free.GetOutputPort("force").Eval(ctx)[0] == pytest.approx(-(50.0 + 0.6))
    for kwargs, name in ((dict(mass_kg=0.0), "mass_kg"), (dict(stick_time_s=0.0),
                                                          "stick_time_s"),
                         (dict(direction_tolerance=0.0), "direction_tolerance")):
        args = dict(mass_kg=20.5) | kwargs
        with pytest.raises(ValueError, match=f"^{name} must be positive"):
            make_friction(m, **args)
    with pytest.raises(ValueError, match=r"^model must be a FrictionModel, got dict"):
        make_friction({}, mass_kg=20.5)
    with pytest.raises(ValueError, match=r"^stiction must be True or False, got 1"):
        make_friction(m, mass_kg=20.5, stiction=1)


def test_reference_source_and_encoder_noise():
    """The reference source adds the start position and follows the context's time; the
    noise at sample n is sigma times the n-th draw of default_rng(seed), also beyond the
    first block of 4096 draws."""
    src = make_reference_source(_Ramp(0.1, 0.2), start_m=0.44)
    assert src.get_name() == "reference"
    ctx = src.CreateDefaultContext()
    for t, z in ((0.1, 0.44), (0.5, 0.44 + 0.03), (0.7, 0.44 + 0.05)):
        ctx.SetTime(t)
        assert src.GetOutputPort("z_ref").Eval(ctx)[0] == pytest.approx(z, abs=1e-15)
        assert src.GetOutputPort("zd_ref").Eval(ctx)[0] == (0.1 if t > 0.2 else 0.0)
        assert src.GetOutputPort("zdd_ref").Eval(ctx)[0] == 0.0
    noise = make_encoder_noise(2e-6, period=T, seed=5)
    assert noise.get_name() == "encoder_noise"
    rng = np.random.default_rng(5)
    draws = np.r_[rng.standard_normal(4096), rng.standard_normal(4096)]
    ctx = noise.CreateDefaultContext()
    for n, t in ((0, 0.0), (3, 3.4e-3), (4, 3.6e-3), (5000, 5.0)):
        ctx.SetTime(t)
        assert noise.GetOutputPort("noise").Eval(ctx)[0] == pytest.approx(2e-6 * draws[n],
                                                                          rel=1e-12)
    with pytest.raises(ValueError, match="sigma_m"):
        make_encoder_noise(-1.0, period=T, seed=5)
    with pytest.raises(ValueError, match="seed"):
        make_encoder_noise(1.0, period=T, seed=-5)


def test_mrac_outputs_stribeck_gravity_and_initialisation():
    """With a Stribeck peak in the model the force adds sgn (fs - fc) exp(-(z'/vs)^2)
    (compensated, not adapted); gravity enters v1; the estimate outputs; initialize_mrac
    sets z[n-1] so that z' = (z - z0) / T."""
    fr = FrictionModel(stribeck=(150.0, 0.01))
    sys = make_mrac(lam=10.0, gamma=(30.0, 5.0, 50.0), initial_mass_kg=18.0,
                    model_friction=fr, period=T, gravity=9.5)
    assert sys.get_name() == "mrac"
    np.testing.assert_array_equal(sys.learning_rates, [30.0, 5.0, 50.0])
    ctx = sys.CreateDefaultContext()
    initialize_mrac(sys, ctx, 0.44)
    z, z_ref = 0.44 + 5e-6, 0.44                       # z' = 5 mm/s, e = 5 um
    for name, val in (("z", z), ("z_ref", z_ref), ("zd_ref", 0.0), ("zdd_ref", 0.0)):
        sys.GetInputPort(name).FixValue(ctx, [val])
    zd, e = 5e-3, 5e-6
    v1 = 9.5 - 2 * 10.0 * zd - 100.0 * e
    sgn = 1.0                                          # 5 mm/s beyond 1 mm/s
    u = 18.0 * v1 + 100.0 * sgn + 1200.0 * zd + sgn * 50.0 * math.exp(-0.25)
    assert sys.GetOutputPort("force").Eval(ctx)[0] == pytest.approx(u, rel=1e-12)
    assert sys.GetOutputPort("mass_estimate").Eval(ctx)[0] == 18.0
    np.testing.assert_array_equal(sys.GetOutputPort("estimates").Eval(ctx), [18, 100, 1200])
    with pytest.raises(ValueError, match="gamma"):
        make_mrac(lam=10.0, gamma=True, initial_mass_kg=18.0, model_friction=fr, period=T)
    with pytest.raises(ValueError, match=r"^model_friction must be a FrictionModel"):
        make_mrac(lam=10.0, gamma=1.0, initial_mass_kg=18.0, model_friction=None, period=T)


def test_pd_without_lowpass_by_hand():
    """No lowpass: u = m g + kp (z_ref - z) + kd (zd_ref - z'), z' = (z - z[n-1]) / T, at
    once; the model mass and gravity given."""
    g = VerticalPdGains(gain=2.0, zero_hz=50.0, lowpass_hz=None)
    assert g.kp == pytest.approx(2.0 / VERTICAL_M_PER_COUNT)
    pd = make_vertical_pd(g, period=T, model_mass_kg=21.0, gravity=9.8)
    assert pd.get_name() == "pd"
    ctx = pd.CreateDefaultContext()
    initialize_vertical_pd(pd, ctx, 0.44)
    dz = 2 * VERTICAL_M_PER_COUNT
    for name, val in (("z", 0.44 + dz), ("z_ref", 0.44 + 5 * VERTICAL_M_PER_COUNT),
                      ("zd_ref", 1e-3), ("zdd_ref", 7.0)):
        pd.GetInputPort(name).FixValue(ctx, [val])
    u = 21.0 * 9.8 + g.kp * 3 * VERTICAL_M_PER_COUNT + g.kd * (1e-3 - dz / T)
    # abs 1e-6 N: kd / T = 1.2e7 N/m multiplies the round-off of z ~ 0.44 m (6e-17 m)
    assert pd.GetOutputPort("force").Eval(ctx)[0] == pytest.approx(u, abs=1e-6)
    for kwargs, name in ((dict(zero_hz=0.0), "zero_hz"), (dict(lowpass_hz=0.0), "lowpass_hz"),
                         (dict(lowpass_damping=0.0), "lowpass_damping"),
                         (dict(ki_counts=-1.0), "ki_counts")):
        with pytest.raises(ValueError, match=f"^VerticalPdGains.{name}"):
            VerticalPdGains(**kwargs)
    with pytest.raises(ValueError, match=r"^gains must be VerticalPdGains, got dict"):
        make_vertical_pd({}, period=T, model_mass_kg=20.5)


def _pd_with_a_two_count_error(reference, *, horizon_s: float):
    """The vertical PD (gain 1, zero 60 Hz, no lowpass, ki 0.01 N/count, model 20 kg at
    g = 10, so 200 N feedforward) with its inputs fixed at rest 2 encoder counts below the
    reference. Returns (gains, pd, context, error [m])."""
    g = VerticalPdGains(gain=1.0, zero_hz=60.0, lowpass_hz=None, ki_counts=0.01)
    pd = make_vertical_pd(g, period=T, model_mass_kg=20.0, gravity=10.0, reference=reference,
                          horizon_s=horizon_s)
    ctx = pd.CreateDefaultContext()
    initialize_vertical_pd(pd, ctx, 0.44)
    e = 2 * VERTICAL_M_PER_COUNT
    for name, val in (("z", 0.44), ("z_ref", 0.44 + e), ("zd_ref", 0.0), ("zdd_ref", 0.0)):
        pd.GetInputPort(name).FixValue(ctx, [val])
    return g, pd, ctx, e


def test_pd_static_integrator_counts_only_while_the_reference_rests():
    """u_I[n] = ki_counts / (0.444 um) * T * sum_k e[k] (the LinearSystem y = ki (x + T g))
    while the commanded velocity is zero; frozen while the reference moves (Table 6.1
    rule). A constant 2-count error, no lowpass: after n + 1 samples at rest the integral
    part is ki_counts * 2 (n + 1) [N]."""
    g, pd, ctx, e = _pd_with_a_two_count_error(_Ramp(0.01, 0.0105), horizon_s=0.05)
    base = 200.0 + g.kp * e
    for n in range(15):
        ctx.SetTime(n * T)
        integral = 0.01 * 2 * (min(n, 10) + 1)     # enabled for t <= 10 ms, then frozen
        assert pd.GetOutputPort("force").Eval(ctx)[0] == pytest.approx(base + integral,
                                                                       abs=1e-9), n
        pd.ExecuteForcedEvents(ctx, publish=False)


def test_payload_model_with_its_own_base_mass(nominal):
    """mp = m_hat - m_base with m_base given: bps = a0 + mp da; default name."""
    sys = make_payload_model(nominal, distance_m=0.2, base_vertical_mass_kg=30.0)
    assert sys.get_name() == "payload_model"
    ctx = sys.CreateDefaultContext()
    sys.GetInputPort("mass_estimate").FixValue(ctx, [30.5])
    R1, R2 = nominal.R1, nominal.R2
    da = np.array([R1 * R1, R1 * R2, 0.2 * R1, 0.2 * R2, R2 * R2, 0.04])
    np.testing.assert_allclose(sys.GetOutputPort("bps").Eval(ctx), nominal.bps() + 0.5 * da,
                               rtol=1e-12)
    with pytest.raises(ValueError, match=r"^base must be ScaraParameters, got NoneType"):
        payload_bps_matrices(None, 0.2)
    with pytest.raises(ValueError, match="base_vertical_mass_kg"):
        make_payload_model(ScaraParameters.nominal(), distance_m=0.2, base_vertical_mass_kg=0)


def test_pd_parts_are_named_and_gains_stored_as_floats():
    """The PD's parts carry the names initialize_vertical_pd and users look up; the gains
    are stored as floats (an int gain stays exact: kp = gain / 0.444 um)."""
    g = VerticalPdGains(gain=2, zero_hz=50, lowpass_hz=300, lowpass_damping=1, ki_counts=1)
    for name in ("gain", "zero_hz", "lowpass_hz", "lowpass_damping", "ki_counts"):
        assert isinstance(getattr(g, name), float), name
    assert (g.gain, g.zero_hz, g.lowpass_hz, g.lowpass_damping, g.ki_counts) == \
        (2.0, 50.0, 300.0, 1.0, 1.0)
    assert VerticalPdGains(lowpass_hz=None).lowpass_hz is None
    pd = make_vertical_pd(g, period=T, model_mass_kg=20.5, reference=_Ramp(0.01, 0.1),
                          horizon_s=0.2)
    assert {s.get_name() for s in pd.GetSystems()} == {
        "inputs", "backward_difference", "pd_inputs", "pd_law", "integrator_gate",
        "gate_inputs", "static_integrator", "pd_plus_integral", "lowpass",
        "gravity_compensation", "command"}
    assert [pd.get_input_port(i).get_name() for i in range(4)] == [
        "z", "z_ref", "zd_ref", "zdd_ref"]
    assert pd.get_output_port(0).get_name() == "force"


def test_pd_static_integrator_with_a_reference_at_rest_over_the_horizon():
    """A reference that never moves within the tabulated horizon (one break of the enable
    table): the integrator counts at every sample, u_I = ki_counts * 2 (n + 1) [N]."""
    g, pd, ctx, e = _pd_with_a_two_count_error(_Ramp(0.01, 1.0), horizon_s=0.01)
    for n in range(20):                                  # also beyond the 10 ms horizon
        ctx.SetTime(n * T)
        assert pd.GetOutputPort("force").Eval(ctx)[0] == pytest.approx(
            200.0 + g.kp * e + 0.02 * (n + 1), abs=1e-9), n
        pd.ExecuteForcedEvents(ctx, publish=False)


def test_every_block_names_its_bad_value_first():
    """Each constructor's ValueError starts with the argument's own name."""
    fr = FrictionModel()
    mrac = dict(lam=10.0, gamma=1.0, initial_mass_kg=18.0, model_friction=fr, period=T)
    cases = [
        (lambda: make_vertical_pd(VerticalPdGains(), period=T, model_mass_kg=0.0),
         r"^model_mass_kg must be positive"),
        (lambda: make_vertical_pd(VerticalPdGains(), period=T, model_mass_kg=20.5,
                                  gravity=-9.81), r"^gravity must be positive"),
        (lambda: make_vertical_pd(VerticalPdGains(ki_counts=0.01), period=T,
                                  model_mass_kg=20.5),
         r"^the static integrator \(ki_counts > 0\) needs the reference"),
        (lambda: make_mrac(**(mrac | {"lam": 0.0})),
         r"^lam \(MRAC control parameter lambda\) must be positive"),
        (lambda: make_mrac(**(mrac | {"initial_mass_kg": -1.0})),
         r"^initial_mass_kg must be positive"),
        (lambda: make_mrac(**mrac, gravity=0.0), r"^gravity must be positive"),
        (lambda: make_mrac(**(mrac | {"model_friction": {}})),
         r"^model_friction must be a FrictionModel, got dict"),
        (lambda: make_mrac(**(mrac | {"gamma": (1.0, -1.0, 0.0)})),
         r"^gamma \(learning rate\) must be one non-negative number \(mass only\) or three"),
        (lambda: make_reference_source(_Ramp(0.1, 0.0), start_m="top"),
         r"^start_m must be a number"),
        (lambda: make_encoder_noise(-1.0, period=T, seed=1), r"^sigma_m must be non-negative"),
        (lambda: make_encoder_noise(1.0, period=T, seed=-1), r"^seed must be non-negative"),
        (lambda: make_payload_model(ScaraParameters.nominal(), distance_m=0.2,
                                    base_vertical_mass_kg=-1.0),
         r"^base_vertical_mass_kg must be positive"),
    ]
    for build, message in cases:
        with pytest.raises(ValueError, match=message):
            build()
    assert check_number("x", -2.0) == -2.0                      # no sign rule by default


# ------------------------------------------------------------- survivors of the 2026-12 run
class _Profile:
    """A reference given by its commanded velocity per sample: ``speed(t)`` [m/s]; z is its
    running integral (unused by the gate), zdd = 0. ``column``: outputs shaped (N, 1), as
    a one-joint slice of a trajectory would be. Counts its ``evaluate`` calls."""

    def __init__(self, speed, column: bool = False) -> None:
        self.speed, self.column, self.calls = speed, column, 0

    def evaluate(self, t):
        self.calls += 1
        t = np.asarray(t, dtype=float)
        zd = np.vectorize(self.speed, otypes=[float])(t)
        out = (np.cumsum(zd) * T if t.ndim else zd * 0.0, zd, np.zeros_like(zd))
        return tuple(x.reshape(-1, 1) for x in out) if self.column else out


def _integral_parts(reference, n_samples, horizon_s=0.02):
    """The integral part [N] of the PD's force at samples 0..n-1: a constant 2-count error,
    no lowpass, so u - m g - kp e is ki_counts * 2 * (number of enabled samples so far)."""
    g = VerticalPdGains(gain=1.0, zero_hz=60.0, lowpass_hz=None, ki_counts=0.01)
    pd = make_vertical_pd(g, period=T, model_mass_kg=20.0, gravity=10.0,
                          reference=reference, horizon_s=horizon_s)
    ctx = pd.CreateDefaultContext()
    initialize_vertical_pd(pd, ctx, 0.44)
    e = 2 * VERTICAL_M_PER_COUNT
    for name, val in (("z", 0.44), ("z_ref", 0.44 + e), ("zd_ref", 0.0), ("zdd_ref", 0.0)):
        pd.GetInputPort(name).FixValue(ctx, [val])
    out = []
    for n in range(n_samples):
        ctx.SetTime(n * T)
        out.append(pd.GetOutputPort("force").Eval(ctx)[0] - 200.0 - g.kp * e)
        pd.ExecuteForcedEvents(ctx, publish=False)
    return np.array(out)


def _counted(enabled):
    """ki_counts * 2 [N] per enabled sample, cumulated (the Table 6.1 integrator by hand)."""
    return 0.02 * np.cumsum(enabled)


@pytest.mark.parametrize("column", [False, True])
def test_pd_integrator_resumes_after_a_move(column):
    """Rest (0..3 ms), a move at 10 mm/s (4..6 ms), rest again (7 ms on): the integrator
    counts, freezes, and counts again from the first sample at rest (Table 6.1 rule); a
    reference with (N, 1)-shaped outputs gives the same."""
    ref = _Profile(lambda t: 0.01 if 3.5e-3 < t < 6.5e-3 else 0.0, column=column)
    enabled = np.array([1, 1, 1, 1, 0, 0, 0, 1, 1, 1, 1, 1])
    np.testing.assert_allclose(_integral_parts(ref, 12), _counted(enabled), atol=1e-9)


def test_pd_integrator_table_ends_at_the_horizon():
    """The enable table covers 0..horizon (both ends): a move starting at 9 ms with a 10 ms
    horizon is seen, and its last (moving) entry is held beyond the horizon."""
    ref = _Profile(lambda t: 0.01 if t > 8.5e-3 else 0.0)
    enabled = np.array([1] * 9 + [0] * 6)
    np.testing.assert_allclose(_integral_parts(ref, 15, horizon_s=0.01), _counted(enabled),
                               atol=1e-9)


def test_pd_integrator_default_horizon_is_60_s():
    """Default horizon_s = 60 s: the table ends at 60 s and holds its last entry (at rest),
    so a move starting at 60.5 s is not seen: at 60.6 s the integrator still counts. The
    integrator state is 0, so its part is ki T e = ki_counts * 2 [N] for one sample."""
    g = VerticalPdGains(gain=1.0, zero_hz=60.0, lowpass_hz=None, ki_counts=0.01)
    pd = make_vertical_pd(g, period=T, model_mass_kg=20.0, gravity=10.0,
                          reference=_Profile(lambda t: 0.01 if t > 60.5 else 0.0))
    ctx = pd.CreateDefaultContext()
    initialize_vertical_pd(pd, ctx, 0.44)
    e = 2 * VERTICAL_M_PER_COUNT
    for name, val in (("z", 0.44), ("z_ref", 0.44 + e), ("zd_ref", 0.0), ("zdd_ref", 0.0)):
        pd.GetInputPort(name).FixValue(ctx, [val])
    for t, part in ((59.9, 0.02), (60.6, 0.02)):
        ctx.SetTime(t)
        assert pd.GetOutputPort("force").Eval(ctx)[0] - 200.0 - g.kp * e == \
            pytest.approx(part, abs=1e-9), t


def test_pd_integrator_rest_tolerance_is_relative_to_the_peak_speed():
    """"Commanded velocity zero" allows round-off: |zd| <= 1e-12 max(peak |zd|, 1 m/s).
    A residue of 1.5e-12 m/s before a 0.5 m/s move is motion (beyond 1e-12 m/s); the same
    residue before a 2 m/s move is rest (below 2e-12 m/s)."""
    for peak, residue_enabled in ((0.5, 0), (2.0, 1)):
        ref = _Profile(lambda t, p=peak: p if 3.5e-3 < t < 5.5e-3 else
                       (1.5e-12 if t < 3.5e-3 else 0.0))
        enabled = np.array([residue_enabled] * 4 + [0, 0] + [1] * 4)
        np.testing.assert_allclose(_integral_parts(ref, 10), _counted(enabled), atol=1e-9,
                                   err_msg=str(peak))


def test_pd_integrates_the_position_error_only_and_differences_z_only():
    """The integrator sees z_ref - z only and the backward difference remembers z only:
    with zd_ref = 1 mm/s and zdd_ref = 7 m/s^2 on the ports (the gate enabled by the
    reference object at rest) and z constant, u[0] = m g + kp e + kd zd_ref + ki T e and
    after one sample (z' = 0 again) u[1] = u[0] + ki T e."""
    g = VerticalPdGains(gain=1.0, zero_hz=60.0, lowpass_hz=None, ki_counts=0.01)
    pd = make_vertical_pd(g, period=T, model_mass_kg=20.0, gravity=10.0,
                          reference=_Profile(lambda t: 0.0), horizon_s=0.01)
    assert pd.GetSubsystemByName("integrator_gate").time_period() == T
    ctx = pd.CreateDefaultContext()
    initialize_vertical_pd(pd, ctx, 0.44)
    e = 2 * VERTICAL_M_PER_COUNT
    for name, val in (("z", 0.44), ("z_ref", 0.44 + e), ("zd_ref", 1e-3), ("zdd_ref", 7.0)):
        pd.GetInputPort(name).FixValue(ctx, [val])
    u0 = 200.0 + g.kp * e + g.kd * 1e-3 + 0.01 * 2
    assert pd.GetOutputPort("force").Eval(ctx)[0] == pytest.approx(u0, abs=1e-9)
    pd.ExecuteForcedEvents(ctx, publish=False)
    ctx.SetTime(T)
    assert pd.GetOutputPort("force").Eval(ctx)[0] == pytest.approx(u0 + 0.02, abs=1e-9)


def test_friction_force_band_edges_and_defaults():
    """The stick / slip decision of friction_force at its edges, values by hand."""
    m = FrictionModel()
    kw = dict(mass_kg=20.5, stick_time_s=2e-3)
    # 20 mm/s is beyond the stick band fs tau / m = 9.8 mm/s: slip even though the drive
    # -205 N would make f + m v / tau = 0: the sliding law 100 + 1200 v opposes the motion
    assert friction_force(m, 0.02, -205.0, **kw) == pytest.approx(100.0 + 1200 * 0.02)
    # exactly at the static limit |f + m v / tau| = fs the axis still sticks (dyadic
    # numbers: m v / tau = 16 * 2^-10 / 2^-9 = 8 N exactly, 92 + 8 = 100 = fs)
    assert friction_force(m, 2.0 ** -10, 92.0, mass_kg=16.0, stick_time_s=2.0 ** -9) == 100.0
    # default direction_tolerance 1 um/s: at 5 um/s the axis is moving up against a -300 N
    # drive, so friction opposes the motion (+fc), not the drive
    assert friction_force(m, 5e-6, -300.0, **kw) == pytest.approx(100.0 + 1200 * 5e-6)
    # |v| equal to the tolerance counts as rest: the sign of the stopping force decides
    tol = 2.0 ** -20
    assert friction_force(m, tol, -300.0, direction_tolerance=tol, **kw) == \
        pytest.approx(-100.0 + 1200 * tol)
    # without stiction: the regularised sign saturates at -1 below -eps
    assert friction_force(m, -0.05, 0.0, stiction=False, **kw) == \
        pytest.approx(-(100.0 + 1200 * 0.05))


def test_friction_system_defaults_and_unconnected_drive():
    """make_friction's defaults: tau = 2 ms (a 5 mm/s axis is stopped by m v / tau =
    51.25 N), direction tolerance 1 um/s; without stiction f_drive may stay unconnected."""
    fr = make_friction(FrictionModel(), mass_kg=20.5)
    ctx = fr.CreateDefaultContext()
    for v, f, force in ((5e-3, 0.0, -20.5 * 5e-3 / 2e-3), (5e-6, -300.0, -(100 + 1200 * 5e-6))):
        fr.GetInputPort("v").FixValue(ctx, [v])
        fr.GetInputPort("f_drive").FixValue(ctx, [f])
        assert fr.GetOutputPort("force").Eval(ctx)[0] == pytest.approx(force, rel=1e-12), v
    free = make_friction(FrictionModel(), mass_kg=20.5, stiction=False)
    ctx = free.CreateDefaultContext()
    free.GetInputPort("v").FixValue(ctx, [5e-4])                 # f_drive not connected
    assert free.GetOutputPort("force").Eval(ctx)[0] == pytest.approx(-(50.0 + 0.6))


@pytest.mark.parametrize("model", [FrictionModel(), FrictionModel(stribeck=(150.0, 0.01))])
def test_friction_law_is_double_precision_for_float32_input(model):
    """A float32 array of velocities gives float64 results equal to eq. 7.2 (plus
    Stribeck) evaluated by hand in double precision on the same values."""
    v32 = np.array([-0.05, -3e-4, 0.0, 7e-4, 0.0123, 0.3], dtype=np.float32)
    v = v32.astype(float)
    sgn = np.clip(v / 1e-3, -1.0, 1.0)
    mag = np.full_like(v, 100.0) if model.stribeck is None else \
        100.0 + 50.0 * np.exp(-(v / 0.01) ** 2)
    for got, want in ((model.regularized_sign(v32), sgn), (model.magnitude(v32), mag),
                      (model.force(v32), sgn * mag + 1200.0 * v)):
        assert got.dtype == np.float64
        np.testing.assert_allclose(got, want, rtol=1e-13, atol=1e-13)


def test_constructors_store_validated_floats_and_name_the_gain():
    fm = FrictionModel(fv=1200, velocity_tolerance=np.float32(2.0 ** -10))
    assert type(fm.fv) is float and fm.fv == 1200.0
    assert type(fm.velocity_tolerance) is float and fm.velocity_tolerance == 2.0 ** -10
    with pytest.raises(ValueError, match=r"^VerticalPdGains.gain must be positive, got 0"):
        VerticalPdGains(gain=0)
    with pytest.raises(ValueError, match=r"^base must be ScaraParameters, got dict$"):
        payload_bps_matrices({}, 0.2)
    with pytest.raises(ValueError, match=r"^distance_m \(payload distance from the wrist "
                                         r"axis\) must be a number, got 'far'"):
        payload_bps_matrices(ScaraParameters.nominal(), "far")


def test_payload_model_is_one_stateless_affine_block(nominal):
    """One AffineSystem g1_g3 without state; with the default base mass (20.5 kg) an
    estimate of 22 kg is a 1.5 kg payload: bps of base.with_payload(1.5, 0.2) (eqs.
    G.1-G.3 by the parameters' own route)."""
    sys = make_payload_model(nominal, distance_m=0.2)
    (block,) = sys.GetSystems()
    assert block.get_name() == "g1_g3" and isinstance(block, AffineSystem)
    ctx = sys.CreateDefaultContext()
    assert ctx.num_total_states() == 0
    sys.GetInputPort("mass_estimate").FixValue(ctx, [22.0])
    np.testing.assert_allclose(sys.GetOutputPort("bps").Eval(ctx),
                               nominal.with_payload(1.5, 0.2).bps(), rtol=1e-12)


def _mrac(**kw):
    args = dict(lam=10.0, gamma=(30.0, 5.0, 50.0), initial_mass_kg=18.0,
                model_friction=FrictionModel(), period=T) | kw
    return make_mrac(**args)


def _fix(sys, ctx, z, z_ref=0.0, zd_ref=0.0, zdd_ref=0.0):
    for name, val in (("z", z), ("z_ref", z_ref), ("zd_ref", zd_ref), ("zdd_ref", zdd_ref)):
        sys.GetInputPort(name).FixValue(ctx, [val])


def test_mrac_ports_feedthrough_and_default_state():
    """Scalar force, mass_estimate and s, three estimates; the estimates are state only
    (no direct feedthrough: a loop mass_estimate -> payload model -> decoupler -> plant ->
    z is not algebraic), the force reads all four inputs; by default z[n-1] = 0, so an axis
    resting at z = 0 with zero references gets u = m^ g."""
    sys = _mrac()
    sizes = {sys.get_output_port(i).get_name(): sys.get_output_port(i).size()
             for i in range(sys.num_output_ports())}
    assert sizes == {"force": 1, "mass_estimate": 1, "estimates": 3, "s": 1}
    for i in range(4):
        assert sys.HasDirectFeedthrough(i, sys.GetOutputPort("force").get_index())
        for out in ("mass_estimate", "estimates"):
            assert not sys.HasDirectFeedthrough(i, sys.GetOutputPort(out).get_index()), out
    ctx = sys.CreateDefaultContext()
    _fix(sys, ctx, 0.0)
    assert sys.GetOutputPort("force").Eval(ctx)[0] == pytest.approx(18.0 * 9.81, rel=1e-12)


def test_mrac_inside_the_sign_band_and_moving_down():
    """z' = 0.25 mm/s (inside the 1 mm/s band: sgn = 0.25), e = 0.25 um: eq. 7.3 and one
    step of eq. 7.8 by hand; z' = -5 mm/s: sgn = -1."""
    sys = _mrac()
    ctx = sys.CreateDefaultContext()
    initialize_mrac(sys, ctx, 0.0)
    zd, e = 2.5e-4, 2.5e-7
    _fix(sys, ctx, e)
    v = [9.81 - 2 * 10.0 * zd - 100.0 * e, 0.25, zd]
    u = 18.0 * v[0] + 100.0 * 0.25 + 1200.0 * zd
    assert sys.GetOutputPort("force").Eval(ctx)[0] == pytest.approx(u, rel=1e-9)
    s = zd + 10.0 * e
    sys.ExecuteForcedEvents(ctx, publish=False)
    np.testing.assert_allclose(sys.GetOutputPort("estimates").Eval(ctx),
                               [18.0 - T * s * 30.0 * v[0], 100.0 - T * s * 5.0 * 0.25,
                                1200.0 - T * s * 50.0 * zd], rtol=1e-12)
    ctx = sys.CreateDefaultContext()
    initialize_mrac(sys, ctx, 0.0)
    _fix(sys, ctx, -5e-6)                                   # z' = -5 mm/s, e = -5 um
    v1 = 9.81 + 2 * 10.0 * 5e-3 + 100.0 * 5e-6
    assert sys.GetOutputPort("force").Eval(ctx)[0] == pytest.approx(
        18.0 * v1 - 100.0 - 1200.0 * 5e-3, rel=1e-9)


def test_mrac_adapts_at_every_sample_from_t0():
    """Periodic update at t = nT from t = 0: simulated to 2.5 ms (updates at 0, 1, 2 ms)
    with z = 0 at rest and z_ref = 10 um: s = lam e, v = [g - lam^2 e, 0, 0] constant, so
    m^ = 18 - 3 T gamma_m s v1 and fc^, fv^ unchanged (their regressors are zero)."""
    sys = _mrac()
    sim = Simulator(sys)
    ctx = sim.get_mutable_context()
    initialize_mrac(sys, ctx, 0.0)
    _fix(sys, ctx, 0.0, z_ref=1e-5)
    sim.AdvanceTo(2.5e-3)
    s, v1 = 10.0 * -1e-5, 9.81 + 100.0 * 1e-5
    np.testing.assert_allclose(sys.GetOutputPort("estimates").Eval(ctx),
                               [18.0 - 3 * T * 30.0 * s * v1, 100.0, 1200.0], rtol=1e-12)


def test_reference_and_noise_ports_are_scalar_and_evaluated_once_per_time():
    """Each output is one value; the three reference outputs at one time cost one
    evaluate() of the reference (a CartesianMove-like reference is expensive)."""
    ref = _Profile(lambda t: 0.01)
    src = make_reference_source(ref, start_m=0.44)
    assert ref.calls == 1                    # the construction's check of the sizes
    ref.calls = 0
    assert [src.get_output_port(i).size() for i in range(3)] == [1, 1, 1]
    assert make_encoder_noise(1e-6, period=T, seed=1).get_output_port(0).size() == 1
    ctx = src.CreateDefaultContext()
    for t in (0.1, 0.2):
        ctx.SetTime(t)
        for name in ("z_ref", "zd_ref", "zdd_ref", "z_ref"):
            src.GetOutputPort(name).Eval(ctx)
    assert ref.calls == 2
