"""Concept figures of chapters 1–2: contact states and their configurations, the
compliance centre, the extremals, the ideal motion, the instant centres and the
flowchart.  They draw with :mod:`admlib.figures.drawing`.  Lengths are in peg widths W;
axes are equal-aspect.

>>> fig = plot_contact_state()
>>> fig.axes[0].get_xlabel()
'x / W'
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
from .base import legend, new_figure, plt
from .runs import motion_at, tolerant
from .drawing import draw_config

__all__ = ["plot_contact_state", "plot_compliance_center", "plot_configurations",
           "plot_variables", "plot_box_extremals", "plot_ev_extremals",
           "plot_constraint_extremals", "plot_impossible_extremal", "plot_assembled_extremal",
           "plot_velocity_extremals", "plot_ideal_motion", "plot_instant_centres",
           "plot_flowchart"]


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
