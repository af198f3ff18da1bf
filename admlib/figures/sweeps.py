"""Chapters 3–5 and appendices A–D: the sweep's results against the aspect ratio, drawn
from a shape's cached runs (:class:`~admlib.figures.runs.Runs`)."""
from __future__ import annotations

import math
from collections import Counter

import numpy as np
from matplotlib.patches import Polygon as _Poly

from ..reduction import vertex_velocities
from .base import (MU_COLOR, MUS, ar_axis, fit_feasible, legend, mark_infeasible, new_figure,
                   peg_name, plt)
from .drawing import draw_config
from .runs import Runs, motion_at, tolerant

__all__ = ["SERIES_STYLE", "LB_STYLE", "plot_admittance", "plot_component", "plot_a22_vm", "plot_a12_a23", "plot_ycc",
           "plot_vm", "plot_no2p", "cross_evaluation", "plot_cross", "plot_dominating",
           "plot_velocities", "vertex_discrepancy", "plot_velocity_detail",
           "plot_friction_admittance", "plot_cc_on_pegs"]

_COMP = (("a12", "a12", "tab:purple"), ("a13", "a13 [1/W]", "tab:red"),
         ("a23", "a23 [1/W]", "tab:brown"), ("a33", "a33 [1/W²]", "tab:cyan"))


@tolerant("figure")
def plot_admittance(runs: Runs, mu: float = 0.3, objective: str = "velocity", ax=None,
                    title: str | None = None):
    """a12, a13, a23, a33 against AR (figs 3.4–3.6, 3.16; a11 = 1)."""
    fig, ax = new_figure() if ax is None else (ax.figure, ax)
    T = runs.table(mu, objective)
    for k, lab, col in _COMP:
        ax.plot(T["ar"], T[k], ".-", color=col, ms=3, lw=0.8, label=lab)
        mark_infeasible(ax, T["ar"], T[k], T["status"], label=(k == "a12"))
    ax.axhline(0, color="0.5", lw=0.6)
    ax.set_yscale("symlog", linthresh=0.1, linscale=0.5)
    ar_axis(ax)
    ax.set_ylabel("admittance component (a11 = 1; symlog)")
    what = "velocity metric" if objective == "velocity" else "maximised friction"
    ax.set_title(title or f"{peg_name(runs.shape)}: {what}, μ = {mu:g}")
    legend(ax, ncol=2)
    return fig


@tolerant("figure")
def plot_component(runs: Runs, name: str, mu: float = 0.3, ax=None):
    """One column of the table against AR (figs A.1–A.3 a22, A.7–A.9 ycc, …)."""
    fig, ax = new_figure() if ax is None else (ax.figure, ax)
    T = runs.table(mu)
    ax.plot(T["ar"], T[name], ".-", color=MU_COLOR.get(mu, "k"), ms=3, lw=0.8,
            label=f"{name}, μ = {mu:g}")
    mark_infeasible(ax, T["ar"], T[name], T["status"])
    if name == "ycc":
        ax.plot(T["ar"], -T["ar"], "--", color="0.4", lw=0.8, label="peg tip (y = −L)")
    ar_axis(ax)
    if name == "a22":
        ax.set_yscale("log")
    ax.set_ylabel({"a22": "a22 (a11 = 1; log scale)",
                   "ycc": "ycc / W (from the peg top)"}.get(name, name))
    ax.set_title(f"{peg_name(runs.shape)}: {name}, μ = {mu:g}")
    legend(ax)
    return fig


@tolerant("figure")
def plot_a22_vm(runs: Runs, mu: float = 0.3):
    """a22 against the worst Vm, coloured by AR (figs 3.7, 4.7, 5.7)."""
    fig, ax = new_figure(6.4, 4.2)
    T = runs.table(mu)
    sc = ax.scatter(T["a22"], T["vm"], c=T["ar"], cmap="viridis", s=14)
    fig.colorbar(sc, ax=ax, label="aspect ratio L/W")
    ax.set_xscale("log")
    ax.set_xlabel("a22 (a11 = 1, log scale)")
    ax.set_ylabel("worst Vm / nominal speed")
    ax.set_title(f"{peg_name(runs.shape)}: a22 against Vm, μ = {mu:g}")
    return fig


