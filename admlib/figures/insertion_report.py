"""The tables and prose of the insertion chapter (notebooks/08-insertion.ipynb), as
Markdown computed from the rollouts (:mod:`admlib.figures.insertion_data`, whose names
are re-exported here so the chapter needs one import).  Times are in nominal-speed
units, lengths in peg widths W.
"""
from __future__ import annotations

import math

import numpy as np

from ..simulate.core import OUTCOMES
from .insertion_data import (NAMES, PATH_AR, PATH_MU, SMOKE_AR, SMOKE_STARTS, MonteCarlo,
                             excursions, failures, load, rcc_sensitivity, speed_table,
                             strip_starts)

__all__ = ["SMOKE_AR", "SMOKE_STARTS", "PATH_AR", "PATH_MU", "NAMES", "MonteCarlo", "load",
           "speed_table", "failures", "excursions", "strip_starts", "rcc_sensitivity",
           "setting_markdown", "success_markdown", "speed_markdown", "force_markdown",
           "failures_markdown", "excursions_markdown", "rcc_markdown", "verdict_markdown"]


def _f(v, d=2):
    return "—" if v is None or (isinstance(v, float) and not math.isfinite(v)) else f"{v:.{d}f}"


def _pct(v):
    return "—" if v is None else f"{100 * v:.1f} %"


def success_markdown(mc: MonteCarlo) -> str:
    """Assembled share per task and admittance, and the best kind per task."""
    kinds = mc.kinds
    head = "| task | " + " | ".join(NAMES[k] for k in kinds) + " |"
    lines = [head, "|" + " --- |" * (len(kinds) + 1)]
    best = {k: 0 for k in kinds}
    for t in mc.tasks():
        rates = {k: mc.row(*t, k)["success_rate"] for k in kinds if mc.has(*t, k)}
        top = max(rates.values())
        for k, v in rates.items():
            best[k] += v >= top - 1e-12
        lines.append(f"| {t[0]} AR {t[1]:g} μ {t[2]:g} | " + " | ".join(
            (f"**{_pct(rates[k])}**" if rates.get(k, -1) >= top - 1e-12 else _pct(rates.get(k)))
            for k in kinds) + " |")
    n = len(mc.tasks())
    s = ", ".join(f"{NAMES[k]} on {best[k]}" for k in kinds)
    return "\n".join(lines) + f"\n\nHighest assembled share (ties counted for each) of {n} tasks: {s}.\n"


