"""Command line: ``python -m admlib {states,optimize,evaluate,sweep,runs,figures}``."""
from __future__ import annotations

import argparse
import json
import sys

__all__ = ["main"]


def _progress_bar(total, desc):
    """A tqdm bar on stderr when stderr is a terminal, else None."""
    if not sys.stderr.isatty():
        return None
    from tqdm import tqdm
    return tqdm(total=total, desc=desc, file=sys.stderr, unit="gen", leave=False)


def _task_from_args(a):
    from .geometry import make_task
    return make_task(a.shape, a.ar, a.mu)


def cmd_optimize(a) -> int:
    from .records import dumps, write_record
    from .run import GASettings, optimize
    task = _task_from_args(a)
    settings = GASettings(generations=a.generations) if a.generations else GASettings()
    bar = _progress_bar(None, f"{a.shape} AR {a.ar:g} μ {a.mu:g} {a.objective}")
    try:
        rec = optimize(task, a.objective, two_point=not a.no_two_point, seed=a.seed,
                       settings=settings, progress=(bar.update if bar else None))
    finally:
        if bar:
            bar.close()
    if a.out:
        write_record(rec, a.out)
        r = rec["result"]
        print(f"{a.out}: {r['status']}, vm_worst {r['vm_worst']:.4f}, "
              f"LB {r['vm_lower_bound']:.4f}, min_margin {r['min_margin']}", file=sys.stderr)
    else:
        sys.stdout.write(dumps(rec))
    return 0


def cmd_evaluate(a) -> int:
    from .records import read_record, recompute
    rec = read_record(a.record)
    mu = rec["task"]["mu"] if a.mu is None else a.mu
    if mu > rec["task"]["mu"] + 1e-12:
        print(f"note: evaluating at μ = {mu:g} above the design friction "
              f"{rec['task']['mu']:g}", file=sys.stderr)
    r = recompute(rec, mu)
    out = {"record": str(a.record), "mu": mu, "vm_worst": r["vm_worst"],
           "min_margin": r["min_margin"],
           "force_guided": bool(r["min_margin"] is not None
                                and r["min_margin"] >= rec["task"]["margin_min"])}
    if a.json:
        print(json.dumps(out))
    else:
        print(f"μ = {mu:g}: vm_worst = {r['vm_worst']:.6f}, min_margin = {r['min_margin']:.6f}"
              f" ({'force-guided' if out['force_guided'] else 'NOT force-guided'})")
    return 0


def cmd_states(argv) -> int:
    from .contact import states_main
    return states_main(argv)


def main(argv=None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv and argv[0] == "states":
        return cmd_states(argv[1:])
    p = argparse.ArgumentParser(prog="python -m admlib",
                                description="Admittance selection for force-guided assembly.")
    sub = p.add_subparsers(dest="cmd", required=True)
    sub.add_parser("states", help="contact states of a task (see `states --help`)")

    o = sub.add_parser("optimize", help="select an admittance and write its run record")
    o.add_argument("--shape", choices=("rect", "tri", "stake"), required=True)
    o.add_argument("--ar", type=float, required=True, help="aspect ratio L/W")
    o.add_argument("--mu", type=float, default=0.3, help="design friction μ")
    o.add_argument("--objective", choices=("velocity", "friction"), default="velocity")
    o.add_argument("--no-two-point", action="store_true", help="omit two-point constraints")
    o.add_argument("--seed", type=int, default=1)
    o.add_argument("--generations", type=int, default=None, help=argparse.SUPPRESS)
    o.add_argument("--out", default=None, help="write the record here (default: stdout)")
    o.set_defaults(fn=cmd_optimize)

    e = sub.add_parser("evaluate", help="re-evaluate a record's admittance at another μ")
    e.add_argument("record")
    e.add_argument("--mu", type=float, default=None)
    e.add_argument("--json", action="store_true")
    e.set_defaults(fn=cmd_evaluate)

    from .figures import add_commands as add_fig
    from .sweep import add_commands
    add_commands(sub)
    add_fig(sub)
    from .simulate import add_commands as add_sim; add_sim(sub)

    a = p.parse_args(argv)
    from .geometry import TaskError
    from .records import RecordError
    try:
        return a.fn(a)
    except (TaskError, RecordError, ValueError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
