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

__all__ = ["margin", "vertex_velocities", "guidance", "Guidance", "HOME_TOL"]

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


def margin(peg, q, t) -> np.ndarray:
    """m = min over vertices k of −(r_k − r_k*)·v_k / |r_k − r_k*| (THEORY §6).

    ``q`` (K, 3) and ``t`` (C, K, 3) (or any broadcastable leading axes) → m (C, K).
    Vertices within 1e-9 of home are skipped; with every vertex home, m = +inf.

    >>> peg = [[0.5, 0], [-0.5, 0], [-0.5, -1], [0.5, -1]]
    >>> float(margin(peg, [0.0, 1.0, 0.0], [0.0, 1.0, 0.0]))     # moving away
    -1.0
    """
    peg = np.asarray(peg, float)
    q = np.asarray(q, float)
    R = rot2(q[..., 2])
    r = np.einsum("...ij,nj->...ni", R, peg) + q[..., None, :2]    # (K, n, 2)
    d = r - peg                                                    # error of each vertex
    dist = np.hypot(d[..., 0], d[..., 1])
    v = vertex_velocities(peg, q, t)                               # (C, K, n, 2)
    with np.errstate(invalid="ignore", divide="ignore"):
        rate = -np.sum(d * v, -1) / dist
    rate = np.where(dist > HOME_TOL, rate, np.inf)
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
