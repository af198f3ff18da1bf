"""Admittance selection: the velocity minimax, the friction baseline, certification and
the optimality bound (THEORY §8–§10; thesis §2.4.3, appendix G, appendix D).

The search space is the five Cholesky parameters of A with a11 = 1 (positive definite
by construction, :func:`admlib.screws.admittance_from_params`).  Every evaluation is
one vectorised call over a whole population of candidates.

- :func:`evaluate` — objective and constraints of a population.
- :func:`genetic_search` — the thesis's GA (DEAP): population 30, 300 generations,
  stall limit 15, 3 elites, crossover fraction 0.3, rank selection, 4 sequential runs
  each seeded with the previous best; feasibility first, then the objective.
- :func:`polish` — SLSQP on the epigraph problem min s s.t. Vm_k ≤ s, margins ≥ m_min.
- :func:`select_velocity`, :func:`select_friction` — the two methods, with certification
  by exchange on dense grids and the lower bound LB.
"""
from __future__ import annotations

import math
import random
import threading
import time
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import minimize

from .configs import ConfigSet
from .geometry import Task
from .metric import ideal_twist, second_moments, velocity_metric
from .motion import friction_corners, resolve_corners, resolve_motion
from .reduction import margin as vertex_margin, margin_matrix
from .screws import admittance_from_params, params_from_admittance

__all__ = ["GASettings", "Problem", "Evaluation", "evaluate", "genetic_search", "polish",
           "lower_bound", "mu_max_of", "select_velocity", "select_friction", "Selection"]

# Initial range of the five parameters (l21, log l22, l31, l32, log l33).
PARAM_LO = np.array([-2.0, -3.0, -4.0, -3.0, -5.0])
PARAM_HI = np.array([2.0, 2.0, 4.0, 3.0, 1.0])
# Hard bounds of the search: keep A well conditioned (a22, a33 not vanishing).
BOUND_LO = np.array([-4.0, -3.0, -8.0, -6.0, -6.0])
BOUND_HI = np.array([4.0, 3.0, 8.0, 6.0, 2.0])
INVALID_MARGIN = -1.0      # stand-in margin of an invalid motion, for the search only
MU_CAP = 2.0               # friction selection searches μ in [0, MU_CAP]


@dataclass(frozen=True)
class GASettings:
    """Thesis appendix G settings (MATLAB ga), as the default."""

    population: int = 30
    generations: int = 300
    stall: int = 15
    elites: int = 3
    crossover_fraction: float = 0.3
    runs: int = 4
    tol: float = 1e-8


@dataclass
class Problem:
    """A selection problem: the constraint set (force guidance at every friction corner
    for μ' ∈ [0, mu]) and the velocity set (Vm at μ' = mu)."""

    task: Task
    constraint: ConfigSet
    velocity: ConfigSet | None
    mu: float
    evaluations: int = 0
    _ti: np.ndarray | None = field(default=None, repr=False)

    def __post_init__(self):
        self._S = second_moments(self.task.peg)
        if self.velocity is not None and len(self.velocity):
            self._ti = ideal_twist(self.task, self.velocity.q)


@dataclass
class Evaluation:
    """Objective and constraints of C candidates.

    ``vm`` (C, Kv); ``margin`` (C, Kc): worst margin over the friction corners, with
    invalid motions at −inf; ``valid`` (C, Kc); ``worst`` (C,): max Vm; ``violation``
    (C,): Σ max(0, m_min − m) with invalid motions counted at INVALID_MARGIN.
    """

    vm: np.ndarray
    margin: np.ndarray
    valid: np.ndarray
    worst: np.ndarray
    violation: np.ndarray

    @property
    def feasible(self):
        return self.violation <= 0

    @property
    def min_margin(self):
        return self.margin.min(-1) if self.margin.shape[-1] else np.full(len(self.worst), np.inf)


def _corner_list(mu: float, nc):
    if mu <= 0:
        return friction_corners(0.0, nc)[:1]
    if np.all(np.asarray(nc) == 1):
        return friction_corners(mu, nc)[:2]
    return friction_corners(mu, nc)


