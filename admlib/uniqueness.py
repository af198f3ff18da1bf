"""Coulomb uniqueness: margins that rule out rest and pivoting (docs/theory.md §17).

Under t = t0 + A·Σ f_i with f_i = φ_i·w_n,i + ψ_i·w_t,i inside contact i's friction
cone, write F = A⁻¹t0 (body frame, at the body origin): the wrench the wrist applies
to a peg held still.  Two motions of the full Coulomb model (docs/theory.md §5.1) jam
an insertion:

- **rest** (t = 0, two contacts): −F lies in the wrench cone C of the contacts, the cone
  spanned by w_n,i ± μ'_i·w_t,i (:func:`rest_margin`);
- **pivot** about a sticking contact i (the other separating): t = ω·ξ_i with
  ξ_i = w_n,i × w_t,i, the rotation about the contact point (:func:`pivot_margin`).

Each margin is signed, positive where that mode is impossible, scale-free (A → cA leaves
it unchanged) and non-increasing in each μ'_i, so its value at μ'_i = μ is its worst over
[0, μ].  Everything is vectorised over C admittances and K configurations: ``A``
(C, 3, 3), ``wn``, ``wt`` (K, 2, 3), ``nc`` (K,), ``t0_B`` (3,) or (K, 3); results
(C, K).  The nominal twist is a body-frame twist per configuration: the ``tool`` and
``world`` approaches of :func:`nominal_twists`.

>>> import numpy as np
>>> from admlib.motion import contact_wrenches
>>> wn, wt = contact_wrenches([[[0.0, 0.0]]], [[[0.6, 0.8]]])     # a 37° slope at the origin
>>> A = np.eye(3)[None]
>>> float(pivot_margin(A, wn, wt, [1], [0.0, -1.0, 0.0], 0.5)[0, 0, 0]) > 0  # slides
True
>>> float(pivot_margin(A, wn, wt, [1], [0.0, -1.0, 0.0], 0.9)[0, 0, 0]) < 0  # sticks
True
"""
from __future__ import annotations

from itertools import combinations

import numpy as np

from .screws import NOMINAL_FRAMES as FRAMES
from .screws import nominal_twist
from .tolerances import PARALLEL

__all__ = ["wedged", "FRAMES", "nominal_twists", "broadcast_contacts", "applied_wrench",
           "cone_generators", "cone_distance",
           "rest_margin", "pivot_margin", "uniqueness_margins"]

# Cone generators are parallel (no facet, no pair projection: a duplicated generator at
# μ' = 0) or coplanar (no triple) when their normalised cross product or determinant is
# below tolerances.PARALLEL; a generator within PARALLEL of a plane is on it.


def nominal_twists(q, frame: str, t0_tool=(0.0, -1.0, 0.0)) -> np.ndarray:
    """The nominal twist t0_B (K, 3), body frame at the body origin, of every
    configuration ``q`` (K, 3) for an approach ``frame`` (docs/theory.md §1, §17.1).

    ``tool``: the robot drives the peg along its own axis, t0_B = ``t0_tool`` for every
    q.  ``world``: the robot moves straight down in the world at unit speed without
    turning, t0_W = (0, −1, 0), so t0_B = (R(θ)ᵀ(0, −1), 0) (for another ``t0_tool``, its
    linear part in world axes).  The formula: :func:`admlib.screws.nominal_twist`.

    >>> nominal_twists([[0.0, 1.0, np.pi / 2]], "world").round(12).tolist()
    [[-1.0, -0.0, 0.0]]
    >>> nominal_twists([[0.0, 1.0, 0.3]], "tool").tolist()
    [[0.0, -1.0, 0.0]]
    >>> nominal_twists([[0.0, 1.0, 0.0]], "robot")
    Traceback (most recent call last):
    ...
    ValueError: nominal frame must be one of ('tool', 'world'), got 'robot'
    """
    q = np.atleast_2d(np.asarray(q, float))
    return nominal_twist(q[:, 2], frame, t0_tool)


def _t0_rows(t0_B, K):
    t0 = np.asarray(t0_B, float)
    if t0.shape not in ((3,), (K, 3)):
        raise ValueError(f"t0_B must be (3,) or (K, 3) = ({K}, 3), got shape {t0.shape}")
    return np.broadcast_to(t0, (K, 3))


