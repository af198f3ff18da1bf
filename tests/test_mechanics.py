"""admlib.mechanics: the contact products and held-contact solves against independent
linear algebra, and its two paths against each other: the compiled loops against the
NumPy statement of the mechanics (admlib.motion._single/_double, the NumPy branch of
admlib.reduction.margin), to the last bit, in this process, and the whole NumPy path
(``ADMLIB_NUMBA=0``) in a subprocess against this process on a fixed sample."""
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from admlib import mechanics, motion, reduction
from admlib.screws import admittance_from_params

ROOT = Path(__file__).resolve().parents[1]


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
    if trial % 11 == 0:                     # near ties, either side of TIE
        wt[:, 0] *= 0.0
        wt[:, 0, 0] = rng.choice([1e-13, 1e-10, 5e-9], K)
    nc = np.ones(K, int) if trial % 3 == 0 else rng.integers(1, 3, K)
    t0 = np.array([0.0, -1.0, 0.0]) if trial % 4 else rng.normal(size=3)
    mu = rng.uniform(0, 1, (int(rng.integers(1, 9)), K, 2))
    mu[0] = 0.0
    return motion._shapes(A, wn, wt)[:3] + (nc, t0, mu)


@pytest.mark.parametrize("seed", range(4))
def test_compiled_motion_equals_numpy_bit_for_bit(seed):
    """The loops (compiled, or plain Python under ADMLIB_NUMBA=0) against NumPy."""
    rng = np.random.default_rng(seed)
    for trial in range(60 if mechanics.COMPILED else 8):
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


def test_compiled_margin_equals_the_numpy_branch_of_reduction():
    """margin_loops against reduction.margin's NumPy branch (t as (C·F, K, 3))."""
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
        ref = reduction.margin(None, None, t.reshape(C * F, K, 3), matrix=(E, home))
        got = mechanics.margin_loops(E, home, t)
        assert np.array_equal(got, ref.reshape(C, F, K), equal_nan=True), trial
        assert np.all(got[:, :, home.all(1)] == np.inf)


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


# ---------------------------------------------------------------------------
# Against independent linear algebra
# ---------------------------------------------------------------------------
def test_contact_products_are_the_quadratic_forms():
    rng = np.random.default_rng(2)
    A = admittance_from_params(rng.uniform(-2, 2, (5, 5)))
    wn, wt = rng.normal(size=(7, 2, 3)), rng.normal(size=(7, 2, 3))
    P = mechanics.contact_products(A, wn, wt)
    for i in (0, 1):
        for j in (0, 1):
            for M, a, b in ((P.G, wn, wn), (P.H, wn, wt), (P.Tn, wt, wn), (P.Tt, wt, wt)):
                ref = np.array([[a[k, i] @ A[c] @ b[k, j] for k in range(7)] for c in range(5)])
                assert np.allclose(M[i][j], ref, rtol=1e-12, atol=1e-12)


def test_held_solution_keeps_the_contacts_and_matches_a_linear_solve():
    """Two held contacts with friction signs −sref: φ solves w_n,i·t = 0 (numpy.linalg)
    and the slide is sref·(w_t·t) of t = t0 + Σ φ_j A (w_n,j − μ sref_j w_t,j)."""
    rng = np.random.default_rng(4)
    A = admittance_from_params(rng.uniform(-1, 1, 5))
    K, mu = 50, 0.4
    pts = rng.normal(size=(K, 2, 2))
    nr = rng.normal(size=(K, 2, 2))
    nr /= np.linalg.norm(nr, axis=-1, keepdims=True)
    wn, wt = motion.contact_wrenches(pts, nr)
    nc = rng.integers(1, 3, K)
    wn[nc == 1, 1] = wt[nc == 1, 1] = 0.0
    sref = rng.choice([-1.0, 0.0, 1.0], (K, 2))
    t0 = np.array([0.1, -1.0, 0.02])
    phi, slide, _ = mechanics.held_solution(A, t0, mu, wn, wt, nc, sref)
    for k in range(K):
        n = nc[k]
        W = (wn[k, :n] - mu * sref[k, :n, None] * wt[k, :n]).T               # (3, n)
        ref = np.linalg.solve(wn[k, :n] @ A @ W, -wn[k, :n] @ t0)
        assert np.allclose(phi[k, :n], ref, rtol=1e-9, atol=1e-12)
        t = t0 + A @ W @ ref
        assert np.allclose(wn[k, :n] @ t, 0.0, atol=1e-9)
        assert np.allclose(slide[k, :n], sref[k, :n] * (wt[k, :n] @ t), rtol=1e-9, atol=1e-12)
    assert np.all(phi[nc == 1, 1] == 0)


