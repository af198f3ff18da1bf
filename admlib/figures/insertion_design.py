"""The insertion-design chapter (notebooks/09-insertion-design.ipynb), as data, tables and
figures computed from the insertion records (``data/runs/<shape>/insertion``,
:mod:`admlib.insertion_run`, docs/theory.md §17.9) and the rollout set
(``data/rollouts``, :mod:`admlib.figures.insertion_data`), in which the ``insertion``
kind is the record's A rolled out from chapter 8's own starts, so every comparison is
paired start by start.

Units: lengths in peg widths W, time in W of nominal travel from the first contact,
the contact force φ in the units of t = t0 + A·W·φ with a11 = 1 (every A of the set is
so scaled).  Every number in the text is computed here; nothing is typed in.

- **Records.** One per task of the set, for both approach frames and no force bound
  (``<task>-both.json``); the **front** is the records of :data:`FRONT_TASK` with a force
  bound (``<task>-both-fmax<F>.json``, ``insertion-runs --force-max F``) beside it.
- **Smoke.** ``smoke``: one design of :data:`SMOKE_TASK` at :data:`SMOKE_DESIGN`'s tiny
  settings and one with the bound :data:`SMOKE_FORCE`, computed into the smoke cache
  with the rollouts of that task under :data:`SMOKE_KINDS` (the numbers then say
  nothing; the chapter runs).
"""
from __future__ import annotations

import json
import math
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np
from matplotlib.ticker import NullFormatter, ScalarFormatter

from ..paths import DATA_DIR, SMOKE_CACHE
from ..simulate.montecarlo import FRAMES, load_rollouts, mc_specs, run_rollouts
from .base import plt
from .insertion_data import (MJ_STARTS, NAMES, SMOKE_MJ_STARTS, SMOKE_STARTS, MonteCarlo)
from .insertion_paths import COLOR
from .insertion_stats import cell_stats

__all__ = ["setting_markdown", "FRONT_TASK", "SMOKE_TASK", "SMOKE_DESIGN", "SMOKE_FORCE", "TIME_TOL", "RATE_MIN",
           "Design", "load", "records_markdown", "time_table", "time_markdown",
           "thesis_price", "price_markdown", "front_rows", "front_markdown", "plot_front",
           "plot_medians", "verdict_markdown"]

FRONT_TASK = ("rect", 12.0, 0.3)     # the task of the force front (the largest peak φ unbounded)
SMOKE_TASK = ("rect", 6.0, 0.3)
SMOKE_DESIGN = dict(train_starts=4, rounds=0, validate_n=6, mujoco=2,
                    select_kw={"size": 8, "maxiter": 5, "rounds": 0}, seed_kinds=("rcc",))
SMOKE_KINDS = ("rcc", "identity", "insertion")    # the smoke rollouts: no run record needed
SMOKE_FORCE = 1.0
TIME_TOL = 0.01      # W of travel: a median-time difference below this is a tie
RATE_MIN = 0.99      # an alternative counts for the time criterion at this success or more


def _task_name(t) -> str:
    return f"{t[0]} AR {t[1]:g} μ {t[2]:g}"


class Design:
    """The chapter's data: ``records`` {task: record} (no force bound), ``front``
    [(force_max or None, record)] of the front task, and ``mc``: the rollouts
    (:class:`MonteCarlo`) of every kind, the ``insertion`` kind included."""

    def __init__(self, records, front, front_task, mc: MonteCarlo, smoke: bool):
        self.records, self.front, self.front_task, self.mc, self.smoke = (
            records, front, front_task, mc, smoke)

    def tasks(self):
        return [t for t in self.mc.tasks() if t in self.records]


def _read(p: Path) -> dict:
    from ..records import check_insertion_record
    return check_insertion_record(json.loads(p.read_text()))


def _smoke_records(cache: Path, log) -> None:
    """The smoke designs of :data:`SMOKE_TASK` (unbounded and with :data:`SMOKE_FORCE`),
    computed into ``cache`` when missing."""
    from ..geometry import make_task
    from ..insertion_run import design_insertion, record_path
    from ..records import dumps, write_text_atomic
    task = make_task(*SMOKE_TASK)
    for fm in (None, SMOKE_FORCE):
        p = record_path(task, FRAMES, cache, fm)
        if not p.exists():
            log(f"smoke insertion design {p.name}")
            rec = design_insertion(task, force_max=fm, data_dir=cache, **SMOKE_DESIGN)
            p.parent.mkdir(parents=True, exist_ok=True)
            write_text_atomic(dumps(rec), p)


