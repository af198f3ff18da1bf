"""Planar polygons: rotations, area, centroid and polar moment, validation of pegs and
fixed parts, and triangulation (docs/theory.md §2).  Points are (x, y) in peg widths W;
a peg is counter-clockwise (body frame), a fixed part clockwise (world frame).

>>> polygon_area([[0, 0], [1, 0], [0, 1]])
0.5
"""
from __future__ import annotations

import numpy as np

from .errors import TaskError

__all__ = ["rot2", "polygon_area", "polygon_centroid", "polar_moment", "check_polygon",
           "check_peg", "check_fixed", "triangulate"]


# ----------------------------------------------------------------------------
# Polygons
# ----------------------------------------------------------------------------
def rot2(theta):
    """Planar rotation matrices, shape ``theta.shape + (2, 2)``.

    >>> rot2(np.pi / 2).round(12).tolist()
    [[0.0, -1.0], [1.0, 0.0]]
    """
    c, s = np.cos(theta), np.sin(theta)
    return np.stack([np.stack([c, -s], -1), np.stack([s, c], -1)], -2)


def polygon_area(poly) -> float:
    """Signed area (positive for counter-clockwise).

    >>> polygon_area([[0, 0], [1, 0], [1, 1], [0, 1]])
    1.0
    """
    p = np.asarray(poly, float)
    x, y = p[:, 0], p[:, 1]
    return float(0.5 * np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y))


def polygon_centroid(poly) -> np.ndarray:
    """Area centroid of a simple polygon.

    >>> polygon_centroid([[0.5, 0], [-0.5, 0], [-0.5, -6], [0.5, -6]]).tolist()
    [0.0, -3.0]
    """
    p = np.asarray(poly, float)
    x, y = p[:, 0], p[:, 1]
    xn, yn = np.roll(x, -1), np.roll(y, -1)
    cr = x * yn - xn * y
    a = 0.5 * cr.sum()
    return np.array([((x + xn) * cr).sum(), ((y + yn) * cr).sum()]) / (6.0 * a)


def polar_moment(poly) -> float:
    """ρ²: polar second moment of area about the centroid, divided by the area.

    >>> round(polar_moment([[0.5, 0], [-0.5, 0], [-0.5, -1], [0.5, -1]]), 12)  # (1+1)/12
    0.166666666667
    """
    p = np.asarray(poly, float) - polygon_centroid(poly)
    x, y = p[:, 0], p[:, 1]
    xn, yn = np.roll(x, -1), np.roll(y, -1)
    cr = x * yn - xn * y
    ixx = (cr * (y * y + y * yn + yn * yn)).sum() / 12.0
    iyy = (cr * (x * x + x * xn + xn * xn)).sum() / 12.0
    return float((ixx + iyy) / (0.5 * cr.sum()))


def _segments_cross(p1, p2, p3, p4) -> bool:
    """Whether closed segments p1p2 and p3p4 intersect."""
    def orient(a, b, c):
        v = (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0])
        return 0 if abs(v) < 1e-14 else (1 if v > 0 else -1)

    def on_seg(a, b, c):
        return (min(a[0], b[0]) - 1e-14 <= c[0] <= max(a[0], b[0]) + 1e-14
                and min(a[1], b[1]) - 1e-14 <= c[1] <= max(a[1], b[1]) + 1e-14)

    o1, o2 = orient(p1, p2, p3), orient(p1, p2, p4)
    o3, o4 = orient(p3, p4, p1), orient(p3, p4, p2)
    if o1 != o2 and o3 != o4 and 0 not in (o1, o2, o3, o4):
        return True
    return ((o1 == 0 and on_seg(p1, p2, p3)) or (o2 == 0 and on_seg(p1, p2, p4))
            or (o3 == 0 and on_seg(p3, p4, p1)) or (o4 == 0 and on_seg(p3, p4, p2)))


