"""Independent reference integrators for the core tests.

Nothing here uses admlib's closed forms: areas, centroids, moments, mean distances and
the velocity metric are all computed by numerical quadrature of the defining integrals.

The rule: cut the polygon into triangles (a fan from V1 for convex polygons, or any
given triangulation), then cut every triangle at the point of it nearest the integrand's
kink (the instant centre), so the kink sits at a sub-triangle apex.  Each sub-triangle is
mapped from the unit square by the Duffy map collapsing the apex,

    p(u, v) = a + u·((b − a) + v·(c − b)),   dA = u·|(b − a) × (c − b)| du dv,

Each sub-triangle is first halved at the foot of the perpendicular from the apex, so the
far edge's point nearest the apex is the v = 0 end.  Both u and v use a geometrically
graded composite Gauss–Legendre rule toward 0, so a kink at or just beside the apex, or
near the far edge, is resolved.
"""
from __future__ import annotations

import time

import numpy as np
import pytest

_GL_N = 12
_X, _W = np.polynomial.legendre.leggauss(_GL_N)
_X01, _W01 = 0.5 * (_X + 1.0), 0.5 * _W
# graded breakpoints toward 0: 0, 2^-16, ..., 1/2, 1
_BREAKS = np.concatenate([[0.0], 2.0 ** -np.arange(16, -1, -1)])


def _graded_rule():
    us, ws = [], []
    for lo, hi in zip(_BREAKS[:-1], _BREAKS[1:]):
        us.append(lo + (hi - lo) * _X01)
        ws.append((hi - lo) * _W01)
    return np.concatenate(us), np.concatenate(ws)


_U, _WU = _graded_rule()     # used in both u and v


def _cross(a, b):
    return a[0] * b[1] - a[1] * b[0]


def duffy_points(a, b, c):
    """Quadrature points (N, 2) and weights (N,) on triangle (a, b, c), graded toward
    the apex a (in u) and toward the edge end b (in v)."""
    a, b, c = (np.asarray(x, float) for x in (a, b, c))
    jac = abs(_cross(b - a, c - b))
    u = _U[:, None]
    v = _U[None, :]
    e1, e2 = b - a, c - b
    px = a[0] + u * (e1[0] + v * e2[0])
    py = a[1] + u * (e1[1] + v * e2[1])
    w = (_WU[:, None] * _WU[None, :]) * u * jac
    return np.stack([px.ravel(), py.ravel()], -1), w.ravel()


def _nearest_on_triangle(t, c):
    """The point of the closed triangle t nearest to c."""
    a, b, d = t
    # inside (or on the boundary)?
    s = [_cross(b - a, c - a), _cross(d - b, c - b), _cross(a - d, c - d)]
    area2 = _cross(b - a, d - a)
    if area2 < 0:
        s = [-x for x in s]
    scale = max(np.abs(t).max(), np.abs(c).max(), 1.0)
    if min(s) >= -1e-14 * scale * scale:
        return np.array(c, float)
    best, bd = None, np.inf
    for p, q in ((a, b), (b, d), (d, a)):
        e = q - p
        lam = np.clip(np.dot(c - p, e) / np.dot(e, e), 0.0, 1.0)
        x = p + lam * e
        dd = np.hypot(*(x - c))
        if dd < bd:
            best, bd = x, dd
    return best


def fan_triangles(poly):
    """A convex polygon cut into a fan of triangles from its first vertex."""
    P = np.asarray(poly, float)
    return np.array([[P[0], P[k], P[k + 1]] for k in range(1, len(P) - 1)])


def integrate(poly, f, kink=None, triangles=None):
    """∫ f(p) dA over the polygon; f maps (N, 2) → (N,).

    ``kink``: a point where f is not smooth (or None); ``triangles``: a triangulation
    (default: a fan, valid for convex polygons)."""
    tris = fan_triangles(poly) if triangles is None else np.asarray(triangles, float)
    total = 0.0
    for t in tris:
        apex = t[0] if kink is None else _nearest_on_triangle(t, np.asarray(kink, float))
        scale = np.abs(t).max() + 1.0
        for k in range(3):
            b, c = t[k], t[(k + 1) % 3]
            if abs(_cross(b - apex, c - apex)) <= 1e-14 * scale * scale:
                continue
            # split at the foot of the perpendicular from the apex, so the point of
            # the far edge nearest the apex is a v = 0 end (where the v rule is graded)
            e = c - b
            lam = np.clip(np.dot(apex - b, e) / np.dot(e, e), 0.0, 1.0)
            foot = b + lam * e
            for end in (b, c):
                if np.hypot(*(end - foot)) <= 1e-14 * scale:
                    continue
                pts, w = duffy_points(apex, foot, end)
                total += float(np.dot(w, f(pts)))
    return total


def quad_area(poly, triangles=None):
    return integrate(poly, lambda p: np.ones(len(p)), triangles=triangles)


def quad_mean_distance(poly, c, triangles=None):
    c = np.asarray(c, float)
    num = integrate(poly, lambda p: np.hypot(p[:, 0] - c[0], p[:, 1] - c[1]), kink=c,
                    triangles=triangles)
    return num / quad_area(poly, triangles)


def quad_vm(t, ti, poly):
    """Vm by direct quadrature of |v_Δ(p)| = |Δv + Δω·(−p_y, p_x)| over the body."""
    d = np.asarray(t, float) - np.asarray(ti, float)
    kink = None
    if d[2] != 0.0:
        c = np.array([-d[1], d[0]]) / d[2]
        if np.all(np.isfinite(c)) and np.hypot(*c) < 1e12:
            kink = c

    def speed(p):
        vx = d[0] - d[2] * p[:, 1]
        vy = d[1] + d[2] * p[:, 0]
        return np.hypot(vx, vy)

    return integrate(poly, speed, kink=kink) / quad_area(poly)


@pytest.fixture(scope="session")
def smoke_chapters(tmp_path_factory):
    """Every chapter notebook executed once in smoke mode for the whole session (the
    notebook and the book tests share it): the smoke runs computed into a temporary
    cache (two worker processes), then the notebooks executed two at a time."""
    from admlib import figures as F
    root = tmp_path_factory.mktemp("smoke-chapters")
    cache, figs, out = root / "cache", root / "figures", root / "executed"
    t = time.perf_counter()
    times = F.run_notebooks(data_dir=cache, figures_dir=figs, out_dir=out, smoke=True, jobs=2,
                            log=lambda m: None)
    return {"cache": cache, "figures": figs, "executed": out, "times": times,
            "total": time.perf_counter() - t}