def _specs(tasks, kinds, n_qs, n_mj):
    out = []
    for engine, n in (("quasistatic", n_qs), ("mujoco", n_mj)):
        for s, a, m in tasks:
            out += mc_specs((s,), (a,), (m,), kinds, starts=n, frames=FRAMES, engine=engine)
    return out


def load(data_dir=None, *, smoke=False, recompute=False, allow_missing=False, log=None) -> Design:
    """The chapter's records and rollouts.  Full: the 18 tasks of the rollout set from
    ``data_dir`` (default data/); a missing record is an error naming ``make
    insertion-runs`` (skipped with ``allow_missing``), missing rollouts are computed with
    ``recompute``.  ``smoke``: :data:`SMOKE_TASK` only, computed into the smoke cache."""
    from ..geometry import make_task
    from ..insertion_run import SET_AR, SET_MU, SET_SHAPES, record_path
    from ..simulate.admittances import KINDS
    log = log or (lambda m: None)
    if smoke:
        from .runs import load_runs
        data_dir = Path(data_dir) if data_dir else SMOKE_CACHE
        load_runs("rect", data_dir, smoke=True)      # the velocity record of the price table
        _smoke_records(data_dir, log)
        tasks, front_task = [SMOKE_TASK], SMOKE_TASK
        kinds, n_qs, n_mj = SMOKE_KINDS, SMOKE_STARTS, SMOKE_MJ_STARTS
    else:
        data_dir = Path(data_dir) if data_dir else DATA_DIR
        tasks = [(s, a, m) for s in SET_SHAPES for a in SET_AR for m in SET_MU]
        front_task, kinds, n_qs, n_mj = FRONT_TASK, KINDS, 1000, MJ_STARTS
    records, missing = {}, []
    for t in tasks:
        p = record_path(make_task(*t), FRAMES, data_dir)
        if p.exists():
            records[t] = _read(p)
        else:
            missing.append(str(p))
    if missing and not allow_missing:
        raise FileNotFoundError(f"{len(missing)} insertion records missing (run `make "
                                f"insertion-runs`), e.g. {missing[0]}")
    tasks = [t for t in tasks if t in records]
    fp = record_path(make_task(*front_task), FRAMES, data_dir)
    front = [(None, records[front_task])] if front_task in records else []
    bounded = []
    for p in fp.parent.glob(fp.stem + "-fmax*.json"):
        rec = _read(p)
        bounded.append((float(rec["force_max"]), rec))
    front += sorted(bounded, key=lambda x: -x[0])
    sp = _specs(tasks, kinds, n_qs, n_mj)
    if smoke or recompute:
        with ThreadPoolExecutor(max_workers=1) as ex:
            run_rollouts(sp, data_dir, executor=ex if smoke else None, progress=False, log=log)
    pairs = load_rollouts(sp, data_dir, missing="skip" if allow_missing else "raise")
    return Design(records, front, front_task, MonteCarlo(pairs, data_dir, smoke,
                                                         strict=not allow_missing), smoke)


# ----------------------------------------------------------------------------
# The records
# ----------------------------------------------------------------------------
def setting_markdown(d: Design) -> str:
    """What the chapter read: the records, their settings and time, and the rollouts."""
    from .insertion_report import setting_markdown as rollouts_setting
    recs = [d.records[t] for t in d.tasks()]
    if not recs:
        return "No insertion record found.\n"
    st = recs[0]["settings"]
    wall = sum(r["provenance"]["timings_s"]["total"] for r in recs)
    bounded = [fm for fm, _ in d.front if fm is not None]
    return (f"{len(recs)} insertion records ({', '.join(recs[0]['frames'])} frames, no force "
            f"bound; minimised: {recs[0]['minimised']}): {st['train_starts']} training starts "
            f"per frame, up to {st['rounds']} closure rounds, {st['validate']:,} validation "
            f"starts per frame and {st['mujoco']} of them in MuJoCo; {wall / 60:.1f} CPU "
            f"minutes in all. The force front: {_task_name(d.front_task)} under "
            f"{len(bounded)} bounds ({', '.join(f'{b:g}' for b in bounded) or 'none'}).\n\n"
            + rollouts_setting(d.mc))


def _val(rec, f) -> str:
    v = rec["validation"]
    if not v or f not in v["by_frame"]:
        return "—"
    b = v["by_frame"][f]
    return f"{b['assembled']}/{v['n']} (≤ {100 * b['failure_upper_95']:.2f} %)"


