"""Certification without gaps (docs/theory.md §8): the margin and the validity of the
motion over the whole feasible set of every contact state, not only at grid samples.

Within one contact state the motion's mode and validity change only where one of a
finite list of smooth functions of the configuration changes sign: the contacts'
nominal normal and sliding speeds (w_n·t0, w_t·t0), each held contact's denominator
w_n·A·w, the sliding and separation speeds multiplied by that denominator, and for
two held contacts the determinant of the 2×2 system with its two numerators and the
two sliding speeds multiplied by it.  Within a piece where all of them keep their sign,
each vertex's closing rate is smooth, and so is its excess over m_min.

The certificate samples each state's set — (δ, θ) cells of a single state, θ cells of
a two-point arc — and splits every cell where one of those functions might change sign
or come close to zero inside: the endpoint and midpoint values disagree in sign, their
quadratic interpolant changes sign inside the cell, or the smallest of them is below
the second difference (the size of the terms the quadratic does not model).  Cells are
split until no function is at risk or the cell is narrower than ``min_width``; at that
width a sign change is located to that precision and the points on both sides of it are
checked.  Single contacts are checked at the friction corners μ' ∈ {0, μ}, where every
condition, multiplied by its positive denominator, is linear in μ' (so the corners are
exact); two-point states also on an 8 × 8 grid of (μ'1, μ'2) ∈ [0, μ]², because the
uniqueness of the consistent mode is not a multilinear condition and may fail inside.
"""
from __future__ import annotations

import time

import numpy as np

from ..configs import ConfigSet, parse_state
from ..contact import is_feasible, state_config
from ..pair_geometry import flush_angles, pair_params, single_pose, theta_range
from ..geometry import Task
from ..invariance import face_segments
from ..reduction import constraint_margins, constraint_matrix
from ..mechanics import (contact_products, cramer, denominator, friction_sign, held_matrix,
                         normal_speed, slide_one, slide_two)
from ..motion import resolve_corners
from ..screws import admittance_from_params
from ..tolerances import SIGN_ZERO, TIE

__all__ = ["Certificate", "certify", "certify_exchange", "indicators", "cell_at_risk",
           "METHOD"]

METHOD = "adaptive-sign-refinement/1"
N_FRICTION_TWO = 8


class Certificate:
    """The outcome of :func:`certify`: every point checked (a :class:`ConfigSet`), its
    worst margin over the frictions checked (−inf when invalid), the violators, how the
    sets were refined, and ``mu``: the certificate covers μ' ∈ [0, mu] (``mu_range``).
    It shows the whole feasible set only when ``complete``: no state's refinement
    stopped at its point budget (docs/run-record.md, ``result.status``)."""

    def __init__(self, points: ConfigSet, margin: np.ndarray, m_min: float, stats: dict,
                 mu: float):
        self.points = points
        self.margin = margin
        self.m_min = m_min
        self.stats = stats
        self.mu = float(mu)

    @property
    def mu_range(self) -> list:
        return [0.0, self.mu]

    @property
    def complete(self) -> bool:
        return not self.stats["incomplete"]

    @property
    def bad(self) -> np.ndarray:
        return np.nonzero(~(self.margin >= self.m_min))[0]

    @property
    def violations(self) -> int:
        return int(len(self.bad))

    @property
    def min_margin(self):
        fin = self.margin[np.isfinite(self.margin)]
        return float(fin.min()) if len(fin) else None

    def worst(self, n: int = 64, around: int = 0) -> ConfigSet:
        """The ``n`` worst violators and, with ``around``, each one's ``around`` nearest
        checked points of the same state (an invalid band moves with A: constraining its
        surroundings keeps the next admittance from landing in it again)."""
        bad = self.bad
        order = np.argsort(np.where(np.isfinite(self.margin[bad]), self.margin[bad], -1e9),
                           kind="stable")
        rows = list(bad[order][:n])
        if around:
            q = self.points.q
            scale = np.array([1.0, 1.0, 20.0])            # 1 rad ≈ 20 W of travel at the tip
            for k in list(rows):
                same = np.nonzero(self.points.state == self.points.state[k])[0]
                d = np.abs((q[same] - q[k]) * scale).sum(1)
                rows += list(same[np.argsort(d, kind="stable")[1:around + 1]])
        return self.points.subset(np.array(sorted(set(int(r) for r in rows)), int))