def test_held_two_matches_numpy_solve_and_flags_singular_systems():
    rng = np.random.default_rng(5)
    M = rng.normal(size=(4, 200))
    n0 = rng.normal(size=(2, 200))
    M[:, :10] = [[1.0], [2.0], [2.0], [4.0]]                                 # singular
    with np.errstate(divide="ignore", invalid="ignore"):
        p1, p2, good = mechanics.held_two(*M, *n0)
    assert not good[:10].any() and good[10:].all()
    assert np.all(p1[:10] == 0) and np.all(p2[:10] == 0)
    ref = np.linalg.solve(M.T.reshape(-1, 2, 2)[10:], -n0.T[10:, :, None])[..., 0]
    assert np.allclose(np.stack([p1, p2], -1)[10:], ref, rtol=1e-9, atol=1e-9)


# ---------------------------------------------------------------------------
# The NumPy path, ADMLIB_NUMBA=0, in a subprocess
# ---------------------------------------------------------------------------
_SAMPLE = """
import json, sys
import numpy as np
sys.path.insert(0, {tests!r})
from test_mechanics import _sample
from admlib import mechanics
out = _sample()
out["compiled"] = np.array(mechanics.COMPILED)
np.savez(sys.argv[1], **out)
"""


def _sample():
    """resolve_corners, the margins over friction corners, resolve_coulomb, the held
    solution and the certificate's indicators on a small fixed sample."""
    from admlib.contact import analyse
    from admlib.geometry import rect_task
    from admlib.selection.certify import indicators
    rng = np.random.default_rng(12)
    out = {}
    for trial in range(12):
        A, wn, wt, nc, t0, mu = _case(rng, trial)
        m = motion.resolve_corners(A, wn, wt, nc, t0, mu)
        for f in ("t", "valid", "mode", "phi"):
            out[f"corners{trial}.{f}"] = getattr(m, f)
        c = motion.resolve_coulomb(A, wn, wt, nc, t0, mu[-1])
        for f in ("t", "valid", "mode", "phi", "psi", "count"):
            out[f"coulomb{trial}.{f}"] = getattr(c, f)
        phi, slide, _ = mechanics.held_solution(A[0], t0, 0.3, wn, wt, nc, np.sign(wt @ t0))
        out[f"held{trial}.phi"], out[f"held{trial}.slide"] = phi, slide
    task = rect_task(4.0, 0.5)
    an = analyse(task)
    A = admittance_from_params(rng.uniform(-1, 1, (6, 5)))
    ms, valid = reduction.constraint_margins(A, task, an.constraint, task.mu)
    out["margins"], out["margins_valid"] = ms, valid
    fr = motion.friction_corners(task.mu, an.constraint.nc)
    ind, mm = indicators(A[0], an.constraint, task.t0, fr, task.margin_min, task)
    out["indicators"], out["ind_margin"] = ind, mm
    return out


def test_the_numpy_path_agrees_with_this_process(tmp_path):
    f = tmp_path / "numpy.npz"
    env = {**os.environ, "ADMLIB_NUMBA": "0", "PYTHONPATH": str(ROOT)}
    script = _SAMPLE.format(tests=str(ROOT / "tests"))
    r = subprocess.run([sys.executable, "-c", script, str(f)], env=env, capture_output=True,
                       text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    ref = np.load(f)
    assert not bool(ref["compiled"])
    got = _sample()
    assert set(got) == set(ref.files) - {"compiled"}
    for k, v in got.items():
        assert np.array_equal(v, ref[k], equal_nan=True), k
