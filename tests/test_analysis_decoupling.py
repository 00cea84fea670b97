"""Tests of scara_drake.analysis.decoupling: coupled/decoupled FRFs and App. G worst cases.

Report-vs-ours tolerances: our parameters are Table K.4's, the report's tables come from
open-loop simulated identification with encoders; the tests check the robust shape
(diagonal entries within 2 dB of the report's, the 7 % margin within [5, 11] dB of the
report's 8 dB, margins falling with the error, a payload breaking the decoupling).
"""

from __future__ import annotations

import concurrent.futures as cf
import itertools
import math
import threading
import warnings

import numpy as np
import pytest
from reference_dynamics import mass_matrix_ref

from scara_drake import ScaraParameters, dynamics
from scara_drake.analysis import decoupling as dec
from scara_drake.lti.model import freqs_log
from scara_drake.parameters import INERTIAL_FIELDS
from scara_drake.systems.flexible import default_flexible_model

PI = math.pi
EXT = (PI, PI, PI)
F10 = np.array([10.0])


@pytest.fixture(scope="module")
def nom():
    return ScaraParameters.nominal()


def _analytic_dec(q, plant, model, f):
    M = dynamics.mass_matrix(np.asarray(q, float), plant.bps())
    Mh = dynamics.mass_matrix(np.asarray(q, float), model.bps())
    w = 2 * np.pi * np.asarray(f)
    return np.linalg.solve(M, Mh)[None] / (-(w**2))[:, None, None]


# ------------------------------------------------------------------ coupled (App. B)
def test_coupled_frf_is_inverse_mass_matrix(nom):
    f = freqs_log(1, 100, 5)
    for q in (EXT, (0.0, 0.0, 0.0), (0.3, 1.1, -0.7)):
        G = dec.coupled_frf(q, f)
        Minv = np.linalg.inv(dynamics.mass_matrix(np.array(q), nom.bps()))
        ref = Minv[None] / (-(2 * np.pi * f) ** 2)[:, None, None]
        assert np.max(np.abs(G - ref)) <= 1e-9 * np.max(np.abs(ref))


def test_coupled_extended_shoulder_torque_moves_elbow_about_twice():
    # App. B / Fig. 2.2: "an output for joint two which is twice as large" (~6 dB)
    G = dec.coupled_frf(EXT, F10)[0]
    ratio_db = 20 * np.log10(abs(G[1, 0]) / abs(G[0, 0]))
    assert 4.0 < ratio_db < 7.0
    # the wrist input is the least coupled one
    col = np.abs(G[:, 2])
    assert col[2] > col[1] > col[0]


def test_coupled_flexible_adds_diagonal_modes(nom):
    f = freqs_log(5, 500, 40)
    flex = default_flexible_model(nom)
    diff = dec.coupled_frf(EXT, f, flexible=flex) - dec.coupled_frf(EXT, f)
    np.testing.assert_allclose(diff, flex.frf(f), rtol=1e-12, atol=0)
    assert np.all(diff[:, 0, 1] == 0)
    np.testing.assert_array_equal(dec.coupled_frf(EXT, f, flexible=True),
                                  dec.coupled_frf(EXT, f, flexible=flex))


# ------------------------------------------------------------------ decoupled (section 6.1)
def test_perfect_model_gives_double_integrator():
    G = dec.decoupled_frf(EXT, F10)[0]
    np.testing.assert_allclose(20 * np.log10(np.abs(np.diag(G))), -71.93, atol=0.005)
    off = G[~np.eye(3, dtype=bool)]
    assert np.max(np.abs(off)) < 1e-12 * abs(G[0, 0])


def test_rigid_decoupled_equals_analytic_minv_mhat(nom, rng):
    f = freqs_log(1, 1000, 7)
    for _ in range(4):
        q = rng.uniform(-PI, PI, 3)
        model = nom.perturbed(0.1, rng.uniform(-1, 1, 9))
        G = dec.decoupled_frf(q, f, model_params=model)
        ref = _analytic_dec(q, nom, model, f)
        assert np.max(np.abs(G - ref)) <= 1e-9 * np.max(np.abs(ref))


def test_autodiff_route_equals_first_order_taylor(nom):
    plant = nom.with_payload(0.3, dec.DEFAULT_PAYLOAD_DISTANCE)   # per-context inertias
    model = nom.perturbed(0.07, np.array([1, -1, 1, -1, 1, -1, 1, -1, 1.0]))
    q = (0.4, 2.0, -1.0)
    a = dec.decoupled_linear_model(q, plant_params=plant, model_params=model,
                                   include_torque=True)
    b = dec.decoupled_linear_model(q, plant_params=plant, model_params=model,
                                   include_torque=True, method="taylor")
    for x, y in ((a.A, b.A), (a.B, b.B), (a.C, b.C), (a.D, b.D)):
        np.testing.assert_allclose(x, y, rtol=1e-12, atol=1e-12)
    # at rest: A = [[0, I], [0, 0]], q output C = [I 0], torque output D = M_hat(q)
    np.testing.assert_allclose(a.A, np.block([[np.zeros((3, 3)), np.eye(3)],
                                              [np.zeros((3, 6))]]), atol=1e-12)
    np.testing.assert_allclose(a.D[3:], dynamics.mass_matrix(np.array(q), model.bps()),
                               rtol=1e-12)


def test_context_inertias_match_a_plant_rebuilt_from_sdf(nom):
    # decoupled route: plant inertias set in the AutoDiff context of the one diagram;
    # coupled route: a plant rebuilt from SDF text with the payload. G_dec = G_coupled M_hat.
    plant = nom.with_payload(0.5, dec.DEFAULT_PAYLOAD_DISTANCE)
    q = (1.0, 2.5, 0.5)
    f = freqs_log(1, 100, 4)
    G_dec = dec.decoupled_frf(q, f, plant_params=plant, model_params=nom)
    Mh = dynamics.mass_matrix(np.array(q), nom.bps())
    G_ref = dec.coupled_frf(q, f, params=plant) @ Mh
    assert np.max(np.abs(G_dec - G_ref)) <= 1e-9 * np.max(np.abs(G_ref))
    # switching back to the nominal plant in the same context restores diag(1/s^2)
    G = dec.decoupled_frf(q, F10, plant_params=nom)[0]
    assert np.max(np.abs(G - np.diag(np.diag(G)))) < 1e-12 * abs(G[0, 0])


def test_flexible_decoupled_is_rigid_plus_gflex_mhat(nom):
    f = freqs_log(5, 500, 30)
    model = nom.perturbed(0.07, np.ones(9))
    flex = default_flexible_model(nom)
    G = dec.decoupled_frf(EXT, f, model_params=model, flexible=flex)
    Mh = dynamics.mass_matrix(np.array(EXT), model.bps())
    ref = _analytic_dec(EXT, nom, model, f) + flex.frf(f) @ Mh
    assert np.max(np.abs(G - ref)) <= 1e-9 * np.max(np.abs(ref))


# ------------------------------------------------------------------ worst case (App. G.1)
def test_worst_case_7pct_extended_table_g1():
    r = dec.worst_case_decoupling(0.07, EXT, input_joint=0, executor="serial",
                                  check_interior=False)
    assert r.all_margins_db.shape == (512,) and r.signs.shape == (9,)
    assert r.margin_db == pytest.approx(r.all_margins_db.min())
    # report: 8 dB worst case at 7 %, "between the joint 1 and joint 3"
    assert 5.0 < r.margin_db < 11.0
    v = r.velocity_gains_db
    assert abs(v[0, 0] - (-37.0)) < 2.0                       # G11
    assert v[2, 0] > v[1, 0]                                   # G13 is the worst coupling
    assert r.margin_db == pytest.approx(v[0, 0] - v[2, 0], abs=1e-9)
    # velocity = position + 20 log10(2 pi 10)
    np.testing.assert_allclose(v, r.gains_db + 20 * np.log10(2 * np.pi * 10), atol=1e-9)
    assert r.report_gains() == pytest.approx(
        {"G11": v[0, 0], "G12": v[1, 0], "G13": v[2, 0]})
    assert r.gains_freq_hz == 10.0


def test_perfect_model_velocity_is_minus_36_db():
    r = dec.worst_case_decoupling(0.0, EXT, executor="serial", check_interior=False)
    np.testing.assert_allclose(np.diag(r.velocity_gains_db), -35.96, atol=0.01)
    assert r.margin_db > 200


def test_margin_decreases_with_error_and_20pct_loses_decoupling():
    res = dec.worst_case_sweep(0.05, [EXT], input_joint=0, executor="serial",
                               check_interior=False)
    margins = [dec.worst_case_decoupling(e, EXT, input_joint=0, executor="serial",
                                         check_interior=False).margin_db
               for e in (0.05, 0.07, 0.10, 0.20)]
    assert margins[0] == res[0].margin_db
    assert all(a > b for a, b in zip(margins, margins[1:], strict=False))
    # report Table G.1: at 20 % G13 (-34) exceeds G11 (-39); at 10 % it stays below
    assert margins[3] < 0.0 < margins[2]


