"""The tables and prose of the insertion chapter (notebooks/08-insertion.ipynb), as
Markdown computed from the rollouts (:mod:`admlib.figures.insertion_data`) through the
statistics of :mod:`admlib.figures.insertion_stats`; the data module's names are
re-exported here so the chapter needs one import.  Times are in nominal-speed units (W
of nominal travel) from the first contact, lengths in peg widths W, φ in the units of
t = t0 + A·W·φ with a11 = 1 (docs/theory.md §1, §5, §9).  Every number in the text is
computed; nothing is typed in.
"""
from __future__ import annotations

import math

import numpy as np

from ..simulate.admittances import RCC_DEVICE, RCC_WIDTH_MM, rcc_ratio
from ..simulate.core import JAM_CAUSES, OUTCOMES
from .insertion_data import (ENGINE_NAMES, FRAME_NAMES, NAMES, PATH_AR, PATH_MU, SMOKE_AR,
                             SMOKE_STARTS, MonteCarlo, excursions, failures, load,
                             rcc_sensitivity, strip_starts)
from .insertion_stats import (CAUSES, WHY, agreement_table, jam_table, paired_table, task_table)

__all__ = ["SMOKE_AR", "SMOKE_STARTS", "PATH_AR", "PATH_MU", "NAMES", "MonteCarlo", "load",
           "failures", "excursions", "strip_starts", "rcc_sensitivity", "AGREE", "ALPHA",
           "setting_markdown", "success_markdown", "paired_markdown", "agreement_markdown",
           "jam_markdown", "no_progress", "force_markdown", "failures_markdown", "excursions_markdown",
           "rcc_markdown", "tuned_markdown", "verdict_markdown"]

AGREE = 0.02        # the engines agree on a cell when ≤ 2 % of its shared starts end differently
ALPHA = 0.05        # a paired difference is called significant below this exact McNemar p


def _f(v, d=2):
    return "—" if v is None or (isinstance(v, float) and not math.isfinite(v)) else f"{v:.{d}f}"


def _pct(v, d=1):
    return "—" if v is None or (isinstance(v, float) and math.isnan(v)) else f"{100 * v:.{d}f} %"


def _cap(s):
    return s[:1].upper() + s[1:]


def _task(t):
    return f"{t[0]} AR {t[1]:g} μ {t[2]:g}"


def _p(p):
    return f"{p:.2g}" if p >= 1e-4 else "< 1e-4"


def setting_markdown(mc: MonteCarlo) -> str:
    """The size of the set, its engines, frames, starts and settings."""
    n = {e: sum(d["starts"]["n"] for k, d in mc.docs.items() if k[5] == e) for e in mc.engines}
    per = {e: sorted({d["starts"]["n"] for k, d in mc.docs.items() if k[5] == e}) for e in mc.engines}
    wall = {e: sum(d["provenance"]["elapsed_s"] for k, d in mc.docs.items() if k[5] == e)
            for e in mc.engines}
    d0 = next(d for k, d in mc.docs.items() if k[5] == "quasistatic") if "quasistatic" in n \
        else next(iter(mc.docs.values()))
    s, st = d0["starts"], d0["settings"]
    rep = [t for t in mc.tasks() if mc.reproducible(*t)]     # and the files of each pair
    rho = rcc_ratio(RCC_DEVICE["lateral_n_per_mm"], RCC_DEVICE["cocking_nm_per_rad"], RCC_WIDTH_MM)
    parts = [f"{n[e]:,} {ENGINE_NAMES[e]} rollouts ({' or '.join(f'{x:,}' for x in per[e])} "
             f"starts per file, {wall[e] / 60:.1f} CPU minutes)" for e in mc.engines]
    return (f"{len(mc)} rollout files: {len(mc.tasks())} tasks × {len(mc.kinds)} admittances "
            f"({', '.join(NAMES[k] for k in mc.kinds)}) × {len(mc.frames)} nominal frames "
            f"({', '.join(mc.frames)}) × {len(mc.engines)} engine{'s' if len(mc.engines) > 1 else ''}; " + "; ".join(parts) + ". "
            f"Starts: protocol `{s['protocol']}`, the peg's lowest point {s.get('gap', 0):g} W "
            f"above the fixed part, x_T and θ uniform over the bounds, seed {s['seed']}; the "
            f"files of a task hold the first n of the same starts (checked by digest), so every "
            f"comparison below is paired. " + ("" if len(rep) == len(mc.tasks()) else
            f"The current start protocol redraws the starts of {len(rep)} of {len(mc.tasks())} "
            f"tasks; the files of the other {len(mc.tasks()) - len(rep)} pair row by row (the same "
            "count and digest), but their paths cannot be re-simulated, and the path figures "
            "leave them out. ")
            + f"Quasi-static settings: time step {st['dt']:g}, stall "
            f"window {st['stall_window']:g}, out_of_bounds past "
            f"{math.degrees(st['oob_theta']):.0f}° of tilt. RCC: {RCC_DEVICE['name']}, lateral "
            f"{RCC_DEVICE['lateral_n_per_mm']:g} N/mm, cocking {RCC_DEVICE['cocking_nm_per_rad']:g} "
            f"N·m/rad, so ρ = K_θ/(K_x·W²) = {rho:.1f} at W = {RCC_WIDTH_MM:g} mm.\n")


