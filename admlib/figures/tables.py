"""The chapters' comparison tables (docs/theory.md §12): the thesis's findings next to this
data set's, the contact-state lists, the optimality gap, the appendix medians."""
from __future__ import annotations

from collections import Counter

import numpy as np

from .base import MUS, NO2P_MU, SHAPES
from .findings import ycc_bands
from .runs import Runs, load_runs, tolerant

__all__ = ["THESIS", "THESIS_STATES", "comparison", "comparison_markdown", "states_markdown",
           "gap_markdown", "appendix_markdown"]

THESIS = {
    "rect": {"plateau": {0.3: "0.55", 0.5: "0.60 (0.65 in fig A.5)", 0.7: "0.75"},
             "dominating": "E3-V3, E7-V4 (chamfer bottom)",
             "discontinuity": "AR 1.2 (two-point states appear)",
             "a33": "small positive", "a13": "small negative", "a12_a23": "→ 0",
             "ycc": "moves down with AR, not at the peg bottom (not an RCC)"},
    "tri": {"plateau": {0.3: "≈ 0.27", 0.5: "≈ 0.27", 0.7: "≈ 0.27"},
            "dominating": "E3-V3, E6-V3", "discontinuity": "none reported",
            "a33": "≈ 0.4", "a13": "→ −0.5 (positive at small AR)", "a12_a23": "→ 0",
            "ycc": "moves down with AR"},
    "stake": {"plateau": {0.3: "noisy", 0.5: "noisy", 0.7: "noisy"},
              "dominating": "E3-V3, E8-V3", "discontinuity": "AR 3 (the shank appears)",
              "a33": "→ ≈ 0.1", "a13": "→ ≈ −0.1", "a12_a23": "→ 0",
              "ycc": "no downward trend"},
}

THESIS_STATES = {
    ("rect", 6.0): "V4-E2, V7-E4, E3-V3, E4-V3, E6-V4, E7-V4, V4-E2 E6-V4, V7-E4 E4-V3",
    ("tri", 3.0): "V4-E2, V6-E3, E3-V3, E4-V3, E5-V3, E6-V3, V4-E2 E5-V3, V6-E3 E4-V3 "
                  "(printed as E6-V4, a typo)",
    ("stake", 6.0): "includes V4-E1, V4-E2, V8-E3, V8-E4, E3-V3, E4-V2, E5-V3, E6-V3, E7-V4, "
                    "E8-V3, V4-E1 E6-V3, V8-E4 E5-V3",
}


def _long(T, frac_min=10.0):
    """Rows of the long pegs: AR ≥ 10, or the upper third of the available ARs."""
    ar = T["ar"]
    sel = ar >= frac_min
    if sel.sum() < 2:
        sel = ar >= np.quantile(ar, 2 / 3) if len(ar) else sel
    return sel


def _fmt_range(x):
    x = np.asarray(x, float)
    x = x[np.isfinite(x)]
    if not len(x):
        return "—"
    return f"{np.median(x):.3f} (range {x.min():.3f}–{x.max():.3f})"


def _jump(T):
    """Where the worst Vm peaks, and its largest jump between consecutive ARs above AR 1."""
    if len(T["ar"]) < 2:
        return "—"
    k0 = int(np.argmax(T["vm"]))
    sel = np.nonzero(T["ar"][:-1] >= 1.0)[0]
    out = f"peak Vm {T['vm'][k0]:.3f} at AR {T['ar'][k0]:g}"
    if len(sel):
        d = np.abs(np.diff(T["vm"]))
        k = sel[int(np.argmax(d[sel]))]
        out += (f"; largest step above AR 1: ΔVm = {d[k]:.3f} between AR {T['ar'][k]:g} "
                f"and {T['ar'][k + 1]:g}")
    return out


def _binds(runs: Runs, mu: float):
    """The first AR where the two-point constraints raise the worst Vm (default run above
    the no-two-point run by more than 1e-3)."""
    A, B = runs.table(mu), runs.table(mu, two_point=False)
    common = np.intersect1d(A["ar"], B["ar"])
    if not len(common):
        return "—"
    va = A["vm"][np.isin(A["ar"], common)]
    vb = B["vm"][np.isin(B["ar"], common)]
    up = np.nonzero(va > vb + 1e-3)[0]
    return (f"from AR {common[up[0]]:g} ({len(up)}/{len(common)} AR)" if len(up)
            else f"never ({len(common)} AR)")


