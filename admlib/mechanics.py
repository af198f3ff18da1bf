"""The contact mechanics of t = t0 + A·W·φ, written once (docs/theory.md §5, §5.1, §8).

Every motion test of one or two contacts is a product of the scalars w·A·w′ of the
contact wrenches (body frame, at the body origin): G_ij = w_n,i·A·w_n,j,
H_ij = w_n,i·A·w_t,j, Tn_ij = w_t,i·A·w_n,j, Tt_ij = w_t,i·A·w_t,j, with the nominal
normal and sliding speeds n0 = w_n·t0 and d0 = w_t·t0.  This module holds those
products and the held-contact solves built on them: one held contact (φ = −n0/(w_n·A·w),
w = w_n + μ's·w_t), two (the 2×2 system M·φ = −n0 by Cramer's rule), the speeds they
leave, and the same conditions multiplied by their denominators (the certificate's
sign-deciding functions).  :mod:`admlib.motion` (NumPy, vectorised), the compiled
loops at the end of this module, :func:`admlib.motion.resolve_coulomb`,
:func:`admlib.selection.certify.indicators` and the simulator
(:func:`held_solution`) all call these functions.

The scalar functions are plain arithmetic that runs on NumPy arrays as written (the
caller silences division warnings) and, compiled by numba (:func:`jit`; ``select``
becomes a scalar conditional there), inside the compiled loops: one copy, the same
IEEE operations in the same order.  ``ADMLIB_NUMBA=0`` leaves them uncompiled and
:mod:`admlib.motion` runs its NumPy path; ``tests/test_mechanics.py`` checks that the two
agree to the last bit.

>>> import numpy as np
>>> A = np.eye(3)[None]
>>> wn = np.array([[[0.0, 1.0, 0.0]]]); wt = np.array([[[-1.0, 0.0, 0.0]]])  # a floor
>>> P = contact_products(A, wn, wt)
>>> float(P.G[0][0][0, 0]), float(P.H[0][0][0, 0])
(1.0, 0.0)
>>> ph, phz, slide = held_one(1.0, 0.0, 0.0, 1.0, -1.0, 0.0, 0.3, 1.0)   # t0 = (0, −1, 0)
>>> float(ph), float(slide)
(1.0, -0.3)
"""
from __future__ import annotations

import os
from dataclasses import dataclass

import numpy as np

from .tolerances import TIE

__all__ = ["COMPILED", "jit", "select", "dot3", "Products", "wrench_images", "contact_products",
           "friction_sign", "denominator", "held_one", "held_ok", "normal_speed",
           "slide_one", "held_matrix", "cramer", "held_two", "slide_two", "contact_speeds",
           "twist_one", "twist_forces", "own_rows", "held_solution", "single_loops", "double_loops",
           "margin_loops"]

try:                                                  # pragma: no cover - import guard
    if os.environ.get("ADMLIB_NUMBA", "1") == "0":
        raise ImportError("disabled by ADMLIB_NUMBA=0")
    from numba import njit as _njit
    from numba.extending import overload as _overload
    from numba.extending import register_jitable as _register_jitable
    COMPILED = True
except ImportError:                                   # pragma: no cover
    COMPILED = False


def jit(f):
    """``f`` compiled by numba (no fastmath: IEEE operations as written), or ``f`` itself
    when numba is absent or ``ADMLIB_NUMBA=0``."""
    return _njit(cache=True, error_model="numpy")(f) if COMPILED else f


def _formula(f):
    """Mark a formula as callable from compiled code too (numba's register_jitable)."""
    return _register_jitable(f) if COMPILED else f


def select(c, a, b):
    """``a`` where ``c`` else ``b``: :func:`numpy.where` on arrays, a conditional in
    compiled code.

    >>> select(np.array([True, False]), 1.0, 2.0).tolist()
    [1.0, 2.0]
    """
    return np.where(c, a, b)


if COMPILED:                                          # pragma: no cover - compiled path
    @_overload(select)
    def _select_scalar(c, a, b):
        def impl(c, a, b):
            return a if c else b
        return impl


@_formula
def dot3(a0, a1, a2, b0, b1, b2):
    """a·b of two 3-vectors given by components: a0·b0 + a1·b1 + a2·b2."""
    return a0 * b0 + a1 * b1 + a2 * b2


