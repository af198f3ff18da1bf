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
  with μ' in eight steps from 0 to μ, counting configurations that are not force-guided.
"""
from __future__ import annotations

import numpy as np

from .configs import ConfigSet
from .contact import analyse, certification_grid
from .geometry import Task
from .metric import ideal_twist, velocity_metric
from .motion import resolve_motion
from .reduction import constraint_margins

__all__ = ["neighbour_specs", "neighbour_seeds", "beaten_by", "scan_record", "BEAT_RTOL"]

BEAT_RTOL = 1e-6           # a candidate must be better by this (relative) to count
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
    vm_worst·(1 − rtol); for a friction record one with μ_max above the record's by 1e-3.
    Screened on the record's extremals and the 41 × 21 grid, then (``confirm``) on the
    gapless certificate."""
    if rec["result"]["status"] == "failed" or not seeds:
        return []
    task, cs, vel = _extremal_set(rec)
    A = np.array([s["admittance"] for s in seeds], float)
    if rec["objective"] == "friction":
        from .selection import mu_max_of
        cons = cs.subset(np.nonzero(~vel)[0])
        own = rec["result"]["mu_max"]
        out = []
        for s, a in zip(seeds, A):
            m = mu_max_of(a, task, cons)
            if m > own + 1e-3:
                out.append((s, m))
        return sorted(out, key=lambda x: -x[1])
    own = rec["result"]["vm_worst"]
    if rec["result"]["status"] != "optimal":
        own = np.inf
    an = analyse(task, two_point=rec["options"]["two_point"])
    states = an.states if rec["options"]["two_point"] else [s for s in an.states if s.kind == "single"]
    grid = an.certification() if rec["options"]["two_point"] else certification_grid(task, states)
    vm, ok = _vm_and_guidance(task, cs, vel, A, grid)
    better = ok & (vm < own * (1 - rtol))
    out = [(seeds[i], float(vm[i])) for i in np.nonzero(better)[0]]
    if confirm and out:
        from .selection import certify
        out = [(s, v) for s, v in out
               if certify(task, np.array(s["admittance"], float), states).violations == 0]
    return sorted(out, key=lambda x: x[1])


def scan_record(rec, *, factor: int = 10, steps: int = 8) -> dict:
    """Force guidance of a record's admittance at ``factor`` times the certification's
    resolution (41·f δ × 21·f θ per single state, 81·f θ per two-point arc), at μ' in
    ``steps`` equal steps from 0 to μ on every contact and at the four friction corners.
    Returns {"configurations", "not_guided", "worst": (state, q, margin) or None}."""
    task = Task.from_json(rec["task"])
    A = np.array(rec["result"]["admittance"], float)[None]
    an = analyse(task, two_point=rec["options"]["two_point"])
    states = an.states if rec["options"]["two_point"] else [s for s in an.states if s.kind == "single"]
    grid = certification_grid(task, states, 41 * factor, 21 * factor, 81 * factor)
    K = len(grid)
    corners = [np.tile([a, b], (K, 1)) for a, b in
               ((0, 0), (task.mu, task.mu), (0, task.mu), (task.mu, 0))]
    corners += [np.full((K, 2), m) for m in np.linspace(0, task.mu, steps)[1:-1]]
    worst = np.full(K, np.inf)
    for c in corners:
        cm, valid = constraint_margins(A, task, grid, task.mu, corners=[c])
        worst = np.minimum(worst, np.where(valid[0], cm[0, 0], -np.inf))
    bad = ~(worst >= task.margin_min)
    out = {"configurations": int(K), "not_guided": int(bad.sum()), "worst": None}
    if bad.any():
        k = int(np.argmin(np.where(np.isfinite(worst), worst, -1e300)))
        out["worst"] = (grid.ids[k], grid.q[k].tolist(),
                        float(worst[k]) if np.isfinite(worst[k]) else None)
    return out
