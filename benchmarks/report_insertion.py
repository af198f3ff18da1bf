"""The insertion records of ``data/runs/<shape>/insertion`` against chapter 8's admittances
on chapter 8's own starts (docs/theory.md §17.9).

For each record and approach frame, the chosen A is rolled out (quasi-static simulator)
on the first ``--starts`` starts of the committed rollout set, the same starts every
chapter-8 admittance ran, and compared with each of them: success, the median time from
the first contact over the assembled paths, and the peak contact force φ (a11 = 1).  The
"fastest alternative" is the chapter-8 admittance of least median time among those that
assemble at least 99 % of the same starts.

    PYTHONPATH=$PWD python benchmarks/report_insertion.py [--starts 1000] [--workers 2]
        [--part paired|price|all]

``price``: the insertion A's worst Vm in the thesis's own terms beside the velocity
optimum.

Prints figures only; nothing is asserted.
"""
from __future__ import annotations

import argparse
import glob
import json
import os
from concurrent.futures import ProcessPoolExecutor

os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np  # noqa: E402

KINDS = ("velocity", "friction", "rcc", "rcc-tuned", "identity")
TIME_TOL = 0.01       # time units: a difference below this is a tie (the same A, or rounding)


def _stats(outcome, time, first, phi):
    ok = outcome == 0
    tfc = (time - first)[ok & np.isfinite(first)]
    return {"rate": float(ok.mean()), "tfc": float(np.median(tfc)) if len(tfc) else np.nan,
            "phi": float(np.max(phi)), "phi_median": float(np.median(phi))}


def _one(path, n):
    from admlib.figures import insertion_data as idata
    from admlib.geometry import Task
    from admlib.simulate import simulate
    rec = json.load(open(path))
    task = Task.from_json(rec["task"])
    mc = idata.load()
    t = (task.shape, float(task.aspect_ratio), float(task.mu))
    q = mc.starts(*t)[:n]
    A = np.array(rec["result"]["admittance"])
    out = {"task": t, "status": rec["status"], "chosen": rec["result"]["chosen"], "frames": {}}
    for f in rec["frames"]:
        r = simulate(task, A, q, nominal_frame=f)
        row = {"insertion": _stats(r.outcome, r.time, r.first_contact, r.phi_max)}
        for k in KINDS:
            if mc.has(*t, k, f):
                c = mc.cols(*t, k, f)
                a11 = np.array(mc.doc(*t, k, f)["admittance"]["matrix"])[0, 0]
                row[k] = _stats(c["outcome"][:n], c["time"][:n], c["first_contact"][:n],
                                c["phi_max"][:n] * a11)        # φ at a11 = 1
        out["frames"][f] = row
    return out


def price(files):
    """The price in the thesis's own terms: the insertion A's worst Vm over the thesis's
    velocity extremals (tool frame, the §5 motion at μ' = μ, as a run record computes it)
    beside the velocity-selected record's optimum."""
    from admlib.contact import analyse
    from admlib.geometry import Task
    from admlib.run import _entries
    from admlib.simulate.admittances import selected_record
    print("| task | insertion A: thesis worst Vm | velocity optimum | ratio |")
    print("| --- | --- | --- | --- |")
    for f in files:
        rec = json.load(open(f))
        task = Task.from_json(rec["task"])
        an = analyse(task)
        vm = max(e["vm"] for e in _entries(task, np.array(rec["result"]["admittance"]),
                                           an.velocity, True))
        _, vel = selected_record(task, "velocity")
        v0 = vel["result"]["vm_worst"]
        print(f"| {task.shape} AR {task.aspect_ratio:g} μ {task.mu:g} | {vm:.4f} | {v0:.4f} | "
              f"{vm / v0:.2f} |")


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--starts", type=int, default=1000)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--part", choices=("paired", "price", "all"), default="all")
    a = ap.parse_args()
    from admlib.paths import DATA_DIR
    files = sorted(glob.glob(str(DATA_DIR / "runs" / "*" / "insertion" / "*-both.json")))
    if a.part in ("price", "all"):
        price(files)
    if a.part == "price":
        return
    with ProcessPoolExecutor(a.workers) as ex:
        res = list(ex.map(_one, files, [a.starts] * len(files)))
    print("| task | frame | insertion A: assembled, median time from contact, peak φ | "
          "fastest alternative ≥ 99 %: kind, median time | insertion − fastest |")
    print("| --- | --- | --- | --- | --- |")
    slower = 0
    for r in res:
        for f, row in r["frames"].items():
            ins = row["insertion"]
            alts = [(v["tfc"], k) for k, v in row.items() if k != "insertion" and v["rate"] >= 0.99]
            fast = min(alts) if alts else None
            d = ins["tfc"] - fast[0] if fast else np.nan
            slower += bool(fast and d > TIME_TOL)
            sh, ar, mu = r["task"]
            print(f"| {sh} AR {ar:g} μ {mu:g} | {f} | {ins['rate']:.1%}, {ins['tfc']:.2f}, "
                  f"{ins['phi']:.3g} | " + (f"{fast[1]}, {fast[0]:.2f}" if fast else "none") +
                  f" | {d:+.2f} |")
    print(f"slower than the fastest ≥ 99 % alternative by more than {TIME_TOL}: {slower} of "
          f"{sum(len(r['frames']) for r in res)} task × frame cells")


if __name__ == "__main__":
    main()