# ----------------------------------------------------------------------------
# The products w·A·w′ (vectorised)
# ----------------------------------------------------------------------------
@dataclass(frozen=True)
class Products:
    """A·w_n,i and A·w_t,i (``An[i]``, ``At[i]``: (C, K, 3)) and the scalars
    ``G[i][j]``, ``H[i][j]``, ``Tn[i][j]``, ``Tt[i][j]`` (C, K) of n contacts."""

    An: list
    At: list
    G: list
    H: list
    Tn: list
    Tt: list


def wrench_images(A, wn, wt):
    """A·w_n,i and A·w_t,i of admittances ``A`` (C, 3, 3) and wrenches (K, n, 3): two
    lists of n arrays (C, K, 3)."""
    AT = np.swapaxes(A, 1, 2)
    n = wn.shape[1]
    return ([np.matmul(wn[None, :, i], AT) for i in range(n)],
            [np.matmul(wt[None, :, i], AT) for i in range(n)])


def contact_products(A, wn, wt) -> Products:
    """The contact products of admittances ``A`` (C, 3, 3) and the wrenches ``wn``,
    ``wt`` (K, n, 3) of n contacts per configuration (module docstring)."""
    n = wn.shape[1]
    An, At = wrench_images(A, wn, wt)                                # (C, K, 3)

    def d(w, V):
        return dot3(w[..., 0], w[..., 1], w[..., 2], V[..., 0], V[..., 1], V[..., 2])

    G = [[d(wn[:, i], An[j]) for j in range(n)] for i in range(n)]
    H = [[d(wn[:, i], At[j]) for j in range(n)] for i in range(n)]
    Tn = [[d(wt[:, i], An[j]) for j in range(n)] for i in range(n)]
    Tt = [[d(wt[:, i], At[j]) for j in range(n)] for i in range(n)]
    return Products(An, At, G, H, Tn, Tt)


# ----------------------------------------------------------------------------
# Held contacts (scalar or array)
# ----------------------------------------------------------------------------
@_formula
def friction_sign(d0, mu, tie):
    """The nominal friction sign −sign(w_t·t0) (+1 at 0) and whether it is a tie,
    |w_t·t0| ≤ ``tie`` with μ' > 0 (both signs are then tried; docs/theory.md §5)."""
    return select(d0 > 0, -1.0, 1.0), (np.abs(d0) <= tie) & (mu > 0)


@_formula
def denominator(G, H, ms):
    """w_n,i·A·(w_n,j + μ'_j s_j w_t,j) = G + ms·H, ms = μ'·s."""
    return G + ms * H


@_formula
def held_one(G, H, Tn, Tt, n0, d0, mu, s):
    """One held contact with friction sign ``s``: φ = −n0/(w_n·A·w) (−inf where the
    denominator is 0), φ made finite (0), and the sliding speed −s·(w_t·t) that
    friction assumes positive."""
    ms = mu * s
    den = denominator(G, H, ms)
    ph = select(den != 0, -n0 / den, -np.inf)
    phz = select(np.isfinite(ph), ph, 0.0)
    return ph, phz, slide_one(d0, 1.0, phz, Tn, Tt, ms, s)


@_formula
def held_ok(ph, slide, mu):
    """A held contact is consistent: φ > 0 and, with friction, it slides as assumed."""
    return (ph > 0) & (np.logical_not(mu > 0) | (slide > 0))


@_formula
def slide_one(d0, scale, x, Tn, Tt, ms, s):
    """−s·(d0·scale + x·(Tn + ms·Tt)): with scale = 1, x = φ the sliding speed of a held
    contact; with scale = its denominator, x = −n0, that speed times the denominator."""
    return -s * (d0 * scale + x * (Tn + ms * Tt))


@_formula
def normal_speed(n0o, scale, x, Goi, Hoi, ms):
    """n0_o·scale + x·(G_oi + ms·H_oi): with scale = 1, x = φ_i the normal speed of
    contact o while contact i alone is held; with the denominator and −n0_i, times it."""
    return n0o * scale + x * (Goi + ms * Hoi)


