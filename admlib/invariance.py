"""Invariant misalignment bounds (docs/theory.md §16): the motion must not leave the
bounds over which error reduction is certified.

The bounds are a box in (x_T, y_T, θ): the tip's lateral position, the tip's height
above its assembled height, and the peg's rotation.  A configuration on a face of the
box must move strictly back inside at every friction corner.  Each face has an outward
covector g in body-twist coordinates (outward rate = g·t for a body twist t):

- x faces: g = ±(cos θ, −sin θ, −cos θ·p_y − sin θ·p_x), the tip's world ẋ for the tip
  p = (p_x, p_y) in the body frame;
- the upper y face: g = (sin θ, cos θ, −sin θ·p_y + cos θ·p_x), the tip's ẏ;
- θ faces: g = ±(0, 0, L), with L the largest distance from the tip to a peg vertex,
  so that the rate is the speed at which the farthest vertex is turned outward.

The condition is −g·t ≥ m_min, the same form as a vertex's closing rate
(:func:`admlib.reduction.margin_matrix`: rate = −E·t ≥ m_min).  So each face a
configuration lies on is one more row of its margin matrix, and the optimiser, the
friction corners, the certification and the exchange treat it like a vertex.  A
configuration counts as on a face when it is feasible and within ``FACE_TOL`` of it.

The lower y face is the assembled height (the goal) and needs no condition.  Free
motion at t0 = (0, −1, 0) (docs/theory.md §3) keeps θ and x_T and lowers the tip: on an
x or θ face it moves along the face, never across it, and it leaves the upper y face
inward; the box is invariant under free motion without a condition.
"""
from __future__ import annotations

import numpy as np

from .configs import ConfigSet, parse_state
from .contact import N_PIECES, feasibility
from .pair_geometry import pair_params as _contact_params
from .pair_geometry import single_pose as _q_single
from .geometry import Task

__all__ = ["FACES", "FACE_TOL", "face_rows", "face_rates", "face_extremals", "face_segments",
           "turn_length", "theta_face_certificate"]

FACES = ("x_lo", "x_hi", "y_hi", "theta_lo", "theta_hi")
FACE_TOL = 1e-9          # a configuration within this of a face lies on it (W, rad)
_FEAS_TOL = 1e-9         # feasibility on a face: the face's own bound term is ~1e-16
_N_FACE = 201            # samples of a face curve before its ends are bisected
_BISECT = 48


def turn_length(task: Task) -> float:
    """L: the largest distance from the tip to a peg vertex (the θ faces' scale)."""
    d = np.asarray(task.peg) - np.asarray(task.tip)
    return float(np.hypot(d[:, 0], d[:, 1]).max())


def _covectors(task: Task, q):
    """Outward covectors of the five faces at q (K, 3): (K, 5, 3)."""
    q = np.asarray(q, float).reshape(-1, 3)
    c, s = np.cos(q[:, 2]), np.sin(q[:, 2])
    px, py = task.tip
    gx = np.stack([c, -s, -c * py - s * px], -1)
    gy = np.stack([s, c, -s * py + c * px], -1)
    L = turn_length(task)
    gt = np.tile([0.0, 0.0, L], (len(q), 1))
    return np.stack([-gx, gx, gy, -gt, gt], 1)


def _face_distance(task: Task, q):
    """Distance of q (K, 3) to each face's plane (K, 5)."""
    from .geometry import tip_world
    q = np.asarray(q, float).reshape(-1, 3)
    T = tip_world(task, q)
    b = task.bounds
    dy = T[:, 1] - task.tip[1]
    return np.abs(np.stack([T[:, 0] - b.x_tip[0], T[:, 0] - b.x_tip[1], dy - b.y_tip[1],
                            q[:, 2] - b.theta[0], q[:, 2] - b.theta[1]], -1))


