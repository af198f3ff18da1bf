"""Wiemer's baseline (docs/theory.md §10): the largest μ such that some A keeps every
constraint extremal force-guided for all μ' ∈ [0, μ], and that A's motion.

μ_max is reached in three steps, each recorded (``Selection.mu_max_method``):

1. every admittance known for the task (the velocity runs at each μ, neighbouring runs,
   any seed given) is evaluated: the best of their μ_max is a floor for the search;
2. bisection on μ above that floor, each step a feasibility search (a GA on the worst
   margin seeded with every known admittance, stopped at the first feasible candidate,
   then a local ascent of the worst margin);
3. a local maximisation of μ_max from the best admittance: try μ + Δ with a local ascent
   of the worst margin from the current A; double Δ on success, halve it on failure.

The result is certified at the μ_max it reports (docs/theory.md §8), not only at the
task's μ: each exchange round certifies the admittance for every μ' ∈ [0, μ_max], and
violators join the constraint set.  If violations remain after the last round, μ_max is
lowered to the largest μ the certificate covers (``mu_max_method.uncertified_mu_max``
keeps the constraint set's value).  After that, a known admittance that is certified at
its own μ_max and has a higher μ_max on the final constraint set than the result
replaces it (``chosen_by`` "seed", ``mu_max_method.source`` "seed"): the run is never
left below its own seeds.
"""
from __future__ import annotations

import time

import numpy as np

from ..configs import ConfigSet
from ..geometry import Task
from ..reduction import constraint_margins
from ..screws import admittance_from_params, params_from_admittance
from .certify import certify
from .common import Selection, status_of
from .ga import GASettings, genetic_search
from .local import pattern_search, polish
from .problem import BOUND_HI, BOUND_LO, MU_CAP, Problem, evaluate

__all__ = ["mu_max_of", "certified_mu_max", "select_friction"]


def mu_max_of(A, task: Task, cs: ConfigSet, *, hi: float = MU_CAP, tol: float = 1e-4) -> float:
    """The largest μ for which A keeps every configuration force-guided for all
    μ' ∈ [0, μ] (bisection; the guided set of μ is an interval from 0, docs/theory.md §5)."""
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


def _feasible(p, task, cs, mu) -> bool:
    return bool(evaluate(p[None], Problem(task, cs, None, mu), objective=False).feasible[0])


def _ascend(p, task, cs, mu, seed):
    """Local ascent of the worst margin at μ from p (SLSQP, then pattern search)."""
    pr = Problem(task, cs, None, mu)
    p = polish(pr, p, objective=False)
    if not bool(evaluate(p[None], pr, objective=False).feasible[0]):
        p = pattern_search(pr, p, seed=seed, objective=False, step=0.05, min_step=1e-4,
                           maxiter=150)
    return p, bool(evaluate(p[None], pr, objective=False).feasible[0]), pr.evaluations