@_formula
def held_matrix(G00, G01, G10, G11, H00, H01, H10, H11, m1, m2):
    """M_ij = w_n,i·A·(w_n,j + m_j w_t,j) of two held contacts (m = μ'·s)."""
    return (denominator(G00, H00, m1), denominator(G01, H01, m2),
            denominator(G10, H10, m1), denominator(G11, H11, m2))


@_formula
def cramer(M11, M12, M21, M22, n01, n02):
    """det M and the numerators of M·φ = −(n0_1, n0_2): φ_i = num_i / det."""
    r1, r2 = -n01, -n02
    return M11 * M22 - M12 * M21, M22 * r1 - M12 * r2, M11 * r2 - M21 * r1


@_formula
def held_two(M11, M12, M21, M22, n01, n02):
    """Both contacts held: (φ1, φ2, good), φ = 0 where det M = 0 or φ is not finite."""
    det, u1, u2 = cramer(M11, M12, M21, M22, n01, n02)
    p1 = u1 / det
    p2 = u2 / det
    good = (det != 0) & np.isfinite(p1) & np.isfinite(p2)
    return select(good, p1, 0.0), select(good, p2, 0.0), good


@_formula
def slide_two(d0i, scale, x1, x2, Tni0, Tti0, Tni1, Tti1, m1, m2, s):
    """−s·(d0_i·scale + x1·(Tn_i0 + m1·Tt_i0) + x2·(Tn_i1 + m2·Tt_i1)): the sliding speed
    of contact i with both held (scale = 1, x = φ), or it times det M (scale = det,
    x = the numerators)."""
    return -s * (d0i * scale + x1 * (Tni0 + m1 * Tti0) + x2 * (Tni1 + m2 * Tti1))


@_formula
def contact_speeds(n0i, d0i, Gi0, Hi0, Gi1, Hi1, Tni0, Tti0, Tni1, Tti1, p1, s1, p2, s2):
    """Normal speed and slip (w_n,i·t, w_t,i·t) of contact i under normal forces φ and
    friction forces ψ (``p1, s1, p2, s2`` = φ1, ψ1, φ2, ψ2; docs/theory.md §5.1)."""
    vn = n0i + p1 * Gi0 + s1 * Hi0 + p2 * Gi1 + s2 * Hi1
    vt = d0i + p1 * Tni0 + s1 * Tti0 + p2 * Tni1 + s2 * Tti1
    return vn, vt


@_formula
def twist_one(t0, p, An, At, e):
    """t0 + φ·A·(w_n + e·w_t), e = μ'·s (componentwise)."""
    return t0 + p * (An + e * At)


@_formula
def twist_forces(t0, An0, At0, An1, At1, p1, s1, p2, s2):
    """t0 + A·(φ1 w_n,1 + ψ1 w_t,1 + φ2 w_n,2 + ψ2 w_t,2) (componentwise)."""
    return t0 + (p1 * An0 + s1 * At0 + p2 * An1 + s2 * At1)


# ----------------------------------------------------------------------------
# The simulator's held-contact solve
# ----------------------------------------------------------------------------
def own_rows(g, K):
    """The selector of each row's own admittance from products (C, K, ...) formed for a
    stack of C: row k takes candidate g[k]; ``g`` None: candidate 0 for every row."""
    if g is None:
        return lambda x: x[0]
    g, r = np.asarray(g, int), np.arange(K)
    return lambda x: x[g, r]


