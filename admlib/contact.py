"""Contact states, their feasible sets and the extremal configurations (docs/theory.md §4, §8).

Thesis §2.2 (contact identification), §2.3.1 (extremals for constraint generation,
the 13-piece ``DP_constant`` decomposition of V-E states), §2.3.2 (extremals for
velocity optimisation).  The thesis found these with genetic algorithms and growth
functions; here they come from exact geometry:

1. every single-point pair Vi-Ej / Ei-Vj is screened by its *local* condition (the
   fixed wedge must lie outside the peg edge, or the peg wedge outside the fixed edge),
   which gives an analytic θ interval whose ends are the "flush" angles;
2. a coarse vectorised (δ, θ) grid, seeded with those flush angles, finds candidates;
3. boundaries are then located by multi-section bracketing on the feasibility
   predicate (penetration ≤ 1e-9, bounds, not assembled) to ~1e-11, and thin
   feasible sets near a pinch are found by a multi-section minimisation of
   f = max(depth − tol, bound_violation) over θ.

A configuration is *feasible* when ``bound_violation ≤ 0`` and
``penetration_depth ≤ TOL``; a state exists iff it has a feasible configuration with δ
strictly inside its edge.

>>> import math
>>> from admlib.geometry import rect_task
>>> an = analyse(rect_task(6))
>>> [s.id for s in an.states]
['V4-E2', 'V7-E4', 'E3-V3', 'E4-V3', 'E6-V4', 'E7-V4', 'V4-E2 E6-V4', 'V7-E4 E4-V3']
>>> s = an.state("E4-V3")                  # peg corner V3 on the hole wall E4
>>> [round(math.degrees(t), 3) for t in s.theta]
[-5.0, 0.0]
>>> d0, d1, lo, hi, _, _ = s.pieces[-1]     # deep in the hole: under 1.1° of play
>>> round(d1, 6), round(math.degrees(lo), 3), hi
(5.9, -1.05, 0.0)
>>> len(an.velocity), an.constraint.uses[0]
(18, 'constraint')
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .configs import ConfigSet, Contact, parse_state
from .feasibility import TOL, feasibility, is_feasible, refine_brackets
from .geometry import Task
from .pair_geometry import (CLUSTER, candidates, flush_angles, pair_params, single_pose,
                            single_theta_range, theta_range, two_point_feasibility,
                            two_point_pose)
from .tolerances import TOUCH

__all__ = ["TOL", "N_PIECES", "ContactState", "Analysis", "enumerate_states",
           "constraint_extremals", "velocity_extremals", "certification_grid", "analyse",
           "feasibility", "is_feasible", "single_theta_range", "state_config", "grid_points"]

N_PIECES = 13       # thesis DP_constant
_ND = 17            # coarse δ rows (plus the two edge ends)
_SUB = 2            # interior δ samples per piece


# ----------------------------------------------------------------------------
# The state record
# ----------------------------------------------------------------------------
@dataclass(frozen=True)
class ContactState:
    """A feasible contact state and its feasible set (docs/theory.md §4, §8).

    ``delta``: one (min, max) pair per contact; ``theta``: (min, max) over the
    feasible set.  Single states carry ``pieces``: the 13 equal δ-pieces of
    [δmin, δmax], each ``(d0, d1, th_lo, th_hi, d_at_lo, d_at_hi)`` (the θ range over
    δ ∈ [d0, d1] and the δ where each end is attained), and ``ends``:
    ``((δmin, θlo, θhi), (δmax, θlo, θhi))``, the feasible θ range at the δ ends.
    Two-point states carry ``arcs``: the feasible θ intervals.
    """

    id: str
    kind: str
    delta: tuple
    theta: tuple
    pieces: tuple = ()
    ends: tuple = ()
    arcs: tuple = ()

    @property
    def n_contacts(self) -> int:
        return 1 if self.kind == "single" else 2


# ----------------------------------------------------------------------------
# Enumeration
# ----------------------------------------------------------------------------
def _single_states(task):
    """The single-point states: (contact index, ContactState) pairs, the pair
    parameters and the flush angles."""
    cands = candidates(task)
    if not cands:
        return [], None, []
    p = pair_params(task, cands)
    flush = flush_angles(task)
    exist, has, u = _existing(task, p, flush)
    if len(exist) == 0:
        return [], p, []
    dmin, dmax = _delta_ends(task, p, flush, exist, has, u)
    # --- θ ranges on the 13 pieces (+ interior samples), interior extrema refined
    nsub = N_PIECES * (_SUB + 1) + 1
    s = np.linspace(0, 1, nsub)
    D = dmin[:, None] + (dmax - dmin)[:, None] * s[None, :]
    E = len(exist)
    h, lo, hi = theta_range(task, p, np.repeat(exist, nsub), D.ravel(), flush)
    h, lo, hi = h.reshape(E, nsub), lo.reshape(E, nsub), hi.reshape(E, nsub)
    ext = _piece_extrema(task, p, flush, exist, D, h, lo, hi)
    states = []
    for e, k in enumerate(exist):
        st = _single_state(cands[k], e, D, h, lo, hi, ext)
        if st is not None:
            states.append((k, st))
    return states, p, flush


def _existing(task, p, flush):
    """The candidates with a feasible configuration strictly inside their edge, on a
    coarse δ grid u (fractions of the edge): (their indices, has (C, len(u)), u)."""
    C = len(p.contacts)
    u = np.concatenate([[0.0, 1e-7], (np.arange(_ND) + 0.5) / _ND, [1 - 1e-7, 1.0]])
    ci = np.repeat(np.arange(C), len(u))
    dl = (p.length[:, None] * u[None, :]).ravel()
    has, _, _ = theta_range(task, p, ci, dl, flush, refine=False, seed_fallback=False)
    has = has.reshape(C, len(u))
    exist = np.nonzero(has[:, 1:-1].any(1))[0]
    if len(exist):
        # rows of the existing states again, now with the thin-set search (a grid miss
        # next to the outermost hit must not be taken for the δ end)
        ce = np.repeat(exist, len(u))
        h2, _, _ = theta_range(task, p, ce, (p.length[exist][:, None] * u[None, :]).ravel(),
                               flush, refine=False)
        has[exist] = h2.reshape(len(exist), len(u))
    return exist, has, u


def _delta_ends(task, p, flush, exist, has, u):
    """δmin and δmax of each existing state: bracketed between the outermost feasible
    row and its infeasible neighbour, then refined."""
    a_l, b_l, a_h, b_h = [], [], [], []
    for k in exist:
        rows = np.nonzero(has[k])[0]
        d = p.length[k] * u
        lo, hi = rows[0], rows[-1]
        a_l.append(d[lo]); b_l.append(d[lo - 1] if lo > 0 else d[lo])
        a_h.append(d[hi]); b_h.append(d[hi + 1] if hi < len(u) - 1 else d[hi])
    cc = np.concatenate([exist, exist])
    a = np.array(a_l + a_h); b = np.array(b_l + b_h)

    def pred(x, live):
        n, m = x.shape
        h, _, _ = theta_range(task, p, np.repeat(cc[live], m), x.ravel(), flush, refine=False)
        return h.reshape(n, m)

    a, _ = refine_brackets(pred, a, b, iters=31, m=1)
    return a[:len(exist)], a[len(exist):]


def _piece_extrema(task, p, flush, exist, D, h, lo, hi):
    """Per (state e, piece j, side 0: θlo, 1: θhi) the extreme θ over the piece and the δ
    where it is attained: the best sample, refined by a multi-section search where it
    lies inside the piece.  Returns {(e, j, side): (value, δ)} (value −θhi for side 1)."""
    span = _SUB + 1
    best = []          # (e, piece, side, value, delta, bracket lo, bracket hi, interior)
    for e in range(len(exist)):
        for j in range(N_PIECES):
            idx = np.arange(j * span, (j + 1) * span + 1)
            ok = h[e, idx]
            if not ok.any():
                continue
            for side, vals in ((0, lo[e, idx]), (1, -hi[e, idx])):
                v = np.where(ok, vals, np.inf)
                i = int(np.argmin(v))
                interior = (0 < i < span and ok[i - 1] and ok[i + 1]
                            and min(v[i - 1], v[i + 1]) > v[i] + 1e-10) or \
                           (0 < i < span and not (ok[i - 1] and ok[i + 1]))
                a_ = D[e, idx[max(i - 1, 0)]]
                b_ = D[e, idx[min(i + 1, span)]]
                best.append([e, j, side, v[i], D[e, idx[i]], a_, b_, interior])
    ref = [b for b in best if b[7]]
    if ref:
        _refine_extrema(task, p, flush, exist, ref)
    return {(b[0], b[1], b[2]): (b[3], b[4]) for b in best}


def _refine_extrema(task, p, flush, exist, ref):
    """Multi-section search (in place) of each interior extremum's δ bracket."""
    ce = np.array([exist[b[0]] for b in ref]); side = np.array([b[2] for b in ref])
    a_ = np.array([b[5] for b in ref]); b_ = np.array([b[6] for b in ref])
    m = 5
    t = np.linspace(0, 1, m)
    for it in range(12):
        x = a_[:, None] + (b_ - a_)[:, None] * t
        hh, ll, uu = theta_range(task, p, np.repeat(ce, m), x.ravel(), flush,
                                 bis=16 if it < 11 else 30)
        v = np.where(side[:, None] == 0, ll.reshape(-1, m), -uu.reshape(-1, m))
        v = np.where(hh.reshape(-1, m), v, np.inf)
        jj = np.argmin(v, 1)
        r = np.arange(len(ref))
        for k, b in enumerate(ref):
            if v[k, jj[k]] < b[3]:
                b[3], b[4] = float(v[k, jj[k]]), float(x[k, jj[k]])
        a_, b_ = x[r, np.maximum(jj - 1, 0)], x[r, np.minimum(jj + 1, m - 1)]


