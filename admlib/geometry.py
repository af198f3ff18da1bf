"""Task geometry: pegs, fixed parts, bounds and penetration (docs/theory.md §2–§3).

Lengths are in peg widths (W = 1).  The peg polygon is given in the body frame
(origin at the peg's top-centre, y up the peg axis), counter-clockwise, in the
thesis's vertex numbering.  The fixed part is the solid material around the hole,
in the world frame, clockwise, starting at its bottom-left outer corner.

Thesis: §1.5 (shapes), §3.1, §4.1, §5.1 (assembly descriptions), figs 3.2, 4.2, 5.2.

>>> task = rect_task(6.0)
>>> task.peg.tolist()
[[0.5, 0.0], [-0.5, 0.0], [-0.5, -6.0], [0.5, -6.0]]
>>> len(task.fixed), task.fixed[3].tolist()
(10, [-0.55, 0.0])
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Iterable

import numpy as np

from .penetration import overlap_area, penetration_depth, point_in_polygon

__all__ = [
    "TaskError", "Bounds", "Task", "rect_task", "tri_task", "stake_task", "make_task",
    "custom_task", "rot2", "peg_world", "tip_world", "polygon_area", "polygon_centroid",
    "polar_moment", "triangulate", "penetration_depth", "overlap_area", "mouth", "SHAPES",
    "DEFAULT_BOUNDS", "bound_violation"]

SHAPES = ("rect", "tri", "stake")
THETA_BOUND = math.pi / 36          # 5 degrees (thesis §3.1)
X_TIP_BOUND = 1.87                  # tip lateral misalignment (thesis §3.1)
Y_TIP_BOUND = 24.5                  # tip height above its assembled height
CHAMFER_HALF_WIDTH = 2.5            # docs/theory.md §2 convention
STAKE_TIP = 3.0                     # l/W = 3 (thesis §5.1)
MARGIN_MIN = 0.01                   # docs/theory.md §6 default m_min


class TaskError(ValueError):
    """A task, peg, fixed part or bound that breaks a rule of docs/theory.md §2–§3."""


def _finite(name: str, value) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise TaskError(f"{name} must be a number, got {value!r}") from None
    if not math.isfinite(v):
        raise TaskError(f"{name} must be finite, got {value!r}")
    return v


def _interval(name: str, value, symmetric: bool) -> tuple[float, float]:
    """An interval from a pair (lo, hi), or a scalar: ±v when symmetric, else [0, v]."""
    if np.ndim(value) == 0:
        v = _finite(name, value)
        lo, hi = (-v, v) if symmetric else (0.0, v)
    else:
        vals = list(value)
        if len(vals) != 2:
            raise TaskError(f"{name} must be a scalar or a (lo, hi) pair, got {value!r}")
        lo, hi = _finite(f"{name}[0]", vals[0]), _finite(f"{name}[1]", vals[1])
    if lo > hi:
        raise TaskError(f"{name} bounds are inverted: lo={lo!r} > hi={hi!r}")
    if lo == hi:
        raise TaskError(f"{name} bounds are empty: lo = hi = {lo!r}")
    return (lo, hi)


@dataclass(frozen=True)
class Bounds:
    """Robot misalignment bounds on the peg's tip point T (docs/theory.md §3).

    ``x_tip``: world x of T; ``y_tip``: height of T above its assembled height;
    ``theta``: peg rotation (rad).  Each is a (lo, hi) pair.  A scalar means ±v for
    x and θ and [0, v] for y.

    >>> Bounds().theta == (-math.pi / 36, math.pi / 36)
    True
    >>> Bounds(theta=(0.1, -0.1))
    Traceback (most recent call last):
    ...
    admlib.geometry.TaskError: theta bounds are inverted: lo=0.1 > hi=-0.1
    """

    x_tip: tuple[float, float] = (-X_TIP_BOUND, X_TIP_BOUND)
    y_tip: tuple[float, float] = (0.0, Y_TIP_BOUND)
    theta: tuple[float, float] = (-THETA_BOUND, THETA_BOUND)

    def __post_init__(self):
        object.__setattr__(self, "x_tip", _interval("x_tip", self.x_tip, True))
        object.__setattr__(self, "y_tip", _interval("y_tip", self.y_tip, False))
        object.__setattr__(self, "theta", _interval("theta", self.theta, True))
        if max(abs(t) for t in self.theta) >= math.pi / 2:
            raise TaskError(f"theta bounds must lie within ±π/2, got {self.theta!r}")

    def to_json(self) -> dict:
        """Scalars where the interval has the default form (±v, or [0, v] for y)."""
        def enc(iv, symmetric):
            lo, hi = iv
            if (symmetric and lo == -hi) or (not symmetric and lo == 0.0):
                return hi
            return [lo, hi]
        return {"x_tip": enc(self.x_tip, True), "y_tip": enc(self.y_tip, False),
                "theta": enc(self.theta, True)}

    @classmethod
    def from_json(cls, d: dict) -> "Bounds":
        return cls(x_tip=d["x_tip"], y_tip=d["y_tip"], theta=d["theta"])


DEFAULT_BOUNDS = Bounds()


# ----------------------------------------------------------------------------
# Polygons
# ----------------------------------------------------------------------------
def rot2(theta):
    """Planar rotation matrices, shape ``theta.shape + (2, 2)``.

    >>> rot2(math.pi / 2).round(12).tolist()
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


