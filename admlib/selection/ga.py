"""The thesis's genetic algorithm (appendix G; docs/theory.md §10).

Population 30, 300 generations, stall limit 15, 3 elites, crossover fraction 0.3, rank
fitness scaling, 4 sequential runs each seeded with the previous best; feasibility first,
then the objective.  It is the first stage of both selections.

The two operators are DEAP's (stochastic universal sampling, uniform crossover) written
here on a ``random.Random(seed)`` of the search's own, with DEAP's draws in DEAP's order
(tests/test_select.py checks them against DEAP): no global random state is seeded, read
or patched, so a search is deterministic for its seed whatever else runs in the process
or its threads.
"""
from __future__ import annotations

import math
import random
from dataclasses import dataclass
from itertools import accumulate
from typing import NamedTuple

import numpy as np

from .problem import BOUND_HI, BOUND_LO, PARAM_HI, PARAM_LO, Problem, evaluate, keys as _keys

__all__ = ["GASettings", "GAResult", "genetic_search", "select_sus", "cross_uniform"]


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


def select_sus(fitness, order, k: int, rng) -> list[int]:
    """Stochastic universal sampling (DEAP's ``selStochasticUniversalSampling``, with its
    draws and sums in the same order, so the same selection): ``k`` evenly spaced points
    from one ``rng.uniform`` draw over the individuals sorted best first (``order``).
    Returns their indices.

    >>> import random
    >>> select_sus([1.0, 0.5, 0.25], [0, 1, 2], 4, random.Random(1))
    [0, 0, 0, 1]
    """
    total = sum(fitness)                    # in the individuals' order, as DEAP sums
    distance = total / float(k)
    start = rng.uniform(0, distance)
    cum = list(accumulate(fitness[i] for i in order))
    chosen = []
    for p in (start + i * distance for i in range(k)):
        i = 0
        while cum[i] < p:
            i += 1
        chosen.append(order[i])
    return chosen


def cross_uniform(a: list, b: list, rng, indpb: float = 0.5) -> list:
    """Uniform ('scattered') crossover (DEAP's ``cxUniform``, the same draws): swap each
    gene with probability ``indpb``; returns the first child.

    >>> import random
    >>> cross_uniform([0, 0, 0, 0, 0], [1, 1, 1, 1, 1], random.Random(1))
    [1, 0, 0, 1, 1]
    """
    a, b = list(a), list(b)
    for i in range(min(len(a), len(b))):
        if rng.random() < indpb:
            a[i], b[i] = b[i], a[i]
    return a


class GAResult(NamedTuple):
    """What :func:`genetic_search` found: the best parameters and their
    :class:`~admlib.selection.problem.Evaluation`, the generations run, the best of each
    run (rows), the final population of the last run, and why it stopped: ``"target"``
    (a feasible key at or below ``target``, e.g. the lower bound), ``"feasible"`` (with
    ``stop_when_feasible``), ``"stall"`` or ``"generations"`` (of the last run)."""

    params: np.ndarray
    evaluation: object
    generations: int
    run_bests: np.ndarray
    population: np.ndarray
    stop: str


def _children(pop, keys, settings: GASettings, sigma, rng) -> np.ndarray:
    """One generation (MATLAB ga): the elites, then uniform crossovers and Gaussian
    mutations of parents drawn by stochastic universal sampling on rank-scaled fitness
    1/√rank, clipped to the search box."""
    order = np.argsort(keys, kind="stable")
    n_el = settings.elites
    n_x = int(round(settings.crossover_fraction * (settings.population - n_el)))
    n_mut = settings.population - n_el - n_x
    ranks = np.empty(len(pop))
    ranks[order] = np.arange(1, len(pop) + 1)
    fitness = [1.0 / math.sqrt(r) for r in ranks]           # MATLAB rank scaling
    parents = select_sus(fitness, order.tolist(), 2 * n_x + n_mut, rng)
    children = [pop[i].copy() for i in order[:n_el]]
    for k in range(n_x):
        children.append(np.array(cross_uniform(pop[parents[2 * k]].tolist(),
                                                pop[parents[2 * k + 1]].tolist(), rng)))
    for k in range(n_mut):
        x = np.array(pop[parents[2 * n_x + k]].tolist())
        children.append(x + np.array([rng.gauss(0.0, 1.0) for _ in range(5)]) * sigma)
    return np.clip(np.array(children), BOUND_LO, BOUND_HI)