def check_polygon(name: str, poly) -> np.ndarray:
    """A simple polygon of at least 3 finite, distinct (x, y) points, as an array; else a
    TaskError naming ``name`` and the vertex or edges at fault."""
    try:
        p = np.array(poly, dtype=float)
    except (TypeError, ValueError):
        raise TaskError(f"{name} must be a list of (x, y) points, got {poly!r}") from None
    if p.ndim != 2 or p.shape[1] != 2 or len(p) < 3:
        raise TaskError(f"{name} must be at least 3 (x, y) points, got shape {p.shape}")
    if not np.all(np.isfinite(p)):
        bad = p[~np.all(np.isfinite(p), axis=1)][0].tolist()
        raise TaskError(f"{name} has a non-finite vertex {bad!r}")
    n = len(p)
    for k in range(n):
        if np.allclose(p[k], p[(k + 1) % n], atol=1e-12, rtol=0):
            raise TaskError(f"{name} repeats vertex {k + 1} {p[k].tolist()!r}")
    for i in range(n):
        for j in range(i + 1, n):
            if j == i + 1 or (i == 0 and j == n - 1):
                continue
            if _segments_cross(p[i], p[(i + 1) % n], p[j], p[(j + 1) % n]):
                raise TaskError(
                    f"{name} is self-intersecting: edge E{i + 1} crosses edge E{j + 1}")
    return p


def check_peg(peg) -> np.ndarray:
    """Validate a peg: simple, counter-clockwise and strictly convex.

    >>> check_peg([[0, 0], [1, 1], [1, 0], [0, 1]])
    Traceback (most recent call last):
    ...
    admlib.geometry.TaskError: peg is self-intersecting: edge E1 crosses edge E3
    """
    p = check_polygon("peg", peg)
    if polygon_area(p) <= 0:
        raise TaskError(f"peg must be counter-clockwise (signed area {polygon_area(p):.6g} ≤ 0)")
    d = np.roll(p, -1, 0) - p
    cross = d[:, 0] * np.roll(d[:, 1], -1) - d[:, 1] * np.roll(d[:, 0], -1)
    if np.any(cross <= 1e-12):
        k = int(np.argmax(cross <= 1e-12))
        raise TaskError(f"peg is not strictly convex at vertex V{(k + 1) % len(p) + 1} "
                        f"{p[(k + 1) % len(p)].tolist()!r}")
    return p


def check_fixed(fixed) -> np.ndarray:
    """Validate a fixed part: simple and clockwise (the solid lies right of each edge)."""
    p = check_polygon("fixed part", fixed)
    if polygon_area(p) >= 0:
        raise TaskError(f"fixed part must be clockwise (signed area {polygon_area(p):.6g} ≥ 0)")
    return p


def triangulate(poly) -> np.ndarray:
    """Ear-clipping triangulation of a simple polygon, shape (n-2, 3, 2), CCW triangles.

    >>> triangulate([[0, 0], [2, 0], [2, 2], [1, 1], [0, 2]]).shape
    (3, 3, 2)
    """
    p = np.asarray(poly, float)
    if polygon_area(p) < 0:
        p = p[::-1]
    idx = list(range(len(p)))
    tris = []

    def cross(o, a, b):
        return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])

    guard = 0
    while len(idx) > 3:
        guard += 1
        if guard > 10 * len(p) ** 2:
            raise TaskError("could not triangulate the polygon (is it simple?)")
        n = len(idx)
        for k in range(n):
            i0, i1, i2 = idx[(k - 1) % n], idx[k], idx[(k + 1) % n]
            a, b, c = p[i0], p[i1], p[i2]
            cr = cross(a, b, c)
            if cr <= 1e-14:
                if abs(cr) <= 1e-14:   # collinear: drop the middle vertex
                    idx.pop(k)
                    break
                continue
            inside = False
            for j in idx:
                if j in (i0, i1, i2):
                    continue
                q = p[j]
                if cross(a, b, q) >= -1e-14 and cross(b, c, q) >= -1e-14 and cross(c, a, q) >= -1e-14:
                    inside = True
                    break
            if not inside:
                tris.append([a, b, c])
                idx.pop(k)
                break
    a, b, c = (p[i] for i in idx)
    if cross(a, b, c) > 1e-14:
        tris.append([a, b, c])
    return np.array(tris)