def test_extended_is_the_worst_of_the_four_configurations():
    names = list(dec.REPORT_CONFIGURATIONS)
    res = dec.worst_case_sweep(0.07, list(dec.REPORT_CONFIGURATIONS.values()), input_joint=0,
                               executor="serial", check_interior=False)
    margins = {n: r.margin_db for n, r in zip(names, res, strict=True)}
    assert min(margins, key=margins.get) == "extended [pi pi pi]"
    for n, r in zip(names, res, strict=True):
        report = dec.REPORT_TABLE_G1[(0.07, n)]
        assert abs(r.velocity_gains_db[0, 0] - report[0]) < 2.0, n
        assert r.margin_db > 5.0, n


def test_table_g2_elbow_and_wrist_inputs():
    for ij, lo in ((1, 8.0), (2, 25.0)):                     # report: 15 dB and 34 dB
        r = dec.worst_case_decoupling(0.07, EXT, input_joint=ij, executor="serial",
                                      check_interior=False)
        assert abs(r.velocity_gains_db[ij, ij] - dec.REPORT_TABLE_G2[ij][ij]) < 2.0
        assert r.margin_db > lo
    by_name = dec.worst_case_decoupling(0.07, EXT, input_joint="wrist", executor="serial",
                                        check_interior=False)
    assert by_name.margin_db == r.margin_db


def test_worst_case_elbow_input_equals_brute_force_over_all_corners(nom):
    """Input 1 (elbow) at [pi, pi, pi], 7 %: the search's margin is the brute-force minimum
    over all 512 sign corners of min_j 20 log10 |G_11| / |G_j1|, G = M^-1 M_model (the 1/s^2
    cancels in the ratio), with M from the link Jacobians and the corner models scaled by
    hand -- independent of the Drake linearisation and of ScaraParameters.perturbed. Its
    worst corner is an odd row of corner_signs() (index 3), so a search that skipped every
    other corner would find 13.05 dB instead of 12.11 dB."""
    q = np.array(EXT)
    M = mass_matrix_ref(q, nom)
    brute = []
    for s in itertools.product((-1.0, 1.0), repeat=9):
        model = nom.replace(**{n: getattr(nom, n) * (1 + 0.07 * si)
                               for n, si in zip(INERTIAL_FIELDS, s, strict=True)})
        X = np.linalg.solve(M, mass_matrix_ref(q, model))
        brute.append(min(20 * math.log10(abs(X[1, 1]) / abs(X[j, 1])) for j in (0, 2)))
    brute = np.array(brute)
    assert brute.min() == pytest.approx(12.114, abs=1e-3)      # the number
    r = dec.worst_case_decoupling(0.07, EXT, input_joint=1, executor="serial",
                                  check_interior=False)
    assert r.margin_db == pytest.approx(brute.min(), abs=1e-8)
    np.testing.assert_allclose(r.all_margins_db, brute, rtol=0, atol=1e-8)
    np.testing.assert_array_equal(r.signs, dec.corner_signs()[int(np.argmin(brute))])


def test_payload_breaks_decoupling_table_g3(nom):
    assert dec.DEFAULT_PAYLOAD_DISTANCE == nom.R3
    out = {}
    for mp in (0.0, 0.1, 0.5):
        plant = nom.with_payload(mp, dec.DEFAULT_PAYLOAD_DISTANCE)
        out[mp] = dec.worst_case_decoupling(0.05, EXT, params=plant, model_params=nom,
                                            executor="serial", check_interior=False)
    assert out[0.0].margin_db > 5.0
    assert 0.0 < out[0.1].margin_db < 5.0          # report: "a worst-case decoupling of 2 dB"
    assert out[0.5].margin_db <= 0.0               # report Table G.3: G13 = G11 = -37 dB
    assert abs(out[0.5].velocity_gains_db[0, 0] - (-37.0)) < 2.0


def test_interior_search_is_measured():
    r = dec.worst_case_decoupling(0.07, EXT, input_joint=0, executor="serial",
                                  check_interior=True, n_random_starts=1, seed=3)
    assert r.interior_evaluations == 2 * 2            # two pairs x (corner + 1 random start)
    assert r.interior_margin_db is not None and r.interior_signs.shape == (9,)
    assert np.all(np.abs(r.interior_signs) <= 1.0)
    # started from the worst corner: never above it; the finding must be consistent
    assert r.interior_margin_db <= r.margin_db + 1e-9
    assert r.interior_worse == (r.interior_margin_db < r.margin_db - 1e-6)
    assert r.margin_db - r.interior_margin_db < 0.5   # corners are (nearly) the worst


def test_flexible_sweep_over_frequencies(nom):
    f = freqs_log(1, 1000, 50)
    rigid = dec.worst_case_decoupling(0.07, EXT, freq_hz=f, executor="serial",
                                      check_interior=False)
    flex = dec.worst_case_decoupling(0.07, EXT, freq_hz=f, flexible=True, executor="serial",
                                     check_interior=False)
    assert rigid.margin_db == pytest.approx(
        dec.worst_case_decoupling(0.07, EXT, executor="serial", check_interior=False).margin_db,
        abs=1e-6)                                      # rigid shape: frequency independent
    assert flex.margin_db < rigid.margin_db           # antiresonances cost margin
    assert flex.gains_freq_hz in f and flex.frf.shape == (50, 3, 3)
    np.testing.assert_allclose(dec.decoupling_margins_db(flex.frf).min(), flex.margin_db,
                               atol=1e-9)


# ------------------------------------------------------------------ beyond the report
def test_margin_map_shoulder_angle_does_not_matter():
    g2, g3 = [PI, 1.0], [PI, -0.5]
    a = dec.margin_map(0.07, g2, g3, q1=0.0, executor="serial")
    b = dec.margin_map(0.07, g2, g3, q1=1.3, executor="serial")
    assert a.margins_db.shape == (2, 2) and a.signs.shape == (2, 2, 9)
    np.testing.assert_allclose(a.margins_db, b.margins_db, atol=1e-8)
    ext = dec.worst_case_decoupling(0.07, EXT, executor="serial", check_interior=False)
    assert a.margins_db[0, 0] == pytest.approx(ext.margin_db, abs=1e-8)
    assert a.worst()[0] == a.margins_db.min()


def test_decoupling_loss_error_extended():
    e = dec.decoupling_loss_error(EXT, input_joint=0, executor="serial", xtol=1e-3)
    assert 0.10 < e < 0.20                            # Table G.1: kept at 10 %, lost at 20 %
    at = dec.worst_case_decoupling(e, EXT, input_joint=0, executor="serial",
                                   check_interior=False)
    assert abs(at.margin_db) < 0.1


def test_decoupling_loss_error_edge_cases(nom):
    plant = nom.with_payload(0.5, dec.DEFAULT_PAYLOAD_DISTANCE)
    assert dec.decoupling_loss_error(EXT, params=plant, model_params=nom, executor="serial",
                                     bracket=(0.05, 0.3)) == 0.05
    assert dec.decoupling_loss_error((0, 0, 0), input_joint=2, executor="serial",
                                     bracket=(0.001, 0.01)) == math.inf


# ------------------------------------------------------------------ validation
@pytest.mark.parametrize(
    ("call", "word"),
    [
        (lambda: dec.worst_case_decoupling(-0.1, EXT), "error"),
        (lambda: dec.worst_case_decoupling(float("nan"), EXT), "error"),
        (lambda: dec.worst_case_decoupling(0.07, (1.0, 2.0)), "q"),
        (lambda: dec.worst_case_decoupling(0.07, (1.0, np.nan, 2.0)), "q"),
        (lambda: dec.worst_case_decoupling(0.07, EXT, freq_hz=-1.0), "freq_hz"),
        (lambda: dec.worst_case_decoupling(0.07, EXT, freq_hz=[]), "freq_hz"),
        (lambda: dec.worst_case_decoupling(0.07, EXT, input_joint=3), "input_joint"),
        (lambda: dec.worst_case_decoupling(0.07, EXT, input_joint="knee"), "input_joint"),
        (lambda: dec.worst_case_decoupling(0.07, EXT, flexible="yes"), "flexible"),
        (lambda: dec.worst_case_decoupling(0.07, EXT, executor="gpu"), "executor"),
        (lambda: dec.worst_case_sweep(0.07, np.zeros((0, 3))), "configurations"),
        (lambda: dec.margin_map(0.07, [], [0.0]), "q2_grid"),
        (lambda: dec.margin_map(0.07, [0.0], [np.inf]), "q3_grid"),
        (lambda: dec.coupled_frf(EXT, [[1.0]]), "freqs_hz"),
        (lambda: dec.decoupled_frf(np.zeros(4), F10), "q"),
        (lambda: dec.decoupled_frf(EXT, F10, plant_params="nominal"), "plant_params"),
        (lambda: dec.decoupled_linear_model(EXT, method="euler"), "method"),
        (lambda: dec.decoupling_loss_error(EXT, bracket=(0.3, 0.1)), "bracket"),
        (lambda: dec.decoupling_margins_db(np.zeros((3, 3))), "frf"),
    ],
)
def test_bad_input_raises_value_error_naming_it(call, word):
    with pytest.raises(ValueError, match=word):
        call()


