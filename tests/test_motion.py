"""The contact-maintaining motion (docs/theory.md §5) against an independent scalar reference,
physical identities and the frictionless LCP's unique solution (by NNLS)."""
from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import nnls

from admlib.configs import ConfigSet, edge_length, parse_state, single_config, two_point_config
from admlib.geometry import make_task, rect_task
from admlib.motion import (MODE_BOTH, MODE_FAIL, MODE_FREE, MODE_JAM, MODE_ONE,
                           MODE_STICK_ONE, MODE_STICK_TWO, MODE_TWO, contact_wrenches,
                           friction_corners, resolve_coulomb, resolve_motion)
from admlib.screws import admittance_from_params

T0 = np.array([0.0, -1.0, 0.0])
TIE = 1e-12
NAMES = {"free": MODE_FREE, "one": MODE_ONE, "two": MODE_TWO, "both": MODE_BOTH}


# ---------------------------------------------------------------------------
# A scalar reference, written from docs/theory.md §5 (one configuration, one A, plain loops)
# ---------------------------------------------------------------------------
def _signs(wt, t0, mu):
    """Friction signs to try: s = −sign(w_t·t0), both at a tie; one (irrelevant) if μ' = 0."""
    if mu == 0:
        return [1.0]
    d = float(wt @ t0)
    return [1.0, -1.0] if abs(d) <= TIE else [-np.sign(d)]


def _slides_as_assumed(s, wt, t, mu):
    """Friction s·μ'·w_t opposes the actual sliding (w_t·t of sign −s), or μ' = 0."""
    return mu == 0 or s * float(wt @ t) < 0


def reference_modes(A, wn, wt, nc, t0, mu):
    """Every consistent (mode, t, φ) of one configuration."""
    out = []
    if nc == 1:
        if wn[0] @ t0 >= 0:
            return [("free", t0.copy(), (0.0, 0.0))]
        for s in _signs(wt[0], t0, mu[0]):
            w = wn[0] + mu[0] * s * wt[0]
            phi = -(wn[0] @ t0) / (wn[0] @ A @ w)
            t = t0 + A @ w * phi
            if phi > 0 and _slides_as_assumed(s, wt[0], t, mu[0]):
                out.append(("one", t, (phi, 0.0)))
        return out
    if wn[0] @ t0 >= 0 and wn[1] @ t0 >= 0:
        out.append(("free", t0.copy(), (0.0, 0.0)))
    for i, name in ((0, "one"), (1, "two")):
        o = 1 - i
        for s in _signs(wt[i], t0, mu[i]):
            w = wn[i] + mu[i] * s * wt[i]
            phi = -(wn[i] @ t0) / (wn[i] @ A @ w)
            t = t0 + A @ w * phi
            if phi > 0 and _slides_as_assumed(s, wt[i], t, mu[i]) and wn[o] @ t > 0:
                out.append((name, t, (phi, 0.0) if i == 0 else (0.0, phi)))
    for s1 in _signs(wt[0], t0, mu[0]):
        for s2 in _signs(wt[1], t0, mu[1]):
            W = np.stack([wn[0] + mu[0] * s1 * wt[0], wn[1] + mu[1] * s2 * wt[1]], 1)
            phi = np.linalg.solve(wn @ A @ W, -(wn @ t0))
            t = t0 + A @ W @ phi
            if (np.all(phi > 0) and _slides_as_assumed(s1, wt[0], t, mu[0])
                    and _slides_as_assumed(s2, wt[1], t, mu[1])):
                out.append(("both", t, tuple(phi)))
    return out


def _random_A(rng, n):
    return admittance_from_params(rng.normal(size=(n, 5)) * np.array([1.0, 0.8, 1.0, 1.0, 0.8]))


def _random_contacts(rng, K, two=True):
    """K configurations of random body points (peg-sized) and random unit normals."""
    pts = rng.normal(size=(K, 2, 2)) * np.array([0.5, 3.0]) - np.array([0.0, 3.0])
    ang = rng.uniform(0, 2 * np.pi, (K, 2))
    n = np.stack([np.cos(ang), np.sin(ang)], -1)
    wn, wt = contact_wrenches(pts, n)
    nc = rng.integers(1, 3, K) if two else np.ones(K, int)
    return wn, wt, nc