def comparison(runs: Runs) -> dict:
    """Numbers of this data set for the docs/theory.md §12 comparison: plateaus, dominating
    states, discontinuities, components, optimality gap, certification, velocity vs
    friction."""
    s = runs.shape
    out = {}
    for mu in MUS:
        T = runs.table(mu)
        L = _long(T)
        out[f"plateau {mu}"] = _fmt_range(T["vm"][L])
        out[f"lb plateau {mu}"] = _fmt_range(T["lb"][L])
    T = runs.table(0.3)
    L = _long(T)
    doms = Counter()
    for mu in MUS:
        Tm = runs.table(mu)
        doms.update(Tm["dominating"][Tm["ar"] >= min(2.0, Tm["ar"].max())])
    tot = sum(doms.values()) or 1
    out["dominating"] = ", ".join(f"{k} ({100 * v / tot:.0f}%)" for k, v in doms.most_common(3))
    tp = T["ar"][T["two_point_states"]]
    out["two-point from"] = f"AR {tp.min():g}" if len(tp) else "none in range"
    out["jump"] = _jump(T)
    out["binds"] = _binds(runs, NO2P_MU[s][-1])
    for k in ("a33", "a13", "a12", "a23", "ycc"):
        out[k] = _fmt_range(T[k][L])
    allrows = [runs.table(mu) for mu in MUS]
    gaps = np.concatenate([x["gap"] for x in allrows])
    st = np.concatenate([x["status"] for x in allrows])
    viol = np.concatenate([x["violations"] for x in allrows])
    n = len(gaps)
    out["n"] = n
    out["gap<1e-6"] = f"{int(np.sum(gaps < 1e-6))}/{n}"
    out["gap median"] = f"{np.median(gaps):.2e}"
    out["optimal"] = f"{int(np.sum(st == 'optimal'))}/{n}"
    out["cert violations"] = f"{int(np.sum(viol > 0))}/{n} runs"
    F = runs.table(0.3, "friction")
    common = np.intersect1d(T["ar"], F["ar"])
    if len(common):
        v = T["vm"][np.isin(T["ar"], common)]
        f = F["vm"][np.isin(F["ar"], common)]
        out["vel<fric"] = f"{int(np.sum(v <= f + 1e-9))}/{len(common)} AR"
        out["fric mu_max"] = _fmt_range(F["mu_max"])
    else:
        out["vel<fric"] = out["fric mu_max"] = "—"
    bands = ycc_bands(T)
    if len(bands) >= 2:
        lo = min(bands, key=lambda b: b[2])
        out["ycc path"] = (f"median per AR band of 2: lowest {lo[2]:.2f} (AR {lo[0]:g}–{lo[1]:g}), "
                           f"last {bands[-1][2]:.2f} (AR {bands[-1][0]:g}–{bands[-1][1]:g})")
    else:
        out["ycc path"] = "—"
    out["lb all mu"] = all(c == out["lb plateau 0.3"] for c in (out[f"plateau {mu}"] for mu in MUS))
    L3 = [(runs.table(mu), _long(runs.table(mu))) for mu in MUS]
    out["long on bound"] = (f"{sum(int(np.sum(T_['gap'][L_] < 1e-6)) for T_, L_ in L3)}/"
                            f"{sum(int(L_.sum()) for _, L_ in L3)}")
    near_tip = np.abs(T["ycc"] + T["ar"]) < 0.1 * T["ar"]
    out["at peg bottom"] = f"{int(np.sum(near_tip))}/{len(T['ar'])} AR"
    return out


@tolerant("markdown")
def comparison_markdown(runs: Runs) -> str:
    """The side-by-side table: the thesis's findings (docs/theory.md §12, quoted) and this
    data set's."""
    s = runs.shape
    th = THESIS[s]
    c = comparison(runs)
    long = "AR ≥ 10" if not runs.smoke else "the longest smoke pegs"
    if c["lb all mu"]:
        # one row, not four equal ones: every long-peg run is on LB, which has no μ
        rows = [(f"worst Vm of the long pegs ({long}), μ {', '.join(f'{mu:g}' for mu in MUS)}: "
                 "median (range)",
                 "; ".join(f"{th['plateau'][mu]} (μ {mu:g})" for mu in MUS),
                 f"{c['plateau 0.3']} at every μ: the lower bound LB, which does not depend on "
                 f"μ (Vm − LB < 1e-6 at {c['long on bound']} long-peg runs)")]
    else:
        rows = [(f"worst Vm plateau, μ {mu} ({long})", th["plateau"][mu], c[f"plateau {mu}"])
                for mu in MUS]
        rows += [("lower bound LB, long pegs", "— (not computed)", c["lb plateau 0.3"])]
    rows += [
             ("dominating states (AR ≥ 2, all μ)", th["dominating"], c["dominating"]),
             ("discontinuity", th["discontinuity"],
              f"two-point states from {c['two-point from']}; μ 0.3: {c['jump']}; two-point "
              f"constraints raise Vm at μ {NO2P_MU[s][-1]} {c['binds']}"),
             ("a33, long pegs (μ 0.3)", th["a33"], c["a33"]),
             ("a13, long pegs (μ 0.3)", th["a13"], c["a13"]),
             ("a12, a23, long pegs (μ 0.3)", th["a12_a23"], f"a12 {c['a12']}; a23 {c['a23']}"),
             ("ycc (μ 0.3)", th["ycc"], f"{c['ycc']} for long pegs; {c['ycc path']}; "
                                        f"within 10% of the tip at {c['at peg bottom']}"),
             ("velocity A beats friction A at μ 0.3", "at every AR", c["vel<fric"]),
             ("friction optimisation μ_max", "up to ≈ 0.8 (Wiemer)", c["fric mu_max"]),
             ("optimality gap Vm − LB < 1e-6", "— (no bound)",
              f"{c['gap<1e-6']} runs (median {c['gap median']})"),
             ("status optimal (force-guided, certified)", "—",
              f"{c['optimal']} runs; certification violations in {c['cert violations']}")]
    lines = ["| quantity | thesis (docs/theory.md §12) | this data set |", "| --- | --- | --- |"]
    lines += [f"| {a} | {b} | {d} |" for a, b, d in rows]
    return "\n".join(lines)


