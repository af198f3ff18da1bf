"""Planar screws and the admittance (docs/theory.md §1, §9): identities, not formulas."""
from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from admlib.screws import (AdmittanceError, admittance_from_params, check_admittance,
                           compliance_center, is_positive_definite, params_from_admittance,
                           point_velocity, twist_at, twist_to_body, twist_to_world, wrench,
                           wrench_at)


def _cross3(a, b):
    """z-component of the 3-D cross product of planar vectors."""
    A = np.concatenate([a, np.zeros(a.shape[:-1] + (1,))], -1)
    B = np.concatenate([b, np.zeros(b.shape[:-1] + (1,))], -1)
    return np.cross(A, B)[..., 2]


def _random_A(rng, n):
    return admittance_from_params(rng.normal(size=(n, 5)) * np.array([1, 0.7, 1, 1, 0.7]))


def test_wrench_is_force_and_moment_about_origin():
    rng = np.random.default_rng(10)
    f, r = rng.normal(size=(2, 100, 2))
    w = wrench(f, r)
    np.testing.assert_array_equal(w[:, :2], f)
    np.testing.assert_allclose(w[:, 2], _cross3(r, f), rtol=1e-13, atol=1e-15)
    # a force through the origin has no moment; along its own line the moment is unchanged
    np.testing.assert_allclose(wrench(f, 2.5 * f)[:, 2], 0, atol=1e-13)
    np.testing.assert_allclose(wrench(f, r + 3.0 * f)[:, 2], w[:, 2], atol=1e-12)


def test_point_velocity_and_twist_at():
    rng = np.random.default_rng(11)
    t = rng.normal(size=(100, 3))
    p, q = rng.normal(size=(2, 100, 2))
    # v + ω × p with the 3-D cross product
    om = np.stack([np.zeros(100), np.zeros(100), t[:, 2]], -1)
    ref = t[:, :2] + np.cross(om, np.concatenate([p, np.zeros((100, 1))], -1))[:, :2]
    np.testing.assert_allclose(point_velocity(t, p), ref, rtol=1e-13, atol=1e-14)
    # referring at p, then at q from p, is referring at p + q; and back to the origin
    np.testing.assert_allclose(twist_at(twist_at(t, p), q), twist_at(t, p + q), atol=1e-12)
    np.testing.assert_allclose(twist_at(twist_at(t, p), -p), t, atol=1e-12)
    # the velocity of any body point is the same whichever reference point is used
    x = rng.normal(size=(100, 2))
    np.testing.assert_allclose(point_velocity(twist_at(t, p), x - p), point_velocity(t, x),
                               atol=1e-12)


def test_power_invariant_under_change_of_reference_point():
    rng = np.random.default_rng(12)
    w, t = rng.normal(size=(2, 500, 3))
    p = rng.normal(size=(500, 2)) * 5
    lhs = np.sum(wrench_at(w, p) * twist_at(t, p), -1)
    np.testing.assert_allclose(lhs, np.sum(w * t, -1), rtol=1e-10, atol=1e-11)
    # the wrench of a force at r, re-referred at p, is the force at r − p
    f, r = rng.normal(size=(2, 500, 2))
    np.testing.assert_allclose(wrench_at(wrench(f, r), p), wrench(f, r - p), atol=1e-12)


def test_world_body_round_trip():
    rng = np.random.default_rng(13)
    t = rng.normal(size=(50, 3))
    th = rng.uniform(-np.pi, np.pi, 50)
    tw = twist_to_world(t, th)
    np.testing.assert_allclose(twist_to_body(tw, th), t, atol=1e-13)
    np.testing.assert_allclose(np.hypot(tw[:, 0], tw[:, 1]), np.hypot(t[:, 0], t[:, 1]), rtol=1e-13)
    np.testing.assert_array_equal(tw[:, 2], t[:, 2])
    # a body +x velocity at θ = 90° is world +y
    np.testing.assert_allclose(twist_to_world([1.0, 0.0, 0.3], np.pi / 2), [0.0, 1.0, 0.3], atol=1e-15)


