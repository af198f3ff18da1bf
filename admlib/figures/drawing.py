"""Drawing tasks and contact configurations onto an axes, and the task figures
(figs 1.7, 3.1–3.3, 4.1–4.3, 5.1–5.3).

The ``draw_*`` helpers draw onto an axes and return it: :func:`draw_task` (the fixed
part and the assembled peg with numbered features, figs 3.2, 4.2, 5.2),
:func:`draw_configuration` (the peg at q in a contact state with its contact points and
normal forces, figs 1.2, 1.4–1.6), :func:`draw_extremals` (a state's extremal
configurations, figs 2.2–2.5) and :func:`draw_config` (one configuration, zoomed).  The
concept figures of chapters 1–2 that use them are :mod:`admlib.figures.concepts`.
Lengths are in peg widths W; axes are equal-aspect.

>>> from admlib.geometry import rect_task
>>> ax = draw_task(rect_task(6))
>>> ax.get_xlabel(), len(ax.patches)
('x / W', 2)
"""
from __future__ import annotations

import math

import numpy as np
from matplotlib.patches import Polygon as _Poly

from ..configs import ConfigSet, contact_geometry, parse_state
from ..geometry import Task, make_task, peg_world, rot2
from .base import SHAPES, legend, new_figure, peg_name, plt

__all__ = ["FIXED_STYLE", "PEG_STYLE", "draw_task", "draw_configuration", "draw_extremals",
           "draw_config", "plot_dims", "plot_features", "plot_bounds", "plot_shapes"]

FIXED_STYLE = dict(facecolor="0.85", edgecolor="0.2", lw=1.0)
PEG_STYLE = dict(facecolor="tab:blue", edgecolor="navy", alpha=0.35, lw=1.0)


# ----------------------------------------------------------------------------
# Drawing onto an axes
# ----------------------------------------------------------------------------
def _axes(ax):
    if ax is None:
        _, ax = plt.subplots(figsize=(5, 6))
    ax.set_aspect("equal")
    ax.set_xlabel("x / W")
    ax.set_ylabel("y / W")
    return ax


def _view(ax, task: Task, pts=None):
    """Zoom on the hole and the peg (the outer fixed blocks are large)."""
    b = task.chamfer_half_width
    L = task.length
    xs, ys = [-b - 0.5, b + 0.5], [-L - 0.5, b + 0.5]
    if pts is not None and len(pts):
        p = np.asarray(pts).reshape(-1, 2)
        xs += [p[:, 0].min() - 0.3, p[:, 0].max() + 0.3]
        ys += [p[:, 1].min() - 0.3, p[:, 1].max() + 0.3]
    ax.set_xlim(min(xs), max(xs))
    ax.set_ylim(min(ys), max(ys))


def _label_polygon(ax, poly, inward_sign, prefix_v, prefix_e, color, fs=7):
    """Number the vertices (V) and edges (E) of a polygon, offset off the material."""
    n = len(poly)
    c = poly.mean(0)
    for k in range(n):
        p, q = poly[k], poly[(k + 1) % n]
        off = p - c
        off = 0.18 * off / (np.linalg.norm(off) + 1e-12)
        ax.annotate(f"{prefix_v}{k + 1}", p, xytext=p + off, fontsize=fs, color=color,
                    ha="center", va="center")
        m = 0.5 * (p + q)
        d = q - p
        nrm = inward_sign * np.array([-d[1], d[0]]) / (np.linalg.norm(d) + 1e-12)
        ax.annotate(f"{prefix_e}{k + 1}", m, xytext=m - 0.22 * nrm, fontsize=fs, color=color,
                    ha="center", va="center", style="italic")


def draw_task(task: Task, ax=None, numbered: bool = True):
    """The fixed part and the assembled peg, with numbered features (figs 3.2, 4.2, 5.2)."""
    ax = _axes(ax)
    ax.add_patch(_Poly(task.fixed, closed=True, **FIXED_STYLE))
    peg = peg_world(task, np.zeros(3))
    ax.add_patch(_Poly(peg, closed=True, **PEG_STYLE))
    if numbered:
        # fixed part is clockwise: its material lies right of each edge
        _label_polygon(ax, task.fixed, -1.0, "V", "E", "0.1")
        _label_polygon(ax, peg, 1.0, "V", "E", "navy")
    ax.plot(*task.tip, "k+", ms=6)
    _view(ax, task)
    ax.set_title(f"{task.shape}, AR {task.aspect_ratio:g}")
    return ax


