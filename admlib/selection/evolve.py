"""The second stage of the search where the error-reduction constraints bind: SciPy's
differential evolution on the feasibility-first key, started from a population that
holds every admittance known so far (docs/theory.md §10).

Measured on the binding tasks (``benchmarks/bench_binding.py``): the thesis's GA and
the local searches settle in different basins by seed there, while a DE population
seeded with the GA's final population keeps every feasible point it is given (DE's
selection is greedy per individual) and crosses between basins.
"""
from __future__ import annotations

import numpy as np
from scipy.optimize import differential_evolution

from .problem import BOUND_HI, BOUND_LO, PARAM_HI, PARAM_LO, Problem, evaluate, keys

__all__ = ["evolve", "embed"]


def embed(x, free, base=None):
    """Full parameter rows from the free coordinates ``x`` (n, f) of a subspace."""
    x = np.atleast_2d(x)
    out = np.zeros((len(x), 5)) if base is None else np.tile(base, (len(x), 1))
    out[:, free] = x
    return out


def evolve(problem: Problem, seed: int, init, *, size: int = 60, maxiter: int = 200,
           free=None, objective: bool = True, target: float | None = None):
    """Differential evolution (best/1/bin, deferred updating, vectorised) on the key
    ``keys`` — feasibility first, then the worst Vm — over the search box, or over the
    coordinates ``free`` (a boolean mask of the five) with the others at 0.

    ``init`` (m, 5): starting rows; the population is filled to ``size`` with uniform
    draws of the initial range, from ``seed``.  Stops at ``maxiter`` generations, at
    convergence, or once a key reaches ``target``.  Returns the best full parameter row."""
    free = np.ones(5, bool) if free is None else np.asarray(free, bool)
    rng = np.random.default_rng(seed)
    lo, hi = BOUND_LO[free], BOUND_HI[free]
    init = np.clip(np.atleast_2d(np.asarray(init, float))[:, free], lo, hi)
    uniq = np.unique(np.round(init, 12), axis=0)[:size]
    fill = rng.uniform(PARAM_LO[free], PARAM_HI[free], (max(size - len(uniq), 5), free.sum()))
    pop = np.vstack([uniq, fill])

    def f(x):                                  # x (f, S) → (S,)
        return keys(evaluate(embed(x.T, free), problem, objective=objective))

    stop = {"hit": False}

    def cb(intermediate_result):
        if target is not None and intermediate_result.fun <= target:
            stop["hit"] = True
            return True
        return False

    res = differential_evolution(f, list(zip(lo, hi)), init=pop, seed=rng, vectorized=True,
                                 updating="deferred", maxiter=maxiter, tol=1e-12, atol=1e-12,
                                 polish=False, callback=cb, mutation=(0.5, 1.0),
                                 recombination=0.7)
    return embed(res.x, free)[0]
