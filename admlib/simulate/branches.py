"""The next held set and its branch at an event (docs/theory.md §4, §5.1).

At a pose, the candidate held sets are the empty set, each touching pair and each two
touching pairs.  Each set has branches: free (the empty set), sliding with each choice
of friction signs, sticking on one contact (a pivot) and, on two, resting (both stick,
t = 0).  A branch is *consistent* when its contact forces are loaded and its friction
is consistent at the pose (to :data:`TOL` times the branch's largest φ for forces
and its twist's norm for a slip) and still strictly after a trial motion of
:data:`admlib.simulate.stepper.EPS` along its own twist (the hysteresis); it is *good*
when, moreover, that trial motion makes no other touching pair penetrate and keeps
every held contact on its edge.  A pair whose foot is at an end of its edge (within
:data:`END`) is a vertex touching a vertex, where the contact normal is not defined:
it has sliding branches only (the vertex goes on along one of the two edges), no
sticking one, since a corner balanced on a corner is an artefact of the normal chosen.  Whether two contacts can rest is decided by
:func:`admlib.motion.resolve_coulomb` (``MODE_JAM``); where that call reports several
consistent modes (and so names none), by :func:`rest_consistent` on the same
conditions (forces strictly inside both friction cones balancing the applied wrench
A⁻¹t0).

The pick is pessimistic (issue 16): a good resting branch before a good pivot before
the smallest good sliding or free set.  An event is *ambiguous* when a resting or
pivoting branch is taken while a sliding or free one is good too, or when more than
one smallest sliding set is good.
"""
from __future__ import annotations

import numpy as np

from ..geometry import penetration_depth
from ..motion import MODE_JAM, resolve_coulomb
from ..uniqueness import rest_margin
from .pairs import expo
from .stepper import EPS, SLIDE, STICK, TOUCH, Stepper

__all__ = ["TOL", "END", "resolve", "rest_consistent", "branch_table"]

TOL = 1e-9          # a force or friction margin this far below 0 at the pose still counts
END = 1e-7          # W: a foot this close to an end of its edge is a vertex-vertex touch
LEAD = 0.1          # a margin rising through 0 within this share of the trial motion
FLAT = 1e-12        # a friction margin changing less than this (× its φ) over the trial is flat


def _nonneg(m, m_trial, tol):
    """A margin m at the pose counts as non-negative: ≥ −tol, or rising through zero
    within the first :data:`LEAD` of the trial motion (m_trial > 0, −m < LEAD·(m_trial − m))."""
    return (m > -tol) | ((m_trial > 0) & (-m < LEAD * (m_trial - m)))


def rest_consistent(A, wn, wt, t0, mu) -> np.ndarray:
    """Whether two sticking contacts can hold the peg at rest (K,): −A⁻¹t0 strictly inside
    the contacts' wrench cone at friction ``mu``, the sign of
    :func:`admlib.uniqueness.rest_margin` (docs/theory.md §17.2)."""
    return rest_margin(A, wn, wt, 2, t0, mu)[0] < 0


def branch_table(mu: float):
    """Branches per set size: (stick, sref1, sref2) rows for one and two contacts."""
    s = (1.0, -1.0) if mu > 0 else (0.0,)
    one = [(SLIDE, a, 0.0) for a in s] + ([(STICK, 0.0, 0.0)] if mu > 0 else [])
    two = [(SLIDE, a, b) for a in s for b in s] + ([(STICK, 0.0, 0.0)] if mu > 0 else [])
    return one, two


def _candidates(st: Stepper, q, held):
    """Touching pairs and the candidate branches: (rows, sets (M, 2), stick (M,),
    sref (M, 2))."""
    g, lam = st.pr.gaps(q)
    L = st.pr.length
    touch = (np.abs(g) <= TOUCH) & (lam >= -TOUCH) & (lam <= L + TOUCH)
    r = np.arange(len(q))
    for k in (0, 1):
        on = held[:, k] >= 0
        touch[r[on], held[on, k]] = True
    # a vertex at an end of the pair's edge touches a vertex: no sticking branch there
    corner = (lam <= END) | (lam >= L - END)
    one, two = branch_table(st.mu)
    rows, sets, br = [], [], []
    for k in range(len(q)):
        T = np.nonzero(touch[k])[0]
        T = T[np.argsort(np.abs(g[k, T]), kind="stable")][:6]
        cs = [((-1, -1), (SLIDE, 0.0, 0.0))]
        cs += [((a, -1), b) for a in T for b in one if b[0] == SLIDE or not corner[k, a]]
        cs += [((min(a, b), max(a, b)), x) for i, a in enumerate(T) for b in T[i + 1:] for x in two
               if x[0] == SLIDE or not (corner[k, a] or corner[k, b])]
        rows += [k] * len(cs)
        sets += [c for c, _ in cs]
        br += [x for _, x in cs]
    br = np.array(br, float).reshape(-1, 3)
    return (np.array(rows), np.array(sets, int).reshape(-1, 2), br[:, 0] == STICK, br[:, 1:])