def test_compliance_centre_force_gives_no_rotation():
    """A force whose line passes through (xcc, ycc) produces pure translation."""
    rng = np.random.default_rng(14)
    A = _random_A(rng, 200)
    cc = compliance_center(A)
    f = rng.normal(size=(200, 2))
    for s in (0.0, 1.7, -4.0):                      # any point along the line of action
        w = wrench(f, cc + s * f)
        t = np.einsum("kij,kj->ki", A, w)
        np.testing.assert_allclose(t[:, 2], 0.0, atol=1e-10 * np.abs(A).max())
    # a force off the centre does rotate the peg
    off = wrench(f, cc + np.stack([-f[:, 1], f[:, 0]], -1))
    assert np.all(np.abs(np.einsum("kij,kj->ki", A, off)[:, 2]) > 1e-8)


def test_compliance_centre_of_an_rcc():
    """An A diagonal about a point c below the top is an RCC there: cc = c."""
    c = np.array([0.3, -4.0])
    D = np.diag([1.0, 0.5, 0.2])
    # wrench at c: w_c = G·w, G = [[1,0,0],[0,1,0],[cy,−cx,1]]; twist at c: t_c = G⁻ᵀ·t.
    # t_c = D·w_c  ⇒  A = Gᵀ·D·G
    G = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [c[1], -c[0], 1.0]])
    A = G.T @ D @ G
    for e in np.eye(3):
        # check the transform: the twist at c of A·w equals D·(w at c)
        w = e
        np.testing.assert_allclose(twist_at(A @ w, c), D @ wrench_at(w, c), atol=1e-12)
    np.testing.assert_allclose(compliance_center(A), c, atol=1e-12)


def test_params_round_trip_examples():
    rng = np.random.default_rng(15)
    p = rng.normal(size=(100, 5))
    A = admittance_from_params(p)
    np.testing.assert_allclose(A[:, 0, 0], 1.0, rtol=0, atol=1e-15)
    np.testing.assert_allclose(params_from_admittance(A), p, atol=1e-10)
    # the parameters of k·A are those of A (scale is fixed by a11 = 1)
    np.testing.assert_allclose(params_from_admittance(3.7 * A), p, atol=1e-10)
    assert np.all(is_positive_definite(A))


finite = st.floats(-10, 10, allow_nan=False, allow_infinity=False)
logd = st.floats(-5, 4, allow_nan=False, allow_infinity=False)


@settings(max_examples=300, deadline=None, derandomize=True)
@given(st.tuples(finite, logd, finite, finite, logd))
def test_every_param_vector_gives_pd_admittance(p):
    A = admittance_from_params(np.array(p))
    assert np.array_equal(A, A.T)
    assert A[0, 0] == 1.0
    np.linalg.cholesky(A)                                # raises if not PD
    assert np.linalg.eigvalsh(A)[0] > 0
    assert bool(is_positive_definite(A))
    check_admittance(A)
    back = params_from_admittance(A)
    np.testing.assert_allclose(back, p, atol=1e-6 * (1 + np.abs(p).max()))


def test_bad_params_and_admittances_raise():
    with pytest.raises(AdmittanceError, match="must be finite"):
        admittance_from_params([0, np.nan, 0, 0, 0])
    with pytest.raises(AdmittanceError, match="must be finite"):
        admittance_from_params([0, 0, np.inf, 0, 0])
    with pytest.raises(AdmittanceError, match="5 entries"):
        admittance_from_params([0, 0, 0, 0])
    with pytest.raises(AdmittanceError, match="not positive definite"):
        check_admittance(np.diag([1.0, -0.1, 1.0]))
    with pytest.raises(AdmittanceError, match="not positive definite"):
        check_admittance(np.diag([1.0, 0.0, 1.0]))
    with pytest.raises(AdmittanceError, match="not symmetric"):
        check_admittance([[1.0, 0.2, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]])
    with pytest.raises(AdmittanceError, match="non-finite"):
        check_admittance([[1.0, 0.0, 0.0], [0.0, np.nan, 0.0], [0.0, 0.0, 1.0]])
    with pytest.raises(AdmittanceError, match="3×3"):
        check_admittance(np.eye(2))
    with pytest.raises(AdmittanceError):
        params_from_admittance(-np.eye(3))


def test_is_positive_definite_vectorised():
    rng = np.random.default_rng(16)
    A = _random_A(rng, 20)
    B = A.copy()
    B[::2, 2, 2] = -1.0                                  # break every other one
    ok = is_positive_definite(B)
    assert ok.shape == (20,)
    np.testing.assert_array_equal(ok, np.arange(20) % 2 == 1)
    N = A.copy()
    N[:, 0, 1] += 0.1                                    # asymmetric
    assert not np.any(is_positive_definite(N))