def test_corner_signs_order():
    s = dec.corner_signs()
    assert s.shape == (512, 9)
    assert np.all(s[0] == -1) and np.all(s[-1] == 1)
    assert len({tuple(r) for r in s}) == 512


# ------------------------------------------------------------------ details (mutation testing)
def test_decoupling_margins_by_hand():
    """Per input i: min over j != i of |G_ii| / |G_ji| in dB, from a hand-made FRF."""
    G = np.array([[[1.0, 0.1, 0.01], [0.5, 1.0, 0.2], [0.25, 0.05, 1.0]]])
    np.testing.assert_allclose(dec.decoupling_margins_db(G),
                               20 * np.log10([2.0, 10.0, 5.0]), rtol=1e-12)
    with pytest.raises(ValueError, match=r"^frf must have shape \[f, 3, 3\]"):
        dec.decoupling_margins_db(np.ones((4, 2, 2)))


def test_sweep_defaults_and_the_smallest_interior_search():
    """worst_case_sweep's tables are at 10 Hz by default; n_random_starts = 0 and
    interior_maxiter = 1 are valid (one local search per pair from its worst corner)."""
    r = dec.worst_case_sweep(0.07, [EXT], input_joint=0, executor="serial",
                             check_interior=False)[0]
    assert r.gains_freq_hz == 10.0
    s = dec.worst_case_decoupling(0.07, EXT, input_joint=0, executor="serial",
                                  n_random_starts=0, interior_maxiter=1)
    assert s.interior_evaluations == 2 and s.interior_margin_db <= s.margin_db + 1e-9


@pytest.mark.parametrize(("kwargs", "match"), [
    (dict(n_random_starts=-1), "^n_random_starts must be a non-negative integer, got -1"),
    (dict(n_random_starts=1.5), "^n_random_starts must be a non-negative integer"),
    (dict(n_random_starts=True), "^n_random_starts must be"),
    (dict(interior_maxiter=0), "^interior_maxiter must be a positive integer, got 0"),
    (dict(interior_maxiter=2.5), "^interior_maxiter must be a positive integer"),
    (dict(params="nominal"), "^params must be a ScaraParameters or None, got str"),
    (dict(model_params=3), "^model_params must be a ScaraParameters or None, got int"),
    (dict(freq_hz=[10.0, -1.0]), "^freq_hz: "),
])
def test_sweep_arguments_are_named(kwargs, match):
    with pytest.raises(ValueError, match=match):
        dec.worst_case_sweep(0.07, [EXT], executor="serial", **kwargs)


def test_result_fields_and_no_warnings_for_a_perfect_model():
    """The result restates the question (error, q, frequencies) and every corner's per-input
    margins; a perfect model (zero off-diagonal FRFs: log10 0) raises no numpy warning."""
    import warnings

    r = dec.worst_case_decoupling(0.07, EXT, input_joint=0, executor="serial",
                                  check_interior=False)
    assert r.error == 0.07 and r.input_joint == 0
    np.testing.assert_array_equal(r.q, EXT)
    np.testing.assert_array_equal(r.freqs_hz, F10)
    assert r.all_per_input_margins_db.shape == (512, 3)
    np.testing.assert_array_equal(r.all_margins_db, r.all_per_input_margins_db[:, 0])
    k = int(np.argmin(r.all_margins_db))
    np.testing.assert_array_equal(r.per_input_margin_db, r.all_per_input_margins_db[k])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        perfect = dec.worst_case_decoupling(0.0, EXT, executor="serial", check_interior=False)
    assert perfect.margin_db > 200


# ------------------------------------------------------------------ the search's bookkeeping
class _RecordingExecutor(cf.Executor):
    """An Executor that runs each submitted unit at once in this thread and keeps it."""

    _max_workers = 1                                   # what map_tasks sizes its chunks by

    def __init__(self):
        self.units = []                                # (fn, chunk of tasks) per unit
        self.results = []                              # the unit's results

    def submit(self, fn, /, *args, **kwargs):
        self.units.append(args)
        fut = cf.Future()
        try:
            out = fn(*args, **kwargs)
            self.results.append(out)
            fut.set_result(out)
        except BaseException as err:                   # pragma: no cover - a failing task
            fut.set_exception(err)
        return fut

    def searches(self):
        """(task, (value, point)) of every interior search submitted."""
        return [(t, r) for (_, chunk), res in zip(self.units, self.results, strict=True)
                for t, r in zip(chunk, res, strict=True) if hasattr(t, "x0")]


def _model_at(base, error, s):
    """The decoupler's model with every inertial parameter scaled by hand: p (1 + e s_p)."""
    return base.replace(**{n: getattr(base, n) * (1 + error * si)
                           for n, si in zip(INERTIAL_FIELDS, s, strict=True)})


def _ref_dec_frf(q, plant, model, f, flex):
    """(G_flex(jw) - M^-1 / w^2) M_hat [f, 3, 3] from the link Jacobians (section 2.4)."""
    M = mass_matrix_ref(np.asarray(q, float), plant)
    Mh = mass_matrix_ref(np.asarray(q, float), model)
    w2 = (2 * np.pi * np.asarray(f)) ** 2
    return (flex - np.linalg.inv(M)[None] / w2[:, None, None]) @ Mh


def _ref_pairs_db(G):
    """P[f, j, i] = 20 log10 |G_ii| / |G_ji| [dB], +inf on the diagonal."""
    mag = 20 * np.log10(np.abs(G))
    P = np.diagonal(mag, axis1=1, axis2=2)[:, None, :] - mag
    P[:, np.arange(3), np.arange(3)] = np.inf
    return P


