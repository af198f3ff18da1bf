"""Exact feasibility of configurations and the multi-section searches that locate the
boundaries of feasible sets (docs/theory.md §3–§4).

A configuration is feasible when it lies inside the bounds and the assembled region's
complement (``geometry.bound_violation`` ≤ 0) and the peg does not penetrate the fixed
part by more than ``TOL`` (the separating-axis depth of ``geometry.penetration_depth``,
here with the peg's own projections precomputed in the body frame).

>>> from admlib.geometry import rect_task
>>> t = rect_task(6)
>>> bool(is_feasible(t, [0.0, 0.5, 0.0])), bool(is_feasible(t, [0.3, 0.5, 0.0]))
(True, False)
"""
from __future__ import annotations

import numpy as np

from .geometry import Task, bound_violation

__all__ = ["TOL", "feasibility", "is_feasible"]

TOL = 1e-9          # penetration depth that still counts as touching
_M = 15             # points per multi-section step


# ----------------------------------------------------------------------------
# Feasibility, vectorised
# ----------------------------------------------------------------------------
def _sat_prep(task: Task):
    """Constant parts of the separating-axis test (as geometry.penetration_depth)."""
    if "contact.sat" not in task._cache:
        T = task.triangles
        et = np.roll(T, -1, axis=1) - T
        nt = np.stack([et[..., 1], -et[..., 0]], -1)
        nt /= np.linalg.norm(nt, axis=-1, keepdims=True)
        tt = np.einsum("mad,mvd->mav", nt, T)
        P = task.peg
        e = np.roll(P, -1, 0) - P
        npg = np.stack([e[:, 1], -e[:, 0]], -1)
        npg /= np.linalg.norm(npg, axis=-1, keepdims=True)
        pp = npg @ P.T
        task._cache["contact.sat"] = (T, nt.reshape(-1, 2), tt.min(-1).ravel(),
                                      tt.max(-1).ravel(), npg, pp.min(1), pp.max(1))
    return task._cache["contact.sat"]


def _depth(task: Task, q) -> np.ndarray:
    """Same value as :func:`admlib.geometry.penetration_depth` (q of shape (K, 3)),
    about 2.5x faster: the triangles are projected in the body frame, where the peg's
    own projections are constants."""
    T, ntf, tmin, tmax, npg, pmin, pmax = _sat_prep(task)
    K, M = len(q), len(T)
    c, s = np.cos(q[:, 2]), np.sin(q[:, 2])
    dx = T[None, :, :, 0] - q[:, None, None, 0]
    dy = T[None, :, :, 1] - q[:, None, None, 1]
    c3, s3 = c[:, None, None], s[:, None, None]
    bx, by = c3 * dx + s3 * dy, c3 * dy - s3 * dx                  # (K, M, 3) body frame
    pr = bx[..., None] * npg[:, 0] + by[..., None] * npg[:, 1]      # (K, M, 3, n)
    hi1 = np.maximum(np.maximum(pr[:, :, 0], pr[:, :, 1]), pr[:, :, 2])
    lo1 = np.minimum(np.minimum(pr[:, :, 0], pr[:, :, 1]), pr[:, :, 2])
    ov1 = np.minimum(pmax, hi1) - np.maximum(pmin, lo1)            # (K, M, n)
    P = task.peg
    wx = c[:, None] * P[:, 0] - s[:, None] * P[:, 1] + q[:, 0, None]
    wy = s[:, None] * P[:, 0] + c[:, None] * P[:, 1] + q[:, 1, None]
    pr2 = wx[:, :, None] * ntf[:, 0] + wy[:, :, None] * ntf[:, 1]  # (K, n, 3M)
    ov2 = (np.minimum(tmax, pr2.max(1)) - np.maximum(tmin, pr2.min(1))).reshape(K, M, 3)
    return np.minimum(ov1.min(-1), ov2.min(-1)).max(-1)


def feasibility(task: Task, q) -> np.ndarray:
    """f(q) = max(penetration − TOL, bound_violation): feasible ⇔ f ≤ 0.

    >>> from admlib.geometry import rect_task
    >>> t = rect_task(6)
    >>> bool(feasibility(t, [0.0, 0.5, 0.0]) <= 0), bool(feasibility(t, [0.3, 0.5, 0]) <= 0)
    (True, False)
    """
    q = np.asarray(q, float)
    shp = q.shape[:-1]
    q = q.reshape(-1, 3)
    f = bound_violation(task, q)
    bad = ~np.isfinite(q).all(-1)
    f = np.where(bad, np.inf, f)
    rows = np.nonzero(f <= 0)[0]
    if len(rows):
        f[rows] = np.maximum(_depth(task, q[rows]) - TOL, f[rows])
    return f.reshape(shp)


def is_feasible(task: Task, q) -> np.ndarray:
    return feasibility(task, q) <= 0


# ----------------------------------------------------------------------------
# Multi-section search
# ----------------------------------------------------------------------------
def _refine(pred, a, b, iters=9, m=_M):
    """Shrink brackets [a (pred True), b (pred False)] by (m+1)^iters, keeping a True.

    ``pred(x)`` takes x of shape (N, m) (one row per bracket) and returns bools."""
    a = np.array(a, float); b = np.array(b, float)
    t = np.linspace(0, 1, m + 2)[1:-1]
    for _ in range(iters):
        live = a != b
        if not live.any():
            break
        x = a[:, None] + (b - a)[:, None] * t
        ok = np.zeros(x.shape, bool)
        ok[live] = pred(x[live], live)
        nk = ~ok
        ff = np.where(nk.any(1), nk.argmax(1), m)     # first False from the a side
        r = np.arange(len(a))
        na = np.where(ff > 0, x[r, np.maximum(ff - 1, 0)], a)
        nb = np.where(ff < m, x[r, np.minimum(ff, m - 1)], b)
        a, b = np.where(live, na, a), np.where(live, nb, b)
    return a, b


def _minimise(fun, lo, hi, lip=np.inf, iters=16, m=7):
    """Multi-section minimisation of fun over [lo, hi] per row; stops rows at f ≤ 0,
    and rows whose best value exceeds ``lip`` × bracket width (fun is ``lip``-Lipschitz,
    so no point of the bracket can reach 0).

    Returns (found, x) with x the best point seen."""
    lo = np.array(lo, float); hi = np.array(hi, float)
    N = len(lo)
    best = 0.5 * (lo + hi)
    found = np.zeros(N, bool)
    dead = np.zeros(N, bool)
    t = np.linspace(0, 1, m)
    for _ in range(iters):
        live = ~found & ~dead & (hi > lo)
        if not live.any():
            break
        idx = np.nonzero(live)[0]
        x = lo[idx, None] + (hi - lo)[idx, None] * t
        f = fun(x, idx)
        j = np.argmin(f, 1)
        r = np.arange(len(idx))
        best[idx] = x[r, j]
        found[idx] = f[r, j] <= 0
        lo[idx] = x[r, np.maximum(j - 1, 0)]
        hi[idx] = x[r, np.minimum(j + 1, m - 1)]
        dead[idx] = f[r, j] > lip * (hi[idx] - lo[idx])
    return found, best