# ----------------------------------------------------------------------------
# The smooth functions whose signs decide the motion
# ----------------------------------------------------------------------------
def indicators(A, cs: ConfigSet, t0, frictions, m_min: float, task: Task):
    """Smooth sign-deciding functions and vertex margin excesses at every configuration
    of ``cs`` for one admittance ``A`` (3, 3), one block per friction setting
    (``frictions``: list of (K, 2)).  Returns (K, Q): columns are comparable across rows
    of the same kind (one- or two-contact), NaN where a column does not apply."""
    A = np.asarray(A, float)
    wn, wt, nc = cs.wn, cs.wt, cs.nc
    P = contact_products(A[None], wn, wt)
    G, H, Tn, Tt = ([[x[0] for x in row] for row in M] for M in (P.G, P.H, P.Tn, P.Tt))
    n0 = wn @ t0                                        # (K, 2)
    d0 = wt @ t0
    s = friction_sign(d0, 0.0, TIE)[0]                  # nominal friction signs
    two = nc == 2
    E, home = constraint_matrix(task, cs)               # (K, n, 3), (K, n)
    # A single contact's w_n·t0 changing sign needs no refinement of its own: the held
    # motion tends to t0 as φ = −w_n·t0/(w_n·A·w) → 0, so the margin is continuous across
    # it, and the held side's validity is decided by the denominator and sliding columns.
    cols = [np.where(two, n0[:, 0], np.nan), d0[:, 0], np.where(two, n0[:, 1], np.nan),
            np.where(two, d0[:, 1], np.nan)]
    for f in frictions:
        mu = np.asarray(f, float)
        ms = mu * s                                     # (K, 2)
        for i in (0, 1):
            o = 1 - i
            # the held contact's denominator, and its sliding and the other's separation
            # speeds multiplied by it (mechanics.slide_one, mechanics.normal_speed)
            den = denominator(G[i][i], H[i][i], ms[:, i])
            sl = slide_one(d0[:, i], den, -n0[:, i], Tn[i][i], Tt[i][i], ms[:, i], s[:, i])
            sep = normal_speed(n0[:, o], den, -n0[:, i], G[o][i], H[o][i], ms[:, i])
            use = np.ones(len(nc), bool) if i == 0 else two
            cols += [np.where(use, den, np.nan), np.where(use & (mu[:, i] > 0), sl, np.nan),
                     np.where(two, sep, np.nan)]
        M = held_matrix(G[0][0], G[0][1], G[1][0], G[1][1], H[0][0], H[0][1], H[1][0], H[1][1],
                        ms[:, 0], ms[:, 1])
        det, num1, num2 = cramer(*M, n0[:, 0], n0[:, 1])
        sl1 = slide_two(d0[:, 0], det, num1, num2, Tn[0][0], Tt[0][0], Tn[0][1], Tt[0][1],
                        ms[:, 0], ms[:, 1], s[:, 0])
        sl2 = slide_two(d0[:, 1], det, num1, num2, Tn[1][0], Tt[1][0], Tn[1][1], Tt[1][1],
                        ms[:, 0], ms[:, 1], s[:, 1])
        cols += [np.where(two, v, np.nan) for v in (det, num1, num2)]
        cols += [np.where(two & (mu[:, 0] > 0), sl1, np.nan),
                 np.where(two & (mu[:, 1] > 0), sl2, np.nan)]
    Q = np.stack(cols, -1)
    # vertex margin excesses of the resolved motion at each friction setting
    ms_all, _ = constraint_margins(A[None], task, cs, task.mu, corners=list(frictions))
    mot = resolve_corners(A[None], wn, wt, nc, t0, np.stack(frictions))
    rate = -np.einsum("kvj,fkj->fkv", E, mot.t[0])      # (F, K, n)
    rate = np.where(home[None], np.nan, rate - m_min)
    rate = np.where(mot.valid[0][..., None], rate, np.nan)
    R = np.moveaxis(rate, 0, 1).reshape(len(nc), -1)
    return np.concatenate([Q, R], -1), ms_all.min(0)[0]


