"""Continuation across a sweep, and the checks that a data set is at its own optimum
(docs/theory.md §11).

- :func:`neighbour_seeds`: the admittances of a run's neighbours (same shape, μ,
  objective and variant, AR ± 0.2 and ± 0.4) and of the other objective on the same
  task, read from the cache.
- :func:`beaten_by`: does any of them beat the run on its own task?  For the velocity
  selection: force-guided (on the run's extremal set, then on its certificate) with a
  lower worst Vm; for the friction baseline: a higher μ_max on the run's constraint set.
- :func:`refine_pass`: re-optimise every beaten run, seeded with what beats it, until
  no run is beaten (Jacobi sweeps: each pass reads only the previous pass's records, so
  the result does not depend on the executor's order).
- :func:`scan_record`: a scan at ten times the certification's resolution in θ and δ,
  with μ' in eight steps from 0 to μ, counting configurations that are not force-guided;
  :func:`scan_records` shares each task geometry's grid (its states, feasibility,
  contact wrenches and margin matrices) among the records of that geometry.
"""
from __future__ import annotations

import numpy as np

from .configs import ConfigSet
from .contact import analyse, certification_grid
from .geometry import Task
from .metric import ideal_twist, velocity_metric
from .motion import resolve_motion
from .reduction import constraint_margins

__all__ = ["geometry_key", "neighbour_specs", "neighbour_seeds", "beaten_by", "scan_grid", "scan_frictions",
           "ScanGrid", "scan_record", "scan_records", "BEAT_RTOL", "MU_ATOL"]

BEAT_RTOL = 1e-6           # a candidate must be better by this (relative) to count
MU_ATOL = 1e-4             # μ_max is found by bisection to this: smaller gains are noise
NEIGHBOUR_STEPS = (-0.4, -0.2, 0.2, 0.4)


def neighbour_specs(spec, specs_index: dict):
    """Specs of the neighbours of ``spec`` present in ``specs_index`` (a dict keyed by
    (shape, ar, mu, objective, two_point)), and of the other objective's runs on the same
    task (velocity: the friction run of that AR; friction: the velocity runs at each μ)."""
    out = []
    for d in NEIGHBOUR_STEPS:
        k = (spec.shape, round(spec.ar + d, 1), spec.mu, spec.objective, spec.two_point)
        if k in specs_index:
            out.append(("neighbour", specs_index[k]))
    if spec.objective == "velocity":
        for k, s in specs_index.items():
            if k[0] == spec.shape and k[1] == spec.ar and k[3] == "friction" and k[4] == spec.two_point:
                out.append(("friction", s))
    else:
        for k, s in specs_index.items():
            if k[0] == spec.shape and k[1] == spec.ar and k[3] == "velocity" and k[4] == spec.two_point:
                out.append(("velocity", s))
    return out


def neighbour_seeds(spec, specs_index, load):
    """[{"source", "admittance"}] from the cached records of the neighbours (``load``:
    spec → record or None), skipping failed records."""
    seeds = []
    for kind, s in neighbour_specs(spec, specs_index):
        rec = load(s)
        if rec is None or rec["result"]["status"] == "failed":
            continue
        seeds.append({"source": f"{kind}:{s.shape}:{s.ar:g}:{s.mu:g}:{s.objective}",
                      "admittance": rec["result"]["admittance"]})
    return seeds


def _extremal_set(rec):
    task = Task.from_json(rec["task"])
    ext = rec["extremals"]
    cs = ConfigSet.from_ids(task, [e["state"] for e in ext], [e["q"] for e in ext],
                            [e["use"] for e in ext])
    vel = np.array([e["use"] == "velocity" for e in ext])
    return task, cs, vel


def _vm_and_guidance(task, cs, vel, A, grid):
    """Worst Vm on the velocity rows and force guidance on the constraint rows and the
    grid, for admittances A (C, 3, 3)."""
    C = len(A)
    cons = cs.subset(np.nonzero(~vel)[0])
    ok = np.ones(C, bool)
    for s in (cons, grid):
        if len(s):
            cm, valid = constraint_margins(A, task, s, task.mu)
            ok &= np.all(cm.min(0) >= task.margin_min, axis=1) & valid.all(1)
    vs = cs.subset(np.nonzero(vel)[0])
    if len(vs):
        mot = resolve_motion(A, vs.wn, vs.wt, vs.nc, task.t0, task.mu)
        vm = velocity_metric(mot.t, ideal_twist(task, vs.q)[None], task.peg).max(-1)
    else:
        vm = np.zeros(C)
    return vm, ok


