"""Error reduction (docs/theory.md §6): the margin against finite differences of a rigid motion."""
from __future__ import annotations

import numpy as np
import pytest
from scipy.linalg import expm

from admlib.configs import ConfigSet, edge_length, parse_state, single_config, two_point_config
from admlib.geometry import make_task, rect_task
from admlib.motion import resolve_motion
from admlib.reduction import constraint_margins, margin, vertex_velocities
from admlib.screws import admittance_from_params

SHAPES = [("rect", 6.0), ("rect", 0.5), ("tri", 3.0), ("stake", 6.0), ("stake", 12.0)]


def _pose(q):
    """SE(2) homogeneous matrix of configuration q = (x, y, θ)."""
    c, s = np.cos(q[2]), np.sin(q[2])
    return np.array([[c, -s, q[0]], [s, c, q[1]], [0.0, 0.0, 1.0]])


def _hat(t):
    return np.array([[0.0, -t[2], t[0]], [t[2], 0.0, t[1]], [0.0, 0.0, 0.0]])


def _vertex_world(peg, g):
    return (g[:2, :2] @ peg.T).T + g[:2, 2]


def _fd_rates(peg, q, t, dt=1e-6):
    """−d/dt |r_k(t) − r_k*| by a central difference, moving the peg rigidly by the body
    twist t (the exact exponential g(dt) = g·exp(dt·t^)), and the vertex velocities."""
    g = _pose(q)
    gp, gm = g @ expm(dt * _hat(t)), g @ expm(-dt * _hat(t))
    rp, rm = _vertex_world(peg, gp), _vertex_world(peg, gm)
    dist = lambda r: np.hypot(*(r - peg).T)
    return -(dist(rp) - dist(rm)) / (2 * dt), (rp - rm) / (2 * dt)


def _random_q(rng, n):
    return np.stack([rng.uniform(-1.87, 1.87, n), rng.uniform(0.2, 12.0, n),
                     rng.uniform(-np.pi / 36, np.pi / 36, n)], -1)


@pytest.mark.parametrize("shape, ar", SHAPES)
def test_margin_matches_finite_differences(shape, ar):
    rng = np.random.default_rng([int(10 * ar), len(shape)])
    peg = make_task(shape, ar).peg
    K, C = 15, 4
    q = _random_q(rng, K)
    t = rng.normal(size=(C, K, 3))
    t[0] = [0.0, -1.0, 0.0]                                    # the nominal twist too
    m = margin(peg, q, t)
    assert m.shape == (C, K)
    vv = vertex_velocities(peg, q, t)
    for c in range(C):
        for k in range(K):
            rates, vel = _fd_rates(peg, q[k], t[c, k])
            # each vertex's term: the margin of a one-vertex "peg"
            per = np.array([float(margin(peg[[j]], q[k], t[c, k])) for j in range(len(peg))])
            np.testing.assert_allclose(per, rates, rtol=1e-6, atol=1e-7)
            assert m[c, k] == pytest.approx(rates.min(), rel=1e-6, abs=1e-7)
            assert m[c, k] == per.min()
            np.testing.assert_allclose(vv[c, k], vel, rtol=1e-6, atol=1e-7)


def test_margin_of_pure_motions():
    """Straight down from above home: every vertex closes at the speed of the motion."""
    rng = np.random.default_rng(40)
    peg = rect_task(6.0).peg
    q = np.stack([np.zeros(10), rng.uniform(0.5, 10, 10), np.zeros(10)], -1)
    speed = rng.uniform(0.1, 3, 10)
    t = np.stack([np.zeros(10), -speed, np.zeros(10)], -1)
    np.testing.assert_allclose(margin(peg, q, t), speed, rtol=1e-14)
    np.testing.assert_allclose(margin(peg, q, -t), -speed, rtol=1e-14)
    # moving sideways from straight above: every vertex's distance is stationary
    np.testing.assert_allclose(margin(peg, q, np.array([1.0, 0.0, 0.0])), 0.0, atol=1e-14)


def test_vertex_at_home_is_skipped():
    """Rotate the peg about its own vertex V1: V1 is home and takes no part in m."""
    rng = np.random.default_rng(41)
    peg = make_task("stake", 6.0).peg
    th = 0.05
    R = np.array([[np.cos(th), -np.sin(th)], [np.sin(th), np.cos(th)]])
    p = peg[0] - R @ peg[0]
    q = np.array([p[0], p[1], th])
    for t in rng.normal(size=(20, 3)):
        rates, _ = _fd_rates(peg, q, t)
        assert float(margin(peg, q, t)) == pytest.approx(rates[1:].min(), rel=1e-6, abs=1e-7)
    # with V1 pulled far away by the twist, m still ignores it
    t = np.array([0.0, 0.0, -1.0])
    assert np.isfinite(float(margin(peg, q, t)))
    # all vertices home: nothing to reduce
    assert float(margin(peg, [0.0, 0.0, 0.0], [0.0, -1.0, 0.0])) == np.inf


