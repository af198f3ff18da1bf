"""The velocity metric, mean distance, ideal twist and RMS misalignment (docs/theory.md §6–§7),
checked against direct quadrature of their defining integrals (see conftest.py)."""
from __future__ import annotations

import numpy as np
import pytest
from shapely.geometry import Polygon

from admlib.geometry import make_task, rot2, triangulate
from admlib.metric import ideal_twist, mean_distance, rms_misalignment, velocity_metric
from admlib.screws import twist_at
from conftest import fan_triangles, integrate, quad_area, quad_mean_distance, quad_vm

SHAPES = ("rect", "tri", "stake")
ARS = (0.5, 2.0, 6.0, 12.0)
PEGS = [(s, ar) for s in SHAPES for ar in ARS]


def _area2(t):
    (ax, ay), (bx, by) = t[1] - t[0], t[2] - t[0]
    return abs(ax * by - ay * bx)


def _peg(shape, ar):
    return make_task(shape, ar).peg


def _inside_point(poly, rng):
    """A uniformly random point strictly inside a convex polygon."""
    tris = fan_triangles(poly)
    areas = np.array([_area2(t) for t in tris])
    t = tris[rng.choice(len(tris), p=areas / areas.sum())]
    a, b = rng.uniform(0.02, 0.98, 2)
    if a + b > 0.98:
        a, b = 0.98 - b, 0.98 - a
    return t[0] + a * (t[1] - t[0]) + b * (t[2] - t[0])


def _pair_with_centre(c, dw, rng):
    """Two random twists whose difference spins at dw about body point c."""
    d = np.array([dw * c[1], -dw * c[0], dw])
    ti = rng.normal(size=3)
    return ti + d, ti


def _vm_cases():
    """≥ 60 twist pairs over 3 shapes × 4 AR: instant centres inside, just outside and
    far outside the body, and near-translations Δω/|Δv| ∈ {1e-9, 1e-6, 1e-4, 1e-3}."""
    rng = np.random.default_rng(20130601)
    cases = []
    for shape, ar in PEGS:
        peg = _peg(shape, ar)
        g = peg.mean(0)
        size = np.ptp(peg, 0).max()
        for _ in range(2):                                     # inside
            c = _inside_point(peg, rng)
            cases.append((shape, ar, "inside", *_pair_with_centre(c, rng.normal(), rng)))
        # just outside an edge: a vertex pushed outward by 1% of the size
        k = rng.integers(len(peg))
        c = peg[k] + 0.01 * size * (peg[k] - g) / np.hypot(*(peg[k] - g))
        cases.append((shape, ar, "near", *_pair_with_centre(c, rng.normal(), rng)))
        for _ in range(2):                                     # outside, 2–30 sizes away
            ang = rng.uniform(0, 2 * np.pi)
            c = g + size * rng.uniform(2, 30) * np.array([np.cos(ang), np.sin(ang)])
            cases.append((shape, ar, "outside", *_pair_with_centre(c, rng.normal(), rng)))
        for eps in (1e-9, 1e-6, 1e-4, 1e-3):                   # Δω → 0
            dv = rng.normal(size=2)
            dw = eps * np.hypot(*dv) * rng.choice([-1.0, 1.0])
            ti = rng.normal(size=3)
            cases.append((shape, ar, f"dw{eps:g}", ti + np.array([*dv, dw]), ti))
    return cases


VM_CASES = _vm_cases()


def test_enough_vm_cases():
    kinds = {c[2] for c in VM_CASES}
    assert len(VM_CASES) >= 60
    assert {"inside", "near", "outside", "dw1e-09", "dw1e-06", "dw0.001"} <= kinds
    assert {c[0] for c in VM_CASES} == set(SHAPES)


@pytest.mark.parametrize("shape, ar, kind, t, ti", VM_CASES,
                         ids=[f"{c[0]}-{c[1]:g}-{c[2]}-{i}" for i, c in enumerate(VM_CASES)])
def test_vm_matches_quadrature(shape, ar, kind, t, ti):
    peg = _peg(shape, ar)
    ref = quad_vm(t, ti, peg)
    got = float(velocity_metric(t, ti, peg))
    # the contract asks for 1e-3; the exact formula should do far better
    assert got == pytest.approx(ref, rel=1e-7)


