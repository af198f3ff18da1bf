"""Command line: ``python -m admlib {task,states,optimize,evaluate,design,simulate,rollouts,
sweep,runs,figures,book}``.

Every subcommand is registered the same way: a module's ``add_commands(sub)`` adds its
parsers to the argparse subparsers object and sets ``fn``, the function that runs it
(this module's own commands are added by :func:`add_commands` below).  Only the module
of the command given is imported (:data:`COMMANDS`), so ``--help`` and the light
commands do not load matplotlib, the figures or the book.  A command returns its exit
status.  A bad input — one of the project's own errors (:mod:`admlib.errors`: a bad
task, task file, record, start or admittance) — is one line on stderr and exit status 2,
with nothing written; any other exception is a bug and shows its traceback.  Ctrl-C is
one line and exit status 130; files are written atomically, so none is left half-written.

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

from .task_args import add_task_arguments, task_from_args

__all__ = ["main", "parser", "add_task_arguments", "task_from_args", "COMMANDS"]

# command: (the module whose add_commands registers it, the one-line help of --help)
COMMANDS = {
    "task": ("admlib.cli", "write a task file (JSON) of a thesis shape to stdout"),
    "states": ("admlib.cli", "contact states, (δ, θ) boxes and extremals of a task"),
    "optimize": ("admlib.cli", "select an admittance and write its run record"),
    "evaluate": ("admlib.cli", "re-evaluate a record's admittance at another μ or on "
                               "another task"),
    "design": ("admlib.cli", "what to build: A in physical units, its compliance centre, "
                             "three line dampers, a rollout check"),
    "simulate": ("admlib.simulate.cli", "insertion rollouts of one task under one admittance"),
    "rollouts": ("admlib.simulate.montecarlo", "refresh the Monte Carlo insertions "
                                               "(data/rollouts)"),
    "insertion-runs": ("admlib.insertion_run", "the insertion design of the 18 rollout tasks "
                                               "(data/runs/<shape>/insertion)"),
    "sweep": ("admlib.sweep_cli", "run a sweep over shapes × AR × μ × objective"),
    "runs": ("admlib.sweep_cli", "refresh the thesis's full data set (1,800 runs)"),
    "figures": ("admlib.figures.driver", "regenerate the thesis figures from the cached runs"),
    "book": ("admlib.book", "execute the chapters and render them as HTML (make book)"),
}


def _progress_bar(total, desc):
    """A tqdm bar on stderr when stderr is a terminal, else None."""
    if not sys.stderr.isatty():
        return None
    from tqdm import tqdm
    return tqdm(total=total, desc=desc, file=sys.stderr, unit="gen", leave=False)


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


def cmd_optimize_insertion(a, task) -> int:
    """``optimize --objective insertion``: the path-closed design of
    :mod:`admlib.insertion_run`, its record to ``--out`` (written whole, or not at all)
    and/or stdout, and a summary on stderr."""
    from .insertion_run import (check_insertion_record, design_insertion, frames_arg, ladder_arg,
                                summary)
    from .records import dumps, write_text_atomic
    rec = design_insertion(task, frames=frames_arg(a.frames), force_max=a.force_max,
                           train_starts=a.train_starts, rounds=a.rounds,
                           validate_n=a.validate, mujoco=a.mujoco, seed=a.seed,
                           minimise=a.minimise, rcc_ladder=ladder_arg(a.rcc_ladder),
                           log=lambda m: print(m, file=sys.stderr, flush=True))
    check_insertion_record(rec)
    text = dumps(rec)
    if a.out:
        write_text_atomic(text, a.out)
        print(f"wrote {a.out}", file=sys.stderr)
    if a.json:
        sys.stdout.write(text)
    else:
        print(summary(rec))
    return 0


def cmd_optimize(a) -> int:
    from .records import dumps, write_record
    from .run import GASettings, optimize
    task = task_from_args(a)
    if a.out:
        check_out(a.out)
    if a.objective == "insertion":
        return cmd_optimize_insertion(a, task)
    if a.plot:
        check_out(a.plot, "--plot")
    settings = GASettings(generations=a.generations) if a.generations else GASettings()
    bar = _progress_bar(None, f"{_label(task)} {a.objective}")
    try:
        rec = optimize(task, a.objective, two_point=not a.no_two_point, seed=a.seed,
                       settings=settings, progress=(None if bar is None else bar.update))
    finally:
        if bar is not None:     # a tqdm bar without a total has no truth value
            bar.close()
    if a.out:
        write_record(rec, a.out)
        print(f"wrote {a.out}", file=sys.stderr)
    if a.json:
        sys.stdout.write(dumps(rec))
    else:
        from .run import summary
        _print_design(a, rec)
        print("what the record has shown:")
        print(summary(rec))
    return 0


def _print_design(a, rec, task=None) -> None:
    """The :mod:`admlib.design` summary of a record (and its --plot), for optimize,
    evaluate and design."""
    from .design import design, plot_design, report
    d = design(rec, task=task, width_mm=a.width_mm, speed_mm_s=a.speed_mm_s,
               force_n=a.force_n, radius=a.envelope_w, rollouts=a.rollouts, seed=a.seed)
    print("\n".join(report(d)))
    if a.plot:
        _save_plot(a.plot, lambda path: plot_design(rec, d, path))


def _save_plot(path, draw) -> None:
    """Draw to a temporary file beside ``path``, then rename: never a half-written PNG."""
    import os
    import tempfile
    from pathlib import Path
    fd, tmp = tempfile.mkstemp(prefix=".tmp-", suffix=".png", dir=Path(path).parent)
    os.close(fd)
    try:
        draw(tmp)
        os.chmod(tmp, 0o644)
        os.replace(tmp, path)
    except BaseException:
        os.unlink(tmp)
        raise


def add_design_arguments(p, rollouts: int) -> None:
    """Options of the design summary (admlib/design.py): units, envelope, rollouts, plot."""
    from . import design as D
    g = p.add_argument_group("design", "what to build (admlib/design.py)")
    g.add_argument("--width-mm", type=float, default=D.WIDTH_MM,
                   help=f"peg width W in mm (default {D.WIDTH_MM:g})")
    g.add_argument("--speed-mm-s", type=float, default=D.SPEED_MM_S,
                   help=f"approach speed v0 in mm/s (default {D.SPEED_MM_S:g})")
    g.add_argument("--force-n", type=float, default=D.FORCE_N,
                   help=f"force scale F0 in N: a lateral force F0 at the top-centre moves it "
                        f"at a11·v0 (default {D.FORCE_N:g})")
    g.add_argument("--envelope-w", type=float, default=D.ENVELOPE_W,
                   help="wrist envelope: radius in W of a circle on the peg's top-centre that "
                        f"the dampers' lines must cross (default {D.ENVELOPE_W:g})")
    g.add_argument("--rollouts", type=int, default=rollouts,
                   help=f"random starts of the rollout check against the identity and an RCC "
                        f"(default {rollouts}; 0: none)")
    g.add_argument("--plot", metavar="PNG", default=None,
                   help="draw the peg, the envelope and the dampers to this PNG")


def cmd_design(a) -> int:
    """What to build from a run record (admlib/design.py)."""
    from .records import read_record
    rec = read_record(a.record)
    if a.plot:
        check_out(a.plot, "--plot")
    if a.json:
        from .design import design
        d = design(rec, width_mm=a.width_mm, speed_mm_s=a.speed_mm_s, force_n=a.force_n,
                   radius=a.envelope_w, rollouts=a.rollouts, seed=a.seed)
        print(json.dumps(d, allow_nan=False))
        if a.plot:
            from .design import plot_design
            _save_plot(a.plot, lambda path: plot_design(rec, d, path))
        return 0
    _print_design(a, rec)
    return 0


def check_out(path, option: str = "--out") -> None:
    """An output file's folder must exist: a mistyped ``--out`` is an error before any
    work is done, never a tree of new folders."""
    from pathlib import Path
    from .errors import AdmlibError
    parent = Path(path).parent
    if not parent.is_dir():
        raise AdmlibError(f"{option} {path}: folder {parent} does not exist")
    if Path(path).is_dir():
        raise AdmlibError(f"{option} {path} is a folder, not a file")


def _finite_or_none(v):
    return float(v) if v is not None and math.isfinite(v) else None


def cmd_evaluate(a) -> int:
    """A record's admittance on its own task at another μ, or on a task file's task: the
    record's own extremals when the file's task is the record's (but for μ), else the
    file's task's own states and extremals, analysed afresh."""
    import numpy as np
    from .records import evaluate_on_task, read_record, read_task, recompute, same_geometry
    from .run import certified_mu, certified_note
    rec = read_record(a.record)
    task_json, own = rec["task"], True
    if a.task is not None:
        task = read_task(a.task)
        task_json, own = task.to_json(), same_geometry(task.to_json(), rec["task"])
        if own:
            rec = {**rec, "task": task_json}
    design = task_json["mu"]
    mu = design if a.mu is None else a.mu
    if mu > design + 1e-12:
        print(f"note: evaluating at μ = {mu:g} above the design friction {design:g}",
              file=sys.stderr)
    if own:
        r = recompute(rec, mu)
    else:
        r = evaluate_on_task(np.array(rec["result"]["admittance"], float), task, mu,
                             two_point=rec["options"].get("two_point", True))
        print(f"note: {a.task} is another task than the record's: analysed its own "
              f"{len(r['extremals'])} extremal configurations", file=sys.stderr)
    m = r["min_margin"]
    out = {"record": str(a.record), "task": a.task, "mu": mu,
           "extremals": "record" if own else "task",
           "vm_worst": _finite_or_none(r["vm_worst"]), "min_margin": _finite_or_none(m),
           "min_margin_kind": ("finite" if m is not None and math.isfinite(m)
                               else "invalid" if m is not None and m < 0 else "none"),
           "force_guided": bool(m is not None and m >= task_json["margin_min"]),
           "certified": bool(own and mu <= certified_mu(rec) + 1e-12)}
    if a.plot:
        check_out(a.plot, "--plot")
    if a.json:
        print(json.dumps(out, allow_nan=False))
        return 0
    vm = "—" if out["vm_worst"] is None else f"{out['vm_worst']:.6f}"
    mm = {"finite": f"{m:.6f}" if out["min_margin"] is not None else "",
          "invalid": "−∞ (a motion without a valid contact mode)",
          "none": "— (no constraint configuration)"}[out["min_margin_kind"]]
    note = (certified_note(rec, mu) if own
            else "not certified: the record's certificate is for its own task")
    print(f"μ = {mu:g}: vm_worst = {vm}, min_margin = {mm}"
          f" ({'force-guided' if out['force_guided'] else 'NOT force-guided'}; {note})")
    if not a.brief:
        _print_design(a, rec, None if own else task)
    return 0


def add_commands(sub):
    """Register task, states, optimize, evaluate and design."""
    from .insertion_run import RCC_LADDER_DEFAULT
    t = sub.add_parser("task", help=COMMANDS["task"][1])
    add_task_arguments(t)
    t.set_defaults(fn=cmd_task)

    s = sub.add_parser("states", help=COMMANDS["states"][1])
    add_task_arguments(s)
    s.add_argument("--no-two-point", action="store_true", help="skip two-point states")
    s.add_argument("--json", action="store_true", help="print a JSON list")
    s.set_defaults(fn=cmd_states)

    o = sub.add_parser("optimize", help=COMMANDS["optimize"][1])
    add_task_arguments(o)
    o.add_argument("--objective", choices=("velocity", "friction", "insertion"), default="velocity",
                   help="velocity: the thesis's minimax; friction: Wiemer's; insertion: an A "
                        "closed over its own paths and validated on fresh starts "
                        "(docs/theory.md §17.9)")
    ins = o.add_argument_group("insertion objective")
    ins.add_argument("--frames", choices=("tool", "world", "both"), default="both",
                     help="approach frames the design must hold in (default both)")
    ins.add_argument("--force-max", type=float, default=None,
                     help="bound on every contact force φ (units of t = t0 + A·W·φ, a11 = 1)")
    ins.add_argument("--train-starts", type=int, default=200, help="training starts per frame")
    ins.add_argument("--rounds", type=int, default=4, help="closure rounds")
    ins.add_argument("--validate", type=int, default=3000,
                     help="fresh validation starts per frame (0: none)")
    ins.add_argument("--mujoco", type=int, default=0,
                     help="of those, how many to roll out in MuJoCo too (default 0)")
    ins.add_argument("--minimise", choices=("time", "vm"), default="time",
                     help="what picks among the closed candidates: the median time from the "
                          "first contact over the training paths (time) or the worst Vm (vm)")
    ins.add_argument("--rcc-ladder", default=",".join(f"{x:g}" for x in RCC_LADDER_DEFAULT),
                     help="RCC ratios K_θ/(K_x·W²) climbed when no candidate assembles every "
                          "training start (comma-separated, or none; docs/theory.md §17.9)")
    o.add_argument("--no-two-point", action="store_true", help="omit two-point constraints")
    o.add_argument("--seed", type=int, default=1)
    o.add_argument("--generations", type=int, default=None, help=argparse.SUPPRESS)
    o.add_argument("--out", default=None, help="write the record here (its folder must exist)")
    o.add_argument("--json", action="store_true",
                   help="print the record (JSON) instead of the design summary")
    add_design_arguments(o, rollouts=0)
    o.set_defaults(fn=cmd_optimize)

    e = sub.add_parser("evaluate", help=COMMANDS["evaluate"][1])
    e.add_argument("record")
    e.add_argument("--task", metavar="FILE", default=None,
                   help="evaluate on this task file's task instead of the record's")
    e.add_argument("--mu", type=float, default=None, help="default: the task's design μ")
    e.add_argument("--json", action="store_true", help="print one strict JSON object")
    e.add_argument("--brief", action="store_true", help="print the verdict line only")
    e.add_argument("--seed", type=int, default=1, help="seed of the rollout check's starts")
    add_design_arguments(e, rollouts=0)
    e.set_defaults(fn=cmd_evaluate)

    d = sub.add_parser("design", help=COMMANDS["design"][1],
                       description="What to build from a run record: A rounded, its "
                       "compliance centre and principal compliances in task and physical "
                       "units, three line dampers realising A⁻¹ inside a wrist envelope, a "
                       "rollout check against the identity and an RCC, and for an infeasible "
                       "record its binding configurations (admlib/design.py).")
    d.add_argument("record")
    d.add_argument("--seed", type=int, default=1, help="seed of the rollout check's starts")
    d.add_argument("--json", action="store_true", help="print one strict JSON object")
    add_design_arguments(d, rollouts=24)
    d.set_defaults(fn=cmd_design)


def _command(argv) -> str | None:
    """The subcommand named in ``argv`` (its first word that is not an option)."""
    return next((x for x in argv if not x.startswith("-")), None)


def parser(argv=()) -> argparse.ArgumentParser:
    """The argument parser; only the module registering the command named in ``argv``
    is imported, every other command is listed by its :data:`COMMANDS` help alone."""
    import importlib
    p = argparse.ArgumentParser(prog="python -m admlib",
                                description="Admittance selection for force-guided assembly.")
    sub = p.add_subparsers(dest="cmd", required=True, metavar="COMMAND")
    cmd = _command(argv)
    if cmd in COMMANDS:
        importlib.import_module(COMMANDS[cmd][0]).add_commands(sub)
    for name, (_, text) in COMMANDS.items():
        if name not in sub.choices:
            sub.add_parser(name, help=text)
    return p


def main(argv=None) -> int:
    from .errors import is_user_error
    argv = sys.argv[1:] if argv is None else [str(x) for x in argv]
    try:
        a = parser(argv).parse_args(argv)
        return a.fn(a)
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130
    except Exception as exc:
        if not is_user_error(exc):
            raise
        print(f"error: {exc}", file=sys.stderr)
        return 2
