"""Task geometry (docs/theory.md §2–§3): builders, validation, penetration and area moments."""
from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.spatial import ConvexHull
from shapely.geometry import Polygon

from admlib.configs import edge_length, parse_state, single_config
from admlib.geometry import (Bounds, Task, TaskError, custom_task, make_task, peg_world, penetration_depth, polar_moment, polygon_area, polygon_centroid, rect_task, stake_task, tri_task)
from conftest import integrate, quad_area

B = 2.5                                   # docs/theory.md §2: chamfer half-width


def _fixed(L, a, hole):
    """The fixed part exactly as docs/theory.md §2 lists it."""
    h = B - a
    return [(-B - 1, -L - 1), (-B - 1, h), (-B, h), (-a, 0.0), *hole,
            (a, 0.0), (B, h), (B + 1, h), (B + 1, -L - 1)]


def _exact(got, want):
    np.testing.assert_allclose(np.asarray(got), np.asarray(want, float), rtol=0, atol=1e-14)


# ---------------------------------------------------------------------------
# Builders reproduce docs/theory.md §2 vertex lists
# ---------------------------------------------------------------------------
@pytest.mark.parametrize("L", [0.2, 1.2, 6.0, 12.0, 20.0])
def test_rect_vertices(L):
    t = rect_task(L)
    _exact(t.peg, [(0.5, 0), (-0.5, 0), (-0.5, -L), (0.5, -L)])
    a = 0.55
    _exact(t.fixed, _fixed(L, a, [(-a, -L), (a, -L)]))
    assert len(t.fixed) == 10
    _exact(t.fixed[3], (-a, 0))                                        # V4, mouth corner
    _exact(t.fixed[6], (a, 0))                                         # V7, mouth corner
    assert t.tip == (0.0, -L) and t.length == L and t.y_assembled == 0.1


@pytest.mark.parametrize("L", [0.5, 3.0, 12.0])
def test_tri_vertices(L):
    t = tri_task(L)
    _exact(t.peg, [(0.5, 0), (-0.5, 0), (0, -L)])
    _exact(t.fixed, _fixed(L, 0.5, [(0.0, -L)]))                       # conformable, c = 0
    assert len(t.fixed) == 9 and t.clearance == 0.0
    assert t.tip == (0.0, -L)


@pytest.mark.parametrize("L", [3.2, 6.0, 20.0])
def test_stake_vertices_with_shank(L):
    t = stake_task(L)
    s = L - 3.0
    _exact(t.peg, [(-0.5, 0), (-0.5, -s), (0, -L), (0.5, -s), (0.5, 0)])
    a = 0.55
    _exact(t.fixed, _fixed(L, a, [(-a, -s), (0.0, -L), (a, -s)]))
    assert len(t.fixed) == 11 and t.y_assembled == 0.2
    assert t.tip == (0.0, -L)


@pytest.mark.parametrize("L", [0.4, 2.0, 3.0])
def test_stake_vertices_without_shank(L):
    """L ≤ 3: the tip is the whole peg, a triangle, and the hole is a single V."""
    t = stake_task(L)
    _exact(t.peg, [(-0.5, 0), (0, -L), (0.5, 0)])
    _exact(t.fixed, _fixed(L, 0.55, [(0.0, -L)]))
    assert len(t.fixed) == 9


def test_make_task_dispatch_and_orientation():
    for shape in ("rect", "tri", "stake"):
        for ar in (0.5, 3.0, 6.0):
            t = make_task(shape, ar, 0.5)
            assert t.shape == shape and t.mu == 0.5 and t.aspect_ratio == ar
            assert Polygon(t.peg).is_valid and Polygon(t.fixed).is_valid
            assert polygon_area(t.peg) > 0 > polygon_area(t.fixed)   # peg CCW, fixed CW
            # the assembled peg lies in the hole without overlapping the solid
            assert Polygon(t.peg).intersection(Polygon(t.fixed)).area < 1e-12


def test_custom_task_uses_given_parts():
    peg = [[1, 0], [-1, 0], [-1, -3], [1, -3]]
    fixed = [[-4, -4], [-4, 2], [-3, 2], [-1.05, 0], [-1.05, -3], [1.05, -3], [1.05, 0],
             [3, 2], [4, 2], [4, -4]]
    t = custom_task(peg, fixed, mu=0.2)
    _exact(t.peg, peg)
    _exact(t.fixed, fixed)
    assert t.length == 3.0 and t.mu == 0.2


