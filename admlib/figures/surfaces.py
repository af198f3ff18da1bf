"""Chapter 6: Vm over a contact state's (δ, θ) box, from a run record's admittance.

The configurations and the motions come from the library (:mod:`admlib.surfaces`);
this module picks the states a chapter shows and draws them.
"""
from __future__ import annotations

import math

import numpy as np

from ..configs import contact_geometry, parse_state
from ..surfaces import middle_config, vm_surface
from .base import IN_HOLE, legend, new_figure, peg_name, plt
from .concepts import plot_box_extremals
from .drawing import draw_config
from .runs import MissingRun, record_task, tolerant

__all__ = ["surface", "dominating_single_state", "in_hole_state", "plot_surface", "plot_state",
           "plot_corners", "surface_summary"]


@tolerant("value")
def surface(rec: dict, sid: str, n_delta: int = 41, n_theta: int = 41) -> dict:
    """Vm of a record's admittance over the (δ, θ) box of single-point state ``sid``
    (at μ' = the design μ), with the feasibility of each grid point (thesis ch. 6;
    :func:`admlib.surfaces.vm_surface`).

    Returns {state, delta, theta (rad), vm, feasible, valid, task, extremals (the
    record's velocity extremals of the state: (q, Vm)), state_vm_worst (the worst of
    them), rec_vm_worst, dominating}."""
    task, A = record_task(rec)
    sf = vm_surface(task, A, sid, n_delta, n_theta)
    vel = [e for e in rec["extremals"] if e["use"] == "velocity" and e["state"] == sid]
    return {"state": sid, "delta": sf.delta, "theta": sf.theta, "vm": sf.vm,
            "feasible": sf.feasible, "valid": sf.valid, "task": task,
            "extremals": [(e["q"], e["vm"]) for e in vel],
            "state_vm_worst": max((e["vm"] for e in vel), default=float("nan")),
            "rec_vm_worst": rec["result"]["vm_worst"], "dominating": rec["result"]["dominating"]}


@tolerant("value")
def dominating_single_state(rec: dict) -> str:
    """The record's dominating state if single-point, else the single-point state with the
    worst velocity extremal."""
    sid = rec["result"]["dominating"]["state"]
    if " " not in sid:
        return sid
    vel = [e for e in rec["extremals"] if e["use"] == "velocity" and " " not in e["state"]]
    if not vel:
        raise ValueError("the record has no single-point velocity extremal")
    return max(vel, key=lambda e: e["vm"])["state"]


@tolerant("value")
def in_hole_state(rec: dict, shape: str) -> str:
    """The thesis's in-hole state for the shape (figs 6.3, 6.7, 6.11) if the task has it,
    else the last single-point E-V state other than the dominating one."""
    states = rec.get("states", [])
    if IN_HOLE[shape] in states:
        return IN_HOLE[shape]
    dom = dominating_single_state(rec)
    cands = [s for s in states if " " not in s and s.startswith("E") and s != dom]
    if not cands:
        raise ValueError(f"the {shape} record has no E-V state besides {dom} "
                         f"(states: {', '.join(states)})")
    return cands[-1]