def speed_markdown(mc: MonteCarlo) -> str:
    T = speed_table(mc)
    lines = ["| task | worst Vm vel / fric | time median vel / fric | time p95 vel / fric | "
             "from contact median vel / fric | from contact p95 vel / fric | paired: vel faster / slower |",
             "| --- | --- | --- | --- | --- | --- | --- |"]
    for r in T:
        s, a, m = r["task"]
        lines.append(
            f"| {s} AR {a:g} μ {m:g} | {_f(r['vm_velocity'], 3)} / {_f(r['vm_friction'], 3)} | "
            f"{_f(r['time_median_velocity'])} / {_f(r['time_median_friction'])} | "
            f"{_f(r['time_p95_velocity'])} / {_f(r['time_p95_friction'])} | "
            f"{_f(r['time_from_contact_median_velocity'])} / {_f(r['time_from_contact_median_friction'])} | "
            f"{_f(r['time_from_contact_p95_velocity'])} / {_f(r['time_from_contact_p95_friction'])} | "
            f"{_pct(r['velocity_faster'])} / {_pct(r['velocity_slower'])} of {r['paired']} |")
    ok = [r for r in T if None not in (r["time_from_contact_median_velocity"],
                                       r["time_from_contact_median_friction"])]
    lower_vm = [r for r in ok if r["vm_velocity"] is not None and r["vm_friction"] is not None
                and r["vm_velocity"] < r["vm_friction"] - 1e-9]
    fm = sum(r["time_from_contact_median_velocity"] < r["time_from_contact_median_friction"] for r in ok)
    fp = sum(r["time_from_contact_p95_velocity"] < r["time_from_contact_p95_friction"] for r in ok)
    tm = sum(r["time_median_velocity"] < r["time_median_friction"] for r in ok)
    tp = sum(r["time_p95_velocity"] < r["time_p95_friction"] for r in ok)
    lv = sum(r["time_from_contact_median_velocity"] < r["time_from_contact_median_friction"]
             for r in lower_vm)
    gains = [r["time_from_contact_median_velocity"] / r["time_from_contact_median_friction"] - 1
             for r in ok if r["time_from_contact_median_friction"]]
    pv = [r["velocity_faster"] for r in T if r["velocity_faster"] is not None]
    txt = (f"\n\nOf {len(ok)} tasks, the velocity-selected A has the smaller median time from "
           f"the start on {tm} and the smaller 95th percentile on {tp}; from the first contact "
           f"(the fair comparison: the free fall is the same) the smaller median on {fm} and the "
           f"smaller 95th percentile on {fp}. Its worst Vm at the task's μ is lower than the "
           f"friction-selected A's on {len(lower_vm)} tasks, and on {lv} of those it also has "
           f"the smaller median time from contact.")
    if gains:
        txt += (f" Against the friction-selected A, the velocity-selected A's median time from "
                f"contact differs by {100 * np.median(gains):+.1f} % (median over tasks; range "
                f"{100 * min(gains):+.1f} % to {100 * max(gains):+.1f} %; negative: faster).")
    if pv:
        ps = [r["velocity_slower"] for r in T if r["velocity_slower"] is not None]
        txt += (f" Start by start, the velocity-selected A is the faster one from contact on "
                f"{100 * np.median(pv):.1f} % of the paired starts of the median task "
                f"(from {100 * min(pv):.1f} % to {100 * max(pv):.1f} % over tasks) and the "
                f"slower one on {100 * np.median(ps):.1f} % (the rest: equal times).")
    return "\n".join(lines) + txt + "\n"


def force_markdown(mc: MonteCarlo) -> str:
    """Peak contact force φ per admittance: median and 95th percentile of the per-path
    peak, pooled over the tasks of each μ, and the largest."""
    lines = ["| μ | " + " | ".join(f"{NAMES[k]} median / p95 / max" for k in mc.kinds) + " |",
             "|" + " --- |" * (len(mc.kinds) + 1)]
    med = {}
    for mu in mc.mus:
        cells = []
        for k in mc.kinds:
            x = np.concatenate([mc.cols(*t, k)["phi_max"] for t in mc.tasks()
                                if t[2] == mu and mc.has(*t, k)])
            med[(mu, k)] = float(np.median(x))
            cells.append(f"{np.median(x):.3g} / {np.percentile(x, 95):.3g} / {x.max():.3g}")
        lines.append(f"| {mu:g} | " + " | ".join(cells) + " |")
    low = {mu: min(mc.kinds, key=lambda k: med[(mu, k)]) for mu in mc.mus}
    txt = "; ".join(f"at μ {mu:g} the {NAMES[low[mu]]} A has the lowest median peak force "
                    f"({med[(mu, low[mu])]:.3g})" for mu in mc.mus)
    if "velocity" in mc.kinds and "friction" in mc.kinds:
        vf = [(t, mc.row(*t, "velocity")["force_median"], mc.row(*t, "friction")["force_median"])
              for t in mc.tasks() if mc.has(*t, "velocity") and mc.has(*t, "friction")]
        n = sum(v < f for _, v, f in vf)
        txt += (f". Per task, the velocity-selected A's median peak force is below the "
                f"friction-selected A's on {n} of {len(vf)} tasks")
    return "\n".join(lines) + "\n\n" + txt[0].upper() + txt[1:] + ".\n"