def test_sweep_of_configurations_inputs_and_flexible_frequencies(nom):
    """worst_case_sweep over three configurations, all inputs, the flexible model and five
    frequencies between its modes, on a user's Executor with a progress callback, checked
    against a brute force over the 512 corners from the link Jacobians (scaled by hand):
    every corner's margin, the worst corner, its FRF and the frequency and gains reported
    for it; every interior search starts from its pair's worst corner or from
    default_rng(seed) in [-1, 1]^9, and its result belongs to its own configuration. In the
    extended configuration the flexible margin has a point inside the box 0.2 dB below every
    corner (interior_worse). Every unit of work goes to the executor (one per local search)
    and the callback counts the corner sweep and then the searches."""
    f = np.array([40.0, 55.0, 70.0, 90.0, 120.0])
    qs = [EXT, (0.0, 0.5, 2.5), (PI / 4, PI / 4, PI / 4)]
    e, seed, n_rand = 0.07, 5, 1
    flex = default_flexible_model(nom).frf(f)
    corners = dec.corner_signs()
    ex, calls = _RecordingExecutor(), []
    res = dec.worst_case_sweep(e, qs, freq_hz=f, flexible=True, executor=ex,
                               progress=lambda done, total: calls.append((done, total)),
                               n_random_starts=n_rand, seed=seed)
    assert len(res) == 3
    rng = np.random.default_rng(seed)
    starts = []                                        # expected (x0) of every local search
    for q, r in zip(qs, res, strict=True):
        brute = np.array([_ref_pairs_db(_ref_dec_frf(q, nom, _model_at(nom, e, s), f, flex))
                          for s in corners])          # [512, f, j, i]
        per_input = brute.min(axis=(1, 2))             # [512, i]
        np.testing.assert_allclose(r.all_per_input_margins_db, per_input, rtol=0, atol=1e-7)
        np.testing.assert_allclose(r.all_margins_db, per_input.min(axis=1), rtol=0, atol=1e-7)
        k = int(np.argmin(per_input.min(axis=1)))
        np.testing.assert_array_equal(r.signs, corners[k])
        assert r.margin_db == pytest.approx(per_input[k].min(), abs=1e-7)
        # the worst corner's FRF; its gains at the frequency of its smallest pair ratio
        G = _ref_dec_frf(q, nom, _model_at(nom, e, corners[k]), f, flex)
        assert np.max(np.abs(r.frf - G)) <= 1e-9 * np.max(np.abs(G))
        fi = int(np.argmin(brute[k].min(axis=(1, 2))))
        assert r.gains_freq_hz == f[fi]
        np.testing.assert_allclose(r.gains_db, 20 * np.log10(np.abs(G[fi])), atol=1e-7)
        np.testing.assert_allclose(r.velocity_gains_db,
                                   r.gains_db + 20 * np.log10(2 * np.pi * f[fi]), atol=1e-9)
        # interior: one search per pair (j, i) from its worst corner + n_rand random starts
        for i in range(3):
            for j in (a for a in range(3) if a != i):
                starts.append(corners[int(np.argmin(brute[:, :, j, i].min(axis=1)))])
                starts += [rng.uniform(-1.0, 1.0, 9) for _ in range(n_rand)]
        assert r.interior_evaluations == 3 * 2 * (1 + n_rand)
        x, v = r.interior_signs, r.interior_margin_db
        assert np.all(np.abs(x) <= 1.0)
        at_x = _ref_pairs_db(_ref_dec_frf(q, nom, _model_at(nom, e, x), f, flex))
        assert np.min(np.abs(at_x - v)) < 1e-7         # a pair ratio of THIS configuration
        assert at_x.min() <= v + 1e-9 and v <= r.margin_db + 1e-9
        assert r.interior_worse == (v < r.margin_db - 1e-6)
    assert res[0].interior_worse and res[0].interior_margin_db < res[0].margin_db - 0.1
    assert [r.interior_worse for r in res[1:]] == [False, False]
    # the elbow input is the worst at (0, 0.5, 2.5), not the shoulder (all inputs are searched)
    assert np.argmin(res[1].per_input_margin_db) == 1
    # the executor ran every unit: the corner sweep's and one per local search, in order
    n_search = len(starts)
    n_corner = len(ex.units) - n_search
    searches = [chunk for _, chunk in ex.units[n_corner:]]
    assert all(len(chunk) == 1 and hasattr(chunk[0], "x0") for chunk in searches)
    for (t,), x0 in zip(searches, starts, strict=True):
        np.testing.assert_array_equal(t.x0, x0)
    # each configuration's interior result is the best of ITS searches
    for q, r in zip(qs, res, strict=True):
        own = [(v, x) for t, (v, x) in ex.searches() if np.array_equal(t.q, q)]
        assert len(own) == r.interior_evaluations
        best = min(range(len(own)), key=lambda n: own[n][0])
        assert r.interior_margin_db == own[best][0]
        np.testing.assert_array_equal(r.interior_signs, own[best][1])
    assert n_corner >= 1
    assert calls == ([(d, calls[n_corner - 1][1]) for d in range(1, n_corner + 1)]
                     + [(d, n_search) for d in range(1, n_search + 1)])


def test_sweep_with_a_payload_plant_uses_its_own_model_and_modes(nom):
    """With ``params`` a payload plant: no ``model_params`` means the decoupler knows the
    payload (perfect decoupling, diag(1/s^2)); with the nominal model the reported FRF is
    the payload plant's, flexible modes included (their reference inertias are the payload
    plant's), as derived from the link Jacobians."""
    plant = nom.with_payload(0.3, dec.DEFAULT_PAYLOAD_DISTANCE)
    assert plant.I3 != nom.I3
    perfect = dec.worst_case_sweep(0.0, [EXT], params=plant, executor="serial")[0]
    assert perfect.margin_db > 200
    f = np.array([50.0, 90.0])
    flex = default_flexible_model(plant).frf(f)
    assert np.max(np.abs(flex - default_flexible_model(nom).frf(f))) > 1e-3 * np.abs(flex).max()
    r = dec.worst_case_sweep(0.05, [EXT], freq_hz=f, params=plant, model_params=nom,
                             flexible=True, executor="serial", n_random_starts=0)[0]
    G = _ref_dec_frf(EXT, plant, _model_at(nom, 0.05, r.signs), f, flex)
    assert np.max(np.abs(r.frf - G)) <= 1e-9 * np.max(np.abs(G))
    assert r.margin_db == pytest.approx(_ref_pairs_db(G).min(), abs=1e-7)
    # the interior searches run on the payload plant too
    at_x = _ref_pairs_db(_ref_dec_frf(EXT, plant, _model_at(nom, 0.05, r.interior_signs), f,
                                      flex))
    assert np.min(np.abs(at_x - r.interior_margin_db)) < 1e-7
    assert r.interior_margin_db <= r.margin_db + 1e-9


def test_sweep_defaults_and_when_no_interior_search_runs():
    """Defaults: the interior search runs (check_interior=True) with 3 random starts per pair
    drawn from default_rng(0), 60 L-BFGS-B iterations at most. Without it -- or with
    error 0, a box of one point -- the interior fields stay None and no search runs."""
    ex = _RecordingExecutor()
    r = dec.worst_case_sweep(0.07, [EXT], input_joint=0, executor=ex)[0]
    assert r.interior_evaluations == 2 * (1 + 3)
    assert r.interior_margin_db is not None and r.interior_worse is not None
    searches = [chunk[0] for _, chunk in ex.units if hasattr(chunk[0], "x0")]
    rng = np.random.default_rng(0)
    for t in searches[1:4] + searches[5:8]:            # after each pair's corner start
        np.testing.assert_array_equal(t.x0, rng.uniform(-1.0, 1.0, 9))
    assert {t.maxiter for t in searches} == {60}
    for kwargs in (dict(error=0.07, check_interior=False), dict(error=0.0)):
        r = dec.worst_case_sweep(configurations=[EXT], executor="serial", **kwargs)[0]
        assert r.interior_evaluations == 0
        assert r.interior_margin_db is None and r.interior_signs is None
        assert r.interior_worse is None


# ------------------------------------------------------------------ margin maps, corner margins
def _brute_margins(q, plant, model, e, f, flex, input_joint=None):
    """The margin of every corner [512] from the link Jacobians, models scaled by hand."""
    out = []
    for s in dec.corner_signs():
        per_input = _ref_pairs_db(_ref_dec_frf(q, plant, _model_at(model, e, s), f,
                                               flex)).min(axis=(0, 1))
        out.append(per_input.min() if input_joint is None else per_input[input_joint])
    return np.array(out)


def test_margin_map_and_corner_margins_against_brute_force(nom):
    """margin_map and corner_margins_db with a payload plant, the nominal model, the
    flexible modes (the payload plant's), two frequencies and one input -- batched and
    Drake-linearised -- equal the brute force over the 512 corners; the map's worst point
    is its smallest entry, wherever it lies; the user's executor gets the work and the
    callback counts it."""
    plant = nom.with_payload(0.2, dec.DEFAULT_PAYLOAD_DISTANCE)
    f = np.array([40.0, 90.0])
    flex = default_flexible_model(plant).frf(f)
    g2, g3 = [0.5, PI], [2.5]
    kw = dict(freq_hz=f, params=plant, model_params=nom, flexible=True, input_joint=1)
    brute = np.array([[_brute_margins((0.3, a, b), plant, nom, 0.05, f, flex, 1)
                       for b in g3] for a in g2])              # [2, 1, 512]
    ex, calls = _RecordingExecutor(), []
    m = dec.margin_map(0.05, g2, g3, q1=0.3, executor=ex,
                       progress=lambda d, t: calls.append((d, t)), **kw)
    assert (m.error, m.q1, m.input_joint) == (0.05, 0.3, 1)
    np.testing.assert_allclose(m.margins_db, brute.min(axis=2), rtol=0, atol=1e-7)
    np.testing.assert_array_equal(m.signs, dec.corner_signs()[brute.argmin(axis=2)])
    a = int(np.argmin(brute.min(axis=2)[:, 0]))
    assert a == 1 and m.worst() == (pytest.approx(brute[a, 0].min(), abs=1e-7), g2[a], g3[0])
    assert len(ex.units) >= 1 and calls[-1] == (len(ex.units), len(ex.units))
    d = dec.margin_map(0.05, g2[1:], g3, q1=0.3, executor="serial", method="drake", **kw)
    np.testing.assert_allclose(d.margins_db, brute[1:].min(axis=2), rtol=0, atol=1e-7)
    cm = dec.corner_margins_db(0.05, [(0.3, g2[1], g3[0]), (0.3, g2[0], g3[0])],
                               executor="serial", **kw)
    np.testing.assert_allclose(cm, brute[::-1, 0], rtol=0, atol=1e-7)