def success_markdown(mc: MonteCarlo, frame: str) -> str:
    """Per task and admittance in one nominal frame, for each engine: assembled share
    with its 95 % Wilson interval, median time from first contact, peak force median /
    p95; the best kind per task (quasi-static) counted."""
    T = [r for r in task_table(mc) if r["frame"] == frame]
    cell = {(r["task"], r["kind"], r["engine"]): r for r in T}
    head = "| task | admittance | " + " | ".join(
        f"{ENGINE_NAMES[e]}: assembled [95 % CI] | time from contact, median | φ median / p95"
        for e in mc.engines) + " |"
    lines = [head, "|" + " --- |" * (2 + 3 * len(mc.engines))]
    best = {k: 0 for k in mc.kinds}
    for t in mc.tasks():
        rates = {k: cell[(t, k, "quasistatic")]["rate"] for k in mc.kinds
                 if (t, k, "quasistatic") in cell}
        for k in mc.kinds:
            if not any((t, k, e) in cell for e in mc.engines):
                continue
            cs = []
            for e in mc.engines:
                r = cell.get((t, k, e))
                cs.append("— | — | —" if r is None else
                          f"{r['assembled']}/{r['n']} = {_pct(r['rate'])} [{_pct(r['ci'][0])}, "
                          f"{_pct(r['ci'][1])}] | {_f(r['tfc_median'])} | "
                          f"{_f(r['phi_median'], 3)} / {_f(r['phi_p95'], 3)}")
            lines.append(f"| {_task(t)} | {NAMES[k]} | " + " | ".join(cs) + " |")
        if rates:
            top = max(rates.values())
            for k, v in rates.items():
                best[k] += v >= top - 1e-12
    s = ", ".join(f"{NAMES[k]} on {best[k]}" for k in mc.kinds)
    return ("\n".join(lines) + f"\n\n{FRAME_NAMES[frame].capitalize()}, quasi-static: the highest "
            f"assembled share (ties counted for each) of {len(mc.tasks())} tasks goes to {s}.\n")


