"""Concept drawings: tasks, contact configurations and extremals (chapters 1–2, the task
figures of chapters 3–5).

The ``draw_*`` helpers draw onto an axes and return it: :func:`draw_task` (the fixed
part and the assembled peg with numbered features, figs 3.2, 4.2, 5.2),
:func:`draw_configuration` (the peg at q in a contact state with its contact points and
normal forces, figs 1.2, 1.4–1.6) and :func:`draw_extremals` (a state's extremal
configurations, figs 2.2–2.5).  The ``plot_*`` functions make whole figures.  Lengths
are in peg widths W; axes are equal-aspect.

>>> from admlib.geometry import rect_task
>>> ax = draw_task(rect_task(6))
>>> ax.get_xlabel(), len(ax.patches)
('x / W', 2)
"""
from __future__ import annotations

import math

import numpy as np
from matplotlib.patches import FancyBboxPatch, Polygon as _Poly

from ..configs import ConfigSet, contact_geometry, parse_state, single_config
from ..geometry import Task, make_task, peg_world, penetration_depth, polygon_centroid, rot2
from ..metric import ideal_twist, second_moments, velocity_metric
from ..reduction import vertex_velocities
from ..surfaces import box_corners
from .base import SHAPES, legend, new_figure, peg_name, plt
from .runs import motion_at, tolerant

__all__ = ["draw_task", "draw_configuration", "draw_extremals", "draw_config", "plot_dims",
           "plot_features", "plot_bounds", "plot_shapes", "plot_contact_state",
           "plot_compliance_center", "plot_configurations", "plot_variables",
           "plot_box_extremals", "plot_ev_extremals", "plot_constraint_extremals",
           "plot_impossible_extremal", "plot_assembled_extremal", "plot_velocity_extremals",
           "plot_ideal_motion", "plot_instant_centres", "plot_flowchart"]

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


# ----------------------------------------------------------------------------
# Chapter 1: contact states and their configurations
# ----------------------------------------------------------------------------
def _task_q(shape, ar, sid, delta, theta_deg):
    t = make_task(shape, ar)
    return t, single_config(t, sid, delta, math.radians(theta_deg))


def plot_contact_state(shape="rect", ar=3.0, sid="E3-V3", delta=1.0, theta_deg=-3.0):
    """One edge-vertex contact configuration with its normal force (fig 1.2)."""
    t, q = _task_q(shape, ar, sid, delta, theta_deg)
    fig, ax = new_figure(5, 5.2)
    draw_config(t, sid, q, ax)
    ax.set_title(f"contact state {sid}: fixed edge E3 on peg vertex V3\n(arrow: unit normal "
                 "force on the peg)", fontsize=9)
    return fig


@tolerant("figure")
def plot_compliance_center(rec: dict):
    """The compliance centre: a force through it translates the peg; the same force
    elsewhere turns it too (fig 1.3).  Uses the admittance of a run record."""
    task = Task.from_json(rec["task"])
    A = np.array(rec["result"]["admittance"], float)
    xcc, ycc = rec["result"]["compliance_center"]
    fig, axs = plt.subplots(1, 2, figsize=(7.4, 5.4), sharey=True)
    P = task.peg
    for ax, (px, py), lab in ((axs[0], (xcc, ycc), "force through CC: pure translation"),
                              (axs[1], (xcc, 0.0), "same force at the peg top: rotation too")):
        ax.add_patch(_Poly(P, closed=True, facecolor="tab:blue", alpha=0.25, edgecolor="navy"))
        w = np.array([1.0, 0.0, -py * 1.0])          # unit force +x at (px, py): τ = x·fy − y·fx
        vv = vertex_velocities(P, np.zeros(3), A @ w)
        ax.quiver(P[:, 0], P[:, 1], vv[:, 0], vv[:, 1], color="tab:red", angles="xy",
                  scale_units="xy", scale=1.0, width=0.008, label="vertex velocity A·w")
        ax.annotate("", (px + 0.9, py), (px, py), arrowprops=dict(arrowstyle="-|>", color="k"))
        ax.text(px + 0.5, py + 0.15, "F", fontsize=9)
        ax.plot(xcc, ycc, "o", color="crimson", ms=6, label="compliance centre CC")
        ax.set_aspect("equal")
        ax.set_xlim(-2.2, 2.6)
        ax.set_ylim(-task.length - 0.8, 1.0)
        ax.set_xlabel("x / W")
        ax.set_title(lab, fontsize=9)
        legend(ax, loc="lower left")
    axs[0].set_ylabel("y / W (peg top at 0)")
    fig.suptitle(f"rectangular peg AR {task.aspect_ratio:g}, A from the μ = {task.mu:g} run: "
                 f"CC = ({xcc:.2f}, {ycc:.2f}) W", fontsize=9)
    fig.tight_layout()
    return fig