def broadcast_contacts(A, wn, wt, nc, t0_B, mu):
    """Arguments in the shapes of this module: A (C, 3, 3), wn and wt (K, 2, 3) (a single
    contact's slot repeated), nc (K,), t0_B (K, 3), mu (K, 2); bad friction raises."""
    A = np.asarray(A, float)
    A = A[None] if A.ndim == 2 else A
    wn = np.asarray(wn, float)
    wt = np.asarray(wt, float)
    if wn.ndim == 2:
        wn, wt = wn[:, None], wt[:, None]
    if wn.shape[1] == 1:
        wn = np.concatenate([wn, wn], 1)
        wt = np.concatenate([wt, wt], 1)
    K = wn.shape[0]
    nc = np.broadcast_to(np.asarray(nc, int), (K,))
    mu = np.asarray(mu, float)
    if not np.all(np.isfinite(mu)) or np.any(mu < 0):
        raise ValueError(f"friction must be finite and ≥ 0, got {mu.tolist()!r}")
    if mu.ndim <= 1:
        mu = np.broadcast_to(mu, (K,))
        mu = np.stack([mu, mu], -1)
    mu = np.broadcast_to(mu, (K, 2))
    return A, wn, wt, nc, _t0_rows(t0_B, K), mu


def applied_wrench(A, t0_B) -> np.ndarray:
    """F = A⁻¹·t0 (C, K, 3): the body wrench at the body origin that the wrist applies to
    a peg held still (docs/theory.md §5.1, §17).

    >>> applied_wrench(2.0 * np.eye(3), [0.0, -1.0, 0.0]).tolist()
    [[[0.0, -0.5, 0.0]]]
    """
    A = np.asarray(A, float)
    A = A[None] if A.ndim == 2 else A
    t0 = np.atleast_2d(np.asarray(t0_B, float))
    return np.einsum("cij,kj->cki", np.linalg.inv(A), t0)


def cone_generators(wn, wt, nc, mu) -> np.ndarray:
    """The edges w_n,i ± μ'_i·w_t,i (K, 4, 3) of the contacts' wrench cone; a single
    contact's edges are repeated (docs/theory.md §17.2)."""
    _, wn, wt, nc, _, mu = broadcast_contacts(np.eye(3), wn, wt, nc, np.zeros(3), mu)
    e = np.stack([wn[:, 0] + mu[:, 0, None] * wt[:, 0], wn[:, 0] - mu[:, 0, None] * wt[:, 0],
                  wn[:, 1] + mu[:, 1, None] * wt[:, 1], wn[:, 1] - mu[:, 1, None] * wt[:, 1]], 1)
    one = nc == 1
    e[one, 2:] = e[one, :2]
    return e