def _single_state(c, e, D, h, lo, hi, ext):
    """The ContactState of candidate c (row e), or None when no piece is feasible."""
    span = _SUB + 1
    pieces = []
    for j in range(N_PIECES):
        if (e, j, 0) not in ext:
            continue
        (vl, dl_), (vh, dh_) = ext[(e, j, 0)], ext[(e, j, 1)]
        pieces.append((float(D[e, j * span]), float(D[e, (j + 1) * span]), float(vl),
                       float(-vh), float(dl_), float(dh_)))
    rows = np.nonzero(h[e])[0]
    if not pieces or len(rows) == 0:
        return None
    i0, i1 = rows[0], rows[-1]
    ends = ((float(D[e, i0]), float(lo[e, i0]), float(hi[e, i0])),
            (float(D[e, i1]), float(lo[e, i1]), float(hi[e, i1])))
    th = (min(pc[2] for pc in pieces), max(pc[3] for pc in pieces))
    return ContactState(c.id, "single", ((float(D[e, i0]), float(D[e, i1])),), th,
                        tuple(pieces), ends)


def _canonical(c1: Contact, c2: Contact):
    key = lambda c: (0 if c.kind == "VE" else 1, c.fixed, c.peg)
    return (c1, c2) if key(c1) <= key(c2) else (c2, c1)


