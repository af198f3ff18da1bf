"""``python -m admlib sweep`` and ``runs``: the command line of :mod:`admlib.sweep` and
:mod:`admlib.refine` (thesis §11, appendix F)."""
from __future__ import annotations

import argparse
import sys

from .refine import check_neighbours, refine_pass, scan_records
from .sweep import (DATA_DIR, SweepError, check_variants, executor_for, grid_specs,
                    parse_range, run_sweep, thesis_specs)

__all__ = ["add_commands", "cmd_sweep", "cmd_runs"]


def cmd_sweep(a) -> int:
    shapes = [s.strip() for s in a.shape.split(",") if s.strip()]
    for s in shapes:
        if s not in ("rect", "tri", "stake"):
            raise SweepError(f"shape must be rect, tri or stake, got {s!r}")
    objectives = [o.strip() for o in a.objective.split(",")]
    for o in objectives:
        if o not in ("velocity", "friction"):
            raise SweepError(f"objective must be velocity or friction, got {o!r}")
    specs = grid_specs(shapes, parse_range(a.ar), parse_range(a.mu), objectives, a.variant,
                       a.seed, a.generations, invariant=a.invariant_bounds)
    return _sweep_cli(a, specs)


def _sweep_cli(a, specs) -> int:
    """Run specs on the executor the arguments ask for; exit 1 if any run failed.  With
    ``--check-neighbours`` or ``--scan`` only check the cached records; with ``--refine``
    run the continuation pass after the sweep."""
    ex, client = executor_for(a)
    try:
        if getattr(a, "check_neighbours", False):
            beaten = check_neighbours(specs, a.data_dir, executor=ex, workers=a.workers)
            for s, seeds in beaten:
                print(f"beaten: {s.label()} by {', '.join(x['source'] for x in seeds)}")
            print(f"{len(beaten)} runs beaten by more than 0.5 % by a neighbour's or the "
                  f"other objective's admittance")
            return 0
        if getattr(a, "scan", False):
            res = scan_records(specs, a.data_dir, executor=ex, workers=a.workers,
                               stride=a.stride)
            n_cfg = sum(r["configurations"] for _, r in res)
            n_bad = sum(r["not_guided"] for _, r in res)
            for rec, r in res:
                if r["not_guided"]:
                    t = rec["task"]
                    print(f"not force-guided: {t['shape']} AR {t['aspect_ratio']:g} μ "
                          f"{t['mu']:g} {rec['objective']}: {r['not_guided']} "
                          f"configurations, worst {r['worst']}")
            print(f"scan: {len(res)} optimal records, {n_cfg} configurations, {n_bad} not "
                  f"force-guided")
            return 0
        c = run_sweep(specs, a.data_dir, executor=ex, workers=a.workers)
        if getattr(a, "refine", False):
            r = refine_pass(specs, a.data_dir, executor=ex, workers=a.workers)
            g = sorted(r["gains"])
            print(f"refine: {r['passes']} passes, {r['beaten']} beaten, {r['improved']} "
                  f"improved" + (f", gain median {100 * g[len(g) // 2]:.2f} %, max "
                                 f"{100 * g[-1]:.2f} %" if g else ""), file=sys.stderr)
    finally:
        if client is not None:
            client.close()
    print(f"{c['total']} runs: {c['done']} done, {c['cached']} cached, {c['failed']} failed",
          file=sys.stderr)
    return 0 if c["failed"] == 0 else 1


def cmd_runs(a) -> int:
    return _sweep_cli(a, thesis_specs(a.seed))


def _variant_arg(text):
    try:
        return check_variants(text)
    except SweepError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def add_commands(sub):
    s = sub.add_parser("sweep", help="run a sweep over shapes × AR × μ × objective")
    s.add_argument("--shape", default="rect,tri,stake")
    s.add_argument("--ar", default="0.2:20:0.2")
    s.add_argument("--mu", default="0.3,0.5,0.7")
    s.add_argument("--objective", default="velocity,friction")
    s.add_argument("--variant", default=["default"], type=_variant_arg,
                   help="default and/or no-two-point (comma list)")
    s.add_argument("--invariant-bounds", action="store_true",
                   help="the invariant-bounds formulation (docs/theory.md §16)")
    s.add_argument("--seed", type=int, default=1)
    s.add_argument("--generations", type=int, default=None, help=argparse.SUPPRESS)
    s.add_argument("--workers", type=int, default=None)
    s.add_argument("--scheduler", default=None, help="Dask scheduler address (tcp://host:8786)")
    s.add_argument("--data-dir", default=str(DATA_DIR))
    _checks(s)
    s.set_defaults(fn=cmd_sweep)
    r = sub.add_parser("runs", help="refresh the thesis's full data set (1,800 runs)")
    r.add_argument("--seed", type=int, default=1)
    r.add_argument("--workers", type=int, default=None)
    r.add_argument("--scheduler", default=None)
    r.add_argument("--data-dir", default=str(DATA_DIR))
    _checks(r)
    r.set_defaults(fn=cmd_runs)


def _checks(p):
    p.add_argument("--refine", action="store_true",
                   help="after the sweep, re-optimise runs a neighbour's admittance beats")
    p.add_argument("--check-neighbours", action="store_true",
                   help="only count the cached runs beaten by a neighbour by more than 0.5 %%")
    p.add_argument("--scan", action="store_true",
                   help="only scan the optimal cached records at 10x resolution, 8 friction steps")
    p.add_argument("--stride", type=int, default=1, help="with --scan: every N-th run")
