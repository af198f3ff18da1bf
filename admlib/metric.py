"""The ideal motion and the velocity metric Vm (docs/theory.md §7; thesis §2.4, eq. 2.2).

Vm(t, t_i) is the mean, over the peg's area, of the speed of the difference motion
t − t_i.  It is computed exactly: |Δω|·r̄(c), with r̄ the mean distance from the instant
centre c of the difference, by a fan decomposition of the polygon that holds for any
point c inside or outside (replacing the thesis's per-triangle expressions, Criales &
Schimmels 2010).  Near-translations use a second-order expansion instead of a far
instant centre, so Vm is continuous and accurate as Δω → 0.

>>> import numpy as np
>>> square = np.array([[0.5, 0.5], [-0.5, 0.5], [-0.5, -0.5], [0.5, -0.5]])
>>> round(float(mean_distance(square, [0.0, 0.0])), 10)     # (√2 + asinh 1)/6
0.3825978582
>>> float(velocity_metric([1.0, 0.0, 0.0], [0.0, 0.0, 0.0], square))
1.0
"""
from __future__ import annotations

import numpy as np

from .geometry import Task, polygon_area, polygon_centroid, rot2

__all__ = ["mean_distance", "velocity_metric", "ideal_twist", "rms_misalignment",
           "second_moments"]

_EXPAND = 1e-3      # |Δω|·R / |Δv_G| below which the expansion is used


def _ccw(poly) -> np.ndarray:
    p = np.asarray(poly, float)
    return p if polygon_area(p) > 0 else p[::-1]


def second_moments(poly) -> np.ndarray:
    """Area-normalised second-moment tensor about the centroid, [[⟨x²⟩, ⟨xy⟩], [⟨xy⟩, ⟨y²⟩]].

    >>> np.round(second_moments([[0.5, 0], [-0.5, 0], [-0.5, -2], [0.5, -2]]), 12).tolist()
    [[0.083333333333, 0.0], [0.0, 0.333333333333]]
    """
    p = _ccw(poly) - polygon_centroid(poly)
    x, y = p[:, 0], p[:, 1]
    xn, yn = np.roll(x, -1), np.roll(y, -1)
    cr = x * yn - xn * y
    a = 0.5 * cr.sum()
    sxx = (cr * (x * x + x * xn + xn * xn)).sum() / 12.0
    syy = (cr * (y * y + y * yn + yn * yn)).sum() / 12.0
    sxy = (cr * (x * yn + 2 * x * y + 2 * xn * yn + xn * y)).sum() / 24.0
    return np.array([[sxx, sxy], [sxy, syy]]) / a


def mean_distance(poly, c) -> np.ndarray:
    """r̄(c): the mean distance from point(s) c to the polygon's area (docs/theory.md §7).

    Exact by fan decomposition: for each edge P1→P2 of the counter-clockwise polygon,
    with h the signed distance of c from the edge line (positive on the left),
    s_k = (P_k − c)·u and d_k = |P_k − c|,

        ∫|p − c| dA = Σ [h·(d2·s2 − d1·s1) + h³·(asinh(s2/|h|) − asinh(s1/|h|))] / 6,

    where asinh(s2/|h|) − asinh(s1/|h|) = ln((d2 + s2)/(d1 + s1)) is the stable form.
    ``c`` has shape (..., 2); the result has shape (...).

    >>> tri = [[0, 0], [1, 0], [0, 1]]
    >>> round(float(mean_distance(tri, [10.0, 10.0])), 6) > 13.6
    True
    """
    P = _ccw(poly)
    c = np.asarray(c, float)
    area = polygon_area(P)
    e = np.roll(P, -1, 0) - P
    ln = np.hypot(e[:, 0], e[:, 1])
    ux, uy = e[:, 0] / ln, e[:, 1] / ln                    # (n,)
    # components as contiguous (..., n) arrays: P_k − c for k and for k + 1 (a roll)
    x1 = P[:, 0] - c[..., 0, None]
    y1 = P[:, 1] - c[..., 1, None]
    x2 = np.roll(x1, -1, -1)
    y2 = np.roll(y1, -1, -1)
    h = uy * x1 - ux * y1                                  # c left of edge → h > 0
    s1 = x1 * ux + y1 * uy
    s2 = x2 * ux + y2 * uy
    d1 = np.hypot(x1, y1)
    d2 = np.roll(d1, -1, -1)
    ah = np.abs(h)
    safe = np.where(ah > 0, ah, 1.0)
    logt = np.arcsinh(s2 / safe) - np.arcsinh(s1 / safe)
    term = h * (d2 * s2 - d1 * s1) + np.where(ah > 0, h * h * h * logt, 0.0)   # h*h*h: ** 3 is slow
    return np.sum(term, -1) / (6.0 * area)


