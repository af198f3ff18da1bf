"""What every figure module shares: the plotting backend (set here, once, for the whole
package), the thesis's constants and the small axis helpers.

Units: lengths in peg widths W, Vm in units of the nominal speed, angles in degrees.
"""
from __future__ import annotations

import matplotlib

matplotlib.use("Agg")        # the one place the backend is chosen: figures are only saved
import matplotlib.pyplot as plt                      # noqa: E402
import numpy as np                                   # noqa: E402

__all__ = ["plt", "SHAPES", "MUS", "CHAPTER", "APPENDIX", "NOTEBOOK", "NO2P_MU", "SMOKE_AR",
           "SMOKE_GENERATIONS", "CH6_AR", "CH6_MU", "IN_HOLE", "MU_COLOR", "DPI", "PNG_META",
           "PDF_META", "chapter_shape", "new_figure", "mark_infeasible", "fit_feasible", "ar_axis", "legend",
           "peg_name", "mu_slug"]

SHAPES = ("rect", "tri", "stake")
MUS = (0.3, 0.5, 0.7)
CHAPTER = {"rect": 3, "tri": 4, "stake": 5}
APPENDIX = {"rect": "A", "tri": "B", "stake": "C"}
NOTEBOOK = {"rect": "03-rectangular", "tri": "04-triangular", "stake": "05-stake"}
NO2P_MU = {"rect": (0.3, 0.7), "tri": (0.3, 0.7), "stake": (0.3, 0.5)}
SMOKE_AR = (1.0, 3.0, 6.0)        # below and above the two-point threshold; AR 6 for ch. 6
SMOKE_GENERATIONS = 3
CH6_AR, CH6_MU = 6.0, 0.3          # thesis ch. 6: "an aspect ratio of 6", μ 0.3
IN_HOLE = {"rect": "E6-V4", "tri": "E5-V3", "stake": "E4-V2"}   # thesis figs 6.3, 6.7, 6.11
MU_COLOR = {0.3: "tab:blue", 0.5: "tab:orange", 0.7: "tab:green"}
DPI = 150
PNG_META = {"Software": None}
PDF_META = {"Creator": None, "Producer": None, "CreationDate": None}


def chapter_shape(notebook: str, shape: str) -> str:
    """The ``shape`` parameter of a shape chapter, checked: each chapter's prose is about
    its own peg, so another shape is a ValueError naming the value and the chapter to run.

    >>> chapter_shape("04-triangular", "tri")
    'tri'
    """
    own = {nb: s for s, nb in NOTEBOOK.items()}[notebook]
    if shape != own:
        other = (f"the {shape} peg is notebooks/{NOTEBOOK[shape]}.ipynb" if shape in NOTEBOOK
                 else f"the shapes are {', '.join(SHAPES)}")
        raise ValueError(f"shape={shape!r}: {notebook} is the {own} chapter ({other})")
    return shape


def mu_slug(mu: float) -> str:
    """μ in a file name: 0.3 → '03'.

    >>> mu_slug(0.3), mu_slug(0.7)
    ('03', '07')
    """
    return f"{mu:.1f}".replace(".", "")


def peg_name(shape: str) -> str:
    return {"rect": "rectangular peg", "tri": "triangular peg", "stake": "stake peg"}[shape]


def new_figure(w=6.4, h=4.0, n=1, m=1, **kw):
    """A new figure of w × h inches and its axes (an n × m array when n·m > 1)."""
    return plt.subplots(n, m, figsize=(w, h), **kw)


def mark_infeasible(ax, x, y, status, label=True):
    """Crosses at the runs whose status is not optimal."""
    bad = np.asarray(status) != "optimal"
    if bad.any():
        ax.plot(np.asarray(x)[bad], np.asarray(y)[bad], "x", color="k", ms=5, mew=1.0,
                label="infeasible (least-violating A)" if label else None, zorder=5)


def fit_feasible(ax, tables):
    """Scale the y axis to the optimal runs, so one infeasible run (its least-violating
    A can have a huge Vm) does not flatten the curves; off-scale infeasible points are
    drawn as ▲ on the top edge with their value."""
    ok = [np.asarray(T["vm"])[np.asarray(T["status"]) == "optimal"] for T in tables]
    ok = np.concatenate([v[np.isfinite(v)] for v in ok]) if ok else np.zeros(0)
    if not len(ok):
        return
    top = 1.15 * float(ok.max())
    ax.set_ylim(0, top)
    for T in tables:
        st, y, x = np.asarray(T["status"]), np.asarray(T["vm"]), np.asarray(T["ar"])
        off = (st != "optimal") & (y > top)
        for xi, yi in zip(x[off], y[off]):
            ax.plot([xi], [top], "^", color="k", ms=6, clip_on=False, zorder=6)
            ax.annotate(f"{yi:.2f}", (xi, top), xytext=(4, -10), textcoords="offset points",
                        fontsize=7)


def ar_axis(ax):
    ax.set_xlabel("aspect ratio L/W")


def legend(ax, **kw):
    """A legend with each label once (the first handle of each)."""
    h, lab = ax.get_legend_handles_labels()
    seen, hh, ll = set(), [], []
    for a, b in zip(h, lab):
        if b and b not in seen:
            seen.add(b)
            hh.append(a)
            ll.append(b)
    if hh:
        ax.legend(hh, ll, fontsize=8, **kw)