# ---------------------------------------------------------------------------
def test_matches_scalar_reference_with_friction():
    rng = np.random.default_rng(30)
    A = _random_A(rng, 6)
    wn, wt, nc = _random_contacts(rng, 500)
    mu = rng.choice([0.0, 0.3, 0.8], size=(500, 2))
    m = resolve_motion(A, wn, wt, nc, T0, mu)
    assert m.t.shape == (6, 500, 3) and m.valid.shape == m.mode.shape == (6, 500)
    seen = set()
    for c in range(6):
        for k in range(500):
            ref = reference_modes(A[c], wn[k], wt[k], nc[k], T0, mu[k])
            ok = len(ref) == 1
            assert m.valid[c, k] == ok, (c, k, ref)
            if ok:
                name, t, phi = ref[0]
                seen.add((int(nc[k]), name))
                assert m.mode[c, k] == NAMES[name]
                np.testing.assert_allclose(m.t[c, k], t, atol=1e-10)
                np.testing.assert_allclose(m.phi[c, k], phi, rtol=1e-9, atol=1e-12)
            else:
                seen.add((int(nc[k]), "fail"))
                assert m.mode[c, k] == MODE_FAIL
    # every branch is exercised
    assert seen == {(1, "free"), (1, "one"), (1, "fail"), (2, "free"), (2, "one"),
                    (2, "two"), (2, "both"), (2, "fail")}


def test_friction_sign_ties_try_both_signs():
    """A floor contact straight under the tip: w_t·t0 = 0, so both friction signs are
    tried.  Off the axis the moment picks one; on it neither slides consistently."""
    A = admittance_from_params([0.1, -0.3, 0.2, -0.4, -1.0])
    for x in (0.0, 0.3, -0.3):
        wn, wt = contact_wrenches([[[x, -6.0]]], [[[0.0, 1.0]]])
        assert wt[0, 0] @ T0 == 0
        for mu in (0.0, 0.5):
            m = resolve_motion(A, wn, wt, [1], T0, mu)
            ref = reference_modes(A, wn[0], wt[0], 1, T0, [mu, mu])
            assert m.valid[0, 0] == (len(ref) == 1)
            if len(ref) == 1:
                np.testing.assert_allclose(m.t[0, 0], ref[0][1], atol=1e-12)


