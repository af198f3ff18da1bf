"""The control law, friction and the contact-maintaining motion (THEORY §5).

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

from .screws import wrench

__all__ = ["Motion", "contact_wrenches", "resolve_motion", "prepare", "friction_corners",
           "MODE_FREE", "MODE_ONE", "MODE_TWO", "MODE_BOTH", "MODE_FAIL"]

MODE_FREE, MODE_ONE, MODE_TWO, MODE_BOTH, MODE_FAIL = 0, 1, 2, 3, -1
_TIE = 1e-12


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
    normal rotated +90° (THEORY §4).

    >>> wn, wt = contact_wrenches([0.5, -1.0], [-1.0, 0.0])
    >>> wn.tolist(), wt.tolist()
    ([-1.0, 0.0, -1.0], [0.0, -1.0, -0.5])
    """
    n = np.asarray(normals, float)
    tang = np.stack([-n[..., 1], n[..., 0]], -1)
    return wrench(n, points), wrench(tang, points)


def _dot(a, b):
    return np.sum(a * b, -1)


def _single(A, wn, wt, t0, mu, s):
    """Motion keeping one loaded contact, friction sign s (thesis eq. 1.2, THEORY §5).

    A (C,3,3); wn, wt (K,3); mu (K,); s (K,) → t (C,K,3), phi (C,K), ok (C,K)."""
    w = wn + (mu * s)[:, None] * wt                      # (K, 3)
    Aw = np.einsum("cij,kj->cki", A, w)                  # (C, K, 3)
    den = _dot(wn[None], Aw)                             # (C, K)
    num = -_dot(wn, t0)                                  # (K,)
    with np.errstate(divide="ignore", invalid="ignore"):
        phi = np.where(den != 0, num[None] / den, -np.inf)
    t = t0 + Aw * np.where(np.isfinite(phi), phi, 0.0)[..., None]
    slide = -s * _dot(wt[None], t)                       # > 0: slides as assumed
    ok = (phi > 0) & ((mu == 0)[None] | (slide > 0))
    return t, phi, ok


def _sign_candidates(wt, t0, mu):
    """Friction signs to try per contact: −sign(w_t·t0), or both at a tie (μ' > 0).

    Returns (K, 2) booleans for s = +1 and s = −1."""
    d = _dot(wt, t0)
    tie = np.abs(d) <= _TIE
    s_nom = np.where(d > 0, -1.0, 1.0)
    plus = (s_nom == 1.0) | (tie & (mu > 0))
    minus = (s_nom == -1.0) & ~tie | (tie & (mu > 0))
    return np.stack([plus, minus], -1)


def _sign_options(d0, mu):
    """Friction-sign options per contact as a list of (sign (K,), candidate mask (K,)).

    The sign is −sign(w_t·t0); only at a tie (w_t·t0 = 0 with μ' > 0) are both signs
    tried, so without ties there is a single option and no wasted work."""
    tie = (np.abs(d0) <= _TIE) & (mu > 0)
    s_nom = np.where(d0 > 0, -1.0, 1.0)
    if not tie.any():
        return [(s_nom, np.ones(len(d0), bool))]
    return [(np.where(tie, 1.0, s_nom), np.ones(len(d0), bool)),
            (np.full(len(d0), -1.0), tie)]


def _dot3(a, b):
    return a[..., 0] * b[..., 0] + a[..., 1] * b[..., 1] + a[..., 2] * b[..., 2]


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


def _resolve_single(A, wn, wt, t0, mu) -> Motion:
    """The one-contact case of :func:`resolve_motion` alone (same rules, fewer arrays)."""
    AT = np.swapaxes(A, 1, 2)
    An = np.matmul(wn[None], AT)
    At = np.matmul(wt[None], AT)
    G, H = _dot3(wn[None], An), _dot3(wn[None], At)
    Tn, Tt = _dot3(wt[None], An), _dot3(wt[None], At)
    n0, d0 = wn @ t0, wt @ t0
    fric = mu > 0
    count = np.zeros(G.shape, int)
    phi = np.zeros(G.shape)
    sg = None
    for k, (s, cnd) in enumerate(_sign_options(d0, mu)):
        ms = mu * s
        den = G + ms * H
        with np.errstate(divide="ignore", invalid="ignore"):
            ph = np.where(den != 0, -n0 / den, -np.inf)
        phz = np.where(np.isfinite(ph), ph, 0.0)
        slide = -s * (d0 + phz * (Tn + ms * Tt))
        ok = (ph > 0) & (~fric | (slide > 0)) & cnd
        count = count + ok
        if sg is None:                       # the nominal option is the default
            phi, sg = phz, np.broadcast_to(s, G.shape)
        phi = np.where(ok, phz, phi)
        sg = np.where(ok, s, sg)
    free = n0 >= 0
    valid = free[None] | (count == 1)
    phi = np.where(free[None], 0.0, phi)
    t = t0 + phi[..., None] * (An + (mu * sg)[..., None] * At)
    mode = np.where(free[None], MODE_FREE, np.where(valid, MODE_ONE, MODE_FAIL))
    return Motion(t=t, valid=valid, mode=mode, phi=np.stack([phi, np.zeros_like(phi)], -1))


