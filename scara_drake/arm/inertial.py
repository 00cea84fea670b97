"""Standard inertial parameters of a link and the report's (m, L, I) perturbation, generalised.

A link's ten *standard* parameters (in the link frame, about its origin):
``[m, m cx, m cy, m cz, Jxx, Jyy, Jzz, Jxy, Jxz, Jyz]`` with ``J = I_com + m (|c|^2 1 - c c^T)``
the inertia matrix about the origin (entries of the matrix, so a product of inertia is
``-int x y dm``). The rigid-body dynamics are linear in them (Khalil and Dombre, "Modeling,
Identification and Control of Robots", 2002, ch. 9), which is what the regressor and the
batched worst case use.

The report's App. G scales m_i, I_i and L_i of each link by ``1 + error * sign``. Here, per
moving link ``k`` with joint axis ``a`` and link direction ``u`` (unit vectors in the link
frame, :class:`LinkGeometry`):

* ``mass``: ``m -> m (1 + e s)``, the COM and the central inertia kept;
* ``com``: the COM's offset along the link, ``c -> c + e s (c . u) u``;
* ``inertia``: the inertia about the joint axis through the COM,
  ``I_com -> I_com + e s (a^T I_com a) a a^T``.

For the SCARA (``a = z``, ``u = +-x``, diagonal ``I_com``) these are exactly
``ScaraParameters.perturbed``'s m_i, L_i and I_i (eq. G.1's parameters). A name of a
standard parameter (``link2.mx``) scales that one entry instead.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: The ten standard parameters of a link, in the order of the regressor's columns.
STANDARD_FIELDS: tuple[str, ...] = ("mass", "mx", "my", "mz", "ixx", "iyy", "izz",
                                    "ixy", "ixz", "iyz")
#: The report's three per-link parameters, in ``INERTIAL_FIELDS``' order (m, I, L).
PHYSICAL_FIELDS: tuple[str, ...] = ("mass", "inertia", "com")

_SYM = ((0, 0), (1, 1), (2, 2), (0, 1), (0, 2), (1, 2))


@dataclass(frozen=True)
class LinkGeometry:
    """The joint axis ``axis`` and link direction ``along`` of a moving link (unit, link frame)."""

    name: str
    axis: np.ndarray
    along: np.ndarray


def to_matrix(j6: np.ndarray) -> np.ndarray:
    """(..., 6) [xx, yy, zz, xy, xz, yz] -> (..., 3, 3) symmetric."""
    out = np.empty(j6.shape[:-1] + (3, 3))
    for k, (r, c) in enumerate(_SYM):
        out[..., r, c] = j6[..., k]
        out[..., c, r] = j6[..., k]
    return out


def from_matrix(j: np.ndarray) -> np.ndarray:
    """(..., 3, 3) -> (..., 6) [xx, yy, zz, xy, xz, yz]."""
    return np.stack([j[..., r, c] for r, c in _SYM], axis=-1)


def _shift(m: np.ndarray, c: np.ndarray) -> np.ndarray:
    """m (|c|^2 1 - c c^T), (..., 3, 3): the parallel-axis term."""
    cc = np.einsum("...i,...j->...ij", c, c)
    return m[..., None, None] * (np.einsum("...i,...i->...", c, c)[..., None, None]
                                 * np.eye(3) - cc)


def to_physical(pi: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Standard (..., 10) -> (mass (...), COM (..., 3), central inertia (..., 3, 3))."""
    m = pi[..., 0]
    c = pi[..., 1:4] / m[..., None]
    return m, c, to_matrix(pi[..., 4:10]) - _shift(m, c)


def to_standard(m: np.ndarray, c: np.ndarray, i_com: np.ndarray) -> np.ndarray:
    """(mass, COM, central inertia) -> standard (..., 10)."""
    j = i_com + _shift(m, c)
    return np.concatenate([m[..., None], m[..., None] * c, from_matrix(j)], axis=-1)


def perturb(pi: np.ndarray, geometry: tuple[LinkGeometry, ...], names: tuple[str, ...],
            error: float, signs: np.ndarray) -> np.ndarray:
    """Standard parameters (K, L, 10) of K sign patterns (K, P) of the parameters ``names``.

    ``pi`` (L, 10) is the nominal set of the L moving links (in ``geometry``'s order);
    ``names`` are ``"<link>.<field>"`` with a field of :data:`PHYSICAL_FIELDS` or
    :data:`STANDARD_FIELDS` (physical scalings first, then the standard ones).
    """
    signs = np.atleast_2d(np.asarray(signs, dtype=float))
    K = signs.shape[0]
    scale = {name: 1.0 + error * signs[:, p] for p, name in enumerate(names)}
    m, c, i_com = to_physical(np.broadcast_to(pi, (K,) + pi.shape).copy())
    ones = np.ones(K)
    for k, geo in enumerate(geometry):
        m[:, k] = m[:, k] * scale.get(f"{geo.name}.mass", ones)
        s_com = scale.get(f"{geo.name}.com")
        if s_com is not None:
            along = c[:, k] @ geo.along
            c[:, k] = c[:, k] + ((s_com - 1.0) * along)[:, None] * geo.along
        s_in = scale.get(f"{geo.name}.inertia")
        if s_in is not None:
            i_axis = np.einsum("i,kij,j->k", geo.axis, i_com[:, k], geo.axis)
            i_com[:, k] = i_com[:, k] + ((s_in - 1.0) * i_axis)[:, None, None] * np.outer(
                geo.axis, geo.axis)
    out = to_standard(m, c, i_com)
    for k, geo in enumerate(geometry):
        for f, field in enumerate(STANDARD_FIELDS[1:], start=1):
            s = scale.get(f"{geo.name}.{field}")
            if s is not None:
                out[:, k, f] = out[:, k, f] * s
    return out