# ---------------------------------------------------------------------------
# Identities
# ---------------------------------------------------------------------------
@pytest.mark.parametrize("k", [1e-3, 0.37, 5.3, 1e4])
def test_scaling_A_leaves_motion_unchanged(k):
    rng = np.random.default_rng(31)
    A = _random_A(rng, 8)
    wn, wt, nc = _random_contacts(rng, 600)
    mu = rng.choice([0.0, 0.2, 0.7], size=(600, 2))
    m1 = resolve_motion(A, wn, wt, nc, T0, mu)
    m2 = resolve_motion(k * A, wn, wt, nc, T0, mu)
    np.testing.assert_array_equal(m1.valid, m2.valid)
    np.testing.assert_array_equal(m1.mode, m2.mode)
    np.testing.assert_allclose(m2.t, m1.t, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(k * m2.phi, m1.phi, rtol=1e-9, atol=1e-12)
    assert 0.2 < m1.valid.mean() < 0.98


def test_single_contact_held_motion():
    """A held contact keeps w_n·t = 0, and t = t0 + A·w·φ with φ > 0 and w = w_n + μ'·s·w_t,
    the friction opposing the sliding (Coulomb): s·(w_t·t) < 0 and sign(w_t·t) = sign(w_t·t0)."""
    rng = np.random.default_rng(32)
    A = _random_A(rng, 10)
    wn, wt, nc = _random_contacts(rng, 800, two=False)
    for mu in (0.0, 0.4):
        m = resolve_motion(A, wn[:, 0], wt[:, 0], nc, T0, mu)     # (K, 3) form
        loaded = wn[:, 0] @ T0 < 0
        held = m.valid & loaded[None]
        assert held.sum() > 500
        np.testing.assert_array_equal(m.mode[held], MODE_ONE)
        c, k = np.nonzero(held)
        t = m.t[c, k]
        phi = m.phi[c, k, 0]
        assert np.all(phi > 0)
        np.testing.assert_allclose(np.sum(wn[k, 0] * t, -1), 0, atol=1e-12)
        # recover the applied wrench per unit force from the control law
        w = np.linalg.solve(A[c], (t - T0)[..., None])[..., 0] / phi[:, None]
        ft = w - wn[k, 0]                         # the friction part, μ'·s·w_t
        np.testing.assert_allclose(ft, mu * np.sign(np.sum(ft * wt[k, 0], -1))[:, None] * wt[k, 0],
                                   atol=1e-9)
        if mu > 0:
            s = np.sign(np.sum(ft * wt[k, 0], -1))
            slide = np.sum(wt[k, 0] * t, -1)
            assert np.all(s * slide < 0)                                   # dissipative
            np.testing.assert_array_equal(np.sign(slide), np.sign(wt[k, 0] @ T0))
        # unloaded contacts move freely
        free = ~loaded
        np.testing.assert_array_equal(m.mode[:, free], MODE_FREE)
        assert np.all(m.valid[:, free])
        np.testing.assert_array_equal(m.t[:, free], np.broadcast_to(T0, m.t[:, free].shape))


def _nnls_lcp(A, N, t0):
    """Frictionless LCP by NNLS: min_{φ≥0} ½φᵀ(NᵀAN)φ + φᵀNᵀt0 = ½|Lᵀ(Nφ + A⁻¹t0)|² + const."""
    L = np.linalg.cholesky(A)
    B = L.T @ N
    b = -L.T @ np.linalg.solve(A, t0)
    phi, _ = nnls(B, b)
    return phi


def test_frictionless_lcp_has_exactly_one_mode():
    """Positive-definite A, frictionless, random two-contact wrenches: exactly one mode is
    consistent, and it is the complementary solution (found independently by NNLS)."""
    rng = np.random.default_rng(33)
    C, K = 12, 400
    A = _random_A(rng, C)
    wn, wt, _ = _random_contacts(rng, K)
    nc = np.full(K, 2)
    m = resolve_motion(A, wn, wt, nc, T0, 0.0)
    assert np.all(m.valid) and np.all(m.mode != MODE_FAIL)
    loads = (wn @ T0 < 0).sum(1)                               # loaded normals per row
    assert min(np.sum(loads == j) for j in (0, 1, 2)) > 50     # all three kinds present
    modes = set()
    for c in range(C):
        for k in range(K):
            N = wn[k].T                                           # 3×2
            phi = _nnls_lcp(A[c], N, T0)
            t = T0 + A[c] @ N @ phi
            gap = N.T @ t
            assert np.all(gap >= -1e-9) and np.all(np.abs(phi * gap) <= 1e-9)
            np.testing.assert_allclose(m.t[c, k], t, atol=1e-8)
            np.testing.assert_allclose(m.phi[c, k], phi, atol=1e-8)
            expect = {(False, False): MODE_FREE, (True, False): MODE_ONE,
                      (False, True): MODE_TWO, (True, True): MODE_BOTH}[tuple(phi > 1e-12)]
            assert m.mode[c, k] == expect
            modes.add(expect)
            assert len(reference_modes(A[c], wn[k], wt[k], 2, T0, [0.0, 0.0])) == 1
    assert modes == {MODE_FREE, MODE_ONE, MODE_TWO, MODE_BOTH}


@pytest.mark.parametrize("shape, ar, state", [("rect", 6.0, "V4-E2 E6-V4"),
                                              ("rect", 6.0, "V7-E4 E4-V3"),
                                              ("tri", 3.0, "V4-E2 E5-V3"),
                                              ("stake", 6.0, "V8-E4 E5-V3")])
def test_frictionless_lcp_unique_on_thesis_two_point_states(shape, ar, state):
    rng = np.random.default_rng(34)
    task = make_task(shape, ar)
    q, _ = two_point_config(task, state, np.linspace(-0.087, 0.087, 41))
    q = q[np.all(np.isfinite(q), 1)]
    cs = ConfigSet.from_ids(task, [state] * len(q), q)
    A = _random_A(rng, 20)
    m = resolve_motion(A, cs.wn, cs.wt, cs.nc, task.t0, 0.0)
    assert np.all(m.valid)
    for c in range(20):
        for k in range(len(q)):
            phi = _nnls_lcp(A[c], cs.wn[k].T, task.t0)
            np.testing.assert_allclose(m.t[c, k], task.t0 + A[c] @ cs.wn[k].T @ phi, atol=1e-8)


def test_contact_wrenches_are_forces_at_points():
    rng = np.random.default_rng(35)
    r = rng.normal(size=(50, 2))
    ang = rng.uniform(0, 2 * np.pi, 50)
    n = np.stack([np.cos(ang), np.sin(ang)], -1)
    wn, wt = contact_wrenches(r, n)
    tang = np.stack([-n[:, 1], n[:, 0]], -1)                   # +90°
    np.testing.assert_allclose(wt[:, :2], tang, atol=1e-15)
    np.testing.assert_allclose(wn[:, 2], r[:, 0] * n[:, 1] - r[:, 1] * n[:, 0], atol=1e-14)
    np.testing.assert_allclose(wt[:, 2], r[:, 0] * tang[:, 1] - r[:, 1] * tang[:, 0], atol=1e-14)
    # a velocity-level check: the contact point's normal speed is w_n·t
    t = rng.normal(size=(50, 3))
    vp = t[:, :2] + t[:, 2:3] * np.stack([-r[:, 1], r[:, 0]], -1)
    np.testing.assert_allclose(np.sum(wn * t, -1), np.sum(n * vp, -1), atol=1e-13)


# ---------------------------------------------------------------------------
# Friction corners
# ---------------------------------------------------------------------------
def test_friction_corners():
    nc = np.array([1, 2, 2, 1])
    cs = friction_corners(0.4, nc)
    assert len(cs) == 4 and all(c.shape == (4, 2) for c in cs)
    pairs = {tuple(c[1]) for c in cs}
    assert pairs == {(0.0, 0.0), (0.4, 0.4), (0.0, 0.4), (0.4, 0.0)}
    for c in cs:                                   # single contacts: both slots equal
        assert c[0, 0] == c[0, 1] and c[3, 0] == c[3, 1]
    assert {c[0, 0] for c in cs} == {0.0, 0.4}


@pytest.mark.parametrize("nc", [1, 2])
def test_corners_are_exact_for_the_friction_range(nc):
    """docs/theory.md §5: valid at every corner μ' ∈ {0, μ} ⇒ valid for every μ' ∈ [0, μ]
    (checked here on a 7-point grid per contact)."""
    rng = np.random.default_rng(36 + nc)
    C, K, mu = 8, 1200, 0.6
    A = _random_A(rng, C)
    wn, wt, _ = _random_contacts(rng, K)
    ncv = np.full(K, nc)
    at_corners = np.ones((C, K), bool)
    for c in friction_corners(mu, ncv):
        at_corners &= resolve_motion(A, wn, wt, ncv, T0, c).valid
    assert at_corners.sum() > 500
    grid = np.linspace(0, mu, 7)
    inside = np.ones((C, K), bool)
    for m1 in grid:
        for m2 in (grid if nc == 2 else [m1]):
            mm = np.broadcast_to([m1, m2], (K, 2))
            inside &= resolve_motion(A, wn, wt, ncv, T0, mm).valid
    assert not np.any(at_corners & ~inside)


def test_input_forms_and_errors():
    rng = np.random.default_rng(37)
    A = _random_A(rng, 1)
    wn, wt, _ = _random_contacts(rng, 20, two=False)
    a = resolve_motion(A[0], wn[:, 0], wt[:, 0], 1, T0, 0.3)       # (3,3) and (K,3)
    b = resolve_motion(A, wn[:, :1], wt[:, :1], np.ones(20, int), T0, np.full(20, 0.3))
    np.testing.assert_array_equal(a.t, b.t)
    np.testing.assert_array_equal(a.valid, b.valid)
    with pytest.raises(ValueError, match="friction must be ≥ 0"):
        resolve_motion(A, wn, wt, 2, T0, -0.1)


def test_thesis_states_give_consistent_single_motions():
    """Real single-point states of rect AR 6: the vectorised result equals the reference."""
    rng = np.random.default_rng(38)
    task = rect_task(6.0)
    ids, qs = [], []
    for s in ("V4-E2", "V7-E4", "E3-V3", "E4-V3", "E6-V4", "E7-V4"):
        (c,) = parse_state(task, s)
        d = rng.uniform(0, edge_length(task, c), 30)
        qs.append(single_config(task, s, d, rng.uniform(-0.087, 0.087, 30)))
        ids += [s] * 30
    cs = ConfigSet.from_ids(task, ids, np.concatenate(qs))
    A = _random_A(rng, 5)
    m = resolve_motion(A, cs.wn, cs.wt, cs.nc, task.t0, 0.5)
    for c in range(5):
        for k in range(len(cs)):
            ref = reference_modes(A[c], cs.wn[k], cs.wt[k], 1, task.t0, [0.5, 0.5])
            assert m.valid[c, k] == (len(ref) == 1)
            if len(ref) == 1:
                np.testing.assert_allclose(m.t[c, k], ref[0][1], atol=1e-10)


# ---------------------------------------------------------------------------
# resolve_coulomb: Coulomb friction with sticking (docs/theory.md §5)
# ---------------------------------------------------------------------------
COULOMB = {"free": MODE_FREE, "one": MODE_ONE, "two": MODE_TWO, "both": MODE_BOTH,
           "stick1": MODE_STICK_ONE, "stick2": MODE_STICK_TWO, "jam": MODE_JAM}


def _strictly_static(W, F, mu):
    """Is −F = W·x for forces x = (φ1, ψ1, φ2, ψ2) strictly inside both friction cones?
    By linear programming: the largest slack s with μφ ± ψ ≥ s (s ≤ 1) is positive."""
    from scipy.optimize import linprog
    G = np.zeros((4, 5))
    for i in (0, 1):
        for r, sgn in ((2 * i, -1.0), (2 * i + 1, 1.0)):
            G[r, 2 * i], G[r, 2 * i + 1], G[r, 4] = -mu[i], -sgn, 1.0
    res = linprog(c=[0, 0, 0, 0, -1.0], A_ub=G, b_ub=np.zeros(4),
                  A_eq=np.hstack([W, np.zeros((3, 1))]), b_eq=-F,
                  bounds=[(0, None), (None, None), (0, None), (None, None), (None, 1.0)])
    return res.status == 0 and -res.fun > 1e-9


def coulomb_reference(A, wn, wt, nc, t0, mu):
    """Every consistent (mode, t) of one configuration, by enumerating each contact's
    state (separating, sliding ±, sticking) and solving its equalities (plain loops)."""
    from itertools import product
    out = []
    states = ["sep", "slide+", "slide-", "stick"]
    for st in product(states, repeat=nc):
        if any(s in ("slide-", "stick") and mu[i] == 0 for i, s in enumerate(st)):
            continue                                  # a duplicate, or no sticking at μ' = 0
        held = [i for i, s in enumerate(st) if s != "sep"]
        if not held:
            if all(wn[i] @ t0 >= 0 for i in range(nc)):
                out.append(("free", t0.copy()))
            continue
        mixed = False
        if len(held) == 2 and "stick" in st:
            if st == ("stick", "stick") and _strictly_static(
                    np.stack([wn[0], wt[0], wn[1], wt[1]], 1), np.linalg.solve(A, t0), mu):
                out.append(("jam", np.zeros(3)))
            # one sticking, the other frictionless (normal force only): at rest too
            mixed = any(s == "slide+" and mu[i] == 0 for i, s in enumerate(st))
            if not mixed:
                continue
        cols, rows = [], []                           # unknowns: φ_i (and ψ_i if sticking)
        for i in held:
            s = {"slide+": 1.0, "slide-": -1.0}.get(st[i], 0.0)
            cols.append(wn[i] + mu[i] * s * wt[i])
            rows.append(wn[i])
            if st[i] == "stick":
                cols.append(wt[i])
                rows.append(wt[i])
        Wc, Wr = np.stack(cols, 1), np.stack(rows, 0)
        x = np.linalg.solve(Wr @ A @ Wc, -Wr @ t0)
        t = t0 + A @ Wc @ x
        ok, k = True, 0
        for i in held:
            phi = x[k]
            ok &= phi > 0
            if st[i] == "stick":
                ok &= abs(x[k + 1]) < mu[i] * phi
                k += 2
            else:
                s = 1.0 if st[i] == "slide+" else -1.0
                ok &= mu[i] == 0 or s * (wt[i] @ t) < 0
                k += 1
        for i in range(nc):
            if i not in held:
                ok &= wn[i] @ t > 0
        if ok:
            if mixed:
                name = "jam"
            elif len(held) == 2:
                name = "both"
            else:
                name = ("stick" if st[held[0]] == "stick" else "") + ("1" if held[0] == 0 else "2")
                name = {"1": "one", "2": "two"}.get(name, name)
            out.append((name, t))
    return out


def test_coulomb_matches_scalar_reference():
    rng = np.random.default_rng(41)
    A = _random_A(rng, 4)
    wn, wt, nc = _random_contacts(rng, 400)
    mu = rng.choice([0.0, 0.3, 0.8], size=(400, 2))
    m = resolve_coulomb(A, wn, wt, nc, T0, mu)
    seen = set()
    for c in range(4):
        for k in range(400):
            ref = coulomb_reference(A[c], wn[k], wt[k], nc[k], T0, mu[k])
            assert m.count[c, k] == len(ref), (c, k, ref, m.mode[c, k])
            assert m.valid[c, k] == (len(ref) == 1)
            if len(ref) == 1:
                name, t = ref[0]
                seen.add((int(nc[k]), name))
                assert m.mode[c, k] == COULOMB[name]
                np.testing.assert_allclose(m.t[c, k], t, atol=1e-10)
            else:
                assert m.mode[c, k] == MODE_FAIL
    assert {(1, "free"), (1, "one"), (1, "stick1"), (2, "free"), (2, "one"), (2, "two"),
            (2, "both"), (2, "stick1"), (2, "stick2"), (2, "jam")} <= seen


def test_coulomb_is_resolve_motion_wherever_both_are_valid():
    """The same motion wherever both models have one; at μ' = 0 (no friction, nothing to
    stick) they are the same model."""
    rng = np.random.default_rng(42)
    A = _random_A(rng, 8)
    wn, wt, nc = _random_contacts(rng, 3000)
    for mu in (0.0, 0.3, 0.8):
        a = resolve_motion(A, wn, wt, nc, T0, mu)
        b = resolve_coulomb(A, wn, wt, nc, T0, mu)
        both = a.valid & b.valid
        assert both.mean() > 0.5
        np.testing.assert_array_equal(a.mode[both], b.mode[both])
        np.testing.assert_allclose(a.t[both], b.t[both], atol=1e-10)
        if mu == 0.0:
            np.testing.assert_array_equal(a.valid, b.valid)


def test_coulomb_forces_and_motions_are_consistent():
    """The reported forces give the reported motion; a jam's forces balance A⁻¹t0 inside
    both cones; a sticking contact's point does not move."""
    rng = np.random.default_rng(43)
    A = _random_A(rng, 3)
    wn, wt, nc = _random_contacts(rng, 2000)
    m = resolve_coulomb(A, wn, wt, nc, T0, 0.8)
    F = np.linalg.solve(A, T0)                                       # (C, 3)
    for c in range(3):
        for k in np.nonzero(m.valid[c])[0]:
            f = sum(m.phi[c, k, i] * wn[k, i] + m.psi[c, k, i] * wt[k, i] for i in (0, 1))
            if m.mode[c, k] == MODE_JAM:
                assert np.all(m.t[c, k] == 0)
                np.testing.assert_allclose(f, -F[c], atol=1e-9 * (1 + np.abs(F[c]).max()))
            else:
                np.testing.assert_allclose(m.t[c, k], T0 + A[c] @ f, atol=1e-10)
            assert np.all(np.abs(m.psi[c, k]) <= 0.8 * m.phi[c, k] * (1 + 1e-12))
            for i, st in ((0, MODE_STICK_ONE), (1, MODE_STICK_TWO)):
                if m.mode[c, k] == st:
                    assert abs(wn[k, i] @ m.t[c, k]) < 1e-9 and abs(wt[k, i] @ m.t[c, k]) < 1e-9
    assert np.isin([MODE_JAM, MODE_STICK_ONE, MODE_STICK_TWO], m.mode).all()


def test_coulomb_input_forms_and_errors():
    rng = np.random.default_rng(44)
    A = _random_A(rng, 2)
    wn, wt, nc = _random_contacts(rng, 30)
    a = resolve_coulomb(A, wn, wt, nc, T0, 0.4)
    b = resolve_coulomb(A, wn, wt, nc, np.broadcast_to(T0, (30, 3)), np.full((30, 2), 0.4))
    for f in ("t", "valid", "mode", "phi", "psi", "count"):
        np.testing.assert_array_equal(getattr(a, f), getattr(b, f))
    with pytest.raises(ValueError, match="t0 must be"):
        resolve_coulomb(A, wn, wt, nc, np.zeros((29, 3)), 0.4)
    with pytest.raises(ValueError, match="friction must be ≥ 0"):
        resolve_coulomb(A, wn, wt, nc, T0, -0.1)


def test_rest_at_a_mixed_friction_corner_against_a_linear_programme():
    """At μ'_1 = 0 < μ'_2 (and the mirror) two contacts can still hold the peg at rest:
    the frictionless one with a normal force only.  resolve_coulomb's MODE_JAM against
    SciPy's HiGHS on the largest common margin s of φ_1, φ_2 and μ'φ_f ∓ ψ_f with
    ψ_0 = 0 and the forces balancing −A⁻¹t0 (normalised), on random contacts: where the
    LP finds s > 0 the rest is consistent (picked, or counted among several), where it
    does not, MODE_JAM is never picked."""
    from scipy.optimize import linprog

    from admlib.motion import MODE_JAM, resolve_coulomb
    rng = np.random.default_rng(8)
    n_rest = n_other = 0
    for _ in range(400):
        L = np.tril(rng.normal(size=(3, 3)))
        L[np.diag_indices(3)] = np.abs(L[np.diag_indices(3)]) + 0.1
        A = L @ L.T
        wn, wt = rng.normal(size=(1, 2, 3)), rng.normal(size=(1, 2, 3))
        t0, mu = np.array([0.0, -1.0, 0.0]), rng.uniform(0.2, 2.0)
        free = int(rng.integers(2))                        # the frictionless contact
        mus = np.array([[0.0, mu] if free == 0 else [mu, 0.0]])
        F = np.linalg.solve(A, t0)
        f = 1 - free
        W = np.stack([wn[0, f], wt[0, f], wn[0, free]], 1)          # x = (φ_f, ψ_f, φ_0)
        G = np.array([[-1, 0, 0], [-mu, 1, 0], [-mu, -1, 0], [0, 0, -1.0]])
        lp = linprog(c=[0, 0, 0, -1.0], A_ub=np.hstack([G, np.ones((4, 1))]),
                     b_ub=np.zeros(4), A_eq=np.hstack([W, np.zeros((3, 1))]),
                     b_eq=-F / np.linalg.norm(F), bounds=[(None, None)] * 3 + [(None, 1.0)],
                     method="highs")
        rest = lp.status == 0 and -lp.fun > 1e-9
        m = resolve_coulomb(A[None], wn, wt, [2], t0, mus)
        if rest:
            n_rest += 1
            assert m.mode[0, 0] == MODE_JAM or m.count[0, 0] > 1
            if m.mode[0, 0] == MODE_JAM:
                assert np.allclose(m.t[0, 0], 0.0)
                x = np.array([m.phi[0, 0, f], m.psi[0, 0, f], m.phi[0, 0, free]])
                np.testing.assert_allclose(W @ x, -F, atol=1e-9 * max(1, np.abs(F).max()))
                assert m.psi[0, 0, free] == 0.0
        else:
            n_other += 1
            assert m.mode[0, 0] != MODE_JAM
    assert n_rest > 20 and n_other > 20


@pytest.mark.parametrize("mu", [0.3, 1.0, 3.0])
def test_the_full_coulomb_problem_always_has_a_mode(mu):
    """The simulator's jam cause "no consistent mode" (Painlevé's case) never occurred in
    the 180,000 quasi-static rollouts of chapter 8.  With rest (t = 0) and the pivots
    among the modes, the quasi-static Coulomb problem of a positive-definite A has at
    least one consistent mode: checked on random contacts, loaded or not, one and two at
    a time, at friction up to 3."""
    rng = np.random.default_rng(41)
    A = _random_A(rng, 8)
    wn, wt, nc = _random_contacts(rng, 500)
    t0 = rng.normal(size=(500, 3))
    t0 /= np.linalg.norm(t0, axis=1, keepdims=True)
    m = resolve_coulomb(A, wn, wt, nc, t0, mu)
    assert np.all(m.count >= 1), np.argwhere(m.count == 0)[:5]
    assert np.any(m.count >= 2)                  # indeterminate cases are among them
    assert np.any(m.mode == MODE_JAM)
