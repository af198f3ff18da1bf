"""The geometry of a contact pair and the θ ranges of its feasible set, written once
(docs/theory.md §4).

A single-point contact Vi-Ej (fixed vertex i on peg edge j) or Ei-Vj (peg vertex j on
fixed edge i) holds the peg's pose on a line in (x, y) for each θ:
(x, y) = A + δ·B − R(θ)·(C + δ·D) (world frame), with δ the position along the edge
(peg widths).  Vi-Ej: A the fixed vertex, B = 0, C the peg edge's start and D its unit
direction (body frame); Ei-Vj: A the fixed edge's start, B its unit direction (world),
C the peg vertex (body), D = 0.  :func:`pair_params` builds these once for any list of
contacts; the contact states (:mod:`admlib.contact`), the certificate, the invariance
faces and the simulator's pairs (:mod:`admlib.simulate.pairs`) all read them.

>>> from admlib.configs import Contact
>>> from admlib.geometry import rect_task
>>> p = pair_params(rect_task(6), [Contact("EV", 3, 2)])      # E4-V3: V3 on the wall
>>> p.A.tolist(), p.B.tolist(), p.C.tolist(), p.length.tolist()
([[-0.55, 0.0]], [[0.0, -1.0]], [[-0.5, -6.0]], [6.0])
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .configs import Contact, parse_state
from .feasibility import feasibility, minimise_bracketed, refine_brackets
from .geometry import Task
from .tolerances import EMPTY, ON_EDGE, PARALLEL, STRAIGHT, VERTEX_VERTEX

__all__ = ["PairParams", "pair_params", "convex_corners", "candidates", "flush_angles",
           "single_pose", "single_feasibility", "two_point_pose", "two_point_feasibility",
           "theta_range", "single_theta_range"]

_NT = 25            # uniform θ samples per row (plus flush angles and clusters)
CLUSTER = (1e-9, 1e-7, 1e-5, 1e-4, 1e-3)   # θ offsets sampled next to interval ends


# ----------------------------------------------------------------------------
# Contact parameters: (x, y) = A + δ·B − R(θ)·(C + δ·D)
# ----------------------------------------------------------------------------
def _angle_interval(e, w, lo, hi):
    """θ ∈ [lo, hi] with cross(e, R(θ)·w) ≥ 0, as (a, b) (a > b when empty)."""
    s = math.atan2(w[1], w[0]) - math.atan2(e[1], e[0])
    s = (s + math.pi) % (2 * math.pi) - math.pi
    a1, b1 = max(lo, -s), min(hi, math.pi - s)
    a2, b2 = lo, min(hi, -math.pi - s)
    a3, b3 = max(lo, math.pi - s + math.pi), hi   # θ + s ≥ 2π (never within ±π/2)
    for a, b in ((a1, b1), (a2, b2), (a3, b3)):
        if a <= b:
            return a, b
    return 1.0, -1.0


@dataclass(frozen=True, eq=False)
class PairParams:
    contacts: tuple
    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    length: np.ndarray
    tl: np.ndarray
    th: np.ndarray


def _edge(poly, k):
    a = poly[k]
    b = poly[(k + 1) % len(poly)]
    return a, b - a


def pair_params(task: Task, contacts) -> PairParams:
    b0, b1 = task.bounds.theta
    A, B, C, D, ln, tl, th = [], [], [], [], [], [], []
    peg, fx = task.peg, task.fixed
    for c in contacts:
        if c.kind == "VE":
            a = fx[c.fixed]
            v, d = _edge(peg, c.peg)
            L = float(np.hypot(*d))
            u = d / L
            e_in = a - fx[c.fixed - 1]
            e_out = fx[(c.fixed + 1) % len(fx)] - a
            conds = [(-e_in, u), (e_out, u)]
            A.append(a); B.append((0.0, 0.0)); C.append(v); D.append(u)
        else:
            a1, e = _edge(fx, c.fixed)
            L = float(np.hypot(*e))
            v = peg[c.peg]
            conds = [(e, peg[c.peg - 1] - v), (e, peg[(c.peg + 1) % len(peg)] - v)]
            A.append(a1); B.append(e / L); C.append(v); D.append((0.0, 0.0))
        lo, hi = b0, b1
        for ee, w in conds:
            a_, b_ = _angle_interval(ee, w, b0, b1)
            lo, hi = max(lo, a_), min(hi, b_)
        ln.append(L); tl.append(lo); th.append(hi)
    arr = lambda x: np.array(x, float).reshape(-1, 2)
    return PairParams(tuple(contacts), arr(A), arr(B), arr(C), arr(D), np.array(ln),
                   np.array(tl), np.array(th))


def convex_corners(fixed) -> list[int]:
    """The convex corners of the fixed part's solid (clockwise polygon): the vertices a
    Vi-Ej contact can have (a straight or reflex corner, cross product ≥ −STRAIGHT, has
    none)."""
    out = []
    for i in range(len(fixed)):
        e_in = fixed[i] - fixed[i - 1]
        e_out = fixed[(i + 1) % len(fixed)] - fixed[i]
        if e_in[0] * e_out[1] - e_in[1] * e_out[0] < -STRAIGHT:
            out.append(i)
    return out


def candidates(task: Task) -> tuple:
    """Candidate contacts: every Vi-Ej with a convex fixed vertex, every Ei-Vj, whose
    local non-penetration θ interval is not empty (ends are the flush angles)."""
    fx = task.fixed
    out = [Contact("VE", i, j) for i in convex_corners(fx) for j in range(len(task.peg))]
    out += [Contact("EV", i, j) for i in range(len(fx)) for j in range(len(task.peg))]
    p = pair_params(task, out)
    keep = p.th - p.tl > EMPTY
    return tuple(c for c, k in zip(out, keep) if k)


def flush_angles(task: Task) -> np.ndarray:
    """θ within the bounds at which some peg edge is parallel to some fixed edge."""
    b0, b1 = task.bounds.theta
    pe = np.roll(task.peg, -1, 0) - task.peg
    fe = np.roll(task.fixed, -1, 0) - task.fixed
    ap = np.arctan2(pe[:, 1], pe[:, 0])
    af = np.arctan2(fe[:, 1], fe[:, 0])
    d = (af[None, :] - ap[:, None]).ravel()
    out = []
    for k in (-1, 0, 1):
        t = (d + k * math.pi + math.pi) % (2 * math.pi) - math.pi
        out.append(t[(t >= b0) & (t <= b1)])
    return np.unique(np.concatenate(out + [np.array([0.0]) if b0 <= 0 <= b1 else np.zeros(0)]))


def single_pose(p: PairParams, ci, delta, theta):
    ci, delta, theta = np.broadcast_arrays(ci, delta, theta)
    c, s = np.cos(theta), np.sin(theta)
    w = p.C[ci] + delta[..., None] * p.D[ci]
    rw = np.stack([c * w[..., 0] - s * w[..., 1], s * w[..., 0] + c * w[..., 1]], -1)
    xy = p.A[ci] + delta[..., None] * p.B[ci] - rw
    return np.concatenate([xy, theta[..., None]], -1)


def single_feasibility(task, p, ci, delta, theta):
    return feasibility(task, single_pose(p, ci, delta, theta))


def two_point_pose(p: PairParams, i1, i2, theta):
    """q and (δ1, δ2) of two contacts held together at θ (NaN where parallel)."""
    i1, i2, theta = np.broadcast_arrays(i1, i2, theta)
    c, s = np.cos(theta), np.sin(theta)

    def rot(v):
        return np.stack([c * v[..., 0] - s * v[..., 1], s * v[..., 0] + c * v[..., 1]], -1)

    b1 = p.A[i1] - rot(p.C[i1]); d1 = p.B[i1] - rot(p.D[i1])
    b2 = p.A[i2] - rot(p.C[i2]); d2 = p.B[i2] - rot(p.D[i2])
    r = b2 - b1                                   # δ1·d1 − δ2·d2 = r
    det = -d1[..., 0] * d2[..., 1] + d1[..., 1] * d2[..., 0]
    with np.errstate(divide="ignore", invalid="ignore"):
        x1 = (-r[..., 0] * d2[..., 1] + r[..., 1] * d2[..., 0]) / det
        x2 = (d1[..., 0] * r[..., 1] - d1[..., 1] * r[..., 0]) / det
    bad = np.abs(det) < PARALLEL
    x1 = np.where(bad, np.nan, x1); x2 = np.where(bad, np.nan, x2)
    xy = b1 + x1[..., None] * d1
    return np.concatenate([xy, theta[..., None]], -1), np.stack([x1, x2], -1)


def two_point_feasibility(task, p, i1, i2, theta, strict=False):
    q, dl = two_point_pose(p, i1, i2, theta)
    f = feasibility(task, q)
    L1, L2 = p.length[i1], p.length[i2]
    with np.errstate(invalid="ignore"):
        if strict:      # strictly inside both edges (vertex-vertex is not a state)
            e1, e2 = VERTEX_VERTEX * L1, VERTEX_VERTEX * L2
            out = ((dl[..., 0] <= e1) | (dl[..., 0] >= L1 - e1) | (dl[..., 1] <= e2)
                   | (dl[..., 1] >= L2 - e2))
        else:
            e = ON_EDGE
            out = ((dl[..., 0] < -e) | (dl[..., 0] > L1 + e) | (dl[..., 1] < -e)
                   | (dl[..., 1] > L2 + e))
    return np.where(out | ~np.isfinite(dl).all(-1), np.inf, f)


# ----------------------------------------------------------------------------
# θ range of a single state at given δ
# ----------------------------------------------------------------------------
def _lipschitz(task: Task) -> float:
    """A bound on |∂f/∂θ| along a contact: twice the fixed part's bounding-box diagonal
    plus the peg's diameter (points of the overlap move at most that fast)."""
    fx, pg = task.fixed, task.peg
    return 2.0 * (float(np.hypot(*np.ptp(fx, 0))) + float(np.hypot(*np.ptp(pg, 0))) + 1.0)