def constraint_margins(A, task: Task, cs: ConfigSet, mu: float):
    """Margins (corners, C, K) with invalid motions at −inf, and validity (C, K)."""
    A = np.asarray(A, float)
    if A.ndim == 2:
        A = A[None]
    C, K = A.shape[0], len(cs)
    corners = _corner_list(mu, cs.nc)
    nco = len(corners)
    ms = np.full((nco, C, K), np.inf)
    valid = np.ones((C, K), bool)
    E, home = _margin_matrix(task, cs)
    for rows, cl in ((cs.nc == 1, corners[:min(2, nco)]), (cs.nc == 2, corners)):
        if not rows.any():
            continue
        idx = np.nonzero(rows)[0]
        n = len(cl)
        mus = np.stack([c[idx] for c in cl])                           # (n, k, 2)
        mot = resolve_corners(A, cs.wn[idx], cs.wt[idx], cs.nc[idx], task.t0, mus)
        m = vertex_margin(task.peg, None, mot.t, matrix=(E[idx], home[idx]))   # (C, n, k)
        m = np.where(mot.valid, m, -np.inf)
        ms[:n, :, idx] = np.swapaxes(m, 0, 1)
        if n < nco:
            ms[n:, :, idx] = np.swapaxes(m, 0, 1)[np.arange(nco - n) % n]
        valid[:, idx] &= mot.valid.all(1)
    return ms, valid


def _margin_matrix(task, cs):
    """margin_matrix of a ConfigSet, cached on the (immutable) set."""
    key = "_admlib_margin_matrix"
    cached = getattr(cs, "__dict__", {}).get(key)
    if cached is None:
        cached = margin_matrix(task.peg, cs.q)
        object.__setattr__(cs, key, cached)
    return cached


def velocity_values(A, problem: Problem):
    """Vm of every velocity extremal at μ' = mu, shape (C, Kv)."""
    vs = problem.velocity
    A = np.asarray(A, float)
    if vs is None or not len(vs):
        return np.zeros((A.shape[0], 0))
    mot = resolve_motion(A, vs.wn, vs.wt, vs.nc, problem.task.t0, problem.mu)
    return velocity_metric(mot.t, problem._ti[None], problem.task.peg, moments=problem._S)


def evaluate(params, problem: Problem, *, objective: bool = True) -> Evaluation:
    """Evaluate a population of parameter vectors (C, 5) in one vectorised call."""
    P = np.atleast_2d(np.asarray(params, float))
    A = admittance_from_params(P)
    problem.evaluations += len(P)
    if len(problem.constraint):
        cm, valid = constraint_margins(A, problem.task, problem.constraint, problem.mu)
        m = cm.min(0)
        capped = np.where(np.isfinite(m), m, INVALID_MARGIN)
        capped = np.minimum(capped, problem.task.margin_min + 1.0)
        viol = np.maximum(0.0, problem.task.margin_min - capped).sum(-1)
    else:
        m = np.zeros((len(P), 0))
        valid = np.ones((len(P), 0), bool)
        viol = np.zeros(len(P))
    if objective:
        vm = velocity_values(A, problem)
        worst = vm.max(-1) if vm.shape[-1] else np.zeros(len(P))
    else:
        vm = np.zeros((len(P), 0))
        worst = -np.where(np.isfinite(m), m, INVALID_MARGIN).min(-1) if m.shape[-1] else np.zeros(len(P))
    return Evaluation(vm, m, valid, worst, viol)


def _keys(ev: Evaluation) -> np.ndarray:
    """Feasibility first, then the objective: one scalar key to minimise."""
    return np.where(ev.violation > 0, 1e6 + ev.violation, ev.worst)


# ----------------------------------------------------------------------------
# The genetic algorithm (DEAP)
# ----------------------------------------------------------------------------
class _ThreadRandom:
    """Stands in for the ``random`` module inside DEAP's operators: draws come from the
    calling thread's own ``random.Random`` while a search runs there, else from the
    global module.  A Dask worker's own threads also draw from the global ``random``;
    without this, their draws would interleave with the GA's and break determinism."""

    _local = threading.local()

    def __getattr__(self, name):
        return getattr(getattr(self._local, "rng", None) or random, name)

    def use(self, rng):
        self._local.rng = rng


