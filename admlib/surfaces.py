"""The intermediate configurations of a contact state and the motions an admittance gives
there (thesis ch. 6; docs/theory.md §4, §5, §7).

The extremals (docs/theory.md §8) are a finite set; the thesis's chapter 6 asks what
happens between them.  These functions give, for a single-point state, configurations
inside its (δ, θ) box (a grid, the box corners, a configuration in the middle of its
feasible set) and, for an admittance, the resolved motion and Vm at any of them.  The
figures (:mod:`admlib.figures.surfaces`) only draw what these return.

>>> from admlib.geometry import rect_task
>>> task = rect_task(6)
>>> sf = vm_surface(task, np.eye(3), "E3-V3", n_delta=5, n_theta=3)
>>> sf.vm.shape, sf.q.shape, bool(sf.feasible.any())
((3, 5), (3, 5, 3), True)
>>> names, qs = box_corners(task, "E3-V3")
>>> names
['δmin, θmin', 'δmin, θmax', 'δmax, θmin', 'δmax, θmax']
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .configs import ConfigSet, single_config
from .contact import analyse, is_feasible
from .geometry import Task, TaskError
from .metric import ideal_twist, velocity_metric
from .motion import resolve_motion

__all__ = ["StateSurface", "single_state", "box_corners", "middle_config", "motion_at",
           "vm_surface"]


def single_state(task: Task, sid: str):
    """The analysed single-point state ``sid`` of the task (admlib.contact.analyse); a
    two-point or unknown state is a TaskError naming it."""
    s = analyse(task).state(sid)
    if s.kind != "single":
        raise TaskError(f"{sid!r} is a {s.kind} state; the (δ, θ) box needs a single-point one")
    return s


def box_corners(task: Task, sid: str) -> tuple[list[str], np.ndarray]:
    """The four corners of a single-point state's (δ, θ) box: names and configurations
    (4, 3), in the order (δmin, θmin), (δmin, θmax), (δmax, θmin), (δmax, θmax).  Some may
    penetrate the fixed part: the box bounds the feasible set, it is not the set."""
    s = single_state(task, sid)
    (d0, d1), (th0, th1) = s.delta[0], s.theta
    names, qs = [], []
    for d, dn in ((d0, "δmin"), (d1, "δmax")):
        for th, tn in ((th0, "θmin"), (th1, "θmax")):
            names.append(f"{dn}, {tn}")
            qs.append(single_config(task, sid, d, th))
    return names, np.array(qs)


def middle_config(task: Task, sid: str) -> np.ndarray:
    """A configuration in the middle of a single-point state's feasible set: the centre of
    the θ range of its middle δ-piece."""
    s = single_state(task, sid)
    d0, d1, lo, hi = s.pieces[len(s.pieces) // 2][:4]
    return single_config(task, sid, 0.5 * (d0 + d1), 0.5 * (lo + hi))


def motion_at(task: Task, A, sid: str, q, mu: float | None = None):
    """The resolved twist t and the ideal twist t_i (body frame) under admittance ``A`` at
    configuration ``q`` of state ``sid`` (docs/theory.md §5, §7), at friction ``mu``
    (default: the task's design μ).  Returns ``(t, t_i)``, each (3,)."""
    q = np.asarray(q, float).reshape(3)
    A = np.asarray(A, float)
    mu = task.mu if mu is None else float(mu)
    cs = ConfigSet.from_ids(task, [sid], q[None], "velocity")
    m = resolve_motion(A[None], cs.wn, cs.wt, cs.nc, task.t0, mu)
    return m.t[0, 0], ideal_twist(task, q)


@dataclass(frozen=True)
class StateSurface:
    """Vm of one admittance over a single-point state's (δ, θ) box.

    ``delta``, ``theta`` (rad): the grid (n_theta, n_delta); ``q``: its configurations
    (n_theta, n_delta, 3); ``vm``: Vm at each; ``feasible``: no penetration and inside the
    bounds; ``valid``: the motion is valid (admlib.motion.resolve_motion)."""

    task: Task
    state: str
    delta: np.ndarray
    theta: np.ndarray
    q: np.ndarray
    vm: np.ndarray
    feasible: np.ndarray
    valid: np.ndarray

    def max_feasible(self) -> float:
        """The largest Vm over the feasible grid points (NaN if there are none)."""
        v = self.vm[self.feasible]
        v = v[np.isfinite(v)]
        return float(v.max()) if len(v) else float("nan")


def vm_surface(task: Task, A, sid: str, n_delta: int = 41, n_theta: int = 41,
               mu: float | None = None) -> StateSurface:
    """Vm under admittance ``A`` on an ``n_theta`` × ``n_delta`` grid over the (δ, θ) box
    of single-point state ``sid``, at friction ``mu`` (default: the design μ), with the
    feasibility of every grid point (thesis ch. 6)."""
    if n_delta < 2 or n_theta < 2:
        raise ValueError(f"grid sizes must be ≥ 2, got n_delta={n_delta}, n_theta={n_theta}")
    s = single_state(task, sid)
    A = np.asarray(A, float)
    mu = task.mu if mu is None else float(mu)
    D, TH = np.meshgrid(np.linspace(*s.delta[0], n_delta), np.linspace(*s.theta, n_theta))
    q = single_config(task, sid, D, TH)
    flat = q.reshape(-1, 3)
    cs = ConfigSet.from_ids(task, [sid] * len(flat), flat, "velocity")
    mot = resolve_motion(A[None], cs.wn, cs.wt, cs.nc, task.t0, mu)
    vm = velocity_metric(mot.t[0], ideal_twist(task, flat), task.peg)
    return StateSurface(task, sid, D, TH, q, vm.reshape(D.shape),
                        is_feasible(task, flat).reshape(D.shape),
                        mot.valid[0].reshape(D.shape))