def _theta_grid(p: PairParams, ci, flush):
    """Per-row sorted θ grid over the contact's local interval: uniform, clustered at
    the ends and the flush angles."""
    tl, th = p.tl[ci], p.th[ci]
    u = np.linspace(0, 1, _NT)
    g = [tl[:, None] + (th - tl)[:, None] * u]
    cl = np.array(CLUSTER)
    g += [np.minimum(tl[:, None] + cl, th[:, None]), np.maximum(th[:, None] - cl, tl[:, None])]
    if len(flush):
        fl = np.clip(flush[None, :], tl[:, None], th[:, None])
        g += [fl, np.clip(fl - 1e-7, tl[:, None], th[:, None]),
              np.clip(fl + 1e-7, tl[:, None], th[:, None])]
    return np.sort(np.concatenate(g, 1), 1)


def theta_range(task, p, ci, delta, flush, refine=True, seed_fallback=True, bis=30):
    """Feasible θ range at each (contact ci, δ) row: (has, θlo, θhi), boundaries to ~1e-12.

    Rows whose grid has no feasible sample get a minimisation of f over θ around the best
    sample (catches the thin sets near a pinch)."""
    ci = np.asarray(ci, int); delta = np.asarray(delta, float)
    N = len(ci)
    G = _theta_grid(p, ci, flush)
    f = single_feasibility(task, p, ci[:, None], delta[:, None], G)
    ok = f <= 0
    has = ok.any(1)
    r = np.arange(N)
    ilo = np.where(has, ok.argmax(1), 0)
    ihi = np.where(has, G.shape[1] - 1 - ok[:, ::-1].argmax(1), 0)
    tlo, thi = G[r, ilo].copy(), G[r, ihi].copy()
    blo = np.where(ilo > 0, G[r, np.maximum(ilo - 1, 0)], tlo)    # infeasible neighbours
    bhi = np.where(ihi < G.shape[1] - 1, G[r, np.minimum(ihi + 1, G.shape[1] - 1)], thi)
    if seed_fallback and (~has).any():
        idx = np.nonzero(~has)[0]
        j = np.argmin(f[idx], 1)
        lo = G[idx, np.maximum(j - 1, 0)]
        hi = G[idx, np.minimum(j + 1, G.shape[1] - 1)]
        fun = lambda x, k: single_feasibility(task, p, ci[idx][k, None], delta[idx][k, None], x)
        found, xb = minimise_bracketed(fun, lo, hi, _lipschitz(task))
        has[idx] = found
        tlo[idx] = thi[idx] = xb
        blo[idx], bhi[idx] = lo, hi
    if refine and has.any():
        idx = np.nonzero(has)[0]
        cc = np.concatenate([ci[idx], ci[idx]])
        dd = np.concatenate([delta[idx], delta[idx]])
        a = np.concatenate([tlo[idx], thi[idx]])
        b = np.concatenate([blo[idx], bhi[idx]])
        pred = lambda x, live: single_feasibility(task, p, cc[live, None], dd[live, None], x) <= 0
        a, _ = refine_brackets(pred, a, b, iters=bis, m=1)
        tlo[idx], thi[idx] = a[:len(idx)], a[len(idx):]
    return has, tlo, thi


def single_theta_range(task: Task, state_id: str, delta):
    """Feasible θ range of a single state at each δ: (has, θlo, θhi) arrays.

    >>> from admlib.geometry import rect_task
    >>> has, lo, hi = single_theta_range(rect_task(6), "E4-V3", [1.0, 3.0])
    >>> has.tolist(), hi.tolist()
    ([True, True], [0.0, 0.0])
    """
    (c,) = parse_state(task, state_id)
    p = pair_params(task, [c])
    d = np.atleast_1d(np.asarray(delta, float))
    return theta_range(task, p, np.zeros(len(d), int), d, flush_angles(task))
