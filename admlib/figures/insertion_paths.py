"""The path figures of the insertion chapter (notebooks/08-insertion.ipynb): the peg
drawn along quasi-static paths re-simulated from their cached starts
(:meth:`admlib.figures.insertion_data.MonteCarlo.path`), in the tool frame unless named.
Path strips (figs 8.6–8.8), animations (8.9–8.11, GIFs written by :func:`save_gif` with
matplotlib's Pillow writer, whose frames carry no date: the same data give the same
bytes), failed paths of certified admittances (8.12) and a path that leaves the bounds
(8.14).  Lengths in peg widths W, times in nominal-speed units.

>>> from admlib.figures import figure
>>> figure("8.9").stem
'fig-8-9-animation-rect'
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.patches import Polygon as _Poly

from ..geometry import peg_world, tip_world
from .base import plt                       # the backend is chosen there, once
from .insertion_data import NAMES, PATH_AR, PATH_MU, MonteCarlo, failures, strip_starts
from .manifest import figure

__all__ = ["COLOR", "SHAPE_NAME", "notice", "drawable", "save_gif", "plot_paths", "animate", "plot_failures",
           "plot_excursion_path"]

COLOR = {"velocity": "tab:blue", "friction": "tab:orange", "rcc": "tab:green",
         "identity": "tab:gray", "rcc-tuned": "tab:purple", "insertion": "tab:red"}
FIXED_STYLE = dict(facecolor="0.85", edgecolor="0.2", lw=0.8)
SHAPE_NAME = {"rect": "rectangular", "tri": "triangular", "stake": "stake"}


def save_gif(anim, key: str, figures_dir, fps: int = 10, dpi: int = 60) -> Path:
    """``<stem>.gif`` of a chapter-8 figure number (``"8.9"``), with matplotlib's Pillow
    writer; closes the figure and returns the path."""
    from matplotlib.animation import PillowWriter
    stem = figure(key).stem
    p = Path(figures_dir) / f"{stem}.gif"
    p.parent.mkdir(parents=True, exist_ok=True)
    anim.save(p, writer=PillowWriter(fps=fps), dpi=dpi)
    plt.close(anim._fig)
    return p


# ----------------------------------------------------------------------------
# Paths
# ----------------------------------------------------------------------------
def _state_colors(states):
    """A colour per state: free grey, single contacts from tab10, two-point darker."""
    cmap = plt.get_cmap("tab10")
    out, n = {"free": "0.6"}, 0
    for s in states:
        if s not in out:
            out[s] = cmap(n % 10) if " " not in s else plt.get_cmap("Dark2")(n % 8)
            n += 1
    return out


def _window(p, tail=1.0):
    """Indices of the path from ``tail`` time units before the first contact on."""
    st = p["state"]
    first = next((i for i, s in enumerate(st) if s != "free"), len(st) - 1)
    t0 = p["time"][first] - tail
    return np.nonzero(p["time"] >= t0)[0]


def _draw_path(ax, p, colors, n_pegs=14, bounds=True):
    """The fixed part, peg outlines along the path coloured by state, the tip's track."""
    task = p["task"]
    ax.add_patch(_Poly(task.fixed, closed=True, **FIXED_STYLE))
    idx = _window(p)
    q, st = p["q"][idx], [p["state"][i] for i in idx]
    T = tip_world(task, q)
    for i in range(len(idx) - 1):
        ax.plot(T[i:i + 2, 0], T[i:i + 2, 1], color=colors[st[i + 1]], lw=1.6)
    tt = p["time"][idx]
    marks = np.unique(np.searchsorted(tt, np.linspace(tt[0], tt[-1], n_pegs)).clip(0, len(idx) - 1))
    for i in marks:
        ax.add_patch(_Poly(peg_world(task, q[i]), closed=True, fill=False, lw=0.7,
                           edgecolor=colors[st[i]], alpha=0.9))
    if bounds:
        b = task.bounds
        ax.axvspan(b.x_tip[0], b.x_tip[1], color="tab:green", alpha=0.05, lw=0)
    b = task.chamfer_half_width
    top = max(q[:, 1].max(), 1.0) + 0.5
    ax.set_xlim(-b - 0.7, b + 0.7)
    ax.set_ylim(-task.length - 0.8, top)
    ax.set_aspect("equal")
    ax.tick_params(labelsize=7)