def setting_markdown(mc: MonteCarlo) -> str:
    """The size of the set, its settings, and the starts that leave before any contact."""
    rows = mc.rows()
    n = sum(r["starts"] for r in rows)
    wall = sum(d["provenance"]["elapsed_s"] for d in mc.docs.values())
    st = next(iter(mc.docs.values()))["settings"]
    free = []
    for t in mc.tasks():
        c = mc.cols(*t, mc.kinds[0])
        free.append(int(np.sum((c["outcome"] == OUTCOMES.index("out_of_bounds"))
                               & ~np.isfinite(c["first_contact"]))))
    return (f"{n:,} rollouts ({rows[0]['starts']:,} per task and admittance), simulated in "
            f"{wall / 60:.1f} CPU minutes; time step {st['dt']:g}, stall window "
            f"{st['stall_window']:g}, out_of_bounds past {math.degrees(st['oob_theta']):.0f}° of "
            f"tilt. The nominal motion runs along the peg's axis, so a tilted start drifts "
            f"sideways as it falls: {sum(free)} starts over all tasks ({min(free)} to {max(free)} "
            f"per task, the same for every admittance) pass the chamfer's outer edge before "
            f"any contact and end out_of_bounds.")


def failures_markdown(mc: MonteCarlo) -> str:
    F = failures(mc, places=True)
    cert = {k: sum(mc.certified(*t, k) for t in mc.tasks() if mc.has(*t, k))
            for k in ("velocity", "friction") if k in mc.kinds}
    n = {k: sum(mc.row(*t, k)["starts"] for t in mc.tasks() if mc.has(*t, k) and mc.certified(*t, k))
         for k in cert}
    lines = [f"Certified: the velocity-selected A on {cert.get('velocity', 0)} tasks and the "
             f"friction-selected A on {cert.get('friction', 0)} of {len(mc.tasks())}."]
    for k in cert:
        f = [x for x in F if x["kind"] == k]
        inb = [x for x in f if not x["left"]]
        lines.append(f"- {NAMES[k]}: {len(f)} of {n[k]} paths failed "
                     f"({_pct(len(f) / n[k]) if n[k] else '—'}); inside the bounds all the way: "
                     f"{len(inb)}; after leaving them: {len(f) - len(inb)}.")
        why = {}
        for x in f:
            key = (x["outcome"], x["reason"] or "—", x["left"], x["place"])
            why[key] = why.get(key, 0) + 1
        for (o, r, left, place), c in sorted(why.items(), key=lambda kv: -kv[1]):
            lines.append(f"  - {c} × {o} ({r}) {place}, "
                         f"{'after leaving' if left else 'inside'} the bounds")
    return "\n".join(lines) + "\n"


def excursions_markdown(mc: MonteCarlo) -> str:
    E = excursions(mc)
    lines = ["| admittance | paths | left the bounds | by θ | by x_T | peak θ p95 / max of those [°] |",
             "| --- | --- | --- | --- | --- | --- |"]
    for k in mc.kinds:
        e = [x for x in E if x["kind"] == k]
        n = sum(x["n"] for x in e)
        w = lambda f: sum(x[f] * x["n"] for x in e) / n
        p95 = [x["theta_p95"] for x in e if x["theta_p95"] is not None]
        mx = [x["theta_max"] for x in e if x["theta_max"] is not None]
        lines.append(f"| {NAMES[k]} | {n} | {_pct(w('left'))} | {_pct(w('by_theta'))} | "
                     f"{_pct(w('by_x'))} | {_f(max(p95) if p95 else None, 1)} / "
                     f"{_f(max(mx) if mx else None, 1)} |")
    return "\n".join(lines) + "\n"