def face_rows(task: Task, q):
    """Margin-matrix rows of the bound faces at configurations q (K, 3).

    Returns (G, off): G (K, 5, 3) the outward covectors, ``off`` (K, 5) true where q is
    not on that face (or not feasible), so that the row is skipped like a vertex at home.
    """
    q = np.asarray(q, float).reshape(-1, 3)
    G = _covectors(task, q)
    on = _face_distance(task, q) <= FACE_TOL
    rows = np.nonzero(on.any(1))[0]
    if len(rows):
        ok = feasibility(task, q[rows]) <= _FEAS_TOL
        on[rows[~ok]] = False
    return G, ~on


def face_rates(task: Task, q, t):
    """Inward rates −g·t of body twists t (…, K, 3) at configurations q (K, 3), shape
    (…, K, 5), NaN on the faces a configuration does not lie on: the quantity the
    condition bounds below by m_min."""
    q = np.asarray(q, float).reshape(-1, 3)
    G, off = face_rows(task, q)
    r = -np.einsum("kfj,...kj->...kf", G, np.asarray(t, float))
    return np.where(off, np.nan, r)


# ----------------------------------------------------------------------------
# The faces of a state's feasible set
# ----------------------------------------------------------------------------
def _intervals(fun, a, b, n=_N_FACE):
    """Sub-intervals of [a, b] where ``fun(x) ≤ 0`` (vectorised), ends bisected."""
    if not b > a:
        x = np.array([a])
        return [(a, a)] if fun(x)[0] <= 0 else []
    x = np.linspace(a, b, n)
    ok = fun(x) <= 0
    out = []
    k = 0
    while k < n:
        if not ok[k]:
            k += 1
            continue
        j = k
        while j + 1 < n and ok[j + 1]:
            j += 1
        lo, hi = x[k], x[j]
        if k > 0:
            lo = _bisect(fun, x[k - 1], x[k])
        if j < n - 1:
            hi = _bisect(fun, x[j + 1], x[j])
        out.append((float(lo), float(hi)))
        k = j + 1
    return out


def _bisect(fun, bad, good):
    """The feasible end between an infeasible and a feasible point."""
    bad, good = float(bad), float(good)
    for _ in range(_BISECT):
        m = 0.5 * (bad + good)
        if fun(np.array([m]))[0] <= 0:
            good = m
        else:
            bad = m
    return good


def face_segments(task: Task, state) -> list:
    """The pieces of a single state's feasible set on the bound faces.

    Returns a list of (face, qfun, a, b): ``qfun(x)`` gives configurations on the face
    for parameters x in [a, b] (δ on a θ face, θ on a tip face).  Two-point states meet
    a face only at an end of an arc (the arcs are the feasible θ sets), so they have no
    segments: their arc ends are checked as points."""
    if state.kind != "single":
        return []
    (c,) = parse_state(task, state.id)
    p = _contact_params(task, [c])
    d0, d1 = state.delta[0]
    th0, th1 = state.theta
    out = []
    b = task.bounds
    z = lambda x: np.zeros(np.shape(x), int)
    for name, th in (("theta_lo", b.theta[0]), ("theta_hi", b.theta[1])):
        if not (th0 - 1e-9 <= th <= th1 + 1e-9):
            continue
        qf = (lambda x, th=th: _q_single(p, z(x), np.asarray(x, float),
                                         np.full(np.shape(x), th)))
        for lo, hi in _intervals(lambda x, qf=qf: feasibility(task, qf(x)) - _FEAS_TOL, d0, d1):
            out.append((name, qf, lo, hi))
    # tip faces: T_c(δ, θ) = [A − R(C − tip)]_c + δ·[B − R·D]_c is affine in δ at fixed θ
    A, B, C, D = p.A[0], p.B[0], p.C[0], p.D[0]
    tip = np.asarray(task.tip, float)
    for name, comp, X in (("x_lo", 0, b.x_tip[0]), ("x_hi", 0, b.x_tip[1]),
                          ("y_hi", 1, b.y_tip[1] + task.tip[1])):
        def delta_at(th, comp=comp, X=X):
            th = np.asarray(th, float)
            cth, sth = np.cos(th), np.sin(th)
            w = C - tip
            rw = (cth * w[0] - sth * w[1]) if comp == 0 else (sth * w[0] + cth * w[1])
            rd = (cth * D[0] - sth * D[1]) if comp == 0 else (sth * D[0] + cth * D[1])
            base = A[comp] - rw
            slope = B[comp] - rd
            with np.errstate(divide="ignore", invalid="ignore"):
                return np.where(np.abs(slope) > 1e-12, (X - base) / slope, np.nan)

        def qf(th, delta_at=delta_at):
            th = np.asarray(th, float)
            return _q_single(p, z(th), delta_at(th), th)

        def f(th, qf=qf, delta_at=delta_at):
            d = delta_at(th)
            val = feasibility(task, np.nan_to_num(qf(th), nan=1e9)) - _FEAS_TOL
            outside = ~np.isfinite(d) | (d < d0 - 1e-12) | (d > d1 + 1e-12)
            return np.where(outside, np.inf, val)

        for lo, hi in _intervals(f, th0, th1):
            out.append((name, qf, lo, hi))
    return out


