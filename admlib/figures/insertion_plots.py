"""Figures of the insertion chapter (notebooks/08-insertion.ipynb), from the cached
Monte Carlo rollouts (:mod:`admlib.figures.insertion_data`) and their statistics
(:mod:`admlib.figures.insertion_stats`): success rates with Wilson intervals, times from
the first contact, peak forces, the paired comparisons, the engines' agreement start by
start and the outcome classes.  The path figures are :mod:`admlib.figures.insertion_paths`,
re-exported here.

The chapter's manifest rows are in :mod:`admlib.figures.manifest` (figs 8.1–8.17); a
figure is saved and shown with :class:`admlib.figures.Show` (``show(fig, "8.1")``,
byte-reproducible PNG and PDF).  Times are in nominal-speed units (W of nominal travel),
φ in the units of t = t0 + A·W·φ with a11 = 1.

>>> from admlib.figures import figure
>>> figure("8.16").stem
'fig-8-16-engines'
"""
from __future__ import annotations

import numpy as np

from .base import plt                       # the backend is chosen there, once
from .insertion_data import ENGINE_NAMES, NAMES, MonteCarlo, excursions
from .insertion_paths import (COLOR, SHAPE_NAME, animate, plot_excursion_path, plot_failures,
                              plot_paths, save_gif)
from .insertion_stats import agreement_table, classes, paired_table, wilson

__all__ = ["COLOR", "save_gif", "plot_success", "plot_times", "plot_force", "plot_paths",
           "animate", "plot_failures", "plot_excursions", "plot_excursion_path", "plot_paired",
           "plot_agreement", "plot_outcomes"]

MARK = {"quasistatic": dict(marker="o", ls="-"), "mujoco": dict(marker="s", ls=":")}


def _ar_axis(ax, mc):
    ax.set_xscale("log")
    ax.set_xticks(mc.ars, [f"{a:g}" for a in mc.ars])
    ax.minorticks_off()


def plot_success(mc: MonteCarlo, mu: float):
    """Assembled share against AR: a row per nominal frame, a panel per shape, a line per
    admittance (solid: quasi-static, dotted with squares: MuJoCo), bars 95 % Wilson."""
    fig, axes = plt.subplots(len(mc.frames), len(mc.shapes), figsize=(10, 3.0 * len(mc.frames) + 0.6),
                             sharey=True, squeeze=False)
    nk, ne = len(mc.kinds), len(mc.engines)
    for i, f in enumerate(mc.frames):
        for ax, shape in zip(axes[i], mc.shapes):
            for j, k in enumerate(mc.kinds):
                for m, e in enumerate(mc.engines):
                    ars = [a for a in mc.ars if mc.has(shape, a, mu, k, f, e)]
                    if not ars:
                        continue
                    rows = [mc.row(shape, a, mu, k, f, e) for a in ars]
                    y = np.array([100 * r["success_rate"] for r in rows])
                    ci = 100 * np.array([wilson(r["assembled"], r["starts"]) for r in rows])
                    x = np.array(ars) * (1 + 0.025 * (j * ne + m - (nk * ne - 1) / 2))
                    ax.errorbar(x, y, yerr=np.clip([y - ci[:, 0], ci[:, 1] - y], 0, None),
                                ms=3.5, capsize=2, color=COLOR[k], lw=1,
                                marker=MARK[e]["marker"], ls=MARK[e]["ls"],
                                mfc="white" if e == "mujoco" else COLOR[k],
                                label=f"{NAMES[k]}, {ENGINE_NAMES[e]}")
            _ar_axis(ax, mc)
            ax.set_title(f"{SHAPE_NAME[shape]}, μ {mu:g}, {f} frame", fontsize=9)
            if i == len(mc.frames) - 1:
                ax.set_xlabel("aspect ratio L/W")
        axes[i, 0].set_ylabel("assembled [% of starts]")
    axes[0, 0].set_ylim(-3, 103)
    h, lab = axes[0, 0].get_legend_handles_labels()
    fig.legend(h, lab, loc="lower center", ncol=5, fontsize=6, frameon=False)
    fig.tight_layout(rect=(0, 0.09, 1, 1))
    return fig


