"""Tests written after arm/model.py's mutation run (issue 26, docs/mutation.md), kept apart so
that writing them reset no verdict of that run; checked against the survivors by hand.

The module docstring's contract for the hidden workspace: made on first use per thread and
reused (the AutoDiffXd plant of :meth:`Arm.rest_terms` is one ``ToAutoDiffXd`` per thread
and chain, not one per call), and one per chain.
"""

from __future__ import annotations

import threading

import numpy as np
from test_arm import PUMA, TWO_LINK

from scara_drake.arm import load_arm
from scara_drake.arm import model as model_module


def test_the_workspace_is_made_once_per_thread_and_chain():
    with model_module._WS_LOCK:     # the cache holds at most 64 (thread, chain) entries: start
        model_module._WORKSPACES.clear()      # empty, so that no eviction falls in this test
    two_link, puma = load_arm(TWO_LINK), load_arm(PUMA)
    two_link.mass_matrix([0.1, 0.2])
    ws = model_module._workspace(two_link.chain)
    ad = ws.autodiff()
    two_link.rest_terms([0.1, 0.2])
    puma.mass_matrix(np.zeros(6))                     # another chain in the same thread
    assert model_module._workspace(two_link.chain) is ws
    assert ws.autodiff() is ad
    assert model_module._workspace(puma.chain) is not ws
    heavy = two_link.with_payload(0.8, 0.4)           # the same chain: the same workspace
    heavy.inverse_dynamics([0.1, 0.2], [0.0, 0.0], [0.0, 0.0])
    assert model_module._workspace(heavy.chain) is ws
    other = []
    th = threading.Thread(target=lambda: other.append(model_module._workspace(two_link.chain)))
    th.start()
    th.join()
    assert other[0] is not ws
