"""Command line: ``python -m admlib {task,states,optimize,evaluate,simulate,rollouts,sweep,runs,
figures,book}``.

Every subcommand is registered the same way: a module's ``add_commands(sub)`` adds its
parsers to the argparse subparsers object and sets ``fn``, the function that runs it
(this module's own commands are added by :func:`add_commands` below).  A command
returns its exit status; a bad task, task file or record (``TaskError``, ``RecordError``,
``ValueError``) is one line on stderr and exit status 2, with nothing written.

A task is either a thesis shape (``--shape rect --ar 6``) or a task file (``--task
FILE``, written by ``python -m admlib task`` or by hand; admlib/schema/task.schema.json,
docs/run-record.md).

>>> main(["states", "--shape", "rect", "--ar", "6", "--no-two-point"])  # doctest: +ELLIPSIS
state ...
V4-E2 ...
0
"""
from __future__ import annotations

import argparse
import json
import math
import sys

__all__ = ["main", "add_task_arguments", "task_from_args"]

def _progress_bar(total, desc):
    """A tqdm bar on stderr when stderr is a terminal, else None."""
    if not sys.stderr.isatty():
        return None
    from tqdm import tqdm
    return tqdm(total=total, desc=desc, file=sys.stderr, unit="gen", leave=False)


def add_task_arguments(p, mu_help: str = "design friction μ"):
    """``--task FILE`` or ``--shape/--ar``, and ``--mu`` (default 0.3, or the file's μ)."""
    from .geometry import SHAPES
    g = p.add_argument_group("task", "a thesis shape (--shape, --ar) or a task file (--task)")
    g.add_argument("--task", metavar="FILE", default=None,
                   help="a task file (python -m admlib task; admlib/schema/task.schema.json)")
    g.add_argument("--shape", choices=SHAPES, default=None)
    g.add_argument("--ar", type=float, default=None, help="aspect ratio L/W")
    g.add_argument("--mu", type=float, default=None,
                   help=f"{mu_help} (default 0.3, or the task file's)")
    g.add_argument("--invariant-bounds", action="store_true", default=None,
                   help="require the motion to keep the bounds invariant "
                        "(docs/theory.md §16; default: the task file's setting, else off)")


def task_from_args(a):
    """The task the arguments of :func:`add_task_arguments` name (TaskError if they
    name none, or both)."""
    from .geometry import TaskError, make_task
    from .records import read_task
    if a.task is not None:
        if a.shape is not None or a.ar is not None:
            raise TaskError("give either --task FILE or --shape and --ar, not both")
        task = read_task(a.task)
        task = task if a.mu is None else task.with_mu(a.mu)
    else:
        if a.shape is None or a.ar is None:
            raise TaskError("a task needs --shape and --ar, or --task FILE")
        task = make_task(a.shape, a.ar, 0.3 if a.mu is None else a.mu)
    if getattr(a, "invariant_bounds", None):
        task = task.with_invariant_bounds()
    return task


def _label(task) -> str:
    return f"{task.shape} AR {task.aspect_ratio:g} μ {task.mu:g}"


def cmd_task(a) -> int:
    from .records import check_task
    task = task_from_args(a)
    doc = check_task(task.to_json())
    sys.stdout.write(json.dumps(doc, indent=1, allow_nan=False) + "\n")
    return 0


def cmd_states(a) -> int:
    from .contact import analyse
    task = task_from_args(a)
    an = analyse(task, not a.no_two_point)
    if a.json:
        print(json.dumps(an.to_json(), indent=1))
        return 0
    nc = {s: 0 for s in an.ids}
    nv = dict(nc)
    for s in an.constraint.ids:
        nc[s] += 1
    for s in an.velocity.ids:
        nv[s] += 1
    print(f"{'state':<14}{'kind':<10}{'delta':<38}{'theta (deg)':<22}{'n_con':>6}{'n_vel':>6}")
    for s in an.states:
        d = " ".join(f"[{lo:.4f},{hi:.4f}]" for lo, hi in s.delta)
        t = f"[{math.degrees(s.theta[0]):.4f},{math.degrees(s.theta[1]):.4f}]"
        print(f"{s.id:<14}{s.kind:<10}{d:<38}{t:<22}{nc[s.id]:>6}{nv[s.id]:>6}")
    print(f"{len(an.states)} states, {len(an.constraint)} constraint and "
          f"{len(an.velocity)} velocity extremals")
    return 0


