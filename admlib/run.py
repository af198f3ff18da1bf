"""One optimisation, end to end: task → contact states → extremals → selection →
certification → lower bound → run record (docs/theory.md §4–§10, docs/run-record.md).

>>> from admlib.geometry import rect_task
>>> rec = optimize(rect_task(6, 3.0), "velocity", seed=1, settings=GASettings(generations=3, runs=1))
>>> rec["result"]["status"]
'infeasible'
"""
from __future__ import annotations

import json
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
from .screws import admittance_from_params, compliance_center
from .reduction import constraint_margins
from .selection import (GASettings, certify, lower_bound, mu_max_of, select_friction,
                        select_velocity)
from .selection.common import status_of
from .selection.friction import certified_mu_max
from .tolerances import TOUCH

__all__ = ["optimize", "options_of", "GASettings", "git_revision", "record_status",
           "recertify", "certified_mu", "summary", "certified_note"]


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


def _constraint_sets(task: Task, two_point: bool):
    """The analysis, the constraint set and the states the certificate covers.  The
    no-two-point variant (thesis figs 3.14–3.15) drops the two-point constraints (and their
    certification); the velocity extremals, the objective, stay the same."""
    an = analyse(task, two_point=True)
    if two_point:
        cons, grid_states = an.constraint, an.states
    else:
        cons = an.constraint.subset(np.nonzero(an.constraint.nc == 1)[0])
        grid_states = [s for s in an.states if s.kind == "single"]
    if task.invariant_bounds:
        # the bound faces that the states' sets touch (docs/theory.md §16)
        from .invariance import face_extremals
        cons = ConfigSet.concat([cons, face_extremals(task, grid_states)])
    return an, cons, grid_states


def _worst(entries):
    """The dominating velocity extremal and its Vm (``vm_worst``, the objective)."""
    if not entries:
        return {"state": "", "q": [0.0, 0.0, 0.0]}, 0.0
    k = int(np.argmax([e["vm"] for e in entries]))
    return {"state": entries[k]["state"], "q": entries[k]["q"]}, float(entries[k]["vm"])


def _least_margin(entries):
    """(min_margin, invalid motions) over the constraint entries: min_margin is None when
    a motion is invalid or there is no constraint configuration."""
    margins = [e["margin"] for e in entries]
    n_invalid = sum(m is None for m in margins)
    finite = [m for m in margins if m is not None]
    return (None if n_invalid else (min(finite) if finite else None)), n_invalid


def _certificate_vm(task: Task, A, grid):
    """The largest Vm at μ' = μ over the certificate's points that are not assembled (by
    the velocity extremals' rule, y > y_s + TOUCH), and where: (max_vm, {"state",
    "q"}), or (None, None) without such points."""
    if grid is None or not len(grid):
        return None, None
    keep = np.nonzero(grid.q[:, 1] > task.y_assembled + TOUCH)[0]
    if not len(keep):
        return None, None
    pts = grid.subset(keep)
    mot = resolve_motion(A[None], pts.wn, pts.wt, pts.nc, task.t0, task.mu)
    vm = velocity_metric(mot.t[0], ideal_twist(task, pts.q), task.peg)
    k = int(np.argmax(vm))
    return float(vm[k]), {"state": pts.states[pts.state[k]], "q": pts.q[k].tolist()}


def record_status(sel, min_margin, task: Task) -> str:
    """The record's ``result.status`` (docs/run-record.md): the selection's verdict, made
    ``infeasible`` when the record's own margins over the constraint set fail, and
    ``uncertified`` when the final certificate did not finish every state
    (:func:`admlib.selection.common.status_of`)."""
    last = sel.rounds[-1]
    feasible = (sel.status != "infeasible" and min_margin is not None
                and min_margin >= task.margin_min)
    return status_of(feasible, int(last["violations"]),
                     sel.certification_method["incomplete"])


def _certification(sel, task: Task, A) -> dict:
    """The record's ``certification``: the final certificate (the last round)."""
    last = sel.rounds[-1]
    max_vm, at = _certificate_vm(task, A, sel.certified_points)
    return {
        "configurations": int(last["configurations"]),
        "violations": int(last["violations"]),
        "min_margin": last["min_margin"],
        "max_vm": max_vm,
        "max_vm_at": at,
        "mu_range": [0.0, float(sel.certification_method["mu"])],
        "method": sel.certification_method["method"],
        "incomplete_states": list(sel.certification_method["incomplete"]),
        "rounds": sel.rounds,
        "added": int(np.sum(sel.constraint.use == 2)),
    }