def plot_configurations(shape="rect", ar=3.0, sid="E3-V3", n=5):
    """Several configurations within one E-V contact state (fig 1.4)."""
    from ..contact import analyse
    t = make_task(shape, ar)
    s = analyse(t).state(sid)
    d0, d1 = s.delta[0]
    fig, ax = new_figure(5, 5.2)
    ax.add_patch(_Poly(t.fixed, closed=True, facecolor="0.85", edgecolor="0.2"))
    cmap = plt.get_cmap("viridis")
    for k, (d, th) in enumerate(zip(np.linspace(d0 + 0.1 * (d1 - d0), d0 + 0.9 * (d1 - d0), n),
                                    np.linspace(s.theta[0] * 0.8, s.theta[1] * 0.8, n))):
        q = single_config(t, sid, d, th)
        ax.add_patch(_Poly(peg_world(t, q), closed=True, fill=False, edgecolor=cmap(k / (n - 1)),
                           lw=1.0, label=f"δ = {d:.2f} W, θ = {math.degrees(th):+.1f}°"))
    ax.set_aspect("equal")
    ax.set_xlim(-3.2, 1.5)
    ax.set_ylim(-t.length - 0.5, 4.2)
    ax.set_xlabel("x / W")
    ax.set_ylabel("y / W")
    ax.set_title(f"{sid}: configurations keeping the same contact", fontsize=9)
    legend(ax, loc="lower left")
    return fig


def plot_variables(shape="rect", ar=3.0, sid="E3-V3", delta=1.2, theta_deg=-4.0):
    """δ (along the fixed edge from its start) and θ of a configuration (fig 1.5)."""
    t, q = _task_q(shape, ar, sid, delta, theta_deg)
    (c,) = parse_state(t, sid)
    a1 = t.fixed[c.fixed]
    a2 = t.fixed[(c.fixed + 1) % len(t.fixed)]
    u = (a2 - a1) / np.hypot(*(a2 - a1))
    p = a1 + delta * u
    fig, ax = new_figure(5, 5.2)
    draw_config(t, sid, q, ax)
    ax.annotate("", p, a1, arrowprops=dict(arrowstyle="<->", color="darkorange", lw=1.5))
    ax.text(*(0.5 * (a1 + p) + 0.3 * np.array([u[1], -u[0]])), "δ", color="darkorange",
            fontsize=12, ha="center", va="center")
    top = peg_world(t, q)[[0, 1]].mean(0)
    axis = rot2(q[2]) @ np.array([0.0, -1.0])
    ax.plot([top[0], top[0]], [top[1], top[1] - 2.2], ":", color="k", lw=0.8)
    ax.plot([top[0], top[0] + 2.2 * axis[0]], [top[1], top[1] + 2.2 * axis[1]], "-", color="k",
            lw=0.8)
    ax.text(top[0] + 0.1, top[1] - 2.4, f"θ = {theta_deg:+.0f}°", fontsize=10)
    ax.plot(*a1, "s", color="darkorange", ms=4)
    ax.set_title(f"{sid}: δ from the start of fixed edge E{c.fixed + 1}, θ the peg's rotation",
                 fontsize=9)
    return fig


