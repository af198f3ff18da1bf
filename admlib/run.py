"""One optimisation, end to end: task → contact states → extremals → selection →
certification → lower bound → run record (docs/theory.md §4–§10, docs/run-record.md).

>>> from admlib.geometry import rect_task
>>> rec = optimize(rect_task(6, 3.0), "velocity", seed=1, settings=GASettings(generations=3, runs=1))
>>> rec["result"]["status"]
'infeasible'
"""
from __future__ import annotations

import subprocess
import time
from pathlib import Path

import numpy as np

from . import __version__
from .configs import ConfigSet
from .contact import analyse
from .geometry import Task
from .metric import ideal_twist, velocity_metric
from .motion import resolve_motion
from .records import check_record
from .screws import compliance_center
from .reduction import constraint_margins
from .selection import GASettings, lower_bound, mu_max_of, select_friction, select_velocity

__all__ = ["optimize", "options_of", "GASettings", "git_revision"]


_GIT = None


def git_revision() -> str:
    """The revision of the admlib code this process runs: read once, at first use (a
    worker's code is loaded when it starts), with ``-dirty`` for uncommitted changes."""
    global _GIT
    if _GIT is None:
        here = Path(__file__).resolve().parent
        try:
            rev = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True,
                                 text=True, cwd=here, timeout=5).stdout.strip()
            dirty = subprocess.run(["git", "status", "--porcelain", "--", "."],
                                   capture_output=True, text=True, cwd=here,
                                   timeout=5).stdout.strip()
            _GIT = (rev + ("-dirty" if dirty else "")) if rev else "unknown"
        except (OSError, subprocess.SubprocessError):
            _GIT = "unknown"
    return _GIT


def options_of(two_point: bool = True, seed: int = 1, settings: GASettings = GASettings(),
               refine_rounds: int = 5, invariant_bounds: bool = False) -> dict:
    """The record's ``options``; ``invariant_bounds`` appears only when set (the thesis's
    records keep their form and their cache keys)."""
    d = {"two_point": bool(two_point), "constraint_set": "extremal", "seed": int(seed),
         "ga": dict(settings.__dict__), "refine_rounds": int(refine_rounds)}
    if invariant_bounds:
        d["invariant_bounds"] = True
    return d


def _entries(task, A, cs: ConfigSet, use_vm: bool):
    """Per-configuration margins (worst friction corner) and, for velocity use, Vm."""
    if not len(cs):
        return []
    cm, valid = constraint_margins(A[None], task, cs, task.mu)
    m = cm.min(0)[0]
    vm = np.full(len(cs), np.nan)
    if use_vm:
        mot = resolve_motion(A[None], cs.wn, cs.wt, cs.nc, task.t0, task.mu)
        vm = velocity_metric(mot.t[0], ideal_twist(task, cs.q), task.peg)
    out = []
    for k in range(len(cs)):
        out.append({"state": cs.states[cs.state[k]], "q": cs.q[k].tolist(),
                    "use": ("velocity", "constraint", "certification")[cs.use[k]],
                    "vm": float(vm[k]) if use_vm else None,
                    "margin": float(m[k]) if np.isfinite(m[k]) else None})
    return out