def cone_distance(x, E) -> np.ndarray:
    """Signed Euclidean distance of points ``x`` (C, K, 3) from the cones spanned by the
    generators ``E`` (K, G, 3): the distance to the cone outside it, minus the distance
    to its boundary inside it, capped at ±|x| (docs/theory.md §17.2).

    Outside, the nearest point of a polyhedral cone is the apex, the foot on a ray, or the
    foot on the plane of two generators with non-negative coefficients: every such point
    is in the cone, so the least distance over them is exact.  Inside (some three
    generators hold x with non-negative coefficients), the distance to the boundary is
    the least distance to a facet plane, a plane of two generators with all the others on
    one side; a cone without facets is the whole space.

    >>> E = np.array([[[1.0, 0, 1], [-1, 0, 1], [0, 1, 1], [0, -1, 1]]])   # a square cone
    >>> cone_distance(np.array([[[0.0, 0.0, 1.0]]]), E).round(6).tolist()       # on the axis
    [[-0.57735]]
    >>> cone_distance(np.array([[[0.0, 0.0, -1.0]]]), E).tolist()               # opposite
    [[1.0]]
    """
    x = np.asarray(x, float)
    E = np.asarray(E, float)
    G = E.shape[1]
    nx = np.linalg.norm(x, axis=-1)
    d2 = nx ** 2                                                   # the apex
    for j in range(G):
        e = E[:, j]
        ne = np.linalg.norm(e, axis=-1)
        u = e / np.where(ne > 0, ne, 1.0)[:, None]
        c = np.maximum(np.einsum("cka,ka->ck", x, u), 0.0)
        d2 = np.minimum(d2, np.where(ne > 0, nx ** 2 - c ** 2, d2))
    inside = np.zeros(x.shape[:2], bool)
    d_in = np.full(x.shape[:2], np.inf)
    for j, k in combinations(range(G), 2):
        a, b = E[:, j], E[:, k]
        h = np.cross(a, b)
        nh = np.linalg.norm(h, axis=-1)
        scale = np.linalg.norm(a, axis=-1) * np.linalg.norm(b, axis=-1)
        ok = nh > PARALLEL * np.maximum(scale, 1e-300)
        gaa, gab, gbb = (a * a).sum(-1), (a * b).sum(-1), (b * b).sum(-1)
        det = np.where(ok, gaa * gbb - gab ** 2, 1.0)
        xa, xb = np.einsum("cka,ka->ck", x, a), np.einsum("cka,ka->ck", x, b)
        ca, cb = (gbb * xa - gab * xb) / det, (gaa * xb - gab * xa) / det
        foot = ok & (ca >= 0) & (cb >= 0)
        d2 = np.where(foot, np.minimum(d2, nx ** 2 - (ca * xa + cb * xb)), d2)
        # a facet: every other generator on one side of the plane of a and b
        hu = h / np.where(ok, nh, 1.0)[:, None]
        others = [m for m in range(G) if m not in (j, k)]
        side = np.stack([np.einsum("ka,ka->k", E[:, m], hu) for m in others], -1)
        tol = PARALLEL * np.maximum(np.linalg.norm(E[:, others], axis=-1), 1e-300)
        up, down = np.all(side >= -tol, -1), np.all(side <= tol, -1)
        facet = ok & (up | down) & ~(up & down)
        sgn = np.where(up, 1.0, -1.0)
        d_in = np.where(facet, np.minimum(d_in, sgn * np.einsum("cka,ka->ck", x, hu)), d_in)
    for trio in combinations(range(G), 3):
        M = np.stack([E[:, m] for m in trio], -1)                  # (K, 3, 3)
        dm = np.linalg.det(M)
        good = np.abs(dm) > PARALLEL * np.prod(np.linalg.norm(M, axis=1), -1)
        Mi = np.linalg.inv(np.where(good[:, None, None], M, np.eye(3)))
        lam = np.einsum("kij,ckj->cki", Mi, x)                     # (C, K, 3)
        inside |= good & np.all(lam >= 0, -1)
    d_out = np.sqrt(np.maximum(d2, 0.0))
    return np.where(inside, -np.minimum(d_in, nx), d_out)


def wedged(wn, wt, nc, mu, tol: float = 1e-9) -> np.ndarray:
    """Two contacts whose friction cones' four edges positively span the plane's wrenches
    (K,): every applied wrench is balanced with both contacts inside their cones, so rest
    is consistent whatever A is (Whitney's wedging: the line between the contacts lies
    inside both cones).  No admittance can be certified there; only the path that leads
    there can be changed.  The test: the edges have rank 3 and their one null combination
    has all coefficients of one sign (each at least ``tol`` of the largest).

    >>> from admlib.motion import contact_wrenches
    >>> n = np.array([[[1.0, 0.0], [-1.0, 0.0]]])            # two walls facing each other
    >>> wn, wt = contact_wrenches(np.array([[[-0.5, 0.0], [0.5, 0.0]]]), n)
    >>> wedged(wn, wt, [2], 0.3).tolist(), wedged(wn, wt, [2], 0.0).tolist()
    ([True], [False])
    """
    E = cone_generators(wn, wt, nc, mu)                            # (K, 4, 3)
    _, sv, vt = np.linalg.svd(np.swapaxes(E, 1, 2))                # (K, 3, 4)
    lam = vt[:, -1]                                                # the null combination
    rank3 = sv[:, -1] > 1e-9 * np.maximum(sv[:, 0], 1e-300)
    big = np.abs(lam).max(-1, keepdims=True)
    pos = np.all(lam > tol * big, -1) | np.all(lam < -tol * big, -1)
    nc = np.broadcast_to(np.asarray(nc), (len(E),))
    return (nc == 2) & rank3 & pos


