"""Tests of scara_drake.analysis.spectral: the simulated (report-style) FRF estimate.

The estimate of a noise-excited NONLINEAR Drake simulation (plant + decoupler + weak PD,
1 kHz servo) must agree with the linearised decoupled FRF of analysis.decoupling.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from scara_drake import ScaraParameters
from scara_drake.analysis import decoupling as dec
from scara_drake.analysis.spectral import estimate_decoupled_frf_by_simulation

EXT = (math.pi,) * 3
F = np.geomspace(1.0, 100.0, 25)


@pytest.fixture(scope="module")
def case():
    nom = ScaraParameters.nominal()
    worst = dec.worst_case_decoupling(0.07, EXT, input_joint=0, executor="serial",
                                      check_interior=False)
    model = nom.perturbed(0.07, worst.signs)
    return nom, model


def _db_err(a, b):
    return np.abs(20 * np.log10(np.abs(a) / np.abs(b)))


def test_mimo_estimate_matches_linearisation_at_7pct_worst_corner(case):
    nom, model = case
    est = estimate_decoupled_frf_by_simulation(
        EXT, F, plant_params=nom, model_params=model, input_joint=None, amplitude=0.05,
        duration=16.0, seed=1)
    assert est.frf.shape == (F.size, 3, 3) and est.n_segments == 5
    assert est.max_deviation_rad < 5e-3                       # small-signal regime
    G = dec.decoupled_frf(EXT, F, plant_params=nom, model_params=model)
    Gz = dec.decoupled_linear_model(EXT, plant_params=nom, model_params=model).c2d(
        est.sample_period).frf(F)
    # entries within 20 dB of their column's diagonal (all of column 0, the diagonal, ...)
    level = 20 * np.log10(np.abs(G[0]) / np.abs(np.diag(G[0]))[None, :])
    resolved = level > -20.0
    assert resolved[:, 0].all() and resolved.sum() >= 6
    err = _db_err(est.frf, G)[:, resolved]
    assert err.max() < 0.5                                    # the brief's criterion
    assert _db_err(est.frf, Gz)[:, resolved].max() < 0.1      # vs the sampled plant
    assert np.nanmin(est.coherence) > 0.9


def test_single_input_estimate_diagonal(case):
    nom, model = case
    est = estimate_decoupled_frf_by_simulation(
        EXT, F, plant_params=nom, model_params=model, input_joint="shoulder",
        duration=10.0, settle=1.5, seed=7)
    assert np.isnan(est.frf[:, :, 1:]).all()
    G = dec.decoupled_frf(EXT, F, plant_params=nom, model_params=model)
    assert _db_err(est.frf[:, 0, 0], G[:, 0, 0]).max() < 0.5
    # off-diagonal entries carry the other joints' PD sensitivity bias (module docstring)
    assert _db_err(est.frf[:, 1:, 0], G[:, 1:, 0]).max() < 1.5


def test_same_seed_same_estimate_and_seed_matters(case):
    nom, _ = case
    kw = dict(plant_params=nom, input_joint=0, duration=3.0, settle=1.0, nperseg=1024)
    a = estimate_decoupled_frf_by_simulation(EXT, [5.0, 20.0], seed=3, **kw)
    b = estimate_decoupled_frf_by_simulation(EXT, [5.0, 20.0], seed=3, **kw)
    c = estimate_decoupled_frf_by_simulation(EXT, [5.0, 20.0], seed=4, **kw)
    np.testing.assert_array_equal(a.frf, b.frf)
    assert not np.array_equal(a.frf[:, :, 0], c.frf[:, :, 0])
    # perfect model: diag(1/s^2) up to the ZOH sampling
    assert _db_err(a.frf[:, 0, 0], (2j * np.pi * np.array([5.0, 20.0])) ** -2).max() < 0.1


@pytest.mark.parametrize(
    ("kwargs", "word"),
    [
        ({"q": (1.0, 2.0)}, "q"),
        ({"freqs_hz": []}, "freqs_hz"),
        ({"freqs_hz": [0.01]}, "freqs_hz"),
        ({"freqs_hz": [600.0]}, "freqs_hz"),
        ({"amplitude": -1.0}, "amplitude"),
        ({"duration": float("nan")}, "duration"),
        ({"settle": 50.0}, "settle"),
        ({"input_joint": 5}, "input_joint"),
        ({"method": "h2"}, "method"),
        ({"seed": 1.5}, "seed"),
        ({"nperseg": 8}, "nperseg"),
        ({"duration": 3.0, "nperseg": 8192}, "nperseg"),
        ({"model_params": "nominal"}, "model_params"),
    ],
)
def test_bad_input(kwargs, word):
    args = {"q": EXT, "freqs_hz": [10.0]}
    args.update(kwargs)
    q, f = args.pop("q"), args.pop("freqs_hz")
    with pytest.raises(ValueError, match=word):
        estimate_decoupled_frf_by_simulation(q, f, **args)
