"""The thesis's genetic algorithm (appendix G; docs/theory.md §10), on DEAP.

Population 30, 300 generations, stall limit 15, 3 elites, crossover fraction 0.3, rank
fitness scaling, 4 sequential runs each seeded with the previous best; feasibility first,
then the objective.  It is the first stage of both selections.
"""
from __future__ import annotations

import math
import random
import threading
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from .problem import BOUND_HI, BOUND_LO, PARAM_HI, PARAM_LO, Problem, evaluate, keys as _keys

__all__ = ["GASettings", "GAResult", "genetic_search"]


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

    Deterministic for a given seed: DEAP's operators draw from a ``random.Random(seed)``
    of this thread (see :class:`_ThreadRandom`), and the global ``random`` and
    ``numpy.random`` are seeded too, in the process that runs the search.

    Returns a :class:`GAResult`: ``params``, the best parameters (5,) over all runs (the
    lowest key, feasibility first); ``evaluation``, the
    :class:`~admlib.selection.problem.Evaluation` of those parameters alone (a batch of
    one); ``generations``, the generations run in total over the runs; ``run_bests``
    (runs, 5), the best of each run made; ``population``, the last run's final
    population; ``stop``, why the search stopped: ``"target"``, ``"feasible"``,
    ``"stall"`` or ``"generations"``."""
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
    stop = "generations"
    for run in range(settings.runs):
        pop = rng.uniform(PARAM_LO, PARAM_HI, (settings.population, 5))
        extra = ([best_p] if best_p is not None else []) + (seeds if run == 0 else [])
        for k, x in enumerate(extra[: settings.population]):
            pop[k] = x
        ev = evaluate(pop, problem, objective=objective)
        keys = _keys(ev)
        stall, last_best = 0, keys.min()
        sigma = 0.25 * span                  # adaptive mutation step (MATLAB adaptfeasible)
        at_target = target is not None and keys.min() <= target
        for gen in range(0 if at_target else settings.generations):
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
                stop = "feasible"
                break
            if target is not None and kmin <= target:
                stop = "target"
                break
            if (probe is not None and target is not None and (gen + 1) % probe_every == 0
                    and kmin < 1e6):
                pp, kp = probe(pop[int(np.argmin(keys))])
                if kp <= target:
                    pop[int(np.argmax(keys))] = pp
                    ev = evaluate(pop, problem, objective=objective)
                    keys = _keys(ev)
                    stop = "target"
                    break
            if last_best - kmin > settings.tol * max(1.0, abs(last_best)):
                stall, last_best = 0, kmin
                sigma = np.minimum(sigma * 1.5, 0.5 * span)
            else:
                stall += 1
                sigma = np.maximum(sigma * 0.7, 1e-5 * span)
                if stall >= settings.stall:
                    stop = "stall"
                    break
        else:
            stop = "target" if at_target else "generations"
        i = int(np.argmin(keys))
        run_bests.append(pop[i].copy())
        if keys[i] < best_key:
            best_key, best_p = keys[i], pop[i].copy()
        if stop_when_feasible and best_key < 1e6:
            break
        if target is not None and best_key <= target:
            stop = "target"
            break
    _DEAP_RANDOM.use(None)
    best_ev = evaluate(best_p[None], problem, objective=objective)
    return GAResult(best_p, best_ev, gens_total, np.array(run_bests), pop, stop)
