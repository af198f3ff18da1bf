"""Report on the data set in ``data/`` (issue: the optimiser where the constraints bind),
computed from the run records:

- the gap to the lower bound per shape and μ: runs within 1e-6 and 1 % of LB, median and
  largest relative gap;
- mirror symmetry: optimal velocity runs of rect and stake with |a12|, |a23| ≤ 1e-6, and
  the runs where the symmetric subspace does not reach the optimum, with their
  asymmetric advantage;
- the friction baseline against every admittance recorded for its task: μ_max of the
  friction run against the μ_max of each velocity run's A on the friction run's
  constraint set (to 1e-3);
- how each run chose A and why it stopped.

Run: ``.venv/bin/python benchmarks/report_data.py [--data-dir data]``.
"""
from __future__ import annotations

import argparse
import statistics
from collections import Counter, defaultdict
from pathlib import Path

import numpy as np

from admlib.configs import ConfigSet
from admlib.geometry import Task
from admlib.selection import mu_max_of
from admlib.sweep import DATA_DIR, load_records, thesis_specs


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data-dir", default=str(DATA_DIR))
    a = ap.parse_args(argv)
    recs = load_records(thesis_specs(), Path(a.data_dir))
    print(f"{len(recs)} records\n")
    gaps = defaultdict(list)
    status = Counter()
    for s, r in recs:
        status[(s.objective, s.variant, r["result"]["status"])] += 1
        if s.objective == "velocity" and s.two_point:
            res = r["result"]
            if res["status"] == "optimal":
                lb = res["vm_lower_bound"]
                gaps[(s.shape, s.mu)].append((res["vm_worst"] - lb) / max(lb, 1e-12))
            else:
                gaps[(s.shape, s.mu)].append(np.inf)
    print("status:", dict(status), "\n")
    print("## Gap to the lower bound (velocity, with two-point constraints)\n")
    print("| shape | μ | runs | within 1e-6 | within 1 % | median gap | largest finite gap |")
    print("| --- | --- | --- | --- | --- | --- | --- |")
    for (shape, mu), g in sorted(gaps.items()):
        g = np.array(g)
        fin = g[np.isfinite(g)]
        print(f"| {shape} | {mu:g} | {len(g)} | {int(np.sum(g <= 1e-6))} | {int(np.sum(g <= 0.01))} | "
              f"{100 * statistics.median(fin):.3f} % | {100 * fin.max():.2f} % |")
    print("\n## Mirror symmetry (optimal velocity runs, rect and stake)\n")
    asym = []
    for shape in ("rect", "stake"):
        n = ok = 0
        for s, r in recs:
            if s.shape != shape or s.objective != "velocity" or r["result"]["status"] != "optimal":
                continue
            n += 1
            A = np.array(r["result"]["admittance"])
            if abs(A[0, 1]) <= 1e-6 and abs(A[1, 2]) <= 1e-6:
                ok += 1
            else:
                asym.append((s, r["result"].get("asymmetric_advantage"), A[0, 1], A[1, 2]))
        print(f"- {shape}: {ok} of {n} with |a12|, |a23| ≤ 1e-6")
    if asym:
        print("\nRuns where the symmetric subspace does not reach the optimum "
              "(advantage = (W_sym − W)/W):\n")
        for s, adv, a12, a23 in asym:
            print(f"- {s.label()}: advantage {adv if adv is None else f'{100 * adv:.3f} %'}, "
                  f"a12 {a12:.2e}, a23 {a23:.2e}")
    print("\n## The friction baseline against every recorded admittance of its task\n")
    by_task = defaultdict(list)
    for s, r in recs:
        by_task[(s.shape, s.ar, s.two_point)].append((s, r))
    short, checked = [], 0
    for key, items in sorted(by_task.items()):
        fr = [r for s, r in items if s.objective == "friction"]
        if not fr or fr[0]["result"]["status"] == "failed":
            continue
        f = fr[0]
        task = Task.from_json(f["task"])
        ext = [e for e in f["extremals"] if e["use"] != "velocity"]
        cs = ConfigSet.from_ids(task, [e["state"] for e in ext], [e["q"] for e in ext])
        for s, r in items:
            if s.objective == "friction" or r["result"]["status"] == "failed":
                continue
            checked += 1
            m = mu_max_of(np.array(r["result"]["admittance"]), task, cs)
            if m > f["result"]["mu_max"] + 1e-3:
                short.append((key, s.mu, m, f["result"]["mu_max"]))
    print(f"{checked} velocity admittances checked; {len(short)} with a higher μ_max than "
          f"their task's friction run")
    for key, mu, m, mf in short:
        print(f"- {key} velocity μ {mu:g}: μ_max {m:.4f} > friction {mf:.4f}")
    print("\n## How A was chosen, and why the search stopped\n")
    chosen = Counter((s.objective, r["result"].get("chosen_by")) for s, r in recs
                     if r["result"]["status"] != "failed")
    stops = Counter((s.objective, r.get("provenance", {}).get("stop_reason")) for s, r in recs)
    print("chosen_by:", dict(chosen))
    print("stop_reason:", dict(stops))


if __name__ == "__main__":
    main()