def test_vm_monte_carlo():
    """A plain Monte Carlo estimate, as a check on the quadrature reference itself."""
    rng = np.random.default_rng(7)
    peg = _peg("stake", 6.0)
    tris = fan_triangles(peg)
    areas = np.array([_area2(t) for t in tris])
    n = 400_000
    k = rng.choice(len(tris), size=n, p=areas / areas.sum())
    a, b = rng.uniform(size=(2, n))
    flip = a + b > 1
    a, b = np.where(flip, 1 - a, a), np.where(flip, 1 - b, b)
    p = tris[k, 0] + a[:, None] * (tris[k, 1] - tris[k, 0]) + b[:, None] * (tris[k, 2] - tris[k, 0])
    for t, ti in [([0.3, -1.0, 0.2], [0.0, -1.0, 0.0]), ([1.0, 0.5, -0.7], [0.2, 0.1, 0.4])]:
        d = np.subtract(t, ti)
        sp = np.hypot(d[0] - d[2] * p[:, 1], d[1] + d[2] * p[:, 0])
        est, se = sp.mean(), sp.std() / np.sqrt(n)
        got = float(velocity_metric(t, ti, peg))
        assert abs(got - est) < 5 * se
        assert got == pytest.approx(quad_vm(t, ti, peg), rel=1e-9)


def test_vm_symmetric_and_zero_only_for_equal_twists():
    rng = np.random.default_rng(1)
    for shape, ar in PEGS:
        peg = _peg(shape, ar)
        t, ti = rng.normal(size=(2, 50, 3))
        a = velocity_metric(t, ti, peg)
        b = velocity_metric(ti, t, peg)
        np.testing.assert_allclose(a, b, rtol=1e-14, atol=0)
        assert np.all(velocity_metric(t, t, peg) == 0.0)
        assert np.all(a > 0)
        # distinct twists differing only by a tiny amount still give Vm > 0
        for d in ([1e-10, 0, 0], [0, 1e-10, 0], [0, 0, 1e-10]):
            assert np.all(velocity_metric(t + np.array(d), t, peg) > 0)


def test_vm_independent_of_reference_point():
    """Re-express the body about another point p: polygon shifted by −p, twists at p."""
    rng = np.random.default_rng(2)
    for shape, ar in PEGS:
        peg = _peg(shape, ar)
        t, ti = rng.normal(size=(2, 40, 3))
        for p in (np.array([0.0, -ar]), rng.normal(size=2) * 3, np.array([25.0, 40.0])):
            a = velocity_metric(t, ti, peg)
            b = velocity_metric(twist_at(t, p), twist_at(ti, p), peg - p)
            np.testing.assert_allclose(a, b, rtol=1e-9)


def test_vm_is_vectorised_consistently():
    rng = np.random.default_rng(3)
    peg = _peg("rect", 6.0)
    t = rng.normal(size=(4, 7, 3))
    ti = rng.normal(size=(7, 3))
    t[0, 0, 2] = ti[0, 2] + 1e-9                 # mix a near-translation into the batch
    full = velocity_metric(t, ti, peg)
    assert full.shape == (4, 7)
    for c in range(4):
        for k in range(7):
            assert full[c, k] == pytest.approx(float(velocity_metric(t[c, k], ti[k], peg)),
                                               rel=1e-13)


def test_vm_pure_translation_and_clockwise_polygon():
    peg = _peg("tri", 3.0)
    assert float(velocity_metric([0.3, -0.4, 0.0], [0.0, 0.0, 0.0], peg)) == pytest.approx(0.5)
    t, ti = [0.1, -1.0, 0.3], [0.0, -1.0, -0.1]
    assert float(velocity_metric(t, ti, peg[::-1])) == pytest.approx(
        float(velocity_metric(t, ti, peg)), rel=1e-13)


# ---------------------------------------------------------------------------
# Mean distance r̄(c)
# ---------------------------------------------------------------------------
def _special_points(peg, rng):
    """Inside, outside, on an edge (interior), at each vertex."""
    g = peg.mean(0)
    n = len(peg)
    pts = [("inside", _inside_point(peg, rng)), ("centroid-ish", g),
           ("outside-near", peg[0] + 0.3 * (peg[0] - g)),
           ("outside-far", g + np.array([40.0, -25.0]))]
    for k in range(n):
        lam = rng.uniform(0.1, 0.9)
        pts.append((f"edge{k + 1}", peg[k] + lam * (peg[(k + 1) % n] - peg[k])))
        pts.append((f"vertex{k + 1}", peg[k].copy()))
        # on the edge's line but beyond its end (h = 0 for that edge)
        pts.append((f"line{k + 1}", peg[k] + 1.5 * (peg[(k + 1) % n] - peg[k])))
    return pts