def _mj(rec, f) -> str:
    m = rec["mujoco"]
    return "—" if not m or f not in m else f"{m[f]['assembled']}/{m[f]['n']}"


def _peak(rec) -> float:
    v = rec["validation"]
    return max(b["phi_max"] for b in v["by_frame"].values()) if v else math.nan


def records_markdown(d: Design) -> str:
    """A row per task: the record's status, the chosen candidate, its worst Vm, the
    validation in both frames (assembled / n, the exact 95 % upper bound on the failure
    rate), MuJoCo, and the peak φ over the validation; then every task that did not
    close, with what was kept and what binds."""
    lines = ["| task | status | chosen | worst Vm | validation tool | validation world | "
             "MuJoCo tool | MuJoCo world | peak φ |", "|" + " --- |" * 9]
    n = {"closed": 0, "open": 0, "infeasible": 0}
    passed = 0
    notes = []
    for t in d.tasks():
        r = d.records[t]
        n[r["status"]] += 1
        ok = bool(r["validation"] and r["validation"]["passed"]) and all(
            b["assembled"] >= b["n"] - 1 for b in (r["mujoco"] or {}).values())
        passed += ok
        res = r["result"]
        lines.append(f"| {_task_name(t)} | {r['status']} | {res['chosen']} | "
                     f"{res['vm_worst']:.3f} | {_val(r, 'tool')} | {_val(r, 'world')} | "
                     f"{_mj(r, 'tool')} | {_mj(r, 'world')} | {_peak(r):.3g} |")
        if r["status"] != "closed":
            fails = ", ".join(f"{f} {k}" for f, k in res["failures"].items())
            kinds = {}
            for b in r["binding"]:
                k = f"{b['state']} {b['kind']} ({b['frame']})"
                kinds[k] = kinds.get(k, 0) + 1
            bind = "; ".join(f"{k} ×{n}" for k, n in list(kinds.items())[:6])
            notes.append(f"- **{_task_name(t)}: {r['status']}.** No candidate closed over its "
                         f"own paths; the kept A ({res['chosen']}) failed training paths "
                         f"({fails}) and assembled {_val(r, 'tool')} (tool) and "
                         f"{_val(r, 'world')} (world) of the validation starts."
                         + (f" Binding: {bind}." if bind else ""))
    total = len(d.tasks())
    text = (f"\n\nOf {total} tasks, {n['closed']} closed, {n['open']} open and "
            f"{n['infeasible']} infeasible. {passed} of {total} meet the success criterion "
            "in both frames: every validation start assembled in the quasi-static simulator "
            "(failure rate below 0.1 % at 95 % when n ≥ 3,000) and at most one MuJoCo start "
            "failed.\n")
    return "\n".join(lines) + text + ("\n" + "\n".join(notes) + "\n" if notes else "")


# ----------------------------------------------------------------------------
# Time: the insertion A against the fastest alternative of ≥ 99 % success
# ----------------------------------------------------------------------------
def _candidate(rec, kind, frame=None):
    """The record's candidate judged for a seed kind, or None.  A kind tuned per frame
    (rcc-tuned) is that frame's own rollout file's A, so ``frame`` picks
    ``rcc-tuned (<frame>)``; without it, or without that candidate, either frame's.

    >>> rec = {"candidates": [{"source": "rcc-tuned (tool)"}, {"source": "rcc-tuned (world)"}]}
    >>> _candidate(rec, "rcc-tuned", "world")["source"], _candidate(rec, "rcc-tuned")["source"]
    ('rcc-tuned (world)', 'rcc-tuned (tool)')
    """
    cands = rec["candidates"]
    if frame is not None:
        for c in cands:
            if c["source"] == f"{kind} ({frame})":
                return c
    for c in cands:
        if c["source"] == kind or c["source"].startswith(kind + " ("):
            return c
    return None


def _num(x) -> str:
    return "—" if x is None or not math.isfinite(x) else f"{x:.2f}"


