"""The thesis's method: min over A of the worst Vm over the velocity extremals, subject
to force guidance at every constraint extremal and friction corner (docs/theory.md §10).

Stages, each recorded in the :class:`~admlib.selection.common.Selection`:

1. the thesis's GA (the documented first stage), seeded with the admittances that
   realise the bound's best constrained motions and with any admittance known for the
   task (neighbouring runs of a sweep, the other objective's run), stopped as soon as
   the worst Vm reaches the lower bound LB (to 1e-9 relative: nothing can improve it);
2. local descent (pattern search, then SLSQP on the epigraph) from the GA's best;
3. where a gap to LB remains (the constraints bind), differential evolution from a
   population holding the GA's last population and every start, then local descent;
   independent restarts of 1–3 while the gap exceeds ``gap_tol``;
4. the canonical choice among equally good admittances (worst Vm within 1e-6): for a
   mirror-symmetric task the symmetric one (a12 = a23 = 0) when it is as good, then the
   one with the largest minimum margin;
5. certification without gaps (:mod:`admlib.selection.certify`) by exchange: violators
   join the constraint set and stages 1–4 run again from the current point.
"""
from __future__ import annotations

import math
import time

import numpy as np

from ..configs import ConfigSet
from ..geometry import Task
from ..screws import admittance_from_params
from .bound import bound_seeds, lower_bound
from .certify import certify_exchange
from .common import (SYMMETRIC_FREE, Selection, mirror_symmetric, restore_feasibility,
                     status_of)
from .evolve import evolve
from .ga import GASettings, genetic_search
from .local import multi_polish, pattern_search, polish
from .problem import BOUND_HI, BOUND_LO, Problem, evaluate, keys

__all__ = ["select_velocity", "canonical", "TIE_RTOL", "OPTIMAL_RTOL"]

TIE_RTOL = 1e-6          # worst Vm within this (relative) of the best counts as equally good
OPTIMAL_RTOL = 1e-9      # worst Vm within this (relative) of LB: optimal, stop searching


def _target(lb: float) -> float:
    return lb + OPTIMAL_RTOL * max(abs(lb), 1e-12)


def _worst(problem, p):
    ev = evaluate(np.atleast_2d(p), problem)
    return float(ev.worst[0]), bool(ev.feasible[0]), float(ev.min_margin[0])


def canonical(problem: Problem, p, *, symmetric: bool, seed: int = 0):
    """Stage 4: among admittances whose worst Vm is within TIE_RTOL of ``p``'s, prefer the
    mirror-symmetric one (when the task is), then the largest minimum margin.

    Returns (params, rule, asymmetric advantage): ``rule`` names what chose A
    (``best``, ``symmetric``, ``max_margin``, ``symmetric+max_margin``); the advantage is
    (W_sym − W)/W when the symmetric subspace does not reach W, else None."""
    w0, ok0, m0 = _worst(problem, p)
    if not ok0:
        return p, "best", None
    cap = w0 * (1.0 + TIE_RTOL) + 1e-15
    rule, adv = [], None
    free = np.ones(5, bool)
    if symmetric:
        ps = np.where(SYMMETRIC_FREE, p, 0.0)
        ps = pattern_search(problem, ps, seed=seed, free=SYMMETRIC_FREE, step=0.05)
        ws, oks, _ = _worst(problem, ps)
        if oks and ws <= cap:
            p, rule, free = ps, ["symmetric"], SYMMETRIC_FREE
        else:
            # a global look in the 3-D subspace before conceding an asymmetric optimum
            pe = evolve(problem, seed, np.vstack([ps, np.where(SYMMETRIC_FREE, p, 0.0)]),
                        size=30, maxiter=60, free=SYMMETRIC_FREE, target=cap)
            pe = pattern_search(problem, pe, seed=seed + 1, free=SYMMETRIC_FREE, step=0.02)
            we, oke, _ = _worst(problem, pe)
            if oke and we <= cap:
                p, rule, free = pe, ["symmetric"], SYMMETRIC_FREE
            else:
                best_s = min([w for w, ok in ((ws, oks), (we, oke)) if ok], default=math.inf)
                adv = (best_s - w0) / w0 if w0 > 0 else None
                if adv is not None and not math.isfinite(adv):
                    adv = None

    def margin_key(ev):
        bad = (ev.violation > 0) | (ev.worst > cap)
        return np.where(bad, 1e6 + np.maximum(ev.worst - cap, 0) + ev.violation, -ev.min_margin)

    m_before = _worst(problem, p)[2]
    pm = pattern_search(problem, p, seed=seed + 2, key=margin_key, free=free, step=0.05,
                        min_step=1e-5, maxiter=100)
    wm, okm, mm = _worst(problem, pm)
    if okm and wm <= cap and mm > m_before + 1e-9:
        p = pm
        rule.append("max_margin")
    return p, ("+".join(rule) or "best"), adv


