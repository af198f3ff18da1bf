"""A first `insertion` selection (docs/theory.md §17.7) on rect AR 6 and AR 2 at μ 0.3, for
the tool approach, the world approach and both: feasibility, the worst Vm beside the
velocity optimum of the run record, the least margins on the certification grid, and
the time of each phase (states, seeds, search, grid check).

    PYTHONPATH=$PWD python benchmarks/bench_insertion.py [--phi-max 5] [--ar 6 2]
    PYTHONPATH=$PWD python benchmarks/bench_insertion.py --design [--ar 6] [--mu 0.3 0.7] [--train-starts 100] [--validate 3000] [--mujoco 200]
    PYTHONPATH=$PWD python benchmarks/bench_insertion.py --ladder --ar 6 12 --mu 0.7
    PYTHONPATH=$PWD python benchmarks/bench_insertion.py --ladder --judge --ar 2 --mu 0.7 --ratios 300 1000

``--design``: the whole design of ``insertion-runs`` (admlib.insertion_run.design_insertion,
its settings: ``--train-starts`` (100 by default; ``insertion-runs`` uses 300), 3 rounds,
3,000 validation and 200 MuJoCo starts per frame) on one core, the time of each phase: the selection proper (states, the searches,
the training rollouts, the visited configurations, the seeds judged on their own paths)
and then the validation and the MuJoCo check.

``--ladder``: the RCC ladder's evidence (docs/theory.md §17.9): remote centre compliances
at ``--ratios`` × ``--depths`` (in peg lengths below the top-centre) simulated from the
closure's training starts (``--train-starts``, seed stream of
:data:`admlib.selection.closure.TRAIN_STREAM`) in both frames, in one batch: training
failures, median time from the first contact and peak φ per frame.  With ``--judge``,
each ratio is one rung of the closure's ladder (its four depths) judged as the closure
judges a candidate: certified, the visited configurations violating a margin, closed.

Prints figures only; nothing is asserted.  One core: run it under ``nice``.
"""
from __future__ import annotations

import argparse
import glob
import time

import numpy as np

from admlib.geometry import Task
from admlib.paths import DATA_DIR
from admlib.records import read_record
from admlib.selection.insertion import InsertionProblem, evaluate_insertion, select_insertion
from admlib.contact import analyse, certification_grid
from admlib.screws import params_from_admittance


def _record(objective, ar, mu):
    f = glob.glob(str(DATA_DIR / f"runs/rect/{objective}/rect-ar{ar:05.2f}-mu{mu:.2f}-*.json"))
    return read_record(f[0])


def _known(task, recs, frames, phi_max):
    """Each record's A under the insertion constraints: feasible on the extremals and
    grid violations, and its worst Vm over the frames."""
    an = analyse(task)
    prob = InsertionProblem(task, an.constraint, an.velocity, frames, phi_max)
    grid = certification_grid(task, an.states)
    P = np.array([params_from_admittance(np.array(r["result"]["admittance"])) for r in recs])
    ev, eg = evaluate_insertion(P, prob), evaluate_insertion(P, prob, grid)
    return [(r["objective"], bool(ev.feasible[i]), float(eg.violation[i]), float(ev.worst[i]))
            for i, r in enumerate(recs)]


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--ar", type=float, nargs="+", default=[6.0, 2.0])
    ap.add_argument("--mu", type=float, nargs="+", default=[0.3])
    ap.add_argument("--design", action="store_true", help="time the whole insertion design")
    ap.add_argument("--phi-max", type=float, default=None)
    ap.add_argument("--frames", nargs="+", default=["tool", "world", "tool+world"])
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--train-starts", type=int, default=None,
                    help="training starts (default 100 with --design, 300 with --ladder)")
    ap.add_argument("--ladder", action="store_true", help="RCC ratios × depths on the training starts")
    ap.add_argument("--ratios", type=float, nargs="+", default=[300.0, 1000.0, 3000.0, 10000.0])
    ap.add_argument("--depths", type=float, nargs="+", default=[0.5, 1.0])
    ap.add_argument("--judge", action="store_true", help="judge each ratio as a ladder rung")
    ap.add_argument("--validate", type=int, default=3000, help="--design: validation starts per frame")
    ap.add_argument("--mujoco", type=int, default=200, help="--design: MuJoCo starts per frame")
    a = ap.parse_args(argv)
    if a.design:
        return design(a)
    if a.ladder:
        return ladder(a)
    a.mu = a.mu[0]
    for ar in a.ar:
        vel, fri = _record("velocity", ar, a.mu), _record("friction", ar, a.mu)
        task = Task.from_json(vel["task"])
        seeds = np.array([vel["result"]["admittance"], fri["result"]["admittance"]])
        print(f"rect AR {ar:g} μ {a.mu:g}: velocity optimum (record, tool frame) "
              f"worst Vm {vel['result']['vm_worst']:.4f}; friction A {fri['result']['vm_worst']:.4f}"
              f"; phi_max {a.phi_max}")
        for fr in a.frames:
            frames = tuple(fr.split("+"))
            for name, feas, gviol, worst in _known(task, [vel, fri], frames, a.phi_max):
                print(f"  [{fr}] record {name} A: extremals feasible {feas}, grid violation "
                      f"{gviol:.3g}, worst Vm {worst:.4f}")
            t = time.perf_counter()
            sel = select_insertion(task, frames=frames, phi_max=a.phi_max, seed=a.seed,
                                   extra_seeds=seeds)
            wall = time.perf_counter() - t
            ph = ", ".join(f"{k} {v:.1f} s" for k, v in sel.timings.items())
            print(f"  [{fr}] insertion: {sel.status}, worst Vm {sel.vm_worst:.4f} "
                  f"(by frame {', '.join(f'{k} {v:.4f}' for k, v in sel.vm_by_frame.items())}), "
                  f"price {sel.vm_worst - vel['result']['vm_worst']:+.4f} over the velocity optimum")
            print("      least grid margins: "
                  + ", ".join(f"{k} {v:.4g}" for k, v in sel.margins.items())
                  + f"; grid violations {sel.grid_violations}; rounds {len(sel.rounds)}")
            print(f"      time {wall:.1f} s ({ph}); {sel.evaluations} candidates evaluated")
            print(f"      A = {np.round(sel.admittance, 4).tolist()}")
            for b in sel.binding[:4]:
                print(f"      binding: {b}")