def _tfc(c):
    t = (c["time"] - c["first_contact"])[c["outcome"] == 0]
    return t[np.isfinite(t)]


def plot_times(mc: MonteCarlo, frame: str = "tool", engine: str = "quasistatic"):
    """Time from the first contact to assembly (assembled paths), every admittance, a
    panel per shape and μ (each shape on its own scale): boxes the quartiles, whiskers
    5–95 %, lines the medians."""
    fig, axes = plt.subplots(len(mc.mus), len(mc.shapes), figsize=(10, 3.0 * len(mc.mus)),
                             squeeze=False, sharey="col")
    nk = len(mc.kinds)
    for i, mu in enumerate(mc.mus):
        for j, shape in enumerate(mc.shapes):
            ax = axes[i, j]
            for m, k in enumerate(mc.kinds):
                data, pos = [], []
                for n, a in enumerate(mc.ars):
                    if mc.has(shape, a, mu, k, frame, engine):
                        t = _tfc(mc.cols(shape, a, mu, k, frame, engine))
                        if len(t):
                            data.append(t)
                            pos.append(n + (m - (nk - 1) / 2) * 0.16)
                if data:
                    ax.boxplot(data, positions=pos, widths=0.14, whis=(5, 95), showfliers=False,
                               patch_artist=True, boxprops=dict(facecolor=COLOR[k], alpha=0.55),
                               medianprops=dict(color="k"))
                ax.plot([], [], "s", color=COLOR[k], alpha=0.55, label=NAMES[k])
            ax.set_xticks(range(len(mc.ars)), [f"{a:g}" for a in mc.ars])
            ax.set_title(f"{SHAPE_NAME[shape]}, μ {mu:g}", fontsize=9)
            if i == len(mc.mus) - 1:
                ax.set_xlabel("aspect ratio L/W")
        axes[i, 0].set_ylabel("time from first contact\n[W / nominal speed]", fontsize=8)
    axes[0, -1].legend(fontsize=7)
    fig.suptitle(f"{frame} frame, {ENGINE_NAMES[engine]}", fontsize=9)
    fig.tight_layout()
    return fig


def plot_force(mc: MonteCarlo, engine: str = "quasistatic"):
    """Per-path peak contact force φ per admittance: a row per nominal frame, a panel
    per shape, boxes per AR pooled over μ (log scale; whiskers 5–95 %; paths without
    contact, peak 0, left out)."""
    fig, axes = plt.subplots(len(mc.frames), len(mc.shapes), figsize=(10, 3.0 * len(mc.frames)),
                             squeeze=False, sharey=True)
    nk = len(mc.kinds)
    for i, f in enumerate(mc.frames):
        for j, shape in enumerate(mc.shapes):
            ax = axes[i, j]
            for m, k in enumerate(mc.kinds):
                pos, data = [], []
                for n, a in enumerate(mc.ars):
                    xs = [mc.cols(shape, a, mu, k, f, engine)["phi_max"] for mu in mc.mus
                          if mc.has(shape, a, mu, k, f, engine)]
                    x = np.concatenate(xs) if xs else np.array([])
                    if (x > 0).any():
                        data.append(x[x > 0])
                        pos.append(n + (m - (nk - 1) / 2) * 0.16)
                if data:
                    ax.boxplot(data, positions=pos, widths=0.14, whis=(5, 95), showfliers=False,
                               patch_artist=True, boxprops=dict(facecolor=COLOR[k], alpha=0.55),
                               medianprops=dict(color="k"))
                ax.plot([], [], "s", color=COLOR[k], alpha=0.55, label=NAMES[k])
            ax.set_yscale("log")
            ax.set_xticks(range(len(mc.ars)), [f"{a:g}" for a in mc.ars])
            ax.set_title(f"{SHAPE_NAME[shape]}, {f} frame, μ " + " and ".join(f"{m:g}" for m in mc.mus),
                         fontsize=9)
            if i == len(mc.frames) - 1:
                ax.set_xlabel("aspect ratio L/W")
        axes[i, 0].set_ylabel("peak contact force φ per path", fontsize=8)
    axes[0, -1].legend(fontsize=7)
    fig.tight_layout()
    return fig


