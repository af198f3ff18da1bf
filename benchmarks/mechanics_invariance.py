"""Record the outputs of the mechanics (docs/theory.md §4–§8) to compare two code versions.

``python benchmarks/mechanics_invariance.py record OUT.npz`` evaluates, with the code on
``PYTHONPATH``:

- on the extremals of every ``--every``-th run record of ``data/runs``: resolve_motion at μ,
  resolve_corners at the friction corners, resolve_coulomb, the constraint margins and
  the certificate's indicator columns;
- on random inputs (``--random`` configuration evaluations; seeded): resolve_corners
  (one- and two-contact batches, generic and near-tie sliding speeds w_t·t0 from 1e-14
  to 1e-7), resolve_coulomb and the simulator's held-contact solve;
- on a few tasks: the contact analysis (states, extremals), the certificate of the
  record's admittance and a batch of rollouts.

``python benchmarks/mechanics_invariance.py compare A.npz B.npz`` prints, per array, the
number of entries that differ (bitwise; NaN equal to NaN) and exits 1 if any does.
Run both under ``ADMLIB_NUMBA=1`` and ``ADMLIB_NUMBA=0``.
"""
from __future__ import annotations

import argparse
import glob
import json
import sys
import time
from types import SimpleNamespace

import numpy as np


def _records(every):
    files = sorted(f for f in glob.glob("data/runs/*/*/*.json") if "/insertion/" not in f)
    return files[::every]


def _store(out, key, value):
    out[key] = np.asarray(value)


def _motion(out, key, m):
    for f in ("t", "valid", "mode", "phi", "psi", "count"):
        if hasattr(m, f):
            _store(out, f"{key}.{f}", getattr(m, f))


def record_runs(out, every, n_cert):
    from admlib.configs import ConfigSet
    from admlib.geometry import Task
    from admlib.motion import friction_corners, resolve_corners, resolve_coulomb, resolve_motion
    from admlib.reduction import constraint_margins
    from admlib.selection.certify import indicators
    files = _records(every)
    for n, f in enumerate(files):
        rec = json.load(open(f))
        task = Task.from_json(rec["task"])
        A = np.array(rec["result"]["admittance"], float)
        ext = rec["extremals"]
        if not ext:
            continue
        cs = ConfigSet.from_ids(task, [e["state"] for e in ext], [e["q"] for e in ext],
                                [e["use"] for e in ext])
        k = f"run{n}"
        _store(out, f"{k}.wn", cs.wn)
        _motion(out, f"{k}.motion", resolve_motion(A[None], cs.wn, cs.wt, cs.nc, task.t0, task.mu))
        fc = friction_corners(task.mu, cs.nc)
        _motion(out, f"{k}.corners", resolve_corners(A[None], cs.wn, cs.wt, cs.nc, task.t0,
                                                     np.stack(fc)))
        _motion(out, f"{k}.coulomb", resolve_coulomb(A[None], cs.wn, cs.wt, cs.nc, task.t0,
                                                     task.mu))
        ms, valid = constraint_margins(A[None], task, cs, task.mu)
        _store(out, f"{k}.margins", ms)
        _store(out, f"{k}.margins_valid", valid)
        ind, m = indicators(A, cs, task.t0, fc, task.margin_min, task)
        _store(out, f"{k}.indicators", ind)
        _store(out, f"{k}.ind_margin", m)
    print(f"{len(files)} records", file=sys.stderr)


