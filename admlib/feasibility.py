"""Exact feasibility of configurations and the multi-section searches that locate the
boundaries of feasible sets (docs/theory.md §3–§4).

A configuration is feasible when it lies inside the bounds and the assembled region's
complement (``geometry.bound_violation`` ≤ 0) and the peg does not penetrate the fixed
part by more than ``TOL`` = :data:`admlib.tolerances.TOUCH` (the separating-axis depth
of :func:`admlib.penetration.penetration_depth`).

>>> from admlib.geometry import rect_task
>>> t = rect_task(6)
>>> bool(is_feasible(t, [0.0, 0.5, 0.0])), bool(is_feasible(t, [0.3, 0.5, 0.0]))
(True, False)
"""
from __future__ import annotations

import numpy as np

from .geometry import Task, bound_violation
from .penetration import penetration_depth
from .tolerances import TOUCH

__all__ = ["TOL", "feasibility", "is_feasible", "refine_brackets", "minimise_bracketed"]

TOL = TOUCH         # penetration depth that still counts as touching
_M = 15             # points per multi-section step


# ----------------------------------------------------------------------------
# Feasibility, vectorised
# ----------------------------------------------------------------------------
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
        f[rows] = np.maximum(penetration_depth(task, q[rows]) - TOL, f[rows])
    return f.reshape(shp)


def is_feasible(task: Task, q) -> np.ndarray:
    return feasibility(task, q) <= 0


# ----------------------------------------------------------------------------
# Multi-section search
# ----------------------------------------------------------------------------
def refine_brackets(pred, a, b, iters=9, m=_M):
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


def minimise_bracketed(fun, lo, hi, lip=np.inf, iters=16, m=7):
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