def velocity_metric(t, ti, poly, *, moments=None) -> np.ndarray:
    """Vm(t, t_i): mean speed of the difference motion over the body (thesis eq. 2.2).

    ``t``, ``ti``: body twists (..., 3) referred to the body origin; ``poly``: the body
    polygon in the same frame.  Vm is symmetric, zero only for equal twists, and does
    not depend on the reference point the twists are written at.

    >>> sq = [[0.5, 0.5], [-0.5, 0.5], [-0.5, -0.5], [0.5, -0.5]]
    >>> round(float(velocity_metric([0, 0, 1.0], [0, 0, 0], sq)), 10)   # spin about the centre
    0.3825978582
    """
    P = _ccw(poly)
    g = polygon_centroid(P)
    S = second_moments(P) if moments is None else moments
    d = np.asarray(t, float) - np.asarray(ti, float)
    dw = d[..., 2]
    # velocity of the difference at the centroid
    vg = d[..., :2] + dw[..., None] * np.array([-g[1], g[0]])
    V = np.hypot(vg[..., 0], vg[..., 1])
    R = np.max(np.hypot(*(P - g).T))
    small = np.abs(dw) * R <= _EXPAND * V
    # expansion: V + Δω²·(ρ² − ⟨(e·J r)²⟩)/(2V), e = vg/V, J r = (−ry, rx)
    Vs = np.where(V > 0, V, 1.0)
    ex, ey = vg[..., 0] / Vs, vg[..., 1] / Vs
    # e·J r = −ex·ry + ey·rx  →  ⟨(·)²⟩ = ey²⟨x²⟩ − 2 ex ey ⟨xy⟩ + ex²⟨y²⟩
    perp = ey * ey * S[0, 0] - 2 * ex * ey * S[0, 1] + ex * ex * S[1, 1]
    rho2 = S[0, 0] + S[1, 1]
    vm_small = V + dw * dw * (rho2 - perp) / (2 * Vs)
    # instant centre of the difference (body frame)
    dws = np.where(small, 1.0, dw)
    c = g + np.stack([-vg[..., 1], vg[..., 0]], -1) / dws[..., None]
    vm_fan = np.abs(dw) * mean_distance(P, c)
    return np.where(small, vm_small, vm_fan)


def ideal_twist(task_or_peg, q) -> np.ndarray:
    """The ideal twist t_i(q) in the body frame, at the body origin (docs/theory.md §7;
    thesis §2.4.1).

    The centroid moves straight to its assembled place G* at the nominal speed while the
    peg turns home: v_G = (G* − G)/τ, ω = −θ/τ, τ = |G* − G|.

    >>> from admlib.geometry import rect_task
    >>> ideal_twist(rect_task(6), [0.0, 2.0, 0.0]).round(12).tolist()
    [0.0, -1.0, -0.0]
    """
    peg = task_or_peg.peg if isinstance(task_or_peg, Task) else np.asarray(task_or_peg, float)
    g = polygon_centroid(peg)
    q = np.asarray(q, float)
    R = rot2(q[..., 2])
    G = np.einsum("...ij,j->...i", R, g) + q[..., :2]
    dG = g - G
    tau = np.hypot(dG[..., 0], dG[..., 1])
    if np.any(tau < 1e-12):
        bad = np.asarray(q).reshape(-1, 3)[int(np.argmin(tau.reshape(-1)))].tolist()
        raise ValueError(f"ideal twist is undefined at the assembled centroid, q = {bad!r}")
    vw = dG / tau[..., None]
    w = -q[..., 2] / tau
    vb = np.einsum("...ji,...j->...i", R, vw)              # Rᵀ v
    vo = vb - w[..., None] * np.array([-g[1], g[0]])
    return np.concatenate([vo, w[..., None]], -1)


def rms_misalignment(task: Task, q) -> np.ndarray:
    """√e, the RMS particle misalignment (docs/theory.md §6):
    e = |G − G*|² + 2(1 − cos θ)·ρ².

    >>> from admlib.geometry import rect_task
    >>> float(rms_misalignment(rect_task(6), [0.3, 0.4, 0.0]))
    0.4999999999999999
    """
    g = polygon_centroid(task.peg)
    S = second_moments(task.peg)
    q = np.asarray(q, float)
    R = rot2(q[..., 2])
    G = np.einsum("...ij,j->...i", R, g) + q[..., :2]
    e = np.sum((G - g) ** 2, -1) + 2 * (1 - np.cos(q[..., 2])) * (S[0, 0] + S[1, 1])
    return np.sqrt(e)
