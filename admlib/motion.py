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

from . import kernels as _kernels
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
    (w_t·t0 = 0 with μ' > 0) are both signs tried, so without ties there is a single
    option and no wasted work."""
    tie = (np.abs(d0) <= TIE) & (mu > 0)
    s_nom = np.where(d0 > 0, -1.0, 1.0)
    ones = np.ones(mu.shape, bool)
    if not tie.any():
        return [(s_nom, ones)]
    return [(np.where(tie, 1.0, s_nom), ones), (np.full(mu.shape, -1.0), tie)]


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


def _single(A, wn, wt, t0, mu) -> Motion:
    """One contact: free when w_n·t0 ≥ 0, else held with friction opposing the nominal
    sliding.  ``mu`` (n, K); results (C, n, K, ...)."""
    AT = np.swapaxes(A, 1, 2)
    An = np.matmul(wn[None], AT)[:, None]                 # (C, 1, K, 3)
    At = np.matmul(wt[None], AT)[:, None]
    G, H = _dot3(wn, An), _dot3(wn, At)                   # (C, 1, K)
    Tn, Tt = _dot3(wt, An), _dot3(wt, At)
    n0, d0 = wn @ t0, wt @ t0                             # (K,)
    fric = mu > 0
    shape = (A.shape[0],) + mu.shape
    count = np.zeros(shape, int)
    phi = sg = None
    for s, cnd in _sign_options(d0, mu):
        ms = mu * s
        den = G + ms * H
        with np.errstate(divide="ignore", invalid="ignore"):
            ph = np.where(den != 0, -n0 / den, -np.inf)
        phz = np.where(np.isfinite(ph), ph, 0.0)
        slide = -s * (d0 + phz * (Tn + ms * Tt))
        ok = (ph > 0) & (~fric | (slide > 0)) & cnd
        count = count + ok
        if phi is None:                                   # the nominal option by default
            phi, sg = phz, np.broadcast_to(s, shape)
        else:
            phi = np.where(ok, phz, phi)
            sg = np.where(ok, s, sg)
    free = n0 >= 0
    valid = free | (count == 1)
    phi = np.where(free, 0.0, phi)
    t = t0 + phi[..., None] * (An + (mu * sg)[..., None] * At)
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


def _double(A, wn, wt, nc, t0, mu) -> Motion:
    """One or two contacts, the two-contact rows by the four LCP modes.  ``mu`` (n, K, 2);
    results (C, n, K, ...).  Every candidate motion is t0 + φ1·A·w1 + φ2·A·w2 with
    w_i = w_n,i + μ_i·s_i·w_t,i, so all mode tests are products of the (C, K) scalars
    w·A·w, computed once for all friction corners."""
    AT = np.swapaxes(A, 1, 2)
    An = [np.matmul(wn[None, :, i], AT)[:, None] for i in (0, 1)]   # (C, 1, K, 3)
    At = [np.matmul(wt[None, :, i], AT)[:, None] for i in (0, 1)]
    G = [[_dot3(wn[:, i], An[j]) for j in (0, 1)] for i in (0, 1)]   # w_n,i·A·w_n,j (C,1,K)
    H = [[_dot3(wn[:, i], At[j]) for j in (0, 1)] for i in (0, 1)]   # w_n,i·A·w_t,j
    Tn = [[_dot3(wt[:, i], An[j]) for j in (0, 1)] for i in (0, 1)]  # w_t,i·A·w_n,j
    Tt = [[_dot3(wt[:, i], At[j]) for j in (0, 1)] for i in (0, 1)]  # w_t,i·A·w_t,j
    n0 = wn @ t0                                                    # (K, 2)
    d0 = wt @ t0
    mus = [mu[..., 0], mu[..., 1]]                                  # (n, K)
    fric = [m > 0 for m in mus]
    opts = [_sign_options(d0[:, i], mus[i]) for i in (0, 1)]
    shape = (A.shape[0],) + mus[0].shape

    # single held contact i with sign option j: φ, validity, the other contact's normal speed
    held = {}
    for i in (0, 1):
        o = 1 - i
        for j, (s, cnd) in enumerate(opts[i]):
            ms = mus[i] * s
            den = G[i][i] + ms * H[i][i]
            with np.errstate(divide="ignore", invalid="ignore"):
                phi = np.where(den != 0, -n0[:, i] / den, -np.inf)
            phz = np.where(np.isfinite(phi), phi, 0.0)
            slide = -s * (d0[:, i] + phz * (Tn[i][i] + ms * Tt[i][i]))
            ok = (phi > 0) & (~fric[i] | (slide > 0)) & cnd
            sep = n0[:, o] + phz * (G[o][i] + ms * H[o][i])
            held[i, j] = (phz, ok, sep, s)

    one = nc == 1
    two = ~one
    # candidates: (mask, mode, φ1, φ2, s1, s2); the first is the fallback guess
    cands = [(np.zeros(shape, bool), MODE_FAIL,
              np.where(n0[:, 0] < 0, held[0, 0][0], 0.0), 0.0, opts[0][0][0], opts[1][0][0])]
    free1 = one & (n0[:, 0] >= 0)
    cands.append((np.broadcast_to(free1, shape), MODE_FREE, 0.0, 0.0, 1.0, 1.0))
    for j in range(len(opts[0])):
        phz, ok, _, s = held[0, j]
        cands.append((one & ~free1 & ok, MODE_ONE, phz, 0.0, s, 1.0))
    if np.any(two):
        free2 = two & (n0[:, 0] >= 0) & (n0[:, 1] >= 0)
        cands.append((np.broadcast_to(free2, shape), MODE_FREE, 0.0, 0.0, 1.0, 1.0))
        for j in range(len(opts[0])):
            phz, ok, sep, s = held[0, j]
            cands.append((two & ok & (sep > 0), MODE_ONE, phz, 0.0, s, 1.0))
        for j in range(len(opts[1])):
            phz, ok, sep, s = held[1, j]
            cands.append((two & ok & (sep > 0), MODE_TWO, 0.0, phz, 1.0, s))
        rhs1, rhs2 = -n0[:, 0], -n0[:, 1]
        for a, c1 in opts[0]:
            for b, c2 in opts[1]:
                m1, m2 = mus[0] * a, mus[1] * b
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
                cands.append((ok, MODE_BOTH, p1, p2, a, b))

    _, valid, mode, (phi1, phi2, s1, s2) = _pick(cands, shape)
    w1 = An[0] + (mus[0] * s1)[..., None] * At[0]
    w2 = An[1] + (mus[1] * s2)[..., None] * At[1]
    t = t0 + phi1[..., None] * w1 + phi2[..., None] * w2
    return Motion(t=t, valid=valid, mode=mode, phi=np.stack([phi1, phi2], -1))


def resolve_corners(A, wn, wt, nc, t0, mu) -> Motion:
    """:func:`resolve_motion` at several friction settings at once.

    ``mu`` (n, K, 2); results carry a friction axis: ``t`` (C, n, K, 3), ``valid`` (C, n, K).
    The friction-independent products are computed once for all n settings."""
    A, wn, wt, K = _shapes(A, wn, wt)
    nc = np.broadcast_to(np.asarray(nc, int), (K,))
    t0 = np.asarray(t0, float)
    mu = _mu_rows(mu, K)
    if _kernels.AVAILABLE:
        return _compiled(A, wn, wt, nc, t0, mu)
    if np.all(nc == 1):
        return _single(A, wn[:, 0], wt[:, 0], t0, mu[..., 0])
    return _double(A, wn, wt, nc, t0, mu)


def _compiled(A, wn, wt, nc, t0, mu) -> Motion:
    """:func:`_single` / :func:`_double` by the compiled kernels of :mod:`admlib.kernels`
    (the same arithmetic; the products A·w by NumPy, as there)."""
    AT = np.swapaxes(A, 1, 2)
    if np.all(nc == 1):
        w, v = wn[:, 0], wt[:, 0]
        An, At = np.matmul(w[None], AT), np.matmul(v[None], AT)          # (C, K, 3)
        t, valid, mode, phi = _kernels.single(An, At, w, v, w @ t0, v @ t0, mu[..., 0], t0)
    else:
        An = np.stack([np.matmul(wn[None, :, i], AT) for i in (0, 1)])   # (2, C, K, 3)
        At = np.stack([np.matmul(wt[None, :, i], AT) for i in (0, 1)])
        t, valid, mode, phi = _kernels.double(An, At, wn, wt, wn @ t0, wt @ t0, mu, nc, t0)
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
    C = A.shape[0]
    shape = (C, K)
    AT = np.swapaxes(A, 1, 2)
    An = [np.matmul(wn[None, :, i], AT) for i in (0, 1)]             # A·w_n,i (C, K, 3)
    At = [np.matmul(wt[None, :, i], AT) for i in (0, 1)]
    G = [[_dot3(wn[:, i], An[j]) for j in (0, 1)] for i in (0, 1)]   # w_n,i·A·w_n,j
    H = [[_dot3(wn[:, i], At[j]) for j in (0, 1)] for i in (0, 1)]   # w_n,i·A·w_t,j
    Tn = [[_dot3(wt[:, i], An[j]) for j in (0, 1)] for i in (0, 1)]  # w_t,i·A·w_n,j
    Tt = [[_dot3(wt[:, i], At[j]) for j in (0, 1)] for i in (0, 1)]  # w_t,i·A·w_t,j
    n0 = np.einsum("kia,ka->ki", wn, t0)                              # (K, 2)
    d0 = np.einsum("kia,ka->ki", wt, t0)
    mus = [mu[:, 0], mu[:, 1]]
    fric = [m > 0 for m in mus]
    one = nc == 1
    two = ~one

    def speeds(i, p1, s1, p2, s2):
        """Normal speed and slip of contact i under forces (φ1, ψ1, φ2, ψ2)."""
        vn = n0[:, i] + p1 * G[i][0] + s1 * H[i][0] + p2 * G[i][1] + s2 * H[i][1]
        vt = d0[:, i] + p1 * Tn[i][0] + s1 * Tt[i][0] + p2 * Tn[i][1] + s2 * Tt[i][1]
        return vn, vt

    def solve2(a, b, c, d, r1, r2):
        det = a * d - b * c
        with np.errstate(divide="ignore", invalid="ignore"):
            x = (d * r1 - b * r2) / det
            y = (a * r2 - c * r1) / det
        good = (det != 0) & np.isfinite(x) & np.isfinite(y)
        return np.where(good, x, 0.0), np.where(good, y, 0.0), good

    z = np.zeros(shape)
    # candidates: (mask, mode, φ1, ψ1, φ2, ψ2); the first is the fallback (t = t0)
    cands = [(np.zeros(shape, bool), MODE_FAIL, z, z, z, z)]
    free = np.where(one, n0[:, 0] >= 0, (n0[:, 0] >= 0) & (n0[:, 1] >= 0))
    cands.append((free, MODE_FREE, z, z, z, z))
    modes = ((MODE_ONE, MODE_STICK_ONE), (MODE_TWO, MODE_STICK_TWO))
    for i, (m_slide, m_stick) in enumerate(modes):
        o = 1 - i
        rows = (one | two) if i == 0 else two
        put = (lambda p, s: (p, s, z, z)) if i == 0 else (lambda p, s: (z, z, p, s))
        for s in (1.0, -1.0):                                        # sliding, ψ = s·μ'φ
            ms = mus[i] * s
            den = G[i][i] + ms * H[i][i]
            with np.errstate(divide="ignore", invalid="ignore"):
                ph = np.where(den != 0, -n0[:, i] / den, -np.inf)
            ph = np.where(np.isfinite(ph), ph, -1.0)
            f = put(ph, ms * ph)
            _, vt = speeds(i, *f)
            vo, _ = speeds(o, *f)
            ok = (rows & (ph > 0) & ((s > 0) | fric[i]) & (~fric[i] | (-s * vt > 0))
                  & (one | (vo > 0)))
            cands.append((ok, m_slide) + f)
        ph, ps, good = solve2(G[i][i], H[i][i], Tn[i][i], Tt[i][i], -n0[:, i], -d0[:, i])
        f = put(ph, ps)
        vo, _ = speeds(o, *f)
        ok = rows & good & fric[i] & (ph > 0) & (np.abs(ps) < mus[i] * ph) & (one | (vo > 0))
        cands.append((ok, m_stick) + f)
    for a in (1.0, -1.0):                                            # both sliding
        for b in (1.0, -1.0):
            m1, m2 = mus[0] * a, mus[1] * b
            p1, p2, good = solve2(G[0][0] + m1 * H[0][0], G[0][1] + m2 * H[0][1],
                                  G[1][0] + m1 * H[1][0], G[1][1] + m2 * H[1][1],
                                  -n0[:, 0], -n0[:, 1])
            f = (p1, m1 * p1, p2, m2 * p2)
            _, v1 = speeds(0, *f)
            _, v2 = speeds(1, *f)
            ok = (two & good & (p1 > 0) & (p2 > 0) & ((a > 0) | fric[0]) & ((b > 0) | fric[1])
                  & (~fric[0] | (-a * v1 > 0)) & (~fric[1] | (-b * v2 > 0)))
            cands.append((ok, MODE_BOTH) + f)
    cands.append(_jam(A, wn, wt, two & fric[0] & fric[1], t0, mus))

    count, valid, mode, (p1, s1, p2, s2) = _pick(cands, shape)
    t = t0 + (p1[..., None] * An[0] + s1[..., None] * At[0]
              + p2[..., None] * An[1] + s2[..., None] * At[1])
    t = np.where((mode == MODE_JAM)[..., None], 0.0, t)
    return CoulombMotion(t=t, valid=valid, mode=mode, phi=np.stack([p1, p2], -1),
                         psi=np.stack([s1, s2], -1), count=count)


def _jam(A, wn, wt, rows, t0, mus):
    """The both-sticking candidate (t = 0): forces x = (φ1, ψ1, φ2, ψ2) with
    W·x = −A⁻¹t0, W = [w_n,1 w_t,1 w_n,2 w_t,2], strictly inside both cones
    (μ'φ ± ψ > 0).  The solutions are x_p + τ·h (h spans the null space of W: a
    self-equilibrated pair, the wedging forces); each cone condition bounds τ from one
    side, so consistency is a non-empty interval.  Reported: the least φ1 + φ2."""
    C, K = A.shape[0], wn.shape[0]
    F = np.linalg.solve(A, np.swapaxes(np.broadcast_to(t0, (C, K, 3)), 1, 2))      # A⁻¹t0
    F = np.swapaxes(F, 1, 2)                                                  # (C, K, 3)
    W = np.stack([wn[:, 0], wt[:, 0], wn[:, 1], wt[:, 1]], -1)                 # (K, 3, 4)
    h = np.stack([(-1) ** k * np.linalg.det(np.delete(W, k, axis=2)) for k in range(4)], -1)
    WW = W @ np.swapaxes(W, 1, 2)
    full = rows & (np.abs(np.linalg.det(WW)) > FULL_RANK)
    WW = np.where(full[:, None, None], WW, np.eye(3))
    y = np.linalg.solve(WW[None], -F[..., None])[..., 0]
    xp = np.einsum("kai,cka->cki", W, y)                                      # (C, K, 4)
    E = np.zeros((K, 4, 4))                                                   # μφ ∓ ψ rows
    E[:, 0, 0] = E[:, 1, 0] = mus[0]
    E[:, 0, 1], E[:, 1, 1] = -1.0, 1.0
    E[:, 2, 2] = E[:, 3, 2] = mus[1]
    E[:, 2, 3], E[:, 3, 3] = -1.0, 1.0
    a = np.einsum("kji,cki->ckj", E, xp)
    b = np.broadcast_to(np.einsum("kji,ki->kj", E, h)[None], a.shape)
    with np.errstate(divide="ignore", invalid="ignore"):
        r = -a / b
    lo = np.max(np.where(b > 0, r, -np.inf), -1)
    hi = np.min(np.where(b < 0, r, np.inf), -1)
    flat = np.all((b != 0) | (a > 0), -1)
    ok = rows & full & flat & (lo < hi)
    dsum = h[:, 0] + h[:, 2]
    tau = np.where(dsum > 0, lo, np.where(dsum < 0, hi, np.where(np.isfinite(lo), lo, hi)))
    tau = np.where(np.isfinite(tau), tau, 0.0)
    tau = np.where(ok, tau, 0.0)
    x = xp + tau[..., None] * h[None]
    x = np.where(ok[..., None], x, 0.0)
    return (ok, MODE_JAM, x[..., 0], x[..., 1], x[..., 2], x[..., 3])