def beaten_by(rec, seeds, *, rtol: float = BEAT_RTOL, confirm: bool = True):
    """The seeds that beat record ``rec`` on its own task, best first, as
    [(seed, value)]: for a velocity record a force-guided admittance with a worst Vm below
    vm_worst·(1 − rtol); for a friction record one whose μ_max on the record's constraint
    set is above the record's μ_max·(1 + rtol) and above it by more than MU_ATOL (the
    bisection's resolution).  Screened on the record's extremals (and, for velocity, the
    41 × 21 grid), then (``confirm``) on the gapless certificate at the task's μ."""
    if rec["result"]["status"] == "failed" or not seeds:
        return []
    task, cs, vel = _extremal_set(rec)
    A = np.array([s["admittance"] for s in seeds], float)
    two_point = rec["options"]["two_point"]
    an = analyse(task, two_point=two_point)
    states = an.states if two_point else [s for s in an.states if s.kind == "single"]
    if rec["objective"] == "friction":
        from .selection import certify, mu_max_of
        cons = cs.subset(np.nonzero(~vel)[0])
        own = rec["result"]["mu_max"] if rec["result"]["status"] == "optimal" else -np.inf
        out = []
        for s, a in zip(seeds, A):
            m = mu_max_of(a, task, cons)
            if m > own * (1 + rtol) and m > own + MU_ATOL:
                out.append((s, m))
        if confirm and out:
            out = [(s, m) for s, m in out
                   if certify(task, np.array(s["admittance"], float), states).violations == 0]
        return sorted(out, key=lambda x: -x[1])
    own = rec["result"]["vm_worst"]
    if rec["result"]["status"] != "optimal":
        own = np.inf
    grid = an.certification() if two_point else certification_grid(task, states)
    vm, ok = _vm_and_guidance(task, cs, vel, A, grid)
    better = ok & (vm < own * (1 - rtol))
    out = [(seeds[i], float(vm[i])) for i in np.nonzero(better)[0]]
    if confirm and out:
        from .selection import certify
        out = [(s, v) for s, v in out
               if certify(task, np.array(s["admittance"], float), states).violations == 0]
    return sorted(out, key=lambda x: x[1])


SCAN_CHUNK = 1 << 16          # configurations per evaluation block of the scan


def scan_grid(task: Task, states, factor: int = 10) -> ConfigSet:
    """The scan's configurations: 41·f δ rows per single state, each with 21·f θ over that
    row's feasible θ range, and 81·f θ per two-point arc (f = ``factor`` times the
    resolution of :func:`admlib.contact.certification_grid`, built the same way);
    feasible points only, duplicates within a state dropped.  Depends on the task's
    geometry only, so the records of one shape and AR (every μ, both objectives, both
    variants) share it."""
    from .contact import grid_points, is_feasible
    from .pair_geometry import flush_angles as _flush_angles
    n_delta, n_theta, n_two = 41 * factor, 21 * factor, 81 * factor
    flush = _flush_angles(task)
    ids, qs = [], []
    for st in states:
        q = grid_points(task, st, n_delta, n_theta, n_two, flush)
        ok = np.concatenate([is_feasible(task, q[k:k + SCAN_CHUNK])
                             for k in range(0, len(q), SCAN_CHUNK)]) if len(q) else np.zeros(0, bool)
        q = q[ok]
        if len(q):
            _, first = np.unique(np.round(q, 12), axis=0, return_index=True)
            q = q[np.sort(first)]
        ids += [st.id] * len(q)
        qs.append(q)
    q = np.concatenate(qs) if qs else np.zeros((0, 3))
    return ConfigSet.from_ids(task, ids, q, "certification")


def scan_frictions(mu: float, steps: int = 8, two: bool = False) -> np.ndarray:
    """The friction settings of the scan, (n, 2): μ' in ``steps`` equal steps from 0 to μ
    on a single contact, every pair of them (``steps`` × ``steps``) on two contacts.

    >>> scan_frictions(0.7, 8).shape, scan_frictions(0.7, 8, two=True).shape
    ((8, 2), (64, 2))
    """
    g = np.linspace(0.0, mu, steps)
    if not two:
        return np.stack([g, g], -1)
    return np.array([(a, b) for a in g for b in g])


