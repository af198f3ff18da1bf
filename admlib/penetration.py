"""Point in polygon, distance to a polygon's boundary, the penetration depth of the peg
into the fixed part and its overlap area: each written once (docs/theory.md §4).

The depth is the separating-axis one: for each triangle of the fixed part the overlap
of the two projections, least over the candidate axes (the edge normals of both), and
the largest over the triangles.  Positive means the interiors overlap; ≤ 0 means
touching or apart (≈ minus the gap near contact).  ``overlap_area`` is an independent
check by shapely.  ``task`` needs only ``peg`` (body frame), ``triangles`` (world) and
``_cache``; q = (x, y, θ) places the body frame in the world.

>>> import numpy as np
>>> square = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])
>>> point_in_polygon(square, np.array([[0.5, 0.5], [1.5, 0.5]])).tolist()
[True, False]
>>> d, inside = polygon_distance(np.array([[0.5, 0.25], [2.0, 0.5]]), square)
>>> d.tolist(), inside.tolist()
([0.25, 1.0], [True, False])
"""
from __future__ import annotations

import numpy as np

__all__ = ["point_in_polygon", "polygon_distance", "penetration_depth", "overlap_area"]


def _crossings(poly, pts):
    """For points (..., 2) and a polygon (M, 2): whether each edge crosses the point's
    horizontal line to its right, (..., M)."""
    a, b = poly, np.roll(poly, -1, 0)
    x, y = pts[..., 0, None], pts[..., 1, None]
    up = (a[:, 1] <= y) != (b[:, 1] <= y)
    with np.errstate(divide="ignore", invalid="ignore"):
        xc = a[:, 0] + (y - a[:, 1]) * (b[:, 0] - a[:, 0]) / (b[:, 1] - a[:, 1])
    return up & (xc > x)


def point_in_polygon(poly, pts) -> np.ndarray:
    """Whether points (..., 2) lie inside a simple polygon (M, 2): the even-odd rule (on
    the boundary: either)."""
    return (np.sum(_crossings(np.asarray(poly, float), np.asarray(pts, float)), axis=-1)
            % 2) == 1


def polygon_distance(X, poly):
    """Distance of points X (..., 2) from a polygon's boundary and whether each is
    inside it: (d, inside), each X.shape[:-1]."""
    X = np.asarray(X, float)
    a = np.asarray(poly, float)
    e = np.roll(a, -1, 0) - a
    l2 = (e * e).sum(1)
    rx = X[..., None, 0] - a[:, 0]
    ry = X[..., None, 1] - a[:, 1]                                     # (..., M)
    t = np.clip((rx * e[:, 0] + ry * e[:, 1]) / l2, 0.0, 1.0)
    d = np.hypot(rx - t * e[:, 0], ry - t * e[:, 1]).min(-1)
    return d, point_in_polygon(a, X)


def _sat_prep(task):
    """The constant parts of the separating-axis test, cached on the task: the fixed
    triangles' normals and projections (world), the peg's normals and projections (body),
    keyed by both polygons."""
    key = ("penetration.sat", task.peg.tobytes(), task.fixed.tobytes())
    if key not in task._cache:
        T = task.triangles
        et = np.roll(T, -1, axis=1) - T
        nt = np.stack([et[..., 1], -et[..., 0]], -1)
        nt /= np.linalg.norm(nt, axis=-1, keepdims=True)
        tt = np.einsum("mad,mvd->mav", nt, T)
        P = task.peg
        e = np.roll(P, -1, 0) - P
        npg = np.stack([e[:, 1], -e[:, 0]], -1)
        npg /= np.linalg.norm(npg, axis=-1, keepdims=True)
        pp = npg @ P.T
        task._cache[key] = (T, nt.reshape(-1, 2), tt.min(-1).ravel(),
                                          tt.max(-1).ravel(), npg, pp.min(1), pp.max(1))
    return task._cache[key]


def penetration_depth(task, q) -> np.ndarray:
    """Signed penetration of the peg into the fixed part (module docstring), shape
    q.shape[:-1].  The triangles are projected in the body frame, where the peg's own
    projections are constants.

    >>> from admlib.geometry import rect_task
    >>> t = rect_task(6)
    >>> float(penetration_depth(t, [0, 0, 0])) <= 1e-12     # assembled: touching at most
    True
    >>> float(penetration_depth(t, [0.3, 0, 0])) > 0        # pushed into the wall
    True
    """
    q = np.asarray(q, float)
    shp = q.shape[:-1]
    q = q.reshape(-1, 3)
    T, ntf, tmin, tmax, npg, pmin, pmax = _sat_prep(task)
    K, M = len(q), len(T)
    c, s = np.cos(q[:, 2]), np.sin(q[:, 2])
    dx = T[None, :, :, 0] - q[:, None, None, 0]
    dy = T[None, :, :, 1] - q[:, None, None, 1]
    c3, s3 = c[:, None, None], s[:, None, None]
    bx, by = c3 * dx + s3 * dy, c3 * dy - s3 * dx                  # (K, M, 3) body frame
    pr = bx[..., None] * npg[:, 0] + by[..., None] * npg[:, 1]      # (K, M, 3, n)
    hi1 = np.maximum(np.maximum(pr[:, :, 0], pr[:, :, 1]), pr[:, :, 2])
    lo1 = np.minimum(np.minimum(pr[:, :, 0], pr[:, :, 1]), pr[:, :, 2])
    ov1 = np.minimum(pmax, hi1) - np.maximum(pmin, lo1)            # (K, M, n)
    P = task.peg
    wx = c[:, None] * P[:, 0] - s[:, None] * P[:, 1] + q[:, 0, None]
    wy = s[:, None] * P[:, 0] + c[:, None] * P[:, 1] + q[:, 1, None]
    pr2 = wx[:, :, None] * ntf[:, 0] + wy[:, :, None] * ntf[:, 1]  # (K, n, 3M)
    ov2 = (np.minimum(tmax, pr2.max(1)) - np.maximum(tmin, pr2.min(1))).reshape(K, M, 3)
    return np.minimum(ov1.min(-1), ov2.min(-1)).max(-1).reshape(shp)


def overlap_area(task, q) -> np.ndarray:
    """Area of the peg inside the fixed part, by shapely (an independent check), shape
    q.shape[:-1]."""
    from shapely.geometry import Polygon
    q = np.asarray(q, float)
    shp = q.shape[:-1]
    q = q.reshape(-1, 3)
    c, s = np.cos(q[:, 2])[:, None], np.sin(q[:, 2])[:, None]
    P = task.peg
    W = np.stack([c * P[:, 0] - s * P[:, 1] + q[:, 0, None],
                  s * P[:, 0] + c * P[:, 1] + q[:, 1, None]], -1)
    F = Polygon(task.fixed)
    return np.array([Polygon(p).intersection(F).area for p in W]).reshape(shp)