@tolerant("figure")
def plot_a12_a23(runs: Runs, mu: float = 0.3):
    """a12 and a23 against AR (figs 3.8, 4.8, 5.8)."""
    fig, ax = new_figure()
    T = runs.table(mu)
    ax.plot(T["ar"], T["a12"], ".-", color="tab:purple", ms=3, lw=0.8, label="a12")
    ax.plot(T["ar"], T["a23"], ".-", color="tab:brown", ms=3, lw=0.8, label="a23 [1/W]")
    mark_infeasible(ax, T["ar"], T["a12"], T["status"])
    ax.axhline(0, color="0.5", lw=0.6)
    ar_axis(ax)
    ax.set_ylabel("admittance component (a11 = 1)")
    ax.set_title(f"{peg_name(runs.shape)}: a12 and a23, μ = {mu:g}")
    legend(ax)
    return fig


@tolerant("figure")
def plot_ycc(runs: Runs, mus=MUS):
    """ycc against AR for several μ, with the peg tip for reference (figs 3.9, 4.9, 5.9)."""
    fig, ax = new_figure()
    for mu in mus:
        T = runs.table(mu)
        ax.plot(T["ar"], T["ycc"], ".-", color=MU_COLOR[mu], ms=3, lw=0.8, label=f"μ = {mu:g}")
        mark_infeasible(ax, T["ar"], T["ycc"], T["status"])
    ar = runs.table(mus[0])["ar"]
    ax.plot(ar, -ar, "--", color="0.4", lw=0.8, label="peg tip (y = −L, an RCC)")
    ar_axis(ax)
    ax.set_ylabel("ycc / W (from the peg top)")
    ax.set_title(f"{peg_name(runs.shape)}: compliance centre")
    legend(ax)
    return fig


# Series that often coincide (the μ curves on the lower bound, the constrained and the
# unconstrained optimum) are told apart by their markers: the first is drawn largest and
# hollow, each next one smaller and on top, so every series shows where they overlap.
# LB is a wide pale band under them all.
SERIES_STYLE = (dict(marker="s", ms=7.0, mfc="none", mew=0.9, ls=":", lw=0.9, zorder=3),
                dict(marker="^", ms=4.5, mfc="none", mew=0.9, ls="--", lw=0.9, zorder=4),
                dict(marker="o", ms=2.2, ls="-", lw=1.0, zorder=5))
LB_STYLE = dict(color="0.55", lw=5.0, alpha=0.4, solid_capstyle="butt", zorder=1)


def _vm_axes():
    """The worst-Vm figure: the curves (``ax``, the first axes) and above them a strip of
    their gap to the lower bound (``gap``), on one AR axis."""
    fig = plt.figure(figsize=(6.4, 5.6))
    gs = fig.add_gridspec(2, 1, height_ratios=(1.3, 3.0), hspace=0.08)
    ax = fig.add_subplot(gs[1])
    gap = fig.add_subplot(gs[0], sharex=ax)
    gap.tick_params(labelbottom=False)
    gap.axhline(0, color="0.55", lw=0.8, zorder=1)
    gap.set_ylabel("Vm − LB")
    return fig, ax, gap


def _vm_series(ax, gap, series, lower_bound: bool, lb_label: str):
    """Draw ``series`` [(label, table, colour)] in the order of :data:`SERIES_STYLE`
    (the last one smallest, on top), the lower bound of the first table as a band, and in
    ``gap`` each optimal run's Vm − LB with the same marker."""
    styles = SERIES_STYLE[-len(series):]
    for (label, T, color), style in zip(series, styles):
        ax.plot(T["ar"], T["vm"], color=color, label=label, **style)
        mark_infeasible(ax, T["ar"], T["vm"], T["status"])
        ok = np.asarray(T["status"]) == "optimal"
        d = np.where(ok, np.asarray(T["vm"], float) - np.asarray(T["lb"], float), np.nan)
        gap.plot(T["ar"], d, color=color, label=label, **style)
    if lower_bound:
        T = series[0][1]
        ax.plot(T["ar"], T["lb"], label=lb_label, **LB_STYLE)
    top = max((float(np.nanmax(ln.get_ydata())) for ln in gap.lines[1:]
               if np.isfinite(ln.get_ydata()).any()), default=0.0)
    gap.set_ylim(-0.05 * max(top, 0.01), 1.15 * max(top, 0.01))
    ar_axis(ax)
    ax.set_ylabel("worst Vm / nominal speed")
    ax.set_ylim(bottom=0)
    fit_feasible(ax, [T for _, T, _ in series])
    legend(ax)


