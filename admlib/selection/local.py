"""Local searches from a few starts: SLSQP on the epigraph problem and a derivative-free
pattern search on the minimax, feasibility first (docs/theory.md §10)."""
from __future__ import annotations

import numpy as np
from scipy.optimize import minimize

from .problem import BOUND_HI, BOUND_LO, INVALID_MARGIN, Problem, evaluate, keys as _keys

__all__ = ["polish", "pattern_search", "multi_polish"]


def polish(problem: Problem, p0, *, objective: bool = True, h: float = 1e-6, maxiter: int = 60):
    """SLSQP on min s s.t. Vm_k(p) ≤ s and m_k(p) ≥ m_min (objective=True), or on
    max s s.t. m_k(p) ≥ s (objective=False: the friction feasibility search).

    Jacobians are forward differences, each a single vectorised call of 6 candidates.
    Returns the polished params if the result is no worse (feasibility first)."""
    p0 = np.asarray(p0, float)
    mmin = problem.task.margin_min
    cache = {}

    def values(p):
        key = p.tobytes()
        if key not in cache:
            P = np.vstack([p, p + h * np.eye(5)])
            ev = evaluate(P, problem, objective=objective)
            m = np.where(np.isfinite(ev.margin), ev.margin, INVALID_MARGIN)
            cache.clear()
            cache[key] = (ev.vm, m)
        return cache[key]

    def cons(x):
        vm, m = values(x[:5])
        if objective:
            return np.concatenate([x[5] - vm[0], m[0] - mmin])
        return m[0] - x[5]

    def cons_jac(x):
        vm, m = values(x[:5])
        rows = []
        if objective:
            J = -(vm[1:] - vm[0]).T / h
            rows.append(np.hstack([J, np.ones((J.shape[0], 1))]))
            Jm = (m[1:] - m[0]).T / h
            rows.append(np.hstack([Jm, np.zeros((Jm.shape[0], 1))]))
        else:
            Jm = (m[1:] - m[0]).T / h
            rows.append(np.hstack([Jm, -np.ones((Jm.shape[0], 1))]))
        return np.vstack(rows)

    vm0, m0 = values(p0)
    s0 = float(vm0[0].max()) if objective and vm0.shape[1] else float(m0[0].min()) if m0.shape[1] else 0.0
    x0 = np.append(p0, s0)
    sign = 1.0 if objective else -1.0
    fun = lambda x: sign * x[5]
    jac = lambda x: np.r_[np.zeros(5), sign]
    bounds = [(lo, hi) for lo, hi in zip(BOUND_LO, BOUND_HI)] + [(None, None)]
    try:
        res = minimize(fun, x0, jac=jac, method="SLSQP", bounds=bounds,
                       constraints=[{"type": "ineq", "fun": cons, "jac": cons_jac}],
                       options={"maxiter": maxiter, "ftol": 1e-10})
        cand = res.x[:5]
    except (ValueError, np.linalg.LinAlgError):
        return p0
    e0 = evaluate(p0[None], problem, objective=objective)
    e1 = evaluate(cand[None], problem, objective=objective)
    k0, k1 = _keys(e0)[0], _keys(e1)[0]
    return cand if k1 < k0 else p0


def pattern_search(problem: Problem, p0, *, seed: int = 0, objective: bool = True,
                   step: float = 0.2, min_step: float = 1e-7, maxiter: int = 400,
                   key=None, free=None):
    """Derivative-free local descent on the minimax (feasibility first): each iteration
    polls ±Δ along a fresh random orthonormal basis (one vectorised call of 10
    candidates), moves to the best improvement and doubles Δ, or halves Δ.

    Robust where SLSQP is not: the objective is a max of smooth functions and the
    constraints jump where a motion becomes invalid.  ``key``: a function of an
    :class:`Evaluation` to minimise instead of the feasibility-first key; ``free``: a
    boolean mask of the coordinates to move (the others stay as in ``p0``)."""
    rng = np.random.default_rng(seed)
    key = _keys if key is None else key
    free = np.ones(5, bool) if free is None else np.asarray(free, bool)
    nf = int(free.sum())
    p = np.clip(np.asarray(p0, float), BOUND_LO, BOUND_HI)
    k = key(evaluate(p[None], problem, objective=objective))[0]
    delta = step
    last = None
    for _ in range(maxiter):
        if delta < min_step:
            break
        Q, _ = np.linalg.qr(rng.normal(size=(nf, nf)))
        D = np.zeros((2 * nf, 5))
        D[:, free] = np.vstack([Q.T, -Q.T])
        dirs = np.vstack([D] + ([last] if last is not None else []))
        cand = np.clip(p + delta * dirs, BOUND_LO, BOUND_HI)
        keys = key(evaluate(cand, problem, objective=objective))
        i = int(np.argmin(keys))
        if keys[i] < k - 1e-15 * max(1.0, abs(k)):
            last = (cand[i] - p) / max(delta, 1e-300)
            p, k = cand[i], keys[i]
            delta = min(2.0 * delta, 1.0)
        else:
            delta *= 0.5
            last = None
    return p


def multi_polish(problem: Problem, starts, *, objective: bool = True, seed: int = 0,
                 max_starts: int = 2):
    """Local descent from the best few distinct starts (the GA's best of each run): pattern
    search, then an SLSQP attempt on the epigraph (kept only if it improves); the best
    by feasibility first, then the objective."""
    uniq = []
    for p in starts:
        p = np.asarray(p, float)
        if not any(np.allclose(p, u, atol=1e-6) for u in uniq):
            uniq.append(p)
    # coarse descent from every start, then full descent from the best few
    coarse = [pattern_search(problem, p, seed=seed + j, objective=objective, min_step=1e-3)
              for j, p in enumerate(uniq)]
    keys = _keys(evaluate(np.array(coarse), problem, objective=objective))
    cands = []
    for j in np.argsort(keys, kind="stable")[:max_starts]:
        p = pattern_search(problem, coarse[j], seed=seed + 100 + int(j), objective=objective,
                           step=2e-3)
        cands.append(polish(problem, p, objective=objective))
    keys = _keys(evaluate(np.array(cands), problem, objective=objective))
    return cands[int(np.argmin(keys))]