def _two_point_states(task, p, singles, flush, n_grid=161):
    out = []
    pairs = []
    for x in range(len(singles)):
        for y in range(x + 1, len(singles)):
            (k1, s1), (k2, s2) = singles[x], singles[y]
            c1, c2 = p.contacts[k1], p.contacts[k2]
            lo, hi = max(s1.theta[0], s2.theta[0]), min(s1.theta[1], s2.theta[1])
            if hi < lo:
                continue
            if _canonical(c1, c2)[0] is not c1:
                k1, k2 = k2, k1
            pairs.append((k1, k2, lo, hi))
    if not pairs:
        return out
    P = len(pairs)
    i1 = np.array([x[0] for x in pairs]); i2 = np.array([x[1] for x in pairs])
    lo = np.array([x[2] for x in pairs]); hi = np.array([x[3] for x in pairs])
    u = np.linspace(0, 1, n_grid)
    g = [lo[:, None] + (hi - lo)[:, None] * u]
    cl = np.array(CLUSTER)
    g += [np.minimum(lo[:, None] + cl, hi[:, None]), np.maximum(hi[:, None] - cl, lo[:, None])]
    if len(flush):
        g.append(np.clip(flush[None, :], lo[:, None], hi[:, None]))
    G = np.sort(np.concatenate(g, 1), 1)
    ok = two_point_feasibility(task, p, i1[:, None], i2[:, None], G, strict=True) <= 0
    # runs of feasible samples -> arcs; bracket each end
    runs = []
    for r in range(P):
        o = ok[r]
        if not o.any():
            continue
        d = np.diff(np.concatenate([[0], o.astype(int), [0]]))
        starts, stops = np.nonzero(d == 1)[0], np.nonzero(d == -1)[0] - 1
        for s0, s1 in zip(starts, stops):
            runs.append((r, G[r, s0], G[r, max(s0 - 1, 0)], G[r, s1], G[r, min(s1 + 1, G.shape[1] - 1)]))
    if not runs:
        return out
    R = np.array([x[0] for x in runs])
    a = np.array([x[1] for x in runs] + [x[3] for x in runs])
    b = np.array([x[2] for x in runs] + [x[4] for x in runs])
    RR = np.concatenate([R, R])

    def pred(x, live):
        return two_point_feasibility(task, p, i1[RR[live], None], i2[RR[live], None], x) <= 0

    a, _ = refine_brackets(pred, a, b)
    n = len(runs)
    by_pair = {}
    for j in range(n):
        by_pair.setdefault(R[j], []).append((float(a[j]), float(a[n + j])))
    for r, arcs in by_pair.items():
        arcs = sorted(arcs)
        th = np.concatenate([np.linspace(x0, x1, 81) for x0, x1 in arcs])
        _, dl = two_point_pose(p, i1[r], i2[r], th)
        c1, c2 = p.contacts[i1[r]], p.contacts[i2[r]]
        delta = tuple((float(np.nanmin(dl[:, j])), float(np.nanmax(dl[:, j]))) for j in (0, 1))
        out.append(ContactState(f"{c1.id} {c2.id}", "two-point", delta,
                                (arcs[0][0], arcs[-1][1]), arcs=tuple(arcs)))
    return out


