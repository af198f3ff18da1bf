"""The insertion selection closed over its own paths (docs/theory.md §17.8) on rollout
tasks: per round the search's status, whether the A is certified, its training failures
per frame, its visited and violating configurations; every known admittance judged on
its own paths; the chosen A, its fresh-start validation and the time of each phase.

    PYTHONPATH=$PWD python benchmarks/bench_closure.py [--shape rect] [--ar 6] [--mu 0.3]
        [--train 100] [--validate 300] [--rounds 5]

Seeds: the identity, the realistic RCC and the task's velocity and friction records
(``admlib.simulate.admittances.admittance``).  Prints figures only; nothing is
asserted.  One core: run it under ``nice``.
"""
from __future__ import annotations

import argparse
import time

import numpy as np

from admlib.geometry import make_task
from admlib.selection.closure import close_over_paths, validate
from admlib.simulate.admittances import MissingRecord, admittance

SEEDS = ("identity", "rcc", "velocity", "friction")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--shape", nargs="+", default=["rect"])
    ap.add_argument("--ar", type=float, nargs="+", default=[6.0])
    ap.add_argument("--mu", type=float, nargs="+", default=[0.3])
    ap.add_argument("--train", type=int, default=100)
    ap.add_argument("--validate", type=int, default=300)
    ap.add_argument("--rounds", type=int, default=5)
    a = ap.parse_args()
    for shape in a.shape:
        for ar in a.ar:
            for mu in a.mu:
                task = make_task(shape, ar, mu)
                names, seeds = [], []
                for k in SEEDS:
                    try:
                        seeds.append(admittance(task, k))
                        names.append(k)
                    except MissingRecord:
                        pass
                t = time.perf_counter()
                c = close_over_paths(task, train_starts=a.train, rounds=a.rounds,
                                     extra_seeds=np.array(seeds), log=print)
                wall = time.perf_counter() - t
                print(f"{shape} AR {ar:g} μ {mu:g}: {c.status}, chosen {c.chosen} "
                      f"({', '.join(f'seed {i} = {n}' for i, n in enumerate(names))}), "
                      f"{wall:.0f} s: " + ", ".join(f"{k} {v:.0f} s" for k, v in c.timings.items()))
                for x in c.candidates:
                    print(f"  {x['source']:>8}: closed {x['closed']!s:5}  worst Vm {x['vm_worst']:.4f}"
                          f"  failures {x['failures']}  violating {x['violating']}")
                print("  A =", np.array(c.admittance).round(6).tolist())
                if a.validate:
                    t = time.perf_counter()
                    v = validate(task, c.admittance, n=a.validate)
                    for f, d in v.by_frame.items():
                        print(f"  validation {f}: {d['assembled']}/{v.n} assembled, failure "
                              f"≤ {100 * d['failure_upper_95']:.2f} % (95 %), peak φ "
                              f"{d['phi_max']:.3g}; {time.perf_counter() - t:.0f} s")


if __name__ == "__main__":
    main()