def paired_markdown(mc: MonteCarlo, engine: str = "quasistatic") -> str:
    """The velocity-selected A against each other kind on the same starts: per task and
    frame the starts only one of the two assembles, with the exact McNemar p; then where
    the velocity-selected A loses, where it wins, and where the data cannot tell."""
    P = [r for r in paired_table(mc) if r["engine"] == engine]
    if not P:
        return f"No {ENGINE_NAMES[engine]} pair of the velocity-selected A and another kind.\n"
    others = [k for k in mc.kinds if k != "velocity" and any(r["kind"] == k for r in P)]
    cell = {(r["task"], r["frame"], r["kind"]): r for r in P}
    lines = ["| task | frame | " + " | ".join(f"vs {NAMES[k]}: only velocity / only {NAMES[k]} (p)"
                                              for k in others) + " |",
             "|" + " --- |" * (2 + len(others))]
    for t in mc.tasks():
        for f in mc.frames:
            cs = [cell.get((t, f, k)) for k in others]
            if all(c is None for c in cs):
                continue
            lines.append(f"| {_task(t)} | {f} | " + " | ".join(
                "—" if c is None else f"{c['only_a']} / {c['only_b']} ({_p(c['p'])})" for c in cs) + " |")
    txt = []
    for k in others:
        rs = [r for r in P if r["kind"] == k]
        lose = [r for r in rs if r["p"] < ALPHA and r["only_b"] > r["only_a"]]
        win = [r for r in rs if r["p"] < ALPHA and r["only_a"] > r["only_b"]]
        item = (f"- Against the {NAMES[k]} A, over {len(rs)} task × frame cells of "
                f"{max(r['n'] for r in rs):,} paired starts at most: the velocity-selected A assembles "
                f"significantly fewer (p < {ALPHA:g}) on {len(lose)}, significantly more on "
                f"{len(win)}, and neither on {len(rs) - len(lose) - len(win)}.")
        if lose:
            worst = sorted(lose, key=lambda r: r["only_a"] - r["only_b"])[:6]
            item += " It loses most on " + "; ".join(
                f"{_task(r['task'])} {r['frame']} ({r['only_b']} starts only the {NAMES[k]} A "
                f"assembles, {r['only_a']} the other way)" for r in worst) + "."
        if win:
            best = sorted(win, key=lambda r: r["only_b"] - r["only_a"])[:6]
            item += " It wins most on " + "; ".join(
                f"{_task(r['task'])} {r['frame']} ({r['only_a']} starts only it assembles, "
                f"{r['only_b']} the other way)" for r in best) + "."
        txt.append(item)
    return ("\n".join(lines) + f"\n\n{_cap(ENGINE_NAMES[engine])}; p: two-sided exact McNemar.\n\n"
            + "\n".join(txt) + "\n")


def _cause_text(causes, top=3):
    items = list(causes.items())
    out = "; ".join(f"{c} × quasi-static {a} / MuJoCo {b}" for (a, b), c in items[:top])
    return out + (f"; {sum(c for _, c in items[top:])} other" if len(items) > top else "")


