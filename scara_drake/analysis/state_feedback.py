"""Input-output linearisation and decoupling by restricted state feedback (section 3.2, App. F).

Tsirikos and Arvanitis's test (eqs. F.1-F.21) applied to the SCARA with Drake's symbolic
tools (``pydrake.symbolic``: Variables, Jacobians, Lie derivatives). The arm in the form of
eq. F.1/F.24-F.25, x = [q; q'] (eq. F.22), y = q:

    x' = E0(x) + G(x) tau + D(x) xi,   E0 = [q'; -M^-1 h],  G = D = [0; M^-1]

(xi: disturbance torques such as friction, entering like tau). The generalised Markov
parameters M_k = d[L_E0^(k-1) z] [G D] (eq. F.2) are built symbolically. For every
candidate list gamma = (gamma_1, gamma_2, gamma_3) with gamma_i <= n - 1 and
sum gamma_i <= n - p (eq. F.28; 20 candidates, eq. F.29) the DRLD problem is solvable iff

    rank Gamma1(x) - rank Gamma0(x) = p     (F.16)      Delta1(x) = 0     (F.17)

with [Gamma0 Delta0] the rows M_1..M_gamma_i of every output i (eq. F.18) and
[Gamma1 Delta1] those plus the rows M_(gamma_i + 1) (eq. F.19); Gamma are the columns of G,
Delta those of D. Ranks are generic ranks of analytic matrices: the largest numerical rank
at several random states (seeded); "Delta1 = 0" is tested the same way (an analytic
function that vanishes at random points vanishes identically with probability one).

For a solvable candidate the law is (F.20, F.21, F.3) tau = B(x) (a(x) + w) with
R = d[delta*] G, W spanning the kernel of Gamma0, B = W (W^T W)^-1 W^T R^T (R R^T)^-1 P0,
a = -P0^-1 [L_E0^(gamma_i + 1) z_i], P0 = I (rho_0,i = 1). The result is symbolic in x and
the new input w.

App. F's conclusion, which :func:`restricted_state_feedback` reproduces: with disturbances
no candidate satisfies both conditions (gamma = 0 fails F.16, gamma_i >= 1 leaves
Delta1 != 0); without them gamma = (1, 1, 1) is solvable, R = M^-1, B = M and
tau = h + M w: the computed-torque law of eq. 3.1 (eq. F.35).
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, field

import numpy as np
from pydrake.symbolic import Evaluate, Expression, Jacobian, Variable

from .. import dynamics
from ..parameters import ScaraParameters
from ..systems._laws import solve3

__all__ = ["Candidate", "RestrictedStateFeedback", "restricted_state_feedback"]

_N, _P = 6, 3


@dataclass(frozen=True)
class Candidate:
    """One candidate gamma and its tests (eqs. F.16, F.17)."""

    gamma: tuple[int, int, int]
    rank_gamma0: int
    rank_gamma1: int
    delta1_zero: bool

    @property
    def f16(self) -> bool:
        return self.rank_gamma1 - self.rank_gamma0 == _P

    @property
    def f17(self) -> bool:
        return self.delta1_zero

    @property
    def solvable(self) -> bool:
        return self.f16 and self.f17


@dataclass
class RestrictedStateFeedback:
    """Result of :func:`restricted_state_feedback`.

    ``solvable``; ``candidates`` (every gamma of eq. F.29 with its tests); ``gamma`` the
    solving candidate (or None); ``state`` the Variables x1..x6 = [q; q'] and ``w`` the new
    inputs w1..w3; ``control_law`` tau(x, w) as three symbolic Expressions (or None);
    ``B``, ``a`` its parts; ``markov`` the symbolic Markov parameters M_1..M_4 (3 x 6 with
    disturbance, 3 x 3 without); ``conclusion`` a sentence.
    """

    disturbance: bool
    solvable: bool
    candidates: list[Candidate]
    gamma: tuple[int, int, int] | None
    state: np.ndarray
    w: np.ndarray
    control_law: np.ndarray | None
    B: np.ndarray | None
    a: np.ndarray | None
    markov: list[np.ndarray] = field(repr=False)
    conclusion: str = ""

    def evaluate_law(self, q, qd, w) -> np.ndarray:
        """The control law's torque [N m] at a numeric state and input."""
        if self.control_law is None:
            raise ValueError("no control law: the problem is not solvable "
                             f"(disturbance={self.disturbance})")
        env = dict(zip(self.state, np.concatenate([np.asarray(q, float), np.asarray(qd, float)]),
                       strict=True))
        env.update(zip(self.w, np.asarray(w, dtype=float), strict=True))
        return np.asarray(Evaluate(self.control_law.reshape(-1, 1), env), dtype=float).ravel()


def _candidates() -> list[tuple[int, int, int]]:
    """Eq. F.28: gamma_i <= n - 1 and sum gamma_i <= n - p (20 lists for the SCARA)."""
    return [g for g in itertools.product(range(_N), repeat=_P) if sum(g) <= _N - _P]


def _rows(markov: list[np.ndarray], gamma, upto_extra: bool) -> np.ndarray:
    rows = []
    for i, g in enumerate(gamma):
        for k in range(g + (1 if upto_extra else 0)):
            rows.append(markov[k][i])
    return np.array(rows, dtype=object).reshape(len(rows), markov[0].shape[1])


def _numeric(mat: np.ndarray, envs) -> list[np.ndarray]:
    if mat.size == 0:
        return [np.zeros(mat.shape) for _ in envs]
    return [np.asarray(Evaluate(mat, env), dtype=float) for env in envs]


def _generic_rank(vals: list[np.ndarray]) -> int:
    ranks = []
    for v in vals:
        if v.size == 0:
            ranks.append(0)
            continue
        s = np.linalg.svd(v, compute_uv=False)
        ranks.append(int(np.sum(s > 1e-9 * max(1.0, s.max()))))
    return max(ranks)


def restricted_state_feedback(disturbance: bool, *, params: ScaraParameters | None = None,
                              samples: int = 5, seed: int = 0) -> RestrictedStateFeedback:
    """Run the DRLD solvability test of App. F on the SCARA (module docstring).

    ``disturbance``: include the disturbance torques xi (D = [0; M^-1]) or not (D = 0).
    ``params``: the model (nominal when None); ``samples`` random states (seeded) for the
    generic ranks and zero tests.
    """
    if not isinstance(disturbance, bool | np.bool_):
        raise ValueError(f"disturbance must be True or False, got {disturbance!r}")
    if int(samples) < 1:
        raise ValueError(f"samples must be >= 1, got {samples!r}")
    p = ScaraParameters.nominal() if params is None else params
    # numpy's ufuncs on Expression arrays raise spurious floating-point flags (no number is
    # computed here but the seeded evaluations, which are checked): no warnings for them
    with np.errstate(all="ignore"):
        return _derive(disturbance, p, int(samples), seed)


def _derive(disturbance: bool, p: ScaraParameters, samples: int,
            seed: int) -> RestrictedStateFeedback:
    a_bps = p.bps()
    x = np.array([Variable(f"x{i + 1}") for i in range(_N)])
    w = np.array([Variable(f"w{i + 1}") for i in range(_P)])
    q = np.array([Expression(v) for v in x[:3]])
    v = np.array([Expression(s) for s in x[3:]])
    M = dynamics.mass_matrix(q, a_bps)
    h = dynamics.bias(q, v, a_bps)
    one = np.eye(3).astype(object) * Expression(1.0)
    Minv = solve3(M, one)
    E0 = np.concatenate([v, -(Minv @ h)])                       # eq. F.24
    G = np.vstack([np.zeros((3, 3)) * Expression(0.0), Minv])    # eq. F.25
    E = np.hstack([G, G]) if disturbance else G
    m = 3
    # Lie derivatives L_E0^k z and Markov parameters M_k = d[L_E0^(k-1) z] E (eq. F.2)
    lie = [q]
    for _ in range(_N - _P + 1):
        lie.append(Jacobian(lie[-1], x) @ E0)
    markov = [Jacobian(lie[k], x) @ E for k in range(_N - _P + 1)]
    rng = np.random.default_rng(seed)
    envs = [dict(zip(x, np.concatenate([rng.uniform(-np.pi, np.pi, 3), rng.normal(0, 2, 3)]),
                     strict=True)) for _ in range(int(samples))]
    results = []
    for gamma in _candidates():
        rows0 = _rows(markov, gamma, False)
        rows1 = _rows(markov, gamma, True)
        g0, g1 = _numeric(rows0[:, :m], envs), _numeric(rows1[:, :m], envs)
        d1 = _numeric(rows1[:, m:], envs) if disturbance else [np.zeros(0)]
        scale = max(1.0, max(float(np.abs(g).max()) if g.size else 0.0 for g in g1))
        zero = all(d.size == 0 or float(np.abs(d).max()) <= 1e-9 * scale for d in d1)
        results.append(Candidate(gamma, _generic_rank(g0), _generic_rank(g1), zero))
    solving = [c for c in results if c.solvable]
    gamma = solving[0].gamma if solving else None
    B = a = law = None
    if gamma is not None:
        R = np.array([markov[g][i][:m] for i, g in enumerate(gamma)], dtype=object)
        rows0 = _rows(markov, gamma, False)
        if rows0.size and any(np.abs(v).max() > 0 for v in _numeric(rows0[:, :m], envs)):
            raise NotImplementedError("a candidate with Gamma0 != 0 needs W orthogonal to "
                                      "Gamma0 (eq. F.20); not required for the SCARA")
        # W = I (Gamma0 = 0): B = R^T (R R^T)^-1 P0 with P0 = I  (eq. F.20)
        B = R.T @ solve3(R @ R.T, one)
        a = -np.array([lie[g + 1][i] for i, g in enumerate(gamma)], dtype=object)  # (F.21)
        law = B @ (a + w)
    if disturbance:
        conclusion = ("not solvable with disturbance rejection: no candidate satisfies both "
                      "F.16 and F.17 (App. F)" if not solving else
                      f"solvable with disturbance rejection for gamma = {gamma}")
    else:
        conclusion = (f"solvable without disturbances for gamma = {gamma}; the law "
                      "tau = B(x)(a(x) + w) is computed torque, tau = M w + h (eq. F.35)"
                      if solving else "not solvable without disturbances")
    return RestrictedStateFeedback(bool(disturbance), bool(solving), results, gamma, x, w,
                                   law, B, a, markov, conclusion)
