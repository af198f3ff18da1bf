"""The ``insertion`` objective: ``python -m admlib optimize --objective insertion``
(docs/theory.md §17.9).

One call designs A for the insertion and says what was shown:

1. the path-closed selection of :func:`admlib.selection.closure.close_over_paths` in the
   approach frames asked for (both by default), with the force bound ``force_max`` if
   given, seeded with the admittances known for the task (:data:`SEED_KINDS`: the
   identity, the realistic RCC, the velocity- and friction-selected records, and the
   tuned RCC of the committed rollout set when the task is one of its 18);
2. the chosen A validated on fresh starts in the quasi-static simulator (full Coulomb
   friction, the pessimistic branch), with the exact 95 % upper bound on the failure
   rate, and, with ``mujoco`` > 0, on the first of those starts in MuJoCo;
3. one JSON document (:data:`SCHEMA`, ``admlib/schema/insertion-record.schema.json``):
   the status, the chosen A (scaled to a11 = 1), what was minimised, every candidate
   judged on its own paths, the rounds, the binding configurations when no candidate
   closed, the validation and the time of each phase.

Status, over every candidate (the loop's rounds and the seeds): ``closed`` (one is
certified on the unassembled extremals and the grid, fails no training path, and no
configuration its own paths visit violates a margin; the chosen A is the closed one of
least median training time from the first contact, ``minimise="time"``, the default, or
of least worst Vm, ``"vm"``: :data:`MINIMISED`), ``open`` (none closed, one certified) or ``infeasible`` (none
certified); with none closed the chosen A is the candidate with the fewest training
failures.  ``loop_status`` is the loop's own last round's (§17.8).  The validation is
reported beside it, never folded into it:
``validation.passed`` is whether every frame's failure bound is below 0.1 %.

Units: lengths in peg widths W, time in W of nominal travel, the contact force φ in the
units of t = t0 + A·W·φ with A scaled to a11 = 1 (``admlib.design`` converts to newtons
for a given wrist, docs/theory.md §17.5).
"""
from __future__ import annotations

import time

import numpy as np

from .geometry import Task
from .paths import DATA_DIR
from .records import check_insertion_record

__all__ = ["SCHEMA", "SEED_KINDS", "MINIMISED", "design_insertion", "seed_admittances",
           "check_insertion_record", "summary", "record_path", "frames_arg", "add_commands"]

SCHEMA = "admlib.insertion/1"
SEED_KINDS = ("identity", "rcc", "velocity", "friction", "rcc-tuned")
MINIMISED = {
    "vm": ("the largest, over the approach frames, of the worst velocity metric Vm on the "
           "thesis's velocity extremals at μ' = μ under the full Coulomb motion "
           "(docs/theory.md §17.7), among the candidates closed over their own paths"),
    "time": ("the median time from the first contact over the assembled training paths (the "
             "larger of the approach frames'; ties within 0.01 W broken by the worst Vm), "
             "among the candidates closed over their own paths: the loop's rounds, whose "
             "searches minimise the worst Vm, and the seeds (docs/theory.md §17.9)")}
NORMALISATION = ("a11 = 1: A is scaled so; the motion of t = t0 + A·W·φ does not depend on "
                 "the scale, and φ scales as 1/a11")


def _tuned_rcc(task: Task, data_dir) -> dict:
    """The tuned RCCs of the committed rollout set, {frame: A} (each frame's file tunes
    its own), when ``task`` is one of its tasks; else empty."""
    from .geometry import make_task
    from .simulate.montecarlo import RolloutSpec, read_doc, rollout_path
    try:
        ref = make_task(task.shape, task.aspect_ratio, task.mu)
    except Exception:                   # a user's own part: no rollout set
        return {}
    if ref.to_json() != task.to_json():
        return {}
    out = {}
    for f in ("tool", "world"):
        p = rollout_path(RolloutSpec(task.shape, task.aspect_ratio, task.mu, "rcc-tuned", frame=f),
                         data_dir)
        if p.exists():
            out[f] = np.array(read_doc(p)["admittance"]["matrix"], float)
    return out