def agreement_markdown(mc: MonteCarlo) -> str:
    """The engines start by start: per task, admittance and frame the share of the
    shared starts whose outcome differs (and whose assembled-or-not differs); every
    cell above :data:`AGREE` listed with the causes, computed from both files."""
    G = agreement_table(mc)
    if not G:
        return "No task was run by both engines.\n"
    big = [g for g in G if g["differ_outcome"] > AGREE * g["n"]]
    share = np.array([g["differ_outcome"] / g["n"] for g in G])
    sa = np.array([g["differ_assembled"] / g["n"] for g in G])
    sc = np.array([g["differ_class"] / g["n"] for g in G])
    n_sh = sum(g["n"] for g in G)
    head = (f"Of {len(G)} task × admittance × frame cells ({n_sh:,} shared starts), "
            f"{len(G) - len(big)} meet the criterion (at most {_pct(AGREE, 0)} of the shared "
            f"starts end with another outcome) and {len(big)} do not. The share that ends "
            f"differently has median {_pct(np.median(share))} and maximum {_pct(share.max())} "
            f"over the cells; counting only assembled or not, median {_pct(np.median(sa))}, "
            f"maximum {_pct(sa.max())}; counting a jam's cause as well, median "
            f"{_pct(np.median(sc))}, maximum {_pct(sc.max())}, and "
            f"{sum(g['differ_class'] > AGREE * g['n'] for g in G)} cells above "
            f"{_pct(AGREE, 0)}. Over all cells, {sum(g['differ_outcome'] for g in G):,} "
            f"starts end differently, {sum(g['ambiguous_differ'] for g in G):,} of them after an "
            f"ambiguous quasi-static event.\n")
    if not big:
        return head
    lines = ["| task | admittance | frame | differ / shared | assembled-or-not differs | outcomes "
             "(quasi-static outcome (final branch) / MuJoCo outcome) | why (classes below) |",
             "| --- | --- | --- | --- | --- | --- | --- |"]
    for g in sorted(big, key=lambda g: -g["differ_outcome"] / g["n"]):
        why = ", ".join(f"{k} {v}" for k, v in sorted(g["why"].items(), key=lambda kv: -kv[1]))
        lines.append(f"| {_task(g['task'])} | {NAMES[g['kind']]} | {g['frame']} | "
                     f"{g['differ_outcome']}/{g['n']} = {_pct(g['differ_outcome'] / g['n'])} | "
                     f"{_pct(g['differ_assembled'] / g['n'])} | {_cause_text(g['causes'])} | {why} |")
    tot: dict = {}
    for g in G:
        for key, c in g["causes"].items():
            tot[key] = tot.get(key, 0) + c
    why_tot = {k: sum(g["why"].get(k, 0) for g in G) for k in WHY}
    n_diff = sum(why_tot.values())
    pen = np.concatenate([np.asarray(g["soft_move_penetration"], float) for g in G] + [np.zeros(0)])
    cls = "\n".join(f"- **{k}** ({why_tot[k]:,} starts, {_pct(why_tot[k] / n_diff)}): {WHY[k]}."
                    for k in WHY if why_tot[k])
    pen_txt = (f" On the `soft_move` and `soft_marginal` starts MuJoCo's largest depth has median {_f(np.median(pen), 3)} W "
               f"(range {_f(pen.min(), 3)}–{_f(pen.max(), 3)} W)." if len(pen) else "")
    return (head + "\n" + "\n".join(lines) + "\n\nThe outcomes over every cell, most frequent "
            "first: " + _cause_text(dict(sorted(tot.items(), key=lambda kv: -kv[1])), 5) + ".\n\n"
            f"Why the {n_diff:,} differing starts differ, each class computed from the two files "
            "(`admlib.figures.insertion_stats.why_differ`):\n\n" + cls + "\n" + pen_txt + "\n")


def jam_markdown(mc: MonteCarlo) -> str:
    """Jam causes, the other failures and the ambiguous paths per admittance, frame and
    engine, summed over the tasks."""
    J = jam_table(mc)
    causes = [c for c in CAUSES if any(r[c] for r in J)] or ["rest"]
    fails = [o for o in OUTCOMES if o not in ("assembled", "jammed")]
    lines = ["| engine | frame | admittance | paths | " + " | ".join(
        f"jammed: {CAUSES[c]}" for c in causes) + " | " + " | ".join(fails)
        + " | with an ambiguous event |", "|" + " --- |" * (5 + len(causes) + len(fails))]
    for r in J:
        lines.append(f"| {ENGINE_NAMES[r['engine']]} | {r['frame']} | {NAMES[r['kind']]} | "
                     f"{r['n']:,} | " + " | ".join(str(r[c]) for c in causes) + " | "
                     + " | ".join(str(r[o]) for o in fails) + f" | {r['ambiguous']} |")
    qs = [r for r in J if r["engine"] == "quasistatic"]
    jam = sum(r["jammed"] for r in qs)
    txt = (f"\n\nQuasi-static, over every admittance and frame: {jam:,} jammed paths, "
           + ", ".join(f"{sum(r[c] for r in qs):,} {CAUSES[c]}" for c in CAUSES if c != "one_rest")
           + f"; {sum(r['ambiguous'] for r in qs):,} of {sum(r['n'] for r in qs):,} paths met an "
           "event where the Coulomb problem had several answers and took the pessimistic one.")
    stuck = no_progress(mc)
    if stuck:
        txt += (f" Every jam by events without progress ({len(stuck)}): " + "; ".join(
            f"{_task(x['task'])} {NAMES[x['kind']]} {x['frame']} start {x['start']} (last state "
            f"{x['last_state']}, branch {x['branch'] or '—'}, {x['events']} events"
            f"{', ambiguous' if x['ambiguous'] else ''})" for x in stuck) + ".")
    return "\n".join(lines) + txt + "\n"


