"""Benchmark: insertion rollouts per second for one task, and the whole Monte Carlo set's
wall time on two cores (issue 10).

Run: ``.venv/bin/python benchmarks/bench_simulate.py [--shape rect --ar 6 --mu 0.3]
[--admittance velocity] [--starts 1000] [--repeat 3] [--set-workers 2] [--no-set]``.

- **One task.** Target: 1,000 rollouts of one task in under 10 s on one core.  Prints
  the median and best wall time over the repeats (a fresh batch of starts, the same
  seed, each time) and the outcome counts.
- **The set** (:func:`admlib.simulate.montecarlo.mc_specs`: 3 shapes × AR 2, 6, 12 ×
  μ 0.3, 0.7 × 4 admittances, 1,000 starts each, 72,000 rollouts) computed from
  scratch into a temporary folder (the run records read from ``data/runs``) on a local
  pool of ``--set-workers`` processes.
- **MuJoCo** (:func:`mujoco_rate`, ``--mj-starts``, ``--mj-sample``): MuJoCo rollouts per
  second on the one task in both approach frames, and the whole MuJoCo set's time
  (18 tasks × 5 admittances × 2 frames × 200 starts) estimated from CPU time on a sample
  of every cell; target under 20 minutes on two cores (docs/theory.md §16.4).  Its
  cache files are discarded; ``make rollouts`` writes the committed ones.

Measured on the development machine, idle (2 cores), simulator version 4 and MuJoCo
model 2, ``--no-set --repeat 1``: one task (rect AR 6 μ 0.3, velocity, 1,000 starts)
33.5 s, 30 rollouts/s, against the 10 s target of the first simulator (the Coulomb
modes, the pessimistic branch and the event hysteresis of §5.1 cost it); MuJoCo on the
same task, 100 starts, 55 rollouts/s (tool frame), 91 (world); the MuJoCo set estimate
20.7 CPU-ms per rollout, 12.4 CPU-min, 6.2 min on two cores.  ``make rollouts`` itself:
the whole quasi-static set (180 files × 1,000 starts) 3,578 s on two cores shared with
other jobs; the whole MuJoCo set (180 files × 200 starts) 258 s on two idle cores.

The first simulator (no sticking, 72,000 rollouts), for the record: one task in 4.3 s
(231 rollouts/s), its whole set in 6.3 min on two cores.
"""
import argparse
import os
import shutil
import statistics
import sys
import tempfile
import time
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")          # one core
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402

from admlib.geometry import make_task  # noqa: E402
from admlib.simulate import random_starts, simulate  # noqa: E402
from admlib.simulate.admittances import DATA_DIR, admittance  # noqa: E402
from admlib.simulate.montecarlo import mc_specs, run_rollouts  # noqa: E402


def one_task(a):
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


def whole_set(a):
    specs = mc_specs(starts=a.set_starts)
    tmp = Path(tempfile.mkdtemp(prefix="bench-rollouts-"))
    try:
        (tmp / "runs").symlink_to(Path(a.data_dir).resolve() / "runs", target_is_directory=True)
        t0 = time.perf_counter()
        c = run_rollouts(specs, tmp, workers=a.set_workers, progress=sys.stderr.isatty(),
                         log=lambda m: print(m, file=sys.stderr))
        wall = time.perf_counter() - t0
    finally:
        shutil.rmtree(tmp)
    n = len(specs) * a.set_starts
    print(f"Monte Carlo set: {len(specs)} rollout sets × {a.set_starts} starts = {n:,} rollouts "
          f"on {a.set_workers} worker processes ({c['done']} done, {c['failed']} failed)")
    print(f"  wall time   {wall:.1f} s = {wall / 60:.2f} min (target < 10 min on two cores)")
    print(f"  rate        {n / wall:.0f} rollouts/s")


def mujoco_rate(a):
    """MuJoCo rollouts per second (admlib.simulate.mjengine) on the one task, and the
    whole MuJoCo set's time estimated from a sample of every cell: 18 tasks × the
    admittance kinds × 2 frames, ``--mj-sample`` starts each (lowered 0.2 W above the
    fixed part), scaled to ``--mj-set-starts`` starts per cell and 5 admittances on
    ``--set-workers`` cores."""
    from bench_mjengine import lowered_starts

    from admlib.simulate.admittances import KINDS
    from admlib.simulate.mjengine import simulate_mujoco
    task = make_task(a.shape, a.ar, a.mu)
    A = admittance(task, a.admittance)
    q = lowered_starts(task, a.mj_starts, np.random.default_rng(a.seed))
    for frame in ("tool", "world"):
        r = simulate_mujoco(task, A, q, nominal_frame=frame)
        print(f"MuJoCo {a.shape} AR {a.ar:g} μ {a.mu:g}, {a.admittance}, {frame} frame: "
              f"{len(q)} rollouts in {r.wall_s:.2f} s = {len(q) / r.wall_s:.1f} rollouts/s "
              f"({r.steps.mean():.0f} steps/path, {r.wall_s / r.steps.sum() * 1e6:.0f} µs/step); "
              f"{r.counts()}", flush=True)
    if a.mj_sample <= 0:
        return
    cpu, n = 0.0, 0
    for spec in mc_specs(starts=1):
        if spec.admittance not in KINDS:
            continue
        t = spec.task()
        Ak = admittance(t, spec.admittance)
        qs = lowered_starts(t, a.mj_sample, np.random.default_rng(a.seed))
        for frame in ("tool", "world"):
            t0 = time.process_time()
            simulate_mujoco(t, Ak, qs, nominal_frame=frame)
            cpu += time.process_time() - t0
            n += len(qs)
    per = cpu / n
    total = per * 18 * 5 * 2 * a.mj_set_starts
    print(f"MuJoCo set estimate: {n} sampled rollouts, {per * 1e3:.1f} CPU-ms each; "
          f"18 tasks × 5 admittances × 2 frames × {a.mj_set_starts} starts = "
          f"{total / 60:.1f} CPU-min, {total / 60 / a.set_workers:.1f} min on "
          f"{a.set_workers} cores (target < 20 min)")


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--shape", default="rect")
    ap.add_argument("--ar", type=float, default=6.0)
    ap.add_argument("--mu", type=float, default=0.3)
    ap.add_argument("--admittance", default="velocity")
    ap.add_argument("--starts", type=int, default=1000)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--set-workers", type=int, default=2)
    ap.add_argument("--set-starts", type=int, default=1000)
    ap.add_argument("--data-dir", default=str(DATA_DIR), help="where the run records are")
    ap.add_argument("--no-set", action="store_true", help="skip the whole-set timing")
    ap.add_argument("--mj-starts", type=int, default=100, help="MuJoCo rollouts timed (0: none)")
    ap.add_argument("--mj-sample", type=int, default=5, help="starts per cell of the MuJoCo set estimate")
    ap.add_argument("--mj-set-starts", type=int, default=200)
    a = ap.parse_args()
    one_task(a)
    if a.mj_starts > 0:
        mujoco_rate(a)
    if not a.no_set:
        whole_set(a)


if __name__ == "__main__":
    main()