# ---------------------------------------------------------------------------
# Validation: each rule has its own error
# ---------------------------------------------------------------------------
GOOD_FIXED = rect_task(3.0).fixed
SQUARE = [[0.5, 0.0], [-0.5, 0.0], [-0.5, -1.0], [0.5, -1.0]]


@pytest.mark.parametrize("peg, message", [
    ([[0.5, 0], [0.1, -0.3], [-0.5, 0], [0, -1]], "peg is not strictly convex"),
    ([[0.5, 0], [-0.5, 0], [0, -0.1], [0, -1]], "peg is not strictly convex"),      # reflex V3
    ([[0.5, 0], [0, 0], [-0.5, 0], [0, -1]], "peg is not strictly convex"),          # collinear
    ([[0.5, 0], [-0.5, -1], [-0.5, 0], [0.5, -1]], "peg is self-intersecting"),
    ([[0.5, 0], [0.5, -1], [-0.5, -1], [-0.5, 0]], "peg must be counter-clockwise"),  # CW
    ([[0.5, 0], [-0.5, 0], [-0.5, 0], [0.5, -1]], "peg repeats vertex"),
    ([[0.5, 0], [-0.5, np.nan], [0, -1]], "peg has a non-finite vertex"),
    ([[0.5, 0], [-0.5, 0], [0, -np.inf]], "peg has a non-finite vertex"),
    ([[0.5, 0], [-0.5, 0]], "at least 3"),
    ("not a polygon", "peg must be"),
])
def test_bad_peg(peg, message):
    with pytest.raises(TaskError, match=message):
        custom_task(peg, GOOD_FIXED)


@pytest.mark.parametrize("fixed, message", [
    (GOOD_FIXED[::-1], "fixed part must be clockwise"),                     # CCW
    (np.vstack([GOOD_FIXED[:4], GOOD_FIXED[6:4:-1], GOOD_FIXED[6:]]), "fixed part is self-intersecting"),
    (np.vstack([GOOD_FIXED[:3], [[np.nan, 0.0]], GOOD_FIXED[4:]]), "fixed part has a non-finite vertex"),
])
def test_bad_fixed_part(fixed, message):
    with pytest.raises(TaskError, match=message):
        custom_task(SQUARE, fixed)


def test_bad_fixed_part_is_a_real_crossing():
    """The 'self-intersecting' fixture really does cross (by shapely)."""
    f = np.vstack([GOOD_FIXED[:4], GOOD_FIXED[6:4:-1], GOOD_FIXED[6:]])
    assert not Polygon(f).is_valid


@pytest.mark.parametrize("shape", ["rect", "tri", "stake"])
@pytest.mark.parametrize("ar", [0.0, -1.0, -1e-9])
def test_aspect_ratio_must_be_positive(shape, ar):
    with pytest.raises(TaskError, match=r"aspect_ratio must be > 0"):
        make_task(shape, ar)


def test_aspect_ratio_checked_on_task_itself():
    with pytest.raises(TaskError, match=r"aspect_ratio must be > 0"):
        rect_task(6.0).replace(aspect_ratio=0.0)


@pytest.mark.parametrize("mu", [-0.1, -1e-12])
def test_mu_must_be_nonnegative(mu):
    with pytest.raises(TaskError, match="mu must be ≥ 0"):
        rect_task(6.0, mu)
    with pytest.raises(TaskError, match="mu must be ≥ 0"):
        rect_task(6.0).with_mu(mu)


@pytest.mark.parametrize("value, name", [
    (dict(mu=math.inf), "mu must be finite"),
    (dict(mu=math.nan), "mu must be finite"),
    (dict(ar=math.nan), "aspect_ratio must be finite"),
    (dict(ar=math.inf), "aspect_ratio must be finite"),
    (dict(clearance=math.nan), "clearance must be finite"),
    (dict(chamfer_half_width=math.inf), "chamfer_half_width must be finite"),
    (dict(mu="abc"), "mu must be a number"),
])
def test_non_finite_numbers(value, name):
    kw = dict(value)
    ar = kw.pop("ar", 6.0)
    with pytest.raises(TaskError, match=name):
        rect_task(ar, **kw)


