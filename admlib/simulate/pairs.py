"""Feature pairs, gaps and the planar exponential for the insertion simulator (docs/theory.md §1, §4).

Every candidate single-point contact of a task is a *pair*: a convex vertex of the
fixed part against a peg edge (Vi-Ej) or a fixed edge against a peg vertex (Ei-Vj).
For each pair and pose the signed gap g (> 0: apart, < 0: the point is behind the
edge's line) and the foot λ (the δ of docs/theory.md §4 the contact would have) are computed
for a whole batch of poses at once.  Pairs are listed in the thesis's state order
(V-E before E-V, then by fixed feature, then by peg feature), so sorting two pair
indices gives a two-point state's canonical ID.

>>> from admlib.geometry import rect_task
>>> pr = task_pairs(rect_task(6))
>>> pr.ids[:3], len(pr.ids)
(('V1-E1', 'V1-E2', 'V1-E3'), 72)
>>> g, lam = pr.gaps(np.array([[-1.25, 8.0, 0.0]]))   # peg high above the left chamfer
>>> float(g[0, pr.index("E3-V3")].round(6)) > 0
True
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..configs import Contact
from ..geometry import Task
from ..pair_geometry import convex_corners, pair_params
from ..penetration import polygon_distance

__all__ = ["Pairs", "task_pairs", "expo", "state_id"]


@dataclass(frozen=True, eq=False)
class Pairs:
    """The candidate pairs of a task, as arrays over pairs P.

    ``ev`` (P,): Ei-Vj pair; ``base``, ``u``, ``length``: the edge (start, unit
    direction, length), world frame for Ei-Vj and body frame for Vi-Ej; ``pt``: the
    vertex (peg vertex in the body frame for Ei-Vj, fixed vertex in the world frame
    for Vi-Ej).
    """

    contacts: tuple
    ids: tuple
    ev: np.ndarray
    base: np.ndarray
    u: np.ndarray
    length: np.ndarray
    pt: np.ndarray
    vertex: np.ndarray       # the pair's vertex: peg vertex (Ei-Vj) or corner index (Vi-Ej)
    peg: np.ndarray
    fixed: np.ndarray
    corners: np.ndarray      # the convex vertices of the fixed part (world)

    @property
    def n_clear(self) -> int:
        return len(self.peg) + len(self.corners)

    def clear_column(self, idx):
        """The :meth:`clearances` column of each pair in ``idx``: its vertex's."""
        idx = np.asarray(idx)
        return np.where(self.ev[idx], self.vertex[idx], len(self.peg) + self.vertex[idx])

    def clearances(self, q):
        """Signed distances (K, n + m), negative inside: of every peg vertex from the
        fixed part's solid, then of every convex fixed vertex from the peg.  Continuous
        in q, so that a root of one of them is a first touching."""
        q = np.asarray(q, float)
        c, s = np.cos(q[:, 2])[:, None], np.sin(q[:, 2])[:, None]
        P, C = self.peg, self.corners
        W = np.stack([c * P[:, 0] - s * P[:, 1] + q[:, 0, None],
                      s * P[:, 0] + c * P[:, 1] + q[:, 1, None]], -1)        # (K, n, 2)
        dx, dy = C[:, 0] - q[:, 0, None], C[:, 1] - q[:, 1, None]
        B = np.stack([c * dx + s * dy, -s * dx + c * dy], -1)              # (K, m, 2)
        d1, in1 = polygon_distance(W, self.fixed)
        d2, in2 = polygon_distance(B, P)
        return np.concatenate([np.where(in1, -d1, d1), np.where(in2, -d2, d2)], 1)

    def index(self, pair_id: str) -> int:
        try:
            return self.ids.index(pair_id)
        except ValueError:
            raise KeyError(f"no candidate pair {pair_id!r} on this task") from None

    def gaps(self, q, cols=None):
        """Signed gaps g and feet λ, each (K, P) (or (K, len(cols)) for a column subset)."""
        q = np.asarray(q, float)
        sl = slice(None) if cols is None else cols
        ev, base, u, pt = self.ev[sl], self.base[sl], self.u[sl], self.pt[sl]
        c, s = np.cos(q[:, 2])[:, None], np.sin(q[:, 2])[:, None]
        x, y = q[:, 0, None], q[:, 1, None]
        # Ei-Vj: the peg vertex in the world, against the fixed edge
        wx = c * pt[:, 0] - s * pt[:, 1] + x
        wy = s * pt[:, 0] + c * pt[:, 1] + y
        # Vi-Ej: the fixed vertex in the body frame, against the peg edge
        dx, dy = pt[:, 0] - x, pt[:, 1] - y
        bx, by = c * dx + s * dy, -s * dx + c * dy
        px = np.where(ev, wx, bx) - base[:, 0]
        py = np.where(ev, wy, by) - base[:, 1]
        cr = u[:, 0] * py - u[:, 1] * px
        g = np.where(ev, cr, -cr)          # fixed part: free space left; peg: outside right
        lam = u[:, 0] * px + u[:, 1] * py
        return g, lam

    def gap_rows(self, q, idx):
        """Gap and foot of one pair per row: ``idx`` (K,) → g, λ each (K,)."""
        q = np.asarray(q, float)
        ev, base, u, pt = self.ev[idx], self.base[idx], self.u[idx], self.pt[idx]
        c, s = np.cos(q[:, 2]), np.sin(q[:, 2])
        wx = c * pt[:, 0] - s * pt[:, 1] + q[:, 0]
        wy = s * pt[:, 0] + c * pt[:, 1] + q[:, 1]
        dx, dy = pt[:, 0] - q[:, 0], pt[:, 1] - q[:, 1]
        bx, by = c * dx + s * dy, -s * dx + c * dy
        px = np.where(ev, wx, bx) - base[:, 0]
        py = np.where(ev, wy, by) - base[:, 1]
        cr = u[:, 0] * py - u[:, 1] * px
        return np.where(ev, cr, -cr), u[:, 0] * px + u[:, 1] * py

    def contact_frames(self, q, idx):
        """Body-frame contact points and unit normals (force on the peg) of pairs ``idx``
        (K,) at poses q (K, 3): each (K, 2)."""
        q = np.asarray(q, float)
        ev, u, pt = self.ev[idx], self.u[idx], self.pt[idx]
        c, s = np.cos(q[:, 2]), np.sin(q[:, 2])
        nwx, nwy = -u[:, 1], u[:, 0]                       # fixed edge: into free space
        n_ev = np.stack([c * nwx + s * nwy, -s * nwx + c * nwy], -1)
        n_ve = np.stack([-u[:, 1], u[:, 0]], -1)           # peg edge: inward normal
        dx, dy = pt[:, 0] - q[:, 0], pt[:, 1] - q[:, 1]
        r_ve = np.stack([c * dx + s * dy, -s * dx + c * dy], -1)
        e = ev[:, None]
        return np.where(e, pt, r_ve), np.where(e, n_ev, n_ve)

    def gap_gradient(self, q, idx):
        """∂g/∂(x, y) of pairs ``idx`` at q (world, unit): (K, 2)."""
        ev, u = self.ev[idx], self.u[idx]
        c, s = np.cos(q[:, 2]), np.sin(q[:, 2])
        n_ev = np.stack([-u[:, 1], u[:, 0]], -1)
        # g = n_out·(Rᵀ(a − p) − V) with n_out = (u_y, −u_x): ∂g/∂p = −R n_out
        nx, ny = u[:, 1], -u[:, 0]
        n_ve = -np.stack([c * nx - s * ny, s * nx + c * ny], -1)
        return np.where(ev[:, None], n_ev, n_ve)