def draw_configuration(task: Task, state_id: str, q, ax=None, normals: bool = True):
    """The peg at q in contact state ``state_id``, with contact point(s) and the unit
    normal force(s) on the peg (figs 1.2, 1.4–1.6)."""
    ax = _axes(ax)
    q = np.asarray(q, float).reshape(3)
    ax.add_patch(_Poly(task.fixed, closed=True, **FIXED_STYLE))
    peg = peg_world(task, q)
    ax.add_patch(_Poly(peg, closed=True, **PEG_STYLE))
    R = rot2(q[2])
    for c in parse_state(task, state_id):
        r, n, _ = contact_geometry(task, c, q)
        pw = R @ r + q[:2]
        nw = R @ n
        ax.plot(*pw, "o", color="crimson", ms=4)
        if normals:
            ax.annotate("", pw + 0.8 * nw, pw, arrowprops=dict(arrowstyle="->", color="crimson"))
    _view(ax, task, peg)
    ax.set_title(f"{state_id}  q = ({q[0]:.3f}, {q[1]:.3f}, {np.degrees(q[2]):.2f}°)")
    return ax


def draw_extremals(task: Task, state, configs: ConfigSet, ax=None):
    """Overlay the extremal configurations of one state (figs 2.2–2.5): outlines of the
    peg at each configuration of ``configs`` that belongs to ``state``, numbered."""
    sid = state if isinstance(state, str) else state.id
    ax = _axes(ax)
    ax.add_patch(_Poly(task.fixed, closed=True, **FIXED_STYLE))
    rows = [k for k, s in enumerate(configs.ids) if s == sid]
    cmap = plt.get_cmap("viridis")
    allp = []
    for i, k in enumerate(rows):
        peg = peg_world(task, configs.q[k])
        allp.append(peg)
        col = cmap(i / max(len(rows) - 1, 1))
        ax.add_patch(_Poly(peg, closed=True, fill=False, edgecolor=col, lw=0.8))
        R = rot2(configs.q[k, 2])
        for slot in range(int(configs.nc[k])):
            pw = R @ configs.points[k, slot] + configs.q[k, :2]
            ax.plot(*pw, ".", color=col, ms=4)
        ax.annotate(str(i + 1), peg.mean(0), fontsize=6, color=col, ha="center")
    _view(ax, task, np.concatenate(allp) if allp else None)
    uses = sorted({configs.uses[k] for k in rows})
    ax.set_title(f"{sid}: {len(rows)} {'/'.join(uses) or 'no'} extremals")
    return ax


def draw_config(task, sid, q, ax, zoom=True, normals=True, extra=None):
    """:func:`draw_configuration`, zoomed on the peg (and on the points ``extra``)."""
    draw_configuration(task, sid, q, ax=ax, normals=normals)
    if zoom:
        pts = peg_world(task, np.asarray(q, float))
        if extra is not None:
            pts = np.concatenate([pts, np.asarray(extra).reshape(-1, 2)])
        lo, hi = pts.min(0), pts.max(0)
        c = 0.5 * (lo + hi)
        h = max(hi[1] - lo[1], 2.0) / 2 + 0.8
        w = max(hi[0] - lo[0], 2.0) / 2 + 1.2
        ax.set_xlim(c[0] - w, c[0] + w)
        ax.set_ylim(c[1] - h, c[1] + h)
    return ax


# ----------------------------------------------------------------------------
# Task drawings (figs 1.7, 3.1–3.3, 4.1–4.3, 5.1–5.3)
# ----------------------------------------------------------------------------
def _thesis_task(shape, ar):
    """The task a task drawing shows: the stake no shorter than AR 6 (its shank)."""
    return make_task(shape, ar if shape != "stake" else max(ar, 6.0))


def plot_dims(shape: str, ar: float = 3.0):
    """Peg dimensions L and W (figs 3.1, 4.1, 5.1)."""
    t = _thesis_task(shape, ar)
    fig, ax = new_figure(3.6, 5.0)
    ax.add_patch(_Poly(t.peg, closed=True, facecolor="tab:blue", alpha=0.3, edgecolor="navy"))
    L = t.length
    ax.annotate("", (-0.8, -L), (-0.8, 0), arrowprops=dict(arrowstyle="<->"))
    ax.text(-0.9, -L / 2, "L", ha="right", va="center")
    ax.annotate("", (0.5, 0.35), (-0.5, 0.35), arrowprops=dict(arrowstyle="<->"))
    ax.text(0, 0.45, "W = 1", ha="center", va="bottom")
    if shape == "stake":
        tip = t.stake_tip
        ax.annotate("", (0.8, -L), (0.8, -(L - tip)), arrowprops=dict(arrowstyle="<->"))
        ax.text(0.9, -(L - tip / 2), "l = 3W", ha="left", va="center")
    ax.set_aspect("equal")
    ax.set_xlim(-1.6, 1.8)
    ax.set_ylim(-L - 0.5, 1.0)
    ax.set_xlabel("x / W")
    ax.set_ylabel("y / W")
    ax.set_title(f"{peg_name(shape)}, AR = L/W = {t.aspect_ratio:g}", fontsize=9)
    return fig