def optimize(task: Task, objective: str = "velocity", *, two_point: bool = True,
             seed: int = 1, settings: GASettings = GASettings(), refine_rounds: int = 5,
             seeds=None, progress=None) -> dict:
    """Select an admittance for a task and return its run record (never raises for an
    infeasible task: that is recorded as ``status: infeasible``).

    ``seeds``: admittances known for the task, as ``[{"source": str, "admittance":
    3×3}]`` (neighbouring runs of a sweep, the other objective's run); they start the
    search and are recorded in ``result.seeds``, so the record can be reproduced."""
    if objective not in ("velocity", "friction"):
        raise ValueError(f"objective must be 'velocity' or 'friction', got {objective!r}")
    t_start = time.perf_counter()
    t = time.perf_counter()
    # The no-two-point variant (thesis figs 3.14–3.15) drops the two-point constraints
    # (and their certification); the velocity extremals, the objective, stay the same.
    an = analyse(task, two_point=True)
    vel = an.velocity
    if two_point:
        cons, grid_states = an.constraint, an.states
    else:
        cons = an.constraint.subset(np.nonzero(an.constraint.nc == 1)[0])
        grid_states = [s for s in an.states if s.kind == "single"]
    if task.invariant_bounds:
        # the bound faces that the states' sets touch (docs/theory.md §16)
        from .invariance import face_extremals
        cons = ConfigSet.concat([cons, face_extremals(task, grid_states)])
    t_states = time.perf_counter() - t
    seeds = list(seeds or [])
    extra = np.array([s["admittance"] for s in seeds], float) if seeds else None
    if objective == "velocity":
        sel = select_velocity(task, cons, vel, grid_states, seed=seed, settings=settings,
                              refine_rounds=refine_rounds, extra_seeds=extra,
                              progress=progress)
    else:
        sel = select_friction(task, cons, vel, grid_states, seed=seed, settings=settings,
                              extra_seeds=extra, progress=progress)
    A = sel.admittance
    t = time.perf_counter()
    lb, lbk = lower_bound(task, vel)
    t_lb = time.perf_counter() - t
    mu_max = sel.mu_max if sel.mu_max is not None else mu_max_of(A, task, sel.constraint)

    vel_entries = _entries(task, A, vel, True)
    con_entries = _entries(task, A, sel.constraint, False)
    for e, l in zip(vel_entries, lbk):
        e["vm_lower_bound"] = float(l)
    if vel_entries:
        k = int(np.argmax([e["vm"] for e in vel_entries]))
        dom = {"state": vel_entries[k]["state"], "q": vel_entries[k]["q"]}
        vm_worst = float(vel_entries[k]["vm"])
    else:
        dom = {"state": "", "q": [0.0, 0.0, 0.0]}
        vm_worst = 0.0
    margins = [e["margin"] for e in con_entries]
    n_invalid = sum(m is None for m in margins)
    finite = [m for m in margins if m is not None]
    min_margin = None if n_invalid else (min(finite) if finite else None)

    # certification: the gapless certificate of the final admittance (its last round)
    last = sel.rounds[-1]
    gviol = int(last["violations"])
    gvm = None
    grid = sel.certified_points
    if grid is not None and len(grid):
        mot = resolve_motion(A[None], grid.wn, grid.wt, grid.nc, task.t0, task.mu)
        keep = grid.q[:, 1] > task.y_assembled
        if keep.any():
            gvm = float(velocity_metric(mot.t[0][keep], ideal_twist(task, grid.q[keep]),
                                        task.peg).max())
    status = sel.status
    if min_margin is None or min_margin < task.margin_min or gviol:
        status = "infeasible"
    rec = {
        "schema": "admlib.run/1",
        "task": task.to_json(),
        "objective": objective,
        "options": options_of(two_point, seed, settings, refine_rounds, task.invariant_bounds),
        "result": {
            "status": status,
            "admittance": A.tolist(),
            "vm_worst": vm_worst,
            "dominating": dom,
            "mu_max": mu_max,
            "vm_lower_bound": lb,
            "gap": vm_worst - lb,
            "compliance_center": compliance_center(A).tolist(),
            "min_margin": min_margin,
            "invalid_motions": n_invalid,
            "ga_vm_worst": sel.ga_vm_worst,
            "polished_vm_worst": sel.vm_worst,
            "params": sel.params.tolist(),
            "chosen_by": sel.chosen_by,
            "asymmetric_advantage": sel.asymmetric_advantage,
            "mu_max_method": sel.mu_max_method,
            "seeds": [{"source": str(s["source"]),
                       "admittance": np.asarray(s["admittance"], float).tolist()}
                      for s in seeds],
        },
        "states": [s.id for s in an.states],
        "constraint_states": [s.id for s in grid_states],
        "extremals": vel_entries + con_entries,
        "certification": {
            "configurations": int(last["configurations"]),
            "violations": gviol,
            "min_margin": last["min_margin"],
            "max_vm": gvm,
            "method": sel.certification_method["method"],
            "incomplete_states": list(sel.certification_method["incomplete"]),
            "rounds": sel.rounds,
            "added": int(np.sum(sel.constraint.use == 2)),
        },
        "provenance": {
            "admlib": __version__,
            "git": git_revision(),
            "elapsed_s": round(time.perf_counter() - t_start, 3),
            "evaluations": int(sel.evaluations),
            "generations": int(sel.generations),
            "restarts": int(sel.restarts),
            "stop_reason": sel.stop,
            "stages": sel.stages,
            "timings_s": {"states": round(t_states, 4), "lower_bound": round(t_lb, 4),
                          **{k: round(v, 4) for k, v in sel.timings.items()}},
        },
    }
    return check_record(rec)