def plot_excursions(mc: MonteCarlo, frame: str = "tool"):
    """Left: the share of quasi-static paths leaving the certified bounds per shape and
    admittance (all AR and μ).  Right: the peak |θ| of every path per admittance, with
    the θ bound."""
    E = excursions(mc, frame)
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(10, 3.6))
    nk = len(mc.kinds)
    for m, k in enumerate(mc.kinds):
        ys = []
        for shape in mc.shapes:
            e = [x for x in E if x["kind"] == k and x["task"][0] == shape]
            ys.append(100 * sum(x["left"] * x["n"] for x in e) / max(sum(x["n"] for x in e), 1))
        a1.bar(np.arange(len(mc.shapes)) + (m - (nk - 1) / 2) * 0.16, ys, 0.16, color=COLOR[k],
               label=NAMES[k])
    a1.set_xticks(range(len(mc.shapes)), [SHAPE_NAME[s] for s in mc.shapes])
    a1.set_ylabel("paths leaving the bounds [%]")
    a1.set_ylim(0, 105)
    a1.legend(fontsize=7)
    a1.set_title(f"{frame} frame, quasi-static", fontsize=9)
    data = [np.degrees(np.concatenate([mc.cols(*t, k, frame)["theta_max"] for t in mc.tasks()
                                       if mc.has(*t, k, frame)])) for k in mc.kinds]
    bp = a2.boxplot(data, whis=(5, 95), showfliers=True, patch_artist=True,
                    flierprops=dict(marker=".", ms=2, alpha=0.3), medianprops=dict(color="k"))
    for patch, k in zip(bp["boxes"], mc.kinds):
        patch.set_facecolor(COLOR[k])
        patch.set_alpha(0.55)
    th = E[0]["theta_bound"] if E else 5.0
    a2.axhline(th, color="crimson", ls="--", lw=1, label=f"θ bound {th:g}°")
    a2.set_xticks(range(1, nk + 1), [NAMES[k] for k in mc.kinds], fontsize=7)
    a2.set_ylim(0, None)
    a2.set_ylabel("peak |θ| along the path [°]")
    a2.legend(fontsize=7)
    fig.tight_layout()
    return fig


def plot_paired(mc: MonteCarlo, engine: str = "quasistatic"):
    """The velocity-selected A against each other admittance on the same starts: per
    task (rows of a panel) the starts only the velocity-selected A assembles (left,
    negative) and only the other (right), a panel per frame and other kind; a star marks
    an exact McNemar p < 0.05."""
    P = [r for r in paired_table(mc) if r["engine"] == engine]
    others = list(dict.fromkeys(r["kind"] for r in P)) or ["friction"]
    tasks = mc.tasks()
    fig, axes = plt.subplots(len(mc.frames), len(others), squeeze=False, sharey=True,
                             figsize=(2.4 * len(others) + 1.4, 0.22 * len(tasks) * len(mc.frames) + 1.4))
    y = np.arange(len(tasks))
    for i, f in enumerate(mc.frames):
        for j, k in enumerate(others):
            ax = axes[i, j]
            cell = {r["task"]: r for r in P if (r["frame"], r["kind"]) == (f, k)}
            a = np.array([-cell[t]["only_a"] if t in cell else 0 for t in tasks])
            b = np.array([cell[t]["only_b"] if t in cell else 0 for t in tasks])
            ax.barh(y, a, color=COLOR["velocity"], height=0.7)
            ax.barh(y, b, color=COLOR[k], height=0.7)
            for n, t in enumerate(tasks):
                if t in cell and cell[t]["p"] < 0.05:         # at the end of the longer bar
                    right = b[n] >= -a[n]
                    ax.text(b[n] + 0.5 if right else a[n] - 0.5, n, "*", va="center",
                            ha="left" if right else "right", fontsize=7)
            ax.axvline(0, color="k", lw=0.6)
            lim = 1.2 * max(1, np.abs(a).max(initial=0), b.max(initial=0))
            ax.set_xlim(-lim, lim)
            ax.set_title(f"vs {NAMES[k]}, {f} frame", fontsize=8)
            ax.tick_params(labelsize=6)
            if i == len(mc.frames) - 1:
                ax.set_xlabel("starts: ← only velocity-selected | only the other →", fontsize=7)
        axes[i, 0].set_yticks(y, [f"{t[0]} AR {t[1]:g} μ {t[2]:g}" for t in tasks], fontsize=6)
    axes[0, 0].invert_yaxis()
    fig.tight_layout()
    return fig


