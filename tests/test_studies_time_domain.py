"""scara_drake.studies.time_domain_worst_case: App. G's 512 corners in the time domain.

Short moves and a few corners keep it fast; the laws: a perfect model is the same at every
corner; a corner and its mirror bracket the perfect model's error (first order in the
error); the reported worst is what a direct simulation of that corner gives; the
frequency-domain worst corner is App. G's along the path; the result does not depend on
what runs it (serial, processes, Dask).
"""

import math
from concurrent.futures import ProcessPoolExecutor

import numpy as np
import pytest

from scara_drake import ScaraParameters, build_closed_loop, simulate
from scara_drake.analysis import corner_margins_db, corner_signs, worst_case_decoupling
from scara_drake.studies import time_domain_worst_case
from scara_drake.trajectory import PointToPoint

JOINTS = ("shoulder", "elbow", "wrist")
MOVE = PointToPoint([0.0, 2.5, -1.0], [0.4, 2.9, -0.6], 10.0, 10.0, time_grid=1e-3)
DURATION = MOVE.t_end + 0.2
#: a corner and its mirror image (all signs flipped), plus two others
CORNERS = [5, 511 - 5, 200, 401]


@pytest.fixture(scope="module")
def serial():
    return time_domain_worst_case(MOVE, corners=CORNERS, executor="serial",
                                  duration=DURATION, progress=False)


def test_perfect_model_is_the_same_at_every_corner():
    r = time_domain_worst_case(MOVE, error=0.0, corners=[0, 300], executor="serial",
                               duration=DURATION, progress=False)
    np.testing.assert_array_equal(r.corner_max_error_rad[0], r.corner_max_error_rad[1])
    assert r.safety_stopped == 0 and r.corner_status == ("completed", "completed")


def test_the_worst_is_what_a_direct_simulation_of_that_corner_gives(serial):
    nominal = ScaraParameters.nominal()
    assert serial.n_corners == 4 and list(serial.corners) == sorted(CORNERS)
    for j, name in enumerate(JOINTS):
        assert serial.max_error_rad[name] == serial.corner_max_error_rad[:, j].max()
        cl = build_closed_loop(outer_loop="observer_corrector", motion=MOVE, fused=True,
                               model_params=nominal.perturbed(0.07, serial.signs[name]))
        direct = simulate(cl, DURATION).metrics()[name]["max_error_rad"]
        assert serial.max_error_rad[name] == pytest.approx(direct, rel=1e-12)
    rows = serial.table()
    assert [r[0] for r in rows] == list(JOINTS) and rows[1][3].startswith("m1")


def test_a_corner_and_its_mirror_bracket_the_perfect_model(serial):
    """To first order in the error the mirror corner's extra error is the opposite of the
    corner's, so the larger of the two is at least the perfect model's."""
    perfect = time_domain_worst_case(MOVE, error=0.0, corners=[0], executor="serial",
                                     duration=DURATION, progress=False)
    pair = serial.corner_max_error_rad[np.isin(serial.corners, [5, 506])]
    assert np.all(pair.max(axis=0) >= perfect.corner_max_error_rad[0] * (1 - 1e-3))
    # and a 7 % model error makes a difference the quantiser can see (> 1 count)
    assert np.max(np.abs(pair - perfect.corner_max_error_rad[0])) > 2 * math.pi / 4e6


def test_the_frequency_domain_worst_corner_is_app_gs_along_the_path(serial):
    path = MOVE.evaluate(np.linspace(0.0, MOVE.t_end, 33))[0]
    margins = corner_margins_db(0.07, path)
    k_cfg, k_corner = np.unravel_index(np.argmin(margins), margins.shape)
    np.testing.assert_array_equal(serial.frequency_signs, corner_signs()[k_corner])
    wc = worst_case_decoupling(0.07, path[k_cfg], check_interior=False)
    np.testing.assert_array_equal(wc.signs, serial.frequency_signs)
    assert serial.frequency_margin_db == pytest.approx(wc.margin_db, abs=1e-9)
    # with corners=n the n corners worst in the frequency domain are simulated
    quick = time_domain_worst_case(MOVE, corners=1, executor="serial", duration=DURATION,
                                   progress=False)
    assert quick.corners.tolist() == [int(k_corner)]
    assert all(quick.frequency_is_time_worst.values())
    assert quick.frequency_rank == dict.fromkeys(JOINTS, 1)
    # not simulated: no rank
    if k_corner not in CORNERS:
        assert set(serial.frequency_rank.values()) == {None}