_DEAP_RANDOM = _ThreadRandom()


def _toolbox():
    from deap import base, creator, tools
    import deap.tools.crossover
    import deap.tools.selection
    deap.tools.crossover.random = _DEAP_RANDOM
    deap.tools.selection.random = _DEAP_RANDOM
    if not hasattr(creator, "AdmFitness"):
        creator.create("AdmFitness", base.Fitness, weights=(1.0,))   # rank-scaled, higher is better
        creator.create("AdmIndividual", list, fitness=creator.AdmFitness)
    tb = base.Toolbox()
    tb.register("mate", tools.cxUniform, indpb=0.5)           # MATLAB 'scattered'
    tb.register("select", tools.selStochasticUniversalSampling)
    return tb, creator, tools


def genetic_search(problem: Problem, seed: int, settings: GASettings = GASettings(),
                   init=None, objective: bool = True, stop_when_feasible: bool = False,
                   progress=None):
    """The thesis's GA: ``settings.runs`` sequential runs, each seeded with the previous
    best.  Returns (best params, best Evaluation, generations run).

    Deterministic for a given seed: DEAP's operators draw from a ``random.Random(seed)``
    of this thread (see :class:`_ThreadRandom`), and the global ``random`` and
    ``numpy.random`` are seeded too, in the process that runs the search."""
    tb, creator, tools = _toolbox()
    random.seed(seed)
    np.random.seed(seed % (2 ** 32))
    pyrng = random.Random(seed)
    _DEAP_RANDOM.use(pyrng)
    rng = np.random.default_rng(seed)
    span = PARAM_HI - PARAM_LO
    best_p, best_key, best_ev = None, math.inf, None
    gens_total = 0
    seeds = [] if init is None else [np.asarray(x, float) for x in np.atleast_2d(init)]
    run_bests = []
    for run in range(settings.runs):
        pop = rng.uniform(PARAM_LO, PARAM_HI, (settings.population, 5))
        extra = ([best_p] if best_p is not None else []) + (seeds if run == 0 else [])
        for k, x in enumerate(extra[: settings.population]):
            pop[k] = x
        ev = evaluate(pop, problem, objective=objective)
        keys = _keys(ev)
        stall, last_best = 0, keys.min()
        sigma = 0.25 * span                  # adaptive mutation step (MATLAB adaptfeasible)
        for gen in range(settings.generations):
            gens_total += 1
            order = np.argsort(keys, kind="stable")
            n_el = settings.elites
            n_x = int(round(settings.crossover_fraction * (settings.population - n_el)))
            n_mut = settings.population - n_el - n_x
            inds = [creator.AdmIndividual(pop[i].tolist()) for i in range(len(pop))]
            ranks = np.empty(len(pop))
            ranks[order] = np.arange(1, len(pop) + 1)
            for ind, r in zip(inds, ranks):
                ind.fitness.values = (1.0 / math.sqrt(r),)     # MATLAB rank scaling
            parents = tb.select(inds, 2 * n_x + n_mut)
            children = [pop[i].copy() for i in order[:n_el]]
            for k in range(n_x):
                a = creator.AdmIndividual(parents[2 * k][:])
                b = creator.AdmIndividual(parents[2 * k + 1][:])
                tb.mate(a, b)
                children.append(np.array(a))
            for k in range(n_mut):
                x = np.array(parents[2 * n_x + k][:])
                x = x + np.array([pyrng.gauss(0.0, 1.0) for _ in range(5)]) * sigma
                children.append(x)
            pop = np.clip(np.array(children), BOUND_LO, BOUND_HI)
            ev = evaluate(pop, problem, objective=objective)
            keys = _keys(ev)
            kmin = keys.min()
            if progress is not None:
                progress(1)
            if stop_when_feasible and np.any(ev.feasible):
                break
            if last_best - kmin > settings.tol * max(1.0, abs(last_best)):
                stall, last_best = 0, kmin
                sigma = np.minimum(sigma * 1.5, 0.5 * span)
            else:
                stall += 1
                sigma = np.maximum(sigma * 0.7, 1e-5 * span)
                if stall >= settings.stall:
                    break
        i = int(np.argmin(keys))
        run_bests.append(pop[i].copy())
        if keys[i] < best_key:
            best_key, best_p = keys[i], pop[i].copy()
        if stop_when_feasible and best_key < 1e6:
            break
    _DEAP_RANDOM.use(None)
    best_ev = evaluate(best_p[None], problem, objective=objective)
    return best_p, best_ev, gens_total, np.array(run_bests)