def states_markdown() -> str:
    """The thesis's contact-state lists (docs/theory.md §4) against our exact enumeration,
    and the AR where two-point states first appear for the rectangular peg."""
    from ..contact import analyse
    from ..geometry import make_task
    lines = ["| task | thesis's states | our enumeration |", "| --- | --- | --- |"]
    for (shape, ar), th in THESIS_STATES.items():
        ids = analyse(make_task(shape, ar)).ids
        lines.append(f"| {shape}, AR {ar:g} | {th} | {', '.join(ids)} ({len(ids)} states) |")
    first = None
    for ar in np.arange(1.0, 1.31, 0.05):
        if any(" " in i for i in analyse(make_task("rect", float(ar))).ids):
            first = float(ar)
            break
    if first is None:
        raise ValueError("no two-point state for the rectangular peg between AR 1.00 and 1.30")
    lines.append(f"| rect, two-point states from | AR 1.2 (where L·sin 5° + cos 5° reaches the "
                 f"hole width 1.1) | AR {first:.2f} (first of 1.00, 1.05, …: a two-point state "
                 "needs a feasible configuration with both δ strictly inside their edges) |")
    return "\n".join(lines)


def gap_markdown(data_dir=None, **opts) -> str:
    """Per shape and μ: runs, optimality gap Vm − LB, status, certification (chapter 2).
    ``opts`` go to :func:`load_runs`; in allow-missing mode a kind of run not cached has
    no row."""
    lines = ["| shape | objective, μ | runs | gap < 1e-6 | median gap | largest gap | optimal | "
             "certification violations |", "| --- | --- | --- | --- | --- | --- | --- | --- |"]
    for s in SHAPES:
        runs = load_runs(s, data_dir, **opts)
        for obj, mu in [("velocity", m) for m in MUS] + [("friction", 0.3)]:
            if not runs.has(mu, obj):
                continue
            T = runs.table(mu, obj)
            g = T["gap"]
            lines.append(f"| {s} | {obj}, {mu:g} | {len(T['ar'])} | {int(np.sum(g < 1e-6))} | "
                         f"{np.median(g):.1e} | {g.max():.3f} (AR {T['ar'][np.argmax(g)]:g}) | "
                         f"{int(np.sum(T['status'] == 'optimal'))} | "
                         f"{int(np.sum(T['violations'] > 0))} |")
    return "\n".join(lines)


def appendix_markdown(runs_by_shape: dict) -> str:
    """Long-peg medians of a22, worst Vm, LB and ycc per shape and μ (appendices A–C); a
    kind of run not cached (allow-missing mode) has no row."""
    lines = ["| shape | μ | a22 | worst Vm | LB | ycc / W | thesis's caption (Vm) |",
             "| --- | --- | --- | --- | --- | --- | --- |"]
    cap = {"rect": {0.3: "→ 0.55", 0.5: "→ 0.65", 0.7: "→ 0.75"},
           "tri": {0.3: "→ 0.55*", 0.5: "→ 0.65*", 0.7: "→ 0.75*"},
           "stake": {0.3: "—", 0.5: "—", 0.7: "—"}}
    for s, runs in runs_by_shape.items():
        for mu in MUS:
            if not runs.has(mu):
                continue
            T = runs.table(mu)
            L = _long(T)
            med = {k: f"{np.median(T[k][L]):.3f}" for k in ("a22", "vm", "lb", "ycc")}
            lines.append(f"| {s} | {mu:g} | {med['a22']} | {med['vm']} | {med['lb']} | "
                         f"{med['ycc']} | {cap[s][mu]} |")
    lines.append("")
    lines.append("\\* the triangular appendix captions repeat the rectangular numbers; the thesis's "
                 "chapter 4 gives ≈ 0.27.")
    return "\n".join(lines)