def plot_box_extremals(t: Task, sid: str, ax=None, title=None):
    """The four (δ, θ) box corners of a single-point state, penetrating ones dashed red
    (figs 1.6, 6.2, 6.6, 6.9)."""
    from ..contact import is_feasible
    names, qs = box_corners(t, sid)
    ok = is_feasible(t, qs)
    fig, ax = new_figure(5, 5.4) if ax is None else (ax.figure, ax)
    ax.add_patch(_Poly(t.fixed, closed=True, facecolor="0.85", edgecolor="0.2"))
    cols = ["tab:blue", "tab:orange", "tab:green", "tab:purple"]
    for nm, q, good, col in zip(names, qs, ok, cols):
        ax.add_patch(_Poly(peg_world(t, q), closed=True, fill=False, edgecolor=col,
                           ls="-" if good else "--", lw=1.1,
                           label=f"{nm}{'' if good else ' (penetrates)'}"))
    pts = peg_world(t, qs).reshape(-1, 2)
    ax.set_aspect("equal")
    ax.set_xlim(min(pts[:, 0].min(), -t.chamfer_half_width) - 0.5, max(pts[:, 0].max(), 1.0) + 0.5)
    ax.set_ylim(pts[:, 1].min() - 0.6, max(pts[:, 1].max(), t.chamfer_half_width) + 0.6)
    ax.set_xlabel("x / W")
    ax.set_ylabel("y / W")
    ax.set_title(title or f"{sid}: extremals at the corners of the (δ, θ) box", fontsize=9)
    legend(ax, loc="lower left")
    return fig


def plot_ev_extremals(shape="rect", ar=3.0, sid="E3-V3"):
    """E-V extremals for constraints: the four (δ, θ) box corners (fig 1.6)."""
    return plot_box_extremals(make_task(shape, ar), sid)


# ----------------------------------------------------------------------------
# Chapter 2: the method
# ----------------------------------------------------------------------------
def plot_constraint_extremals(shape="rect", ar=6.0, sid="V4-E2"):
    """Constraint extremals of a V-E state: the 13 δ-pieces' (δ, θ) boxes over the feasible
    set, and the whole box's corner configurations, which penetrate (fig 2.2)."""
    from ..contact import analyse, is_feasible
    t = make_task(shape, ar)
    s = analyse(t).state(sid)
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(10.5, 4.6))
    D, TH = np.meshgrid(np.linspace(*s.delta[0], 121), np.linspace(*s.theta, 81))
    q = single_config(t, sid, D, TH)
    ok = is_feasible(t, q.reshape(-1, 3)).reshape(D.shape)
    a1.contourf(D, np.degrees(TH), ok.astype(float), levels=[0.5, 1.5], colors=["#cde6c7"])
    a1.plot([], [], "s", color="#cde6c7", label="feasible (no penetration)")
    for k, pc in enumerate(s.pieces):
        d0, d1, lo, hi = pc[:4]
        a1.add_patch(plt.Rectangle((d0, math.degrees(lo)), d1 - d0, math.degrees(hi - lo),
                                   fill=False, color="tab:blue", lw=0.7,
                                   label="13 δ-pieces: corners are constraints" if k == 0 else None))
    a1.add_patch(plt.Rectangle((s.delta[0][0], math.degrees(s.theta[0])),
                               s.delta[0][1] - s.delta[0][0],
                               math.degrees(s.theta[1] - s.theta[0]), fill=False, color="crimson",
                               ls="--", lw=1.0, label="whole (δ, θ) box"))
    a1.set_xlabel("δ / W (along peg edge)")
    a1.set_ylabel("θ / degrees")
    a1.set_title(f"{sid}, rectangular AR {ar:g}: feasible set", fontsize=9)
    legend(a1, loc="lower right")
    plot_box_extremals(t, sid, ax=a2, title=f"{sid}: whole-box corners")
    a2.set_xlim(-3.5, 2.5)
    a2.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.02, 1.0))
    a1.set_xlim(s.delta[0][0] - 0.2, s.delta[0][1] + 0.2)
    a1.set_ylim(math.degrees(s.theta[0]) - 0.3, math.degrees(s.theta[1]) + 0.3)
    fig.tight_layout()
    return fig