@pytest.mark.parametrize("kw, message", [
    (dict(x_tip=(1.0, -1.0)), r"x_tip bounds are inverted: lo=1.0 > hi=-1.0"),
    (dict(y_tip=(5.0, 0.0)), r"y_tip bounds are inverted"),
    (dict(theta=(0.05, -0.05)), r"theta bounds are inverted"),
    (dict(x_tip=-1.0), r"x_tip bounds are inverted"),                 # scalar −v → (1, −1)
    (dict(theta=(0.1, 0.1)), r"theta bounds are empty"),
    (dict(y_tip=0.0), r"y_tip bounds are empty"),
    (dict(x_tip=0.0), r"x_tip bounds are empty"),
    (dict(x_tip=(np.nan, 1.0)), r"x_tip\[0\] must be finite"),
    (dict(y_tip=math.inf), r"y_tip must be finite"),
    (dict(theta=(0, 1, 2)), r"theta must be a scalar or a \(lo, hi\) pair"),
    (dict(theta=2.0), r"theta bounds must lie within ±π/2"),
])
def test_bad_bounds(kw, message):
    with pytest.raises(TaskError, match=message):
        Bounds(**kw)


def test_bounds_must_be_bounds():
    with pytest.raises(TaskError, match="bounds must be a Bounds"):
        rect_task(6.0, bounds=(1, 2))


@pytest.mark.parametrize("shape", ["hexagon", "Rect", ""])
def test_unknown_shape(shape):
    with pytest.raises(TaskError, match=r"shape must be one of rect, tri, stake"):
        make_task(shape, 3.0)


def test_other_builder_parameters():
    with pytest.raises(TaskError, match="clearance must be ≥ 0"):
        rect_task(6.0, clearance=-0.1)
    with pytest.raises(TaskError, match="chamfer_half_width must exceed the mouth half-width"):
        rect_task(6.0, chamfer_half_width=0.5)
    with pytest.raises(TaskError, match="stake_tip must be > 0"):
        stake_task(6.0, stake_tip=0.0)
    with pytest.raises(TaskError, match="margin_min must be ≥ 0"):
        rect_task(6.0, margin_min=-0.01)


def test_task_error_is_a_value_error():
    assert issubclass(TaskError, ValueError)


# ---------------------------------------------------------------------------
# Penetration agrees with shapely
# ---------------------------------------------------------------------------
def _overlap(task, q):
    F = Polygon(task.fixed)
    return np.array([Polygon(p).intersection(F).area for p in peg_world(task, q)])


@pytest.mark.parametrize("shape, ar", [("rect", 6.0), ("rect", 1.0), ("tri", 3.0),
                                       ("stake", 6.0), ("stake", 2.0)])
def test_penetration_sign_matches_overlap_area(shape, ar):
    task = make_task(shape, ar)
    rng = np.random.default_rng([len(shape), int(10 * ar)])
    n = 1500
    q = np.stack([rng.uniform(-1.2, 1.2, n), rng.uniform(-0.6, ar + 2.5, n),
                  rng.uniform(-0.35, 0.35, n)], -1)
    depth = penetration_depth(task, q)
    area = _overlap(task, q)
    clear = np.abs(depth) > 1e-6                       # away from the touching band
    assert clear.mean() > 0.95
    pos, neg = (depth > 0) & clear, (depth < 0) & clear
    assert pos.sum() > 50 and neg.sum() > 50           # both kinds are exercised
    np.testing.assert_array_equal(area[clear] > 1e-9, depth[clear] > 0)
    assert np.all(area[neg] < 1e-12)


@pytest.mark.parametrize("shape, state", [("rect", "E3-V3"), ("rect", "V4-E2"), ("rect", "E7-V4"),
                                          ("tri", "E5-V3"), ("tri", "V4-E2"), ("stake", "E8-V3")])
def test_contact_configurations_touch(shape, state):
    """At a contact configuration the parts touch: depth ≥ 0 (to rounding), and where
    shapely finds no overlap the depth is 0, not a gap."""
    task = make_task(shape, 6.0 if shape != "tri" else 3.0)
    (c,) = parse_state(task, state)
    rng = np.random.default_rng(17)
    ln = edge_length(task, c)
    q = single_config(task, state, rng.uniform(0.05, 0.95, 200) * ln, rng.uniform(-0.087, 0.087, 200))
    d = penetration_depth(task, q)
    a = _overlap(task, q)
    assert np.all(d >= -1e-9)
    free = a < 1e-12
    assert free.sum() > 5
    np.testing.assert_allclose(d[free], 0.0, atol=1e-9)