def _search(problem: Problem, seed: int, settings: GASettings, starts, lb: float, *,
            max_restarts: int, gap_tol: float, progress, timings, log):
    """Stages 1–3 from ``starts``; returns (params, generations, restarts, stop, GA worst)."""
    target = _target(lb)
    best_p, best_key, gens, restarts, ga_worst = None, math.inf, 0, 0, math.nan
    for r in range(1 + max_restarts):
        s_r = seed + 7919 * r
        t = time.perf_counter()
        # the thesis's first GA run, then a quick local descent: where the bound is
        # reached (the constraints slack), the remaining runs cannot improve on it
        first = GASettings(**{**settings.__dict__, "runs": 1})

        def probe(x):
            px = polish(problem, x, maxiter=30)
            return px, float(keys(evaluate(px[None], problem))[0])

        ga = genetic_search(problem, s_r, first, init=starts, target=target, probe=probe,
                            probe_every=40, progress=progress)
        gens += ga.generations
        if settings.runs > 1:
            # the remaining runs, from the first run's best (and, when it is feasible, its
            # descent: if that reaches the bound, nothing is left to do)
            head = []
            if ga.evaluation.feasible[0]:
                pq = pattern_search(problem, ga.params, seed=s_r, step=2e-3, min_step=1e-6)
                if keys(evaluate(pq[None], problem))[0] <= target:
                    timings["ga"] = timings.get("ga", 0.0) + time.perf_counter() - t
                    log.append({"stage": f"ga1+descent#{r}",
                                "key": float(keys(evaluate(pq[None], problem))[0])})
                    return pq, gens, r, "lower_bound", float(ga.evaluation.worst[0])
                head = [pq]
            rest = GASettings(**{**settings.__dict__, "runs": settings.runs - 1})
            init = np.vstack(head + [ga.params] + ([] if starts is None else [starts]))
            ga2 = genetic_search(problem, s_r + 1, rest, init=init, target=target,
                                 progress=progress)
            gens += ga2.generations
            ga = ga2._replace(generations=ga.generations + ga2.generations,
                              run_bests=np.vstack([ga.run_bests, ga2.run_bests]))
        if not ga.evaluation.feasible[0]:
            pf, _ = restore_feasibility(problem, np.vstack([ga.params, ga.run_bests]), s_r + 17,
                                        settings, progress)
            init = pf[None] if starts is None else np.vstack([pf, starts])
            ga = genetic_search(problem, s_r + 17, settings, init=init, target=target,
                                progress=progress)
            gens += ga.generations
        if r == 0:
            ga_worst = float(ga.evaluation.worst[0])
        timings["ga"] = timings.get("ga", 0.0) + time.perf_counter() - t
        t = time.perf_counter()
        cands = [ga.params, *ga.run_bests] + ([] if best_p is None else [best_p])
        p = multi_polish(problem, cands, seed=s_r)
        timings["polish"] = timings.get("polish", 0.0) + time.perf_counter() - t
        k = keys(evaluate(p[None], problem))[0]
        log.append({"stage": f"ga+polish#{r}", "key": float(k)})
        if k <= target:
            return p, gens, r, "lower_bound", ga_worst
        t = time.perf_counter()
        pool = [p, ga.population, ga.run_bests] + ([] if starts is None else [starts])
        pe = evolve(problem, s_r + 31, np.vstack(pool), target=target)
        pe = multi_polish(problem, [pe, p], seed=s_r + 31)
        timings["evolve"] = timings.get("evolve", 0.0) + time.perf_counter() - t
        ke = keys(evaluate(pe[None], problem))[0]
        log.append({"stage": f"evolve#{r}", "key": float(ke)})
        if ke < k:
            p, k = pe, ke
        if k < best_key:
            best_p, best_key = p, k
        restarts = r
        if best_key <= target:
            return best_p, gens, r, "lower_bound", ga_worst
        if best_key < 1e6 and best_key - lb <= gap_tol * max(lb, 1e-12):
            break
        starts = best_p[None] if starts is None else np.vstack([best_p, starts])
    return best_p, gens, restarts, "search", ga_worst


def _seed_params(extra_seeds) -> np.ndarray:
    """The search parameters of known admittances (m, 3, 3), clipped to the search box."""
    from ..screws import params_from_admittance
    return np.clip(np.array([params_from_admittance(a) for a in extra_seeds]),
                   BOUND_LO, BOUND_HI)


def _starts(task, velocity, seed, extra_seeds):
    """The search's starting points: the lower bound's seeds and the known admittances."""
    starts = [bound_seeds(task, velocity, task.mu, seed=seed)]
    if extra_seeds is not None and len(extra_seeds):
        starts.append(_seed_params(extra_seeds))
    starts = [s for s in starts if s is not None and len(s)]
    return np.vstack(starts) if starts else None