@tolerant("figure")
def plot_surface(sd: dict):
    """Vm over (δ, θ): a 3-D surface and a map with penetrating configurations marked and the
    velocity extremals and the state's worst value shown (figs 6.1, 6.4, 6.5, 6.8, 6.10, 6.12)."""
    from mpl_toolkits.mplot3d import Axes3D  # noqa: F401  (registers the 3-D projection)
    D, TH, vm, ok = sd["delta"], np.degrees(sd["theta"]), sd["vm"], sd["feasible"]
    vmf = np.where(ok, vm, np.nan)
    top = np.nanmax(vmf) if np.isfinite(vmf).any() else 1
    fig = plt.figure(figsize=(10.5, 4.6))
    a1 = fig.add_subplot(1, 2, 1, projection="3d")
    a1.plot_surface(D, TH, np.where(ok, vm, -0.05), cmap="viridis", linewidth=0, antialiased=False,
                    vmin=0, vmax=top)
    a1.set_xlabel("δ / W", fontsize=8)
    a1.set_ylabel("θ / deg", fontsize=8)
    a1.set_zlabel("Vm / nominal speed", fontsize=8)
    a1.tick_params(labelsize=7)
    a1.set_title("surface (penetrating points set to −0.05, as the thesis's negatives)", fontsize=8)
    a1.view_init(elev=28, azim=-125)
    a2 = fig.add_subplot(1, 2, 2)
    pc = a2.pcolormesh(D, TH, vmf, cmap="viridis", shading="nearest", vmin=0, vmax=top)
    fig.colorbar(pc, ax=a2, label="Vm / nominal speed")
    bad = ~ok
    a2.plot(D[bad], TH[bad], "x", color="0.45", ms=2.5, mew=0.6, label="penetrating / outside bounds")
    inv = ok & ~sd["valid"]
    if inv.any():
        a2.plot(D[inv], TH[inv], "+", color="crimson", ms=3, label="no valid motion")
    t = sd["task"]
    (c,) = parse_state(t, sd["state"])
    for k, (q, v) in enumerate(sd["extremals"]):
        _, _, dd = contact_geometry(t, c, np.asarray(q))
        a2.plot(float(dd), math.degrees(q[2]), "o", mfc="none", mec="crimson", ms=7,
                label="velocity extremals" if k == 0 else None)
    if np.isfinite(vmf).any():
        i = np.nanargmax(vmf)
        a2.plot(D.flat[i], TH.flat[i], "*", color="w", mec="k", ms=10,
                label=f"grid max Vm = {np.nanmax(vmf):.3f}")
    a2.set_xlabel("δ / W")
    a2.set_ylabel("θ / degrees")
    legend(a2, loc="upper center", bbox_to_anchor=(0.5, -0.14), ncol=2)
    fig.suptitle(f"{peg_name(t.shape)} AR {t.aspect_ratio:g}, μ {t.mu:g}: {sd['state']}; worst "
                 f"extremal of this state {sd['state_vm_worst']:.3f}, run's worst Vm "
                 f"{sd['rec_vm_worst']:.3f} ({sd['dominating']['state']})", fontsize=9)
    fig.subplots_adjust(left=0.02, right=0.95, bottom=0.25, top=0.88, wspace=0.15)
    return fig


@tolerant("figure")
def plot_state(rec: dict, sid: str):
    """A configuration in the middle of a state's feasible set (figs 6.3, 6.7, 6.11)."""
    task, _ = record_task(rec)
    q = middle_config(task, sid)
    fig, ax = new_figure(5, 5.4)
    draw_config(task, sid, q, ax)
    ax.set_title(f"{peg_name(task.shape)} AR {task.aspect_ratio:g}: contact state {sid}\n"
                 f"q = ({q[0]:.3f}, {q[1]:.3f}, {math.degrees(q[2]):+.2f}°)", fontsize=9)
    return fig


@tolerant("figure")
def plot_corners(rec: dict, sid: str):
    """The configurations at the corners of a state's (δ, θ) box (figs 6.2, 6.6, 6.9)."""
    task, _ = record_task(rec)
    return plot_box_extremals(task, sid, title=f"{peg_name(task.shape)} AR {task.aspect_ratio:g}: "
                                               f"corners of the {sid} box")


def surface_summary(sds) -> str:
    """A markdown table: per surface, grid max Vm over feasible points vs the state's worst
    extremal and the run's worst Vm (the thesis's ch. 6 claim).  Surfaces of runs not
    cached (allow-missing mode) are left out."""
    lines = ["| shape | state | grid max Vm (feasible) | worst extremal of state | run's worst Vm | "
             "feasible points | max ≤ run's worst? |", "| --- | --- | --- | --- | --- | --- | --- |"]
    for sd in (x for x in sds if not isinstance(x, MissingRun)):
        vmf = np.where(sd["feasible"], sd["vm"], np.nan)
        mx = float(np.nanmax(vmf)) if np.isfinite(vmf).any() else float("nan")
        lines.append(f"| {sd['task'].shape} | {sd['state']} | {mx:.3f} | {sd['state_vm_worst']:.3f} | "
                     f"{sd['rec_vm_worst']:.3f} | {int(sd['feasible'].sum())}/{sd['feasible'].size} | "
                     f"{'yes' if mx <= sd['rec_vm_worst'] + 1e-9 else 'no'} |")
    return "\n".join(lines)