def _legend_states(ax, colors, used):
    for s in sorted(used, key=lambda s: (s != "free", " " in s, s)):
        ax.plot([], [], color=colors[s], lw=2, label=s)
    ax.legend(fontsize=6, loc="lower left", ncol=2, framealpha=0.8)


def notice(text: str):
    """A small figure that says why there is nothing to draw (a set without the task)."""
    fig, ax = plt.subplots(figsize=(6, 1.6))
    ax.text(0.5, 0.5, text, ha="center", va="center")
    ax.axis("off")
    return fig


def drawable(mc: MonteCarlo, task) -> bool:
    """Whether a task's paths can be drawn: its starts are redrawn by the current start
    protocol (:meth:`MonteCarlo.reproducible`); a strict set (not ``allow_missing``)
    says True here and lets :meth:`MonteCarlo.starts` raise, naming the task."""
    return any(k[:3] == tuple(task) for k in mc.docs) and (mc.strict or mc.reproducible(*task))


def _why(mc, task):
    t = f"{task[0]} AR {task[1]:g} μ {task[2]:g}"
    if not any(k[:3] == tuple(task) for k in mc.docs):
        return f"no quasi-static tool-frame rollouts of {t}"
    return f"the cached starts of {t} are not those the current protocol draws:\nno path to re-simulate"


def plot_paths(mc: MonteCarlo, shape: str, ar: float = PATH_AR, mu: float = PATH_MU,
               kinds=("velocity", "friction")):
    """Path strips: the same three starts (:func:`strip_starts`) under each kind, the
    peg drawn along its path from just before the first contact, states coloured."""
    kinds = [k for k in kinds if mc.has(shape, ar, mu, k)]
    if not kinds or not drawable(mc, (shape, ar, mu)):
        return notice(_why(mc, (shape, ar, mu)))
    ks = strip_starts(mc, shape, ar, mu)
    paths = [[mc.path(shape, ar, mu, k, j) for j in ks] for k in kinds]
    used = {s for row in paths for p in row for s in p["state"]}
    colors = _state_colors(sorted(used, key=lambda s: (s != "free", " " in s, s)))
    fig, axes = plt.subplots(len(kinds), len(ks), figsize=(2.6 * len(ks), 4.2 * len(kinds)),
                             squeeze=False)
    for i, k in enumerate(kinds):
        for j, p in enumerate(paths[i]):
            ax = axes[i, j]
            _draw_path(ax, p, colors)
            tfc = p["time"][-1] - p["time"][_window(p, 0.0)[0]]
            ax.set_title(f"{NAMES[k]}, start {p['k']}\n{p['outcome']}, {tfc:.1f} from contact",
                         fontsize=8)
    _legend_states(axes[0, 0], colors, used)
    fig.suptitle(f"{SHAPE_NAME[shape]} AR {ar:g}, μ {mu:g}, tool frame, quasi-static: the peg "
                 f"at 14 instants, the tip's track coloured by contact state", fontsize=9)
    fig.tight_layout()
    return fig