def no_progress(mc: MonteCarlo) -> list[dict]:
    """Every quasi-static path jammed by events without progress (a defect of the event
    logic): task, kind, frame, start, last state, final branch, events, ambiguous."""
    out = []
    for k in sorted(mc.docs, key=lambda k: (mc.tasks().index(k[:3]), mc.kinds.index(k[3]), k[4])):
        if k[5] != "quasistatic":
            continue
        c = mc.cols(*k[:4], frame=k[4])
        bad = (c["outcome"] == OUTCOMES.index("jammed")) & (c["reason_text"] == JAM_CAUSES["no_progress"])
        for j in np.nonzero(bad)[0]:
            out.append({"task": k[:3], "kind": k[3], "frame": k[4], "start": int(j),
                        "last_state": c["last_state_text"][j], "branch": c["branch_text"][j],
                        "events": int(c["events"][j]), "ambiguous": bool(c["ambiguous"][j])})
    return out


def force_markdown(mc: MonteCarlo, engine: str = "quasistatic") -> str:
    """The per-path peak contact force φ per admittance and frame, pooled over the
    tasks of each μ: median / p95 / max; the lowest median named."""
    if engine not in mc.engines:
        return f"No {ENGINE_NAMES[engine]} rollouts in this set.\n"
    lines = ["| μ | frame | " + " | ".join(f"{NAMES[k]} median / p95 / max" for k in mc.kinds) + " |",
             "|" + " --- |" * (len(mc.kinds) + 2)]
    low = []
    for mu in mc.mus:
        for f in mc.frames:
            cells, med = [], {}
            for k in mc.kinds:
                xs = [mc.cols(*t, k, f, engine)["phi_max"] for t in mc.tasks()
                      if t[2] == mu and mc.has(*t, k, f, engine)]
                if not xs:
                    cells.append("—")
                    continue
                x = np.concatenate(xs)
                med[k] = float(np.median(x))
                cells.append(f"{np.median(x):.3g} / {np.percentile(x, 95):.3g} / {x.max():.3g}")
            lines.append(f"| {mu:g} | {f} | " + " | ".join(cells) + " |")
            if med:
                k = min(med, key=med.get)
                low.append(f"at μ {mu:g} in the {f} frame the {NAMES[k]} A ({med[k]:.3g})")
    return ("\n".join(lines) + f"\n\n{_cap(ENGINE_NAMES[engine])}. The lowest median peak force: "
            + "; ".join(low) + ".\n")