# ----------------------------------------------------------------------------
# Local polish of the epigraph problem
# ----------------------------------------------------------------------------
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
                   step: float = 0.2, min_step: float = 1e-7, maxiter: int = 400):
    """Derivative-free local descent on the minimax (feasibility first): each iteration
    polls ±Δ along a fresh random orthonormal basis (one vectorised call of 10
    candidates), moves to the best improvement and doubles Δ, or halves Δ.

    Robust where SLSQP is not: the objective is a max of smooth functions and the
    constraints jump where a motion becomes invalid."""
    rng = np.random.default_rng(seed)
    p = np.clip(np.asarray(p0, float), BOUND_LO, BOUND_HI)
    k = _keys(evaluate(p[None], problem, objective=objective))[0]
    delta = step
    last = None
    for _ in range(maxiter):
        if delta < min_step:
            break
        Q, _ = np.linalg.qr(rng.normal(size=(5, 5)))
        dirs = np.vstack([Q.T, -Q.T] + ([last] if last is not None else []))
        cand = np.clip(p + delta * dirs, BOUND_LO, BOUND_HI)
        keys = _keys(evaluate(cand, problem, objective=objective))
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


# ----------------------------------------------------------------------------
# Lower bound, μ_max
# ----------------------------------------------------------------------------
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
    """LB = max_k LB_k (THEORY §10): no admittance has a worst Vm below it.

    LB_k = min of Vm(t, t_i,k) over the motions that keep a loaded contact: the plane
    {t : w_n,i·t = 0} (the best constrained motion t_ic of thesis fig 2.7); Vm(t0, t_i,k)
    when unloaded.  For a two-point extremal the held contact's plane is cut by the other
    contact's non-penetration, w_n,o·t ≥ 0 (both held is its boundary line): every
    mode of the LCP lies in one of these half-planes, so the bound stays valid and is
    tighter than the whole planes of THEORY §10.  The convex problems are solved all at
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
        for i in loaded:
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
            except Exception:
                continue
    out = [np.clip(p, BOUND_LO, BOUND_HI) for p in out if np.all(np.isfinite(p))]
    return np.array(out) if out else None


def mu_max_of(A, task: Task, cs: ConfigSet, *, hi: float = MU_CAP, tol: float = 1e-4) -> float:
    """The largest μ for which A keeps every configuration force-guided for all
    μ' ∈ [0, μ] (bisection; the guided set of μ is an interval from 0, THEORY §5)."""
    A = np.asarray(A, float)[None]
    mmin = task.margin_min

    def ok(mu):
        m, valid = constraint_margins(A, task, cs, mu)
        return bool(np.all(valid) and np.all(m >= mmin))

    if not len(cs) or not ok(0.0):
        return 0.0
    if ok(hi):
        return hi
    lo = 0.0
    while hi - lo > tol:
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if ok(mid) else (lo, mid)
    return lo


# ----------------------------------------------------------------------------
# The two methods
# ----------------------------------------------------------------------------
@dataclass
class Selection:
    """What a selection found (turned into a run record by :mod:`admlib.records`)."""

    status: str
    params: np.ndarray
    admittance: np.ndarray
    ga_vm_worst: float
    vm_worst: float
    min_margin: float
    constraint: ConfigSet
    rounds: list
    timings: dict
    evaluations: int
    mu_max: float | None = None
    generations: int = 0
    restarts: int = 0