def face_extremals(task: Task, states) -> ConfigSet:
    """Constraint extremals of the invariance conditions: on every face segment of every
    single state, its two ends and ``N_PIECES − 1`` equally spaced interior points.  (The
    two-point states' arc ends are constraint extremals already.)"""
    ids, qs = [], []
    for st in states:
        for _name, qf, a, b in face_segments(task, st):
            x = np.linspace(a, b, N_PIECES + 1) if b > a else np.array([a])
            q = np.atleast_2d(qf(x))
            ids += [st.id] * len(q)
            qs += list(q)
    if not ids:
        return ConfigSet.from_ids(task, [], np.zeros((0, 3)), "constraint")
    return ConfigSet.from_ids(task, ids, np.array(qs), "constraint")


# ----------------------------------------------------------------------------
# Whether any admittance can keep the θ faces invariant: a linear programme
# ----------------------------------------------------------------------------
def theta_face_certificate(task: Task, states=None):
    """The best strict-invariance slack that any admittance can reach on the θ faces, at
    μ' = 0 (docs/theory.md §16.3).

    At a single contact pressed by the nominal motion (w_n·t0 < 0) the held motion is
    t = t0 + φ·A·w_n with φ > 0, so ω = φ·(a3·w_n), a3 = (a13, a23, a33) the third row
    of A.  The θ-face condition sign(θ)·ω < 0 is then a strict linear inequality in a3,
    homogeneous, and every positive-definite A has a33 > 0.  With a33 = 1 the linear
    programme  max s  s.t.  sign(θ_k)·(a3·w_k) + s·|w_k| ≤ 0  over every such face
    extremal k  has optimum s* > 0 exactly when some admittance turns the peg back at
    all of them.  Returns (s*, rows, the row that binds at the optimum: its state and q).
    """
    from scipy.optimize import linprog
    from .contact import analyse
    states = analyse(task).states if states is None else states
    fe = face_extremals(task, states)
    if not len(fe):
        return None, 0, None
    _G, off = face_rows(task, fe.q)
    on = ~off[:, 3:5]
    rows, sgn, keep = [], [], []
    for k in range(len(fe)):
        if fe.nc[k] != 1 or not on[k].any():
            continue
        w = fe.wn[k, 0]
        if w @ task.t0 >= 0:
            continue
        for side in np.nonzero(on[k])[0]:
            s = 1.0 if side == 1 else -1.0
            rows.append(s * w / np.linalg.norm(w))
            sgn.append(s)
            keep.append(k)
    if not rows:
        return None, 0, None
    R = np.array(rows)
    A_ub = np.hstack([R, np.ones((len(R), 1))])
    res = linprog([0, 0, 0, -1.0], A_ub=A_ub, b_ub=np.zeros(len(R)),
                  bounds=[(None, None), (None, None), (1.0, 1.0), (None, 10.0)],
                  method="highs")
    if res.status != 0:
        raise RuntimeError(f"θ-face programme failed: {res.message}")
    s_star = float(-res.fun)
    slack = A_ub @ res.x
    j = int(np.argmax(slack))
    k = keep[j]
    return s_star, len(R), {"state": fe.ids[k], "q": fe.q[k].tolist(),
                            "face": "theta_hi" if sgn[j] > 0 else "theta_lo"}
