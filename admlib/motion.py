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

__all__ = ["Motion", "contact_wrenches", "resolve_motion", "friction_corners",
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


def resolve_motion(A, wn, wt, nc, t0, mu) -> Motion:
    """Resolve the motion of every configuration under every admittance.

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
    A = np.asarray(A, float)
    if A.ndim == 2:
        A = A[None]
    wn = np.asarray(wn, float)
    wt = np.asarray(wt, float)
    if wn.ndim == 2:
        wn, wt = wn[:, None], wt[:, None]
    K = wn.shape[0]
    if wn.shape[1] == 1:
        wn = np.concatenate([wn, np.zeros_like(wn)], 1)
        wt = np.concatenate([wt, np.zeros_like(wt)], 1)
    nc = np.broadcast_to(np.asarray(nc, int), (K,))
    t0 = np.asarray(t0, float)
    mu = np.asarray(mu, float)
    if mu.ndim < 2:
        mu = np.broadcast_to(mu, (K,))
        mu = np.stack([mu, mu], -1)
    mu = np.broadcast_to(mu, (K, 2))
    if np.any(mu < 0):
        raise ValueError(f"friction must be ≥ 0, got {float(mu.min())!r}")
    C = A.shape[0]
    signs = np.array([1.0, -1.0])

    # --- single-held candidates per contact i and sign ---------------------------
    held = {}
    for i in (0, 1):
        cand = _sign_candidates(wt[:, i], t0, mu[:, i])          # (K, 2)
        for j, s in enumerate(signs):
            t, phi, ok = _single(A, wn[:, i], wt[:, i], t0, mu[:, i], np.full(K, s))
            held[i, j] = (t, phi, ok & cand[None, :, j])
    loaded = [_dot(wn[:, i], t0) < 0 for i in (0, 1)]             # (K,)

    # --- one contact ------------------------------------------------------------
    n_ok1 = held[0, 0][2].astype(int) + held[0, 1][2]
    use_plus = held[0, 0][2] | ~held[0, 1][2]
    t1 = np.where(use_plus[..., None], held[0, 0][0], held[0, 1][0])
    phi1 = np.where(use_plus, held[0, 0][1], held[0, 1][1])
    free1 = ~loaded[0]
    t_single = np.where(free1[None, :, None], t0, t1)
    valid_single = np.where(free1[None], True, n_ok1 == 1)
    mode_single = np.where(free1[None], MODE_FREE, np.where(n_ok1 == 1, MODE_ONE, MODE_FAIL))
    phi_single = np.stack([np.where(free1[None], 0.0, phi1), np.zeros((C, K))], -1)

    # --- two contacts -------------------------------------------------------------
    count = np.zeros((C, K), int)
    t_two = np.broadcast_to(t0, (C, K, 3)).copy()
    phi_two = np.zeros((C, K, 2))
    mode_two = np.full((C, K), MODE_FAIL)
    # free
    ok = (_dot(wn[:, 0], t0) >= 0) & (_dot(wn[:, 1], t0) >= 0)
    ok = np.broadcast_to(ok[None], (C, K))
    count += ok
    mode_two = np.where(ok, MODE_FREE, mode_two)
    # one held, other separating
    for i, mode in ((0, MODE_ONE), (1, MODE_TWO)):
        o = 1 - i
        for j in (0, 1):
            t, phi, okh = held[i, j]
            okm = okh & (_dot(wn[None, :, o], t) > 0)
            count += okm
            t_two = np.where(okm[..., None], t, t_two)
            ph = np.zeros((C, K, 2))
            ph[..., i] = phi
            phi_two = np.where(okm[..., None], ph, phi_two)
            mode_two = np.where(okm, mode, mode_two)
    # both held
    cand = [_sign_candidates(wt[:, i], t0, mu[:, i]) for i in (0, 1)]
    Nt = wn                                                         # (K, 2, 3)
    rhs = -np.einsum("kij,j->ki", Nt, t0)                          # (K, 2)
    guess_t = None
    for j1, s1 in enumerate(signs):
        for j2, s2 in enumerate(signs):
            W = wn + (mu * np.array([s1, s2]))[..., None] * wt          # (K, 2, 3)
            AW = np.einsum("cij,kmj->ckmi", A, W)                        # (C, K, 2, 3)
            M = np.einsum("kri,ckmi->ckrm", Nt, AW)                      # (C, K, 2, 2)
            det = M[..., 0, 0] * M[..., 1, 1] - M[..., 0, 1] * M[..., 1, 0]
            with np.errstate(divide="ignore", invalid="ignore"):
                p1 = (M[..., 1, 1] * rhs[None, :, 0] - M[..., 0, 1] * rhs[None, :, 1]) / det
                p2 = (M[..., 0, 0] * rhs[None, :, 1] - M[..., 1, 0] * rhs[None, :, 0]) / det
            good = np.isfinite(p1) & np.isfinite(p2) & (det != 0)
            p1, p2 = np.where(good, p1, 0.0), np.where(good, p2, 0.0)
            t = t0 + AW[..., 0, :] * p1[..., None] + AW[..., 1, :] * p2[..., None]
            sl1 = -s1 * _dot(wt[None, :, 0], t)
            sl2 = -s2 * _dot(wt[None, :, 1], t)
            okb = (good & (p1 > 0) & (p2 > 0)
                   & ((mu[:, 0] == 0)[None] | (sl1 > 0)) & ((mu[:, 1] == 0)[None] | (sl2 > 0))
                   & (cand[0][None, :, j1] & cand[1][None, :, j2]))
            count += okb
            t_two = np.where(okb[..., None], t, t_two)
            phi_two = np.where(okb[..., None], np.stack([p1, p2], -1), phi_two)
            mode_two = np.where(okb, MODE_BOTH, mode_two)
            if guess_t is None:
                guess_t = t
    valid_two = count == 1
    mode_two = np.where(valid_two, mode_two, MODE_FAIL)
    # a failed two-point configuration keeps its last consistent mode, else the both-held guess
    t_two = np.where((count == 0)[..., None], guess_t, t_two)

    two = (nc == 2)[None]
    return Motion(t=np.where(two[..., None], t_two, t_single),
                  valid=np.where(two, valid_two, valid_single),
                  mode=np.where(two, mode_two, mode_single),
                  phi=np.where(two[..., None], phi_two, phi_single))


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