def plot_impossible_extremal(shape="rect", ar=6.0, sid="V4-E2"):
    """A box corner that penetrates the fixed part: it cannot occur (fig 2.3)."""
    t = make_task(shape, ar)
    names, qs = box_corners(t, sid)
    depth = penetration_depth(t, qs)
    k = int(np.argmax(depth))
    if depth[k] <= 0:
        raise ValueError(f"no corner of the {sid} box penetrates for {shape} AR {ar:g}")
    fig, ax = new_figure(5, 5.2)
    draw_config(t, sid, qs[k], ax)
    ax.set_title(f"{sid} at ({names[k]}): penetration {depth[k]:.3f} W — not a real "
                 "configuration", fontsize=9)
    return fig


@tolerant("figure")
def plot_assembled_extremal(rec: dict, sid="E4-V3"):
    """An extremal at the assembled region: the peg at the hole bottom, misaligned by the
    clearance; the ideal motion is nearly sideways (fig 2.4)."""
    from ..contact import analyse
    task = Task.from_json(rec["task"])
    s = analyse(task).state(sid)
    d, lo, hi = s.ends[1]
    q = single_config(task, sid, d, lo if abs(lo) > abs(hi) else hi)
    q = single_config(task, sid, d - 0.03 / np.cos(q[2]), q[2])   # just above the assembled region
    _, t, ti = motion_at(rec, sid, q)
    fig, ax = new_figure(5.6, 5.2)
    draw_config(task, sid, q, ax, zoom=False)
    G = rot2(q[2]) @ polygon_centroid(task.peg) + q[:2]
    g = polygon_centroid(task.peg)
    for tw, col, lab, wd in ((task.t0, "0.6", "v0 (nominal)", 0.02),
                             (t, "tab:purple", "v (resolved; = v0 here)", 0.008),
                             (ti, "tab:green", "v_i (ideal)", 0.008)):
        v = rot2(q[2]) @ (tw[:2] + tw[2] * np.array([-g[1], g[0]]))
        ax.quiver(*G, *v, color=col, angles="xy", scale_units="xy", scale=0.5, width=wd,
                  label=lab + " ×2")
    ax.set_xlim(-2.5, 2.5)
    ax.set_ylim(-task.length - 0.5, 1.5)
    ax.set_title(f"{sid} near the hole bottom (y = {q[1]:.3f} W, θ = {math.degrees(q[2]):+.2f}°):\n"
                 "such extremals are dropped (counted as assembled)", fontsize=9)
    legend(ax, loc="upper left")
    return fig


def plot_velocity_extremals(shape="rect", ar=6.0, sid="E4-V3"):
    """The velocity extremals of an E-V state: smallest and largest feasible θ at δmin and
    δmax; those in the assembled region are dropped (fig 2.5)."""
    from ..contact import analyse
    t = make_task(shape, ar)
    s = analyse(t).state(sid)
    fig, ax = new_figure(7.6, 6.0)
    ax.add_patch(_Poly(t.fixed, closed=True, facecolor="0.85", edgecolor="0.2"))
    k = 0
    for d, lo, hi in s.ends:
        for th in (lo, hi):
            q = single_config(t, sid, d, th)
            keep = q[1] > t.y_assembled + 1e-9
            k += 1
            ax.add_patch(_Poly(peg_world(t, q), closed=True, fill=False, lw=1.1,
                               edgecolor=("tab:blue", "tab:orange", "tab:green", "tab:purple")[k - 1],
                               ls="-" if keep else ":",
                               label=f"extremal {k}: δ = {d:.2f}, θ = {math.degrees(th):+.2f}°"
                                     + ("" if keep else " (assembled: dropped)")))
    ax.set_aspect("equal")
    ax.set_xlim(-3, 3)
    ax.set_ylim(-t.length - 0.5, t.chamfer_half_width + 5)
    ax.set_xlabel("x / W")
    ax.set_ylabel("y / W")
    ax.set_title(f"{sid}, rectangular AR {ar:g}: velocity extremals", fontsize=9)
    legend(ax, loc="upper left", bbox_to_anchor=(1.02, 1.0))
    fig.tight_layout()
    return fig


