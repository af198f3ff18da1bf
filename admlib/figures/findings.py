"""The shape chapters' findings as sentences computed from the runs (chapters 3–5).

Every number the prose of a shape chapter states about this data set comes from here, so
the text cannot drift from the figures: the notebook displays the Markdown these
functions return under the figure it describes.  Statements are conditional on the data
(a rise is described only where the worst Vm rises, a return of ycc only where it
returns).  Lengths in peg widths W, Vm in units of the nominal speed.

- :func:`vm_markdown` (figs 3.11, 4.11, 5.11): where the worst Vm has its minimum after
  the peak, how far it rises beyond, which states dominate there and whether it is the
  lower bound LB (docs/theory.md §10) that rises;
- :func:`components_markdown` (figs 3.4–3.6): how much a33 and a13 jump between
  neighbouring ARs where the bound is reached (the canonical admittance, docs/theory.md
  §9, is then a tie-break, not a trend);
- :func:`ycc_markdown` (fig 3.9): the lowest compliance centre and where it goes for the
  longest pegs;
- :func:`detail_markdown` (fig 3.13): the mean vertex discrepancies, against the thesis's;
- :func:`bounds_markdown` (figs 3.3, 4.3, 5.3): the misalignment bounds of the tip.
"""
from __future__ import annotations

import math

import numpy as np

from .base import MUS
from .runs import Runs, tolerant

__all__ = ["ON_BOUND", "rise", "ycc_bands", "vm_markdown", "components_markdown", "ycc_markdown",
           "detail_markdown", "bounds_markdown", "THESIS_DETAIL"]

ON_BOUND = 1e-6      # a run is on the lower bound when Vm − LB < this (as the gap table counts)
THESIS_DETAIL = (0.643, 0.550)   # thesis fig 3.13: mean discrepancy, shorter and longer peg


def _two_point(sid: str) -> bool:
    return " " in sid


def rise(T, short: float = 2.0) -> int | None:
    """Index of the worst Vm's minimum over the pegs longer than ``short``, if Vm then
    rises by more than 5 % to the end of the sweep (None otherwise)."""
    vm, ar = np.asarray(T["vm"], float), np.asarray(T["ar"], float)
    idx = np.nonzero((ar >= short) & (np.asarray(T["status"]) == "optimal"))[0]
    if len(idx) < 3:
        return None
    k = int(idx[np.argmin(vm[idx])])
    return k if k < len(vm) - 1 and vm[-1] > 1.05 * vm[k] else None


def _on_bound(T, sel) -> int:
    return int(np.sum((np.asarray(T["gap"])[sel] < ON_BOUND) & (T["status"][sel] == "optimal")))


@tolerant("markdown")
def vm_markdown(runs: Runs) -> str:
    """The rise of the worst Vm for long pegs, for each μ, and what it is made of."""
    out = []
    for mu in [m for m in MUS if runs.has(m)]:
        T = runs.table(mu)
        k = rise(T)
        if k is None:
            out.append(f"- μ {mu:g}: the worst Vm does not rise again by more than 5 % (it ends at "
                       f"{T['vm'][-1]:.3f}, AR {T['ar'][-1]:g}).")
            continue
        sel = np.arange(len(T["ar"])) >= k
        n = int(sel.sum())
        two = int(sum(_two_point(s) for s in T["dominating"][sel]))
        states = sorted({s for s in T["dominating"][sel] if _two_point(s)})
        out.append(f"- μ {mu:g}: lowest {T['vm'][k]:.3f} at AR {T['ar'][k]:g}, then up to "
                   f"{T['vm'][-1]:.3f} at AR {T['ar'][-1]:g}; over these {n} aspect ratios a "
                   f"two-point state dominates at {two}"
                   + (f" ({', '.join(states)})" if states else "")
                   + f" and Vm equals LB at {_on_bound(T, sel)}.")
    return ("**Where the worst Vm rises again after its minimum** (over the pegs longer than "
            "2 W; below, for each μ). Where it rises on the lower bound (Vm = LB to 1e-6), no "
            "admittance could do better: the rise belongs to the geometry of the peg's contacts, "
            "not to the search.\n\n" + "\n".join(out) + "\n")


def _jumps(x, factor=2.0) -> tuple[int, int]:
    """(neighbouring pairs whose values differ by more than ``factor`` or change sign,
    pairs)."""
    x = np.asarray(x, float)
    if len(x) < 2:
        return 0, 0
    a, b = x[:-1], x[1:]
    with np.errstate(divide="ignore", invalid="ignore"):
        r = np.abs(b / a)
    big = (np.sign(a) != np.sign(b)) | (r > factor) | (r < 1 / factor)
    return int(big.sum()), len(a)


