"""Matplotlib helpers for the notebooks: tasks, contact configurations and extremals.

Thesis figs 3.2, 4.2, 5.2 (task with numbered features), 1.2, 1.4–1.6 (a contact
configuration with its normal), 2.2–2.5, 6.2, 6.6, 6.9 (the extremals of a state).
Lengths are in peg widths W; axes are equal-aspect.  The Agg backend is used and
nothing is shown: callers save the figure.

>>> from admlib.geometry import rect_task
>>> ax = draw_task(rect_task(6))
>>> ax.get_xlabel()
'x / W'
"""
from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt                      # noqa: E402
import numpy as np                                   # noqa: E402
from matplotlib.patches import Polygon as _Poly     # noqa: E402

from .configs import ConfigSet, contact_geometry, parse_state   # noqa: E402
from .geometry import Task, peg_world, rot2                       # noqa: E402

__all__ = ["draw_task", "draw_configuration", "draw_extremals"]

FIXED_STYLE = dict(facecolor="0.85", edgecolor="0.2", lw=1.0)
PEG_STYLE = dict(facecolor="tab:blue", edgecolor="navy", alpha=0.35, lw=1.0)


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