def _mu_max_search(task, cs, known, seed, settings, tol, progress, timings):
    """Steps 1–3 of the module docstring on constraint set ``cs``."""
    evals = 0
    short = GASettings(**{**settings.__dict__, "runs": 2})
    t = time.perf_counter()
    known = [np.clip(np.asarray(k, float), BOUND_LO, BOUND_HI) for k in known]
    mus = [mu_max_of(admittance_from_params(k), task, cs) for k in known]
    best_known = max(mus, default=0.0)
    method = {"known_admittances": len(known), "best_known_mu_max": best_known}
    timings["known"] = timings.get("known", 0.0) + time.perf_counter() - t
    p_best = known[int(np.argmax(mus))] if known and best_known > 0 else None
    pool = np.array(known) if known else None

    def feasible_at(mu, init):
        nonlocal evals
        pr = Problem(task, cs, None, mu)
        t = time.perf_counter()
        ga = genetic_search(pr, seed, short, init=init, objective=False,
                            stop_when_feasible=True, progress=progress)
        timings["ga"] = timings.get("ga", 0.0) + time.perf_counter() - t
        p, ok = ga.params, bool(ga.evaluation.feasible[0])
        evals += pr.evaluations
        if not ok:
            t = time.perf_counter()
            p, ok, e = _ascend(p, task, cs, mu, seed)
            evals += e
            timings["polish"] = timings.get("polish", 0.0) + time.perf_counter() - t
        return ok, p

    def init_with(p):
        rows = [r for r in ([p] if p is not None else []) if r is not None]
        if pool is not None:
            rows += list(pool)
        return np.array(rows) if rows else None

    lo, hi = best_known, MU_CAP
    if p_best is None:
        ok0, p0 = feasible_at(0.0, init_with(None))
        if not ok0:
            method.update(bisection_mu=0.0, local_mu=0.0, source="none")
            return p0, 0.0, method, evals
        p_best = p0
    ok_hi, p_hi = feasible_at(hi, init_with(p_best))
    if ok_hi:
        lo, p_best = hi, p_hi
    while hi - lo > tol and lo < MU_CAP:
        mid = 0.5 * (lo + hi)
        ok, p = feasible_at(mid, init_with(p_best))
        if ok:
            lo, p_best = mid, p
        else:
            hi = mid
    method["bisection_mu"] = lo
    # local maximisation of μ_max from the best admittance
    t = time.perf_counter()
    mu_cur = mu_max_of(admittance_from_params(p_best), task, cs)
    step = 0.02
    while step >= 1e-3 and mu_cur < MU_CAP:
        trial = min(mu_cur + step, MU_CAP)
        p, ok, e = _ascend(p_best, task, cs, trial, seed)
        evals += e
        if ok:
            p_best = p
            mu_cur = max(trial, mu_max_of(admittance_from_params(p), task, cs))
            step *= 2.0
        else:
            step *= 0.5
    timings["local"] = timings.get("local", 0.0) + time.perf_counter() - t
    method["local_mu"] = mu_cur
    method["source"] = ("local" if mu_cur > max(method["bisection_mu"], best_known) + 1e-9
                        else "bisection" if method["bisection_mu"] > best_known + 1e-9
                        else "known")
    return p_best, mu_cur, method, evals


def _certify(task, p, states, mu, timings):
    """The certificate of params ``p`` for μ' ∈ [0, mu] (timed into ``timings``)."""
    t = time.perf_counter()
    cert = certify(task, admittance_from_params(p), states, mu=mu)
    timings["certification"] = timings.get("certification", 0.0) + time.perf_counter() - t
    return cert


def _round(n: int, cert) -> dict:
    return {"round": n, "violations": cert.violations, "min_margin": cert.min_margin,
            "configurations": cert.stats["configurations"], "mu": cert.mu}


def certified_mu_max(task, p, states, hi, tol, timings):
    """The largest μ ∈ [task.mu, hi) whose certificate finds no violation, by bisection to
    ``tol`` (the certificate at ``hi`` found some), and that certificate; (task.mu and its
    certificate, with violations) when even the design μ fails."""
    lo, cert = task.mu, _certify(task, p, states, task.mu, timings)
    if cert.violations:
        return lo, cert
    while hi - lo > tol:
        mid = 0.5 * (lo + hi)
        c = _certify(task, p, states, mid, timings)
        lo, hi, cert = (mid, hi, c) if not c.violations else (lo, mid, cert)
    return lo, cert


