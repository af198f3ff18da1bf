"""Compiled kernels of the contact-maintaining motion (docs/theory.md §5).

:mod:`admlib.motion` states the mechanics in NumPy, vectorised over candidates,
configurations and friction corners.  A population of a few dozen candidates makes
each of its array operations small, and there are hundreds of them per call: the
optimiser's time went into NumPy's per-call overhead (``benchmarks/bench_core.py``).
These kernels run the same arithmetic per (candidate, friction corner, configuration)
in a compiled loop (numba, no ``fastmath``, so every product and sum is the IEEE
operation of the NumPy expression, in the same order).  The friction-independent
products A·w are still computed by NumPy and passed in, so both paths share them.

``tests/test_motion.py`` checks that both paths agree on random and degenerate inputs
(the same modes and validity, twists equal to the last bit).  Set the environment
variable ``ADMLIB_NUMBA=0`` to run the NumPy path.
"""
from __future__ import annotations

import os

import numpy as np

from .tolerances import TIE

__all__ = ["AVAILABLE", "single", "double"]

MODE_FREE, MODE_ONE, MODE_TWO, MODE_BOTH, MODE_FAIL = 0, 1, 2, 3, -1

try:                                                  # pragma: no cover - import guard
    if os.environ.get("ADMLIB_NUMBA", "1") == "0":
        raise ImportError("disabled by ADMLIB_NUMBA=0")
    from numba import njit
    AVAILABLE = True
except ImportError:                                   # pragma: no cover
    AVAILABLE = False

    def njit(*a, **k):
        return (lambda f: f) if not a or not callable(a[0]) else a[0]


@njit(cache=True, error_model="numpy")
def _d3(a0, a1, a2, b0, b1, b2):
    return a0 * b0 + a1 * b1 + a2 * b2


@njit(cache=True, error_model="numpy")
def _single_kernel(An, At, wn, wt, n0, d0, mu, t0, t, valid, mode, phi):
    C, K = An.shape[0], An.shape[1]
    n = mu.shape[0]
    for c in range(C):
        for k in range(K):
            G = _d3(wn[k, 0], wn[k, 1], wn[k, 2], An[c, k, 0], An[c, k, 1], An[c, k, 2])
            H = _d3(wn[k, 0], wn[k, 1], wn[k, 2], At[c, k, 0], At[c, k, 1], At[c, k, 2])
            Tn = _d3(wt[k, 0], wt[k, 1], wt[k, 2], An[c, k, 0], An[c, k, 1], An[c, k, 2])
            Tt = _d3(wt[k, 0], wt[k, 1], wt[k, 2], At[c, k, 0], At[c, k, 1], At[c, k, 2])
            for f in range(n):
                m = mu[f, k]
                fric = m > 0
                tie = (abs(d0[k]) <= TIE) and fric
                s_nom = -1.0 if d0[k] > 0 else 1.0
                nopt = 2 if tie else 1
                count = 0
                ph_out = 0.0
                sg = 0.0
                for j in range(nopt):
                    if j == 0:
                        s = 1.0 if tie else s_nom
                    else:
                        s = -1.0
                    ms = m * s
                    den = G + ms * H
                    if den != 0:
                        ph = -n0[k] / den
                    else:
                        ph = -np.inf
                    phz = ph if np.isfinite(ph) else 0.0
                    slide = -s * (d0[k] + phz * (Tn + ms * Tt))
                    ok = (ph > 0) and ((not fric) or (slide > 0))
                    if ok:
                        count += 1
                    if j == 0:
                        ph_out, sg = phz, s
                    elif ok:
                        ph_out, sg = phz, s
                free = n0[k] >= 0
                v = free or count == 1
                if free:
                    ph_out = 0.0
                ms = m * sg
                for a in range(3):
                    t[c, f, k, a] = t0[a] + ph_out * (An[c, k, a] + ms * At[c, k, a])
                valid[c, f, k] = v
                mode[c, f, k] = MODE_FREE if free else (MODE_ONE if v else MODE_FAIL)
                phi[c, f, k, 0] = ph_out
                phi[c, f, k, 1] = 0.0