def test_margin_map_defaults_and_its_model(nom):
    """Defaults: q1 = 0, 10 Hz, all inputs; no model_params: the plant's own parameters
    (a payload plant is then decoupled perfectly); corner_margins_db's defaults alike."""
    plant = nom.with_payload(0.3, dec.DEFAULT_PAYLOAD_DISTANCE)
    m = dec.margin_map(0.07, [PI], [PI], executor="serial")
    assert m.q1 == 0.0 and m.input_joint is None
    ref = _brute_margins(EXT, nom, nom, 0.07, F10, np.zeros((1, 3, 3)))
    assert m.margins_db[0, 0] == pytest.approx(ref.min(), abs=1e-7)
    np.testing.assert_allclose(dec.corner_margins_db(0.07, [EXT], executor="serial")[0], ref,
                               rtol=0, atol=1e-7)
    assert dec.margin_map(0.0, [PI], [PI], params=plant, executor="serial").margins_db > 200
    assert np.all(dec.corner_margins_db(0.0, [EXT], params=plant, executor="serial") > 200)


def test_map_and_corner_progress_lines_name_their_sweep(capsys):
    dec.margin_map(0.07, [PI], [PI], executor="serial", progress=True)
    dec.corner_margins_db(0.07, [EXT], executor="serial", progress=True)
    dec.worst_case_sweep(0.07, [EXT], input_joint=0, executor="serial", progress=True,
                         n_random_starts=0)
    err = capsys.readouterr().err
    for label in ("margin map: ", "corners: ", "interior: "):
        assert label in err


def test_decoupled_linear_model_routes_names_and_defaults(nom):
    """Default: the q outputs only, named; a model_params=None plant is decoupled perfectly
    (B = [0; I]) also for a payload plant; the AutoDiff route counts its linearisations,
    the Taylor route does not."""
    plant = nom.with_payload(0.3, dec.DEFAULT_PAYLOAD_DISTANCE)
    q = (0.4, 2.0, -1.0)
    n0 = dec.linearization_count()
    lm = dec.decoupled_linear_model(q, plant_params=plant)
    assert dec.linearization_count() == n0 + 1
    assert lm.input_names == ("u_shoulder", "u_elbow", "u_wrist")
    assert lm.output_names == ("q_shoulder", "q_elbow", "q_wrist")
    np.testing.assert_allclose(lm.B, np.vstack([np.zeros((3, 3)), np.eye(3)]), atol=1e-12)
    full = dec.decoupled_linear_model(q, plant_params=plant, model_params=nom,
                                      include_torque=True, method="taylor")
    assert dec.linearization_count() == n0 + 1
    assert full.output_names[3:] == ("tau_shoulder", "tau_elbow", "tau_wrist")
    M = mass_matrix_ref(np.array(q), plant)
    np.testing.assert_allclose(full.B[3:], np.linalg.solve(M, mass_matrix_ref(np.array(q), nom)),
                               rtol=1e-9)


def test_coupled_frf_flexible_modes_of_a_payload_plant(nom):
    plant = nom.with_payload(0.5, dec.DEFAULT_PAYLOAD_DISTANCE)
    f = np.array([40.0, 90.0])
    diff = dec.coupled_frf(EXT, f, params=plant, flexible=True) - dec.coupled_frf(
        EXT, f, params=plant)
    np.testing.assert_allclose(diff, default_flexible_model(plant).frf(f), rtol=1e-9, atol=0)


def test_report_gains_columns():
    """Gij = velocity_gains_db[j-1, i-1]: all inputs for an all-input result, the result's
    input by default, any input on request (by index or name)."""
    r_all = dec.worst_case_decoupling(0.07, EXT, executor="serial", check_interior=False)
    v = r_all.velocity_gains_db
    assert r_all.report_gains() == {f"G{i + 1}{j + 1}": v[j, i] for i in range(3)
                                    for j in range(3)}
    r0 = dec.worst_case_decoupling(0.07, EXT, input_joint=0, executor="serial",
                                   check_interior=False)
    w = r0.velocity_gains_db
    assert r0.report_gains(input_joint=2) == {"G31": w[0, 2], "G32": w[1, 2], "G33": w[2, 2]}
    assert r0.report_gains(input_joint="elbow") == {"G21": w[0, 1], "G22": w[1, 1],
                                                    "G23": w[2, 1]}


def test_decoupling_margins_of_a_dead_input_and_no_warnings():
    """An input that moves no joint (zero column) couples nothing: +inf, without a numpy
    warning; a zero coupling alone gives +inf too."""
    import warnings

    G = np.array([[[1.0, 0.0, 0.0], [0.5, 0.0, 0.0], [0.25, 0.0, 1.0]]])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        got = dec.decoupling_margins_db(G)
    np.testing.assert_array_equal(got, [20 * np.log10(2.0), np.inf, np.inf])


@pytest.mark.parametrize(("call", "match"), [
    (lambda: dec.coupled_frf(EXT, F10, params="nominal"), "^params must be a ScaraParameters"),
    (lambda: dec.coupled_frf(EXT, [-1.0]), "^freqs_hz: "),
    (lambda: dec.decoupled_frf(EXT, [-1.0]), "^freqs_hz: "),
    (lambda: dec.decoupled_linear_model(EXT, plant_params=1), "^plant_params must be a Scara"),
    (lambda: dec.decoupled_linear_model(EXT, model_params=1), "^model_params must be a Scara"),
    (lambda: dec.decoupled_frf(EXT, F10, model_params=1), "^model_params must be a Scara"),
    (lambda: dec.margin_map(0.07, [[0.0]], [0.0]), r"^q2_grid must be 1-D, got shape \(1, 1\)"),
    (lambda: dec.margin_map(0.07, [0.0], ["a"]), "^q3_grid must be a 1-D array of angles"),
    (lambda: dec.margin_map(0.07, [0.0], [0.0], q1="a"), "^q1 must be a real angle, got 'a'"),
    (lambda: dec.margin_map(0.07, [0.0], [0.0], q1=np.nan), "^q1 must be finite, got nan"),
    (lambda: dec.margin_map(0.07, [0.0], [0.0], freq_hz=0.0), "^freq_hz: "),
    (lambda: dec.margin_map(0.07, [0.0], [0.0], params=1), "^params must be a ScaraParameters"),
    (lambda: dec.margin_map(0.07, [0.0], [0.0], model_params=1), "^model_params must be a"),
    (lambda: dec.corner_margins_db(0.07, [EXT], freq_hz=0.0), "^freq_hz: "),
    (lambda: dec.corner_margins_db(0.07, [EXT], params=1), "^params must be a ScaraParam"),
    (lambda: dec.corner_margins_db(0.07, [EXT], model_params=1), "^model_params must be a"),
    (lambda: dec.corner_margins_db(0.07, [EXT], input_joint=5), "^input_joint must be None"),
    (lambda: dec.corner_margins_db(0.07, [EXT], flexible=2), "^flexible must be a bool"),
])
def test_analysis_arguments_are_named(call, match):
    with pytest.raises(ValueError, match=match):
        call()


def test_drake_route_equals_the_brute_force_and_counts_its_linearisations(nom):
    """method="drake": one Drake linearisation per corner (512, in 8 blocks of 64 on the
    user's executor) and per evaluation of each interior search; with a payload plant, the
    nominal model and flexible modes it gives the brute-force margins. The batched route
    linearises nothing with Drake, interior searches included."""
    plant = nom.with_payload(0.2, dec.DEFAULT_PAYLOAD_DISTANCE)
    f = np.array([40.0, 90.0])
    kw = dict(freq_hz=f, params=plant, model_params=nom, flexible=True, input_joint=0)
    brute = _brute_margins(EXT, plant, nom, 0.05, f, default_flexible_model(plant).frf(f), 0)
    n0 = dec.linearization_count()
    ex, calls = _RecordingExecutor(), []
    r = dec.worst_case_decoupling(0.05, EXT, executor=ex, check_interior=False,
                                  progress=lambda d, t: calls.append((d, t)), method="drake",
                                  **kw)
    assert dec.linearization_count() - n0 == 512 + 1      # + the reported worst corner's FRF
    np.testing.assert_allclose(r.all_margins_db, brute, rtol=0, atol=1e-7)
    assert sum(len(chunk) for _, chunk in ex.units) == 8 and calls[-1] == (8, 8)
    assert all(len(t.bps) == 64 for _, chunk in ex.units for t in chunk)
    n1 = dec.linearization_count()
    s = dec.worst_case_decoupling(0.05, EXT, executor="serial", method="drake",
                                  n_random_starts=0, interior_maxiter=2, **kw)
    n_drake = dec.linearization_count() - n1
    assert n_drake > 512 + 1 + 2                          # each search linearises too
    assert s.interior_margin_db <= s.margin_db + 1e-9
    n2 = dec.linearization_count()
    b = dec.worst_case_decoupling(0.05, EXT, executor="serial", n_random_starts=0,
                                  interior_maxiter=2, **kw)
    assert dec.linearization_count() - n2 == 1            # only the reported FRF
    assert b.interior_margin_db == pytest.approx(s.interior_margin_db, abs=1e-7)


