"""Contact-state IDs and configuration sets (docs/theory.md §4).

A state ID names its features in thesis numbering: ``V4-E2`` is fixed vertex 4 on peg
edge 2, ``E3-V3`` is fixed edge 3 on peg vertex 3, and a two-point state joins two
single IDs with a space (``V4-E2 E6-V4``).  An ID plus a configuration q fixes the
contact points, normals and tangents: that is all the mechanics needs, and all a run
record stores.

A :class:`ConfigSet` packs K configurations with their contact data in the body frame,
ready for :func:`admlib.motion.resolve_motion`.

>>> from admlib.geometry import rect_task
>>> task = rect_task(6)
>>> q = single_config(task, "E3-V3", delta=1.0, theta=0.05)
>>> cs = ConfigSet.from_ids(task, ["E3-V3"], q[None])
>>> cs.points[0, 0].tolist(), np.round(cs.normals[0, 0], 6).tolist()
([-0.5, -6.0], [0.741564, 0.670882])
"""
from __future__ import annotations

import re
from dataclasses import dataclass

import numpy as np

from .geometry import Task, TaskError, rot2
from .motion import contact_wrenches

__all__ = ["Contact", "parse_state", "single_config", "two_point_config", "ConfigSet",
           "USES", "contact_geometry", "edge_length"]

USES = ("velocity", "constraint", "certification")
_RE = re.compile(r"^(V|E)(\d+)-(V|E)(\d+)$")


@dataclass(frozen=True)
class Contact:
    """One single-point contact: ``kind`` 'VE' (fixed vertex on peg edge) or 'EV'
    (fixed edge on peg vertex), with 0-based feature indices."""

    kind: str
    fixed: int
    peg: int

    @property
    def id(self) -> str:
        if self.kind == "VE":
            return f"V{self.fixed + 1}-E{self.peg + 1}"
        return f"E{self.fixed + 1}-V{self.peg + 1}"


def parse_state(task: Task, state_id: str) -> tuple[Contact, ...]:
    """Parse a state ID into its contacts, checking the features exist on the task.

    >>> from admlib.geometry import rect_task
    >>> parse_state(rect_task(6), "V4-E2 E6-V4")
    (Contact(kind='VE', fixed=3, peg=1), Contact(kind='EV', fixed=5, peg=3))
    >>> parse_state(rect_task(6), "V4-E9")
    Traceback (most recent call last):
    ...
    admlib.geometry.TaskError: state 'V4-E9' names peg edge 9, but the peg has 4 edges
    """
    parts = str(state_id).split()
    if len(parts) not in (1, 2):
        raise TaskError(f"state ID must have one or two contacts, got {state_id!r}")
    out = []
    nf, npg = len(task.fixed), len(task.peg)
    for p in parts:
        m = _RE.match(p)
        if not m or m.group(1) == m.group(3):
            raise TaskError(f"state ID {state_id!r}: {p!r} is not of the form Vi-Ej or Ei-Vj")
        i, j = int(m.group(2)), int(m.group(4))
        kind = "VE" if m.group(1) == "V" else "EV"
        fname = "fixed vertex" if kind == "VE" else "fixed edge"
        pname = "peg edge" if kind == "VE" else "peg vertex"
        pl = "edges" if kind == "VE" else "vertices"
        fl = "vertices" if kind == "VE" else "edges"
        if not 1 <= i <= nf:
            raise TaskError(f"state {state_id!r} names {fname} {i}, but the fixed part has {nf} {fl}")
        if not 1 <= j <= npg:
            raise TaskError(f"state {state_id!r} names {pname} {j}, but the peg has {npg} {pl}")
        out.append(Contact(kind, i - 1, j - 1))
    return tuple(out)


def _pair(task: Task, c: Contact):
    """The contact's pair parameters (:func:`admlib.pair_geometry.pair_params`): the
    fixed vertex or edge start A, the fixed edge's unit direction B, the peg vertex or
    edge start C, the peg edge's unit direction D (zero vectors where absent), its edge
    length."""
    from .pair_geometry import pair_params      # pair_geometry reads Contact from here
    p = pair_params(task, [c])
    return p.A[0], p.B[0], p.C[0], p.D[0], float(p.length[0])


def edge_length(task: Task, c: Contact) -> float:
    """Length of the contact's edge (δ runs over [0, length])."""
    return _pair(task, c)[4]


def single_config(task: Task, state_id: str, delta, theta) -> np.ndarray:
    """The configuration q = (x, y, θ) of a single-point state at (δ, θ) (docs/theory.md §4):
    :func:`admlib.pair_geometry.single_pose`, the one formula (x, y) = A + δ·B − R(θ)·(C + δ·D)
    that the contact states and run records use.

    >>> from admlib.geometry import rect_task
    >>> single_config(rect_task(6), "V4-E2", 0.0, 0.0).tolist()   # V2 at the left mouth
    [-0.050000000000000044, 0.0, 0.0]
    """
    from .pair_geometry import pair_params, single_pose   # pair_geometry reads Contact from here
    (c,) = parse_state(task, state_id)
    delta, theta = np.broadcast_arrays(np.asarray(delta, float), np.asarray(theta, float))
    return single_pose(pair_params(task, [c]), np.zeros(delta.shape, int), delta, theta)