def _one_run(problem, pop, settings: GASettings, rng, *, objective, stop_when_feasible,
             target, probe, probe_every, progress):
    """One GA run from population ``pop``: (final population, its keys, generations run,
    why it stopped)."""
    span = PARAM_HI - PARAM_LO
    ev = evaluate(pop, problem, objective=objective)
    keys = _keys(ev)
    stall, last_best = 0, keys.min()
    sigma = 0.25 * span                  # adaptive mutation step (MATLAB adaptfeasible)
    if target is not None and keys.min() <= target:
        return pop, keys, 0, "target"
    for gen in range(settings.generations):
        pop = _children(pop, keys, settings, sigma, rng)
        ev = evaluate(pop, problem, objective=objective)
        keys = _keys(ev)
        kmin = keys.min()
        if progress is not None:
            progress(1)
        if stop_when_feasible and np.any(ev.feasible):
            return pop, keys, gen + 1, "feasible"
        if target is not None and kmin <= target:
            return pop, keys, gen + 1, "target"
        if (probe is not None and target is not None and (gen + 1) % probe_every == 0
                and kmin < 1e6):
            pp, kp = probe(pop[int(np.argmin(keys))])
            if kp <= target:
                pop[int(np.argmax(keys))] = pp
                return pop, _keys(evaluate(pop, problem, objective=objective)), gen + 1, "target"
        if last_best - kmin > settings.tol * max(1.0, abs(last_best)):
            stall, last_best = 0, kmin
            sigma = np.minimum(sigma * 1.5, 0.5 * span)
        else:
            stall += 1
            sigma = np.maximum(sigma * 0.7, 1e-5 * span)
            if stall >= settings.stall:
                return pop, keys, gen + 1, "stall"
    return pop, keys, settings.generations, "generations"


def genetic_search(problem: Problem, seed: int, settings: GASettings = GASettings(),
                   init=None, objective: bool = True, stop_when_feasible: bool = False,
                   target: float | None = None, probe=None, probe_every: int = 20,
                   progress=None) -> GAResult:
    """The thesis's GA: ``settings.runs`` sequential runs, each seeded with the previous
    best (and the first with ``init``).  Stops early once a feasible candidate's key is at
    most ``target``: with the lower bound as target, no later generation can improve it.
    ``probe``: a function params → (params', key) (a short local descent) tried on the
    best candidate every ``probe_every`` generations; when it reaches ``target`` the search
    stops there with the probed point as its best.

    Deterministic for a given seed, with no global state: the initial populations come
    from ``numpy.random.default_rng(seed)``, selection, crossover and mutation from a
    ``random.Random(seed)`` (module docstring).

    Returns a :class:`GAResult`: ``params``, the best parameters (5,) over all runs (the
    lowest key, feasibility first); ``evaluation``, the
    :class:`~admlib.selection.problem.Evaluation` of those parameters alone (a batch of
    one); ``generations``, the generations run in total over the runs; ``run_bests``
    (runs, 5), the best of each run made; ``population``, the last run's final
    population; ``stop``, why the search stopped: ``"target"``, ``"feasible"``,
    ``"stall"`` or ``"generations"``."""
    pyrng = random.Random(seed)
    rng = np.random.default_rng(seed)
    best_p, best_key = None, math.inf
    gens_total = 0
    seeds = [] if init is None else [np.asarray(x, float) for x in np.atleast_2d(init)]
    run_bests = []
    for run in range(settings.runs):
        pop = rng.uniform(PARAM_LO, PARAM_HI, (settings.population, 5))
        extra = ([best_p] if best_p is not None else []) + (seeds if run == 0 else [])
        for k, x in enumerate(extra[: settings.population]):
            pop[k] = x
        pop, keys, gens, stop = _one_run(
            problem, pop, settings, pyrng, objective=objective,
            stop_when_feasible=stop_when_feasible, target=target, probe=probe,
            probe_every=probe_every, progress=progress)
        gens_total += gens
        i = int(np.argmin(keys))
        run_bests.append(pop[i].copy())
        if keys[i] < best_key:
            best_key, best_p = keys[i], pop[i].copy()
        if stop_when_feasible and best_key < 1e6:
            break
        if target is not None and best_key <= target:
            stop = "target"
            break
    best_ev = evaluate(best_p[None], problem, objective=objective)
    return GAResult(best_p, best_ev, gens_total, np.array(run_bests), pop, stop)