def animate(mc: MonteCarlo, shape: str, ar: float = PATH_AR, mu: float = PATH_MU,
            kinds=("velocity", "friction"), frames: int = 48):
    """An animation of one start under each kind side by side (the start whose times
    differ most, :func:`strip_starts`), on one clock from just before the first
    contact, the peg coloured by its state.  Returns (animation, figure of the last
    frame)."""
    from matplotlib.animation import FuncAnimation
    kinds = [x for x in kinds if mc.has(shape, ar, mu, x)]
    if not kinds or not drawable(mc, (shape, ar, mu)):
        fig = notice(_why(mc, (shape, ar, mu)))
        return FuncAnimation(fig, lambda n: [], frames=1), notice(_why(mc, (shape, ar, mu)))
    k = strip_starts(mc, shape, ar, mu)[2]
    P = [mc.path(shape, ar, mu, x, k) for x in kinds]
    used = {s for p in P for s in p["state"]}
    colors = _state_colors(sorted(used, key=lambda s: (s != "free", " " in s, s)))
    t0 = min(p["time"][_window(p)[0]] for p in P)
    t1 = max(p["time"][-1] for p in P)
    clock = np.linspace(t0, t1, frames)

    def build():
        fig, axes = plt.subplots(1, len(P), figsize=(2.1 * len(P) + 0.3, 4.4), squeeze=False)
        arts = []
        for ax, p, x in zip(axes[0], P, kinds):
            task = p["task"]
            ax.add_patch(_Poly(task.fixed, closed=True, **FIXED_STYLE))
            peg = _Poly(peg_world(task, p["q"][0]), closed=True, alpha=0.5)
            ax.add_patch(peg)
            track, = ax.plot([], [], "k-", lw=0.8)
            title = ax.set_title("title\ntime", fontsize=8)      # two lines, for the layout
            b = task.chamfer_half_width
            ax.set_xlim(-b - 0.7, b + 0.7)
            ax.set_ylim(-task.length - 0.8, max(p["q"][_window(p), 1].max(), 1.0) + 0.5)
            ax.set_aspect("equal")
            ax.tick_params(labelsize=6)
            arts.append((p, x, peg, track, title))
        fig.tight_layout()
        return fig, arts

    def draw(arts, t):
        for p, x, peg, track, title in arts:
            i = min(int(np.searchsorted(p["time"], t, side="right")) - 1, len(p["time"]) - 1)
            i = max(i, 0)
            peg.set_xy(peg_world(p["task"], p["q"][i]))
            peg.set_facecolor(colors[p["state"][i]])
            T = tip_world(p["task"], p["q"][_window(p)[0]:i + 1])
            track.set_data(T[:, 0], T[:, 1])
            done = p["outcome"] if t >= p["time"][-1] else p["state"][i]
            title.set_text(f"{NAMES[x]}, start {p['k']}\nt = {t - t0:5.1f}: {done}")
        return []

    fig, arts = build()
    anim = FuncAnimation(fig, lambda n: draw(arts, clock[n]), frames=frames, blit=False)
    last, arts2 = build()
    draw(arts2, clock[-1])
    return anim, last


def plot_failures(mc: MonteCarlo, n: int = 4):
    """Failed paths of certified admittances: those that never left the bounds first,
    then one per shape of those that left them; each with its start and why."""
    F = [f for f in failures(mc, places=True) if drawable(mc, f["task"])]
    inb = [f for f in F if not f["left"]]
    rest = [f for f in F if f["left"]]
    pick = inb[:n]
    for shape in mc.shapes:          # the most tilted of each shape, then of each place
        cand = [f for f in rest if f["task"][0] == shape and f not in pick]
        if cand and len(pick) < n:
            pick.append(max(cand, key=lambda f: f["theta_max"]))
    for place in dict.fromkeys(f["place"] for f in rest):
        cand = [f for f in rest if f["place"] == place and f not in pick]
        if cand and len(pick) < n and all(p["place"] != place for p in pick):
            pick.append(max(cand, key=lambda f: f["theta_max"]))
    for f in rest:
        if len(pick) >= n:
            break
        if f not in pick:
            pick.append(f)
    if not pick:
        return notice("no path of a certified admittance failed")
    paths = [mc.path(*f["task"], f["kind"], f["start"]) for f in pick]
    used = {s for p in paths for s in p["state"]}
    colors = _state_colors(sorted(used, key=lambda s: (s != "free", " " in s, s)))
    fig, axes = plt.subplots(1, len(pick), figsize=(2.8 * len(pick), 5.0), squeeze=False)
    for ax, f, p in zip(axes[0], pick, paths):
        _draw_path(ax, p, colors)
        q0 = mc.starts(*f["task"])[f["start"]]
        s, a, m = f["task"]
        ax.set_title(f"{s} AR {a:g} μ {m:g}, {NAMES[f['kind']]}\nstart {f['start']}: "
                     f"x {q0[0]:.2f}, y {q0[1]:.2f}, θ {np.degrees(q0[2]):.2f}°\n{f['outcome']}"
                     f" ({f['reason'] or '—'}) {_where(f)}\n"
                     f"{'left' if f['left'] else 'inside'} the bounds, peak |θ| "
                     f"{np.degrees(f['theta_max']):.1f}°", fontsize=7)
    _legend_states(axes[0, 0], colors, used)
    fig.tight_layout()
    return fig


