"""Benchmark: the velocity selection against a generic global optimiser where the
error-reduction constraints bind.

For each binding task, SciPy's differential evolution (population 40 per parameter,
best1bin, 600 generations, seed 0) minimises worst Vm + 100 × (summed margin violation)
on the selection's own final constraint set (its extremals plus the configurations its
certification added); the DE optimum is then checked on the same set.  Prints the
selection's certified worst Vm, DE's, their ratio, and both times.  Issue 9's target:
the selection never more than 0.5 % above DE.

With ``--from-data`` the selection side is the committed record of each task in
``data/`` (the sweep's output, continuation and refine pass included) instead of a fresh
run; tests/test_select.py checks the same eight tasks that way.

Run: ``.venv/bin/python benchmarks/bench_binding.py [--cases rect:6:0.7,...] [--from-data]``.
"""
from __future__ import annotations

import argparse
import time

import numpy as np
from scipy.optimize import differential_evolution

from admlib.configs import ConfigSet
from admlib.geometry import make_task
from admlib.run import optimize
from admlib.selection import Problem, evaluate
from admlib.selection.problem import BOUND_HI, BOUND_LO

CASES = "rect:6:0.7,rect:3:0.7,rect:3.4:0.7,rect:5:0.7,rect:2.4:0.5,rect:2:0.7"
DATA_CASES = "rect:2:0.7,rect:2.4:0.5,rect:3.4:0.7,rect:5:0.7,rect:6:0.7,rect:7:0.7,tri:0.8:0.7,stake:1:0.7"


def de_on_record(rec, seed=0):
    task = make_task(rec["task"]["shape"], rec["task"]["aspect_ratio"], rec["task"]["mu"])
    ext = rec["extremals"]
    cs = ConfigSet.from_ids(task, [e["state"] for e in ext], [e["q"] for e in ext],
                            [e["use"] for e in ext])
    vel = np.array([e["use"] == "velocity" for e in ext])
    pr = Problem(task, cs.subset(np.nonzero(~vel)[0]), cs.subset(np.nonzero(vel)[0]), task.mu)

    def f(x):
        ev = evaluate(np.atleast_2d(x.T), pr)
        return ev.worst + 100.0 * ev.violation

    res = differential_evolution(f, list(zip(BOUND_LO, BOUND_HI)), popsize=40, seed=seed,
                                 vectorized=True, updating="deferred", maxiter=600,
                                 tol=1e-10, polish=False)
    ev = evaluate(res.x[None], pr)
    return float(ev.worst[0]), bool(ev.feasible[0])


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", default=None)
    ap.add_argument("--from-data", action="store_true",
                    help="compare the committed records of data/ instead of fresh runs")
    a = ap.parse_args(argv)
    cases = a.cases or (DATA_CASES if a.from_data else CASES)
    print(f"{'task':<18} {'selection':>10} {'status':>10} {'DE':>10} {'DE feas.':>8} "
          f"{'ratio':>8} {'t_sel s':>8} {'t_DE s':>8}")
    worst_ratio = 0.0
    for case in cases.split(","):
        shape, ar, mu = case.split(":")
        t = time.perf_counter()
        if a.from_data:
            from admlib.records import read_record
            from admlib.sweep import RunSpec, record_path
            rec = read_record(record_path(RunSpec(shape, float(ar), float(mu))))
            ts = rec["provenance"]["elapsed_s"]
        else:
            rec = optimize(make_task(shape, float(ar), float(mu)), "velocity", seed=1)
            ts = time.perf_counter() - t
        t = time.perf_counter()
        vde, ok = de_on_record(rec)
        td = time.perf_counter() - t
        v = rec["result"]["vm_worst"]
        ratio = v / vde if ok else float("nan")
        if ok:
            worst_ratio = max(worst_ratio, ratio)
        print(f"{shape} AR {ar} μ {mu:<6} {v:10.5f} {rec['result']['status']:>10} {vde:10.5f} "
              f"{str(ok):>8} {ratio:8.4f} {ts:8.1f} {td:8.1f}", flush=True)
    print(f"largest selection/DE ratio over DE-feasible tasks: {worst_ratio:.4f} "
          f"(target ≤ 1.005)")


if __name__ == "__main__":
    main()