def seed_admittances(task: Task, data_dir=DATA_DIR, kinds=SEED_KINDS) -> tuple[list, list, list]:
    """(names, matrices, notes): the ``kinds`` (of :data:`SEED_KINDS`) this task has
    (``rcc-tuned`` once per approach frame it was tuned in); a note for each it lacks."""
    from .simulate.admittances import MissingRecord, admittance
    names, mats, notes = [], [], []
    for k in kinds:
        if k == "rcc-tuned":
            tuned = _tuned_rcc(task, data_dir)
            if not tuned:
                notes.append("rcc-tuned: no committed rollout file for this task")
            for f, A in tuned.items():
                names.append(f"rcc-tuned ({f})")
                mats.append(A)
            continue
        try:
            A = admittance(task, k, data_dir=data_dir)
        except MissingRecord as e:
            notes.append(f"{k}: {e}")
            continue
        names.append(k)
        mats.append(np.asarray(A, float))
    return names, mats, notes


RCC_LADDER_DEFAULT = (300.0, 1000.0, 3000.0)   # = admlib.selection.closure.RCC_LADDER (a test checks)


def ladder_arg(value) -> tuple:
    """The ratios of a ``--rcc-ladder R1,R2,...|none`` option, or of a sequence of
    numbers (empty: no ladder); bad values are an :class:`admlib.errors.AdmlibError`
    naming them."""
    from .errors import AdmlibError
    text = isinstance(value, str)
    if text and value.strip().lower() == "none":
        return ()
    try:
        out = tuple(float(x) for x in (value.split(",") if text else value))
    except (TypeError, ValueError):
        out = None
    if out == ():                                   # an empty sequence (text never is)
        return ()
    if out is None or any(not (np.isfinite(x) and x > 0) for x in out):
        raise AdmlibError(f"--rcc-ladder must be 'none' or positive ratios separated by "
                          f"commas, got {value!r}")
    if any(b <= a for a, b in zip(out, out[1:])):
        raise AdmlibError(f"--rcc-ladder ratios must increase (the ladder climbs), got {value!r}")
    return out


def frames_arg(value: str) -> tuple:
    """The frames of a ``--frames tool|world|both`` option."""
    return ("tool", "world") if value == "both" else (value,)


def _scaled(A) -> list:
    A = np.asarray(A, float)
    return (A / A[0, 0]).tolist()


def _mujoco_check(task, A, frames, n, seed):
    from .selection.closure import validation_starts
    from .simulate.mjengine import simulate_mujoco
    starts = validation_starts(task, n, seed)
    out = {}
    for f in frames:
        r = simulate_mujoco(task, A, starts, nominal_frame=f)
        out[f] = {"n": n, "assembled": int(np.sum(r.outcome == 0)), "counts": r.counts(),
                  "phi_max": float(np.max(r.phi_max)) if n else 0.0}
    return out


def _checks(task, A, frames, force_max, validate_n, mujoco, seed, timings, log):
    """The chosen A on fresh starts: the quasi-static validation (its record entry, or
    None) and the MuJoCo check; their times into ``timings``."""
    from .selection.closure import validate
    t = time.perf_counter()
    val = None
    if validate_n:
        v = validate(task, A, frames=frames, n=validate_n, seed=seed)
        val = {"n": v.n, "seed": v.seed, "stream": "validation", "by_frame": v.by_frame,
               "passed": v.passed(),
               "force_within_bound": (None if force_max is None else all(
                   b["phi_max"] <= force_max for b in v.by_frame.values()))}
        log("validation: " + ", ".join(f"{f} {b['assembled']}/{v.n} (failure ≤ "
                                       f"{b['failure_upper_95']:.2%} at 95 %)" for f, b in v.by_frame.items()))
    timings["validate"] = round(time.perf_counter() - t, 3)
    t = time.perf_counter()
    mj = _mujoco_check(task, A, frames, mujoco, seed) if mujoco else None
    timings["mujoco"] = round(time.perf_counter() - t, 3)
    return val, mj