def failures_markdown(mc: MonteCarlo) -> str:
    """The failed quasi-static tool-frame paths of the certified selected admittances,
    inside the bounds and after leaving them, grouped by outcome, reason and place."""
    F = failures(mc, places=True)
    kinds = [k for k in ("velocity", "friction") if k in mc.kinds]
    cert = {k: [t for t in mc.tasks() if mc.has(*t, k) and mc.certified(*t, k)] for k in kinds}
    lines = ["Certified (tool frame): " + ", ".join(f"the {NAMES[k]} A on {len(cert[k])}"
                                                    for k in kinds) + f" of {len(mc.tasks())} tasks."]
    for k in kinds:
        n = sum(mc.row(*t, k)["starts"] for t in cert[k])
        f = [x for x in F if x["kind"] == k]
        inb = [x for x in f if not x["left"]]
        lines.append(f"- {NAMES[k]}: {len(f):,} of {n:,} paths failed "
                     f"({_pct(len(f) / n) if n else '—'}); inside the bounds all the way: "
                     f"{len(inb):,}; after leaving them: {len(f) - len(inb):,}.")
        why: dict = {}
        for x in f:
            key = (x["outcome"], x["reason"] or "—", x["left"], x["place"])
            why[key] = why.get(key, 0) + 1
        for (o, r, left, place), c in sorted(why.items(), key=lambda kv: (-kv[1], kv[0])):
            lines.append(f"  - {c} × {o} ({r}) {place}, {'after leaving' if left else 'inside'} the bounds")
    return "\n".join(lines) + "\n"


def excursions_markdown(mc: MonteCarlo) -> str:
    """Per frame and admittance: the share of quasi-static paths that leave the
    certified bounds, by θ and by x_T, and how far in θ."""
    lines = ["| frame | admittance | paths | left the bounds | by θ | by x_T | peak θ p95 / max "
             "of those [°] |", "| --- | --- | --- | --- | --- | --- | --- |"]
    for f in mc.frames:
        E = excursions(mc, f)
        for k in mc.kinds:
            e = [x for x in E if x["kind"] == k]
            n = sum(x["n"] for x in e)
            if not n:
                continue
            p95 = [x["theta_p95"] for x in e if x["theta_p95"] is not None]
            mx = [x["theta_max"] for x in e if x["theta_max"] is not None]
            sh = {w: sum(x[w] * x["n"] for x in e) / n for w in ("left", "by_theta", "by_x")}
            lines.append(f"| {f} | {NAMES[k]} | {n} | {_pct(sh['left'])} | {_pct(sh['by_theta'])} | "
                         f"{_pct(sh['by_x'])} | {_f(max(p95) if p95 else None, 1)} / "
                         f"{_f(max(mx) if mx else None, 1)} |")
    return "\n".join(lines) + "\n"


def rcc_markdown(rows) -> str:
    """:func:`rcc_sensitivity` as a table: assembled of n per task, frame and angular
    ratio ρ; the largest spread over ρ named."""
    if not rows:
        return ("No RCC table: the set has no tuned RCC (whose tuning grid it would show) and "
                "no task whose starts the current protocol redraws (to simulate it on).\n")
    ratios = sorted(dict.fromkeys(r["ratio"] for r in rows))
    lines = ["| task | frame | " + " | ".join(f"ρ = {r:g}" for r in ratios) + " |",
             "|" + " --- |" * (len(ratios) + 2)]
    spread = {}
    for key in dict.fromkeys((r["shape"], r["ar"], r["mu"], r["frame"]) for r in rows):
        cells = {x["ratio"]: x for x in rows if (x["shape"], x["ar"], x["mu"], x["frame"]) == key}
        lines.append(f"| {_task(key[:3])} | {key[3]} | " + " | ".join(
            f"{cells[r]['assembled']}/{cells[r]['n']}" if r in cells else "—" for r in ratios) + " |")
        spread[key] = [c["assembled"] / c["n"] for c in cells.values()]
    big = max(spread.items(), key=lambda kv: max(kv[1]) - min(kv[1]))
    src = ", ".join(dict.fromkeys(r["source"] for r in rows))
    return ("\n".join(lines) + f"\n\nAssembled of the {src}. The largest spread over ρ: "
            f"{_task(big[0][:3])} ({big[0][3]} frame), {_pct(min(big[1]))} to {_pct(max(big[1]))}.\n")


