"""The worst case beyond 21 uncertain parameters (issue 23): the stated coordinate-wise
search of scara_drake.arm.decoupling, against the exact enumeration of every corner (the
batched route, itself checked against brute force in tests/test_arm.py) where both run.
"""

from __future__ import annotations

import numpy as np
import pytest
from test_arm import PUMA, TWO_LINK

import scara_drake.arm.decoupling as decoupling
from scara_drake.arm import arm_worst_case_decoupling, load_arm
from scara_drake.parameters import REVOLUTE_JOINTS, default_sdf_path


def _index(signs: np.ndarray) -> int:
    """The corner's index in corner_signs order (row 0 all -1, the first sign the MSB)."""
    return int("".join("1" if s > 0 else "0" for s in signs), 2)


def _is_local_worst(exact, signs) -> bool:
    k = _index(signs)
    P = signs.size
    flips = [k ^ (1 << (P - 1 - p)) for p in range(P)]
    return bool(np.all(exact.all_margins_db[flips] >= exact.all_margins_db[k] - 1e-9))


@pytest.mark.parametrize("q", [[0.0, -0.785, 0.785, 0.0, 0.52, 0.0],
                               [0.3, 0.2, -0.5, 0.4, -0.3, 0.6]])
def test_search_finds_the_pumas_exact_worst_corner(q):
    puma = load_arm(PUMA)
    exact = arm_worst_case_decoupling(puma, 0.07, q)
    found = arm_worst_case_decoupling(puma, 0.07, q, method="search")
    assert exact.method == "exact" and found.method == "search"
    assert found.margin_db == pytest.approx(exact.margin_db, abs=1e-9)
    # its evaluated corners' margins are the enumeration's (another code path)
    idx = [_index(s) for s in found.evaluated_signs]
    np.testing.assert_allclose(found.all_margins_db, exact.all_margins_db[idx], atol=1e-9)
    assert exact.all_margins_db[_index(found.signs)] == pytest.approx(found.margin_db,
                                                                       abs=1e-9)
    assert _is_local_worst(exact, found.signs)
    assert found.n_corners < exact.n_corners / 100             # no 2^P term


def test_search_on_the_scara_and_its_stated_limit():
    """30 seeded configurations of the SCARA from its file: with the default 16 random
    starts the search finds every exact worst; with none (gradient, all -1, all +1) it
    stops at a local worst somewhere (the limit the docstring states)."""
    scara = load_arm(default_sdf_path(), joints=REVOLUTE_JOINTS)
    rng = np.random.default_rng(1)
    gaps, bare = [], []
    for _ in range(30):
        q = np.r_[0.0, rng.uniform(-2.5, 2.5, 2)]
        exact = arm_worst_case_decoupling(scara, 0.07, q)
        found = arm_worst_case_decoupling(scara, 0.07, q, method="search")
        few = arm_worst_case_decoupling(scara, 0.07, q, method="search", restarts=0)
        assert _is_local_worst(exact, found.signs) and _is_local_worst(exact, few.signs)
        gaps.append(found.margin_db - exact.margin_db)
        bare.append(few.margin_db - exact.margin_db)
    assert np.all(np.abs(gaps) < 1e-9)
    assert min(bare) > -1e-9 and max(bare) > 0.5            # a local worst 0.8 dB above


def test_beyond_21_parameters_auto_searches_and_matches_the_enumeration(monkeypatch):
    two = load_arm(TWO_LINK)
    names = two.parameter_choices()[:22]
    arm = two.with_uncertain_parameters(names)
    q = np.array([0.4, 1.1])
    found = arm_worst_case_decoupling(arm, 0.07, q)                     # auto
    assert found.method == "search" and len(found.parameters) == 22
    monkeypatch.setattr(decoupling, "MAX_EXACT_PARAMETERS", 22)
    exact = arm_worst_case_decoupling(arm, 0.07, q, method="exact")     # 2^22 corners
    assert exact.n_corners == 2 ** 22
    assert found.margin_db == pytest.approx(exact.margin_db, abs=1e-9)


def test_search_checks_its_arguments():
    two = load_arm(TWO_LINK)
    with pytest.raises(ValueError, match="method must be"):
        arm_worst_case_decoupling(two, 0.07, [0.0, 0.5], method="greedy")
    with pytest.raises(ValueError, match="restarts"):
        arm_worst_case_decoupling(two, 0.07, [0.0, 0.5], method="search", restarts=-1)