@njit(cache=True, error_model="numpy")
def _double_kernel(An, At, wn, wt, n0, d0, mu, nc, t0, t, valid, mode, phi):
    C, K = An.shape[1], An.shape[2]
    n = mu.shape[0]
    G = np.empty((2, 2))
    H = np.empty((2, 2))
    Tn = np.empty((2, 2))
    Tt = np.empty((2, 2))
    # per contact i and sign option j: φ, ok, separation speed of the other, sign
    hph = np.empty((2, 2))
    hok = np.zeros((2, 2), np.bool_)
    hsep = np.empty((2, 2))
    hs = np.empty((2, 2))
    nopt = np.empty(2, np.int64)
    for c in range(C):
        for k in range(K):
            for i in range(2):
                for jj in range(2):
                    G[i, jj] = _d3(wn[k, i, 0], wn[k, i, 1], wn[k, i, 2],
                                   An[jj, c, k, 0], An[jj, c, k, 1], An[jj, c, k, 2])
                    H[i, jj] = _d3(wn[k, i, 0], wn[k, i, 1], wn[k, i, 2],
                                   At[jj, c, k, 0], At[jj, c, k, 1], At[jj, c, k, 2])
                    Tn[i, jj] = _d3(wt[k, i, 0], wt[k, i, 1], wt[k, i, 2],
                                    An[jj, c, k, 0], An[jj, c, k, 1], An[jj, c, k, 2])
                    Tt[i, jj] = _d3(wt[k, i, 0], wt[k, i, 1], wt[k, i, 2],
                                    At[jj, c, k, 0], At[jj, c, k, 1], At[jj, c, k, 2])
            two = nc[k] != 1
            for f in range(n):
                for i in range(2):
                    o = 1 - i
                    m = mu[f, k, i]
                    fric = m > 0
                    tie = (abs(d0[k, i]) <= TIE) and fric
                    s_nom = -1.0 if d0[k, i] > 0 else 1.0
                    nopt[i] = 2 if tie else 1
                    for j in range(nopt[i]):
                        s = (1.0 if tie else s_nom) if j == 0 else -1.0
                        ms = m * s
                        den = G[i, i] + ms * H[i, i]
                        ph = -n0[k, i] / den if den != 0 else -np.inf
                        phz = ph if np.isfinite(ph) else 0.0
                        slide = -s * (d0[k, i] + phz * (Tn[i, i] + ms * Tt[i, i]))
                        hok[i, j] = (ph > 0) and ((not fric) or (slide > 0))
                        hsep[i, j] = n0[k, o] + phz * (G[o, i] + ms * H[o, i])
                        hph[i, j] = phz
                        hs[i, j] = s
                m1f = mu[f, k, 0]
                m2f = mu[f, k, 1]
                fric0 = m1f > 0
                fric1 = m2f > 0
                # candidates in the NumPy path's order; the first consistent one is picked
                count = 0
                pm, p1, p2, ps1, ps2 = MODE_FAIL, 0.0, 0.0, 1.0, 1.0
                # fallback guess
                g1 = hph[0, 0] if n0[k, 0] < 0 else 0.0
                gs1, gs2 = hs[0, 0], hs[1, 0]
                if not two:
                    if n0[k, 0] >= 0:
                        count += 1
                        if count == 1:
                            pm, p1, p2, ps1, ps2 = MODE_FREE, 0.0, 0.0, 1.0, 1.0
                    else:
                        for j in range(nopt[0]):
                            if hok[0, j]:
                                count += 1
                                if count == 1:
                                    pm, p1, p2, ps1, ps2 = MODE_ONE, hph[0, j], 0.0, hs[0, j], 1.0
                else:
                    if n0[k, 0] >= 0 and n0[k, 1] >= 0:
                        count += 1
                        if count == 1:
                            pm, p1, p2, ps1, ps2 = MODE_FREE, 0.0, 0.0, 1.0, 1.0
                    for j in range(nopt[0]):
                        if hok[0, j] and hsep[0, j] > 0:
                            count += 1
                            if count == 1:
                                pm, p1, p2, ps1, ps2 = MODE_ONE, hph[0, j], 0.0, hs[0, j], 1.0
                    for j in range(nopt[1]):
                        if hok[1, j] and hsep[1, j] > 0:
                            count += 1
                            if count == 1:
                                pm, p1, p2, ps1, ps2 = MODE_TWO, 0.0, hph[1, j], 1.0, hs[1, j]
                    rhs1 = -n0[k, 0]
                    rhs2 = -n0[k, 1]
                    for ja in range(nopt[0]):
                        a = hs[0, ja]
                        for jb in range(nopt[1]):
                            b = hs[1, jb]
                            m1 = m1f * a
                            m2 = m2f * b
                            M11 = G[0, 0] + m1 * H[0, 0]
                            M12 = G[0, 1] + m2 * H[0, 1]
                            M21 = G[1, 0] + m1 * H[1, 0]
                            M22 = G[1, 1] + m2 * H[1, 1]
                            det = M11 * M22 - M12 * M21
                            if det != 0:
                                q1 = (M22 * rhs1 - M12 * rhs2) / det
                                q2 = (M11 * rhs2 - M21 * rhs1) / det
                            else:
                                q1 = np.nan
                                q2 = np.nan
                            good = (det != 0) and np.isfinite(q1) and np.isfinite(q2)
                            if not good:
                                q1 = 0.0
                                q2 = 0.0
                            sl1 = -a * (d0[k, 0] + q1 * (Tn[0, 0] + m1 * Tt[0, 0])
                                        + q2 * (Tn[0, 1] + m2 * Tt[0, 1]))
                            sl2 = -b * (d0[k, 1] + q1 * (Tn[1, 0] + m1 * Tt[1, 0])
                                        + q2 * (Tn[1, 1] + m2 * Tt[1, 1]))
                            ok = (good and q1 > 0 and q2 > 0 and ((not fric0) or sl1 > 0)
                                  and ((not fric1) or sl2 > 0))
                            if ok:
                                count += 1
                                if count == 1:
                                    pm, p1, p2, ps1, ps2 = MODE_BOTH, q1, q2, a, b
                if count == 0:
                    pm, p1, p2, ps1, ps2 = MODE_FAIL, g1, 0.0, gs1, gs2
                v = count == 1
                mode[c, f, k] = pm if v else MODE_FAIL
                valid[c, f, k] = v
                e1 = m1f * ps1
                e2 = m2f * ps2
                for x in range(3):
                    w1 = An[0, c, k, x] + e1 * At[0, c, k, x]
                    w2 = An[1, c, k, x] + e2 * At[1, c, k, x]
                    t[c, f, k, x] = t0[x] + p1 * w1 + p2 * w2
                phi[c, f, k, 0] = p1
                phi[c, f, k, 1] = p2