def held_solution(A, t0, mu, wn, wt, nc, sref, g=None):
    """Every contact held, continued through its sign changes, with the friction signs
    −``sref`` fixed (docs/theory.md §5): φ (K, 2), unbounded values as ±1e150, and the
    sliding speeds sref·(w_t·t) (K, 2), and the twist t (K, 3): continuous event functions of the simulator for
    a contact unloading (φ = 0) and sticking (slide = 0).  ``A`` (3, 3), ``t0`` (3,) or
    (K, 3),
    ``mu`` scalar, ``wn``, ``wt`` (K, 2, 3), ``nc`` (K,) 1 or 2, ``sref`` (K, 2).
    ``A`` may also be a stack (G, 3, 3) with ``g`` (K,) the admittance of each row
    (several admittances in one batch: the products are formed for every one of them
    and each row takes its own, so a row's numbers do not depend on the stack).

    >>> wn = np.array([[[0.0, 1.0, 0.0], [0.0, 0.0, 0.0]]])
    >>> wt = np.array([[[-1.0, 0.0, 0.0], [0.0, 0.0, 0.0]]])
    >>> phi, slide, t = held_solution(np.eye(3), np.array([0.3, -1.0, 0.0]), 0.2, wn, wt,
    ...                            np.array([1]), np.array([[-1.0, 0.0]]))   # t_x: 0.3 → 0.1
    >>> phi.tolist(), slide.round(12).tolist()
    ([[1.0, 0.0]], [[0.1, 0.0]])
    """
    A = np.asarray(A, float)
    P = contact_products(A[None] if A.ndim == 2 else A, wn, wt)
    K = len(wn)
    own = own_rows(g, K)
    G, H = [[own(x) for x in row] for row in P.G], [[own(x) for x in row] for row in P.H]
    An, At = [own(x) for x in P.An], [own(x) for x in P.At]
    t0 = np.broadcast_to(np.asarray(t0, float), (K, 3))
    n0 = np.einsum("kia,ka->ki", wn, t0)
    m1, m2 = -mu * sref[:, 0], -mu * sref[:, 1]
    M11, M12, M21, M22 = held_matrix(G[0][0], G[0][1], G[1][0], G[1][1],
                                     H[0][0], H[0][1], H[1][0], H[1][1], m1, m2)
    one = nc == 1
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        p1 = np.where(one, -n0[:, 0] / M11, 0.0)
        det, u1, u2 = cramer(M11, M12, M21, M22, n0[:, 0], n0[:, 1])
        q1, q2 = u1 / det, u2 / det
    phi = np.stack([np.where(one, p1, q1), np.where(one, 0.0, q2)], -1)
    phi = np.nan_to_num(phi, nan=-1e300, posinf=1e300, neginf=-1e300)
    phi = np.clip(phi, -1e150, 1e150)
    t = twist_one(t0, phi[:, 0, None], An[0], At[0], m1[:, None])
    t = t + phi[:, 1, None] * (An[1] + m2[:, None] * At[1])
    return phi, sref * np.einsum("kja,ka->kj", wt, t), t


# ----------------------------------------------------------------------------
# The compiled loops (docs/theory.md §5)
# ----------------------------------------------------------------------------
# A population of a few dozen candidates makes each NumPy operation of
# :mod:`admlib.motion` small, and there are hundreds of them per call: the optimiser's time
# went into NumPy's per-call overhead (``benchmarks/bench_core.py``).  These loops run per
# (candidate, friction corner, configuration) and call the formulas above, compiled
# (``cache=True``: they live in this file so that numba's cache, keyed by the file, is
# renewed when a formula changes; the tie tolerance is an argument for the same reason).
# The friction-independent products A·w come from :func:`wrench_images`, as in NumPy.
MODE_FREE, MODE_ONE, MODE_TWO, MODE_BOTH, MODE_FAIL = 0, 1, 2, 3, -1


@jit
def _d(w, V):
    return dot3(w[0], w[1], w[2], V[0], V[1], V[2])


@jit
def _single_kernel(An, At, wn, wt, n0, d0, mu, t0, tie, t, valid, mode, phi):
    C, K = An.shape[0], An.shape[1]
    for c in range(C):
        for k in range(K):
            G, H = _d(wn[k], An[c, k]), _d(wn[k], At[c, k])
            Tn, Tt = _d(wt[k], An[c, k]), _d(wt[k], At[c, k])
            for f in range(mu.shape[0]):
                m = mu[f, k]
                s_nom, tie_k = friction_sign(d0[k], m, tie)
                count = 0
                ph_out = 0.0
                sg = 0.0
                for j in range(2 if tie_k else 1):
                    s = (1.0 if tie_k else s_nom) if j == 0 else -1.0
                    ph, phz, slide = held_one(G, H, Tn, Tt, n0[k], d0[k], m, s)
                    ok = held_ok(ph, slide, m)
                    if ok:
                        count += 1
                    if j == 0 or ok:
                        ph_out, sg = phz, s
                free = n0[k] >= 0
                v = free or count == 1
                if free:
                    ph_out = 0.0
                for a in range(3):
                    t[c, f, k, a] = twist_one(t0[a], ph_out, An[c, k, a], At[c, k, a], m * sg)
                valid[c, f, k] = v
                mode[c, f, k] = MODE_FREE if free else (MODE_ONE if v else MODE_FAIL)
                phi[c, f, k, 0] = ph_out
                phi[c, f, k, 1] = 0.0


