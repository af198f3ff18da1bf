"""The optimality bound LB and the starting admittances it suggests (docs/theory.md §10)."""
from __future__ import annotations

import numpy as np

from ..configs import ConfigSet
from ..geometry import Task
from ..metric import ideal_twist, second_moments, velocity_metric
from ..screws import AdmittanceError, params_from_admittance
from .problem import BOUND_HI, BOUND_LO

__all__ = ["lower_bound", "bound_seeds"]


def _pattern_min(f, z, dirs, step=0.5, tol=1e-11, maxiter=400):
    """Vectorised compass search: minimise f over rows of z (P, d) along ``dirs`` (m, d)."""
    fz = f(z)
    step = np.full(len(z), step)
    ar = np.arange(len(z))
    for _ in range(maxiter):
        if np.all(step < tol):
            break
        cand = z[:, None] + step[:, None, None] * dirs[None]          # (P, m, d)
        fc = f(cand)
        j = np.argmin(fc, 1)
        best = fc[ar, j]
        better = best < fz
        z = np.where(better[:, None], cand[ar, j], z)
        fz = np.where(better, best, fz)
        step = np.where(better, np.minimum(step * 2.0, 4.0), step * 0.5)
    return z, fz


def lower_bound(task: Task, vs: ConfigSet, *, twists: bool = False):
    """LB = max_k LB_k (docs/theory.md §10.1): no admittance has a worst Vm below it.

    LB_k = min of Vm(t, t_i,k) over the motions that keep a loaded contact: the plane
    {t : w_n,i·t = 0} (the best constrained motion t_ic of thesis fig 2.7); Vm(t0, t_i,k)
    when unloaded.  For a two-point extremal with a loaded contact, each contact's plane
    (with friction an unloaded contact can be held alone) is cut by the other
    contact's non-penetration, w_n,o·t ≥ 0 (both held is its boundary line): every
    mode of the LCP lies in one of these half-planes, so the bound stays valid and is
    tighter than whole planes.  The convex problems are solved all at
    once by a vectorised pattern search (in the plane, then on the boundary line when
    the plane's minimum penetrates)."""
    if vs is None or not len(vs):
        return (0.0, np.zeros(0), np.zeros((0, 3)), np.zeros(0, int)) if twists else (0.0, np.zeros(0))
    t0 = task.t0
    ti = ideal_twist(task, vs.q)
    best_t = np.broadcast_to(t0, (len(vs), 3)).copy()
    best_c = np.full(len(vs), -1)
    S = second_moments(task.peg)
    peg = task.peg
    out = np.asarray(velocity_metric(t0, ti, peg, moments=S), float).copy()
    rows, bases, slots, cuts = [], [], [], []
    for k in range(len(vs)):
        loaded = [i for i in range(vs.nc[k]) if vs.wn[k, i] @ t0 < 0]
        if loaded:
            out[k] = np.inf
        # with friction an unloaded contact can be the only one held (its denominator
        # w_n·A·w < 0 gives φ > 0), so a two-point extremal with a loaded contact takes
        # the half-planes of both contacts
        held = range(vs.nc[k]) if (loaded and vs.nc[k] == 2) else loaded
        for i in held:
            _, _, Vt = np.linalg.svd(vs.wn[k, i][None])
            B = Vt[1:].T                                            # (3, 2) plane basis
            rows.append(k)
            slots.append(i)
            bases.append(B)
            cuts.append(B.T @ vs.wn[k, 1 - i] if vs.nc[k] == 2 else np.zeros(2))
    if rows:
        rows = np.array(rows)
        B = np.array(bases)                                         # (P, 3, 2)
        c = np.array(cuts)                                          # (P, 2): c·z ≥ 0
        tik = ti[rows]
        f = lambda zz: velocity_metric(np.einsum("pij,p...j->p...i", B, zz),
                                       tik[:, None] if zz.ndim == 3 else tik, peg, moments=S)
        ang = np.arange(8) * (np.pi / 4)
        z, fz = _pattern_min(f, np.einsum("pij,pi->pj", B, tik),
                             np.stack([np.cos(ang), np.sin(ang)], -1))
        cn = np.linalg.norm(c, axis=1)
        cut = (cn > 0) & (np.einsum("pj,pj->p", c, z) < 0)
        if cut.any():
            # the minimum over the half-plane lies on its boundary line z = λ·e
            e = np.stack([-c[:, 1], c[:, 0]], -1) / np.where(cn > 0, cn, 1.0)[:, None]
            g = lambda lam: f(lam[..., :1] * (e[:, None] if lam.ndim == 3 else e))
            lam, fl = _pattern_min(g, np.einsum("pj,pj->p", e, z)[:, None],
                                   np.array([[1.0], [-1.0]]))
            z = np.where(cut[:, None], lam * e, z)
            fz = np.where(cut, fl, fz)
        tz = np.einsum("pij,pj->pi", B, z)
        for r, i, v, tt in zip(rows, slots, fz, tz):
            if v < out[r]:
                out[r], best_t[r], best_c[r] = v, tt, i
    if twists:
        return float(out.max()), out, best_t, best_c
    return float(out.max()), out


def bound_seeds(task: Task, vs: ConfigSet, mu: float, n_top: int = 3, per: int = 3, seed: int = 0):
    """Starting admittances that realise the best constrained motion t_ic of the
    extremals with the largest LB_k (where the minimax optimum usually sits).

    For the held contact's wrench w = w_n + μ·s·w_t and u = t_ic − t0 (so φ = 1),
    A = u·uᵀ/(w·u) + Q with Q·w = 0 and Q positive on w⊥ gives A·w = u; a few random Q
    per extremal.  Returned as Cholesky parameters (rows of (m, 5))."""
    lb, lbk, tb, cb = lower_bound(task, vs, twists=True)
    rng = np.random.default_rng(seed)
    out = []
    for k in np.argsort(-lbk, kind="stable")[:n_top]:
        i = cb[k]
        if i < 0:
            continue
        wn, wt = vs.wn[k, i], vs.wt[k, i]
        d = wt @ task.t0
        s = -1.0 if d > 0 else 1.0
        w = wn + mu * s * wt
        u = tb[k] - task.t0
        wu = float(w @ u)
        if wu <= 1e-12:
            continue
        _, _, Vt = np.linalg.svd(w[None])
        P = Vt[1:]                                              # basis of w⊥ (2, 3)
        for _ in range(per):
            M = rng.normal(size=(2, 2))
            Q = P.T @ (M @ M.T + 0.05 * np.eye(2)) @ P
            A = np.outer(u, u) / wu + Q
            A = 0.5 * (A + A.T)
            try:
                out.append(params_from_admittance(A))
            except (AdmittanceError, np.linalg.LinAlgError):   # not SPD in floating point
                continue
    out = [np.clip(p, BOUND_LO, BOUND_HI) for p in out if np.all(np.isfinite(p))]
    return np.array(out) if out else None