def time_table(d: Design, engine: str = "quasistatic") -> list[dict]:
    """Per task and frame, on the rollout set's shared starts: the insertion A's success
    and median time from the first contact, the fastest alternative of success ≥
    :data:`RATE_MIN`, the difference, and why it is slower when it is: the faster A was
    not a candidate, or is not closed over its own paths in the record (its training
    failures), or it is closed and the training paths ranked it slower (a record that
    minimised the worst Vm: its larger worst Vm)."""
    mc = d.mc
    out = []
    for t in d.tasks():
        rec = d.records[t]
        for f in mc.frames:
            if not mc.has(*t, "insertion", f, engine):
                continue
            ins = cell_stats(mc.cols(*t, "insertion", f, engine))
            alts = []
            for k in mc.kinds:
                if k != "insertion" and mc.has(*t, k, f, engine):
                    s = cell_stats(mc.cols(*t, k, f, engine))
                    if s["rate"] >= RATE_MIN and math.isfinite(s["tfc_median"]):
                        alts.append((s["tfc_median"], k, s))
            fast = min(alts, key=lambda a: (a[0], a[1])) if alts else None
            delta = ins["tfc_median"] - fast[0] if fast else math.nan
            why = ""
            if fast and delta > TIME_TOL:
                c = _candidate(rec, fast[1], f)
                if c is None:
                    why = "the faster A was not a candidate of the design"
                elif not c["closed"]:
                    fl = ", ".join(f"{x} {y}" for x, y in c["failures"].items())
                    n = c.get("starts")
                    if n and n < rec["settings"]["train_starts"]:   # screened out (step 5)
                        fl += f", of the first {n} starts per frame"
                    why = ("the faster A is not closed over its own paths" +
                           (f" (training failures {fl})" if any(c["failures"].values()) else
                            " (a visited configuration breaks a margin)"))
                else:
                    mine = rec["result"].get("tfc_median")
                    why = ("the faster A closes too; on the training paths its median time was "
                           f"{_num(c.get('tfc_median'))} against the kept A's {_num(mine)}"
                           if rec["settings"].get("minimise", "vm") == "time" else
                           f"the faster A closes too, with worst Vm {c['vm_worst']:.3f} against "
                           f"{rec['result']['vm_worst']:.3f}: this record minimised worst Vm")
            out.append({"task": t, "frame": f, "engine": engine, "insertion": ins,
                        "fastest": fast[1] if fast else None,
                        "fastest_tfc": fast[0] if fast else math.nan, "delta": delta,
                        "slower": bool(fast and delta > TIME_TOL), "why": why})
    return out


def time_markdown(d: Design, engine: str = "quasistatic") -> str:
    T = time_table(d, engine)
    lines = ["| task | frame | insertion A: assembled, median time | fastest alternative ≥ 99 % "
             "| its median time | insertion − fastest | why slower |", "|" + " --- |" * 7]
    for r in T:
        i = r["insertion"]
        lines.append(f"| {_task_name(r['task'])} | {r['frame']} | {i['assembled']}/{i['n']}, "
                     f"{i['tfc_median']:.2f} | {NAMES.get(r['fastest'], 'none')} | "
                     f"{r['fastest_tfc']:.2f} | {r['delta']:+.2f} | {r['why']} |")
    slow = [r for r in T if r["slower"]]
    worst = max(slow, key=lambda r: r["delta"]) if slow else None
    closed_faster = sum("closes too" in r["why"] for r in slow)
    not_closed = sum("not closed" in r["why"] for r in slow)
    return ("\n".join(lines) + f"\n\nThe insertion A is slower than the fastest alternative of "
            f"≥ 99 % success on {len(slow)} of {len(T)} task × frame cells"
            + (f", by up to {worst['delta']:.2f} W of travel ({_task_name(worst['task'])}, "
               f"{worst['frame']} frame). In {not_closed} of them the faster A does not close "
               f"over its own training paths; in {closed_faster} it closes and the training "
               "paths ranked it slower."
               if worst else ".") + "\n")


# ----------------------------------------------------------------------------
# The price in the thesis's own terms
# ----------------------------------------------------------------------------
def thesis_price(d: Design) -> list[dict]:
    """Per task: the insertion A's worst Vm over the thesis's velocity extremals (tool
    frame, the §5 motion at μ' = μ, as a run record computes it) beside the velocity
    optimum of the task's run record."""
    from ..contact import analyse
    from ..geometry import make_task
    from ..metric import ideal_twist, velocity_metric
    from ..motion import resolve_motion
    from ..simulate.admittances import MissingRecord, selected_record
    out = []
    for t in d.tasks():
        task = make_task(*t)
        A = np.array(d.records[t]["result"]["admittance"], float)
        cs = analyse(task).velocity
        mot = resolve_motion(A[None], cs.wn, cs.wt, cs.nc, task.t0, task.mu)
        vm = float(np.max(velocity_metric(mot.t[0], ideal_twist(task, cs.q), task.peg)))
        try:
            _, vel = selected_record(task, "velocity", d.mc.data_dir)
            v0 = float(vel["result"]["vm_worst"])
        except MissingRecord:
            v0 = math.nan
        out.append({"task": t, "vm_insertion": float(vm), "vm_velocity": v0})
    return out