def _result(task: Task, sel, vel, lb, lbk, seeds) -> tuple[dict, list]:
    """The record's ``result`` and its ``extremals``."""
    A = sel.admittance
    mu_max = sel.mu_max if sel.mu_max is not None else mu_max_of(A, task, sel.constraint)
    vel_entries = _entries(task, A, vel, True)
    con_entries = _entries(task, A, sel.constraint, False)
    for e, l in zip(vel_entries, lbk):
        e["vm_lower_bound"] = float(l)
    dom, vm_worst = _worst(vel_entries)
    min_margin, n_invalid = _least_margin(con_entries)
    result = {
        "status": record_status(sel, min_margin, task),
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
                   "admittance": np.asarray(s["admittance"], float).tolist()} for s in seeds],
    }
    return result, vel_entries + con_entries


def _provenance(sel, elapsed: float, timings: dict) -> dict:
    return {
        "admlib": __version__,
        "git": git_revision(),
        "elapsed_s": round(elapsed, 3),
        "evaluations": int(sel.evaluations),
        "generations": int(sel.generations),
        "restarts": int(sel.restarts),
        "stop_reason": sel.stop,
        "stages": sel.stages,
        "timings_s": {**{k: round(v, 4) for k, v in timings.items()},
                      **{k: round(v, 4) for k, v in sel.timings.items()}},
    }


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
    an, cons, grid_states = _constraint_sets(task, two_point)
    t_states = time.perf_counter() - t_start
    seeds = list(seeds or [])
    extra = np.array([s["admittance"] for s in seeds], float) if seeds else None
    select = select_velocity if objective == "velocity" else select_friction
    kw = {"refine_rounds": refine_rounds} if objective == "velocity" else {}
    sel = select(task, cons, an.velocity, grid_states, seed=seed, settings=settings,
                 extra_seeds=extra, progress=progress, **kw)
    t = time.perf_counter()
    lb, lbk = lower_bound(task, an.velocity)
    t_lb = time.perf_counter() - t
    result, extremals = _result(task, sel, an.velocity, lb, lbk, seeds)
    rec = {
        "schema": "admlib.run/1",
        "task": task.to_json(),
        "objective": objective,
        "options": options_of(two_point, seed, settings, refine_rounds, task.invariant_bounds),
        "result": result,
        "states": [s.id for s in an.states],
        "constraint_states": [s.id for s in grid_states],
        "extremals": extremals,
        "certification": _certification(sel, task, sel.admittance),
        "provenance": _provenance(sel, time.perf_counter() - t_start,
                                  {"states": t_states, "lower_bound": t_lb}),
    }
    return check_record(rec)


def recertify(rec: dict, reason: str, *, tol: float = 5e-3) -> dict:
    """The record with its certificate recomputed from its stored A by this code, and
    its status re-derived (docs/run-record.md, ``certification.recomputed``).

    The certificate covers μ' ∈ [0, μ_max] for the friction method (when μ_max is below
    the task's μ, or its certificate finds violations, as in
    :func:`admlib.selection.select_friction`: μ_max is lowered by bisection to ``tol`` to
    the largest μ certified) and [0, μ] for the velocity method.  Nothing else of the
    record changes: its extremals, margins and Vm are those of the same A."""
    rec = json.loads(json.dumps(rec))
    task, r = Task.from_json(rec["task"]), rec["result"]
    p = np.array(r["params"], float)
    states = [s for s in analyse(task, two_point=True).states
              if s.id in set(rec["constraint_states"])]
    friction = rec["objective"] == "friction"
    mu_c = max(r["mu_max"], task.mu) if friction else task.mu
    cert = certify(task, admittance_from_params(p), states, mu=mu_c)
    if friction and cert.violations and r["mu_max"] > task.mu:
        method = dict(r.get("mu_max_method") or {})
        method["uncertified_mu_max"] = r["mu_max"]
        r["mu_max"], cert = certified_mu_max(task, p, states, r["mu_max"], tol, {})
        r["mu_max_method"] = method
    feasible = (r["min_margin"] is not None and r["min_margin"] >= task.margin_min
                and (not friction or r["mu_max"] >= task.mu))
    r["status"] = status_of(feasible, cert.violations, cert.stats["incomplete"])
    c = rec["certification"]
    max_vm, at = _certificate_vm(task, np.array(r["admittance"], float), cert.points)
    c.update(configurations=cert.stats["configurations"], violations=cert.violations,
             min_margin=cert.min_margin, max_vm=max_vm, max_vm_at=at, mu_range=cert.mu_range,
             method=cert.stats["method"], incomplete_states=list(cert.stats["incomplete"]))
    rounds = c["rounds"][:-1] if "recomputed" in c else c["rounds"]   # one recomputation
    c["rounds"] = rounds + [{"round": len(rounds), "violations": cert.violations,
                             "min_margin": cert.min_margin,
                             "configurations": cert.stats["configurations"], "mu": cert.mu}]
    c["recomputed"] = {"admlib": __version__, "git": git_revision(), "reason": reason}
    return check_record(rec)


