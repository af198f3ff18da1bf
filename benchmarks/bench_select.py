"""Benchmark: one full velocity selection (states + GA + polish + certification + LB).

Issue 4's targets on the project's 2-core machine: median ≤ 5 s for rect AR 6 μ 0.3 and
≤ 15 s for stake AR 6 μ 0.3 (the thesis needed hours of grid time per task).  Prints
the median and minimum wall time, candidate evaluations per second, and the split of
time across stages (from the run record's provenance).

Run: ``.venv/bin/python benchmarks/bench_select.py [--repeats N] [--cases rect:6,stake:6]``.
"""
from __future__ import annotations

import argparse
import statistics
import time

from admlib.geometry import make_task
from admlib.run import optimize


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--cases", default="rect:6,stake:6")
    ap.add_argument("--mu", type=float, default=0.3)
    args = ap.parse_args(argv)
    for case in args.cases.split(","):
        shape, ar = case.split(":")
        walls, evals, splits, vms = [], [], [], []
        for r in range(args.repeats):
            task = make_task(shape, float(ar), args.mu)      # fresh: nothing cached
            t = time.perf_counter()
            rec = optimize(task, "velocity", seed=1)
            walls.append(time.perf_counter() - t)
            evals.append(rec["provenance"]["evaluations"])
            splits.append(rec["provenance"]["timings_s"])
            vms.append(rec["result"]["vm_worst"])
        med = statistics.median(walls)
        k = walls.index(sorted(walls)[len(walls) // 2])
        print(f"{shape} AR {ar} μ {args.mu:g}: median {med:.2f} s (min {min(walls):.2f} s) "
              f"over {args.repeats} runs; status {rec['result']['status']}, "
              f"vm_worst {vms[k]:.6f}, gap {rec['result']['gap']:.2e}")
        print(f"  candidate evaluations {evals[k]}  →  {evals[k] / walls[k]:.0f} per second")
        stages = splits[k]
        total = sum(stages.values())
        for name, v in stages.items():
            print(f"  {name:<14s} {v:7.3f} s  ({100 * v / walls[k]:4.1f} %)")
        print(f"  other          {walls[k] - total:7.3f} s")


if __name__ == "__main__":
    main()