def price_markdown(rows) -> str:
    lines = ["| task | insertion A: worst Vm, thesis extremals | velocity optimum | ratio |",
             "| --- | --- | --- | --- |"]
    for r in rows:
        lines.append(f"| {_task_name(r['task'])} | {r['vm_insertion']:.4f} | "
                     f"{r['vm_velocity']:.4f} | {r['vm_insertion'] / r['vm_velocity']:.2f} |")
    ratio = {s: [r["vm_insertion"] / r["vm_velocity"] for r in rows if r["task"][0] == s]
             for s in ("rect", "tri", "stake")}
    parts = [f"{s} {min(v):.2f}–{max(v):.2f}" for s, v in ratio.items() if v]
    return "\n".join(lines) + ("\n\nThe worst Vm of the insertion A over the velocity optimum, "
                               "per shape: " + ", ".join(parts) + ".\n")


# ----------------------------------------------------------------------------
# The force front
# ----------------------------------------------------------------------------
def front_rows(d: Design) -> list[dict]:
    """The front task's records: the bound, status, worst Vm, peak φ over the validation
    (both frames), the median validation time from the first contact (the larger of the
    two frames'; None in a record made before the field) and the validation success."""
    out = []
    for fm, rec in d.front:
        v = rec["validation"] or {"by_frame": {}, "n": 0}
        tf = [b.get("time_from_contact_median") for b in v["by_frame"].values()]
        out.append({"force_max": fm, "status": rec["status"], "chosen": rec["result"]["chosen"],
                    "vm_worst": rec["result"]["vm_worst"], "phi_peak": _peak(rec),
                    "tfc": max(tf) if tf and None not in tf else None,
                    "assembled": sum(b["assembled"] for b in v["by_frame"].values()),
                    "n": v["n"] * len(v["by_frame"]),
                    "within": rec["validation"]["force_within_bound"] if rec["validation"] else None})
    return out


def front_markdown(d: Design) -> str:
    R = front_rows(d)
    lines = ["| force bound φ_max | status | chosen | worst Vm | peak φ (validation) | median time "
             "from contact | assembled (both frames) | peak within the bound |", "|" + " --- |" * 8]
    for r in R:
        bound = "none" if r["force_max"] is None else f"{r['force_max']:g}"
        tfc = "—" if r["tfc"] is None else f"{r['tfc']:.2f}"
        within = "—" if r["within"] is None else ("yes" if r["within"] else "no")
        lines.append(f"| {bound} | {r['status']} | {r['chosen']} | {r['vm_worst']:.3f} | "
                     f"{r['phi_peak']:.3g} | "
                     f"{tfc} | {r['assembled']}/{r['n']} | {within} |")
    closed = [r for r in R if r["status"] == "closed" and r["force_max"] is not None]
    tight = min(closed, key=lambda r: r["force_max"]) if closed else None
    text = ""
    if tight and R and R[0]["force_max"] is None:
        u = R[0]
        text = (f"\nThe tightest bound that closed is {tight['force_max']:g}: peak φ "
                f"{tight['phi_peak']:.3g} against {u['phi_peak']:.3g} unbounded (÷"
                f"{u['phi_peak'] / tight['phi_peak']:.0f}), worst Vm {tight['vm_worst']:.3f} against "
                f"{u['vm_worst']:.3f}"
                + (f", median time {tight['tfc']:.2f} against {u['tfc']:.2f}"
                   if tight["tfc"] is not None and u["tfc"] is not None else "") + ".\n")
    return "\n".join(lines) + "\n" + text