@tolerant("figure")
def plot_vm(runs: Runs, mus=MUS, *, lower_bound: bool = True, title=None):
    """The worst Vm against AR for each μ, with the lower bound LB, and above it each
    μ's gap Vm − LB (figs 3.11, A.4–A.6)."""
    fig, ax, gap = _vm_axes()
    tables = {mu: runs.table(mu) for mu in mus}          # a missing μ is named in μ order
    series = [(f"Vm, μ = {mu:g}", tables[mu], MU_COLOR[mu]) for mu in sorted(mus, reverse=True)]
    _vm_series(ax, gap, series, lower_bound, "lower bound LB (any μ)")
    gap.set_title(title or f"{peg_name(runs.shape)}: velocity quality")
    return fig


@tolerant("figure")
def plot_no2p(runs: Runs, mu: float):
    """Vm with and without the two-point constraints, with LB, and above it their gaps
    Vm − LB (figs 3.14–3.15, 4.13–4.14, 5.13–5.14)."""
    fig, ax, gap = _vm_axes()
    series = [("no two-point constraints", runs.table(mu, two_point=False), "tab:red"),
              ("all constraints", runs.table(mu), MU_COLOR[mu])]
    _vm_series(ax, gap, series, True, "lower bound LB")
    gap.set_title(f"{peg_name(runs.shape)}: varying constraints, μ = {mu:g}")
    return fig


def cross_evaluation(runs: Runs, mu_e: float = 0.3) -> dict:
    """Worst Vm at μ_e of the admittances designed at each μ_d ≥ μ_e (records.recompute),
    and of the friction-optimised admittance: {label: (ar, vm)}."""
    from ..records import recompute
    out = {}
    for mu_d in MUS:
        if mu_d < mu_e - 1e-12:
            continue
        ars, vms = [], []
        for a in runs.table(mu_d)["ar"]:
            rec = runs.record(a, mu_d)
            same = abs(mu_d - mu_e) < 1e-12
            ars.append(a)
            vms.append(rec["result"]["vm_worst"] if same else recompute(rec, mu_e)["vm_worst"])
        out[f"velocity, designed at μ = {mu_d:g}"] = (np.array(ars), np.array(vms))
    T = runs.table(0.3, "friction")
    if abs(mu_e - 0.3) < 1e-12:
        out["maximised friction"] = (T["ar"], T["vm"])
    return out


@tolerant("figure")
def plot_cross(runs: Runs, mu_e: float = 0.3, data: dict | None = None):
    """Admittances designed at μ_d, evaluated at μ_e ≤ μ_d, and the friction-based one
    (figs 3.17, 4.16, 5.16)."""
    data = cross_evaluation(runs, mu_e) if data is None else data
    fig, ax = new_figure()
    colors = [MU_COLOR[0.3], MU_COLOR[0.5], MU_COLOR[0.7]]
    for (lab, (x, y)), col in zip(data.items(), colors + ["k"]):
        style = "^-" if "friction" in lab else ".-"
        ax.plot(x, y, style, color=col, ms=3, lw=0.9, label=lab)
    T = runs.table(mu_e)
    ax.plot(T["ar"], T["lb"], "--", color="0.5", lw=0.9, label="lower bound LB")
    ar_axis(ax)
    ax.set_ylabel(f"worst Vm at μ = {mu_e:g} / nominal speed")
    # scale to the bulk of the curves: a few least-violating admittances of infeasible
    # runs (tiny AR) would otherwise flatten them; those points are marked on the edge
    vals = np.concatenate([np.asarray(y, float) for _, (x, y) in data.items()] or [np.zeros(1)])
    vals = vals[np.isfinite(vals)]
    if len(vals):
        top = 1.15 * float(np.percentile(vals, 99))
        ax.set_ylim(0, top)
        for (lab, (x, y)), col in zip(data.items(), colors + ["k"]):
            x, y = np.asarray(x, float), np.asarray(y, float)
            off = y > top
            ax.plot(x[off], np.full(off.sum(), top), "^", color=col, ms=6, clip_on=False)
    else:
        ax.set_ylim(bottom=0)
    ax.set_title(f"{peg_name(runs.shape)}: motion quality at μ = {mu_e:g}")
    legend(ax)
    return fig