def plot_features(shape: str, ar: float = 3.0):
    """Vertex and edge numbering of the fixed part and of the peg, side by side so the labels
    do not collide (figs 3.2, 4.2, 5.2)."""
    t = _thesis_task(shape, ar)
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(8.4, 5.6), gridspec_kw={"width_ratios": [2.2, 1]})
    a1.add_patch(_Poly(t.fixed, closed=True, **FIXED_STYLE))
    _label_polygon(a1, t.fixed, 1.0, "V", "E", "0.1", fs=8)        # edge labels in the material
    b, L = t.chamfer_half_width, t.length
    a1.set_xlim(-b - 1.6, b + 1.6)
    a1.set_ylim(-L - 1.6, b + 0.6)
    a1.set_title("fixed part (clockwise)", fontsize=9)
    a2.add_patch(_Poly(t.peg, closed=True, **PEG_STYLE))
    _label_polygon(a2, t.peg, 1.0, "V", "E", "navy", fs=8)
    a2.set_xlim(-1.2, 1.2)
    a2.set_ylim(-L - 0.6, 0.6)
    a2.set_title("peg, body frame (counter-clockwise)", fontsize=9)
    for ax in (a1, a2):
        ax.set_aspect("equal")
        ax.set_xlabel("x / W")
        ax.set_ylabel("y / W")
    fig.suptitle(f"{peg_name(shape)}: feature numbering, AR {t.aspect_ratio:g}", fontsize=10)
    fig.tight_layout()
    return fig


def plot_bounds(shape: str, ar: float = 3.0):
    """The misalignment bounds: the region of tip positions and the ±5° rotation
    (figs 3.3, 4.3, 5.3)."""
    t = _thesis_task(shape, ar)
    b = t.bounds
    fig, ax = new_figure(5.0, 6.4)
    ax.add_patch(_Poly(t.fixed, closed=True, facecolor="0.85", edgecolor="0.2"))
    y0 = -t.length
    ax.add_patch(plt.Rectangle((b.x_tip[0], y0 + b.y_tip[0]), b.x_tip[1] - b.x_tip[0],
                               b.y_tip[1] - b.y_tip[0], fill=False, ls="--", color="crimson",
                               label="tip region X_RB × Y_RB"))
    for th, col in ((b.theta[0], "tab:orange"), (0.0, "tab:blue"), (b.theta[1], "tab:green")):
        T = np.array([0.6 * b.x_tip[1], y0 + 0.4 * b.y_tip[1]])       # tip inside the region
        q = np.r_[T - rot2(th) @ np.array(t.tip), th]
        ax.add_patch(_Poly(peg_world(t, q), closed=True, fill=False, edgecolor=col, lw=1.0,
                           label=f"θ = {math.degrees(th):+.0f}°"))
    ax.plot(0, y0, "k+", ms=8, label="tip T assembled")
    ax.set_aspect("equal")
    ax.set_xlim(-t.chamfer_half_width - 1.2, t.chamfer_half_width + 1.2)
    ax.set_ylim(y0 - 1, y0 + b.y_tip[1] + 1)
    ax.set_xlabel("x / W")
    ax.set_ylabel("y / W")
    ax.set_title(f"{peg_name(shape)}: bounds x_T ∈ ±{b.x_tip[1]:g} W, "
                 f"Δy_T ∈ [0, {b.y_tip[1]:g}] W, θ ∈ ±{math.degrees(b.theta[1]):.0f}°", fontsize=8)
    legend(ax, loc="upper left")
    return fig


def plot_shapes(ars=None):
    """The three pegs (fig 1.7), at AR 3 (the stake at 6) unless ``ars`` says otherwise."""
    ars = {"rect": 3.0, "tri": 3.0, "stake": 6.0, **(ars or {})}
    fig, axs = plt.subplots(1, 3, figsize=(7.2, 4.6))
    for ax, s in zip(axs, SHAPES):
        t = make_task(s, ars[s])
        ax.add_patch(_Poly(t.peg, closed=True, facecolor="tab:blue", alpha=0.3, edgecolor="navy"))
        for k, p in enumerate(t.peg):
            ax.annotate(f"V{k + 1}", p, xytext=(4, 2), textcoords="offset points", fontsize=7)
        ax.set_aspect("equal")
        ax.set_xlim(-1, 1)
        ax.set_ylim(-6.4, 0.6)
        ax.set_title(f"{peg_name(s)}\nAR {t.aspect_ratio:g}", fontsize=9)
        ax.set_xlabel("x / W")
    axs[0].set_ylabel("y / W (peg top at 0)")
    fig.tight_layout()
    return fig