def plot_ideal_motion(shape="rect", ar=3.0, q=(0.9, 4.2, math.radians(4.0))):
    """The ideal motion: the centroid heads straight home at unit speed while the peg turns
    home (fig 2.6)."""
    t = make_task(shape, ar)
    q = np.array(q, float)
    ti = ideal_twist(t, q)
    g = polygon_centroid(t.peg)
    G = rot2(q[2]) @ g + q[:2]
    fig, ax = new_figure(5, 5.4)
    ax.add_patch(_Poly(t.fixed, closed=True, facecolor="0.85", edgecolor="0.2"))
    ax.add_patch(_Poly(peg_world(t, np.zeros(3)), closed=True, fill=False, edgecolor="0.4",
                       ls=":", label="assembled"))
    ax.add_patch(_Poly(peg_world(t, q), closed=True, facecolor="tab:blue", alpha=0.3,
                       edgecolor="navy",
                       label=f"q = ({q[0]:.1f}, {q[1]:.1f}, {math.degrees(q[2]):+.0f}°)"))
    ax.annotate("", g, G, arrowprops=dict(arrowstyle="->", color="0.2", ls="--"))
    ax.text(*(0.5 * (G + g) + [0.15, 0]), "p_gg′", fontsize=9)
    v = rot2(q[2]) @ (ti[:2] + ti[2] * np.array([-g[1], g[0]]))
    ax.quiver(*G, *v, color="tab:green", angles="xy", scale_units="xy", scale=1.0, width=0.008,
              label=f"v_i (unit speed), ω_i = {ti[2]:+.4f} rad per unit time")
    ax.plot(*G, "ko", ms=3)
    ax.plot(*g, "k*", ms=6, label="G* (assembled centroid)")
    ax.set_aspect("equal")
    ax.set_xlim(-3, 3.5)
    ax.set_ylim(-t.length - 0.5, 4)
    ax.set_xlabel("x / W")
    ax.set_ylabel("y / W")
    ax.set_title("ideal unconstrained motion t_i", fontsize=9)
    legend(ax, loc="lower left")
    return fig


def _ic(t):
    """Instant centre (body frame) of a planar twist, or None for a translation."""
    return None if abs(t[2]) < 1e-12 else np.array([-t[1], t[0]]) / t[2]


