"""Can any admittance keep the misalignment bounds invariant?  (docs/theory.md §16)

For every thesis task geometry (rect, tri, stake × the sweep's 100 aspect ratios; the
θ-face condition at μ' = 0 does not depend on the design μ, and must hold at μ' = 0 for
every μ), the linear programme of :func:`admlib.invariance.theta_face_certificate`:
the largest slack s* with which one admittance turns the peg back at every θ-face
extremal pressed by the nominal motion.  s* ≤ 0 means that no positive-definite A keeps
the θ faces invariant, so the invariant-bounds problem is infeasible at every μ.  Also
for wider θ bounds (±10°, ±20°), and, from ``data/rollouts/summary.csv``, how many
rollout paths of each admittance leave the bounds today.

Run: ``.venv/bin/python benchmarks/bench_invariance.py [--stride N]``.
"""
from __future__ import annotations

import argparse
import csv
import math
import time
from collections import Counter
from pathlib import Path

from admlib.geometry import Bounds, make_task
from admlib.invariance import theta_face_certificate
from admlib.sweep import THESIS_AR

ROOT = Path(__file__).resolve().parent.parent


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--stride", type=int, default=1, help="every N-th aspect ratio")
    a = ap.parse_args()
    ars = THESIS_AR[:: a.stride]
    t = time.perf_counter()
    print("θ bound | shape | tasks | no θ-invariant A (s* ≤ 0) | largest s* | binding state (ARs where it binds)")
    print("--- | --- | --- | --- | --- | ---")
    for deg in (5, 10, 20):
        for shape in ("rect", "tri", "stake"):
            n, blocked, best, where = 0, 0, -math.inf, Counter()
            for ar in ars:
                task = make_task(shape, ar, 0.3)
                if deg != 5:
                    task = task.replace(bounds=Bounds(theta=math.radians(deg)))
                s, _rows, w = theta_face_certificate(task)
                if s is None:
                    continue
                n += 1
                blocked += s <= 1e-9
                best = max(best, s)
                where[w["state"]] += 1
            top = ", ".join(f"{k} ({v})" for k, v in where.most_common(2))
            print(f"±{deg}° | {shape} | {n} | {blocked} | {best:.3g} | {top}")
    print(f"\n({time.perf_counter() - t:.1f} s)")
    summ = ROOT / "data" / "rollouts" / "summary.csv"
    if summ.exists():
        rows = list(csv.DictReader(open(summ)))
        print("\nRollouts today (thesis formulation): paths that leave the bounds")
        print("admittance | starts | left_bounds | share | failed_in_bounds")
        print("--- | --- | --- | --- | ---")
        for kind in ("velocity", "friction", "rcc", "identity"):
            r = [x for x in rows if x["admittance"] == kind]
            st = sum(int(x["starts"]) for x in r)
            lb = sum(int(x["left_bounds"]) for x in r)
            fb = sum(int(x["failed_in_bounds"]) for x in r)
            if st:
                print(f"{kind} | {st} | {lb} | {100 * lb / st:.1f} % | {fb}")


if __name__ == "__main__":
    main()