@pytest.mark.parametrize("shape, ar", PEGS)
def test_mean_distance_matches_quadrature(shape, ar):
    rng = np.random.default_rng(int(ar * 10) + 100 * SHAPES.index(shape))
    peg = _peg(shape, ar)
    for name, c in _special_points(peg, rng):
        ref = quad_mean_distance(peg, c)
        got = float(mean_distance(peg, c))
        assert got == pytest.approx(ref, rel=1e-9), name


def test_mean_distance_vectorised():
    rng = np.random.default_rng(4)
    peg = _peg("stake", 12.0)
    c = rng.normal(size=(3, 5, 2)) * 4
    got = mean_distance(peg, c)
    assert got.shape == (3, 5)
    np.testing.assert_allclose(got.ravel(), [quad_mean_distance(peg, x) for x in c.reshape(-1, 2)],
                               rtol=1e-9)


def test_mean_distance_nonconvex_polygon():
    """The fan formula holds for any simple polygon: the chamfered fixed part (clockwise)."""
    rng = np.random.default_rng(5)
    for shape in SHAPES:
        fixed = make_task(shape, 4.0).fixed
        tris = triangulate(fixed)
        assert quad_area(fixed, tris) == pytest.approx(Polygon(fixed).area, rel=1e-12)
        for c in [rng.uniform(-4, 4, 2) for _ in range(4)] + [fixed[3], fixed[4], (fixed[3] + fixed[4]) / 2]:
            ref = quad_mean_distance(fixed, c, triangles=tris)
            assert float(mean_distance(fixed, c)) == pytest.approx(ref, rel=1e-9)


# ---------------------------------------------------------------------------
# Ideal twist and RMS misalignment
# ---------------------------------------------------------------------------
def _random_q(rng, n):
    return np.stack([rng.uniform(-1.5, 1.5, n), rng.uniform(0.2, 10, n),
                     rng.uniform(-np.pi / 36, np.pi / 36, n)], -1)


@pytest.mark.parametrize("shape", SHAPES)
def test_ideal_twist_moves_centroid_home(shape):
    """World centroid velocity is the unit vector toward G*, and ω = −θ/τ."""
    rng = np.random.default_rng(6)
    task = make_task(shape, 6.0)
    peg = task.peg
    area = quad_area(peg)
    g = np.array([integrate(peg, lambda p: p[:, 0]), integrate(peg, lambda p: p[:, 1])]) / area
    q = _random_q(rng, 20)
    ti = ideal_twist(task, q)
    for qk, t in zip(q, ti):
        R = rot2(qk[2])
        G = R @ g + qk[:2]
        vg = R @ (t[:2] + t[2] * np.array([-g[1], g[0]]))      # world velocity of G
        tau = np.hypot(*(g - G))
        np.testing.assert_allclose(vg, (g - G) / tau, atol=1e-12)
        assert t[2] == pytest.approx(-qk[2] / tau, rel=1e-12, abs=1e-15)
    with pytest.raises(ValueError, match="undefined at the assembled centroid"):
        ideal_twist(task, [0.0, 0.0, 0.0])


@pytest.mark.parametrize("shape", SHAPES)
def test_rms_misalignment_matches_quadrature(shape):
    """e = mean over the area of |R·p + x − p|²."""
    rng = np.random.default_rng(8)
    task = make_task(shape, 6.0)
    peg = task.peg
    area = quad_area(peg)
    q = _random_q(rng, 10)
    got = rms_misalignment(task, q)
    for qk, e in zip(q, got):
        R = rot2(qk[2])

        def sq(p):
            d = p @ R.T + qk[:2] - p
            return np.sum(d * d, -1)

        assert e == pytest.approx(np.sqrt(integrate(peg, sq) / area), rel=1e-10)


@pytest.mark.parametrize("shape, ar", PEGS)
def test_vm_across_the_expansion_switch(shape, ar):
    """Near-translations straddling the switch between the second-order expansion and
    the fan formula (|Δω|·R ≈ 1e-3·|Δv_G|) agree with quadrature on both sides."""
    rng = np.random.default_rng(9)
    peg = _peg(shape, ar)
    g = np.array([integrate(peg, lambda p: p[:, 0]), integrate(peg, lambda p: p[:, 1])]) / quad_area(peg)
    R = np.hypot(*(peg - g).T).max()
    for ratio in (0.5e-3, 0.999e-3, 1.001e-3, 2e-3, 1e-2):
        ti = rng.normal(size=3)
        vg = rng.normal(size=2)
        dw = ratio * np.hypot(*vg) / R
        dv = vg - dw * np.array([-g[1], g[0]])       # so the difference moves G at vg
        t = ti + np.array([*dv, dw])
        assert float(velocity_metric(t, ti, peg)) == pytest.approx(quad_vm(t, ti, peg), rel=1e-9)
