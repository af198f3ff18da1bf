"""The control law, friction and the contact-maintaining motion (docs/theory.md §5).

t = t0 + A·W·φ (thesis eq. 1.2).  Every function is vectorised: admittances come as
(C, 3, 3), configurations as K rows of contact wrenches, and results are (C, K, ...).
There is no Python loop over candidates or configurations.

A configuration holds one or two contacts.  Contact data are packed as

- ``wn``: (K, 2, 3) unit normal wrenches (force on the peg, body frame, at the body origin);
- ``wt``: (K, 2, 3) tangent wrenches (normal rotated +90°);
- ``nc``: (K,) number of contacts, 1 or 2 (slot 2 is ignored when nc = 1).

>>> import numpy as np
>>> A = np.eye(3)[None]
>>> wn, wt = contact_wrenches([[[0.0, -1.0]]], [[[0.0, 1.0]]])   # floor under the tip
>>> m = resolve_motion(A, wn, wt, [1], [0.0, -1.0, 0.0], 0.0)
>>> m.t.round(12).tolist(), m.valid.tolist()
([[[0.0, 0.0, 0.0]]], [[True]])
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import mechanics as _mechanics
from .mechanics import (Products, contact_products, contact_speeds, friction_sign, held_matrix,
                        held_ok, held_one, held_two, normal_speed, slide_two, twist_forces,
                        twist_one, wrench_images)
from .screws import wrench
from .tolerances import FULL_RANK, TIE

__all__ = ["Motion", "contact_wrenches", "resolve_motion", "resolve_corners", "friction_corners",
           "MODE_FREE", "MODE_ONE", "MODE_TWO", "MODE_BOTH", "MODE_FAIL",
           "CoulombMotion", "resolve_coulomb", "MODE_STICK_ONE", "MODE_STICK_TWO", "MODE_JAM"]

MODE_FREE, MODE_ONE, MODE_TWO, MODE_BOTH, MODE_FAIL = 0, 1, 2, 3, -1
# modes of resolve_coulomb only: contact 1 (2) sticks with the other separating; both stick
MODE_STICK_ONE, MODE_STICK_TWO, MODE_JAM = 4, 5, 6


@dataclass(frozen=True)
class Motion:
    """Result of :func:`resolve_motion`.

    ``t`` (C, K, 3): the body twist (for a failed configuration, the nominal-sign guess);
    ``valid`` (C, K): exactly one consistent mode (two contacts) or a valid single motion;
    ``mode`` (C, K): MODE_FREE, MODE_ONE, MODE_TWO, MODE_BOTH, or MODE_FAIL;
    ``phi`` (C, K, 2): contact force magnitudes.
    """

    t: np.ndarray
    valid: np.ndarray
    mode: np.ndarray
    phi: np.ndarray


def contact_wrenches(points, normals):
    """Normal and tangent wrenches of contacts at body points with body-frame normals.

    ``points``, ``normals``: (..., 2) → ``wn``, ``wt``: (..., 3).  The tangent is the
    normal rotated +90° (docs/theory.md §4).

    >>> wn, wt = contact_wrenches([0.5, -1.0], [-1.0, 0.0])
    >>> wn.tolist(), wt.tolist()
    ([-1.0, 0.0, -1.0], [-0.0, -1.0, -0.5])
    """
    n = np.asarray(normals, float)
    tang = np.stack([-n[..., 1], n[..., 0]], -1)
    return wrench(n, points), wrench(tang, points)


def _sign_options(d0, mu):
    """Friction-sign options per contact as a list of (sign, candidate mask).

    ``d0`` (K,) = w_t·t0; ``mu`` (n, K).  The sign is −sign(w_t·t0); only at a tie
    (|w_t·t0| ≤ TIE with μ' > 0) are both signs tried, so without ties there is a single
    option and no wasted work."""
    s_nom, tie = friction_sign(d0, mu, TIE)
    ones = np.ones(mu.shape, bool)
    if not tie.any():
        return [(np.broadcast_to(s_nom, mu.shape), ones)]
    return [(np.where(tie, 1.0, s_nom), ones), (np.full(mu.shape, -1.0), tie)]


def _shapes(A, wn, wt):
    A = np.asarray(A, float)
    if A.ndim == 2:
        A = A[None]
    wn = np.asarray(wn, float)
    wt = np.asarray(wt, float)
    if wn.ndim == 2:
        wn, wt = wn[:, None], wt[:, None]
    if wn.shape[1] == 1:
        wn = np.concatenate([wn, np.zeros_like(wn)], 1)
        wt = np.concatenate([wt, np.zeros_like(wt)], 1)
    return A, wn, wt, wn.shape[0]


def _mu_rows(mu, K):
    """Friction as (n, K, 2): n friction corners × K configurations × 2 contacts."""
    mu = np.asarray(mu, float)
    if mu.ndim <= 1:
        mu = np.broadcast_to(mu, (K,))
        mu = np.stack([mu, mu], -1)
    if mu.ndim == 2:
        mu = mu[None]
    mu = np.broadcast_to(mu, (mu.shape[0], K, 2))
    if np.any(mu < 0):
        raise ValueError(f"friction must be ≥ 0, got {float(mu.min())!r}")
    return mu


def _corner_products(A, wn, wt):
    """:func:`admlib.mechanics.contact_products` with a friction axis: (C, 1, K, ...)."""
    P = contact_products(A, wn, wt)
    ax = lambda L: [x[:, None] for x in L]
    return Products(ax(P.An), ax(P.At), *[[ax(row) for row in M] for M in (P.G, P.H, P.Tn, P.Tt)])


def _held(P, n0, d0, mus, opts, i):
    """Contact i held alone, per friction-sign option j: (φ, consistent, the other
    contact's normal speed, sign)."""
    o = 1 - i
    out = []
    for s, cnd in opts[i]:
        with np.errstate(divide="ignore", invalid="ignore"):
            ph, phz, slide = held_one(P.G[i][i], P.H[i][i], P.Tn[i][i], P.Tt[i][i],
                                      n0[:, i], d0[:, i], mus[i], s)
        ok = held_ok(ph, slide, mus[i]) & cnd
        sep = (normal_speed(n0[:, o], 1.0, phz, P.G[o][i], P.H[o][i], mus[i] * s)
               if len(P.G) > 1 else None)
        out.append((phz, ok, sep, s))
    return out


def _single(A, wn, wt, t0, mu) -> Motion:
    """One contact: free when w_n·t0 ≥ 0, else held with friction opposing the nominal
    sliding.  ``mu`` (n, K); results (C, n, K, ...)."""
    P = _corner_products(A, wn[:, None], wt[:, None])
    n0, d0 = (wn @ t0)[:, None], (wt @ t0)[:, None]                 # (K, 1)
    shape = (A.shape[0],) + mu.shape
    count = np.zeros(shape, int)
    phi = sg = None
    for phz, ok, _, s in _held(P, n0, d0, [mu], [_sign_options(d0[:, 0], mu)], 0):
        count = count + ok
        if phi is None:                                   # the nominal option by default
            phi, sg = phz, np.broadcast_to(s, shape)
        else:
            phi = np.where(ok, phz, phi)
            sg = np.where(ok, s, sg)
    free = n0[:, 0] >= 0
    valid = free | (count == 1)
    phi = np.where(free, 0.0, phi)
    t = twist_one(t0, phi[..., None], P.An[0], P.At[0], (mu * sg)[..., None])
    mode = np.where(free, MODE_FREE, np.where(valid, MODE_ONE, MODE_FAIL))
    return Motion(t=t, valid=valid, mode=mode, phi=np.stack([phi, np.zeros_like(phi)], -1))


def _pick(cands, shape):
    """The first consistent candidate (mask, mode, four values) per entry: (count of
    consistent candidates, valid = exactly one, mode, the four values), the first
    candidate's values where none is consistent."""
    masks = np.stack([np.broadcast_to(c[0], shape) for c in cands])
    count = masks.sum(0)
    pick = np.where(count > 0, np.argmax(masks, 0), 0)
    valid = count == 1

    def gather(k):
        vals = np.stack([np.broadcast_to(c[k], shape) for c in cands])
        return np.take_along_axis(vals, pick[None], 0)[0]

    mode = np.where(valid, np.array([c[1] for c in cands])[pick], MODE_FAIL)
    return count, valid, mode, tuple(gather(k) for k in (2, 3, 4, 5))


def _both_held(P, n0, d0, mus, a, b):
    """Both contacts held with friction signs a, b: (φ1, φ2, consistent but for the
    rows and sign-option masks)."""
    m1, m2 = mus[0] * a, mus[1] * b
    M11, M12, M21, M22 = held_matrix(P.G[0][0], P.G[0][1], P.G[1][0], P.G[1][1],
                                     P.H[0][0], P.H[0][1], P.H[1][0], P.H[1][1], m1, m2)
    with np.errstate(divide="ignore", invalid="ignore"):
        p1, p2, good = held_two(M11, M12, M21, M22, n0[:, 0], n0[:, 1])
    sl1 = slide_two(d0[:, 0], 1.0, p1, p2, P.Tn[0][0], P.Tt[0][0], P.Tn[0][1], P.Tt[0][1],
                    m1, m2, a)
    sl2 = slide_two(d0[:, 1], 1.0, p1, p2, P.Tn[1][0], P.Tt[1][0], P.Tn[1][1], P.Tt[1][1],
                    m1, m2, b)
    ok = good & (p1 > 0) & (p2 > 0) & held_ok(1.0, sl1, mus[0]) & held_ok(1.0, sl2, mus[1])
    return p1, p2, ok


def _double(A, wn, wt, nc, t0, mu) -> Motion:
    """One or two contacts, the two-contact rows by the four LCP modes.  ``mu`` (n, K, 2);
    results (C, n, K, ...).  Every candidate motion is t0 + φ1·A·w1 + φ2·A·w2 with
    w_i = w_n,i + μ_i·s_i·w_t,i, so all mode tests are products of the (C, K) scalars
    w·A·w (:mod:`admlib.mechanics`), computed once for all friction corners."""
    P = _corner_products(A, wn, wt)
    n0, d0 = wn @ t0, wt @ t0                                       # (K, 2)
    mus = [mu[..., 0], mu[..., 1]]                                  # (n, K)
    opts = [_sign_options(d0[:, i], mus[i]) for i in (0, 1)]
    shape = (A.shape[0],) + mus[0].shape
    held = [_held(P, n0, d0, mus, opts, i) for i in (0, 1)]
    one = nc == 1
    two = ~one
    # candidates: (mask, mode, φ1, φ2, s1, s2); the first is the fallback guess
    cands = [(np.zeros(shape, bool), MODE_FAIL,
              np.where(n0[:, 0] < 0, held[0][0][0], 0.0), 0.0, opts[0][0][0], opts[1][0][0])]
    free1 = one & (n0[:, 0] >= 0)
    cands.append((np.broadcast_to(free1, shape), MODE_FREE, 0.0, 0.0, 1.0, 1.0))
    for phz, ok, _, s in held[0]:
        cands.append((one & ~free1 & ok, MODE_ONE, phz, 0.0, s, 1.0))
    if np.any(two):
        free2 = two & (n0[:, 0] >= 0) & (n0[:, 1] >= 0)
        cands.append((np.broadcast_to(free2, shape), MODE_FREE, 0.0, 0.0, 1.0, 1.0))
        for phz, ok, sep, s in held[0]:
            cands.append((two & ok & (sep > 0), MODE_ONE, phz, 0.0, s, 1.0))
        for phz, ok, sep, s in held[1]:
            cands.append((two & ok & (sep > 0), MODE_TWO, 0.0, phz, 1.0, s))
        for a, c1 in opts[0]:
            for b, c2 in opts[1]:
                p1, p2, ok = _both_held(P, n0, d0, mus, a, b)
                cands.append((two & ok & c1 & c2, MODE_BOTH, p1, p2, a, b))

    _, valid, mode, (phi1, phi2, s1, s2) = _pick(cands, shape)
    t = twist_one(t0, phi1[..., None], P.An[0], P.At[0], (mus[0] * s1)[..., None])
    t = t + phi2[..., None] * (P.An[1] + (mus[1] * s2)[..., None] * P.At[1])
    return Motion(t=t, valid=valid, mode=mode, phi=np.stack([phi1, phi2], -1))


def resolve_corners(A, wn, wt, nc, t0, mu) -> Motion:
    """:func:`resolve_motion` at several friction settings at once.

    ``mu`` (n, K, 2); results carry a friction axis: ``t`` (C, n, K, 3), ``valid`` (C, n, K).
    The friction-independent products are computed once for all n settings."""
    A, wn, wt, K = _shapes(A, wn, wt)
    nc = np.broadcast_to(np.asarray(nc, int), (K,))
    t0 = np.asarray(t0, float)
    mu = _mu_rows(mu, K)
    if _mechanics.COMPILED:
        return _compiled(A, wn, wt, nc, t0, mu)
    if np.all(nc == 1):
        return _single(A, wn[:, 0], wt[:, 0], t0, mu[..., 0])
    return _double(A, wn, wt, nc, t0, mu)


def _compiled(A, wn, wt, nc, t0, mu) -> Motion:
    """:func:`_single` / :func:`_double` by the compiled loops of :mod:`admlib.mechanics`
    (the same formulas; the products A·w by NumPy, as there)."""
    if np.all(nc == 1):
        w, v = wn[:, :1], wt[:, :1]
        (An,), (At,) = wrench_images(A, w, v)                          # (C, K, 3)
        w, v = w[:, 0], v[:, 0]
        t, valid, mode, phi = _mechanics.single_loops(An, At, w, v, w @ t0, v @ t0, mu[..., 0],
                                                      t0)
    else:
        An, At = (np.stack(x) for x in wrench_images(A, wn, wt))       # (2, C, K, 3)
        t, valid, mode, phi = _mechanics.double_loops(An, At, wn, wt, wn @ t0, wt @ t0, mu, nc,
                                                      t0)
    return Motion(t=t, valid=valid, mode=mode, phi=phi)


def resolve_motion(A, wn, wt, nc, t0, mu) -> Motion:
    """Resolve the motion of every configuration under every admittance (docs/theory.md §5).

    ``A`` (C, 3, 3) or (3, 3); ``wn``, ``wt`` (K, 2, 3) (or (K, 3) for single contacts);
    ``nc`` (K,); ``t0`` (3,); ``mu``: friction per contact, scalar, (K,) or (K, 2).

    One contact: free when w_n·t0 ≥ 0; otherwise the contact is held with friction
    opposing the nominally driven sliding; valid when φ > 0 and the sliding is as
    assumed.  Two contacts: the four modes of the LCP (both held, one held and the other
    separating, none held); valid when exactly one mode is consistent.

    >>> A = np.eye(3)[None]
    >>> n = np.array([[[0.7071, 0.7071], [-0.7071, 0.7071]]])      # a V notch
    >>> wn, wt = contact_wrenches(np.zeros((1, 2, 2)), n)
    >>> m = resolve_motion(A, wn, wt, [2], [0.0, -1.0, 0.0], 0.0)
    >>> m.mode.tolist(), m.t.round(6).tolist()
    ([[3]], [[[0.0, 0.0, 0.0]]])
    """
    A, wn, wt, K = _shapes(A, wn, wt)
    mu = np.asarray(mu, float)
    if mu.ndim > 2:
        raise ValueError(f"mu must be a scalar, (K,) or (K, 2), got shape {mu.shape}")
    m = resolve_corners(A, wn, wt, nc, t0, mu)
    return Motion(t=m.t[:, 0], valid=m.valid[:, 0], mode=m.mode[:, 0], phi=m.phi[:, 0])


def friction_corners(mu: float, nc):
    """The friction corners μ' ∈ {0, μ} per contact (docs/theory.md §5): a list of (K, 2) arrays.

    One contact gives 2 corners; two contacts give 4.  All configurations share the list
    of 4 corners; for one-contact rows the duplicates are harmless.

    >>> [c[0].tolist() for c in friction_corners(0.3, [2])]
    [[0.0, 0.0], [0.3, 0.3], [0.0, 0.3], [0.3, 0.0]]
    >>> [c[0].tolist() for c in friction_corners(0.3, [1])][2:]
    [[0.0, 0.0], [0.3, 0.3]]
    """
    nc = np.asarray(nc, int)
    K = nc.shape[0]
    out = []
    for m1, m2 in ((0.0, 0.0), (mu, mu), (0.0, mu), (mu, 0.0)):
        c = np.empty((K, 2))
        c[:, 0] = m1
        c[:, 1] = np.where(nc == 2, m2, m1)
        out.append(c)
    return out


# ----------------------------------------------------------------------------
# Coulomb friction with sticking (an addition: resolve_motion above is unchanged)
# ----------------------------------------------------------------------------
@dataclass(frozen=True)
class CoulombMotion(Motion):
    """Result of :func:`resolve_coulomb`: the fields of :class:`Motion` and ``psi``
    (C, K, 2), the friction force of each contact along its tangent w_t (|ψ| ≤ μ'·φ;
    ψ = ±μ'·φ where it slides), and ``count`` (C, K), the number of consistent modes
    (0: none, as in Painlevé's paradox; more than 1: indeterminate; either is
    MODE_FAIL).  ``mode`` also takes MODE_STICK_ONE, MODE_STICK_TWO (that contact
    sticks, the other separates or is absent) and MODE_JAM (both stick, t = 0)."""

    psi: np.ndarray
    count: np.ndarray


def resolve_coulomb(A, wn, wt, nc, t0, mu) -> CoulombMotion:
    """The contact-maintaining motion under Coulomb friction with sticking
    (docs/theory.md §5).

    Arguments as :func:`resolve_motion` (one friction setting), except that ``t0`` may
    also be (K, 3), a nominal twist per configuration.  Where
    :func:`resolve_motion` fixes each held contact's friction by the nominal sliding
    (−sign(w_t·t0)) and has no sticking, here every complementary mode of
    t = t0 + A·Σ(φ_i w_n,i + ψ_i w_t,i) is tried, per contact: separating (φ = 0,
    w_n·t > 0), sliding either way (ψ = ±μ'φ, φ > 0, w_n·t = 0, slip w_t·t of the
    sign opposite to ψ) or sticking (φ > 0, |ψ| < μ'φ, w_n·t = w_t·t = 0).  A lone
    sticking contact leaves a rotation about its point; two sticking contacts leave
    t = 0 (MODE_JAM), consistent when the applied wrench F = A⁻¹t0 is balanced by
    forces inside both friction cones (−F in the cone of the four edges w_n ± μ'w_t;
    the forces are then statically indeterminate, and the ones reported carry the
    least total normal force).  A contact sliding while the other sticks would need
    t = 0 and so no slip: it is not a mode.  Valid when exactly one mode is
    consistent.

    >>> A = np.eye(3)[None]
    >>> wn, wt = contact_wrenches([[[0.0, 0.0]]], [[[0.6, 0.8]]])      # a 37° slope
    >>> resolve_coulomb(A, wn, wt, [1], [0.0, -1.0, 0.0], 0.5).mode.tolist()   # slides
    [[1]]
    >>> m = resolve_coulomb(A, wn, wt, [1], [0.0, -1.0, 0.0], 0.9)           # sticks
    >>> m.mode.tolist(), m.t.round(12).tolist()
    ([[4]], [[[0.0, 0.0, 0.0]]])
    """
    A, wn, wt, K = _shapes(A, wn, wt)
    nc = np.broadcast_to(np.asarray(nc, int), (K,))
    t0 = np.asarray(t0, float)
    if t0.shape not in ((3,), (K, 3)):
        raise ValueError(f"t0 must be (3,) or (K, 3) = ({K}, 3), got shape {t0.shape}")
    t0 = np.broadcast_to(t0, (K, 3))
    mu = np.asarray(mu, float)
    if mu.ndim > 2:
        raise ValueError(f"mu must be a scalar, (K,) or (K, 2), got shape {mu.shape}")
    mu = _mu_rows(mu, K)[0]                                          # (K, 2)
    P = contact_products(A, wn, wt)
    n0 = np.einsum("kia,ka->ki", wn, t0)                              # (K, 2)
    d0 = np.einsum("kia,ka->ki", wt, t0)
    mus = [mu[:, 0], mu[:, 1]]
    one = nc == 1
    shape = (A.shape[0], K)
    z = np.zeros(shape)
    # candidates: (mask, mode, φ1, ψ1, φ2, ψ2); the first is the fallback (t = t0)
    cands = [(np.zeros(shape, bool), MODE_FAIL, z, z, z, z),
             (np.where(one, n0[:, 0] >= 0, (n0[:, 0] >= 0) & (n0[:, 1] >= 0)), MODE_FREE,
              z, z, z, z)]
    # a family no row can take (two-contact ones for single contacts, a corner's jam
    # without such a corner) has no consistent candidate: not computed, the pick the same
    two = ~one
    cands += _coulomb_one(P, n0, d0, mus, one, 0, z)
    if two.any():
        cands += _coulomb_one(P, n0, d0, mus, one, 1, z)
        cands += _coulomb_both(P, n0, d0, mus, two)
    for jam, rows in ((_jam, two & (mus[0] > 0) & (mus[1] > 0)),
                      (_jam_mixed, two & ((mus[0] > 0) != (mus[1] > 0)))):
        if rows.any():
            cands.append(jam(A, wn, wt, rows, t0, mus))

    count, valid, mode, (p1, s1, p2, s2) = _pick(cands, shape)
    t = twist_forces(t0, P.An[0], P.At[0], P.An[1], P.At[1], p1[..., None], s1[..., None],
                     p2[..., None], s2[..., None])
    t = np.where((mode == MODE_JAM)[..., None], 0.0, t)
    return CoulombMotion(t=t, valid=valid, mode=mode, phi=np.stack([p1, p2], -1),
                         psi=np.stack([s1, s2], -1), count=count)


def _speeds(P, n0, d0, i, p1, s1, p2, s2):
    """Normal speed and slip of contact i under forces (φ1, ψ1, φ2, ψ2)."""
    return contact_speeds(n0[:, i], d0[:, i], P.G[i][0], P.H[i][0], P.G[i][1], P.H[i][1],
                          P.Tn[i][0], P.Tt[i][0], P.Tn[i][1], P.Tt[i][1], p1, s1, p2, s2)


def _coulomb_one(P, n0, d0, mus, one, i, z):
    """Candidates with contact i alone held, the other separating (or absent): sliding
    either way (ψ = ±μ'φ) and sticking (|ψ| < μ'φ, no slip)."""
    o = 1 - i
    fric = mus[i] > 0
    rows = np.ones_like(one) if i == 0 else ~one
    put = (lambda p, s: (p, s, z, z)) if i == 0 else (lambda p, s: (z, z, p, s))
    m_slide, m_stick = ((MODE_ONE, MODE_STICK_ONE), (MODE_TWO, MODE_STICK_TWO))[i]
    out = []
    for s in (1.0, -1.0):                                            # sliding, ψ = s·μ'φ
        with np.errstate(divide="ignore", invalid="ignore"):
            ph = held_one(P.G[i][i], P.H[i][i], P.Tn[i][i], P.Tt[i][i], n0[:, i], d0[:, i],
                          mus[i], s)[0]
        ph = np.where(np.isfinite(ph), ph, -1.0)
        f = put(ph, (mus[i] * s) * ph)
        _, vt = _speeds(P, n0, d0, i, *f)
        vo, _ = _speeds(P, n0, d0, o, *f)
        ok = (rows & (ph > 0) & ((s > 0) | fric) & (~fric | (-s * vt > 0))
              & (one | (vo > 0)))
        out.append((ok, m_slide) + f)
    with np.errstate(divide="ignore", invalid="ignore"):
        ph, ps, good = held_two(P.G[i][i], P.H[i][i], P.Tn[i][i], P.Tt[i][i], n0[:, i],
                                d0[:, i])
    f = put(ph, ps)
    vo, _ = _speeds(P, n0, d0, o, *f)
    ok = rows & good & fric & (ph > 0) & (np.abs(ps) < mus[i] * ph) & (one | (vo > 0))
    out.append((ok, m_stick) + f)
    return out


def _coulomb_both(P, n0, d0, mus, two):
    """Candidates with both contacts held and sliding (ψ_i = ±μ'_i φ_i)."""
    fric = [m > 0 for m in mus]
    out = []
    for a in (1.0, -1.0):
        for b in (1.0, -1.0):
            m1, m2 = mus[0] * a, mus[1] * b
            M = held_matrix(P.G[0][0], P.G[0][1], P.G[1][0], P.G[1][1],
                            P.H[0][0], P.H[0][1], P.H[1][0], P.H[1][1], m1, m2)
            with np.errstate(divide="ignore", invalid="ignore"):
                p1, p2, good = held_two(*M, n0[:, 0], n0[:, 1])
            f = (p1, m1 * p1, p2, m2 * p2)
            _, v1 = _speeds(P, n0, d0, 0, *f)
            _, v2 = _speeds(P, n0, d0, 1, *f)
            ok = (two & good & (p1 > 0) & (p2 > 0) & ((a > 0) | fric[0]) & ((b > 0) | fric[1])
                  & (~fric[0] | (-a * v1 > 0)) & (~fric[1] | (-b * v2 > 0)))
            out.append((ok, MODE_BOTH) + f)
    return out


def _jam_mixed(A, wn, wt, rows, t0, mus):
    """The at-rest candidate at a mixed friction corner (μ' = 0 on one contact): the
    frictionless one carries only a normal force, so (φ_f, ψ_f, φ_0) solve
    [w_n,f w_t,f w_n,0]·x = −A⁻¹t0; at rest when φ_f > 0, |ψ_f| < μ'_f·φ_f, φ_0 > 0."""
    C, K = A.shape[0], wn.shape[0]
    F = np.linalg.solve(A, np.swapaxes(np.broadcast_to(t0, (C, K, 3)), 1, 2)).swapaxes(1, 2)
    f0 = (mus[0] > 0)[:, None]                       # contact 0 has friction (else contact 1)
    M = np.stack([np.where(f0, wn[:, 0], wn[:, 1]), np.where(f0, wt[:, 0], wt[:, 1]),
                  np.where(f0, wn[:, 1], wn[:, 0])], -1)                       # (K, 3, 3)
    scale = np.maximum(np.linalg.norm(M, axis=(1, 2)) ** 3, 1e-300)
    full = rows & (np.abs(np.linalg.det(M)) > FULL_RANK * scale)
    x = np.einsum("kij,ckj->cki", np.linalg.inv(np.where(full[:, None, None], M, np.eye(3))), -F)
    ok = full & (x[..., 0] > 0) & (np.abs(x[..., 1]) < np.where(f0[:, 0], mus[0], mus[1])
                                   * x[..., 0]) & (x[..., 2] > 0)
    x, f0 = np.where(ok[..., None], x, 0.0), f0[:, 0]
    z = np.zeros_like(x[..., 0])
    return (ok, MODE_JAM, np.where(f0, x[..., 0], x[..., 2]), np.where(f0, x[..., 1], z),
            np.where(f0, x[..., 2], x[..., 0]), np.where(f0, z, x[..., 1]))


def _jam(A, wn, wt, rows, t0, mus):
    """The both-sticking candidate (t = 0): forces x = (φ1, ψ1, φ2, ψ2) with
    W·x = −A⁻¹t0, W = [w_n,1 w_t,1 w_n,2 w_t,2], strictly inside both cones
    (μ'φ ± ψ > 0).  The solutions are x_p + τ·h (h spans the null space of W: a
    self-equilibrated pair, the wedging forces); each cone condition bounds τ from one
    side, so consistency is a non-empty interval.  Reported: the least φ1 + φ2."""
    C, K = A.shape[0], wn.shape[0]
    F = np.linalg.solve(A, np.swapaxes(np.broadcast_to(t0, (C, K, 3)), 1, 2)).swapaxes(1, 2)
    W = np.stack([wn[:, 0], wt[:, 0], wn[:, 1], wt[:, 1]], -1)                 # (K, 3, 4)
    h = np.stack([(-1) ** k * np.linalg.det(np.delete(W, k, axis=2)) for k in range(4)], -1)
    WW = W @ np.swapaxes(W, 1, 2)
    full = rows & (np.abs(np.linalg.det(WW)) > FULL_RANK)
    WW = np.where(full[:, None, None], WW, np.eye(3))
    y = np.einsum("kij,ckj->cki", np.linalg.inv(WW), -F)     # inverted once for every A
    xp = np.einsum("kai,cka->cki", W, y)                                      # (C, K, 4)
    E = np.zeros((K, 4, 4))                                                   # μφ ∓ ψ rows
    E[:, :2, 0], E[:, 2:, 2] = mus[0][:, None], mus[1][:, None]
    E[:, [0, 1, 2, 3], [1, 1, 3, 3]] = -1.0, 1.0, -1.0, 1.0
    a = np.einsum("kji,cki->ckj", E, xp)
    b = np.broadcast_to(np.einsum("kji,ki->kj", E, h)[None], a.shape)
    with np.errstate(divide="ignore", invalid="ignore"):
        r = -a / b
    lo = np.max(np.where(b > 0, r, -np.inf), -1)
    hi = np.min(np.where(b < 0, r, np.inf), -1)
    ok = rows & full & np.all((b != 0) | (a > 0), -1) & (lo < hi)      # a flat row: a > 0
    dsum = h[:, 0] + h[:, 2]
    tau = np.where(dsum > 0, lo, np.where(dsum < 0, hi, np.where(np.isfinite(lo), lo, hi)))
    tau = np.where(ok & np.isfinite(tau), tau, 0.0)
    x = np.where(ok[..., None], xp + tau[..., None] * h[None], 0.0)
    return (ok, MODE_JAM, x[..., 0], x[..., 1], x[..., 2], x[..., 3])
