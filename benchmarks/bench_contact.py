"""Benchmark: contact-state enumeration plus all extremal sets (issue 3).

Run: ``.venv/bin/python benchmarks/bench_contact.py [--repeat N]``.  Target: under
0.5 s per task for rect AR 6 and stake AR 6 (enumeration + constraint + velocity
extremals).  The certification grid is timed separately.
"""
import argparse
import statistics
import time

from admlib.contact import analyse, certification_grid
from admlib.geometry import make_task

CASES = [("rect", 6.0), ("stake", 6.0), ("tri", 3.0)]


def bench(shape, ar, repeat):
    times, cert = [], []
    for _ in range(repeat):
        task = make_task(shape, ar)          # fresh task: no cached analysis
        t0 = time.perf_counter()
        an = analyse(task)
        t1 = time.perf_counter()
        cg = certification_grid(task, an.states)
        t2 = time.perf_counter()
        times.append(t1 - t0)
        cert.append(t2 - t1)
    return an, cg, statistics.median(times), min(times), statistics.median(cert)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=7)
    args = ap.parse_args()
    print(f"{'task':<10}{'states':>7}{'constr':>8}{'veloc':>7}{'cert':>7}"
          f"{'median s':>10}{'min s':>8}{'cert s':>8}")
    for shape, ar in CASES:
        an, cg, med, mn, cm = bench(shape, ar, args.repeat)
        print(f"{shape + ' ' + format(ar, 'g'):<10}{len(an.states):>7}{len(an.constraint):>8}"
              f"{len(an.velocity):>7}{len(cg):>7}{med:>10.3f}{mn:>8.3f}{cm:>8.3f}")


if __name__ == "__main__":
    main()