def _check_polygon(name: str, poly) -> np.ndarray:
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
    p = _check_polygon("peg", peg)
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
    p = _check_polygon("fixed part", fixed)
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


# ----------------------------------------------------------------------------
# Tasks
# ----------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class Task:
    """A planar peg-in-hole task (docs/theory.md §2–§3; ``task`` in docs/run-record.md).

    Build one with :func:`rect_task`, :func:`tri_task`, :func:`stake_task`,
    :func:`make_task` or, for your own parts, :func:`custom_task`.
    """

    shape: str
    aspect_ratio: float
    peg: np.ndarray
    fixed: np.ndarray
    mu: float = 0.3
    bounds: Bounds = DEFAULT_BOUNDS
    y_assembled: float = 0.1
    margin_min: float = MARGIN_MIN
    clearance: float = 0.1
    chamfer_half_width: float = CHAMFER_HALF_WIDTH
    stake_tip: float = STAKE_TIP
    nominal_twist: tuple = (0.0, -1.0, 0.0)
    tip: tuple | None = None
    invariant_bounds: bool = False
    _cache: dict = field(default_factory=dict, repr=False, compare=False)

    def __post_init__(self):
        peg = check_peg(self.peg)
        fixed = check_fixed(self.fixed)
        peg.setflags(write=False)
        fixed.setflags(write=False)
        object.__setattr__(self, "peg", peg)
        object.__setattr__(self, "fixed", fixed)
        mu = _finite("mu", self.mu)
        if mu < 0:
            raise TaskError(f"mu must be ≥ 0, got {self.mu!r}")
        object.__setattr__(self, "mu", mu)
        if not isinstance(self.bounds, Bounds):
            raise TaskError(f"bounds must be a Bounds, got {self.bounds!r}")
        for name in ("aspect_ratio", "y_assembled", "margin_min", "clearance",
                     "chamfer_half_width", "stake_tip"):
            object.__setattr__(self, name, _finite(name, getattr(self, name)))
        if self.aspect_ratio <= 0:
            raise TaskError(f"aspect_ratio must be > 0, got {self.aspect_ratio!r}")
        if not isinstance(self.invariant_bounds, (bool, np.bool_)):
            raise TaskError(f"invariant_bounds must be true or false, got {self.invariant_bounds!r}")
        object.__setattr__(self, "invariant_bounds", bool(self.invariant_bounds))
        if self.margin_min < 0:
            raise TaskError(f"margin_min must be ≥ 0, got {self.margin_min!r}")
        t0 = tuple(_finite("nominal_twist", v) for v in self.nominal_twist)
        if len(t0) != 3 or t0 == (0.0, 0.0, 0.0):
            raise TaskError(f"nominal_twist must be a non-zero 3-vector, got {self.nominal_twist!r}")
        object.__setattr__(self, "nominal_twist", t0)
        if self.tip is None:
            object.__setattr__(self, "tip", _axis_tip(peg))
        else:
            object.__setattr__(self, "tip", tuple(_finite("tip", v) for v in self.tip))
        _check_fit(self)

    # -- derived quantities ------------------------------------------------
    @property
    def length(self) -> float:
        """Peg length L (the tip's depth below the top-centre)."""
        return -self.tip[1]

    @property
    def t0(self) -> np.ndarray:
        return np.array(self.nominal_twist)

    @property
    def centroid(self) -> np.ndarray:
        return polygon_centroid(self.peg)

    @property
    def triangles(self) -> np.ndarray:
        """The fixed part cut into triangles, for exact penetration tests."""
        if "tri" not in self._cache:
            self._cache["tri"] = triangulate(self.fixed)
        return self._cache["tri"]

    def with_mu(self, mu: float) -> "Task":
        return self.replace(mu=mu)

    def replace(self, **kw) -> "Task":
        d = {k: getattr(self, k) for k in (
            "shape", "aspect_ratio", "peg", "fixed", "mu", "bounds", "y_assembled",
            "margin_min", "clearance", "chamfer_half_width", "stake_tip", "nominal_twist", "tip",
            "invariant_bounds")}
        d.update(kw)
        return Task(**d)

    def with_invariant_bounds(self, on: bool = True) -> "Task":
        """The same task with the bounds required to be invariant under the motion
        (docs/theory.md §16), or (``on=False``) the thesis's formulation."""
        return self.replace(invariant_bounds=bool(on))

    def to_json(self) -> dict:
        """The run record's ``task`` object (docs/run-record.md).  ``invariant_bounds``
        appears only when set, so the thesis's tasks keep their form (and cache keys)."""
        d = {
            "shape": self.shape, "aspect_ratio": self.aspect_ratio,
            "clearance": self.clearance, "chamfer_half_width": self.chamfer_half_width,
            "stake_tip": self.stake_tip, "mu": self.mu, "bounds": self.bounds.to_json(),
            "y_assembled": self.y_assembled, "nominal_twist": list(self.nominal_twist),
            "margin_min": self.margin_min, "tip": list(self.tip),
            "peg": self.peg.tolist(), "fixed": self.fixed.tolist(),
        }
        if self.invariant_bounds:
            d["invariant_bounds"] = True
        return d

    @classmethod
    def from_json(cls, d: dict) -> "Task":
        return cls(shape=d["shape"], aspect_ratio=d["aspect_ratio"], peg=d["peg"],
                   fixed=d["fixed"], mu=d["mu"], bounds=Bounds.from_json(d["bounds"]),
                   y_assembled=d["y_assembled"], margin_min=d["margin_min"],
                   clearance=d.get("clearance", 0.0),
                   chamfer_half_width=d.get("chamfer_half_width", CHAMFER_HALF_WIDTH),
                   stake_tip=d.get("stake_tip", STAKE_TIP),
                   nominal_twist=tuple(d["nominal_twist"]), tip=d.get("tip"),
                   invariant_bounds=d.get("invariant_bounds", False))

    def __repr__(self):
        return (f"Task(shape={self.shape!r}, aspect_ratio={self.aspect_ratio:g}, mu={self.mu:g}, "
                f"peg={len(self.peg)} vertices, fixed={len(self.fixed)} vertices)")