def record_analysis(out, every, n_cert, n_roll):
    from admlib.contact import analyse
    from admlib.geometry import Task
    from admlib.selection.certify import certify
    from admlib.simulate.core import simulate
    files = _records(every)
    step = max(1, len(files) // n_cert)
    for n, f in enumerate(files[::step][:n_cert]):
        rec = json.load(open(f))
        task = Task.from_json(rec["task"])
        A = np.array(rec["result"]["admittance"], float)
        t = time.perf_counter()
        an = analyse(task, two_point=bool(rec["options"].get("two_point", True)))
        k = f"an{n}"
        _store(out, f"{k}.ids", np.array([s.id for s in an.states]))
        _store(out, f"{k}.ranges", np.array([list(s.delta[0]) + list(s.theta)
                                             for s in an.states]))
        _store(out, f"{k}.constraint_q", an.constraint.q)
        _store(out, f"{k}.velocity_q", an.velocity.q)
        cert = certify(task, A, an.states)
        _store(out, f"{k}.cert_q", cert.points.q)
        _store(out, f"{k}.cert_margin", cert.margin)
        _store(out, f"{k}.cert_points", cert.stats["points"])
        if n < n_roll:
            rng = np.random.default_rng(n)
            starts = np.stack([rng.uniform(-1.5, 1.5, 12), np.full(12, 10.0),
                               rng.uniform(-0.08, 0.08, 12)], -1)
            try:
                r = simulate(task, A, starts)
                _store(out, f"{k}.roll_outcome", r.outcome)
                _store(out, f"{k}.roll_q", r.q_final)
                _store(out, f"{k}.roll_time", r.time)
                _store(out, f"{k}.roll_states", np.array([" | ".join(s) for s in r.states]))
            except ValueError as e:                           # a start off the task
                print(f"{f}: rollouts skipped ({e})", file=sys.stderr)
        print(f"{f}: {time.perf_counter() - t:.1f} s", file=sys.stderr)


def _random_contacts(rng, K, tie=False):
    pts = rng.uniform(-2, 2, (K, 2, 2))
    ang = rng.uniform(-np.pi, np.pi, (K, 2))
    if tie:
        # normals almost along t0 = (0, −1, 0) (so w_t·t0 ≈ ε), point on the axis
        eps = 10.0 ** rng.uniform(-14, -7, (K, 2)) * rng.choice([-1, 1, 0], (K, 2))
        ang = np.where(rng.random((K, 2)) < 0.5, np.pi / 2, -np.pi / 2) + eps
        pts[..., 0] = 0.0
    nrm = np.stack([np.cos(ang), np.sin(ang)], -1)
    return pts, nrm


def _random_A(rng, C):
    L = rng.normal(size=(C, 3, 3))
    return L @ np.swapaxes(L, 1, 2) + 0.05 * np.eye(3)


def record_random(out, n_total, seed):
    from admlib.motion import contact_wrenches, resolve_corners, resolve_coulomb
    from admlib.simulate.stepper import Stepper
    rng = np.random.default_rng(seed)
    t0 = np.array([0.0, -1.0, 0.0])
    C = 50
    K = max(1, n_total // (C * 4 * 4))            # 4 batches × 4 corners
    for b, (tie, single) in enumerate(((False, False), (False, True), (True, False),
                                       (True, True))):
        A = _random_A(rng, C)
        pts, nrm = _random_contacts(rng, K, tie)
        wn, wt = contact_wrenches(pts, nrm)
        nc = np.ones(K, int) if single else rng.integers(1, 3, K)
        mu = np.stack([np.zeros((K, 2)), np.full((K, 2), 0.5), rng.uniform(0, 1, (K, 2)),
                       np.tile([0.0, 0.7], (K, 1))])
        k = f"rand{b}"
        _motion(out, f"{k}.corners", resolve_corners(A, wn, wt, nc, t0, mu))
        Kc = min(K, 20000)
        _motion(out, f"{k}.coulomb", resolve_coulomb(A[:10], wn[:Kc], wt[:Kc], nc[:Kc], t0,
                                                     mu[2, :Kc]))
        for c in range(3):
            sim = SimpleNamespace(mu=0.4, A=A[c], t0=t0)
            d0 = wt @ t0
            for tol in (1e-9,):
                sref = np.where(np.abs(d0) > tol, np.sign(d0), 0.0)
                phi, slide = Stepper.held_solution(sim, wn, wt, nc, sref)
                _store(out, f"{k}.held{c}.phi", phi)
                _store(out, f"{k}.held{c}.slide", slide)
    print(f"random: 4 batches × {C} × 4 × {K}", file=sys.stderr)


def compare(a, b):
    A, B = np.load(a, allow_pickle=False), np.load(b, allow_pickle=False)
    bad = 0
    for k in sorted(set(A.files) | set(B.files)):
        if k not in A.files or k not in B.files:
            print(f"{k}: only in {'A' if k in A.files else 'B'}")
            bad += 1
            continue
        x, y = A[k], B[k]
        if x.shape != y.shape:
            print(f"{k}: shape {x.shape} vs {y.shape}")
            bad += 1
            continue
        if x.dtype.kind == "f":
            diff = ~((x == y) | (np.isnan(x) & np.isnan(y)))
        else:
            diff = x != y
        if diff.any():
            extra = ""
            if x.dtype.kind == "f":
                fin = np.isfinite(x) & np.isfinite(y)
                if fin.any():
                    extra = f", max |Δ| {np.max(np.abs(x - y)[fin]):.3g}"
            print(f"{k}: {int(diff.sum())} of {diff.size} differ{extra}")
            bad += 1
    n = sum(A[k].size for k in A.files)
    print(f"{len(A.files)} arrays, {n} entries; {bad} arrays differ")
    return 1 if bad else 0


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    r = sub.add_parser("record")
    r.add_argument("out")
    r.add_argument("--every", type=int, default=6, help="every n-th run record")
    r.add_argument("--random", type=int, default=1_000_000)
    r.add_argument("--certify", type=int, default=12, help="tasks analysed and certified")
    r.add_argument("--rollouts", type=int, default=4, help="of those, tasks simulated")
    r.add_argument("--seed", type=int, default=0)
    c = sub.add_parser("compare")
    c.add_argument("a")
    c.add_argument("b")
    a = ap.parse_args(argv)
    if a.cmd == "compare":
        return compare(a.a, a.b)
    out = {}
    t = time.perf_counter()
    record_runs(out, a.every, a.certify)
    record_random(out, a.random, a.seed)
    record_analysis(out, a.every, a.certify, a.rollouts)
    np.savez_compressed(a.out, **out)
    print(f"{len(out)} arrays in {time.perf_counter() - t:.0f} s → {a.out}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