def _where(f):
    """Where a failed path stopped (:meth:`MonteCarlo.places`) and in which state: the
    held one, or 'on touching' when it jammed as it met a contact from free flight (no
    consistent held set there)."""
    if f.get("place") == "before any contact":
        return "before any contact"
    st = "on touching" if f["last_state"] == "free" else f"in {f['last_state']}"
    return f"{st}\n{f.get('place', '')}"


def plot_excursion_path(mc: MonteCarlo, kind: str = "velocity"):
    """The path of a kind that goes furthest past the θ bound and still assembles (else
    the furthest of any outcome): the peg along the path, and θ(t), x_T(t) against the
    bounds."""
    best = None
    for t in mc.tasks():
        if not mc.has(*t, kind) or not drawable(mc, t):
            continue
        c = mc.cols(*t, kind)
        for want in (c["outcome"] == 0, np.ones_like(c["left_bounds"])):
            m = c["left_bounds"] & want
            if m.any():
                j = int(np.argmax(np.where(m, c["theta_max"], -1)))
                key = (bool(want[j]) and c["outcome"][j] == 0, c["theta_max"][j])
                if best is None or key > best[0]:
                    best = (key, t, j)
                break
    if best is None:
        return notice(f"no {NAMES[kind]} path left the bounds")
    _, t, j = best
    p = mc.path(*t, kind, j)
    colors = _state_colors(sorted(set(p["state"]), key=lambda s: (s != "free", " " in s, s)))
    fig = plt.figure(figsize=(10, 4.4))
    ax0 = fig.add_subplot(1, 3, 1)
    _draw_path(ax0, p, colors)
    _legend_states(ax0, colors, set(p["state"]))
    ax0.set_title(f"{t[0]} AR {t[1]:g} μ {t[2]:g}, {NAMES[kind]}\nstart {j}: {p['outcome']}",
                  fontsize=8)
    idx = _window(p)
    tt = p["time"][idx] - p["time"][idx[0]]
    b = p["task"].bounds
    ax1 = fig.add_subplot(1, 3, (2, 3))
    ax1.plot(tt, np.degrees(p["q"][idx, 2]), color="tab:blue", label="θ [°]")
    ax1.axhspan(np.degrees(b.theta[0]), np.degrees(b.theta[1]), color="tab:blue", alpha=0.08,
                label="θ bounds")
    ax1.set_xlabel("time from one unit before the first contact [W / nominal speed]")
    ax1.set_ylabel("θ [°]")
    ax2 = ax1.twinx()
    ax2.grid(False)
    ax2.plot(tt, tip_world(p["task"], p["q"][idx])[:, 0], color="tab:red", label="x_T [W]")
    ax2.axhline(b.x_tip[1], color="tab:red", ls=":", lw=1)
    ax2.axhline(b.x_tip[0], color="tab:red", ls=":", lw=1, label="x_T bounds")
    ax2.set_ylabel("x_T [W]")
    h1, l1 = ax1.get_legend_handles_labels()
    h2, l2 = ax2.get_legend_handles_labels()
    ax1.legend(h1 + h2, l1 + l2, fontsize=7, loc="best")
    fig.tight_layout()
    return fig