def mouth(fixed, x0: float = 0.0) -> tuple[float, float]:
    """The x-interval of the hole's mouth above ``x0``: the opening of the fixed part
    just below the lower of its two rims (the highest points left and right of x0).

    >>> mouth(rect_task(6).fixed)
    (-2.5, 2.5)
    """
    f = np.asarray(fixed, float)
    left, right = f[f[:, 0] < x0], f[f[:, 0] > x0]
    if not len(left) or not len(right):
        raise TaskError(f"fixed part has no material on both sides of x = {x0:g}")
    span = float(np.ptp(f[:, 1])) or 1.0
    y0 = min(left[:, 1].max(), right[:, 1].max()) - 1e-12 * span
    a, b = f, np.roll(f, -1, 0)
    up = (a[:, 1] <= y0) != (b[:, 1] <= y0)
    xs = a[up, 0] + (y0 - a[up, 1]) * (b[up, 0] - a[up, 0]) / (b[up, 1] - a[up, 1])
    if np.sum(xs > x0) % 2:
        raise TaskError(f"fixed part has no opening above x = {x0:g} at its rim height {y0:.6g}")
    lo, hi = xs[xs < x0], xs[xs > x0]
    return (round(float(lo.max()), 9), round(float(hi.min()), 9))


def _check_fit(task: "Task") -> None:
    """The peg must fit its hole at the assembled pose q = (0, 0, 0), and the bounds on
    the tip's x must lie inside the hole's mouth (the chamfer), docs/theory.md §2–§3."""
    if float(penetration_depth(task, [0.0, 0.0, 0.0])) > 1e-9:
        inside = np.nonzero(point_in_polygon(task.fixed, task.peg))[0]
        where = (f"vertex V{inside[0] + 1} {task.peg[inside[0]].tolist()!r} lies inside the "
                 "fixed part" if len(inside) else "the peg overlaps the fixed part")
        raise TaskError(f"peg does not fit the hole at the assembled pose q = (0, 0, 0): {where}"
                        " (is the peg wider than its hole?)")
    lo, hi = mouth(task.fixed, task.tip[0])
    x0, x1 = task.bounds.x_tip
    if x0 < lo or x1 > hi:
        raise TaskError(f"bounds.x_tip [{x0:g}, {x1:g}] reach outside the chamfer: the hole's "
                        f"mouth spans x in [{lo:g}, {hi:g}]")