def design_insertion(task: Task, *, frames=("tool", "world"), force_max: float | None = None,
                     train_starts: int = 200, rounds: int = 4, validate_n: int = 3000,
                     mujoco: int = 0, seed: int = 1, select_kw: dict | None = None,
                     seed_kinds=SEED_KINDS, minimise: str = "time", rcc_ladder=None,
                     data_dir=DATA_DIR, log=lambda m: None) -> dict:
    """The insertion design of the module doc, as its record (a dict).  ``seed_kinds``:
    the known admittances that seed the search and are judged beside its rounds;
    ``minimise``: what picks among the closed candidates (:data:`MINIMISED`);
    ``rcc_ladder``: the RCC ladder's ratios (default
    :data:`admlib.selection.closure.RCC_LADDER`; empty: none), climbed only when no
    candidate is closed and every one fails a training path."""
    from . import __version__
    from .errors import AdmlibError
    from .selection.closure import RCC_LADDER, SCREEN, close_over_paths, failure_upper_bound
    from .simulate.core import SIM_VERSION
    from .uniqueness import FRAMES
    frames = tuple(frames)
    if not frames or any(f not in FRAMES for f in frames) or len(set(frames)) != len(frames):
        raise AdmlibError(f"frames must be distinct values of {', '.join(FRAMES)}, got {list(frames)}")
    if force_max is not None and not (np.isfinite(force_max) and force_max > 0):
        raise AdmlibError(f"--force-max must be a positive number, got {force_max}")
    for name, v, lo in (("--train-starts", train_starts, 1), ("--rounds", rounds, 0),
                        ("--validate", validate_n, 0), ("--mujoco", mujoco, 0)):
        if int(v) != v or v < lo:
            raise AdmlibError(f"{name} must be an integer ≥ {lo}, got {v}")
    if minimise not in MINIMISED:
        raise AdmlibError(f"--minimise must be one of {', '.join(MINIMISED)}, got {minimise!r}")
    ladder = RCC_LADDER if rcc_ladder is None else ladder_arg(rcc_ladder)
    wall = time.perf_counter()
    bad = [k for k in seed_kinds if k not in SEED_KINDS]
    if bad:
        raise AdmlibError(f"seed kinds must be of {', '.join(SEED_KINDS)}, got {bad}")
    names, seeds, notes = seed_admittances(task, data_dir, seed_kinds)
    log(f"seeds: {', '.join(names) or 'none'}")
    c = close_over_paths(task, frames=frames, phi_max=force_max, train_starts=train_starts,
                         seed=seed, rounds=rounds, extra_seeds=np.array(seeds) if seeds else None,
                         select_kw=select_kw, minimise=minimise, ladder=ladder, log=log)
    label = {f"seed {i}": n for i, n in enumerate(names)}
    cands = [{**x, "source": label.get(x["source"], x["source"]),
              "admittance": _scaled(x["admittance"]),
              "tfc_median": x["tfc_median"] if np.isfinite(x["tfc_median"]) else None}
             for x in c.candidates]
    chosen = next(x for x in cands if x["source"] == label.get(c.chosen, c.chosen))
    timings = {k: round(v, 3) for k, v in c.timings.items()}
    A = np.array(chosen["admittance"])            # a11 = 1: φ in the record's units
    val, mj = _checks(task, A, frames, force_max, validate_n, mujoco, seed, timings, log)
    timings["total"] = round(time.perf_counter() - wall, 3)
    status = ("closed" if any(x["closed"] for x in cands) else
              "open" if any(x["certified"] for x in cands) else "infeasible")
    rec = {
        "schema": SCHEMA,
        "objective": "insertion",
        "task": task.to_json(),
        "frames": list(frames),
        "force_max": force_max,
        "minimised": MINIMISED[minimise],
        "normalisation": NORMALISATION,
        "status": status,
        "loop_status": c.status,
        "result": {"admittance": chosen["admittance"], "chosen": chosen["source"],
                   "vm_worst": chosen["vm_worst"], "tfc_median": chosen["tfc_median"], "certified": chosen["certified"],
                   "closed": chosen["closed"], "failures": chosen["failures"]},
        "candidates": cands,
        "rounds": [{**r, "admittance": _scaled(r["admittance"])} for r in c.rounds],
        "binding": [] if status == "closed" else c.selection.binding,
        "seeds": {"used": names, "missing": notes},
        "validation": val,
        "mujoco": mj,
        "settings": {"train_starts": train_starts, "rounds": rounds, "seed": seed,
                     "validate": validate_n, "mujoco": mujoco, "seed_kinds": list(seed_kinds),
                     "minimise": minimise, "rcc_ladder": list(ladder), "screen": SCREEN,
                     "select": dict(select_kw or {})},
        "provenance": {"admlib": __version__, "simulator_version": SIM_VERSION,
                       "timings_s": timings},
    }
    if val is not None:
        rec["validation"]["failure_upper_95_if_none_fail"] = failure_upper_bound(0, validate_n)
    return rec