def tuned_markdown(mc: MonteCarlo) -> str:
    """The tuned RCC's choice per task and frame, read from its files' tuning grids
    (success on the tuning starts, kept apart from the reported ones)."""
    rows = [(k, d["admittance"]["tuning"]) for k, d in mc.docs.items()
            if k[3] == "rcc-tuned" and k[5] == "quasistatic" and "tuning" in d["admittance"]]
    if not rows:
        return "No tuned-RCC rollouts in this set.\n"
    lines = ["| task | frame | chosen ρ | centre depth / L | tuning success (best / worst of the "
             "grid) | reported success |", "| --- | --- | --- | --- | --- | --- |"]
    for k, tu in sorted(rows, key=lambda kv: (mc.tasks().index(kv[0][:3]), kv[0][4])):
        g = tu["grid"]
        b = min(range(len(g)), key=lambda i: (-g[i]["success_rate"], g[i]["time_median"]
                                             if g[i]["time_median"] is not None else np.inf, i))
        r = mc.row(*k[:4], frame=k[4])
        lines.append(f"| {_task(k[:3])} | {k[4]} | {g[b]['ratio']:g} | {g[b]['depth']:g} | "
                     f"{_pct(g[b]['success_rate'])} / {_pct(min(x['success_rate'] for x in g))} "
                     f"of {tu['starts']} | {_pct(r['success_rate'])} of {r['starts']} |")
    return "\n".join(lines) + "\n"


def verdict_markdown(mc: MonteCarlo) -> str:
    """The chapter's answers, each computed from the rollouts."""
    T = task_table(mc)
    out = []
    for e in mc.engines:
        per = []
        for f in mc.frames:
            rs = {k: [r for r in T if (r["kind"], r["frame"], r["engine"]) == (k, f, e)] for k in mc.kinds}
            per.append(f"{f} frame: " + ", ".join(
                f"{NAMES[k]} {_pct(sum(r['assembled'] for r in v) / sum(r['n'] for r in v))}"
                for k, v in rs.items() if v))
        out.append(f"- **Does the peg go in? ({ENGINE_NAMES[e]}, assembled of all its paths)** "
                   + "; ".join(per) + ".")
    P = [r for r in paired_table(mc) if r["engine"] == "quasistatic"]
    if P:
        lose = [r for r in P if r["p"] < ALPHA and r["only_b"] > r["only_a"]]
        win = [r for r in P if r["p"] < ALPHA and r["only_a"] > r["only_b"]]
        by = {k: sum(r["kind"] == k for r in lose) for k in dict.fromkeys(r["kind"] for r in P)}
        out.append(f"- **The velocity-selected A against the others** (quasi-static, same starts, "
                   f"exact McNemar p < {ALPHA:g}): it loses on {len(lose)} and wins on {len(win)} of "
                   f"{len(P)} task × frame × admittance comparisons; losses " + ", ".join(
                       f"{n} against the {NAMES[k]} A" for k, n in by.items()) + ".")
    G = agreement_table(mc)
    if G:
        big = [g for g in G if g["differ_outcome"] > AGREE * g["n"]]
        big_a = [g for g in G if g["differ_assembled"] > AGREE * g["n"]]
        out.append(f"- **Do the engines agree?** {len(G) - len(big)} of {len(G)} task × admittance "
                   f"× frame cells have at most {_pct(AGREE, 0)} of their shared starts ending "
                   f"with another outcome; {len(big)} have more (listed above with their causes). "
                   f"Counting only assembled or not, {len(G) - len(big_a)} are within "
                   f"{_pct(AGREE, 0)} and {len(big_a)} are not.")
    else:
        out.append("- **Do the engines agree?** No task of this set was run by both engines.")
    J = [r for r in jam_table(mc) if r["engine"] == "quasistatic"]
    np_ = sum(r["no_progress"] for r in J)
    out.append(f"- **Jams** (quasi-static): {sum(r['jammed'] for r in J):,} of "
               f"{sum(r['n'] for r in J):,} paths; events without progress (a defect of the "
               f"simulator's event logic): {np_}.")
    return "\n".join(out) + "\n"