def prepare(A, wn, wt):
    """The friction-independent products A·w and w·A·w of :func:`resolve_motion`, so
    several friction corners can share them (pass the result as ``prep``)."""
    A, wn, wt, _ = _shapes(A, wn, wt)
    AT = np.swapaxes(A, 1, 2)
    An = [np.matmul(wn[None, :, i], AT) for i in (0, 1)]          # A·w_n,i  (C, K, 3)
    At = [np.matmul(wt[None, :, i], AT) for i in (0, 1)]          # A·w_t,i
    G = [[_dot3(wn[None, :, i], An[j]) for j in (0, 1)] for i in (0, 1)]   # w_n,i·A·w_n,j
    H = [[_dot3(wn[None, :, i], At[j]) for j in (0, 1)] for i in (0, 1)]   # w_n,i·A·w_t,j
    Tn = [[_dot3(wt[None, :, i], An[j]) for j in (0, 1)] for i in (0, 1)]  # w_t,i·A·w_n,j
    Tt = [[_dot3(wt[None, :, i], At[j]) for j in (0, 1)] for i in (0, 1)]  # w_t,i·A·w_t,j
    return An, At, G, H, Tn, Tt


def resolve_motion(A, wn, wt, nc, t0, mu, prep=None) -> Motion:
    """Resolve the motion of every configuration under every admittance.

    ``A`` (C, 3, 3) or (3, 3); ``wn``, ``wt`` (K, 2, 3) (or (K, 3) for single contacts);
    ``nc`` (K,); ``t0`` (3,); ``mu``: friction per contact, scalar, (K,) or (K, 2).

    One contact: free when w_n·t0 ≥ 0; otherwise the contact is held with friction
    opposing the nominally driven sliding; valid when φ > 0 and the sliding is as
    assumed.  Two contacts: the four modes of the LCP (both held, one held and the other
    separating, none held); valid when exactly one mode is consistent.

    Every candidate motion is t0 + φ1·A·w1 + φ2·A·w2 with w_i = w_ni + μ_i·s_i·w_ti, so
    all mode tests reduce to products of the few (C, K) scalars w·A·w; the twist is
    assembled once, for the chosen mode.

    >>> A = np.eye(3)[None]
    >>> n = np.array([[[0.7071, 0.7071], [-0.7071, 0.7071]]])      # a V notch
    >>> wn, wt = contact_wrenches(np.zeros((1, 2, 2)), n)
    >>> m = resolve_motion(A, wn, wt, [2], [0.0, -1.0, 0.0], 0.0)
    >>> m.mode.tolist(), m.t.round(6).tolist()
    ([[3]], [[[0.0, 0.0, 0.0]]])
    """
    A, wn, wt, K = _shapes(A, wn, wt)
    nc = np.broadcast_to(np.asarray(nc, int), (K,))
    t0 = np.asarray(t0, float)
    mu = np.asarray(mu, float)
    if mu.ndim < 2:
        mu = np.broadcast_to(mu, (K,))
        mu = np.stack([mu, mu], -1)
    mu = np.broadcast_to(mu, (K, 2))
    if np.any(mu < 0):
        raise ValueError(f"friction must be ≥ 0, got {float(mu.min())!r}")
    if prep is None and np.all(nc == 1):
        return _resolve_single(A, wn[:, 0], wt[:, 0], t0, mu[:, 0])
    C = A.shape[0]
    An, At, G, H, Tn, Tt = prepare(A, wn, wt) if prep is None else prep
    n0 = wn @ t0                                                    # (K, 2)
    d0 = wt @ t0
    fric = [mu[:, i] > 0 for i in (0, 1)]
    opts = [_sign_options(d0[:, i], mu[:, i]) for i in (0, 1)]

    # single held contact i with sign option j: φ, validity, the other contact's normal speed
    held = {}
    for i in (0, 1):
        o = 1 - i
        for j, (s, cnd) in enumerate(opts[i]):
            ms = mu[:, i] * s
            den = G[i][i] + ms * H[i][i]
            with np.errstate(divide="ignore", invalid="ignore"):
                phi = np.where(den != 0, -n0[:, i] / den, -np.inf)
            phz = np.where(np.isfinite(phi), phi, 0.0)
            slide = -s * (d0[:, i] + phz * (Tn[i][i] + ms * Tt[i][i]))
            ok = (phi > 0) & (~fric[i] | (slide > 0)) & cnd
            sep = n0[:, o] + phz * (G[o][i] + ms * H[o][i])
            held[i, j] = (phz, ok, sep, s)

    count = np.zeros((C, K), int)
    mode = np.full((C, K), MODE_FAIL)
    # nominal-sign guess for configurations that fail (keeps t finite and meaningful)
    phi1 = np.where(n0[None, :, 0] < 0, held[0, 0][0], 0.0)
    phi2 = np.zeros((C, K))
    s1 = np.broadcast_to(opts[0][0][0], (C, K))
    s2 = np.broadcast_to(opts[1][0][0], (C, K))

    def take(mask, m, p1, p2, a1, a2):
        nonlocal phi1, phi2, s1, s2, count, mode
        count = count + mask
        phi1 = np.where(mask, p1, phi1)
        phi2 = np.where(mask, p2, phi2)
        s1 = np.where(mask, a1, s1)
        s2 = np.where(mask, a2, s2)
        mode = np.where(mask, m, mode)

    one = (nc == 1)[None]
    two = ~one
    # --- one contact: free, or held ------------------------------------------------
    free1 = one & (n0[None, :, 0] >= 0)
    take(free1, MODE_FREE, 0.0, 0.0, 1.0, 1.0)
    for j in range(len(opts[0])):
        phz, ok, _, s = held[0, j]
        take(one & ~free1 & ok, MODE_ONE, phz, 0.0, s, 1.0)

    if np.any(two):
        # --- two contacts: the four LCP modes ----------------------------------------
        free2 = two & (n0[None, :, 0] >= 0) & (n0[None, :, 1] >= 0)
        take(free2, MODE_FREE, 0.0, 0.0, 1.0, 1.0)
        for i, m in ((0, MODE_ONE), (1, MODE_TWO)):
            for j in range(len(opts[i])):
                phz, ok, sep, s = held[i, j]
                if i == 0:
                    take(two & ok & (sep > 0), m, phz, 0.0, s, 1.0)
                else:
                    take(two & ok & (sep > 0), m, 0.0, phz, 1.0, s)
        rhs1, rhs2 = -n0[:, 0], -n0[:, 1]
        for a, c1 in opts[0]:
            for b, c2 in opts[1]:
                m1, m2 = mu[:, 0] * a, mu[:, 1] * b
                M11 = G[0][0] + m1 * H[0][0]
                M12 = G[0][1] + m2 * H[0][1]
                M21 = G[1][0] + m1 * H[1][0]
                M22 = G[1][1] + m2 * H[1][1]
                det = M11 * M22 - M12 * M21
                with np.errstate(divide="ignore", invalid="ignore"):
                    p1 = (M22 * rhs1 - M12 * rhs2) / det
                    p2 = (M11 * rhs2 - M21 * rhs1) / det
                good = (det != 0) & np.isfinite(p1) & np.isfinite(p2)
                p1 = np.where(good, p1, 0.0)
                p2 = np.where(good, p2, 0.0)
                sl1 = -a * (d0[:, 0] + p1 * (Tn[0][0] + m1 * Tt[0][0]) + p2 * (Tn[0][1] + m2 * Tt[0][1]))
                sl2 = -b * (d0[:, 1] + p1 * (Tn[1][0] + m1 * Tt[1][0]) + p2 * (Tn[1][1] + m2 * Tt[1][1]))
                ok = (two & good & (p1 > 0) & (p2 > 0) & (~fric[0] | (sl1 > 0))
                      & (~fric[1] | (sl2 > 0)) & c1 & c2)
                take(ok, MODE_BOTH, p1, p2, a, b)

    valid = count == 1
    mode = np.where(valid, mode, MODE_FAIL)
    w1 = An[0] + (mu[None, :, 0] * s1)[..., None] * At[0]
    w2 = An[1] + (mu[None, :, 1] * s2)[..., None] * At[1]
    t = t0 + phi1[..., None] * w1 + phi2[..., None] * w2
    return Motion(t=t, valid=valid, mode=mode, phi=np.stack([phi1, phi2], -1))


def friction_corners(mu: float, nc):
    """The friction corners μ' ∈ {0, μ} per contact (THEORY §5): a list of (K, 2) arrays.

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
