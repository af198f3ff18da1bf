"""Audit: which committed run records do the statuses' rules change (docs/run-record.md,
``result.status`` and ``certification``)?

Counts, over every record under ``data/runs`` (or ``--data``):

1. ``optimal`` records whose stored certificate reached its point budget in some state
   (``certification.incomplete_states`` not empty): they are ``uncertified`` under the
   rule that an incomplete certificate shows nothing about the states it did not finish;
2. records whose certificate's largest Vm (``certification.max_vm``) exceeds the worst Vm
   over the velocity extremals (``result.vm_worst``, the objective), and by how much;
3. friction records: the stored admittance re-certified at the record's own μ_max
   (:func:`admlib.run.recertify`), with the violations and incomplete states found, the
   μ_max lowered where the certificate finds violations, and the time taken; with
   ``--velocity excess`` (or ``all``), the velocity records of 2 (or all) are also
   re-certified at their design μ, and their max Vm recomputed.

Prints the counts and the timings; ``--out FILE`` writes one JSON line per re-certified
record.  With ``--write``, every re-certified friction record is rewritten with its
recomputed certificate (:func:`admlib.run.recertify`: from the stored A, never by hand),
and ``data/summary.csv`` is rebuilt from the records (:func:`admlib.sweep.write_summary`).
Run: ``.venv/bin/python benchmarks/audit_status.py [--data data] [--velocity excess]
[--write]``.
"""
from __future__ import annotations

import argparse
import json
import statistics
import time
from collections import Counter
from pathlib import Path

from admlib.records import write_record
from admlib.run import git_revision, recertify
from admlib.sweep import thesis_specs, write_summary

REASON = "certified at the recorded mu_max (friction) or mu (velocity)"


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", default="data")
    ap.add_argument("--velocity", choices=("none", "excess", "all"), default="none",
                    help="also re-certify velocity records at their design μ: those whose "
                         "max_vm exceeds vm_worst (excess), or all")
    ap.add_argument("--write", action="store_true",
                    help="rewrite the re-certified records and rebuild summary.csv")
    ap.add_argument("--reverse", action="store_true",
                    help="work through the records in reverse order (a second process)")
    ap.add_argument("--out", default=None, help="JSON lines, one per re-certified record")
    args = ap.parse_args(argv)
    files = sorted(f for f in Path(args.data, "runs").rglob("*.json")
                   if f.parent.name != "insertion")       # the insertion designs: another schema
    recs = [(f, json.loads(f.read_text())) for f in files]     # validated when rewritten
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
    jobs = [(f, r) for f, r in recs if r["objective"] == "friction"]
    vel = [(f, r) for f, r in recs if r["objective"] != "friction"]
    if args.velocity == "excess":
        vel = [(f, r) for f, r in vel if r["certification"]["max_vm"] is not None
               and r["certification"]["max_vm"] > r["result"]["vm_worst"] * (1 + 1e-9)]
    jobs += vel if args.velocity != "none" else []
    res = Counter()
    times = {"friction": [], "velocity": []}
    if args.reverse:
        jobs = jobs[::-1]
    for f, r in jobs:
        r = json.loads(f.read_text()) if args.write else r      # another pass may have run
        done = r["certification"].get("recomputed", {})
        if args.write and done.get("reason") == REASON and done.get("git") == git_revision():
            continue                                   # written by an interrupted pass
        t = time.perf_counter()
        new = recertify(r, REASON)
        dt = time.perf_counter() - t
        times[r["objective"]].append(dt)
        c, nr = new["certification"], new["result"]
        res[(r["objective"], "violations" if c["violations"] else "clean",
             "incomplete" if c["incomplete_states"] else "complete")] += 1
        changed = [k for k in ("status", "mu_max") if nr[k] != r["result"][k]]
        for k in changed:
            res[(r["objective"], f"{k} changed", "")] += 1
        if c["max_vm"] is not None and c["max_vm"] > nr["vm_worst"] * (1 + 1e-9):
            res[(r["objective"], "max_vm still above vm_worst", "")] += 1
        if out:
            out.write(json.dumps({"file": str(f), "mu": c["mu_range"][1],
                                  "violations": c["violations"], "min_margin": c["min_margin"],
                                  "incomplete": c["incomplete_states"],
                                  "configurations": c["configurations"],
                                  "status": nr["status"], "mu_max": nr["mu_max"],
                                  "old_mu_max": r["result"]["mu_max"],
                                  "max_vm": c["max_vm"], "seconds": round(dt, 3)}) + "\n")
            out.flush()
        if args.write:
            write_record(new, f)
    if out:
        out.close()
    for obj, label in (("friction", "3. friction records re-certified at their μ_max"),
                       ("velocity", "   velocity records re-certified at their design μ")):
        if not times[obj]:
            continue
        counts = {k[1:]: v for k, v in res.items() if k[0] == obj}
        print(f"{label}: {len(times[obj])} in {sum(times[obj]):.0f} s (median "
              f"{statistics.median(times[obj]):.2f} s, max {max(times[obj]):.2f} s per record); "
              + ", ".join(f"{a}{'+' + b if b else ''} {n}" for (a, b), n in sorted(counts.items())))
    if args.write:
        print("wrote", write_summary(thesis_specs(), Path(args.data)))


if __name__ == "__main__":
    main()