@tolerant("figure")
def plot_dominating(runs: Runs, mus=MUS, draw_ar: float = 6.0):
    """Which state dominates (attains the worst Vm) at each AR and μ, and drawings of the
    two most frequent dominating configurations (figs 3.10, 4.10, 5.10)."""
    from ..geometry import Task
    fig = plt.figure(figsize=(10, 4.4))
    gs = fig.add_gridspec(1, 3, width_ratios=[1.5, 1, 1])
    ax = fig.add_subplot(gs[0])
    states = []
    for mu in mus:
        states += list(runs.table(mu)["dominating"])
    order = [s for s, _ in Counter(states).most_common()]
    idx = {s: k for k, s in enumerate(order)}
    for j, mu in enumerate(mus):
        T = runs.table(mu)
        y = np.array([idx[s] for s in T["dominating"]], float) + (j - 1) * 0.12
        ax.plot(T["ar"], y, "o", color=MU_COLOR[mu], ms=3, label=f"μ = {mu:g}")
    ax.set_yticks(range(len(order)))
    ax.set_yticklabels(order, fontsize=8)
    ax.set_ylim(len(order) - 0.5, -0.5)
    ar_axis(ax)
    ax.set_ylabel("dominating contact state")
    ax.set_title(f"{peg_name(runs.shape)}: dominating states")
    legend(ax, loc="lower right")
    single = [s for s in order if " " not in s][:2] or order[:2]
    for k, sid in enumerate(single[:2]):
        axk = fig.add_subplot(gs[k + 1])
        rec = _record_dominated_by(runs, sid, draw_ar)
        task = Task.from_json(rec["task"])
        draw_config(task, sid, rec["result"]["dominating"]["q"], axk)
        axk.set_title(f"({'ab'[k]}) {sid}, AR {task.aspect_ratio:g}, μ {task.mu:g}", fontsize=9)
    fig.tight_layout()
    return fig


def _record_dominated_by(runs: Runs, sid: str, ar: float):
    """The record nearest AR ``ar`` (and the lowest μ) whose dominating state is sid."""
    best, bd = None, math.inf
    for mu in MUS:
        T = runs.table(mu)
        for a, s in zip(T["ar"], T["dominating"]):
            d = abs(a - ar) + 0.01 * mu
            if s == sid and d < bd:
                best, bd = runs.record(a, mu), d
    return best if best is not None else runs.record(ar, MUS[0])


def _dominating_motion(rec):
    """(task, state, q, t, t_i) at a record's dominating configuration."""
    sid = rec["result"]["dominating"]["state"]
    q = np.array(rec["result"]["dominating"]["q"], float)
    task, t, ti = motion_at(rec, sid, q)
    return task, sid, q, t, ti


def _velocity_panel(ax, rec, label):
    from ..geometry import peg_world
    task, sid, q, t, ti = _dominating_motion(rec)
    pts = peg_world(task, q)
    vt, vi = vertex_velocities(task.peg, q, t), vertex_velocities(task.peg, q, ti)
    draw_config(task, sid, q, ax, normals=False, extra=np.concatenate([pts + vt, pts + vi]))
    for vv, col, lab in ((vt, "tab:purple", "actual t"), (vi, "tab:green", "ideal t_i")):
        ax.quiver(pts[:, 0], pts[:, 1], vv[:, 0], vv[:, 1], color=col, angles="xy",
                  scale_units="xy", scale=1.0, width=0.006, label=lab)
    ax.set_title(f"{label} AR {task.aspect_ratio:g}, μ {task.mu:g}: {sid}\n"
                 f"Vm = {rec['result']['vm_worst']:.3f}", fontsize=8)
    legend(ax, loc="lower left")


@tolerant("figure")
def plot_velocities(runs: Runs, ars=(2.0, 10.0), mus=(0.3, 0.7)):
    """Vertex velocities of the actual and ideal motions at the dominating configuration,
    short and long pegs at low and high friction (figs 3.12, 4.12, 5.12)."""
    fig, axs = plt.subplots(len(mus), len(ars), figsize=(8, 8.4), squeeze=False)
    k = 0
    for i, mu in enumerate(mus):
        for j, ar in enumerate(ars):
            _velocity_panel(axs[i, j], runs.record(ar, mu), f"({'abcd'[k]})")
            k += 1
    fig.suptitle(f"{peg_name(runs.shape)}: velocities at the dominating configuration "
                 "(arrows in W per unit time)", fontsize=9)
    fig.tight_layout()
    return fig