def _axis_tip(peg: np.ndarray) -> tuple:
    """The lowest point of the peg on its axis x = 0."""
    ys = []
    n = len(peg)
    for k in range(n):
        (x1, y1), (x2, y2) = peg[k], peg[(k + 1) % n]
        if (x1 <= 0 <= x2) or (x2 <= 0 <= x1):
            if x1 == x2:
                ys += [y1, y2]
            else:
                ys.append(y1 + (0 - x1) * (y2 - y1) / (x2 - x1))
    if not ys:
        raise TaskError("the peg does not cross its axis x = 0; give tip= explicitly")
    return (0.0, float(min(ys)))


def _fixed_part(hole: Iterable, a: float, b: float, depth: float) -> np.ndarray:
    h = b - a
    if h <= 0:
        raise TaskError(f"chamfer_half_width must exceed the mouth half-width {a:g}, got {b!r}")
    pts = [(-b - 1, -depth - 1), (-b - 1, h), (-b, h), (-a, 0.0), *hole,
           (a, 0.0), (b, h), (b + 1, h), (b + 1, -depth - 1)]
    return np.array(pts, float)


def _common(ar, clearance, chamfer_half_width):
    if _finite("aspect_ratio", ar) <= 0:
        raise TaskError(f"aspect_ratio must be > 0, got {ar!r}")
    ar = float(ar)
    c = _finite("clearance", clearance)
    if c < 0:
        raise TaskError(f"clearance must be ≥ 0, got {clearance!r}")
    b = _finite("chamfer_half_width", chamfer_half_width)
    return ar, c, (1.0 + c) / 2.0, b


def rect_task(ar: float, mu: float = 0.3, *, clearance: float = 0.1,
              chamfer_half_width: float = CHAMFER_HALF_WIDTH, bounds: Bounds = DEFAULT_BOUNDS,
              y_assembled: float = 0.1, margin_min: float = MARGIN_MIN) -> Task:
    """Rectangular peg in a chamfered rectangular hole (thesis ch. 3, fig 3.2).

    >>> t = rect_task(2.0)
    >>> t.fixed[:5].tolist()
    [[-3.5, -3.0], [-3.5, 1.95], [-2.5, 1.95], [-0.55, 0.0], [-0.55, -2.0]]
    >>> rect_task(-1)
    Traceback (most recent call last):
    ...
    admlib.geometry.TaskError: aspect_ratio must be > 0, got -1
    """
    L, c, a, b = _common(ar, clearance, chamfer_half_width)
    peg = [(0.5, 0.0), (-0.5, 0.0), (-0.5, -L), (0.5, -L)]
    fixed = _fixed_part([(-a, -L), (a, -L)], a, b, L)
    return Task("rect", L, peg, fixed, mu=mu, bounds=bounds, y_assembled=y_assembled,
                margin_min=margin_min, clearance=c, chamfer_half_width=b)


def tri_task(ar: float, mu: float = 0.3, *, clearance: float = 0.0,
             chamfer_half_width: float = CHAMFER_HALF_WIDTH, bounds: Bounds = DEFAULT_BOUNDS,
             y_assembled: float = 0.1, margin_min: float = MARGIN_MIN) -> Task:
    """Triangular peg, apex down, in a conformable V notch (thesis ch. 4, fig 4.2).

    >>> len(tri_task(3).fixed)
    9
    """
    L, c, a, b = _common(ar, clearance, chamfer_half_width)
    peg = [(0.5, 0.0), (-0.5, 0.0), (0.0, -L)]
    fixed = _fixed_part([(0.0, -L)], a, b, L)
    return Task("tri", L, peg, fixed, mu=mu, bounds=bounds, y_assembled=y_assembled,
                margin_min=margin_min, clearance=c, chamfer_half_width=b)