def cell_at_risk(fa, fm, fb, zero: float = SIGN_ZERO) -> np.ndarray:
    """For values of smooth functions at a cell's two ends and its midpoint (..., Q), is any
    function at risk of changing sign inside the cell?  (Module docstring: a sign
    disagreement, a sign change of the quadratic interpolant, or a value below the
    second difference.)  Functions that vanish at all three points are ignored."""
    with np.errstate(invalid="ignore", divide="ignore"):
        fin = np.isfinite(fa) & np.isfinite(fm) & np.isfinite(fb)
        small = (np.abs(fa) <= zero) & (np.abs(fm) <= zero) & (np.abs(fb) <= zero)
        live = fin & ~small
        sa, sm, sb = np.sign(fa), np.sign(fm), np.sign(fb)
        change = (sa != sm) | (sm != sb)
        beta = 0.5 * (fb - fa)
        gamma = 0.5 * (fa + fb) - fm
        xs = np.where(gamma != 0, -beta / (2 * gamma), np.inf)
        fext = fm - beta * beta / np.where(gamma != 0, 4 * gamma, np.inf)
        ext = (np.abs(xs) < 1) & (np.sign(fext) != sm)
        low = np.minimum(np.minimum(np.abs(fa), np.abs(fm)), np.abs(fb)) <= np.abs(2 * gamma)
        risk = live & (change | ext | low)
    return risk.any(-1)


# ----------------------------------------------------------------------------
# Adaptive refinement of each state's feasible set
# ----------------------------------------------------------------------------
def _frictions(mu: float, K: int, two: bool):
    if mu <= 0:
        return [np.zeros((K, 2))]
    if not two:
        return [np.zeros((K, 2)), np.full((K, 2), mu)]
    g = np.linspace(0.0, mu, N_FRICTION_TWO)
    return [np.tile([a, b], (K, 1)) for a in g for b in g]


def _theta_memo_key(task, st):
    """The key of a single state's memo of θ ranges by δ fraction u: everything the
    ranges depend on, the task's polygons, bounds and assembled height (a task made by
    ``dataclasses.replace`` shares its cache dict with the original), the state and its
    δ range.  A, t0 and the frictions do not enter the θ ranges."""
    return ("certify.theta_range", task.peg.tobytes(), task.fixed.tobytes(), task.bounds,
            task.y_assembled, st.id, tuple(st.delta[0]))


class _Evaluator:
    """Evaluates points of one state (memoised), returning indicator rows and margins."""

    def __init__(self, task, A, state_id, two, m_min):
        self.task, self.A, self.id, self.two, self.m_min = task, A, state_id, two, m_min
        self.q, self.ind, self.m = [], [], []

    def __call__(self, q):
        q = np.asarray(q, float).reshape(-1, 3)
        if not len(q):
            return np.zeros((0, 1)), np.zeros(0)
        cs = ConfigSet.from_ids(self.task, [self.id] * len(q), q, "certification")
        fr = _frictions(self.task.mu, len(q), self.two)
        ind, m = indicators(self.A, cs, self.task.t0, fr, self.m_min, self.task)
        self.q.append(q)
        self.m.append(m)
        return ind, m


def _refine_1d(ev, qfun, a, b, n0, min_width, max_points):
    """Two-point arcs: θ cells on [a, b]."""
    x = np.linspace(a, b, n0)
    lo, hi = x[:-1], x[1:]
    points = 0
    levels = 0
    complete = True
    while len(lo):
        mid = 0.5 * (lo + hi)
        X = np.concatenate([lo, mid, hi])
        I, m = ev(qfun(X))
        points += len(X)
        n = len(lo)
        fa, fm, fb = I[:n], I[n:2 * n], I[2 * n:]
        ma, mm, mb = m[:n], m[n:2 * n], m[2 * n:]
        bad = ~((ma >= ev.m_min) & (mm >= ev.m_min) & (mb >= ev.m_min))
        risk = cell_at_risk(fa, fm, fb) & ~bad & ((hi - lo) > min_width)
        levels += 1
        if points > max_points and risk.any():
            complete = False
            break
        lo, hi = (np.concatenate([lo[risk], mid[risk]]), np.concatenate([mid[risk], hi[risk]]))
    return points, levels, complete