def _run(kernel, C, K, mu, *args):
    """Allocate the outputs (t, valid, mode, phi) for C × n × K and run ``kernel`` on
    contiguous copies of ``args``."""
    n = mu.shape[0]
    out = (np.empty((C, n, K, 3)), np.empty((C, n, K), np.bool_),
           np.empty((C, n, K), np.int64), np.empty((C, n, K, 2)))
    kernel(*(np.ascontiguousarray(x) for x in args), *out)
    return out


def single(An, At, wn, wt, n0, d0, mu, t0):
    """One-contact motions: ``An``, ``At`` (C, K, 3) = A·w_n, A·w_t; ``mu`` (n, K).
    Returns (t (C, n, K, 3), valid, mode, phi (C, n, K, 2))."""
    return _run(_single_kernel, An.shape[0], An.shape[1], mu, An, At, wn, wt, n0, d0, mu,
                np.asarray(t0, float))


def double(An, At, wn, wt, n0, d0, mu, nc, t0):
    """One- or two-contact motions: ``An``, ``At`` (2, C, K, 3); ``mu`` (n, K, 2)."""
    return _run(_double_kernel, An.shape[1], An.shape[2], mu, An, At, wn, wt, n0, d0, mu,
                np.asarray(nc, np.int64), np.asarray(t0, float))


@njit(cache=True, error_model="numpy")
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


def margin(E, home, t):
    """min over rows v of −E[k, v]·t[c, f, k] (rows with ``home`` skipped, +inf when all
    are), for E (K, V, 3), home (K, V), t (C, F, K, 3) → (C, F, K)."""
    out = np.empty(t.shape[:3])
    _margin_kernel(np.ascontiguousarray(E), np.ascontiguousarray(home),
                   np.ascontiguousarray(t), out)
    return out