def cmd_optimize(a) -> int:
    from .records import dumps, write_record
    from .run import GASettings, optimize
    task = task_from_args(a)
    settings = GASettings(generations=a.generations) if a.generations else GASettings()
    bar = _progress_bar(None, f"{_label(task)} {a.objective}")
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


def _finite_or_none(v):
    return float(v) if v is not None and math.isfinite(v) else None


def cmd_evaluate(a) -> int:
    """A record's admittance on its own task at another μ, or on a task file's task."""
    from .records import read_record, read_task, recompute
    rec = read_record(a.record)
    if a.task is not None:
        task = read_task(a.task)
        rec = {**rec, "task": task.to_json()}
    design = rec["task"]["mu"]
    mu = design if a.mu is None else a.mu
    if mu > design + 1e-12:
        print(f"note: evaluating at μ = {mu:g} above the design friction {design:g}",
              file=sys.stderr)
    r = recompute(rec, mu)
    m = r["min_margin"]
    out = {"record": str(a.record), "task": a.task, "mu": mu,
           "vm_worst": _finite_or_none(r["vm_worst"]), "min_margin": _finite_or_none(m),
           "min_margin_kind": ("finite" if m is not None and math.isfinite(m)
                               else "invalid" if m is not None and m < 0 else "none"),
           "force_guided": bool(m is not None and m >= rec["task"]["margin_min"])}
    if a.json:
        print(json.dumps(out, allow_nan=False))
        return 0
    vm = "—" if out["vm_worst"] is None else f"{out['vm_worst']:.6f}"
    mm = {"finite": f"{m:.6f}" if out["min_margin"] is not None else "",
          "invalid": "−∞ (a motion without a valid contact mode)",
          "none": "— (no constraint configuration)"}[out["min_margin_kind"]]
    print(f"μ = {mu:g}: vm_worst = {vm}, min_margin = {mm}"
          f" ({'force-guided' if out['force_guided'] else 'NOT force-guided'})")
    return 0


def add_commands(sub):
    """Register task, states, optimize and evaluate."""
    t = sub.add_parser("task", help="write a task file (JSON) of a thesis shape to stdout")
    add_task_arguments(t)
    t.set_defaults(fn=cmd_task)

    s = sub.add_parser("states", help="contact states, (δ, θ) boxes and extremals of a task")
    add_task_arguments(s)
    s.add_argument("--no-two-point", action="store_true", help="skip two-point states")
    s.add_argument("--json", action="store_true", help="print a JSON list")
    s.set_defaults(fn=cmd_states)

    o = sub.add_parser("optimize", help="select an admittance and write its run record")
    add_task_arguments(o)
    o.add_argument("--objective", choices=("velocity", "friction"), default="velocity")
    o.add_argument("--no-two-point", action="store_true", help="omit two-point constraints")
    o.add_argument("--seed", type=int, default=1)
    o.add_argument("--generations", type=int, default=None, help=argparse.SUPPRESS)
    o.add_argument("--out", default=None, help="write the record here (default: stdout)")
    o.set_defaults(fn=cmd_optimize)

    e = sub.add_parser("evaluate", help="re-evaluate a record's admittance at another μ "
                                        "or on another task")
    e.add_argument("record")
    e.add_argument("--task", metavar="FILE", default=None,
                   help="evaluate on this task file's task instead of the record's")
    e.add_argument("--mu", type=float, default=None, help="default: the task's design μ")
    e.add_argument("--json", action="store_true", help="print one strict JSON object")
    e.set_defaults(fn=cmd_evaluate)


def parser() -> argparse.ArgumentParser:
    from . import book, figures, simulate, sweep
    p = argparse.ArgumentParser(prog="python -m admlib",
                                description="Admittance selection for force-guided assembly.")
    sub = p.add_subparsers(dest="cmd", required=True)
    for register in (add_commands, simulate.add_commands, sweep.add_commands,
                     figures.add_commands, book.add_commands):
        register(sub)
    return p


def main(argv=None) -> int:
    a = parser().parse_args(sys.argv[1:] if argv is None else list(argv))
    from .geometry import TaskError
    from .records import RecordError
    try:
        return a.fn(a)
    except (TaskError, RecordError, ValueError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