def summary(rec: dict) -> str:
    """A few lines for the terminal: status, A, the candidates, the validation."""
    r = rec["result"]
    A = np.array(r["admittance"])
    lines = [f"insertion design: {rec['status']} (frames {', '.join(rec['frames'])}; force bound "
             f"{rec['force_max'] if rec['force_max'] is not None else 'none'})",
             f"  chosen {r['chosen']}: worst Vm {r['vm_worst']:.4f}, training failures "
             f"{r['failures']}",
             "  A (a11 = 1) = " + np.array2string(A, precision=5, separator=", ").replace("\n", "")]
    for x in rec["candidates"]:
        t = x.get("tfc_median")
        lines.append(f"  {x['source']:>10}: closed {str(x['closed']):5} certified "
                     f"{str(x['certified']):5} worst Vm {x['vm_worst']:.4f} median training "
                     f"time {'—' if t is None else f'{t:.2f}'} failures {x['failures']}"
                     + (f" of {x['starts']} starts" if x.get("starts") != rec["settings"]["train_starts"]
                        else ""))
    if rec["validation"]:
        v = rec["validation"]
        for f, b in v["by_frame"].items():
            lines.append(f"  validation {f}: {b['assembled']}/{v['n']} assembled, failure rate ≤ "
                         f"{b['failure_upper_95']:.3%} (95 %), peak φ {b['phi_max']:.3g}")
    if rec["mujoco"]:
        for f, b in rec["mujoco"].items():
            lines.append(f"  MuJoCo {f}: {b['assembled']}/{b['n']} assembled")
    if rec["binding"]:
        lines.append("  binding: " + "; ".join(f"{b['state']} {b['kind']} ({b['frame']})"
                                               for b in rec["binding"][:6]))
    return "\n".join(lines)


# ----------------------------------------------------------------------------
# The set: the insertion design of the 18 rollout tasks (``insertion-runs``)
# ----------------------------------------------------------------------------
SET_SHAPES, SET_AR, SET_MU = ("rect", "tri", "stake"), (2.0, 6.0, 12.0), (0.3, 0.7)


def record_path(task: Task, frames, data_dir=DATA_DIR, force_max: float | None = None):
    """``data/runs/<shape>/insertion/<shape>-arAA.AA-muM.MM-<frames>[-fmax<F>].json``: a
    force bound F (φ, a11 = 1) has its own file, beside the unbounded design."""
    from pathlib import Path
    tag = "both" if len(frames) == 2 else frames[0]
    fm = "" if force_max is None else f"-fmax{force_max:g}"
    return (Path(data_dir) / "runs" / task.shape / "insertion" /
            f"{task.shape}-ar{task.aspect_ratio:05.2f}-mu{task.mu:.2f}-{tag}{fm}.json")


def _current(path, task, settings) -> bool:
    """A record at ``path`` made from the same task, settings, admlib and simulator
    versions (its cache key) that validates."""
    import json
    from . import __version__
    from .simulate.core import SIM_VERSION
    try:
        rec = check_insertion_record(json.loads(path.read_text()))
    except Exception:
        return False
    s = {**rec["settings"], "force_max": rec["force_max"], "frames": rec["frames"]}
    return (rec["task"] == task.to_json() and rec["provenance"]["admlib"] == __version__
            and rec["provenance"]["simulator_version"] == SIM_VERSION
            and all(s.get(k) == v for k, v in settings.items()))


def _one(job):
    task, frames, kw, path = job
    from .records import dumps, write_text_atomic
    rec = check_insertion_record(design_insertion(task, frames=frames, **kw))
    write_text_atomic(dumps(rec), path)
    return str(path), rec["status"], rec["provenance"]["timings_s"]["total"]