def test_guaranteed_decrease_of_the_largest_misalignment():
    """docs/theory.md §6: with margin m, max_k |r_k − r_k*| falls at least at rate m."""
    rng = np.random.default_rng(42)
    peg = make_task("tri", 3.0).peg
    for q, t in zip(_random_q(rng, 50), rng.normal(size=(50, 3))):
        m = float(margin(peg, q, t))
        dt = 1e-6
        g = _pose(q)
        worst = lambda gg: np.hypot(*(_vertex_world(peg, gg) - peg).T).max()
        rate = -(worst(g @ expm(dt * _hat(t))) - worst(g)) / dt
        assert rate >= m - 1e-5


# ---------------------------------------------------------------------------
# Guidance over the friction corners
# ---------------------------------------------------------------------------
def _configs(task, rng):
    ids, qs = [], []
    for s in ("V4-E2", "V7-E4", "E3-V3", "E4-V3", "E6-V4", "E7-V4"):
        (c,) = parse_state(task, s)
        qs.append(single_config(task, s, rng.uniform(0, edge_length(task, c), 20),
                                rng.uniform(-0.087, 0.087, 20)))
        ids += [s] * 20
    for s, lo, hi in (("V4-E2 E6-V4", 0.02, 0.087), ("V7-E4 E4-V3", -0.087, -0.02)):
        q, _ = two_point_config(task, s, rng.uniform(lo, hi, 20))
        qs.append(q)
        ids += [s] * 20
    return ConfigSet.from_ids(task, ids, np.concatenate(qs))


@pytest.mark.parametrize("mu", [0.0, 0.3, 0.7])
def test_constraint_margins_is_worst_over_independent_corners(mu):
    """The optimiser's constraint function against an enumeration written here: every
    μ' ∈ {0, μ} per contact, on a set mixing one- and two-contact rows, plus a row whose
    nominal sliding ties (w_t·t0 = 0), where both friction signs must be tried."""
    rng = np.random.default_rng(43)
    task = rect_task(6.0, mu)
    cs = _configs(task, rng)
    # a tie: the flat floor of the hole under the peg tip (E-V with a horizontal edge)
    tie = ConfigSet.from_ids(task, ["V7-E4 E4-V3"], two_point_config(task, "V7-E4 E4-V3", [-0.05])[0])
    cs = ConfigSet.concat([cs, tie])
    A = admittance_from_params(rng.normal(size=(10, 5)) * 0.8)
    ms, valid_lib = constraint_margins(A, task, cs, mu)
    got = ms.min(0)
    worst = np.full((10, len(cs)), np.inf)
    valid = np.ones((10, len(cs)), bool)
    for m1 in {0.0, mu}:
        for m2 in {0.0, mu}:
            mm = np.stack([np.full(len(cs), m1), np.where(cs.nc == 2, m2, m1)], -1)
            mot = resolve_motion(A, cs.wn, cs.wt, cs.nc, task.t0, mm)
            worst = np.minimum(worst, np.where(mot.valid, margin(task.peg, cs.q, mot.t), -np.inf))
            valid &= mot.valid
    np.testing.assert_array_equal(valid_lib, valid)
    np.testing.assert_allclose(got, worst, rtol=1e-12, atol=1e-14)
    assert np.all(got[~valid] == -np.inf)
    guided = valid & (worst >= 0.01)
    assert 0 < guided.sum() < guided.size
    assert set(cs.nc.tolist()) == {1, 2}


def test_constraint_margins_sign_tie_tries_both_signs():
    """A single contact whose nominal motion does not slide (w_t·t0 = 0): with friction,
    either sign may hold; the library's motion must equal the consistent one, checked
    here by testing both signs by hand."""
    from admlib.motion import contact_wrenches
    task = rect_task(6.0, 0.5)
    wn, wt = contact_wrenches(np.array([[0.5, -6.0]]), np.array([[0.0, 1.0]]))  # floor under a corner
    assert abs(wt[0] @ task.t0) < 1e-15
    A = admittance_from_params(np.array([[0.3, -0.2, 0.5, 0.1, -0.3]]))
    mot = resolve_motion(A, wn[:, None], wt[:, None], [1], task.t0, 0.5)
    n_ok = 0
    for s in (1.0, -1.0):
        w = wn[0] + 0.5 * s * wt[0]
        phi = -(wn[0] @ task.t0) / (wn[0] @ A[0] @ w)
        t = task.t0 + phi * (A[0] @ w)
        if phi > 0 and -s * (wt[0] @ t) > 0:
            n_ok += 1
            t_ok = t
    assert mot.valid[0, 0] == (n_ok == 1)
    if n_ok == 1:
        np.testing.assert_allclose(mot.t[0, 0], t_ok, atol=1e-12)
