"""Audit: which committed run records do the statuses' rules change (docs/run-record.md,
``result.status`` and ``certification``)?

Counts, over every record under ``data/runs`` (or ``--data``):

1. ``optimal`` records whose stored certificate reached its point budget in some state
   (``certification.incomplete_states`` not empty): they are ``uncertified`` under the
   rule that an incomplete certificate shows nothing about the states it did not finish;
2. records whose certificate's largest Vm (``certification.max_vm``) exceeds the worst Vm
   over the velocity extremals (``result.vm_worst``, the objective), and by how much;
3. friction records: the stored admittance re-certified at the record's own μ_max
   (``selection.certify`` on the task at μ = μ_max), with the violations and incomplete
   states found and the time taken; with ``--all``, every record is also re-certified at
   its design μ.

Prints the counts and the timings; ``--out FILE`` writes one JSON line per re-certified
record.  Run: ``.venv/bin/python benchmarks/audit_status.py [--data data] [--all]``.
"""
from __future__ import annotations

import argparse
import json
import statistics
import time
from collections import Counter
from pathlib import Path

import numpy as np

from admlib.contact import analyse
from admlib.geometry import Task
from admlib.records import read_record
from admlib.selection.certify import certify


def _states(rec, task):
    keep = set(rec["constraint_states"])
    return [s for s in analyse(task, two_point=True).states if s.id in keep]


def _recertify(rec, mu):
    task = Task.from_json(rec["task"])
    A = np.array(rec["result"]["admittance"], float)
    t = time.perf_counter()
    c = certify(task.with_mu(mu), A, _states(rec, task))
    return c, time.perf_counter() - t


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", default="data")
    ap.add_argument("--all", action="store_true",
                    help="also re-certify every record at its design μ")
    ap.add_argument("--out", default=None, help="JSON lines, one per re-certified record")
    args = ap.parse_args(argv)
    files = sorted(Path(args.data, "runs").rglob("*.json"))
    recs = [(f, read_record(f)) for f in files]
    recs = [(f, r) for f, r in recs if r["result"]["status"] != "failed"]
    print(f"{len(recs)} records under {args.data}/runs")

    by = Counter((r["objective"], r["result"]["status"]) for _, r in recs)
    print("statuses:", ", ".join(f"{o} {s} {n}" for (o, s), n in sorted(by.items())))
    inc = [f for f, r in recs if r["result"]["status"] == "optimal"
           and r["certification"].get("incomplete_states")]
    print(f"1. optimal with an incomplete stored certificate: {len(inc)}")

    over = Counter()
    excess = []
    for _, r in recs:
        g = r["certification"]["max_vm"]
        if g is not None and g > r["result"]["vm_worst"] * (1 + 1e-9):
            over[r["objective"]] += 1
            excess.append(g - r["result"]["vm_worst"])
    print(f"2. certificate's max Vm above the extremals' worst Vm: {sum(over.values())} "
          f"({', '.join(f'{k} {v}' for k, v in sorted(over.items()))}); excess median "
          f"{statistics.median(excess) if excess else 0:.4g}, max {max(excess, default=0):.4g}")

    out = open(args.out, "w") if args.out else None
    jobs = [(f, r, "mu_max") for f, r in recs if r["objective"] == "friction"]
    if args.all:
        jobs += [(f, r, "mu") for f, r in recs]
    res = Counter()
    times = {"mu_max": [], "mu": []}
    for f, r, at in jobs:
        mu = r["result"]["mu_max"] if at == "mu_max" else r["task"]["mu"]
        c, dt = _recertify(r, mu)
        times[at].append(dt)
        res[(at, "violations" if c.violations else "clean",
             "incomplete" if c.stats["incomplete"] else "complete")] += 1
        if out:
            out.write(json.dumps({"file": str(f), "at": at, "mu": mu,
                                  "violations": c.violations, "min_margin": c.min_margin,
                                  "incomplete": c.stats["incomplete"],
                                  "configurations": c.stats["configurations"],
                                  "seconds": round(dt, 3)}) + "\n")
            out.flush()
    if out:
        out.close()
    for at, label in (("mu_max", "3. friction records re-certified at their μ_max"),
                      ("mu", "   every record re-certified at its design μ")):
        if not times[at]:
            continue
        counts = {k[1:]: v for k, v in res.items() if k[0] == at}
        print(f"{label}: {len(times[at])} in {sum(times[at]):.0f} s (median "
              f"{statistics.median(times[at]):.2f} s, max {max(times[at]):.2f} s per record); "
              + ", ".join(f"{a}+{b} {n}" for (a, b), n in sorted(counts.items())))


if __name__ == "__main__":
    main()