def test_worst_case_decoupling_passes_its_search_settings_on():
    """worst_case_decoupling hands seed, starts, iterations, progress and check_interior to
    the sweep: the starts come from default_rng(seed), every search gets its maxiter."""
    ex, calls = _RecordingExecutor(), []
    r = dec.worst_case_decoupling(0.07, EXT, input_joint=0, executor=ex, seed=7,
                                  interior_maxiter=5, progress=lambda d, t: calls.append(d))
    searches = [t for t, _ in ex.searches()]
    assert r.interior_evaluations == len(searches) == 2 * (1 + 3)
    rng = np.random.default_rng(7)
    for t in searches[1:4] + searches[5:8]:
        np.testing.assert_array_equal(t.x0, rng.uniform(-1.0, 1.0, 9))
    assert {t.maxiter for t in searches} == {5} and len(calls) == len(ex.units)
    d = dec.worst_case_decoupling(0.07, EXT, input_joint=0, executor=_RecordingExecutor())
    assert d.interior_evaluations == 8                    # defaults: 3 random starts
    off = dec.worst_case_decoupling(0.07, EXT, executor="serial", check_interior=False)
    assert off.interior_margin_db is None and off.interior_evaluations == 0


def test_frf_stack_of_linearisations_away_from_rest(rng):
    """The general branch (every linearisation its own A): C (jwI - A)^-1 B + D, plus
    G_flex times the torque FRF, by a direct solve per corner and frequency."""
    K, n = 3, 6
    A, B = rng.normal(size=(K, n, n)), rng.normal(size=(K, n, 3))
    Cq, Dq = rng.normal(size=(K, 3, n)), rng.normal(size=(K, 3, 3))
    Ct, Dt = rng.normal(size=(K, 3, n)), rng.normal(size=(K, 3, 3))
    f = np.array([0.3, 2.0])
    flex = rng.normal(size=(2, 3, 3)) + 1j * rng.normal(size=(2, 3, 3))
    got = dec._frf_stack((A, B, Cq, Dq, Ct, Dt), f, flex)
    rigid = dec._frf_stack((A, B, Cq, Dq, Ct, Dt), f, None)
    for k in range(K):
        for m, fm in enumerate(f):
            X = np.linalg.solve(2j * np.pi * fm * np.eye(n) - A[k], B[k])
            ref = Cq[k] @ X + Dq[k]
            np.testing.assert_allclose(rigid[k, m], ref, rtol=1e-10)
            np.testing.assert_allclose(got[k, m], ref + flex[m] @ (Ct[k] @ X + Dt[k]),
                                       rtol=1e-10)


def test_decoupling_loss_error_defaults_flexible_and_one_input(nom):
    """The error level where the worst corner margin crosses 0 dB, checked by the brute
    force: defaults (10 Hz, rigid, xtol 1e-4: within 0.02 dB of 0); with flexible modes at
    20/30 Hz, the elbow input and a progress callback on the user's executor (the flexible
    root is not the rigid one)."""
    e = dec.decoupling_loss_error(EXT, input_joint=0, executor="serial")
    assert abs(_brute_margins(EXT, nom, nom, e, F10, np.zeros((1, 3, 3)), 0).min()) < 0.02
    f = np.array([20.0, 30.0])
    flex = default_flexible_model(nom).frf(f)
    ex, calls = _RecordingExecutor(), []
    ef = dec.decoupling_loss_error(EXT, freq_hz=f, flexible=True, input_joint=1, executor=ex,
                                   progress=lambda d, t: calls.append(d), bracket=(0.1, 0.4),
                                   xtol=1e-4)
    assert abs(_brute_margins(EXT, nom, nom, ef, f, flex, 1).min()) < 0.02
    assert abs(_brute_margins(EXT, nom, nom, ef, f, np.zeros((2, 3, 3)), 1).min()) > 0.02
    assert abs(_brute_margins(EXT, nom, nom, ef, f, flex, None).min()) > 1.0  # not all inputs
    assert len(ex.units) >= 3 and len(calls) == len(ex.units)
    # a bracket whose margins are both positive but below 1 dB at one end
    lo_e = 0.14                                       # margin +0.64 dB there
    assert dec.decoupling_loss_error(EXT, input_joint=0, executor="serial",
                                     bracket=(lo_e, 0.3)) == pytest.approx(e, abs=2e-4)
    assert dec.decoupling_loss_error(EXT, input_joint=0, executor="serial",
                                     bracket=(0.01, lo_e)) == math.inf


def test_decoupling_loss_error_with_a_payload_plant_and_drake(nom):
    plant = nom.with_payload(0.05, dec.DEFAULT_PAYLOAD_DISTANCE)
    e = dec.decoupling_loss_error(EXT, params=plant, model_params=nom, input_joint=0,
                                  executor="serial", method="drake", bracket=(0.02, 0.3),
                                  xtol=1e-3)
    m = _brute_margins(EXT, plant, nom, e, F10, np.zeros((1, 3, 3)), 0).min()
    assert abs(m) < 0.15
    assert dec.decoupling_loss_error(EXT, params=plant, executor="serial",
                                     bracket=(0.02, 0.1)) == math.inf   # it knows the payload


@pytest.mark.parametrize(("call", "match"), [
    (lambda: dec.decoupled_frf((1.0, 2.0), F10), r"^q must have shape \(3,\)"),
    (lambda: dec.decoupled_frf(("a", 1, 2), F10), r"^q must be 3 real joint angles"),
    (lambda: dec.worst_case_sweep("x", [EXT]), r"^error must be a real fraction"),
    (lambda: dec.worst_case_sweep(1.0, [EXT]), r"^error must be < 1 \(a -100 % mass"),
    (lambda: dec.worst_case_sweep(1.5, [EXT]), r"^error must be < 1"),
    (lambda: dec.worst_case_sweep(0.07, [EXT], method="fast"),
     r"^method must be 'batched' or 'drake', got 'fast'$"),
    (lambda: dec.worst_case_sweep(0.07, [EXT], input_joint=True), "^input_joint must be None"),
    (lambda: dec.worst_case_sweep(0.07, [EXT], input_joint=1.0), "^input_joint must be None"),
    (lambda: dec.worst_case_sweep(0.07, "abc"), r"^configurations must be an \(n, 3\) array"),
    (lambda: dec.worst_case_sweep(0.07, np.zeros((2, 4))),
     r"^configurations must have shape \(n, 3\), got \(2, 4\)$"),
    (lambda: dec.worst_case_sweep(0.07, np.zeros((0, 3))), "^configurations is empty$"),
    (lambda: dec.worst_case_sweep(0.07, [(0, np.nan, 0)]), "^configurations must be finite$"),
    (lambda: dec.decoupling_loss_error(EXT, bracket=(0.1,)), "^bracket must be two error"),
    (lambda: dec.decoupling_loss_error(EXT, bracket=(-0.1, 0.2)), r"^bracket\[0\] must be"),
    (lambda: dec.decoupling_loss_error(EXT, bracket=(0.1, 1.0)), r"^bracket\[1\] must be <"),
    (lambda: dec.decoupling_loss_error(EXT, bracket=(0.0, 0.2)), "^bracket must satisfy 0 <"),
    (lambda: dec.decoupling_loss_error(EXT, bracket=(0.1, 0.1)), "^bracket must satisfy"),
    (lambda: dec.decoupling_loss_error(EXT, xtol=0.0), "^xtol must be positive, got 0.0"),
    (lambda: dec.decoupling_loss_error(EXT, xtol=math.nan), "^xtol must be positive"),
    (lambda: dec.decoupling_loss_error(EXT, freq_hz=-1.0), "^freq_hz: "),
    (lambda: dec.decoupling_loss_error(EXT, params=1), "^params must be a ScaraParameters"),
    (lambda: dec.decoupling_loss_error(EXT, model_params=1), "^model_params must be a Scara"),
    (lambda: dec.decoupling_loss_error(EXT, method="x"), "^method must be 'batched'"),
    (lambda: dec.margin_map(0.07, [0.0], [0.0], method="x"), "^method must be 'batched'"),
])
def test_more_arguments_are_named(call, match):
    with pytest.raises(ValueError, match=match):
        call()


def test_exactly_zero_couplings_give_no_warning():
    """At q = (0, pi/2, 0) a perfect model's FRF has couplings that are exactly 0 (Drake's
    linearisation): their gains are -inf dB, without a numpy warning."""
    import warnings

    q = (0.0, PI / 2, 0.0)
    assert np.any(dec.decoupled_frf(q, F10) == 0.0)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        r = dec.worst_case_decoupling(0.0, q, executor="serial")
    assert np.isneginf(r.gains_db).any() and r.margin_db > 200


