"""The GA's operators and its determinism without global state (admlib/selection/ga.py;
issue 18 item 20)."""
from __future__ import annotations

import random
from pathlib import Path

import numpy as np

from admlib.geometry import Task
from admlib.records import read_record
from admlib.run import GASettings, optimize
from admlib.selection.ga import cross_uniform, select_sus

ROOT = Path(__file__).resolve().parents[1]


def test_operators_draw_as_deaps():
    """select_sus and cross_uniform make DEAP's choices from the same draws (DEAP's own
    operators, run on the global random seeded alike, are the reference)."""
    from deap import base, creator, tools
    if not hasattr(creator, "GATestFitness"):
        creator.create("GATestFitness", base.Fitness, weights=(1.0,))
        creator.create("GATestInd", list, fitness=creator.GATestFitness)
    gen = np.random.default_rng(5)
    for trial in range(20):
        n, k = 30, int(gen.integers(5, 40))
        ranks = gen.permutation(n) + 1.0
        fitness = [1.0 / np.sqrt(r) for r in ranks]
        inds = [creator.GATestInd([float(i)]) for i in range(n)]
        for ind, f in zip(inds, fitness):
            ind.fitness.values = (f,)
        state = random.getstate()
        try:
            random.seed(trial)
            ref = [int(x[0]) for x in tools.selStochasticUniversalSampling(inds, k)]
            a, b = list(gen.normal(size=5)), list(gen.normal(size=5))
            ref_child = tools.cxUniform(creator.GATestInd(a), creator.GATestInd(b), 0.5)[0]
        finally:
            random.setstate(state)
        mine = random.Random(trial)
        order = np.argsort(ranks, kind="stable").tolist()
        assert select_sus(fitness, order, k, mine) == ref
        assert cross_uniform(a, b, mine) == list(ref_child)


def test_a_search_is_deterministic_and_leaves_the_global_generators_alone():
    """The same seed gives the same A whatever the global random and numpy.random hold
    (they were reseeded by every search before), and the search leaves both untouched."""
    rec = read_record(ROOT / "data" / "runs" / "rect" / "velocity" /
                      "rect-ar06.00-mu0.30-53208d192ea3fbb3.json")
    task = Task.from_json(rec["task"])
    settings = GASettings(generations=15, runs=2)
    out = []
    for k in range(2):
        random.seed(100 + k)
        np.random.seed(200 + k)
        before = random.getstate(), np.random.get_state()[1].copy()
        out.append(optimize(task, "velocity", seed=3, settings=settings)["result"])
        assert random.getstate() == before[0]
        assert np.array_equal(np.random.get_state()[1], before[1])
    assert out[0]["admittance"] == out[1]["admittance"]
    assert out[0]["params"] == out[1]["params"]