# ----------------------------------------------------------------------------
# What a record has shown, in words (the CLI's optimize and evaluate lines)
# ----------------------------------------------------------------------------
def certified_mu(rec: dict) -> float:
    """The μ up to which the record's certificate covers its admittance: the upper end of
    ``certification.mu_range`` (a record without it was certified at its task's μ)."""
    r = rec.get("certification", {}).get("mu_range")
    return float(r[1]) if r else float(rec["task"]["mu"])


def summary(rec: dict, name: str | None = None) -> str:
    """What the record has shown, in a few lines: its status and the μ its certificate
    covers, both worst Vm (over the velocity extremals, the objective, and over the
    certificate's points), the margin and μ_max.

    >>> rec = {"task": {"mu": 0.3}, "objective": "velocity",
    ...        "result": {"status": "optimal", "vm_worst": 0.40833, "vm_lower_bound": 0.40833,
    ...                   "min_margin": 0.109, "mu_max": 0.712},
    ...        "certification": {"configurations": 7334, "violations": 0, "max_vm": 0.45951,
    ...                          "max_vm_at": {"state": "E3-V3", "q": [-1.1, 6.2, -0.087]},
    ...                          "mu_range": [0.0, 0.3]}}
    >>> print(summary(rec, "hexagon.record.json"))
    hexagon.record.json: optimal, certified for μ ≤ 0.3
      worst Vm 0.4083 over the velocity extremals (the objective; LB 0.4083)
      worst Vm 0.4595 over the certificate's 7,334 points (assembled ones excluded)
        at E3-V3, q = (-1.1, 6.2, -0.087)
      min_margin 0.109; μ_max 0.712 on the constraint set, certified only for μ ≤ 0.3
    """
    r, c = rec["result"], rec.get("certification", {})
    if r["status"] == "failed":
        return f"{name or 'run'}: failed: {r.get('error', '')}"
    mu_c = certified_mu(rec)
    if r["status"] == "optimal":
        detail = f"certified for μ ≤ {mu_c:.4g}"
    elif r["status"] == "uncertified":
        detail = (f"no violation for μ ≤ {mu_c:.4g}, but the certificate did not finish "
                  + ", ".join(c.get("incomplete_states", [])))
    elif c.get("violations"):
        detail = f"{c['violations']} violations in the certificate for μ ≤ {mu_c:.4g}"
    else:
        detail = "not force-guided on the constraint set"
    lines = [f"{name + ': ' if name else ''}{r['status']}, {detail}",
             f"  worst Vm {r['vm_worst']:.4f} over the velocity extremals (the objective; "
             f"LB {r['vm_lower_bound']:.4f})"]
    if c.get("max_vm") is not None:
        at = c.get("max_vm_at")
        lines.append(f"  worst Vm {c['max_vm']:.4f} over the certificate's "
                     f"{c['configurations']:,} points (assembled ones excluded)")
        if at:
            lines.append(f"    at {at['state']}, q = ({at['q'][0]:.4g}, {at['q'][1]:.4g}, "
                         f"{at['q'][2]:.4g})")
    mm = "—" if r["min_margin"] is None else f"{r['min_margin']:.4g}"
    mu_line = f"  min_margin {mm}; μ_max {r['mu_max']:.4g} on the constraint set"
    if r["status"] == "optimal":
        mu_line += (", certified" if r["mu_max"] <= mu_c + 1e-12
                    else f", certified only for μ ≤ {mu_c:.4g}")
    return "\n".join(lines + [mu_line])


def certified_note(rec: dict, mu: float) -> str:
    """How far the record's certificate covers an evaluation at friction ``mu``.

    >>> rec = {"task": {"mu": 0.3}, "certification": {"mu_range": [0.0, 0.3]}}
    >>> certified_note(rec, 0.2), certified_note(rec, 0.5)
    ('certified for μ ≤ 0.3', 'NOT certified at μ = 0.5 (certified for μ ≤ 0.3)')
    """
    mu_c = certified_mu(rec)
    if mu <= mu_c + 1e-12:
        return f"certified for μ ≤ {mu_c:.4g}"
    return f"NOT certified at μ = {mu:g} (certified for μ ≤ {mu_c:.4g})"