def _better_seed(task, problem, extra_seeds, states, w_now: float, timings):
    """A known admittance (a neighbour's, the other objective's) that is certified on this
    task and better than ``w_now``, the worst Vm the exchange ended with, as (params,
    certificate), or None: the search started from it, and the exchange rounds must not
    leave the run worse than its own seeds."""
    if extra_seeds is None or not len(extra_seeds):
        return None
    from .certify import certify
    P = _seed_params(extra_seeds)
    evs = evaluate(P, problem)
    for i in np.argsort(evs.worst, kind="stable"):
        if not (evs.feasible[i] and evs.worst[i] < w_now * (1 - OPTIMAL_RTOL)):
            continue
        t = time.perf_counter()
        c = certify(task, admittance_from_params(P[i]), states)
        timings["certification"] = timings.get("certification", 0.0) + time.perf_counter() - t
        if c.violations == 0:
            return P[i], c
    return None


def select_velocity(task: Task, constraint: ConfigSet, velocity: ConfigSet, states,
                    *, seed: int = 1, settings: GASettings = GASettings(),
                    refine_rounds: int = 5, max_restarts: int = 2, gap_tol: float = 0.01,
                    extra_seeds=None, progress=None) -> Selection:
    """Select A for ``task`` (stages 1–5 of this module's docstring).

    ``states``: the contact states whose feasible sets the certification covers;
    ``extra_seeds``: admittances (m, 3, 3) known for the task, used as starting points."""
    problem = Problem(task, constraint, velocity, task.mu)
    timings, log = {}, []
    lb = lower_bound(task, velocity)[0]
    starts = _starts(task, velocity, seed, extra_seeds)
    symmetric = mirror_symmetric(task)
    p, gens, restarts, stop, ga_worst = _search(problem, seed, settings, starts, lb,
                                                max_restarts=max_restarts, gap_tol=gap_tol,
                                                progress=progress, timings=timings, log=log)
    t = time.perf_counter()
    p, chosen, adv = canonical(problem, p, symmetric=symmetric, seed=seed)
    timings["canonical"] = time.perf_counter() - t

    def reoptimise(pr, p_now, rnd):
        nonlocal gens, stop, chosen, adv
        s_r = seed + 1000 * (rnd + 1)
        # a local repair first: the added configurations usually move the optimum only
        # a little; the full search runs when the repair leaves the constraint set
        t = time.perf_counter()
        p_loc = multi_polish(pr, [p_now], seed=s_r, max_starts=1)
        timings["polish"] = timings.get("polish", 0.0) + time.perf_counter() - t
        if bool(evaluate(p_loc[None], pr).feasible[0]):
            log.append({"stage": f"repair#{rnd}", "key": float(keys(evaluate(p_loc[None], pr))[0])})
            t = time.perf_counter()
            p_loc, chosen, adv = canonical(pr, p_loc, symmetric=symmetric, seed=s_r)
            timings["canonical"] = timings.get("canonical", 0.0) + time.perf_counter() - t
            return p_loc
        init = p_now[None] if starts is None else np.vstack([p_now, starts])
        p_new, g, _, stop, _ = _search(pr, s_r, GASettings(**{**settings.__dict__, "runs": 1}),
                                       init, lb, max_restarts=0, gap_tol=gap_tol,
                                       progress=progress, timings=timings, log=log)
        gens += g
        t = time.perf_counter()
        p_new, chosen, adv = canonical(pr, p_new, symmetric=symmetric, seed=s_r)
        timings["canonical"] = timings.get("canonical", 0.0) + time.perf_counter() - t
        return p_new

    p, rounds, cert = certify_exchange(problem, p, states, reoptimise, refine_rounds, timings)
    ev = evaluate(p[None], problem)
    feasible = bool(ev.feasible[0]) and rounds[-1]["violations"] == 0
    # a known admittance (a neighbour's, the other objective's) that is certified on this
    # task and better than what the exchange ended with is kept: the search started from
    # it, and the exchange rounds must not leave the run worse than its own seeds
    better = _better_seed(task, problem, extra_seeds, states,
                          float(ev.worst[0]) if feasible else math.inf, timings)
    if better is not None:
        p, cert = better
        feasible, chosen = True, "seed"
        rounds.append({"round": len(rounds), "violations": 0, "min_margin": cert.min_margin,
                       "configurations": cert.stats["configurations"]})
        ev = evaluate(p[None], problem)
    sel = Selection(status_of(feasible, cert.violations, cert.stats["incomplete"]), p,
                    admittance_from_params(p), ga_worst, float(ev.worst[0]),
                    float(ev.min_margin[0]), problem.constraint, rounds, timings,
                    problem.evaluations, generations=gens, restarts=restarts,
                    stop=stop, chosen_by=chosen, stages=log, asymmetric_advantage=adv)
    sel.certification_method = cert.stats
    sel.certified_points = cert.points
    return sel
