"""Benchmark the vectorised core: motion + margin + Vm for 30 candidates × 5000 configurations.

Issue 2's target: under 0.2 s (median of repeats) on the project's 2-core machine.

The configuration set is rect AR 6: random (δ, θ) on each of the six single-point
states of docs/theory.md §4, plus the two-point states V4-E2 E6-V4 and V7-E4 E4-V3 on their
feasible θ ranges (about 10% of rows).  The 30 admittances come from random Cholesky
parameters.  One evaluation is

    resolve_motion (at μ' = μ)  →  margin  →  ideal_twist + velocity_metric,

the work one GA fitness evaluation does per friction corner.  The script also times the
full four-corner :func:`admlib.reduction.constraint_margins` (the optimiser's constraint
function), and prints the throughput in (candidate × configuration) evaluations per second.
Last, the optimiser's own batch size: ``problem.evaluate`` of 20 candidates on the rect
AR 5 μ 0.7 extremal sets, where NumPy's per-call overhead, not arithmetic, dominates;
run it with ``ADMLIB_NUMBA=0`` for the NumPy path.

Run: ``.venv/bin/python benchmarks/bench_core.py [--repeats N] [--profile]``.
"""
from __future__ import annotations

import argparse
import time

import numpy as np

from admlib.configs import ConfigSet, edge_length, parse_state, single_config, two_point_config
from admlib.geometry import rect_task
from admlib.metric import ideal_twist, velocity_metric
from admlib.motion import resolve_motion
from admlib.reduction import constraint_margins, margin
from admlib.screws import admittance_from_params

N_CONFIGS = 5000
N_CANDIDATES = 30
SINGLE = ("V4-E2", "V7-E4", "E3-V3", "E4-V3", "E6-V4", "E7-V4")
TWO = (("V4-E2 E6-V4", 0.02, 0.087), ("V7-E4 E4-V3", -0.087, -0.02))


def build(seed: int = 0):
    rng = np.random.default_rng(seed)
    task = rect_task(6.0, mu=0.3)
    n_two = N_CONFIGS // 10
    n_single = N_CONFIGS - n_two
    ids, qs = [], []
    per = np.full(len(SINGLE), n_single // len(SINGLE))
    per[: n_single - per.sum()] += 1
    for s, n in zip(SINGLE, per):
        (c,) = parse_state(task, s)
        qs.append(single_config(task, s, rng.uniform(0, edge_length(task, c), n),
                                rng.uniform(-np.pi / 36, np.pi / 36, n)))
        ids += [s] * n
    for k, (s, lo, hi) in enumerate(TWO):
        n = n_two // 2 + (k < n_two % 2)
        q, _ = two_point_config(task, s, rng.uniform(lo, hi, n))
        assert np.all(np.isfinite(q)), s
        qs.append(q)
        ids += [s] * n
    q = np.concatenate(qs)
    cs = ConfigSet.from_ids(task, ids, q)
    A = admittance_from_params(rng.normal(size=(N_CANDIDATES, 5)) * 0.8)
    ti = ideal_twist(task, cs.q)
    return task, cs, A, ti


def _median_time(fn, repeats):
    fn()                                          # warm-up
    ts = []
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t)
    return float(np.median(ts)), float(np.min(ts))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=9)
    ap.add_argument("--profile", action="store_true", help="cProfile one full evaluation")
    args = ap.parse_args(argv)
    if args.repeats < 1:
        ap.error("--repeats must be ≥ 1")

    task, cs, A, _ = build()
    peg, t0, mu = task.peg, task.t0, task.mu
    state = {}

    def motion():
        state["m"] = resolve_motion(A, cs.wn, cs.wt, cs.nc, t0, mu)

    motion()
    tmot = state["m"].t

    def marg():
        return margin(peg, cs.q, tmot)

    def vm():
        return velocity_metric(tmot, ideal_twist(task, cs.q), peg)

    def total():
        m = resolve_motion(A, cs.wn, cs.wt, cs.nc, t0, mu)
        mg = margin(peg, cs.q, m.t)
        v = velocity_metric(m.t, ideal_twist(task, cs.q), peg)
        return m, mg, v

    def corners():
        return constraint_margins(A, task, cs, mu)

    m, mg, v = total()
    print(f"{N_CANDIDATES} candidates × {len(cs)} configurations "
          f"({int(np.sum(cs.nc == 2))} two-point), rect AR 6, μ = {mu}; "
          f"median of {args.repeats} repeats")
    print(f"  valid motions {m.valid.mean():.1%}, finite Vm {np.isfinite(v).mean():.1%}")
    rows = [("motion (resolve_motion)", motion), ("margin", marg),
            ("Vm (ideal_twist + velocity_metric)", vm),
            ("TOTAL motion + margin + Vm", total),
            ("constraint_margins, 4 friction corners", corners)]
    res = {}
    for name, fn in rows:
        med, best = _median_time(fn, args.repeats)
        res[name] = med
        print(f"  {name:<38s} median {med * 1e3:8.1f} ms   (min {best * 1e3:7.1f} ms)")
    tot = res["TOTAL motion + margin + Vm"]
    n = N_CANDIDATES * len(cs)
    print(f"  throughput: {n / tot:.3g} (candidate × configuration) evaluations/s of motion + "
          f"margin + Vm; {n / res['constraint_margins, 4 friction corners']:.3g}/s of the "
          f"four-corner constraint function")
    print(f"  target < 200 ms: {'met' if tot < 0.2 else 'NOT met'} ({tot * 1e3:.1f} ms)")

    # the optimiser's batch: a GA population on one record's constraint and velocity sets
    from admlib.contact import analyse
    from admlib.geometry import make_task
    from admlib.selection.problem import Problem, evaluate
    from admlib import mechanics
    t5 = make_task("rect", 5, 0.7)
    an = analyse(t5)
    prob = Problem(t5, an.constraint, an.velocity, t5.mu)
    P = np.random.default_rng(5).uniform(-1, 1, (20, 5))
    evaluate(P, prob)
    reps = []
    for _ in range(max(3, args.repeats)):
        t = time.perf_counter()
        for _ in range(50):
            evaluate(P, prob)
        reps.append((time.perf_counter() - t) / 50)
    med = float(np.median(reps))
    print(f"optimiser batch: 20 candidates × rect AR 5 μ 0.7 ({len(an.constraint)} constraint, "
          f"{len(an.velocity)} velocity configurations), compiled kernels "
          f"{'on' if mechanics.COMPILED else 'off (ADMLIB_NUMBA=0)'}")
    print(f"  problem.evaluate                       median {med * 1e3:8.2f} ms   "
          f"({20 * (len(an.constraint) + len(an.velocity)) / med:.3g} evaluations/s)")

    if args.profile:
        import cProfile
        import pstats
        pr = cProfile.Profile()
        pr.enable()
        for _ in range(5):
            total()
        pr.disable()
        pstats.Stats(pr).sort_stats("tottime").print_stats(12)
    return res


if __name__ == "__main__":
    main()