def test_penetration_vectorised_shape():
    task = rect_task(6.0)
    q = np.zeros((3, 4, 3))
    q[..., 1] = 2.0
    assert penetration_depth(task, q).shape == (3, 4)


# ---------------------------------------------------------------------------
# Area moments against quadrature
# ---------------------------------------------------------------------------
def _random_convex(rng):
    pts = rng.normal(size=(12, 2)) * rng.uniform(0.5, 3, 2)
    hull = ConvexHull(pts)
    return pts[hull.vertices]                          # counter-clockwise in 2-D


def _polys():
    rng = np.random.default_rng(18)
    out = [make_task(s, ar).peg for s in ("rect", "tri", "stake") for ar in (0.5, 2.0, 6.0, 12.0)]
    return out + [_random_convex(rng) for _ in range(6)]


@pytest.mark.parametrize("poly", _polys())
def test_area_centroid_polar_moment(poly):
    A = quad_area(poly)
    assert polygon_area(poly) == pytest.approx(A, rel=1e-12)
    assert polygon_area(poly[::-1]) == pytest.approx(-A, rel=1e-12)
    assert A == pytest.approx(Polygon(poly).area, rel=1e-12)
    g = np.array([integrate(poly, lambda p: p[:, 0]), integrate(poly, lambda p: p[:, 1])]) / A
    np.testing.assert_allclose(polygon_centroid(poly), g, atol=1e-12 * (1 + np.abs(g).max()))
    rho2 = integrate(poly, lambda p: (p[:, 0] - g[0]) ** 2 + (p[:, 1] - g[1]) ** 2) / A
    assert polar_moment(poly) == pytest.approx(rho2, rel=1e-11)
    # moments are properties of the region, not of the starting vertex
    assert polar_moment(np.roll(poly, 2, 0)) == pytest.approx(rho2, rel=1e-11)


def test_parameters_of_a_thesis_task_describe_its_polygons():
    """issue 18 item 4: one source of truth; a custom shape's aspect_ratio is its length."""
    from admlib.geometry import max_aspect_ratio
    from admlib.taskfile import check_parameters
    for shape in ("rect", "tri", "stake"):
        for ar in (0.2, 3.0, 20.0):
            t = make_task(shape, ar)
            assert check_parameters(Task.from_json(t.to_json())).aspect_ratio == ar
    t = stake_task(6)
    with pytest.raises(TaskError, match=r"peg is not the stake peg of its aspect_ratio and "
                                        r"stake_tip"):
        check_parameters(t.replace(stake_tip=2.0))
    hexagon = custom_task([[0.5, 0], [-0.5, 0], [-0.5, -2.5], [0, -3], [0.5, -2.5]],
                          rect_task(3).fixed, name="hexagon")
    assert check_parameters(hexagon) is hexagon
    with pytest.raises(TaskError, match=r"aspect_ratio 2\.5 does not match the peg: its tip "
                                        r"lies 3 W below"):
        Task.from_json({**hexagon.to_json(), "aspect_ratio": 2.5})
    # the upper AR limit: the highest start must put the tip above the rim
    assert max_aspect_ratio(rect_task(6)) == pytest.approx(24.5 - 1.95, abs=1e-12)
    assert make_task("rect", 22.5).length == 22.5
    with pytest.raises(TaskError, match=r"aspect_ratio 22\.6 is too long for the bounds"):
        make_task("rect", 22.6)
    assert rect_task(30, bounds=Bounds(y_tip=40.0)).length == 30.0


def test_triangles_follow_the_fixed_polygon_of_a_replaced_task():
    """A task made by dataclasses.replace shares its cache dict with the original: its
    triangles (and so its penetration depths) are keyed by the fixed polygon, so a wider
    hole gets its own, as a fresh task does (the old key "tri" returned the original's)."""
    import dataclasses
    task = rect_task(6)
    wide = rect_task(6, clearance=0.4)
    q = np.array([[0.0, 0.0, 0.0], [0.15, 1.0, 0.0], [0.0, 2.0, 0.02]])
    assert np.all(penetration_depth(task, q[1:]) > 0)          # fills the cache
    shared = dataclasses.replace(task, fixed=wide.fixed)
    assert shared._cache is task._cache
    area = sum(abs(polygon_area(t)) for t in shared.triangles)
    assert area == pytest.approx(abs(polygon_area(wide.fixed)), rel=1e-12)
    np.testing.assert_array_equal(penetration_depth(shared, q), penetration_depth(wide, q))
    assert np.all(penetration_depth(shared, q) <= 0)