@tolerant("figure")
def plot_instant_centres(rec: dict):
    """Instant centres of t_i (ideal), t_ic (best constrained, the lower bound's motion) and
    t (the run's), and Vm over the plane of contact-keeping motions (fig 2.7)."""
    from ..selection import lower_bound
    task = Task.from_json(rec["task"])
    vel = [e for e in rec["extremals"] if e["use"] == "velocity" and " " not in e["state"]
           and e.get("vm_lower_bound") is not None]
    loaded = []
    for e in vel:
        cs = ConfigSet.from_ids(task, [e["state"]], np.array(e["q"])[None], "velocity")
        if cs.wn[0, 0] @ task.t0 < 0:
            loaded.append(e)
    e = max(loaded or vel, key=lambda e: e["vm"] - e["vm_lower_bound"])
    sid, q = e["state"], np.array(e["q"], float)
    _, t, ti = motion_at(rec, sid, q)
    cs = ConfigSet.from_ids(task, [sid], q[None], "velocity")
    lb, _, tic, _ = lower_bound(task, cs, twists=True)
    tic = tic[0]
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(10, 4.8))
    # (a) body frame drawing with instant centres
    P = task.peg
    a1.add_patch(_Poly(P, closed=True, facecolor="tab:blue", alpha=0.25, edgecolor="navy"))
    r, n, _ = contact_geometry(task, parse_state(task, sid)[0], q)
    a1.plot(*r, "o", color="crimson", ms=4, label="contact point")
    a1.plot([r[0] - 20 * n[0], r[0] + 20 * n[0]], [r[1] - 20 * n[1], r[1] + 20 * n[1]], "-",
            color="crimson", lw=0.8, label="contact normal")
    ics = []
    for tw, m, lab in ((ti, "*", "t_i (ideal)"), (tic, "s", "t_ic (best constrained)"),
                       (t, "o", "t (selected A)")):
        c = _ic(tw)
        if c is not None and np.all(np.abs(c) < 60):
            a1.plot(*c, m, ms=8, label=f"IC of {lab}: ({c[0]:.1f}, {c[1]:.1f})")
            ics.append(c)
        else:
            a1.plot([], [], m, ms=8, label=f"IC of {lab}: far away (near-translation)")
    pts = np.concatenate([P, np.array(ics).reshape(-1, 2)])
    a1.set_aspect("equal")
    a1.set_xlim(pts[:, 0].min() - 1.5, pts[:, 0].max() + 1.5)
    a1.set_ylim(pts[:, 1].min() - 1.5, pts[:, 1].max() + 1.5)
    a1.set_xlabel("body x / W")
    a1.set_ylabel("body y / W")
    a1.set_title(f"(a) {sid} at θ = {math.degrees(q[2]):+.1f}°, rectangular AR "
                 f"{task.aspect_ratio:g}: instant centres (body frame)", fontsize=9)
    legend(a1, loc="lower left")
    # (b) Vm over the plane {w_n·t = 0} of contact-keeping twists
    wn = cs.wn[0, 0]
    B = np.linalg.svd(wn[None])[2][1:].T
    z_ic, z_t = B.T @ tic, B.T @ t
    span = max(np.abs(z_t - z_ic).max() * 2.5, 0.6)
    Z1, Z2 = np.meshgrid(np.linspace(z_ic[0] - span, z_ic[0] + span, 121),
                         np.linspace(z_ic[1] - span, z_ic[1] + span, 121))
    tw = np.einsum("ij,abj->abi", B, np.stack([Z1, Z2], -1))
    vm = velocity_metric(tw, ti, task.peg, moments=second_moments(task.peg))
    cf = a2.contour(Z1, Z2, vm, levels=12, cmap="viridis", linewidths=0.8)
    a2.clabel(cf, fontsize=6, fmt="%.2f")
    a2.plot(*z_ic, "s", color="tab:orange", ms=7, label=f"t_ic: Vm = {lb:.3f}")
    a2.plot(*z_t, "o", color="tab:green", ms=7,
            label=f"t: Vm = {float(velocity_metric(t, ti, task.peg)):.3f}")
    a2.set_xlabel("z1 (twist coordinate in the plane w_n·t = 0)")
    a2.set_ylabel("z2")
    a2.set_title("(b) Vm(t, t_i) over the contact-keeping twists", fontsize=9)
    legend(a2, loc="upper right")
    fig.tight_layout()
    return fig


def plot_flowchart():
    """The program's three stages (fig 2.1), drawn simply."""
    fig, ax = new_figure(6.4, 4.2)
    steps = [("1. contact state identification", "admlib.contact.analyse: exact single- and\n"
              "two-point states within the bounds"),
             ("2. extremal generation", "constraint extremals (13 δ-pieces, arcs) and\n"
              "velocity extremals (δ ends × feasible θ)"),
             ("3. admittance selection", "GA + polish: minimise the worst Vm subject to\n"
              "error reduction; certify on a dense grid; LB")]
    for k, (head, body) in enumerate(steps):
        y = 0.78 - 0.3 * k
        ax.add_patch(FancyBboxPatch((0.08, y - 0.1), 0.84, 0.2, boxstyle="round,pad=0.01",
                                    facecolor=("#dbe9f6", "#e6f2dc", "#fbe5d6")[k], edgecolor="0.3"))
        ax.text(0.5, y + 0.04, head, ha="center", va="center", fontsize=10, weight="bold")
        ax.text(0.5, y - 0.04, body, ha="center", va="center", fontsize=8)
        if k < 2:
            ax.annotate("", (0.5, y - 0.2), (0.5, y - 0.1), arrowprops=dict(arrowstyle="->"))
    ax.text(0.5, 0.99, "geometry, bounds, μ  →", ha="center", va="top", fontsize=8)
    ax.text(0.5, 0.06, "→  run record: A, worst Vm, LB, μ_max, certification", ha="center",
            fontsize=8)
    ax.set_xlim(0, 1)
    ax.set_ylim(0, 1)
    ax.axis("off")
    ax.grid(False)
    return fig
