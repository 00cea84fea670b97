"""Audit 11: the white-noise FRF identification (analysis.spectral, ch. 6.1) and the
closed-loop identification (identification.closed_loop, section 4.1) against references of
our own -- Drake's CalcMassMatrix of the plant and the decoupler's model, the decoupled plant
``M^-1 M_hat / s^2`` behind the exact ZOH ``T^2 (z + 1) / (2 (z - 1)^2)`` -- at a
configuration other than the defaults, model != plant and R1 != R2; and their refusal of bad
input by name.

Accuracy bound: the simulation is noise free, so the coherence of the diagonal entries is 1
to 1e-4 above 5 Hz and the H1/indirect variance ``(1 - coh^2) / (2 n_avg coh^2)`` gives a
relative standard deviation below 0.3 % (0.03 dB) with 3 averages; leakage of the
(pre-whitened) spectra is of the same order. The tests allow 0.1 dB and 1 degree.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from pydrake.systems.framework import DiagramBuilder

from scara_drake import ScaraParameters
from scara_drake.analysis.decoupling.frf import _add_decoupled_scara
from scara_drake.analysis.spectral import estimate_decoupled_frf_by_simulation
from scara_drake.identification import closed_loop_frf, identify_closed_loop

T = 1e-3
Q = np.array([0.4, 1.1, -0.7])
F = np.array([8.0, 20.0, 60.0, 150.0])


def _params():
    base = ScaraParameters.nominal().replace(R1=0.23, R2=0.19)
    plant = base.perturbed(0.07, [1, -1, 1, -1, 1, 1, -1, 1, -1])
    model = base.perturbed(0.07, [-1, 1, -1, 1, -1, 1, 1, -1, 1])
    return plant, model


def _drake_mass_matrix(p: ScaraParameters, q: np.ndarray) -> np.ndarray:
    builder = DiagramBuilder()
    plant, _, _ = _add_decoupled_scara(builder, p, p)
    ctx = plant.CreateDefaultContext()
    plant.SetPositions(ctx, q)
    return plant.CalcMassMatrix(ctx)


def _reference(f: np.ndarray) -> np.ndarray:
    plant, model = _params()
    c = np.linalg.solve(_drake_mass_matrix(plant, Q), _drake_mass_matrix(model, Q))
    z = np.exp(2j * np.pi * f * T)
    return (T * T * (z + 1) / (2 * (z - 1) ** 2))[:, None, None] * c


def _close(est: np.ndarray, ref: np.ndarray, db: float = 0.1, deg: float = 1.0) -> None:
    r = est / ref
    assert np.max(np.abs(20 * np.log10(np.abs(r)))) < db
    assert np.max(np.abs(np.degrees(np.angle(r)))) < deg


def test_spectral_diagonal_matches_own_zoh_reference_model_error_r1_ne_r2():
    plant, model = _params()
    e = estimate_decoupled_frf_by_simulation(Q, F, plant_params=plant, model_params=model,
                                             duration=2.8, settle=0.2, nperseg=1024, seed=5)
    assert e.n_segments == 4
    ref = _reference(F)
    for j in range(3):
        _close(e.frf[:, j, j], ref[:, j, j])
    assert np.all(e.coherence[:, [0, 1, 2], [0, 1, 2]] > 0.999)
    # the model error is visible: the wrist/elbow coupling is -15 dB of the diagonal
    assert np.abs(ref[0, 2, 1] / ref[0, 1, 1]) > 0.15


def test_spectral_seeded_runs_reproduce_and_seeds_differ():
    kw = dict(duration=0.6, settle=0.05, nperseg=256, input_joint=1)
    a = estimate_decoupled_frf_by_simulation(Q, [20.0], seed=7, **kw)
    b = estimate_decoupled_frf_by_simulation(Q, [20.0], seed=7, **kw)
    c = estimate_decoupled_frf_by_simulation(Q, [20.0], seed=8, **kw)
    np.testing.assert_array_equal(a.frf[:, :, 1], b.frf[:, :, 1])
    assert a.max_deviation_rad == b.max_deviation_rad != c.max_deviation_rad


@pytest.mark.parametrize("input_joint", [None, 1])
@pytest.mark.parametrize("duration", [0.256, 0.2565])
def test_spectral_refuses_a_record_shorter_than_a_segment_with_settle_zero(duration,
                                                                         input_joint):
    # with settle = 0 the second difference still drops 2 samples: 255 < nperseg = 256,
    # which scipy silently shrank to 255 (bin_hz then no longer 1 / (nperseg T))
    with pytest.raises(ValueError, match=r"nperseg = 256"):
        estimate_decoupled_frf_by_simulation(Q, [20.0], duration=duration, settle=0.0,
                                             nperseg=256, input_joint=input_joint)


@pytest.mark.parametrize("duration", [0.4, 0.5])
def test_spectral_mimo_refuses_fewer_segments_than_excited_inputs(duration):
    # all three inputs excited: Phi_uv is 3 x 3 of rank <= n_segments, so 1 or 2 segments
    # made numpy raise "Singular matrix" (or gave an ill-conditioned solve) after the run
    with pytest.raises(ValueError, match=r"input_joint=None .*at least 3 Welch segments"):
        estimate_decoupled_frf_by_simulation(Q, [20.0], duration=duration, settle=0.05,
                                             nperseg=256)


@pytest.mark.parametrize("seed", [math.nan, "a", None, math.inf])
def test_spectral_bad_seed_is_refused_by_name(seed):
    with pytest.raises(ValueError, match=r"^seed must be an integer"):
        estimate_decoupled_frf_by_simulation(Q, [20.0], duration=0.6, settle=0.05,
                                             nperseg=256, seed=seed)


@pytest.mark.parametrize("kw", [dict(settle="x"), dict(settle=None),
                                dict(nperseg=math.nan), dict(nperseg=None)])
def test_spectral_bad_settle_or_nperseg_is_refused_by_name(kw):
    name = next(iter(kw))
    with pytest.raises(ValueError, match=rf"^{name} must"):
        estimate_decoupled_frf_by_simulation(Q, [20.0], **{"duration": 0.6, "settle": 0.05,
                                                           "nperseg": 256, **kw})


def test_closed_loop_recovers_the_plant_not_t_at_a_non_default_configuration():
    plant, model = _params()
    f = np.array([8.0, 20.0, 60.0])
    r = identify_closed_loop(Q, joint="elbow", plant_params=plant, model_params=model,
                             duration=2.8, settle=0.2, nperseg=1024, freqs_hz=f, seed=2)
    ref = _reference(f)[:, 1, 1]
    _close(r.plant, ref)
    # the complementary sensitivity 1 - S is another thing entirely
    assert np.all(np.abs(20 * np.log10(np.abs((1 - r.sensitivity) / ref))) > 20)


def _logged(n=3000):
    rng = np.random.default_rng(0)
    v = rng.standard_normal(n)
    return v, v.copy(), np.cumsum(np.cumsum(v)) * 1e-6


@pytest.mark.parametrize("freqs", [[math.nan, 10.0],
                                   [10.0, math.inf]])
def test_closed_loop_frf_refuses_non_finite_freqs(freqs):
    with pytest.raises(ValueError, match=r"^freqs_hz"):
        closed_loop_frf(*_logged(), sample_period=T, nperseg=256, freqs_hz=freqs)


@pytest.mark.parametrize("kw, name", [(dict(kp=math.nan, kd=1.0), "kp"),
                                      (dict(kp=1.0, kd=math.inf), "kd"),
                                      (dict(kp="a"), "kp"),
                                      (dict(kp=0.0, kd=0.0), "kp")])
def test_closed_loop_frf_refuses_a_bad_pd_by_name(kw, name):
    with pytest.raises(ValueError, match=rf"^{name}"):
        closed_loop_frf(*_logged(), sample_period=T, nperseg=256, **kw)


@pytest.mark.parametrize("period", [True, "0.001", None])
def test_closed_loop_frf_refuses_a_period_that_is_no_number(period):
    with pytest.raises(ValueError, match=r"^sample_period must"):
        closed_loop_frf(*_logged(), sample_period=period, nperseg=256)


def test_flexible_joint_loop_peak_matches_own_aliasing_sum_reference():
    # flexible_fit.joint_loop's sampled plant (ZOH + computation delay) against the
    # impulse-invariant aliasing sum (1/T) sum_k G(s_k) e^{-s_k Tc} (1 - e^{-s_k T}) / s_k
    # of 1/s^2 + the two modes (scaled by M_jj(q) / M_jj(extended)), closed with the PD
    from scara_drake import constants
    from scara_drake.analysis.loops import outer_loop_controller, scaled_gains
    from scara_drake.dynamics import mass_matrix
    from scara_drake.gains import REPORT_GAINS
    from scara_drake.identification.flexible_fit import _F, joint_loop

    p, j = ScaraParameters.nominal(), 1
    modes = [(60.0, 0.02, -0.3), (140.0, 0.03, 0.2)]
    scale = mass_matrix(Q, p.bps())[j, j] / mass_matrix(np.full(3, math.pi), p.bps())[j, j]
    tc = constants.COMPUTATION_DELAY_S
    f = _F
    s = 1j * 2 * np.pi * (f[:, None] + np.arange(-500, 501)[None, :] / T)
    g = 1 / s ** 2
    for fm, z, c in modes:
        w = 2 * np.pi * fm
        g = g + c * scale / (s * s + 2 * z * w * s + w * w)
    gd = np.sum(g * np.exp(-s * tc) * (1 - np.exp(-s * T)) / s, axis=1) / T
    gains = scaled_gains("pd", REPORT_GAINS["pd"], j, 1.0)
    cj = outer_loop_controller("pd", gains, T).frf(f)[:, j, j]
    own = float(np.max(-20 * np.log10(np.abs(1 - cj * gd))))
    stable, peak = joint_loop("pd", gains, j, Q, modes, params=p)
    assert stable
    assert peak == pytest.approx(own, abs=0.01)