def _refine_2d(ev, qfun, n_u, n_s, min_width, max_points):
    """Single states: (u, s) ∈ [0, 1]² cells, δ = δ0 + u·(δ1 − δ0), θ = lo(δ) + s·(hi − lo)."""
    u = np.linspace(0, 1, n_u)
    s = np.linspace(0, 1, n_s)
    U0, S0 = np.meshgrid(u[:-1], s[:-1], indexing="ij")
    U1, S1 = np.meshgrid(u[1:], s[1:], indexing="ij")
    cells = np.stack([U0.ravel(), U1.ravel(), S0.ravel(), S1.ravel()], -1)
    points, levels, complete = 0, 0, True
    while len(cells):
        u0, u1, s0, s1 = cells.T
        um, sm = 0.5 * (u0 + u1), 0.5 * (s0 + s1)
        us = [(uu, ss) for uu in (u0, um, u1) for ss in (s0, sm, s1)]     # 9 points per cell
        UU = np.concatenate([p[0] for p in us])
        SS = np.concatenate([p[1] for p in us])
        q, ok = qfun(UU, SS)
        I = np.full((len(UU), 1), np.nan)
        m = np.full(len(UU), np.inf)
        if ok.any():
            Ii, mi = ev(q[ok])
            I = np.full((len(UU), Ii.shape[1]), np.nan)
            I[ok], m[ok] = Ii, mi
        points += int(ok.sum())
        n = len(cells)
        I = I.reshape(9, n, -1)
        m = m.reshape(9, n)
        bad = ~(m >= ev.m_min).all(0)
        g = lambda i, j: I[3 * i + j]
        risk = np.zeros(n, bool)
        for k in range(3):
            risk |= cell_at_risk(g(k, 0), g(k, 1), g(k, 2))
            risk |= cell_at_risk(g(0, k), g(1, k), g(2, k))
        risk |= cell_at_risk(g(0, 0), g(1, 1), g(2, 2))
        risk |= cell_at_risk(g(0, 2), g(1, 1), g(2, 0))
        risk &= ~bad & ((u1 - u0) > min_width) & ((s1 - s0) > min_width)
        levels += 1
        if points > max_points and risk.any():
            complete = False
            break
        c = cells[risk]
        um, sm = um[risk], sm[risk]
        cells = np.concatenate([
            np.stack([c[:, 0], um, c[:, 2], sm], -1), np.stack([um, c[:, 1], c[:, 2], sm], -1),
            np.stack([c[:, 0], um, sm, c[:, 3]], -1), np.stack([um, c[:, 1], sm, c[:, 3]], -1)])
    return points, levels, complete