def _restore_feasibility(problem: Problem, starts, seed: int, settings: GASettings,
                         progress=None):
    """A feasibility search on the constraints alone, by continuation in friction: at
    μ' = μ/2, 3μ/4, 0.9μ and μ in turn, a GA on the margins (seeded with the previous
    point, stopped at the first feasible candidate) and then a local ascent of the
    worst margin, which moves the point deep inside the feasible set before μ grows and
    the set shrinks.  Returns (params, feasible at μ)."""
    starts = np.atleast_2d(starts)
    short = GASettings(**{**settings.__dict__, "runs": 2})
    ok = False
    for frac in (0.5, 0.75, 0.9, 1.0):
        fp = Problem(problem.task, problem.constraint, None, problem.mu * frac)
        p, ev, _, _ = genetic_search(fp, seed, short, init=starts, objective=False,
                                     stop_when_feasible=True, progress=progress)
        p = multi_polish(fp, [p], objective=False, seed=seed, max_starts=1)
        ok = bool(evaluate(p[None], fp, objective=False).feasible[0])
        problem.evaluations += fp.evaluations
        starts = np.vstack([p, starts])[: settings.population // 2]
    return p, ok


def _certify_and_refine(problem, p, grid, objective, rounds_max, seed, settings, timings,
                        progress=None):
    """Exchange method (THEORY §8): check the dense grid, add violators, re-optimise."""
    rounds = []
    for rnd in range(rounds_max + 1):
        t = time.perf_counter()
        A = admittance_from_params(p[None])
        cm, valid = constraint_margins(A, problem.task, grid, problem.mu)
        m = cm.min(0)[0]
        bad = np.nonzero(~(m >= problem.task.margin_min))[0]
        timings["certification"] = timings.get("certification", 0.0) + time.perf_counter() - t
        rounds.append({"round": rnd, "violations": int(len(bad)),
                       "min_margin": float(np.min(np.where(np.isfinite(m), m, np.nan), initial=np.inf))
                       if np.any(np.isfinite(m)) else None})
        if not len(bad) or rnd == rounds_max:
            break
        # add the worst violators (at most 64 per round) to the constraint set
        worst = bad[np.argsort(np.where(np.isfinite(m[bad]), m[bad], -1e9))][:64]
        problem.constraint = ConfigSet.concat([problem.constraint,
                                               grid.subset(worst).with_use("certification")])
        t = time.perf_counter()
        ev = evaluate(p[None], problem, objective=objective)
        if not ev.feasible[0]:
            pf, ok = _restore_feasibility(problem, p, seed + 1000 * (rnd + 1), settings, progress)
            p2, _, _, _ = genetic_search(problem, seed + 1000 * (rnd + 1),
                                         GASettings(**{**settings.__dict__, "runs": 1}),
                                         init=np.vstack([pf, p]), objective=objective,
                                         progress=progress)
            p = p2
        timings["ga"] = timings.get("ga", 0.0) + time.perf_counter() - t
        t = time.perf_counter()
        p = polish(problem, p, objective=objective)
        timings["polish"] = timings.get("polish", 0.0) + time.perf_counter() - t
    return p, rounds


def select_velocity(task: Task, constraint: ConfigSet, velocity: ConfigSet, grid: ConfigSet,
                    *, seed: int = 1, settings: GASettings = GASettings(),
                    refine_rounds: int = 5, max_restarts: int = 3, gap_tol: float = 0.01,
                    progress=None) -> Selection:
    """The thesis's method: min over A of max Vm over the velocity extremals, subject to
    force guidance at every constraint extremal and friction corner (THEORY §10)."""
    problem = Problem(task, constraint, velocity, task.mu)
    timings = {}
    t = time.perf_counter()
    seeds = bound_seeds(task, velocity, task.mu, seed=seed)
    lb = lower_bound(task, velocity)[0]
    best_p, best_key, ga_worst, gens, restarts = None, math.inf, math.nan, 0, 0
    for r in range(1 + max_restarts):
        # independent restarts only while the gap to the bound stays above gap_tol:
        # where constraints bind, the thesis's GA settles in different basins by seed
        s_r = seed + 7919 * r
        p_ga, ev_ga, g, run_bests = genetic_search(problem, s_r, settings, init=seeds,
                                                   progress=progress)
        gens += g
        if not ev_ga.feasible[0]:
            # no feasible candidate: find one on the constraints alone, then search again
            pf, ok = _restore_feasibility(problem, np.vstack([p_ga, run_bests]), s_r + 17,
                                          settings, progress)
            init = pf[None] if seeds is None else np.vstack([pf, seeds])
            p_ga, ev_ga, g2, run_bests = genetic_search(problem, s_r + 17, settings,
                                                        init=init, progress=progress)
            gens += g2
        if r == 0:
            ga_worst = float(ev_ga.worst[0])
        t1 = time.perf_counter()
        p = multi_polish(problem, [p_ga, *run_bests], seed=s_r)
        timings["polish"] = timings.get("polish", 0.0) + time.perf_counter() - t1
        ev = evaluate(p[None], problem)
        k = _keys(ev)[0]
        if k < best_key:
            best_p, best_key = p, k
        restarts = r
        if best_key < 1e6 and best_key - lb <= gap_tol * max(lb, 1e-12):
            break
    p = best_p
    timings["ga"] = time.perf_counter() - t - timings.get("polish", 0.0)
    p, rounds = _certify_and_refine(problem, p, grid, True, refine_rounds, seed, settings,
                                    timings, progress)
    ev = evaluate(p[None], problem)
    feasible = bool(ev.feasible[0]) and rounds[-1]["violations"] == 0
    return Selection("optimal" if feasible else "infeasible", p, admittance_from_params(p),
                     ga_worst, float(ev.worst[0]), float(ev.min_margin[0]),
                     problem.constraint, rounds, timings, problem.evaluations, generations=gens,
                     restarts=restarts)


def select_friction(task: Task, constraint: ConfigSet, velocity: ConfigSet, grid: ConfigSet,
                    *, seed: int = 1, settings: GASettings = GASettings(), tol: float = 5e-3,
                    progress=None) -> Selection:
    """Wiemer's baseline: the largest μ such that some A keeps every constraint extremal
    force-guided for all μ' ∈ [0, μ], by bisection on μ with a feasibility search
    (GA on the worst margin, stopped at the first feasible candidate, then SLSQP)."""
    timings = {"ga": 0.0, "polish": 0.0}
    evals = 0
    short = GASettings(**{**settings.__dict__, "runs": 2})

    def feasible_at(mu, init):
        nonlocal evals
        pr = Problem(task, constraint, None, mu)
        t = time.perf_counter()
        p, ev, _, _ = genetic_search(pr, seed, short, init=init, objective=False,
                                  stop_when_feasible=True, progress=progress)
        timings["ga"] += time.perf_counter() - t
        if not ev.feasible[0]:
            t = time.perf_counter()
            p = polish(pr, p, objective=False)
            timings["polish"] += time.perf_counter() - t
            ev = evaluate(p[None], pr, objective=False)
        evals += pr.evaluations
        return bool(ev.feasible[0]), p

    lo, hi = 0.0, MU_CAP
    ok0, p_best = feasible_at(0.0, None)
    if ok0:
        ok_hi, p_hi = feasible_at(hi, p_best)
        if ok_hi:
            lo, p_best = hi, p_hi
        while hi - lo > tol and lo < MU_CAP:
            mid = 0.5 * (lo + hi)
            ok, p = feasible_at(mid, p_best)
            if ok:
                lo, p_best = mid, p
            else:
                hi = mid
    A = admittance_from_params(p_best)
    mu_max = mu_max_of(A, task, constraint) if ok0 else 0.0
    # evaluate that admittance at the task's μ, certified on the dense grid
    problem = Problem(task, constraint, velocity, task.mu)
    p, rounds = p_best, []
    A1 = admittance_from_params(p[None])
    cm, _ = constraint_margins(A1, task, grid, task.mu)
    m = cm.min(0)[0]
    rounds.append({"round": 0, "violations": int(np.sum(~(m >= task.margin_min))),
                   "min_margin": float(m[np.isfinite(m)].min()) if np.any(np.isfinite(m)) else None})
    ev = evaluate(p[None], problem)
    feasible = ok0 and mu_max >= task.mu and bool(ev.feasible[0])
    return Selection("optimal" if feasible else "infeasible", p, admittance_from_params(p),
                     float(ev.worst[0]), float(ev.worst[0]), float(ev.min_margin[0]),
                     constraint, rounds, timings, evals + problem.evaluations, mu_max=mu_max)