def test_safety_stops_are_counted():
    r = time_domain_worst_case(MOVE, corners=[0, 511], executor="serial", duration=DURATION,
                               progress=False, error_bound_rad=1e-5)
    assert r.safety_stopped == 2 and set(r.corner_status) == {"error_bound"}
    assert set(r.status.values()) == {"error_bound"}


def test_progress_is_reported():
    calls = []
    time_domain_worst_case(MOVE, corners=[1, 2], executor="serial", duration=0.2,
                           progress=lambda d, n: calls.append((d, n)))
    assert calls == [(1, 2), (2, 2)]


def _same(a, b):
    np.testing.assert_array_equal(a.corner_max_error_rad, b.corner_max_error_rad)
    assert a.corner_status == b.corner_status and a.signs.keys() == b.signs.keys()
    for name in JOINTS:
        np.testing.assert_array_equal(a.signs[name], b.signs[name])


def test_process_pool_equals_serial_bit_for_bit(serial):
    with ProcessPoolExecutor(max_workers=2) as ex:
        _same(serial, time_domain_worst_case(MOVE, corners=CORNERS, executor=ex,
                                             duration=DURATION, progress=False))


def test_dask_local_cluster_equals_serial_bit_for_bit(serial):
    """A small local cluster; its workers are threads of this process (worker processes
    would import pydrake first: tests/test_analysis_sweeps.py runs that route)."""
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=2, processes=False, threads_per_worker=1,
                                  dashboard_address=None) as cluster, \
            distributed.Client(cluster) as client:
        _same(serial, time_domain_worst_case(MOVE, corners=CORNERS,
                                             executor=client.get_executor(),
                                             duration=DURATION, progress=False))


@pytest.mark.parametrize(("kwargs", "word"), [
    (dict(error=1.0), "error"),
    (dict(error=float("nan")), "error"),
    (dict(outer_loop="decentralized"), "outer_loop"),
    (dict(corners=0), "corners"),
    (dict(corners=[3, 3]), "corners"),
    (dict(corners=[512]), "corners"),
    (dict(corners=[1.5]), "corners"),
    (dict(bogus_option=1), "bogus_option"),
    (dict(motion=9), "motion"),
])
def test_bad_arguments_are_named(kwargs, word):
    motion = kwargs.pop("motion", MOVE)
    with pytest.raises(ValueError, match=word):
        time_domain_worst_case(motion, executor="serial", **kwargs)


def test_batched_route_equals_the_drake_route(serial):
    """The default route (no executor) simulates the corners together
    (scara_drake.batched); each corner's record equals its own Drake run's: same max
    errors to one encoder count (tests/test_batched.py finds them bit-identical), the same
    statuses and therefore the same worst corners."""
    batched = time_domain_worst_case(MOVE, corners=CORNERS, duration=DURATION, progress=False)
    np.testing.assert_allclose(batched.corner_max_error_rad, serial.corner_max_error_rad,
                               rtol=0, atol=2 * np.pi / 4e6)
    assert batched.corner_status == serial.corner_status
    for name in JOINTS:
        np.testing.assert_array_equal(batched.signs[name], serial.signs[name])


def test_batched_route_stops_where_drake_stops():
    """An error bound that some corners hit: the batched route reports the same stop."""
    kw = dict(corners=CORNERS, duration=DURATION, progress=False, error=0.3,
              error_bound_rad=0.015)
    drake = time_domain_worst_case(MOVE, batched=False, **kw)
    fast = time_domain_worst_case(MOVE, batched=True, **kw)
    assert fast.corner_status == drake.corner_status
    assert set(drake.corner_status) == {"completed", "error_bound"}
    np.testing.assert_allclose(fast.corner_max_error_rad, drake.corner_max_error_rad,
                               rtol=0, atol=2 * np.pi / 4e6)


@pytest.mark.parametrize(("kwargs", "word"), [
    (dict(batched=True, inertia_only=True), "inertia_only"),
    (dict(batched="yes"), "batched"),
])
def test_batched_choice_is_checked(kwargs, word):
    with pytest.raises(ValueError, match=word):
        time_domain_worst_case(MOVE, corners=1, duration=0.1, **kwargs)
