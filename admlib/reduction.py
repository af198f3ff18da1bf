"""Error reduction: the per-vertex margin and force guidance (THEORY §6).

Wiemer's criterion (thesis §1.2): every peg vertex must move toward its own assembled
position.  The margin m of a motion is the slowest rate, in units of the nominal speed,
at which any vertex closes on home.  A configuration is force-guided under A when, at
every friction corner, the motion is valid and m ≥ m_min.

>>> import numpy as np
>>> from admlib.geometry import rect_task
>>> task = rect_task(6)
>>> float(margin(task.peg, [0.0, 1.0, 0.0], [0.0, -1.0, 0.0]))   # straight down: every vertex closes at 1
1.0
"""
from __future__ import annotations

import numpy as np

from .geometry import rot2
from .motion import friction_corners, resolve_motion

__all__ = ["margin", "margin_matrix", "vertex_velocities", "guidance", "Guidance", "HOME_TOL"]

HOME_TOL = 1e-9


def vertex_velocities(peg, q, t) -> np.ndarray:
    """World velocities of the peg vertices, shape (..., n, 2), for body twists t (..., 3)
    at configurations q (broadcast with t's leading axes)."""
    peg = np.asarray(peg, float)
    q = np.asarray(q, float)
    t = np.asarray(t, float)
    vb = t[..., None, :2] + t[..., None, 2:3] * np.stack([-peg[:, 1], peg[:, 0]], -1)
    R = rot2(q[..., 2])                                         # (..., 2, 2)
    return (R[..., None, :, :] @ vb[..., None])[..., 0]


def margin_matrix(peg, q) -> tuple[np.ndarray, np.ndarray]:
    """Rows E_k with rate_k = −E_k·t for body twists t (THEORY §6), and a home mask.

    rate_k = −(r_k − r_k*)·R(θ)(v + ω × p_k)/|r_k − r_k*| = −e_k·(v + ω × p_k), with
    e_k = R(θ)ᵀ(r_k − r_k*)/|r_k − r_k*|, so E_k = (e_x, e_y, e_y·x_k − e_x·y_k).
    Returns E (K, n, 3) and ``home`` (K, n), true for vertices within 1e-9 of home."""
    peg = np.asarray(peg, float)
    q = np.asarray(q, float)
    R = rot2(q[..., 2])
    r = np.einsum("...ij,nj->...ni", R, peg) + q[..., None, :2]    # (K, n, 2)
    d = r - peg
    dist = np.hypot(d[..., 0], d[..., 1])
    home = dist <= HOME_TOL
    e = np.einsum("...ji,...nj->...ni", R, d) / np.where(home, 1.0, dist)[..., None]
    E = np.stack([e[..., 0], e[..., 1], e[..., 1] * peg[:, 0] - e[..., 0] * peg[:, 1]], -1)
    return E, home


def margin(peg, q, t, *, matrix=None) -> np.ndarray:
    """m = min over vertices k of −(r_k − r_k*)·v_k / |r_k − r_k*| (THEORY §6).

    ``q`` (K, 3) and ``t`` (C, K, 3) (or any broadcastable leading axes) → m (C, K).
    Vertices within 1e-9 of home are skipped; with every vertex home, m = +inf.
    ``matrix``: a precomputed :func:`margin_matrix` of (peg, q).

    >>> peg = [[0.5, 0], [-0.5, 0], [-0.5, -1], [0.5, -1]]
    >>> float(margin(peg, [0.0, 1.0, 0.0], [0.0, 1.0, 0.0]))     # moving away
    -1.0
    """
    E, home = margin_matrix(peg, q) if matrix is None else matrix
    t = np.asarray(t, float)
    rate = -(E[..., 0] * t[..., None, 0] + E[..., 1] * t[..., None, 1]
             + E[..., 2] * t[..., None, 2])
    rate = np.where(home, np.inf, rate)
    return rate.min(-1)


class Guidance:
    """Force guidance of a configuration set under many admittances (THEORY §5–§6).

    Attributes (arrays over candidates C and configurations K):
    ``margin`` (C, K): the worst margin over the friction corners (−inf where a motion is
    invalid); ``valid`` (C, K): every corner's motion valid; ``corner_margins``
    (corners, C, K).
    """

    def __init__(self, margin, valid, corner_margins):
        self.margin = margin
        self.valid = valid
        self.corner_margins = corner_margins

    def guided(self, m_min: float):
        return self.valid & (self.margin >= m_min)


def guidance(A, configs, peg, t0, mu: float) -> Guidance:
    """Evaluate force guidance at every friction corner μ' ∈ {0, μ} per contact.

    ``A`` (C, 3, 3); ``configs``: a :class:`admlib.configs.ConfigSet`.  An invalid
    motion counts as margin −inf.
    """
    A = np.asarray(A, float)
    if A.ndim == 2:
        A = A[None]
    corners = friction_corners(mu, configs.nc) if mu > 0 else friction_corners(0.0, configs.nc)[:1]
    if mu > 0 and np.all(configs.nc == 1):
        corners = corners[:2]
    ms, vs = [], []
    for c in corners:
        mot = resolve_motion(A, configs.wn, configs.wt, configs.nc, t0, c)
        m = margin(peg, configs.q, mot.t)
        ms.append(np.where(mot.valid, m, -np.inf))
        vs.append(mot.valid)
    ms = np.stack(ms)
    return Guidance(ms.min(0), np.all(np.stack(vs), 0), ms)