def vertex_discrepancy(rec: dict) -> np.ndarray:
    """|v_k − v_i,k| at each peg vertex at the dominating configuration (fig 3.13)."""
    task, _, q, t, ti = _dominating_motion(rec)
    return np.hypot(*(vertex_velocities(task.peg, q, t) - vertex_velocities(task.peg, q, ti)).T)


@tolerant("figure")
def plot_velocity_detail(runs: Runs, ars=(2.0, 10.0), mu: float = 0.3):
    """Per-vertex velocity discrepancy at the dominating configuration of a short and a long
    peg, with their means (fig 3.13: the thesis quotes 0.643 and 0.550)."""
    fig, ax = new_figure(6.4, 3.8)
    w = 0.38
    for j, ar in enumerate(ars):
        rec = runs.record(ar, mu)
        d = vertex_discrepancy(rec)
        x = np.arange(len(d)) + (j - 0.5) * w
        a = rec["task"]["aspect_ratio"]
        ax.bar(x, d, w, label=f"AR {a:g}: mean {d.mean():.3f}, Vm {rec['result']['vm_worst']:.3f}",
               color=("tab:blue", "tab:orange")[j])
    n = len(runs.record(ars[0], mu)["task"]["peg"])
    ax.set_xticks(range(n))
    ax.set_xticklabels([f"V{k + 1}" for k in range(n)])
    ax.set_xlabel("peg vertex")
    ax.set_ylabel("|v − v_i| / nominal speed")
    ax.set_title(f"{peg_name(runs.shape)}: vertex discrepancy at the dominating "
                 f"configuration, μ = {mu:g}", fontsize=9)
    legend(ax)
    return fig


@tolerant("figure")
def plot_friction_admittance(runs: Runs):
    """Friction-optimised admittance components and μ_max against AR (figs D.2–D.4)."""
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(6.4, 6.0), sharex=True,
                                 gridspec_kw={"height_ratios": [2, 1]})
    # the undecorated drawing: a missing kind of run makes this whole figure the placeholder
    plot_admittance.__wrapped__(runs, 0.3, "friction", ax=a1,
                                title=f"{peg_name(runs.shape)}: maximised-friction optimisation")
    a1.set_xlabel("")
    T = runs.table(0.3, "friction")
    a2.plot(T["ar"], T["mu_max"], ".-", color="k", ms=3, lw=0.9, label="μ_max of the admittance")
    V = runs.table(0.3)
    a2.plot(V["ar"], V["mu_max"], ".-", color=MU_COLOR[0.3], ms=3, lw=0.8,
            label="μ_max of the velocity A (μ = 0.3)")
    a2.set_ylabel("μ_max")
    ar_axis(a2)
    legend(a2)
    fig.tight_layout()
    return fig


@tolerant("figure")
def plot_cc_on_pegs(runs: Runs, mu: float = 0.3, ars=(1, 2, 4, 6, 8, 10, 14, 20)):
    """The compliance centre drawn on the pegs (figs A.10–A.12, B.10–B.12, C.10–C.12)."""
    T = runs.table(mu)
    avail = T["ar"]
    ars = sorted({float(avail[np.argmin(np.abs(avail - a))]) for a in ars})
    fig, ax = new_figure(9, 5.2)
    x0 = 0.0
    for a in ars:
        rec = runs.record(a, mu)
        P = np.array(rec["task"]["peg"])
        xcc, ycc = rec["result"]["compliance_center"]
        ax.add_patch(_Poly(P + [x0, 0], closed=True, facecolor="tab:blue", alpha=0.25,
                           edgecolor="navy", lw=0.8))
        ax.plot(x0 + xcc, ycc, "o", color="crimson", ms=5,
                mfc="crimson" if rec["result"]["status"] == "optimal" else "none",
                label="compliance centre")
        ax.annotate(f"AR {a:g}", (x0, 0.4), ha="center", fontsize=7)
        x0 += 1.8
    ax.set_xlim(-1.0, x0 - 0.8)
    lo = min(-max(ars), np.nanmin(T["ycc"])) - 0.5
    ax.set_ylim(lo, 1.2)
    ax.set_xticks([])
    ax.set_xlabel("pegs side by side (1.8 W apart)")
    ax.set_ylabel("y / W (peg top at 0)")
    ax.set_title(f"{peg_name(runs.shape)}: compliance centre on the peg, μ = {mu:g}"
                 " (hollow: infeasible run)", fontsize=9)
    legend(ax, loc="lower left")
    return fig