@tolerant("markdown")
def components_markdown(runs: Runs, mu: float = 0.3) -> str:
    """How a33 and a13 behave where the worst Vm rises on the bound (or, with no rise,
    over the long pegs, AR ≥ 10), against the shorter pegs."""
    T = runs.table(mu)
    k = rise(T)
    k = k if k is not None and T["ar"][k] >= 10.0 else None    # a rise of the long pegs
    start = float(T["ar"][k]) if k is not None else 10.0
    hi = T["ar"] >= start
    lo = ~hi & (T["ar"] >= 2.0)
    if hi.sum() < 2:
        return f"*(fewer than two runs at AR ≥ {start:g}: no comparison)*\n"
    a33 = T["a33"][hi]
    jh, nh = _jumps(a33)
    jl, nl = _jumps(T["a33"][lo])
    sh, _ = _jumps(T["a13"][hi])
    i, j = int(np.argmin(a33)), int(np.argmax(a33))
    where = "where Vm rises" if k is not None else "for the long pegs"
    on, n = _on_bound(T, hi), int(hi.sum())
    txt = (f"At μ {mu:g}, from AR {start:g} on ({where}), a33 takes values from "
           f"{a33[i]:.3g} (AR {T['ar'][hi][i]:g}) to {a33[j]:.3g} (AR {T['ar'][hi][j]:g}) and "
           f"changes by more than a factor 2 (or sign) between neighbouring aspect ratios at "
           f"{jh} of {nh} steps (a13 at {sh}); between AR 2 and {start:g} a33 does so at {jl} "
           f"of {nl}. Vm equals LB at {on} of these {n} runs.")
    if jh > 0.25 * nh and on == n:
        txt += (" Many admittances reach the bound there, and the canonical choice among them "
                "(the mirror-symmetric A with the largest minimum margin) is reproducible but "
                "jumps from one AR to the next: these components are not determined by the "
                "velocity metric for these pegs, and their values are not a trend.")
    elif jh > 0.25 * nh:
        txt += " The components jump between neighbouring ARs there: their values are not a trend."
    else:
        txt += " Most steps are smooth there."
    return txt + "\n"


def ycc_bands(T, band: float = 2.0) -> list[tuple[float, float, float, float]]:
    """[(first AR, last AR, median ycc, median a33)] of the optimal runs with AR ≥ 1, in
    bands of AR ``band`` wide."""
    ok = (np.asarray(T["status"]) == "optimal") & (T["ar"] >= 1.0)
    ar, y, a33 = T["ar"][ok], T["ycc"][ok], T["a33"][ok]
    bands = []
    if not len(ar):
        return bands
    for a in np.arange(math.floor(ar.min()), ar.max() + 1e-9, band):
        sel = (ar >= a - 1e-9) & (ar < a + band - 1e-9)
        if sel.any():
            bands.append((float(ar[sel].min()), float(ar[sel].max()), float(np.median(y[sel])),
                          float(np.median(a33[sel]))))
    return bands


@tolerant("markdown")
def ycc_markdown(runs: Runs, band: float = 2.0) -> str:
    """The compliance centre's median over AR bands of width ``band`` (robust to the
    single-AR jumps of the long pegs), and whether it comes back up after its lowest band."""
    out = []
    for mu in [m for m in MUS if runs.has(m)]:
        T = runs.table(mu)
        if np.sum((T["status"] == "optimal") & (T["ar"] >= 1.0)) < 3:
            continue
        bands = ycc_bands(T, band)
        seq = ", ".join(f"{m:.2f} (AR {a:g}–{b:g})" for a, b, m, _ in bands)
        k = int(np.argmin([b[2] for b in bands]))
        line = f"- μ {mu:g}: {seq}"
        if k < len(bands) - 1 and bands[-1][2] > 0.5 * bands[k][2]:
            line += (f"; down to {bands[k][2]:.2f} W, then back up to {bands[-1][2]:.2f} W for "
                     f"the longest pegs (ycc = a13/a33; median a33 {bands[k][3]:.3g} in the "
                     f"lowest band, {bands[-1][3]:.3g} in the last)")
        out.append(line + ".")
    return ("The compliance centre ycc / W, median over bands of aspect ratio (the peg's tip is "
            "at −L):\n\n" + "\n".join(out) + "\n")


@tolerant("markdown")
def detail_markdown(runs: Runs, ars=(2.0, 10.0), mu: float = 0.3) -> str:
    """The mean vertex discrepancies of fig 3.13, next to the thesis's."""
    from .sweeps import vertex_discrepancy
    d = [float(vertex_discrepancy(runs.record(a, mu)).mean()) for a in ars]
    arw = [runs.record(a, mu)["task"]["aspect_ratio"] for a in ars]
    trend = "falls" if d[1] < d[0] else "rises"
    return (f"Here the mean discrepancy is {d[0]:.3f} at AR {arw[0]:g} and {d[1]:.3f} at AR "
            f"{arw[1]:g} (μ {mu:g}): it {trend} with AR, against the thesis's "
            f"{THESIS_DETAIL[0]} and {THESIS_DETAIL[1]} (ours differ by "
            f"{d[0] - THESIS_DETAIL[0]:+.3f} and {d[1] - THESIS_DETAIL[1]:+.3f}: another "
            "admittance, dominating configuration and ideal motion, see *Why we differ*).\n")


def bounds_markdown(shape: str, ar: float = 3.0) -> str:
    """The misalignment bounds of the tip of a shape's task (docs/theory.md §3).

    >>> print(bounds_markdown("rect"), end="")
    The bounds apply to the peg's tip: x_T ∈ [−1.87, 1.87] W, y_T − y_T* ∈ [0, 24.5] W, θ ∈ ±5°.
    """
    from ..geometry import make_task
    b = make_task(shape, ar).bounds
    (x0, x1), (y0, y1), (t0, t1) = b.x_tip, b.y_tip, b.theta
    minus = lambda v: f"{v:g}".replace("-", "−")          # noqa: E731
    return (f"The bounds apply to the peg's tip: x_T ∈ [{minus(x0)}, {minus(x1)}] W, "
            f"y_T − y_T* ∈ [{minus(y0)}, {minus(y1)}] W, θ ∈ ±{math.degrees(t1):g}°"
            + ("" if math.isclose(-t0, t1) else f" (from {math.degrees(t0):g}°)") + ".\n")