def cmd_insertion_runs(a) -> int:
    import sys
    from concurrent.futures import ProcessPoolExecutor, as_completed
    from .errors import AdmlibError
    from .geometry import make_task
    from .sweep import parse_range
    shapes = [s.strip() for s in a.shape.split(",") if s.strip()]
    for sh in shapes:
        if sh not in SET_SHAPES:
            raise AdmlibError(f"--shape must be of {', '.join(SET_SHAPES)}, got {sh!r}")
    ars, mus = parse_range(a.ar), parse_range(a.mu)
    if a.workers < 1:
        raise AdmlibError(f"--workers must be ≥ 1, got {a.workers}")
    frames = frames_arg(a.frames)
    kw = dict(force_max=a.force_max, train_starts=a.train_starts, rounds=a.rounds,
              validate_n=a.validate, mujoco=a.mujoco, seed=a.seed, minimise=a.minimise,
              rcc_ladder=ladder_arg(a.rcc_ladder))
    from .selection.closure import SCREEN
    keyed = {"train_starts": a.train_starts, "rounds": a.rounds, "seed": a.seed, "screen": SCREEN,
             "minimise": a.minimise, "rcc_ladder": list(kw["rcc_ladder"]),
             "validate": a.validate, "mujoco": a.mujoco, "select": {},
             "seed_kinds": list(SEED_KINDS), "force_max": a.force_max, "frames": list(frames)}
    jobs, cached = [], 0
    for sh in shapes:
        for ar in ars:
            for mu in mus:
                task = make_task(sh, ar, mu)
                path = record_path(task, frames, a.data_dir, a.force_max)
                if not a.recompute and _current(path, task, keyed):
                    cached += 1
                    continue
                jobs.append((task, frames, kw, path))
    print(f"insertion-runs: {len(jobs)} to run, {cached} current", file=sys.stderr, flush=True)
    done = 0
    with ProcessPoolExecutor(max_workers=a.workers) as ex:
        futs = [ex.submit(_one, j) for j in jobs]
        try:
            for f in as_completed(futs):
                path, status, wall = f.result()
                done += 1
                print(f"[{done}/{len(jobs)}] {status:10} {wall:7.0f} s  {path}", file=sys.stderr,
                      flush=True)
        except KeyboardInterrupt:
            for f in futs:
                f.cancel()
            raise
    return 0


def add_commands(sub):
    """Register ``insertion-runs`` on an argparse subparsers object (see admlib.cli)."""
    r = sub.add_parser("insertion-runs", help="the insertion design of the 18 rollout tasks "
                       "(data/runs/<shape>/insertion)")
    r.add_argument("--shape", default=",".join(SET_SHAPES))
    r.add_argument("--ar", default=",".join(f"{x:g}" for x in SET_AR))
    r.add_argument("--mu", default=",".join(f"{x:g}" for x in SET_MU))
    r.add_argument("--frames", choices=("tool", "world", "both"), default="both")
    r.add_argument("--force-max", type=float, default=None)
    r.add_argument("--train-starts", type=int, default=300)
    r.add_argument("--rounds", type=int, default=3)
    r.add_argument("--validate", type=int, default=3000)
    r.add_argument("--mujoco", type=int, default=200)
    r.add_argument("--seed", type=int, default=1)
    r.add_argument("--minimise", choices=tuple(MINIMISED), default="time",
                   help="what picks among the closed candidates: the median time from the "
                        "first contact (time) or the worst Vm (vm)")
    r.add_argument("--rcc-ladder", default=",".join(f"{x:g}" for x in RCC_LADDER_DEFAULT),
                   help="RCC ratios K_θ/(K_x·W²) climbed when no candidate assembles every "
                        "training start (comma-separated, or none; docs/theory.md §17.9)")
    r.add_argument("--workers", type=int, default=2, help="local worker processes")
    r.add_argument("--recompute", action="store_true", help="recompute current records too")
    r.add_argument("--data-dir", default=str(DATA_DIR))
    r.set_defaults(fn=cmd_insertion_runs)
