"""Error reduction: the per-vertex margin and force guidance (docs/theory.md §6).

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

from . import mechanics as _mechanics
from .geometry import rot2
from .motion import friction_corners, resolve_corners

__all__ = ["margin", "margin_matrix", "vertex_velocities", "constraint_margins", "corner_list",
           "HOME_TOL"]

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
    """Rows E_k with rate_k = −E_k·t for body twists t (docs/theory.md §6), and a home mask.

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
    """m = min over vertices k of −(r_k − r_k*)·v_k / |r_k − r_k*| (docs/theory.md §6).

    ``q`` (K, 3) and ``t`` (C, K, 3) (or any broadcastable leading axes) → m (C, K).
    Vertices within 1e-9 of home are skipped; with every vertex home, m = +inf.
    ``matrix``: a precomputed :func:`margin_matrix` of (peg, q).

    >>> peg = [[0.5, 0], [-0.5, 0], [-0.5, -1], [0.5, -1]]
    >>> float(margin(peg, [0.0, 1.0, 0.0], [0.0, 1.0, 0.0]))     # moving away
    -1.0
    """
    E, home = margin_matrix(peg, q) if matrix is None else matrix
    t = np.asarray(t, float)
    if (_mechanics.COMPILED and E.ndim == 3 and t.ndim == 4 and t.shape[2] == E.shape[0]
            and t.shape[3] == 3):
        return _mechanics.margin_loops(E, home, t)           # the same arithmetic, compiled
    rate = -(E[..., 0] * t[..., None, 0] + E[..., 1] * t[..., None, 1]
             + E[..., 2] * t[..., None, 2])
    rate = np.where(home, np.inf, rate)
    return rate.min(-1)


def corner_list(mu: float, nc):
    """The friction corners to check for a set of configurations (docs/theory.md §5):
    μ' = 0 alone when μ = 0; {0, μ} when every configuration has one contact; the four
    corners of [0, μ]² otherwise."""
    if mu <= 0:
        return friction_corners(0.0, nc)[:1]
    if np.all(np.asarray(nc) == 1):
        return friction_corners(mu, nc)[:2]
    return friction_corners(mu, nc)


def _cached_matrix(task, cs):
    """margin_matrix of a ConfigSet, cached on the (immutable) set.  For a task whose
    bounds must be invariant (docs/theory.md §16) the bound faces a configuration lies on
    are appended as rows (:func:`admlib.invariance.face_rows`)."""
    inv = bool(getattr(task, "invariant_bounds", False))
    key = ("_admlib_margin_matrix", inv, task.bounds if inv else None,
           tuple(task.tip) if inv else None)
    store = getattr(cs, "__dict__", {}).get("_admlib_margin_cache")
    if store is None:
        store = {}
        object.__setattr__(cs, "_admlib_margin_cache", store)
    cached = store.get(key)
    if cached is None:
        E, home = margin_matrix(task.peg, cs.q)
        if inv and len(cs):
            from .invariance import face_rows
            G, off = face_rows(task, cs.q)
            E, home = np.concatenate([E, G], 1), np.concatenate([home, off], 1)
        cached = (E, home)
        store[key] = cached
    return cached


def constraint_matrix(task, cs):
    """The margin matrix (E, home) of a ConfigSet with the task's bound faces, cached on
    the set (:func:`_cached_matrix`): the public name for other modules."""
    return _cached_matrix(task, cs)


def constraint_margins(A, task, cs, mu: float, corners=None):
    """Margins at every friction corner, (corners, C, K), with invalid motions at −inf,
    and validity (C, K): every corner's motion valid.  With ``task.invariant_bounds`` a
    configuration's margin also takes the inward rates of the bound faces it lies on
    (docs/theory.md §16).

    The one home of the margin-over-friction-corners computation (docs/theory.md §5–§6).
    ``A`` (C, 3, 3) or (3, 3); ``cs``: a :class:`admlib.configs.ConfigSet`; ``corners``:
    a list of (K, 2) friction settings replacing the corners of ``mu`` (used to check
    μ' inside [0, μ]).  One-contact rows take the first two corners; where a list holds
    more, their margins repeat (harmless for a minimum over corners)."""
    A = np.asarray(A, float)
    if A.ndim == 2:
        A = A[None]
    C, K = A.shape[0], len(cs)
    n_one = None if corners is None else len(corners)
    corners = corner_list(mu, cs.nc) if corners is None else corners
    nco = len(corners)
    n_one = min(2, nco) if n_one is None else n_one
    ms = np.full((nco, C, K), np.inf)
    valid = np.ones((C, K), bool)
    E, home = _cached_matrix(task, cs)
    for rows, cl in ((cs.nc == 1, corners[:n_one]), (cs.nc == 2, corners)):
        if not rows.any():
            continue
        idx = np.nonzero(rows)[0]
        n = len(cl)
        mus = np.stack([c[idx] for c in cl])                           # (n, k, 2)
        mot = resolve_corners(A, cs.wn[idx], cs.wt[idx], cs.nc[idx], task.t0, mus)
        m = margin(task.peg, None, mot.t, matrix=(E[idx], home[idx]))  # (C, n, k)
        m = np.where(mot.valid, m, -np.inf)
        ms[:n, :, idx] = np.swapaxes(m, 0, 1)
        if n < nco:
            ms[n:, :, idx] = np.swapaxes(m, 0, 1)[np.arange(nco - n) % n]
        valid[:, idx] &= mot.valid.all(1)
    return ms, valid