def _consistent(st: Stepper, qc, sets, ncd, stick, sref, gc=None):
    """Consistency of every candidate branch (see the module doc) and its twist
    (``gc``: each candidate's admittance group, :class:`Stepper`)."""
    M = len(qc)
    t, phi, fr, _ = st.motion(qc, sets, ncd, stick, sref, gc)
    slot = np.arange(2) < ncd[:, None]
    # TOL relative to the branch's own scale: forces to its largest φ, a slide's slip
    # to its twist (a nearly singular A can pivot at 20× the nominal speed with φ ≈ 500,
    # where a slip of −1e-9 at a stick-slip transition is rounding)
    f_scale = np.maximum(1.0, np.abs(phi).max(1, keepdims=True))
    v_scale = np.maximum(1.0, np.linalg.norm(t, axis=1, keepdims=True))
    tol = TOL * np.where(stick[:, None], f_scale, v_scale)
    qe = expo(qc, EPS * t)
    _, phe, fre, _ = st.motion(qe, sets, ncd, stick, sref, gc)
    # at the pose: a margin ≥ −TOL·scale, or one that crosses zero within the first
    # LEAD of the trial motion (the event's location error: a slip of −1.8e-8 rising to
    # +1.1e-6 under an A with ‖A‖ ≈ 1e3, where the stick margin was located to 1e-11)
    at_q = np.all(~slot | (_nonneg(phi, phe, TOL * f_scale) & _nonneg(fr, fre, tol)), 1)
    # after it: strictly positive, or a friction margin that stays at the cone's edge to
    # rounding (a pivot on the edge of the cone, the same motion as the zero-slip
    # slide: under the tool frame a side contact has w_n·t0 ≡ 0, and where w_n·A·w = 0
    # the sticking solution keeps |ψ| = μ'φ exactly as it turns)
    flat = stick[:, None] & (np.abs(fre) <= tol) & (np.abs(fre - fr) <= FLAT * f_scale)
    at_e = np.all(~slot | ((phe > 0) & ((fre > 0) | flat)), 1)
    cons = at_q & at_e
    rest = stick & (ncd == 2)
    if rest.any():
        i = np.nonzero(rest)[0]
        wn, wt = st.wrenches(qc[i], sets[i])
        gi = np.zeros(len(i), int) if gc is None else gc[i]
        t0 = st.nominal(qc[i], None if gc is None else gi)
        m = resolve_coulomb(st.As, wn, wt, np.full(len(i), 2), t0, st.mu)
        r = np.arange(len(i))
        jam = m.mode[gi, r] == MODE_JAM
        unsure = ~jam & (m.count[gi, r] > 1)
        for a in np.unique(gi[unsure]):
            j = np.nonzero(unsure & (gi == a))[0]
            jam[j] = rest_consistent(st.As[a], wn[j], wt[j], t0[j], st.mu)
        cons[i] = jam
        t[i] = 0.0
    return cons, t, np.zeros(M, bool) | rest


def _geometry_ok(st: Stepper, qc, sets, t):
    """No touching pair penetrating and every held contact on its edge after the trial
    motion."""
    M = len(qc)
    qe = expo(qc, EPS * t)
    _, le = st.pr.gaps(qe)
    L = st.pr.length
    isheld = np.zeros((M, st.P), bool)
    cr = np.arange(M)
    for k in (0, 1):
        on = sets[:, k] >= 0
        isheld[cr[on], sets[on, k]] = True
    pen = penetration_depth(st.task, qe) > 1e-4 * EPS
    # and no touching feature entering at a first-order rate (Richardson: the
    # second-order drift of sliding contacts cancels)
    e = 10 * EPS
    c0 = st.pr.clearances(qc)
    c1 = st.pr.clearances(expo(qc, e * t))
    c2 = st.pr.clearances(expo(qc, 2 * e * t))
    for k in (0, 1):
        on = sets[:, k] >= 0
        col = st.pr.clear_column(sets[on, k])
        c0[cr[on], col] = c1[cr[on], col] = c2[cr[on], col] = 1.0
    rate = (4 * c1 - c2 - 3 * c0) / (2 * e)
    # a growing penetration (c2 ≈ 2·c1 < 0 at first order, ≈ 4·c1 at second, as where
    # edges come flush), not the rounding of a point that stays on an edge (c2 ≈ c1)
    grow = (np.abs(c0) <= TOUCH) & (c1 < -1e-14) & (c2 < 1.5 * c1)
    pen |= (grow & ((rate < -1e-9) | (c2 < 3 * c1))).any(1)
    off = (isheld & ((le < -1e-4 * EPS) | (le > L + 1e-4 * EPS))).any(1)
    return ~pen & ~off


def resolve(st: Stepper, q, held, g=None):
    """The next held set and branch at poses q: dict of ``held`` (K, 2), ``stick``
    (K,), ``sref`` (K, 2), ``found`` (K,), ``ambiguous`` (K,).  ``g``: each pose's
    admittance group (:class:`Stepper`)."""
    K = len(q)
    rows, sets, stick, sref = _candidates(st, q, held)
    ncd = (sets >= 0).sum(1)
    qc = q[rows]
    good, t, rest = _consistent(st, qc, sets, ncd, stick, sref, None if g is None else g[rows])
    j = np.nonzero(good)[0]
    good[j] = _geometry_ok(st, qc[j], sets[j], t[j])
    out = dict(held=np.full((K, 2), -1), stick=np.zeros(K, bool), sref=np.zeros((K, 2)),
               found=np.zeros(K, bool), ambiguous=np.zeros(K, bool))
    pivot = stick & (ncd == 1)
    for k in range(K):
        j = np.nonzero((rows == k) & good)[0]
        if not len(j):
            continue
        pess = [x for x in j if rest[x]] or [x for x in j if pivot[x]]
        moving = [x for x in j if not stick[x]]
        if pess:
            x = pess[0]
            amb = len(moving) > 0 or len(pess) > 1
        else:
            x = j[0]
            amb = int(np.sum(ncd[j] == ncd[x])) > 1
        out["held"][k], out["stick"][k], out["sref"][k] = sets[x], stick[x], sref[x]
        out["found"][k], out["ambiguous"][k] = True, amb
    return out
