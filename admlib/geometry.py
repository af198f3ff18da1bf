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

from dataclasses import dataclass, field
from typing import Iterable

import numpy as np

from .bounds import DEFAULT_BOUNDS, Bounds, finite
from .errors import TaskError
from .penetration import overlap_area, penetration_depth, point_in_polygon
from .polygons import (check_fixed, check_peg, polar_moment, polygon_area, polygon_centroid,
                       rot2, triangulate)

__all__ = [
    "TaskError", "Bounds", "Task", "rect_task", "tri_task", "stake_task", "make_task",
    "custom_task", "rot2", "peg_world", "tip_world", "polygon_area", "polygon_centroid",
    "polar_moment", "triangulate", "penetration_depth", "overlap_area", "mouth", "SHAPES",
    "DEFAULT_BOUNDS", "bound_violation", "max_aspect_ratio", "axis_tip", "BUILDERS"]

SHAPES = ("rect", "tri", "stake")
CHAMFER_HALF_WIDTH = 2.5            # docs/theory.md §2 convention
STAKE_TIP = 3.0                     # l/W = 3 (thesis §5.1)
MARGIN_MIN = 0.01                   # docs/theory.md §6 default m_min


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
        mu = finite("mu", self.mu)
        if mu < 0:
            raise TaskError(f"mu must be ≥ 0, got {self.mu!r}")
        object.__setattr__(self, "mu", mu)
        if not isinstance(self.bounds, Bounds):
            raise TaskError(f"bounds must be a Bounds, got {self.bounds!r}")
        for name in ("aspect_ratio", "y_assembled", "margin_min", "clearance",
                     "chamfer_half_width", "stake_tip"):
            object.__setattr__(self, name, finite(name, getattr(self, name)))
        if self.aspect_ratio <= 0:
            raise TaskError(f"aspect_ratio must be > 0, got {self.aspect_ratio!r}")
        if not isinstance(self.invariant_bounds, (bool, np.bool_)):
            raise TaskError(f"invariant_bounds must be true or false, got {self.invariant_bounds!r}")
        object.__setattr__(self, "invariant_bounds", bool(self.invariant_bounds))
        if self.margin_min < 0:
            raise TaskError(f"margin_min must be ≥ 0, got {self.margin_min!r}")
        t0 = tuple(finite("nominal_twist", v) for v in self.nominal_twist)
        if len(t0) != 3 or t0 == (0.0, 0.0, 0.0):
            raise TaskError(f"nominal_twist must be a non-zero 3-vector, got {self.nominal_twist!r}")
        object.__setattr__(self, "nominal_twist", t0)
        if self.tip is None:
            object.__setattr__(self, "tip", axis_tip(peg))
        else:
            object.__setattr__(self, "tip", tuple(finite("tip", v) for v in self.tip))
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
        """The fixed part cut into triangles, for exact penetration tests; cached under
        the fixed polygon itself (the only thing they depend on), since a task made by
        ``dataclasses.replace`` shares its cache dict with the original."""
        key = ("geometry.triangles", self.fixed.tobytes(), self.fixed.shape)
        if key not in self._cache:
            self._cache[key] = triangulate(self.fixed)
        return self._cache[key]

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
        """The task of a task file or record; its parameters and its polygons must agree
        (:func:`admlib.taskfile.check_parameters`)."""
        from .taskfile import check_parameters
        return check_parameters(cls(shape=d["shape"], aspect_ratio=d["aspect_ratio"], peg=d["peg"],
                   fixed=d["fixed"], mu=d["mu"], bounds=Bounds.from_json(d["bounds"]),
                   y_assembled=d["y_assembled"], margin_min=d["margin_min"],
                   clearance=d.get("clearance", 0.0),
                   chamfer_half_width=d.get("chamfer_half_width", CHAMFER_HALF_WIDTH),
                   stake_tip=d.get("stake_tip", STAKE_TIP),
                   nominal_twist=tuple(d["nominal_twist"]), tip=d.get("tip"),
                   invariant_bounds=d.get("invariant_bounds", False)))

    def __repr__(self):
        return (f"Task(shape={self.shape!r}, aspect_ratio={self.aspect_ratio:g}, mu={self.mu:g}, "
                f"peg={len(self.peg)} vertices, fixed={len(self.fixed)} vertices)")


def _mouth(fixed, x0: float = 0.0) -> tuple[float, float, float]:
    """(lo, hi, rim): the hole's mouth above ``x0`` and the lower rim's height."""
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
    return round(float(lo.max()), 9), round(float(hi.min()), 9), float(y0 + 1e-12 * span)


def mouth(fixed, x0: float = 0.0) -> tuple[float, float]:
    """The x-interval of the hole's mouth above ``x0``: the opening of the fixed part
    just below the lower of its two rims (the highest points left and right of x0).

    >>> mouth(rect_task(6).fixed)
    (-2.5, 2.5)
    """
    return _mouth(fixed, x0)[:2]