def _state_key(s: ContactState):
    cs = []
    for part in s.id.split():
        kind = 0 if part[0] == "V" else 1
        f, g = part.split("-")
        cs.append((kind, int(f[1:]), int(g[1:])))
    return (0 if s.kind == "single" else 1, cs)


def enumerate_states(task: Task, two_point: bool = True) -> list[ContactState]:
    """All feasible contact states of a task: singles then two-point, in thesis order
    (V-E before E-V, then by fixed feature, then by peg feature).

    >>> from admlib.geometry import tri_task
    >>> [s.id for s in enumerate_states(tri_task(3))]        # doctest: +NORMALIZE_WHITESPACE
    ['V4-E2', 'V6-E3', 'E3-V3', 'E4-V3', 'E5-V3', 'E6-V3', 'V4-E2 E5-V3', 'V6-E3 E4-V3']
    """
    singles, p, flush = _single_states(task)
    out = [s for _, s in singles]
    if two_point and singles:
        out += _two_point_states(task, p, singles, flush)
    return sorted(out, key=_state_key)


# ----------------------------------------------------------------------------
# Extremal sets (docs/theory.md §8)
# ----------------------------------------------------------------------------
def _dedupe(ids, q, uses=None):
    seen, keep = set(), []
    for k, (s, qq) in enumerate(zip(ids, q)):
        key = (s, tuple(np.round(qq, 12)), None if uses is None else uses[k])
        if key not in seen:
            seen.add(key)
            keep.append(k)
    return keep


def _build(task, ids, qs, use):
    if not ids:
        return ConfigSet.from_ids(task, [], np.zeros((0, 3)), use)
    q = np.array(qs, float).reshape(-1, 3)
    keep = _dedupe(ids, q)
    return ConfigSet.from_ids(task, [ids[k] for k in keep], q[keep], use)


def state_config(task, s: ContactState, delta, theta):
    """q of state s at (δ, θ) (two-point: at θ), by the same arithmetic that the
    feasibility search used, so a point found feasible stays feasible bit for bit."""
    cs = parse_state(task, s.id)
    p = pair_params(task, cs)
    theta = np.asarray(theta, float)
    if s.kind == "single":
        return single_pose(p, np.zeros(theta.shape, int), np.asarray(delta, float), theta)
    return two_point_pose(p, 0, 1, theta)[0]


def constraint_extremals(task: Task, states) -> ConfigSet:
    """Constraint extremals (thesis §2.3.1, docs/theory.md §8): Vi-Ej states give the 4 corners of
    each of their 13 δ-pieces' (δ, θ) boxes; Ei-Vj states the 4 corners of the whole box;
    two-point states the ends of each arc and 12 interior points (13 equal pieces).
    Corners may penetrate; that is intended (conservative)."""
    ids, qs = [], []
    for s in states:
        if s.kind == "single":
            if s.id.startswith("V"):
                boxes = [(pc[0], pc[1], pc[2], pc[3]) for pc in s.pieces]
            else:
                boxes = [(s.delta[0][0], s.delta[0][1], s.theta[0], s.theta[1])]
            for d0, d1, t0, t1 in boxes:
                for d in (d0, d1):
                    for t in (t0, t1):
                        ids.append(s.id)
                        qs.append(state_config(task, s, d, t))
        else:
            for t0, t1 in s.arcs:
                th = np.linspace(t0, t1, N_PIECES + 1)
                q = state_config(task, s, None, th)
                ids += [s.id] * len(th)
                qs += list(q)
    return _build(task, ids, qs, "constraint")


