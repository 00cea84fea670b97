"""The Kalman decomposition of scara_drake.lti.minimal: states no input reaches or no output
sees are removed, the transfer function, names, dt and delays stay. Facts checked: the
minimal order of a model built with known hidden parts (and hidden again by a random
rotation, so that only the numerical staircase can find them), the unchanged frequency
response, and python-control's pole-based tools on the result."""

from __future__ import annotations

import control
import numpy as np
import pytest

from scara_drake.lti import LinearModel
from scara_drake.lti.minimal import controllable_basis, minimal_states, structural_states

F = np.geomspace(0.5, 400.0, 200)
T = 1e-3


def _hidden_parts_model(rng, *, rotate: bool) -> tuple[LinearModel, int]:
    """A discrete 2-in 1-out model: 4 states both reachable and seen (a minimal core), 3
    reached but not seen, 2 seen but not reached, 1 neither (the Kalman form), in the
    Kalman coordinates or rotated by a random orthogonal matrix."""
    blocks = [(4, True, True), (3, True, False), (2, False, True), (1, False, False)]
    n = sum(b[0] for b in blocks)
    A = np.zeros((n, n))
    B = np.zeros((n, 2))
    C = np.zeros((1, n))
    off = {}
    k = 0
    for size, reach, seen in blocks:
        s = slice(k, k + size)
        off[(reach, seen)] = s
        A[s, s] = np.diag(rng.uniform(0.3, 0.95, size)) + 0.05 * rng.standard_normal((size,
                                                                                      size))
        if reach:
            B[s] = rng.standard_normal((size, 2))
        if seen:
            C[0, s] = rng.standard_normal(size)
        k += size
    co, cn, no, nn = off[(True, True)], off[(True, False)], off[(False, True)], \
        off[(False, False)]
    # Kalman's couplings: the reachable part is invariant, the unseen part is invariant
    A[co, no] = 0.1 * rng.standard_normal((4, 2))
    A[cn, co] = 0.1 * rng.standard_normal((3, 4))
    A[cn, nn] = 0.1 * rng.standard_normal((3, 1))
    A[nn, :] = np.where(np.arange(n)[None, :] == nn.start, A[nn, :], 0.0)
    A[cn, no] = 0.1 * rng.standard_normal((3, 2))
    D = rng.standard_normal((1, 2))
    if rotate:
        Q, _ = np.linalg.qr(rng.standard_normal((n, n)))
        A, B, C = Q.T @ A @ Q, Q.T @ B, C @ Q
    return LinearModel(A, B, C, D, dt=T, input_names=("a", "b"), output_names=("y",)), 4


@pytest.mark.parametrize("rotate", [False, True])
def test_minimal_keeps_the_four_states_both_reached_and_seen(rng, rotate):
    m, order = _hidden_parts_model(rng, rotate=rotate)
    r = m.minimal()
    assert r.n_states == order
    np.testing.assert_allclose(r.frf(F), m.frf(F), rtol=1e-10)
    assert (r.dt, r.input_names, r.output_names) == (T, ("a", "b"), ("y",))
    # the kept poles are the core's: the hidden ones are gone
    sys = m.to_control()
    assert sys.nstates == order and sys.input_labels == ["a", "b"]
    assert m.to_control(minimal=False).nstates == m.n_states


def test_structural_pass_keeps_the_states_untouched(rng):
    m, _ = _hidden_parts_model(rng, rotate=False)
    keep = structural_states(m.A, m.B, m.C)
    assert keep.tolist() == [True] * 4 + [False] * 6
    A, B, C = minimal_states(m.A, m.B, m.C)
    np.testing.assert_array_equal(A, m.A[:4, :4])          # exactly the same numbers
    np.testing.assert_array_equal(B, m.B[:4])
    np.testing.assert_array_equal(C, m.C[:, :4])


def test_a_channel_of_a_diagonal_mimo_model_sheds_the_other_channels_integrators():
    """diag(1/(z - 1)^2) selected at [0, 0]: two poles at z = 1, not six."""
    one = LinearModel.from_tf([T * T], [1.0, -2.0, 1.0], dt=T)
    A = np.kron(np.eye(3), one.A)
    B = np.kron(np.eye(3), one.B)
    C = np.kron(np.eye(3), one.C)
    mimo = LinearModel(A, B, C, np.zeros((3, 3)), dt=T)
    ch = mimo.select(outputs=[0], inputs=[0])
    assert ch.n_states == 6 and ch.minimal().n_states == 2
    np.testing.assert_allclose(ch.minimal().frf(F), one.frf(F), rtol=1e-12)
    # a 5 Hz PD by backward difference (kp = w^2, kd = 2 w): negative feedback is stable
    w = 2 * np.pi * 5.0
    pd = LinearModel.from_tf([w * w + 2 * w / T, -2 * w / T], [1.0, 0.0], dt=T)
    loop = ch.series(pd).to_control()
    assert loop.nstates == 3
    assert np.all(np.abs(control.feedback(loop, 1).poles()) < 1.0)
    assert np.sum(np.isclose(np.abs(control.feedback(
        ch.series(pd).to_control(minimal=False), 1).poles()), 1.0)) == 4


def test_static_and_empty_models_and_bad_tolerances():
    static = LinearModel(np.zeros((0, 0)), np.zeros((0, 1)), np.zeros((1, 0)), [[2.0]], dt=T)
    assert static.minimal().n_states == 0 and static.to_control().dcgain() == 2.0
    unseen = LinearModel([[0.5]], [[1.0]], [[0.0]], [[1.0]], dt=T)
    assert unseen.minimal().n_states == 0
    assert controllable_basis(np.eye(2), np.zeros((2, 1))).shape == (2, 0)
    for bad in (-1e-3, 1.0, float("nan"), "1e-9", True):
        with pytest.raises(ValueError, match="rtol"):
            unseen.minimal(rtol=bad)


def test_a_badly_scaled_minimal_model_keeps_its_transfer_function():
    """A slow 3 x 2 plant (poles near -3) in series with companion-form Pade(6) delays of
    2 ms and 0.5 ms on two outputs (coefficients up to 1e25, poles up to 2e4 rad/s): all
    17 states are reached and seen (distinct poles, no zero of the delays cancels one),
    yet the staircase's rank decisions at rtol = 1e-9 of ||A|| dropped 5 of them and
    changed the response by 68 %. Whatever a cut removes, the result must keep the
    transfer function: diag(1, e^{-jw 2ms}, e^{-jw 0.5ms}) C (jwI - A)^-1 B below 40 Hz,
    where a 6th-order Pade is exact to 1e-12."""
    rng = np.random.default_rng(3)
    A = rng.normal(size=(5, 5)) - 3 * np.eye(5)
    B, C = rng.normal(size=(5, 2)), rng.normal(size=(3, 5))
    blocks = [control.ss([], [], [], [[1.0]])]
    for tau in (2e-3, 5e-4):
        blocks.append(control.tf2ss(control.tf(*control.pade(tau, 6))))
    full = control.series(control.ss(A, B, C, np.zeros((3, 2))), control.append(*blocks))
    Ar, Br, Cr = minimal_states(full.A, full.B, full.C)
    for w in 2 * np.pi * np.array([0.3, 1.0, 7.0, 40.0]):
        ref = np.exp(-1j * w * np.array([0.0, 2e-3, 5e-4]))[:, None] * (
            C @ np.linalg.solve(1j * w * np.eye(5) - A, B))
        got = Cr @ np.linalg.solve(1j * w * np.eye(Ar.shape[0]) - Ar, Br)
        assert np.max(np.abs(got - ref)) < 1e-6 * np.max(np.abs(ref))