def plot_front(d: Design):
    """The front task's designs against their force bound: peak φ over the validation
    against the median time from the first contact (left) and against the worst Vm
    (right); filled: closed, hollow: open, crosses: infeasible; the labels are the bounds
    (with the status), one label for the bounds that kept the same A."""
    R = front_rows(d)
    fig, axes = plt.subplots(1, 2, figsize=(9, 3.6))
    groups: dict = {}            # the bounds that kept the same A share one point and label
    for r in R:
        key = (round(r["phi_peak"], 9), r["tfc"], r["vm_worst"])
        b = "none" if r["force_max"] is None else f"{r['force_max']:g}"
        groups.setdefault(key, {}).setdefault(r["status"], []).append(b)
    for (phi, tfc, vm), by_status in groups.items():
        label = "; ".join(f"{', '.join(bs)} ({st})" for st, bs in by_status.items())
        for ax, y in zip(axes, (tfc, vm)):
            if y is None or not math.isfinite(phi):
                continue
            for st in by_status:
                mk = {"closed": dict(marker="o"), "open": dict(marker="o", mfc="white"),
                      "infeasible": dict(marker="x")}[st]
                ax.plot(phi, y, color="tab:red", ms=7, ls="", **mk)
            ax.annotate(label, (phi, y), textcoords="offset points", xytext=(6, 4), fontsize=7)
    for ax, yl in zip(axes, ("median time from first contact\n[W of travel]",
                             "worst Vm (velocity extremals)")):
        ax.set_xscale("log")
        ax.set_xlabel("peak contact force φ over the validation (a11 = 1)")
        ax.set_ylabel(yl, fontsize=8)
    fig.suptitle(f"{_task_name(d.front_task)}: the insertion design under a force bound "
                 "(labels: φ_max)", fontsize=9)
    fig.tight_layout()
    return fig


def plot_medians(d: Design):
    """Per task (x) and approach frame (panel): the median time from the first contact
    of each kind on the shared starts (quasi-static), the kinds of success below
    :data:`RATE_MIN` drawn hollow."""
    mc = d.mc
    tasks = d.tasks()
    fig, axes = plt.subplots(len(mc.frames), 1, figsize=(10, 2.8 * len(mc.frames) + 0.8),
                             squeeze=False, sharex=True)
    for ax, f in zip(axes[:, 0], mc.frames):
        for m, k in enumerate(mc.kinds):
            xs, ys, ok = [], [], []
            for i, t in enumerate(tasks):
                if mc.has(*t, k, f):
                    s = cell_stats(mc.cols(*t, k, f))
                    xs.append(i + (m - (len(mc.kinds) - 1) / 2) * 0.1)
                    ys.append(s["tfc_median"])
                    ok.append(s["rate"] >= RATE_MIN)
            xs, ys, ok = map(np.array, (xs, ys, ok))
            if len(xs):
                ax.plot(xs[ok], ys[ok], "o", color=COLOR[k], ms=4, label=NAMES[k])
                ax.plot(xs[~ok], ys[~ok], "o", color=COLOR[k], ms=4, mfc="white")
        ax.set_yscale("log")
        ax.yaxis.set_major_formatter(ScalarFormatter())
        ax.yaxis.set_minor_formatter(NullFormatter())
        ax.set_yticks([2, 3, 5, 10, 20])
        ax.set_ylabel(f"{f} frame: median time\nfrom first contact", fontsize=8)
    axes[-1, 0].set_xticks(range(len(tasks)), [_task_name(t) for t in tasks], rotation=60,
                           fontsize=7, ha="right")
    h, lab = axes[0, 0].get_legend_handles_labels()
    fig.legend(h, lab, loc="upper center", ncol=6, fontsize=7, frameon=False)
    fig.tight_layout(rect=(0, 0, 1, 0.95))
    return fig


def verdict_markdown(d: Design) -> str:
    """The chapter's conclusions, counted from the tables."""
    T = {e: time_table(d, e) for e in d.mc.engines}
    recs = [d.records[t] for t in d.tasks()]
    closed = [t for t in d.tasks() if d.records[t]["status"] == "closed"]
    others = [t for t in d.tasks() if d.records[t]["status"] != "closed"]
    all_ok = {e: [r["insertion"]["rate"] for r in T[e]] for e in d.mc.engines}
    lines = [f"- **Design.** {len(closed)} of {len(recs)} tasks closed over their own paths"
             + (f"; not closed: {', '.join(_task_name(t) for t in others)}" if others else "")
             + "."]
    for e, rates in all_ok.items():
        full = sum(x >= 1.0 for x in rates)
        lines.append(f"- **Success on the shared starts, {e}.** The insertion A assembled every "
                     f"start in {full} of {len(rates)} task × frame cells; the least share was "
                     f"{100 * min(rates):.1f} %." if rates else "")
    slow = [r for r in T["quasistatic"] if r["slower"]]
    lines.append(f"- **Time.** It is slower than the fastest alternative of ≥ 99 % success in "
                 f"{len(slow)} of {len(T['quasistatic'])} quasi-static cells (the table above "
                 "says by how much and why).")
    return "\n".join(x for x in lines if x) + "\n"
