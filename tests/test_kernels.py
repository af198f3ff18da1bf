"""The compiled kernels (admlib.kernels) against the NumPy statement of the mechanics
(admlib.motion._single/_double, the margin expression of admlib.reduction): the same
modes, validity and twists, to the last bit, on random and degenerate inputs."""
import numpy as np
import pytest

from admlib import kernels, motion
from admlib.screws import admittance_from_params

pytestmark = pytest.mark.skipif(not kernels.AVAILABLE, reason="numba disabled (ADMLIB_NUMBA=0)")


def _case(rng, trial):
    C, K = int(rng.integers(1, 16)), int(rng.integers(1, 32))
    A = admittance_from_params(rng.uniform(-2, 2, (C, 5)))
    pts = rng.normal(size=(K, 2, 2))
    nr = rng.normal(size=(K, 2, 2))
    nr /= np.linalg.norm(nr, axis=-1, keepdims=True)
    if trial % 5 == 0:                      # axis-aligned normals: friction-sign ties
        nr = np.round(nr)
        nr[np.all(nr == 0, -1)] = [0.0, 1.0]
        nr /= np.linalg.norm(nr, axis=-1, keepdims=True)
    wn, wt = motion.contact_wrenches(pts, nr)
    if trial % 7 == 0:
        wt[:, 0] = 0.0                      # exact ties
    nc = np.ones(K, int) if trial % 3 == 0 else rng.integers(1, 3, K)
    t0 = np.array([0.0, -1.0, 0.0]) if trial % 4 else rng.normal(size=3)
    mu = rng.uniform(0, 1, (int(rng.integers(1, 9)), K, 2))
    mu[0] = 0.0
    return motion._shapes(A, wn, wt)[:3] + (nc, t0, mu)


@pytest.mark.parametrize("seed", range(4))
def test_compiled_motion_equals_numpy_bit_for_bit(seed):
    rng = np.random.default_rng(seed)
    for trial in range(60):
        A, wn, wt, nc, t0, mu = _case(rng, trial)
        got = motion._compiled(A, wn, wt, nc, t0, mu)
        if np.all(nc == 1):
            ref = motion._single(A, wn[:, 0], wt[:, 0], t0, mu[..., 0])
        else:
            ref = motion._double(A, wn, wt, nc, t0, mu)
        for f in ("t", "valid", "mode", "phi"):
            a, b = np.asarray(getattr(got, f)), np.asarray(getattr(ref, f))
            assert a.shape == b.shape, f
            assert np.array_equal(a, b), f"{f} differs (seed {seed}, trial {trial})"


def test_compiled_margin_equals_numpy_bit_for_bit():
    rng = np.random.default_rng(9)
    for trial in range(100):
        C, F, K, V = (int(x) for x in rng.integers([1, 1, 1, 3], [9, 5, 30, 9]))
        E = rng.normal(size=(K, V, 3))
        home = rng.random((K, V)) < 0.1
        if trial % 10 == 0:
            home[:] = True
        t = rng.normal(size=(C, F, K, 3))
        if trial % 7 == 0:
            t[0, 0, 0, 0] = np.nan
        rate = -(E[..., 0] * t[..., None, 0] + E[..., 1] * t[..., None, 1]
                 + E[..., 2] * t[..., None, 2])
        ref = np.where(home, np.inf, rate).min(-1)
        assert np.array_equal(kernels.margin(E, home, t), ref, equal_nan=True)


def test_the_doctest_cases_resolve_the_same():
    """The V notch of motion's doctest, both paths: both contacts held, no motion."""
    A = np.eye(3)[None]
    n = np.array([[[0.7071, 0.7071], [-0.7071, 0.7071]]])
    wn, wt = motion.contact_wrenches(np.zeros((1, 2, 2)), n)
    A, wn, wt, K = motion._shapes(A, wn, wt)
    mu = motion._mu_rows(0.0, K)
    a = motion._compiled(A, wn, wt, np.array([2]), np.array([0.0, -1.0, 0.0]), mu)
    b = motion._double(A, wn, wt, np.array([2]), np.array([0.0, -1.0, 0.0]), mu)
    assert a.mode.tolist() == b.mode.tolist() == [[[3]]]
    assert np.array_equal(a.t, b.t)