def test_map_and_corner_margins_routes_executors_and_labels(capsys):
    """margin_map: "batched" linearises nothing with Drake, "drake" once per corner;
    corner_margins_db runs on the user's executor, reports to the callback and labels its
    stderr line "corners"; Drake's Taylor route raises no numpy warning."""
    import warnings

    n0 = dec.linearization_count()
    dec.margin_map(0.07, [PI], [PI], executor="serial")
    assert dec.linearization_count() == n0
    dec.margin_map(0.07, [PI], [PI], executor="serial", method="drake")
    assert dec.linearization_count() == n0 + 512
    ex, calls = _RecordingExecutor(), []
    dec.corner_margins_db(0.07, [EXT], executor=ex, progress=lambda d, t: calls.append(d))
    assert len(ex.units) == 1 and calls == [1]
    capsys.readouterr()
    dec.corner_margins_db(0.07, [EXT], executor="serial", progress=True)
    assert capsys.readouterr().err.lstrip("\r").startswith("corners: ")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        lm = dec.decoupled_linear_model(EXT, method="taylor")
    assert lm.A.shape == (6, 6)


def test_worst_case_decoupling_defaults_and_drake_labels(capsys):
    """worst_case_decoupling's own defaults (seed 0, at most 60 iterations per search) and
    the stderr labels of the Drake margin map and of the loss-error sweeps."""
    ex = _RecordingExecutor()
    dec.worst_case_decoupling(0.07, EXT, input_joint=0, executor=ex)
    searches = [t for t, _ in ex.searches()]
    rng = np.random.default_rng(0)
    for t in searches[1:4] + searches[5:8]:
        np.testing.assert_array_equal(t.x0, rng.uniform(-1.0, 1.0, 9))
    assert {t.maxiter for t in searches} == {60}
    capsys.readouterr()
    dec.margin_map(0.07, [PI], [PI], executor="serial", method="drake", progress=True)
    assert capsys.readouterr().err.lstrip("\r").startswith("margin map: ")
    n0 = dec.linearization_count()
    dec.decoupling_loss_error(EXT, input_joint=0, executor="serial", progress=True,
                              bracket=(0.1, 0.2), xtol=1e-2, method="drake")
    assert capsys.readouterr().err.lstrip("\r").startswith("loss error: ")
    assert dec.linearization_count() - n0 >= 3 * 512   # two ends and a root step, by Drake


# ------------------------------------------------------------------ the Drake diagrams
def test_decoupled_frf_of_another_arm_geometry(nom):
    """Link lengths R1 = 0.3 m, R2 = 0.4 m (a linearised diagram of its own geometry): the
    decoupled FRF is M(q)^-1 M_hat(q) / -w^2 of that arm's mass matrix (eq. C.2)."""
    geo = nom.replace(R1=0.3, R2=0.4)
    model = geo.perturbed(0.07, dec.corner_signs()[77])
    q, f = (0.3, 1.1, -0.7), np.array([2.0, 10.0])
    got = dec.decoupled_frf(q, f, plant_params=geo, model_params=model)
    M = mass_matrix_ref(np.array(q), geo)
    Mh = mass_matrix_ref(np.array(q), model)
    ref = np.linalg.solve(M, Mh)[None] / (-(2 * np.pi * f) ** 2)[:, None, None]
    np.testing.assert_allclose(got, ref, rtol=1e-9, atol=1e-12 * np.abs(ref).max())
    # the nominal arm's diagram would not do: its M(q) differs by far more
    assert np.abs(_analytic_dec(q, nom, model, f) - ref).max() > 0.1 * np.abs(ref).max()


def test_drake_diagrams_are_built_once_per_thread_and_geometry(nom):
    """One linearised diagram per thread and geometry (R1, R2), reused for every inertia
    set; one coupled plant per thread and parameter set (equal sets share it)."""
    lin = dec._get_linearizer(nom)
    assert dec._get_linearizer(nom) is lin
    assert dec._get_linearizer(nom.with_payload(0.5, dec.DEFAULT_PAYLOAD_DISTANCE)) is lin
    geo = nom.replace(R1=0.3, R2=0.4)
    other = dec._get_linearizer(geo)
    assert other is not lin and dec._get_linearizer(geo) is other
    plant = dec._coupled_plant(nom)
    assert dec._coupled_plant(ScaraParameters.nominal()) is plant
    n = len(dec._ALL_LINEARIZERS)
    out = []
    th = threading.Thread(target=lambda: out.append(
        (dec._get_linearizer(nom), dec._coupled_plant(nom))))
    th.start()
    th.join()
    assert out[0][0] is not lin and out[0][1][0] is not plant[0]
    assert len(dec._ALL_LINEARIZERS) == n + 1


def test_building_the_linearised_diagram_emits_no_numpy_warning():
    """Build() and ToAutoDiffXd() run the Python decoupler on symbolic Expressions: numpy's
    spurious "invalid value" flags from that arithmetic must not reach the user."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        dec._DecoupledLinearizer(0.3, 0.4)
    assert [str(w.message) for w in caught if issubclass(w.category, RuntimeWarning)] == []


def test_frf_stack_with_shared_outputs_but_not_dynamics(rng):
    """Linearisations that share Cq and Ct but not A (or share A only) are not one
    resolvent: each its own C (jwI - A_k)^-1 B_k + D_k, by direct solves."""
    K, n = 3, 6
    f = np.array([0.3, 2.0])
    flex = rng.normal(size=(2, 3, 3)) + 1j * rng.normal(size=(2, 3, 3))
    A0 = rng.normal(size=(n, n))
    cases = [
        (rng.normal(size=(K, n, n)), rng.normal(size=(3, n)), rng.normal(size=(3, n))),
        (np.broadcast_to(A0, (K, n, n)), None, rng.normal(size=(3, n))),
        (np.broadcast_to(A0, (K, n, n)), rng.normal(size=(3, n)), None),
    ]
    for A, cq, ct in cases:
        A = np.array(A)
        B, Dq, Dt = (rng.normal(size=(K, n, 3)), rng.normal(size=(K, 3, 3)),
                     rng.normal(size=(K, 3, 3)))
        Cq = np.array(np.broadcast_to(cq, (K, 3, n))) if cq is not None \
            else rng.normal(size=(K, 3, n))
        Ct = np.array(np.broadcast_to(ct, (K, 3, n))) if ct is not None \
            else rng.normal(size=(K, 3, n))
        got = dec._frf_stack((A, B, Cq, Dq, Ct, Dt), f, flex)
        for k in range(K):
            for m, fm in enumerate(f):
                X = np.linalg.solve(2j * np.pi * fm * np.eye(n) - A[k], B[k])
                ref = Cq[k] @ X + Dq[k] + flex[m] @ (Ct[k] @ X + Dt[k])
                np.testing.assert_allclose(got[k, m], ref, rtol=1e-10)


def test_decoupled_frf_defaults_to_the_plant_as_model_and_names_its_argument(nom):
    """model_params=None is the plant's own parameters -- perfect decoupling diag(-1/w^2),
    also for a payload plant; a bad plant_params is named."""
    plant = nom.with_payload(0.5, dec.DEFAULT_PAYLOAD_DISTANCE)
    G = dec.decoupled_frf(EXT, F10, plant_params=plant)[0]
    np.testing.assert_allclose(G, -np.eye(3) / (2 * np.pi * 10.0) ** 2, atol=1e-12)
    with pytest.raises(ValueError, match="^plant_params must be a ScaraParameters"):
        dec.decoupled_frf(EXT, F10, plant_params=1)


def test_decoupling_loss_error_of_a_payload_plant_that_the_model_knows(nom):
    """params = a 0.5 kg payload plant, model_params=None: the decoupler's model is that
    plant (with its flexible modes for flexible=True); the root is where the brute-force
    margin of (plant, plant) crosses 0 dB -- not (plant, nominal) nor the nominal modes'."""
    plant = nom.with_payload(0.5, dec.DEFAULT_PAYLOAD_DISTANCE)
    f = np.array([20.0, 30.0])
    e = dec.decoupling_loss_error(EXT, params=plant, freq_hz=f, flexible=True,
                                  input_joint=1, executor="serial", bracket=(0.05, 0.6),
                                  xtol=1e-4)
    flex = default_flexible_model(plant).frf(f)
    assert abs(_brute_margins(EXT, plant, plant, e, f, flex, 1).min()) < 0.02
    assert abs(_brute_margins(EXT, plant, nom, e, f, flex, 1).min()) > 0.1
    nom_flex = default_flexible_model(nom).frf(f)
    assert abs(_brute_margins(EXT, plant, plant, e, f, nom_flex, 1).min()) > 0.02