def certify(task: Task, A, states, *, n_delta: int = 21, n_theta: int = 11, n_two: int = 41,
            min_width: float = 1e-7, min_cell: float = 2e-3,
            max_points: int = 200_000, mu: float | None = None) -> Certificate:
    """Certify admittance ``A`` (3, 3) over the feasible sets of ``states`` (module
    docstring) for every μ' ∈ [0, ``mu``] (default: the task's μ).  ``min_width``: the
    narrowest θ cell (rad) of a two-point arc; ``min_cell``: the narrowest cell of a
    single state in its unit (u, s) coordinates (1/20 of the initial 41 × 21 grid's θ
    spacing); ``max_points`` per state bounds the work (a state that reaches it is
    reported as incomplete, and the certificate is not ``complete``)."""
    A = np.asarray(A, float)
    if mu is not None and float(mu) != task.mu:
        task = task.with_mu(float(mu))
    mmin = task.margin_min
    flush = flush_angles(task)
    sets, margins = [], []
    stats = {"method": METHOD, "points": 0, "states": 0, "incomplete": [], "max_levels": 0}
    for st in states:
        two = st.kind != "single"
        ev = _Evaluator(task, A, st.id, two, mmin)
        if two:
            for a, b in st.arcs:
                qf = lambda th, st=st: state_config(task, st, None, th)
                pts, lev, ok = _refine_1d(ev, qf, a, b, n_two, min_width, max_points)
                stats["points"] += pts
                stats["max_levels"] = max(stats["max_levels"], lev)
                if not ok:
                    stats["incomplete"].append(st.id)
        else:
            (c,) = parse_state(task, st.id)
            p = pair_params(task, [c])
            d0, d1 = st.delta[0]
            memo = task._cache.setdefault(_theta_memo_key(task, st), {})

            def qfun(UU, SS, p=p, d0=d0, d1=d1, memo=memo):
                keys = np.round(UU, 14)
                new = [k for k in np.unique(keys) if k not in memo]
                if new:
                    dn = d0 + np.array(new) * (d1 - d0)
                    has, lo, hi = theta_range(task, p, np.zeros(len(dn), int), dn, flush)
                    for k, h, l_, u_ in zip(new, has, lo, hi):
                        memo[k] = (h, l_, u_)
                h = np.array([memo[k][0] for k in keys])
                lo = np.array([memo[k][1] for k in keys])
                hi = np.array([memo[k][2] for k in keys])
                dd = d0 + UU * (d1 - d0)
                th = lo + SS * (hi - lo)
                q = single_pose(p, np.zeros(len(UU), int), dd, th).reshape(-1, 3)
                ok = h & is_feasible(task, q)
                return q, ok

            pts, lev, ok = _refine_2d(ev, qfun, n_delta, n_theta, min_cell, max_points)
            stats["points"] += pts
            stats["max_levels"] = max(stats["max_levels"], lev)
            if not ok:
                stats["incomplete"].append(st.id)
            if task.invariant_bounds:
                # the faces of the bounds that the state's set touches (docs/theory.md §16):
                # one-dimensional, refined like a two-point arc
                for _face, qf, a, b in face_segments(task, st):
                    pts, lev, ok = _refine_1d(ev, qf, a, b, n_two if b > a else 2,
                                              min_width, max_points)
                    stats["points"] += pts
                    stats["faces"] = stats.get("faces", 0) + 1
                    stats["max_levels"] = max(stats["max_levels"], lev)
                    if not ok:
                        stats["incomplete"].append(st.id)
        stats["states"] += 1
        if ev.q:
            q = np.concatenate(ev.q)
            m = np.concatenate(ev.m)
            q, idx = np.unique(np.round(q, 13), axis=0, return_index=True)
            sets.append(ConfigSet.from_ids(task, [st.id] * len(idx), np.concatenate(ev.q)[idx],
                                           "certification"))
            margins.append(m[idx])
    pts = ConfigSet.concat(sets) if sets else ConfigSet.from_ids(task, [], np.zeros((0, 3)))
    m = np.concatenate(margins) if margins else np.zeros(0)
    stats["configurations"] = int(len(pts))
    stats["mu"] = float(task.mu)
    return Certificate(pts, m, mmin, stats, task.mu)


SPREAD_DEG = (0.005, 0.01, 0.02, 0.05, 0.1)


def _spread(task, bad: ConfigSet, states):
    """Configurations of two-point violators' arcs at θ ± SPREAD_DEG around each: an invalid
    band moves with A, and constraining its surroundings keeps the next admittance out of
    it."""
    by_id = {s.id: s for s in states}
    ids, qs = [], []
    for sid, q in zip(bad.ids, bad.q):
        st = by_id.get(sid)
        if st is None or st.kind == "single":
            continue
        th = q[2] + np.radians(np.concatenate([SPREAD_DEG, -np.asarray(SPREAD_DEG)]))
        for a, b in st.arcs:
            t = th[(th >= a) & (th <= b)]
            if len(t):
                qq = np.atleast_2d(state_config(task, st, None, t))
                ids += [sid] * len(qq)
                qs += list(qq)
    if not ids:
        return None
    return ConfigSet.from_ids(task, ids, np.array(qs), "certification")


def certify_exchange(problem, p, states, reoptimise, rounds_max: int, timings: dict):
    """Exchange method (docs/theory.md §8): certify, add the worst violators (at most 64 per
    round) to the constraint set, re-optimise, until none remain or ``rounds_max``.
    Returns (params, rounds, certificate stats)."""
    rounds = []
    cert = None
    for rnd in range(rounds_max + 1):
        t = time.perf_counter()
        cert = certify(problem.task, admittance_from_params(p), states)
        timings["certification"] = timings.get("certification", 0.0) + time.perf_counter() - t
        rounds.append({"round": rnd, "violations": cert.violations,
                       "min_margin": cert.min_margin,
                       "configurations": cert.stats["configurations"]})
        if not cert.violations or rnd == rounds_max:
            break
        problem.constraint = ConfigSet.concat([problem.constraint,
                                               cert.worst(64, around=4 if rnd else 0)]
                                              + [_spread(problem.task, cert.worst(16), states)])
        p = reoptimise(problem, p, rnd)
    return p, rounds, cert
