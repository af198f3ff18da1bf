"""Benchmark the sweep engine: per-run times of the committed data set and the
throughput of local worker processes, 1 against 2 workers.

- Per-run times: median and 95th percentile of ``elapsed_s`` per shape and objective,
  from ``data/summary.csv`` (each run's own recorded wall time).
- Scaling: the same fixed sample of thesis runs (every ``--stride``-th of the 1,800)
  swept from scratch into a temporary cache with 1 and then 2 worker processes.

Run: ``.venv/bin/python benchmarks/bench_sweep.py [--stride 60]``.
"""
from __future__ import annotations

import argparse
import csv
import statistics
import tempfile
import time
from collections import defaultdict
from pathlib import Path

import numpy as np

from admlib.sweep import DATA_DIR, run_sweep, thesis_specs


def per_run(summary: Path):
    rows = list(csv.DictReader(summary.open()))
    groups = defaultdict(list)
    for r in rows:
        if r["elapsed_s"]:
            groups[(r["shape"], r["objective"])].append(float(r["elapsed_s"]))
            groups[(r["shape"], "all")].append(float(r["elapsed_s"]))
    print(f"{len(rows)} runs in {summary}")
    print(f"{'shape':<6} {'objective':<9} {'runs':>5} {'median s':>9} {'p95 s':>7} {'sum s':>8}")
    for (shape, obj), v in sorted(groups.items()):
        print(f"{shape:<6} {obj:<9} {len(v):5d} {statistics.median(v):9.2f} "
              f"{np.percentile(v, 95):7.2f} {sum(v):8.0f}")
    total = sum(float(r["elapsed_s"]) for r in rows if r["elapsed_s"])
    print(f"sum of per-run times: {total:.0f} s ({total / 3600:.2f} h of one core)")


def scaling(stride: int):
    sample = thesis_specs()[::stride]
    out = {}
    for workers in (1, 2):
        with tempfile.TemporaryDirectory() as d:
            t = time.perf_counter()
            c = run_sweep(sample, d, workers=workers, progress=False, log=lambda m: None)
            out[workers] = time.perf_counter() - t
            assert c["done"] + c["failed"] == len(sample)
        print(f"{len(sample)} runs with {workers} worker(s): {out[workers]:.1f} s "
              f"({len(sample) / out[workers] * 60:.1f} runs/min)")
    print(f"speed-up 1 → 2 workers: {out[1] / out[2]:.2f}×")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--stride", type=int, default=60)
    ap.add_argument("--summary", default=str(DATA_DIR / "summary.csv"))
    ap.add_argument("--no-scaling", action="store_true")
    args = ap.parse_args(argv)
    if Path(args.summary).exists():
        per_run(Path(args.summary))
    if not args.no_scaling:
        scaling(args.stride)


if __name__ == "__main__":
    main()