def two_point_config(task: Task, state_id: str, theta):
    """Configuration and δ values of a two-point state at θ (a 2×2 linear solve,
    :func:`admlib.pair_geometry.two_point_pose`).

    Returns ``(q, deltas)`` with shapes (..., 3) and (..., 2); rows where the two
    contact lines are parallel come back as NaN (no such configuration).

    >>> from admlib.geometry import rect_task
    >>> q, dl = two_point_config(rect_task(6), "V4-E2 E6-V4", [0.05])
    >>> np.round(q, 6).tolist(), np.round(dl, 6).tolist()
    ([[-0.24925, 3.994184, 0.05]], [[3.974161, 4.026672]])
    >>> bool(np.isnan(two_point_config(rect_task(6), "E4-V3 E6-V4", [0.0])[0][0, 0]))  # parallel walls
    True
    """
    from .pair_geometry import pair_params, two_point_pose
    theta = np.asarray(theta, float)
    return two_point_pose(pair_params(task, parse_state(task, state_id)), 0, 1, theta)


def contact_geometry(task: Task, c: Contact, q):
    """Body-frame contact point, unit normal (force on the peg) and δ, vectorised over q.

    Vi-Ej: the fixed vertex seen from the body frame; normal: inward normal of peg edge j.
    Ei-Vj: the peg vertex; normal: outward normal of fixed edge i (into free space)."""
    q = np.asarray(q, float)
    R = rot2(q[..., 2])
    Rt = np.swapaxes(R, -1, -2)
    A, B, C, D, _ = _pair(task, c)
    if c.kind == "VE":
        r = np.einsum("...ij,...j->...i", Rt, A - q[..., :2])
        delta = (r - C) @ D
        n = np.broadcast_to(np.array([-D[1], D[0]]), r.shape)
    else:
        r = np.broadcast_to(C, q.shape[:-1] + (2,))
        pw = np.einsum("...ij,j->...i", R, C) + q[..., :2]
        delta = (pw - A) @ B
        n = np.einsum("...ij,j->...i", Rt, np.array([-B[1], B[0]]))
    return np.array(r), np.array(n), delta


@dataclass(frozen=True, eq=False)
class ConfigSet:
    """K configurations with their contact data (body frame), ready for the mechanics.

    ``states``: tuple of state IDs; ``state`` (K,): index into ``states``;
    ``use`` (K,): index into :data:`USES`; ``q`` (K, 3); ``delta`` (K, 2) (slot 2 is 0
    for single contacts); ``nc`` (K,); ``points``, ``normals``, ``tangents`` (K, 2, 2);
    ``wn``, ``wt`` (K, 2, 3).
    """

    states: tuple
    state: np.ndarray
    use: np.ndarray
    q: np.ndarray
    delta: np.ndarray
    nc: np.ndarray
    points: np.ndarray
    normals: np.ndarray
    tangents: np.ndarray
    wn: np.ndarray
    wt: np.ndarray

    def __len__(self):
        return len(self.q)

    @property
    def ids(self) -> list[str]:
        """The state ID of every configuration."""
        return [self.states[i] for i in self.state]

    @property
    def uses(self) -> list[str]:
        return [USES[i] for i in self.use]

    @classmethod
    def from_ids(cls, task: Task, ids, q, use="constraint") -> "ConfigSet":
        """Build from a state ID and a configuration per row (the run-record form)."""
        q = np.asarray(q, float).reshape(-1, 3)
        ids = list(ids)
        if len(ids) != len(q):
            raise ValueError(f"{len(ids)} state IDs for {len(q)} configurations")
        if isinstance(use, str):
            use = [use] * len(q)
        for u in use:
            if u not in USES:
                raise ValueError(f"use must be one of {USES}, got {u!r}")
        states = tuple(dict.fromkeys(ids))
        index = {s: k for k, s in enumerate(states)}
        K = len(q)
        pts = np.zeros((K, 2, 2))
        nrm = np.zeros((K, 2, 2))
        nrm[:, 1, 1] = 1.0
        dl = np.zeros((K, 2))
        nc = np.zeros(K, int)
        st = np.array([index[s] for s in ids], int)
        for s, k in index.items():
            rows = np.nonzero(st == k)[0]
            contacts = parse_state(task, s)
            nc[rows] = len(contacts)
            for slot, c in enumerate(contacts):
                r, n, d = contact_geometry(task, c, q[rows])
                pts[rows, slot] = r
                nrm[rows, slot] = n
                dl[rows, slot] = d
        tan = np.stack([-nrm[..., 1], nrm[..., 0]], -1)
        wn, wt = contact_wrenches(pts, nrm)
        return cls(states, st, np.array([USES.index(u) for u in use], int), q, dl, nc,
                   pts, nrm, tan, wn, wt)

    def subset(self, rows) -> "ConfigSet":
        rows = np.asarray(rows)
        return ConfigSet(self.states, self.state[rows], self.use[rows], self.q[rows],
                         self.delta[rows], self.nc[rows], self.points[rows],
                         self.normals[rows], self.tangents[rows], self.wn[rows], self.wt[rows])

    def with_use(self, use: str) -> "ConfigSet":
        return ConfigSet(self.states, self.state, np.full(len(self), USES.index(use)), self.q,
                         self.delta, self.nc, self.points, self.normals, self.tangents,
                         self.wn, self.wt)

    @staticmethod
    def concat(sets) -> "ConfigSet":
        sets = [s for s in sets if s is not None]
        states = tuple(dict.fromkeys(s_id for s in sets for s_id in s.states))
        index = {s: k for k, s in enumerate(states)}
        remap = [np.array([index[x] for x in s.states], int) for s in sets]
        cat = lambda f: np.concatenate([getattr(s, f) for s in sets]) if sets else None
        if not sets:
            raise ValueError("concat needs at least one ConfigSet")
        return ConfigSet(states, np.concatenate([m[s.state] for m, s in zip(remap, sets)]),
                         cat("use"), cat("q"), cat("delta"), cat("nc"), cat("points"),
                         cat("normals"), cat("tangents"), cat("wn"), cat("wt"))