@jit
def _products(An, At, wn, wt, c, k, P):
    """P[0..3][i, j] = G, H, Tn, Tt of configuration k under candidate c."""
    for i in range(2):
        for j in range(2):
            P[0, i, j] = _d(wn[k, i], An[j, c, k])
            P[1, i, j] = _d(wn[k, i], At[j, c, k])
            P[2, i, j] = _d(wt[k, i], An[j, c, k])
            P[3, i, j] = _d(wt[k, i], At[j, c, k])


@jit
def _held_options(P, n0, d0, m, tie, hph, hok, hsep, hs, nopt):
    """Each contact i held alone with sign option j (n0, d0, m: the configuration's two
    contacts): φ, consistent, the other's normal speed, the sign; ``nopt[i]`` options."""
    for i in range(2):
        o = 1 - i
        s_nom, tie_i = friction_sign(d0[i], m[i], tie)
        nopt[i] = 2 if tie_i else 1
        for j in range(nopt[i]):
            s = (1.0 if tie_i else s_nom) if j == 0 else -1.0
            ph, phz, slide = held_one(P[0, i, i], P[1, i, i], P[2, i, i], P[3, i, i],
                                       n0[i], d0[i], m[i], s)
            hok[i, j] = held_ok(ph, slide, m[i])
            hsep[i, j] = normal_speed(n0[o], 1.0, phz, P[0, o, i], P[1, o, i], m[i] * s)
            hph[i, j] = phz
            hs[i, j] = s


@jit
def _both_held(P, n0, d0, m, a, b):
    """Both contacts held with friction signs a, b: (φ1, φ2, consistent)."""
    m1, m2 = m[0] * a, m[1] * b
    M11, M12, M21, M22 = held_matrix(P[0, 0, 0], P[0, 0, 1], P[0, 1, 0], P[0, 1, 1],
                                      P[1, 0, 0], P[1, 0, 1], P[1, 1, 0], P[1, 1, 1], m1, m2)
    q1, q2, good = held_two(M11, M12, M21, M22, n0[0], n0[1])
    sl1 = slide_two(d0[0], 1.0, q1, q2, P[2, 0, 0], P[3, 0, 0], P[2, 0, 1], P[3, 0, 1],
                     m1, m2, a)
    sl2 = slide_two(d0[1], 1.0, q1, q2, P[2, 1, 0], P[3, 1, 0], P[2, 1, 1], P[3, 1, 1],
                     m1, m2, b)
    ok = good and q1 > 0 and q2 > 0 and held_ok(1.0, sl1, m[0]) and held_ok(1.0, sl2, m[1])
    return q1, q2, ok


@jit
def _pick_double(P, n0, d0, m, two, hph, hok, hsep, hs, nopt):
    """The candidates in the NumPy path's order, the first consistent one kept:
    (count, mode, φ1, φ2, s1, s2), the fallback guess where none is consistent."""
    count = 0
    pm, p1, p2, ps1, ps2 = MODE_FAIL, 0.0, 0.0, 1.0, 1.0
    if n0[0] >= 0 and (n0[1] >= 0 or not two):
        count += 1
        pm = MODE_FREE
    for j in range(nopt[0]):
        if hok[0, j] and (hsep[0, j] > 0 if two else n0[0] < 0):
            count += 1
            if count == 1:
                pm, p1, p2, ps1, ps2 = MODE_ONE, hph[0, j], 0.0, hs[0, j], 1.0
    if two:
        for j in range(nopt[1]):
            if hok[1, j] and hsep[1, j] > 0:
                count += 1
                if count == 1:
                    pm, p1, p2, ps1, ps2 = MODE_TWO, 0.0, hph[1, j], 1.0, hs[1, j]
        for ja in range(nopt[0]):
            for jb in range(nopt[1]):
                q1, q2, ok = _both_held(P, n0, d0, m, hs[0, ja], hs[1, jb])
                if ok:
                    count += 1
                    if count == 1:
                        pm, p1, p2, ps1, ps2 = MODE_BOTH, q1, q2, hs[0, ja], hs[1, jb]
    if count == 0:
        pm, p1, p2, ps1, ps2 = (MODE_FAIL, hph[0, 0] if n0[0] < 0 else 0.0, 0.0,
                                hs[0, 0], hs[1, 0])
    return count, pm, p1, p2, ps1, ps2