def stake_task(ar: float, mu: float = 0.3, *, clearance: float = 0.1,
               chamfer_half_width: float = CHAMFER_HALF_WIDTH, stake_tip: float = STAKE_TIP,
               bounds: Bounds = DEFAULT_BOUNDS, y_assembled: float = 0.2,
               margin_min: float = MARGIN_MIN) -> Task:
    """Stake: a rectangular shank on a triangular tip of length min(l, L) (thesis ch. 5).

    >>> stake_task(6).peg.tolist()
    [[-0.5, 0.0], [-0.5, -3.0], [0.0, -6.0], [0.5, -3.0], [0.5, 0.0]]
    >>> len(stake_task(6).fixed), len(stake_task(2).fixed)
    (11, 9)
    """
    L, c, a, b = _common(ar, clearance, chamfer_half_width)
    tip = _finite("stake_tip", stake_tip)
    if tip <= 0:
        raise TaskError(f"stake_tip must be > 0, got {stake_tip!r}")
    l = min(tip, L)
    if L - l > 1e-12:
        peg = [(-0.5, 0.0), (-0.5, -(L - l)), (0.0, -L), (0.5, -(L - l)), (0.5, 0.0)]
        hole = [(-a, -(L - l)), (0.0, -L), (a, -(L - l))]
    else:
        peg = [(-0.5, 0.0), (0.0, -L), (0.5, 0.0)]
        hole = [(0.0, -L)]
    fixed = _fixed_part(hole, a, b, L)
    return Task("stake", L, peg, fixed, mu=mu, bounds=bounds, y_assembled=y_assembled,
                margin_min=margin_min, clearance=c, chamfer_half_width=b, stake_tip=tip)


_BUILDERS = {"rect": rect_task, "tri": tri_task, "stake": stake_task}


def make_task(shape: str, ar: float, mu: float = 0.3, **kw) -> Task:
    """Build a thesis task by shape name.

    >>> make_task("tri", 3, 0.5).mu
    0.5
    >>> make_task("hexagon", 3)
    Traceback (most recent call last):
    ...
    admlib.geometry.TaskError: shape must be one of rect, tri, stake, got 'hexagon'
    """
    if shape not in _BUILDERS:
        raise TaskError(f"shape must be one of {', '.join(SHAPES)}, got {shape!r}")
    return _BUILDERS[shape](ar, mu, **kw)


def custom_task(peg, fixed, mu: float = 0.3, *, bounds: Bounds = DEFAULT_BOUNDS,
                y_assembled: float = 0.1, margin_min: float = MARGIN_MIN, tip=None,
                name: str = "custom") -> Task:
    """A task for your own parts: any convex peg (body frame, CCW) and any simple fixed
    polygon (world frame, CW).  The assembled pose is q = (0, 0, 0).

    >>> t = custom_task([[1, 0], [-1, 0], [-1, -3], [1, -3]],
    ...                 [[-4, -4], [-4, 2], [-3, 2], [-1.05, 0], [-1.05, -3], [1.05, -3],
    ...                  [1.05, 0], [3, 2], [4, 2], [4, -4]])
    >>> t.length
    3.0
    >>> custom_task([[0, 0], [1, 0], [0.2, 0.2], [0, 1]], t.fixed)
    Traceback (most recent call last):
    ...
    admlib.geometry.TaskError: peg is not strictly convex at vertex V3 [0.2, 0.2]
    """
    peg = check_peg(peg)
    tipv = tip if tip is not None else _axis_tip(peg)
    return Task(name, -float(tipv[1]), peg, fixed, mu=mu, bounds=bounds,
                y_assembled=y_assembled, margin_min=margin_min, clearance=0.0, tip=tipv)


# ----------------------------------------------------------------------------
# Configurations, bounds and penetration
# ----------------------------------------------------------------------------
def peg_world(task: Task, q) -> np.ndarray:
    """World coordinates of the peg vertices, shape q.shape[:-1] + (n, 2)."""
    q = np.asarray(q, float)
    R = rot2(q[..., 2])
    return np.einsum("...ij,nj->...ni", R, task.peg) + q[..., None, :2]


def tip_world(task: Task, q) -> np.ndarray:
    """World coordinates of the tip point T, shape q.shape[:-1] + (2,)."""
    q = np.asarray(q, float)
    R = rot2(q[..., 2])
    return R @ np.asarray(task.tip) + q[..., :2]


def bound_violation(task: Task, q) -> np.ndarray:
    """Largest excess over the bounds and the assembled region (≤ 0 inside).

    Combines the tip bounds, the θ bounds and y > y_s (not assembled) as distances."""
    q = np.asarray(q, float)
    T = tip_world(task, q)
    b = task.bounds
    dy = T[..., 1] - task.tip[1]
    parts = [b.x_tip[0] - T[..., 0], T[..., 0] - b.x_tip[1],
             b.y_tip[0] - dy, dy - b.y_tip[1],
             b.theta[0] - q[..., 2], q[..., 2] - b.theta[1],
             task.y_assembled - q[..., 1]]
    return np.max(np.stack(parts, -1), -1)