def _lid(task: "Task"):
    """A point of fixed material in the way of the peg's vertical approach, or None.

    The peg must be able to come straight down from above its hole to the assembled pose
    q = (0, 0, 0) (docs/theory.md §2): the region the peg sweeps rising from q = 0 to
    above the fixed part — the convex hull of the two poses — holds no material.  A lid
    over the mouth, below or above the rims, is found here."""
    from shapely.geometry import MultiPoint, Polygon
    rise = float(np.ptp(task.fixed[:, 1]) + np.ptp(task.peg[:, 1])) + 1.0
    hull = MultiPoint([*task.peg.tolist(), *(task.peg + [0.0, rise]).tolist()]).convex_hull
    cut = hull.intersection(Polygon(task.fixed))
    if cut.area <= 1e-9 * hull.area:
        return None
    p = cut.representative_point()
    return float(p.x), float(p.y)


def max_aspect_ratio(task: "Task") -> float:
    """The longest peg the task's bounds can start above its hole: the highest start
    (the tip ``bounds.y_tip[1]`` above its assembled height) must put the tip above the
    hole's rim, else every start begins with the tip already in the hole and the
    approach onto the chamfer (docs/theory.md §2–§3) is not part of the task.  For the
    thesis's bounds (y_tip ≤ 24.5 W) and chamfer (rim height 1.95 W) that is L ≤ 22.55.

    >>> round(max_aspect_ratio(rect_task(6)), 9)
    22.55
    """
    return task.bounds.y_tip[1] - _mouth(task.fixed, task.tip[0])[2]


def _check_fit(task: "Task") -> None:
    """The peg must fit its hole at the assembled pose q = (0, 0, 0), and the bounds on
    the tip's x must lie inside the hole's mouth (the chamfer), docs/theory.md §2–§3."""
    if float(penetration_depth(task, [0.0, 0.0, 0.0])) > 1e-9:
        inside = np.nonzero(point_in_polygon(task.fixed, task.peg))[0]
        where = (f"vertex V{inside[0] + 1} {task.peg[inside[0]].tolist()!r} lies inside the "
                 "fixed part" if len(inside) else "the peg overlaps the fixed part")
        raise TaskError(f"peg does not fit the hole at the assembled pose q = (0, 0, 0): {where}"
                        " (is the peg wider than its hole?)")
    lo, hi, rim = _mouth(task.fixed, task.tip[0])
    lid = _lid(task)
    if lid is not None:
        raise TaskError(f"fixed part closes the hole's mouth: material at ({lid[0]:.6g}, "
                        f"{lid[1]:.6g}) lies in the way of the peg coming straight down to "
                        "the assembled pose q = (0, 0, 0)")
    if task.tip[1] + task.bounds.y_tip[1] <= rim:
        raise TaskError(f"aspect_ratio {task.aspect_ratio:g} is too long for the bounds: the "
                        f"highest start (the tip {task.bounds.y_tip[1]:g} W above its assembled"
                        f" height) leaves the tip below the hole's rim at y = {rim:.6g}; with "
                        f"these bounds the peg length must be < {max_aspect_ratio(task):.6g} W")
    x0, x1 = task.bounds.x_tip
    if x0 < lo or x1 > hi:
        raise TaskError(f"bounds.x_tip [{x0:g}, {x1:g}] reach outside the chamfer: the hole's "
                        f"mouth spans x in [{lo:g}, {hi:g}]")


def axis_tip(peg: np.ndarray) -> tuple:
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
    if finite("aspect_ratio", ar) <= 0:
        raise TaskError(f"aspect_ratio must be > 0, got {ar!r}")
    ar = float(ar)
    c = finite("clearance", clearance)
    if c < 0:
        raise TaskError(f"clearance must be ≥ 0, got {clearance!r}")
    b = finite("chamfer_half_width", chamfer_half_width)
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
    tip = finite("stake_tip", stake_tip)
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


BUILDERS = {"rect": rect_task, "tri": tri_task, "stake": stake_task}


def make_task(shape: str, ar: float, mu: float = 0.3, **kw) -> Task:
    """Build a thesis task by shape name.

    >>> make_task("tri", 3, 0.5).mu
    0.5
    >>> make_task("hexagon", 3)
    Traceback (most recent call last):
    ...
    admlib.geometry.TaskError: shape must be one of rect, tri, stake, got 'hexagon'
    """
    if shape not in BUILDERS:
        raise TaskError(f"shape must be one of {', '.join(SHAPES)}, got {shape!r}")
    return BUILDERS[shape](ar, mu, **kw)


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
    tipv = tip if tip is not None else axis_tip(peg)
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