@jit
def _double_kernel(An, At, wn, wt, n0, d0, mu, nc, t0, tie, t, valid, mode, phi):
    C, K = An.shape[1], An.shape[2]
    P = np.empty((4, 2, 2))
    hph = np.empty((2, 2))
    hok = np.zeros((2, 2), np.bool_)
    hsep = np.empty((2, 2))
    hs = np.empty((2, 2))
    nopt = np.empty(2, np.int64)
    for c in range(C):
        for k in range(K):
            _products(An, At, wn, wt, c, k, P)
            for f in range(mu.shape[0]):
                m = mu[f, k]
                _held_options(P, n0[k], d0[k], m, tie, hph, hok, hsep, hs, nopt)
                count, pm, p1, p2, ps1, ps2 = _pick_double(P, n0[k], d0[k], m, nc[k] != 1,
                                                           hph, hok, hsep, hs, nopt)
                v = count == 1
                mode[c, f, k] = pm if v else MODE_FAIL
                valid[c, f, k] = v
                e1, e2 = m[0] * ps1, m[1] * ps2
                for x in range(3):
                    w2 = An[1, c, k, x] + e2 * At[1, c, k, x]
                    t[c, f, k, x] = (twist_one(t0[x], p1, An[0, c, k, x], At[0, c, k, x], e1)
                                     + p2 * w2)
                phi[c, f, k, 0] = p1
                phi[c, f, k, 1] = p2


def _run(kernel, C, K, mu, *args):
    """Allocate the outputs (t, valid, mode, phi) for C × n × K and run ``kernel`` on
    contiguous copies of ``args`` (and the tie tolerance)."""
    n = mu.shape[0]
    out = (np.empty((C, n, K, 3)), np.empty((C, n, K), np.bool_),
           np.empty((C, n, K), np.int64), np.empty((C, n, K, 2)))
    kernel(*(np.ascontiguousarray(x) for x in args), TIE, *out)
    return out


def single_loops(An, At, wn, wt, n0, d0, mu, t0):
    """One-contact motions: ``An``, ``At`` (C, K, 3) = A·w_n, A·w_t; ``mu`` (n, K).
    Returns (t (C, n, K, 3), valid, mode, phi (C, n, K, 2))."""
    return _run(_single_kernel, An.shape[0], An.shape[1], mu, An, At, wn, wt, n0, d0, mu,
                np.asarray(t0, float))


def double_loops(An, At, wn, wt, n0, d0, mu, nc, t0):
    """One- or two-contact motions: ``An``, ``At`` (2, C, K, 3); ``mu`` (n, K, 2)."""
    return _run(_double_kernel, An.shape[1], An.shape[2], mu, An, At, wn, wt, n0, d0, mu,
                np.asarray(nc, np.int64), np.asarray(t0, float))


@jit
def _margin_kernel(E, home, t, out):
    C, F, K = t.shape[0], t.shape[1], t.shape[2]
    V = E.shape[1]
    for c in range(C):
        for f in range(F):
            for k in range(K):
                best = np.inf
                for v in range(V):
                    if home[k, v]:
                        continue
                    r = -(E[k, v, 0] * t[c, f, k, 0] + E[k, v, 1] * t[c, f, k, 1]
                          + E[k, v, 2] * t[c, f, k, 2])
                    if np.isnan(r):
                        best = np.nan
                        break
                    if r < best:
                        best = r
                out[c, f, k] = best


def margin_loops(E, home, t):
    """min over rows v of −E[k, v]·t[c, f, k] (rows with ``home`` skipped, +inf when all
    are), for E (K, V, 3), home (K, V), t (C, F, K, 3) → (C, F, K)."""
    out = np.empty(t.shape[:3])
    _margin_kernel(np.ascontiguousarray(E), np.ascontiguousarray(home),
                   np.ascontiguousarray(t), out)
    return out