def velocity_extremals(task: Task, states) -> ConfigSet:
    """Velocity extremals (thesis §2.3.2, docs/theory.md §8): the smallest and largest feasible θ
    at δmin and at δmax of each single state, and the ends of each two-point arc; all
    non-penetrating; assembled ones (y within 1e-9 of y_s) are dropped."""
    ids, qs = [], []
    for s in states:
        if s.kind == "single":
            for d, t0, t1 in s.ends:
                for t in (t0, t1):
                    ids.append(s.id)
                    qs.append(state_config(task, s, d, t))
        else:
            for t0, t1 in s.arcs:
                for t in (t0, t1):
                    ids.append(s.id)
                    qs.append(state_config(task, s, None, t))
    keep = [k for k, q in enumerate(qs) if q[1] > task.y_assembled + TOUCH]
    return _build(task, [ids[k] for k in keep], [qs[k] for k in keep], "velocity")


def grid_points(task: Task, s: ContactState, n_delta: int, n_theta: int, n_two: int,
                flush=None) -> np.ndarray:
    """The grid of one state, feasible or not, (N, 3): n_delta δ rows of a single state,
    each with n_theta θ over that row's feasible θ range; n_two θ per two-point arc."""
    flush = flush_angles(task) if flush is None else flush
    if s.kind == "single":
        (c,) = parse_state(task, s.id)
        p = pair_params(task, [c])
        d = np.linspace(s.delta[0][0], s.delta[0][1], n_delta)
        has, lo, hi = theta_range(task, p, np.zeros(n_delta, int), d, flush)
        d, lo, hi = d[has], lo[has], hi[has]
        t = lo[:, None] + (hi - lo)[:, None] * np.linspace(0, 1, n_theta)
        dd = np.broadcast_to(d[:, None], t.shape)
        return single_pose(p, np.zeros(t.shape, int), dd, t).reshape(-1, 3)
    th = np.concatenate([np.linspace(a, b, n_two) for a, b in s.arcs])
    return np.atleast_2d(state_config(task, s, None, th))


def certification_grid(task: Task, states, n_delta: int = 41, n_theta: int = 21,
                       n_two: int = 81) -> ConfigSet:
    """Dense feasible configurations (docs/theory.md §8, certification): n_delta δ rows per
    single state, each with n_theta θ over that row's feasible θ range; n_two θ per
    two-point arc.  Only feasible points are kept."""
    if n_delta < 2 or n_theta < 2 or n_two < 2:
        raise ValueError(f"grid sizes must be ≥ 2, got {n_delta}, {n_theta}, {n_two}")
    ids, qs = [], []
    flush = flush_angles(task)
    for s in states:
        q = grid_points(task, s, n_delta, n_theta, n_two, flush)
        q = q[is_feasible(task, q)]
        ids += [s.id] * len(q)
        qs += list(q)
    return _build(task, ids, qs, "certification")


@dataclass(frozen=True, eq=False)
class Analysis:
    """States and extremal sets of a task (see :func:`analyse`)."""

    task: Task
    states: tuple
    constraint: ConfigSet
    velocity: ConfigSet
    two_point: bool = True
    _cert: dict = field(default_factory=dict, repr=False)

    def state(self, state_id: str) -> ContactState:
        for s in self.states:
            if s.id == state_id:
                return s
        raise KeyError(f"no state {state_id!r}; states are {[s.id for s in self.states]}")

    @property
    def ids(self) -> list[str]:
        return [s.id for s in self.states]

    def certification(self, n_delta=41, n_theta=21, n_two=81) -> ConfigSet:
        key = (n_delta, n_theta, n_two)
        if key not in self._cert:
            self._cert[key] = certification_grid(self.task, self.states, *key)
        return self._cert[key]

    def to_json(self) -> list:
        """The ``states --json`` form: one entry per state."""
        out = []
        for s in self.states:
            ex = []
            for cs in (self.constraint, self.velocity):
                for sid, q, u in zip(cs.ids, cs.q, cs.uses):
                    if sid == s.id:
                        ex.append({"q": [float(v) for v in q], "use": u})
            out.append({"id": s.id, "kind": s.kind, "delta": [list(d) for d in s.delta],
                        "theta": list(s.theta), "extremals": ex})
        return out


def analyse(task: Task, two_point: bool = True) -> Analysis:
    """States plus constraint and velocity extremals; cached on the task."""
    key = ("contact.analyse", two_point)
    if key in task._cache:
        return task._cache[key]
    states = tuple(enumerate_states(task, two_point))
    an = Analysis(task, states, constraint_extremals(task, states),
                  velocity_extremals(task, states), two_point)
    task._cache[key] = an
    return an
