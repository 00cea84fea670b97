"""fit_spectra's refusal names exactly the base parameters its measurements leave open.

Independent answer (linear algebra, not the module's SVD): with a3 = (R1/R2) a4 imposed,
a = T b, and a_i = T_i b is determined by the design X T exactly when appending the row T_i
to X T leaves its rank unchanged. The rows are eq. 2.6 written out by hand (``_row``), with
cos(pi/2) = 0 exactly where numpy gives 6e-17.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from scara_drake.identification.spectra import BPS_NAMES, fit_spectra
from tests.test_identification_spectra_late_mutants import P, _measurements, _row

PI = math.pi
ANGLES = (0.0, PI / 2, PI, 1.0, -PI / 2)
POOL = ([("wrist", (0.0, 0.0, 0.0))] + [("elbow", (0.0, 0.0, a)) for a in ANGLES]
        + [("shoulder", (0.0, b, c)) for b in ANGLES for c in ANGLES])


def _T(ratio):
    T = np.zeros((6, 5))
    T[[0, 1, 3, 4, 5], [0, 1, 2, 3, 4]] = 1.0
    T[2, 2] = ratio
    return T


def _exact_rows(configs):
    return np.round(np.stack([_row(j, q) for j, q in configs.values()]), 12)


def _open_by_rank(configs, ratio):
    XT = _exact_rows(configs) @ _T(ratio)
    r = np.linalg.matrix_rank(XT)
    return [BPS_NAMES[i] for i in range(6)
            if np.linalg.matrix_rank(np.vstack([XT, _T(ratio)[i]])) > r]


def _refusal(configs, ratio, noise=()):
    with pytest.raises(ValueError) as err:
        fit_spectra(_measurements(configs, noise=noise), r1_over_r2=ratio)
    msg = str(err.value)
    names = msg.split("do not determine ")[1].split(" even with")[0].split(", ")
    dirs = []
    for combo in msg.split("undetermined: ")[1].split("). The")[0].split("; "):
        parts = combo.split()
        v = np.zeros(6)
        for c, name in zip(parts[::2], parts[1::2], strict=True):
            v[BPS_NAMES.index(name)] = float(c)
        dirs.append(v)
    return names, dirs


def _designs(seed, count):
    rng = np.random.default_rng(seed)
    out = []
    while len(out) < count:
        idx = rng.choice(len(POOL), int(rng.integers(1, 6)), replace=False)
        configs = {f"J{i}": POOL[i] for i in idx}
        ratio = (1.0, 0.8)[len(out) % 2]
        if np.linalg.matrix_rank(_exact_rows(configs) @ _T(ratio)) < 5:
            out.append((configs, ratio))
    return out


@pytest.mark.parametrize("seed", [0, 1])
def test_the_refusal_names_the_parameters_the_design_leaves_open(seed):
    # 40 refused designs a seed, R1 = R2 and R1 = 0.8 R2 alternately; before the names came
    # from the null space's pattern, 0.2 of a parameter's weight decided (117 of 391 such
    # designs named other parameters: a3 left out, or a1 / a3 named though a3 = a4 closes
    # their gap)
    for configs, ratio in _designs(seed, 40):
        names, dirs = _refusal(configs, ratio)
        assert names == _open_by_rank(configs, ratio), configs
        X = _exact_rows(configs)
        for v in dirs:
            # each printed direction is a null direction of eq. 2.6 that keeps the
            # constraint, in the named parameters only (printed to 3 digits)
            assert np.max(np.abs(v)) == pytest.approx(1.0, abs=1e-3)
            assert v[2] == pytest.approx(ratio * v[3], abs=2e-3)
            assert np.max(np.abs(X @ v)) < 1e-2 * np.max(np.abs(X)), (configs, v)
            assert set(np.asarray(BPS_NAMES)[np.abs(v) > 0]) <= set(names)


def test_unequal_weights_name_a_small_share_of_a_null_direction():
    # the wrist, the elbow at q3 = pi, the shoulder at (0, 0, 0), (0, 0, pi), (0, 1, 0.5):
    # with a3 = a4 one direction stays open, mostly a1 and a5, with a3 = a4 in it too
    configs = {"W": ("wrist", (0.0, 0.0, 0.0)), "E": ("elbow", (0.0, 0.0, PI)),
               "S1": ("shoulder", (0.0, 0.0, 0.0)), "S2": ("shoulder", (0.0, 0.0, PI)),
               "S3": ("shoulder", (0.0, 1.0, 0.5))}
    expected = _open_by_rank(configs, 1.0)
    assert "a3" in expected and "a4" in expected
    names, dirs = _refusal(configs, 1.0, noise=(0.002, 0.03, 0.004, 0.015, 0.008))
    assert names == expected
    (v,) = dirs
    assert v[2] == pytest.approx(v[3], abs=2e-3) and v[2] != 0


def test_a_rounding_column_is_not_a_measured_dependence():
    # eq. 2.6 at q3 = pi/2 has cos q3 = 6e-17: scaled up to a unit column it counted as a
    # sixth direction, so this design was fitted without a3 = a4 and gave a3 wrong by 100 %
    # (a standard error 1.4e8 times a3); its exact rank is 5, and with the constraint the
    # noise-free spectra give the true a1..a6
    configs = {"E1": ("elbow", (0.0, 0.0, PI)), "S1": ("shoulder", (0.0, -PI / 2, PI)),
               "E2": ("elbow", (0.0, 0.0, PI / 2)), "S2": ("shoulder", (0.0, PI / 2, PI)),
               "W": ("wrist", (0.0, 0.0, 0.0)), "S3": ("shoulder", (0.0, 0.0, PI / 2))}
    assert np.linalg.matrix_rank(_exact_rows(configs)) == 5
    fit = fit_spectra(_measurements(configs))
    assert fit.rank == 5 and fit.constraint is not None
    np.testing.assert_allclose(fit.bps, P.bps(), rtol=1e-6)
    assert np.all(np.isfinite(fit.std)) and np.all(fit.std < 1e-6 * P.bps())


def test_a_repeated_measurement_adds_no_direction():
    # the same configurations measured twice (and the elbow at q3 = -pi/2 beside +pi/2,
    # the same row of eq. 2.6): the design's rank is that of the distinct rows, so the
    # refusal names what the distinct rows leave open
    for configs in ({"E1": ("elbow", (0.0, 0.0, PI / 2)), "E2": ("elbow", (0.0, 0.0, -PI / 2))},
                    {"W1": ("wrist", (0.0, 0.0, 0.0)), "W2": ("wrist", (0.0, 0.0, 0.0)),
                     "E1": ("elbow", (0.0, 0.0, 0.0)), "E2": ("elbow", (0.0, 0.0, 0.0))}):
        names, dirs = _refusal(configs, 1.0)
        assert names == _open_by_rank(configs, 1.0), configs
        assert len(dirs) == 3