def rest_margin(A, wn, wt, nc, t0_B, mu) -> np.ndarray:
    """Rest is impossible where this is positive (docs/theory.md §17.2): the signed
    distance of −F/|F| from the contacts' wrench cone at friction ``mu`` (per contact),
    in the Euclidean metric of body wrenches at the body origin (moments in force·W);
    the sine of the angle between −F and the cone, in [−1, 1].  Single contacts get
    +inf: their rest is the ω = 0 case of :func:`pivot_margin`.

    >>> from admlib.motion import contact_wrenches
    >>> n = np.array([[[0.7071, 0.7071], [-0.7071, 0.7071]]])      # a V notch under the peg
    >>> wn, wt = contact_wrenches(np.array([[[-0.5, 0.0], [0.5, 0.0]]]), n)
    >>> float(rest_margin(np.eye(3), wn, wt, [2], [0.0, -1.0, 0.0], 0.3)[0, 0]) < 0  # wedged
    True
    >>> float(rest_margin(np.eye(3), wn, wt, [2], [0.0, -1.0, 0.0], 0.0)[0, 0])   # on a flat cone
    0.0
    """
    A, wn, wt, nc, t0, mu = broadcast_contacts(A, wn, wt, nc, t0_B, mu)
    out = np.full((A.shape[0], len(nc)), np.inf)
    two = np.nonzero(nc == 2)[0]
    if len(two):
        F = np.einsum("cij,kj->cki", np.linalg.inv(A), t0[two])
        x = -F / np.maximum(np.linalg.norm(F, axis=-1, keepdims=True), 1e-300)
        out[:, two] = cone_distance(x, cone_generators(wn[two], wt[two], 2, mu[two]))
    return out


def pivot_margin(A, wn, wt, nc, t0_B, mu) -> np.ndarray:
    """Pivoting about contact i is impossible where margin[..., i] is positive
    (docs/theory.md §17.3); shape (C, K, 2), +inf for an absent second contact.

    With contact i sticking, t = ω·ξ_i, ξ_i = w_n,i × w_t,i (the unit rotation about the
    contact point), ω = ξ_i·F / (ξ_i·A⁻¹ξ_i), and the contact wrench is
    f_i = ω·A⁻¹ξ_i − F = φ·w_n,i + ψ·w_t,i.  The margin is the larger of the angle
    |atan2(ψ, φ)| − atan μ'_i by which f_i lies outside the friction cone (radians) and,
    with two contacts, −ω·(w_n,o·ξ_i): the other contact's normal speed, which must be
    positive for it to separate (nominal speeds)."""
    A, wn, wt, nc, t0, mu = broadcast_contacts(A, wn, wt, nc, t0_B, mu)
    Ai = np.linalg.inv(A)
    F = np.einsum("cij,kj->cki", Ai, t0)
    out = np.full(F.shape[:2] + (2,), np.inf)
    for i in (0, 1):
        xi = np.cross(wn[:, i], wt[:, i])                          # (K, 3)
        Axi = np.einsum("cij,kj->cki", Ai, xi)
        omega = np.einsum("cka,ka->ck", F, xi) / np.einsum("cka,ka->ck", Axi, xi)
        f = omega[..., None] * Axi - F
        phi = np.einsum("cka,ka->ck", f[..., :2], wn[:, i, :2])
        psi = np.einsum("cka,ka->ck", f[..., :2], wt[:, i, :2])
        ang = np.abs(np.arctan2(psi, phi)) - np.arctan(mu[:, i])
        o = 1 - i
        sep = -omega * np.einsum("ka,ka->k", wn[:, o], xi)
        two = np.maximum(ang, sep)
        out[..., i] = np.where(nc == 2, two, ang if i == 0 else np.inf)
    return out


def uniqueness_margins(A, wn, wt, nc, t0_B, mu) -> np.ndarray:
    """The least of the rest and pivot margins (C, K) at friction ``mu``: positive where
    neither rest nor a pivot is a consistent motion.  At ``mu`` = the design friction it
    is the worst value over every μ' ∈ [0, μ] per contact (docs/theory.md §17.4)."""
    r = rest_margin(A, wn, wt, nc, t0_B, mu)
    p = pivot_margin(A, wn, wt, nc, t0_B, mu).min(-1)
    return np.minimum(r, p)