def test_batch_tasks_hold_at_most_a_million_frf_entries(nom, rng):
    """A batched task holds as many configurations as fit in 1e6 complex FRF entries
    (configurations x corners x frequencies x 9, about 16 MB), at least one, in order:
    512 corners x 7 frequencies -> 1e6 // 32256 = 31 a task; 512 x 120 frequencies
    (552960 entries per configuration) -> 1."""
    bps = dec._corner_bps(nom, 0.07)
    configs = rng.uniform(-PI, PI, (100, 3))
    tasks = dec._batch_tasks(configs, nom, bps, np.linspace(1.0, 50.0, 7), None, None)
    assert [len(t.q) for t in tasks] == [31, 31, 31, 7]
    np.testing.assert_array_equal(np.concatenate([t.q for t in tasks]), configs)
    tasks = dec._batch_tasks(configs[:3], nom, bps, np.linspace(1.0, 50.0, 120), None, None)
    assert [len(t.q) for t in tasks] == [1, 1, 1]


def test_gains_frequency_of_a_worst_input_other_than_the_shoulder(nom):
    """q = (1.72, 0.18, 0.70), flexible modes, 2..200 Hz: the worst corner's worst input is
    the elbow, whose smallest ratio lies at another frequency than the shoulder's; the
    gains are reported at the elbow's (brute force from the link Jacobians)."""
    q, f = (1.72, 0.18, 0.70), np.geomspace(2.0, 200.0, 9)
    r = dec.worst_case_decoupling(0.07, q, freq_hz=f, flexible=True, check_interior=False,
                                  executor="serial")
    flex = default_flexible_model(nom).frf(f)
    P = _ref_pairs_db(_ref_dec_frf(q, nom, _model_at(nom, 0.07, r.signs), f, flex))
    assert r.margin_db == pytest.approx(P.min(), abs=1e-6)
    i_star = int(np.argmin(P.min(axis=(0, 1))))
    f_elbow = f[np.argmin(P[:, :, i_star].min(axis=1))]
    f_shoulder = f[np.argmin(P[:, :, 0].min(axis=1))]
    assert i_star == 1 and f_elbow != f_shoulder
    assert r.gains_freq_hz == pytest.approx(f_elbow)


def test_interior_search_stops_after_its_maxiter(nom, monkeypatch):
    """interior_maxiter bounds L-BFGS-B's iterations: from the box centre (the perfect
    model, a huge ratio) one iteration evaluates the ratio far fewer times than 60 and
    stays far above the 60-iteration minimum."""
    calls = []
    perturbed = ScaraParameters.perturbed

    def counted(self, *args, **kwargs):
        calls.append(1)
        return perturbed(self, *args, **kwargs)

    monkeypatch.setattr(ScaraParameters, "perturbed", counted)

    def search(maxiter):
        calls.clear()
        task = dec._InteriorTask(np.array(EXT), nom, nom, 0.07, (1, 0), 10.0, None,
                                 np.zeros(9), maxiter)
        return dec._interior_task(task)[0], len(calls)

    v1, n1 = search(1)
    v60, n60 = search(60)
    assert 2 * n1 < n60
    assert v1 > v60 + 20.0


def test_large_jobs_go_to_the_process_pool_automatically(nom, monkeypatch):
    """executor=None sends a job whose estimated serial time exceeds AUTO_PROCESSES_MIN_S
    (monkeypatched to 0 s: any estimate) to the shared pool (a recording executor here):
    the interior searches of worst_case_decoupling and the batched tasks of margin_map
    (225 configurations: two tasks). A job of one task stays in this process."""
    from scara_drake.analysis import sweeps

    pool = _RecordingExecutor()
    monkeypatch.setattr(sweeps, "AUTO_PROCESSES_MIN_S", 0.0)
    monkeypatch.setattr(sweeps, "default_executor", lambda: pool)
    monkeypatch.setattr(sweeps, "processes_are_safe", lambda: True)
    monkeypatch.setattr(sweeps.os, "cpu_count", lambda: 2)
    r = dec.worst_case_decoupling(0.07, EXT, input_joint=0, interior_maxiter=3)
    assert len(pool.searches()) == r.interior_evaluations == 8
    # the corner sweep (one batched task) stayed here: only searches reached the pool
    assert all(hasattr(t, "x0") for _, chunk in pool.units for t in chunk)
    pool.units.clear()
    pool.results.clear()
    grid = np.linspace(0.0, PI, 15)
    dec.margin_map(0.07, grid, grid)
    assert sum(len(chunk) for _, chunk in pool.units) == 2


def test_decoupling_loss_error_stops_at_its_tolerance(nom):
    """xtol is the tolerance on the error level: a loose one (0.02) still lands within it
    of the tight root (1e-9) and takes fewer 512-corner sweeps to get there."""
    def run(xtol):
        ex = _RecordingExecutor()
        e = dec.decoupling_loss_error(EXT, input_joint=0, executor=ex, xtol=xtol)
        return e, len(ex.units)

    e_tight, n_tight = run(1e-9)
    e_loose, n_loose = run(0.02)
    assert abs(_brute_margins(EXT, nom, nom, e_tight, F10, np.zeros((1, 3, 3)), 0).min()) < 1e-4
    assert abs(e_loose - e_tight) <= 0.02
    assert n_loose < n_tight


def test_corner_sweeps_label_their_stderr_line(capsys):
    """worst_case_decoupling's corner sweep writes its progress line as "corners", batched
    or Drake-linearised."""
    for method in ("batched", "drake"):
        capsys.readouterr()
        dec.worst_case_decoupling(0.07, EXT, executor="serial", check_interior=False,
                                  progress=True, method=method)
        assert capsys.readouterr().err.lstrip("\r").startswith("corners: ")


def test_corner_sweeps_go_to_the_process_pool_automatically(monkeypatch):
    """As the interior searches: with AUTO_PROCESSES_MIN_S at 0 s, executor=None sends a
    corner sweep of several tasks to the pool -- two batched tasks (two configurations of
    512 corners x 218 frequencies, one a task) or eight Drake tasks of 64 corners -- and
    margin_map's Drake route runs on the caller's executor and reports to its callback."""
    from scara_drake.analysis import sweeps

    pool = _RecordingExecutor()
    monkeypatch.setattr(sweeps, "AUTO_PROCESSES_MIN_S", 0.0)
    monkeypatch.setattr(sweeps, "default_executor", lambda: pool)
    monkeypatch.setattr(sweeps, "processes_are_safe", lambda: True)
    monkeypatch.setattr(sweeps.os, "cpu_count", lambda: 2)
    dec.worst_case_sweep(0.07, [EXT, (0.0, 1.0, 2.0)], freq_hz=np.linspace(1.0, 50.0, 218),
                         check_interior=False)
    assert sum(len(chunk) for _, chunk in pool.units) == 2
    pool.units.clear()
    pool.results.clear()
    dec.worst_case_decoupling(0.07, EXT, check_interior=False, method="drake")
    assert sum(len(chunk) for _, chunk in pool.units) == 8
    ex, calls = _RecordingExecutor(), []
    dec.margin_map(0.07, [PI], [PI], executor=ex, method="drake",
                   progress=lambda d, t: calls.append(d))
    assert sum(len(chunk) for _, chunk in ex.units) == 8 and calls[-1] == 8


def test_corner_margins_of_exactly_uncoupled_inputs():
    """_corner_margins on an FRF whose only coupling is G21 = 0.1 (input 1 -> output 2):
    the shoulder's margin is 20 log10(1 / 0.1) = 20 dB, the other inputs' ratios are
    +inf (zero couplings, no numpy warning); the minimum over inputs is 20 dB."""
    G = np.eye(3)[None, None, None].copy()
    G[..., 1, 0] = 0.1
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        every = dec._corner_margins(G, None)
        per = [dec._corner_margins(G, i) for i in range(3)]
    assert every.shape == (1, 1) and every[0, 0] == pytest.approx(20.0, abs=1e-12)
    assert per[0][0, 0] == pytest.approx(20.0, abs=1e-12)
    assert per[1][0, 0] == math.inf and per[2][0, 0] == math.inf


def test_interior_search_scores_an_exact_zero_coupling_as_uncoupled(nominal):
    """With a perfect model at q = (0, pi/2, 0) Drake's linearisation gives the shoulder
    exactly no wrist coupling (G[0, 2] == 0.0). The interior objective then scores the point
    with its 1e3 dB fallback (no coupling to minimise) instead of raising math.log10's
    'math domain error', which it did before np.log10."""
    from scara_drake.analysis.decoupling import _interior_task, _InteriorTask

    task = _InteriorTask(np.array([0.0, np.pi / 2, 0.0]), nominal, nominal, 0.0, (0, 2), 10.0,
                         None, np.zeros(9), 3, "drake")
    with warnings.catch_warnings():
        warnings.simplefilter("error")           # and without a divide-by-zero warning
        value, x = _interior_task(task)
    assert value == 1e3 and x.shape == (9,)