def design(a):
    from admlib.geometry import make_task
    from admlib.insertion_run import design_insertion
    sel_phases = ("states", "select", "simulate", "visited", "seeds", "ladder")
    for ar in a.ar:
        for mu in a.mu:
            task = make_task("rect", ar, mu)
            t = time.perf_counter()
            rec = design_insertion(task, force_max=a.phi_max, train_starts=a.train_starts or 100,
                                   rounds=3,
                                   validate_n=a.validate, mujoco=a.mujoco, seed=a.seed)
            wall = time.perf_counter() - t
            tm = rec["provenance"]["timings_s"]
            sel = sum(tm.get(k, 0.0) for k in sel_phases)
            print(f"rect AR {ar:g} μ {mu:g}: {rec['status']}, chosen {rec['result']['chosen']} "
                  f"({len(rec['rounds'])} rounds, {len(rec['candidates'])} candidates); "
                  f"selection {sel:.1f} s (" + ", ".join(f"{k} {tm.get(k, 0.0):.1f}" for k in sel_phases)
                  + f"), validation {tm['validate']:.1f} s, MuJoCo {tm['mujoco']:.1f} s; "
                  f"whole design {wall:.1f} s", flush=True)


def ladder(a):
    from admlib.geometry import make_task
    from admlib.selection.closure import TRAIN_STREAM, _starts
    from admlib.simulate import simulate_many
    from admlib.simulate.admittances import rcc_admittance
    n = a.train_starts or 300
    if a.judge:
        return judge_rungs(a, n)
    for ar in a.ar:
        for mu in a.mu:
            task = make_task("rect", ar, mu)
            train = _starts(task, n, a.seed, TRAIN_STREAM)
            grid = [(r, d) for r in a.ratios for d in a.depths]
            As = [rcc_admittance(task, angular=1.0 / r, depth=d * task.length) for r, d in grid]
            t = time.perf_counter()
            res = simulate_many(task, As, train, frames=("tool", "world"), record=False)
            print(f"rect AR {ar:g} μ {mu:g}: {len(As)} RCCs × {n} training starts × 2 frames in "
                  f"{time.perf_counter() - t:.0f} s", flush=True)
            for (r, d), by in zip(grid, res):
                cells = []
                for f, x in by.items():
                    tfc = x.time_from_contact[np.isfinite(x.time_from_contact)]
                    med = f"{np.median(tfc):.2f}" if len(tfc) else "—"
                    cells.append(f"{f} {int(np.sum(np.asarray(x.outcome) != 0))} failed, median "
                                 f"{med} W, peak φ {np.max(x.phi_max):.3g}")
                print(f"  ratio {r:g}, depth {d:g} L: " + "; ".join(cells), flush=True)


def judge_rungs(a, n):
    from admlib.geometry import make_task
    from admlib.selection.closure import TRAIN_STREAM, _rcc_ladder, _starts
    from admlib.selection.insertion import unassembled
    frames = ("tool", "world")
    for ar in a.ar:
        for mu in a.mu:
            task = make_task("rect", ar, mu)
            an = analyse(task)
            ext = InsertionProblem(task, unassembled(task, an.constraint), an.velocity, frames)
            grid = unassembled(task, certification_grid(task, an.states))
            train = _starts(task, n, a.seed, TRAIN_STREAM)
            print(f"rect AR {ar:g} μ {mu:g}, {n} training starts per frame:", flush=True)
            for r in a.ratios:
                t = time.perf_counter()
                rung = _rcc_ladder(task, ext, grid, train, frames, 20000, (r,), lambda m: None)
                print(f"  rung {r:g} ({time.perf_counter() - t:.0f} s)", flush=True)
                for c in rung:
                    print(f"    {c['source']}: certified {c['certified']}, failures {c['failures']}, "
                          f"violating {c['violating']}, closed {c['closed']}, worst Vm "
                          f"{c['vm_worst']:.3f}, median training time {c['tfc_median']:.2f} W",
                          flush=True)


if __name__ == "__main__":
    main()