def rcc_markdown(rows) -> str:
    lab = {"W": "a_θ = a_x/W²", "sqrtWL": "a_θ = a_x/(W·L)", "L": "a_θ = a_x/L²"}
    ratios = list(dict.fromkeys(r["ratio"] for r in rows))
    lines = ["| task | " + " | ".join(f"{lab[r]}: assembled / jammed" for r in ratios) + " |",
             "|" + " --- |" * (len(ratios) + 1)]
    for key in dict.fromkeys((r["shape"], r["ar"]) for r in rows):
        cells = [next(x for x in rows if (x["shape"], x["ar"], x["ratio"]) == (*key, r)) for r in ratios]
        lines.append(f"| {key[0]} AR {key[1]:g} ({cells[0]['n']} starts) | " + " | ".join(
            f"{_pct(c['assembled'])} / {_pct(c['jammed'])}" for c in cells) + " |")
    spread = {}
    for r in rows:
        spread.setdefault((r["shape"], r["ar"]), []).append(r["assembled"])
    big = max(spread.items(), key=lambda kv: max(kv[1]) - min(kv[1]))
    return ("\n".join(lines) + f"\n\nThe largest spread over the three conventions: {big[0][0]} "
            f"AR {big[0][1]:g}, assembled {_pct(min(big[1]))} to {_pct(max(big[1]))}.\n")


def verdict_markdown(mc: MonteCarlo) -> str:
    """The chapter's answers in four lines, each computed from the rollouts."""
    T = [r for r in speed_table(mc) if None not in (r["time_from_contact_median_velocity"],
                                                      r["time_from_contact_median_friction"])]
    fm = sum(r["time_from_contact_median_velocity"] < r["time_from_contact_median_friction"] for r in T)
    fp = sum(r["time_from_contact_p95_velocity"] < r["time_from_contact_p95_friction"] for r in T)
    cert = [t for t in mc.tasks() if mc.has(*t, "velocity") and mc.certified(*t, "velocity")]
    fib = {t: mc.row(*t, "velocity")["failed_in_bounds"] for t in cert}
    bad = [f"{t[0]} AR {t[1]:g} μ {t[2]:g} ({n})" for t, n in fib.items() if n]
    succ = {k: np.mean([mc.row(*t, k)["success_rate"] for t in mc.tasks() if mc.has(*t, k)])
            for k in mc.kinds}
    E = excursions(mc)
    left = {k: sum(x["left"] * x["n"] for x in E if x["kind"] == k)
            / max(sum(x["n"] for x in E if x["kind"] == k), 1) for k in mc.kinds}
    out = [f"- **Does the peg go in?** Mean assembled share over the {len(mc.tasks())} tasks: "
           + ", ".join(f"{NAMES[k]} {_pct(succ[k])}" for k in mc.kinds) + "."]
    if T:
        per = []
        for shape in mc.shapes:
            ts = [r for r in T if r["task"][0] == shape]
            per.append(f"{shape} {sum(r['time_from_contact_median_velocity'] < r['time_from_contact_median_friction'] for r in ts)}"
                       f"/{sum(r['time_from_contact_p95_velocity'] < r['time_from_contact_p95_friction'] for r in ts)}"
                       f" of {len(ts)}")
        out.append(f"- **Faster?** From the first contact, the velocity-selected A has the smaller "
                   f"median insertion time on {fm} of {len(T)} tasks and the smaller 95th "
                   f"percentile on {fp} (median/p95 per shape: {', '.join(per)}): the better "
                   f"worst-case Vm does {'not ' if fm <= len(T) / 2 else ''}give faster "
                   f"insertions on most tasks.")
    out.append(f"- **Certified velocity-selected A, failures inside the bounds** "
               f"(`failed_in_bounds`): {sum(fib.values())} over the {len(cert)} tasks where it "
               f"is certified" + (f": {', '.join(bad)}. By the issue's criterion each is a "
                                  f"configuration the certification missed, unless the "
                                  f"simulator's stop is wrong; the reasons are in Fig 8.12 "
                                  f"(\"events without progress\" is the simulator giving up after "
                                  f"20 zero-length event steps in a row)." if bad else "."))
    out.append("- **Leaving the bounds:** " + ", ".join(
        f"{NAMES[k]} {_pct(left[k])}" for k in mc.kinds) + " of the paths leave the certified "
        "bounds on the way (Fig 8.13).")
    return "\n".join(out) + "\n"