def _best_seed(task, extra_seeds, cs, states, problem, above, tol, timings):
    """A known admittance force-guided on ``cs`` whose certified μ_max (its μ_max on
    ``cs``, lowered as in :func:`certified_mu_max` where its certificate finds violations)
    is at least the task's μ and above ``above``: (params, μ_max, certificate, evaluation,
    its constraint μ_max when lowered else None) of the first such one by μ_max on ``cs``,
    or None (module docstring)."""
    P = np.clip(np.array([params_from_admittance(a) for a in extra_seeds]), BOUND_LO, BOUND_HI)
    t = time.perf_counter()
    mus = np.array([mu_max_of(admittance_from_params(q), task, cs) for q in P])
    timings["known"] = timings.get("known", 0.0) + time.perf_counter() - t
    for i in np.argsort(-mus, kind="stable"):
        if not (mus[i] >= task.mu and mus[i] > above + 1e-9):
            break
        ev_i = evaluate(P[i][None], problem)
        if not bool(ev_i.feasible[0]):
            continue
        mu, c, lowered = float(mus[i]), _certify(task, P[i], states, float(mus[i]), timings), None
        if c.violations and mu > task.mu:
            lowered = mu
            mu, c = certified_mu_max(task, P[i], states, mu, tol, timings)
        if c.violations == 0 and mu > above + 1e-9:
            return P[i], mu, c, ev_i, lowered
    return None


def select_friction(task: Task, constraint: ConfigSet, velocity: ConfigSet, states,
                    *, seed: int = 1, settings: GASettings = GASettings(), tol: float = 5e-3,
                    extra_seeds=None, refine_rounds: int = 3, progress=None) -> Selection:
    """Wiemer's baseline: μ_max and its admittance (module docstring), certified without
    gaps at μ_max by exchange (violators join the constraint set and μ_max is searched
    again from the current admittance).  When violations remain at μ_max after the last
    round, μ_max is lowered to the largest μ whose certificate finds none (bisection to
    ``tol``; ``mu_max_method.uncertified_mu_max`` keeps the constraint set's value)."""
    timings = {}
    known = [] if extra_seeds is None else [params_from_admittance(a) for a in extra_seeds]
    cs = constraint
    evals = 0
    rounds = []
    for rnd in range(refine_rounds + 1):
        p, mu_max, method, e = _mu_max_search(task, cs, known, seed + 1000 * rnd, settings,
                                              tol, progress, timings)
        evals += e
        cert = _certify(task, p, states, max(mu_max, task.mu), timings)
        rounds.append(_round(rnd, cert))
        if not cert.violations or mu_max < task.mu or rnd == refine_rounds:
            break
        cs = ConfigSet.concat([cs, cert.worst(64)])
        known = [p] + known
    if cert.violations and mu_max > task.mu:
        method = {**method, "uncertified_mu_max": mu_max}
        mu_max, cert = certified_mu_max(task, p, states, mu_max, tol, timings)
        rounds.append(_round(len(rounds), cert))
    problem = Problem(task, cs, velocity, task.mu)
    ev = evaluate(p[None], problem)
    feasible = mu_max >= task.mu and bool(ev.feasible[0])
    chosen = "max_mu"
    # a known admittance (a velocity run's, a neighbour's) that is certified on this task
    # and has a higher μ_max on the final constraint set than the search ended with is
    # kept: the search started from it, and the exchange rounds must not leave the run
    # below its own seeds
    if extra_seeds is not None and len(extra_seeds):
        best = _best_seed(task, extra_seeds, cs, states, problem,
                          mu_max if feasible and not cert.violations else -np.inf, tol,
                          timings)
        if best is not None:
            p, mu_max, cert, ev, lowered = best
            feasible, chosen = True, "seed"
            rounds.append(_round(len(rounds), cert))
            method = {k: v for k, v in method.items() if k != "uncertified_mu_max"}
            method.update(source="seed", seed_mu_max=mu_max,
                          **({"uncertified_mu_max": lowered} if lowered else {}))
    sel = Selection(status_of(feasible, cert.violations, cert.stats["incomplete"]), p,
                    admittance_from_params(p), float(ev.worst[0]), float(ev.worst[0]),
                    float(ev.min_margin[0]), cs, rounds, timings, evals + problem.evaluations,
                    mu_max=mu_max, stop="mu_max", chosen_by=chosen, mu_max_method=method)
    sel.certification_method = cert.stats
    sel.certified_points = cert.points
    return sel