def task_pairs(task: Task) -> Pairs:
    """All candidate pairs of a task (cached on it): Vi-Ej for every convex fixed vertex
    and every peg edge, Ei-Vj for every fixed edge and every peg vertex, their edges and
    vertices from :func:`admlib.pair_geometry.pair_params`."""
    key = ("simulate.pairs", task.peg.tobytes(), task.fixed.tobytes())
    if key in task._cache:
        return task._cache[key]
    fx, pg = task.fixed, task.peg
    corner = convex_corners(fx)
    contacts = ([Contact("VE", i, j) for i in corner for j in range(len(pg))]
                + [Contact("EV", i, j) for i in range(len(fx)) for j in range(len(pg))])
    p = pair_params(task, contacts)                  # the pair geometry, written once
    ev = np.array([c.kind == "EV" for c in contacts], bool)
    e = ev[:, None]
    vx = np.array([c.peg if c.kind == "EV" else corner.index(c.fixed) for c in contacts], int)
    pr = Pairs(tuple(contacts), tuple(c.id for c in contacts), ev, np.where(e, p.A, p.C),
               np.where(e, p.B, p.D), p.length, np.where(e, p.C, p.A), vx,
               np.array(pg, float), np.array(fx, float),
               np.array(fx, float)[corner].reshape(-1, 2))
    task._cache[key] = pr
    return pr


def state_id(pairs: Pairs, held) -> str:
    """The state ID of a held set (pair indices, −1 for an empty slot); 'free' if none.

    >>> from admlib.geometry import rect_task
    >>> pr = task_pairs(rect_task(6))
    >>> state_id(pr, [pr.index("E6-V4"), pr.index("V4-E2")]), state_id(pr, [-1, -1])
    ('V4-E2 E6-V4', 'free')
    """
    h = sorted(int(k) for k in held if k >= 0)
    return " ".join(pairs.ids[k] for k in h) if h else "free"


def expo(q, tw):
    """q·exp(tw): move poses q (K, 3) by body twists tw (K, 3) held for unit time, the
    exact planar exponential (docs/theory.md §1).

    >>> expo(np.array([[0.0, 0.0, 0.0]]), np.array([[0.0, 1.0, np.pi]])).round(12).tolist()
    [[-0.636619772368, 0.0, 3.14159265359]]
    """
    q = np.asarray(q, float)
    tw = np.asarray(tw, float)
    w = tw[:, 2]
    small = np.abs(w) < 1e-6
    ws = np.where(small, 1.0, w)
    wm = np.where(small, w, 0.0)            # the series only where it is used (no overflow)
    w2 = wm * wm
    sw = np.where(small, 1.0 - w2 / 6.0 + w2 * w2 / 120.0, np.sin(w) / ws)
    cw = np.where(small, wm / 2.0 - wm * w2 / 24.0, (1.0 - np.cos(w)) / ws)
    dx = sw * tw[:, 0] - cw * tw[:, 1]
    dy = cw * tw[:, 0] + sw * tw[:, 1]
    c, s = np.cos(q[:, 2]), np.sin(q[:, 2])
    return np.stack([q[:, 0] + c * dx - s * dy, q[:, 1] + s * dx + c * dy, q[:, 2] + w], -1)