class ScanGrid:
    """A :func:`scan_grid` cut into evaluation blocks, one-contact and two-contact rows
    apart, each block a ConfigSet that keeps its cached margin matrix across records."""

    def __init__(self, task: Task, states, factor: int = 10):
        self.states = tuple(s.id for s in states)
        self.grid = scan_grid(task, states, factor)
        self.blocks = []
        ids = np.array(self.grid.states)[self.grid.state] if len(self.grid) else np.zeros(0, str)
        for nc in (1, 2):
            rows = np.nonzero(self.grid.nc == nc)[0]
            for k in range(0, len(rows), SCAN_CHUNK // (1 if nc == 1 else 8)):
                r = rows[k:k + SCAN_CHUNK // (1 if nc == 1 else 8)]
                self.blocks.append((nc, r, self.grid.subset(r), ids[r]))

    def scan(self, task: Task, A, state_ids, steps: int = 8, keep: int = 20) -> dict:
        """Force guidance of admittance A (3, 3) on the rows of the states ``state_ids``
        at every friction setting of :func:`scan_frictions`: {"configurations",
        "not_guided", "worst", "bad"}, ``bad`` the ``keep`` worst as (state, q, μ', margin
        or None for an invalid motion)."""
        A = np.asarray(A, float)[None]
        want = set(state_ids)
        n_cfg, n_bad = 0, 0
        bad = []
        for nc, rows, cs, ids in self.blocks:
            use = np.isin(ids, list(want))
            if not use.any():
                continue
            sub = cs if use.all() else cs.subset(np.nonzero(use)[0])
            fr = scan_frictions(task.mu, steps, two=nc == 2)
            K = len(sub)
            corners = [np.broadcast_to(f, (K, 2)) for f in fr]
            ms, valid = constraint_margins(A, task, sub, task.mu, corners=corners)
            m = ms[:, 0]                     # (n friction, K); an invalid motion is −inf
            worst = m.min(0)
            which = m.argmin(0)
            b = np.nonzero(~(worst >= task.margin_min))[0]
            n_cfg += K
            n_bad += len(b)
            for k in b:
                bad.append((float(worst[k]), str(sub.states[sub.state[k]]), sub.q[k].tolist(),
                            fr[which[k]].tolist()))
        bad.sort(key=lambda x: x[0])
        bad = [(sid, q, f, (w if np.isfinite(w) else None)) for w, sid, q, f in bad[:keep]]
        return {"configurations": int(n_cfg), "not_guided": int(n_bad),
                "worst": bad[0] if bad else None, "bad": bad}


def geometry_key(task_json: dict) -> str:
    """A task record's geometry as a string key: every field but μ (tasks that differ only
    in friction share one grid)."""
    import json
    return json.dumps({k: v for k, v in task_json.items() if k != "mu"}, sort_keys=True)


def scan_records(recs, *, factor: int = 10, steps: int = 8, grids=None) -> list:
    """:func:`scan_record` on several records, building each task geometry's grid once
    (``grids``: a dict to keep them in across calls).  Returns one result per record."""
    grids = {} if grids is None else grids
    out = []
    for rec in recs:
        task = Task.from_json(rec["task"])
        key = (geometry_key(rec["task"]), factor)
        g = grids.get(key)
        if g is None:
            g = grids[key] = ScanGrid(task, analyse(task, two_point=True).states, factor)
        sids = rec.get("constraint_states")
        if sids is None or not set(sids) <= set(g.states):
            # a record whose states are not the geometry's: its own grid
            an = analyse(task, two_point=rec["options"]["two_point"])
            st = an.states if rec["options"]["two_point"] else [s for s in an.states
                                                                if s.kind == "single"]
            g1 = ScanGrid(task, st, factor)
            out.append(g1.scan(task, rec["result"]["admittance"], g1.states, steps))
            continue
        out.append(g.scan(task, rec["result"]["admittance"], sids, steps))
    return out


def scan_record(rec, *, factor: int = 10, steps: int = 8) -> dict:
    """Force guidance of a record's admittance at ``factor`` times the certification's
    resolution (41·f δ × 21·f θ per single state, 81·f θ per two-point arc, over the
    record's constraint states), at μ' in ``steps`` equal steps from 0 to μ on a single
    contact and at each of the ``steps`` × ``steps`` pairs of them on two contacts (the
    four friction corners among them).  Returns {"configurations", "not_guided",
    "worst", "bad"}: ``worst`` the worst non-guided configuration as (state, q, μ',
    margin, None for an invalid motion), ``bad`` up to 20 of them, worst first."""
    return scan_records([rec], factor=factor, steps=steps)[0]