def plot_agreement(mc: MonteCarlo):
    """The engines start by start: for each task (rows) and admittance × frame (columns)
    the share of the shared starts whose outcome differs between the quasi-static
    simulator and MuJoCo, in %, the cells above 2 % outlined."""
    G = agreement_table(mc)
    tasks = mc.tasks()
    cols = [(k, f) for k in mc.kinds for f in mc.frames]
    M = np.full((len(tasks), len(cols)), np.nan)
    for g in G:
        M[tasks.index(g["task"]), cols.index((g["kind"], g["frame"]))] = 100 * g["differ_outcome"] / g["n"]
    fig, ax = plt.subplots(figsize=(1.0 * len(cols) + 2.2, 0.3 * len(tasks) + 1.6))
    top = max(10.0, float(np.nanmax(M)) if G else 10.0)
    cmap = plt.get_cmap("Reds").with_extremes(bad="0.92")
    im = ax.imshow(np.ma.masked_invalid(M), cmap=cmap, vmin=0, vmax=top, aspect="auto")
    for (r, c), v in np.ndenumerate(M):
        if np.isfinite(v):
            ax.text(c, r, f"{v:.0f}", ha="center", va="center", fontsize=6,
                    color="white" if v > top / 2 else "black")
            if v > 2.0:
                ax.add_patch(plt.Rectangle((c - 0.5, r - 0.5), 1, 1, fill=False, lw=1.0, ec="k"))
        else:
            ax.text(c, r, "not run", ha="center", va="center", fontsize=5, color="0.4")
    ax.set_xticks(range(len(cols)), [f"{NAMES[k]}\n{f}" for k, f in cols], fontsize=6)
    ax.set_yticks(range(len(tasks)), [f"{t[0]} AR {t[1]:g} μ {t[2]:g}" for t in tasks], fontsize=6)
    ax.grid(False)
    fig.colorbar(im, ax=ax, label="ending differently [%]", shrink=0.8)
    fig.tight_layout()
    return fig


def plot_outcomes(mc: MonteCarlo):
    """The outcome classes (jams by cause) per admittance, frame and engine, pooled over
    the tasks: stacked shares of the paths."""
    groups = [(e, f, k) for e in mc.engines for f in mc.frames for k in mc.kinds
              if any(mc.has(*t, k, f, e) for t in mc.tasks())]
    counts = []
    for e, f, k in groups:
        c = np.concatenate([classes(mc.cols(*t, k, f, e)) for t in mc.tasks() if mc.has(*t, k, f, e)])
        counts.append({v: int(np.sum(c == v)) / len(c) for v in set(c)})
    names = sorted({v for c in counts for v in c}, key=lambda v: (v != "assembled", v))
    cmap = plt.get_cmap("tab10")
    fig, ax = plt.subplots(figsize=(10, 4.6))
    x = np.arange(len(groups))
    bottom = np.zeros(len(groups))
    for n, v in enumerate(names):
        h = np.array([100 * c.get(v, 0.0) for c in counts])
        ax.bar(x, h, 0.75, bottom=bottom, color="0.85" if v == "assembled" else cmap(n % 10), label=v)
        bottom += h
    ax.set_xticks(x, [f"{NAMES[k]}, {f}, {ENGINE_NAMES[e]}" for e, f, k in groups], fontsize=6,
                  rotation=90)
    ax.set_ylabel("paths [%]")
    ax.set_ylim(0, 100)
    ax.legend(fontsize=6, loc="upper left", bbox_to_anchor=(1.0, 1.0))
    fig.tight_layout()
    return fig
