"""Benchmark: insertion rollouts per second for one task (issue 10).

Run: ``.venv/bin/python benchmarks/bench_simulate.py [--shape rect --ar 6 --mu 0.3]
[--admittance velocity] [--starts 1000] [--repeat 3]``.  Target: 1,000 rollouts of one
task in under 10 s on one core.  Prints the median and best wall time over the repeats
(a fresh batch of starts, the same seed, each time) and the outcome counts.
"""
import argparse
import os
import statistics
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")          # one core
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402

from admlib.geometry import make_task  # noqa: E402
from admlib.simulate import random_starts, simulate  # noqa: E402
from admlib.simulate.admittances import admittance  # noqa: E402


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--shape", default="rect")
    ap.add_argument("--ar", type=float, default=6.0)
    ap.add_argument("--mu", type=float, default=0.3)
    ap.add_argument("--admittance", default="velocity")
    ap.add_argument("--starts", type=int, default=1000)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--repeat", type=int, default=3)
    a = ap.parse_args()
    task = make_task(a.shape, a.ar, a.mu)
    A = admittance(task, a.admittance)
    times = []
    for _ in range(a.repeat):
        q = random_starts(task, a.starts, np.random.default_rng(a.seed))
        t0 = time.perf_counter()
        res = simulate(task, A, q)
        times.append(time.perf_counter() - t0)
    med, best = statistics.median(times), min(times)
    print(f"{a.shape} AR {a.ar:g} μ {a.mu:g}, {a.admittance}: {a.starts} rollouts")
    print(f"  wall time   median {med:.2f} s, best {best:.2f} s over {a.repeat} repeats "
          f"(target < 10 s)")
    print(f"  rate        {a.starts / med:.0f} rollouts/s (median), {a.starts / best:.0f} (best)")
    print(f"  outcomes    {res.counts()}")
    print(f"  steps/path  mean {res.steps.mean():.0f}, max {res.steps.max()}; "
          f"events/path mean {res.events.mean():.1f}")


if __name__ == "__main__":
    main()
