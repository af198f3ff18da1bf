"""The Coulomb-uniqueness margins and the force bound of docs/theory.md §17, judged by
what this repository did not write: SciPy's LP (HiGHS) enumerating rest and pivot
solutions, SciPy's NNLS for distances from a cone, and the simulator's own peak φ."""
from __future__ import annotations

import dataclasses
import glob

import numpy as np
import pytest
from scipy.optimize import linprog, nnls

from admlib.configs import ConfigSet
from admlib.contact import analyse, certification_grid
from admlib.force import (contact_forces, force_margin, force_newtons, held_force_margin,
                          physical_admittance)
from admlib.geometry import Bounds, Task, rect_task
from admlib.motion import (MODE_JAM, MODE_ONE, MODE_STICK_ONE, MODE_STICK_TWO, contact_wrenches,
                           resolve_coulomb)
from admlib.records import read_record
from admlib.selection.insertion import unassembled
from admlib.uniqueness import (cone_distance, cone_generators, nominal_twists, pivot_margin,
                               rest_margin, uniqueness_margins)

TOL = 1e-6          # margins this close to 0 are on a mode boundary: not compared


def _spd(rng, C):
    M = rng.normal(size=(C, 3, 3))
    A = M @ np.swapaxes(M, 1, 2) + 0.05 * np.eye(3)
    return A / A[:, :1, :1]


def _contacts(rng, K):
    pts = rng.uniform(-1, 1, (K, 2, 2))
    ang = rng.uniform(0, 2 * np.pi, (K, 2))
    nrm = np.stack([np.cos(ang), np.sin(ang)], -1)
    return contact_wrenches(pts, nrm)


# ---------------------------------------------------------------------------
# the independent enumeration: is there a rest / pivot solution (LP, HiGHS)?
# ---------------------------------------------------------------------------
def lp_rest(A, wn, wt, t0, mu):
    """Largest s with forces (φ1, ψ1, φ2, ψ2) balancing F = A⁻¹t0 (t = 0), φ_i ≥ s and
    μ'φ_i ± ψ_i ≥ s (ψ_i = 0 for a frictionless contact): rest with both contacts
    loaded strictly inside their cones iff s > 0 (None: no balance at all)."""
    F = np.linalg.solve(A, t0)
    F = F / np.linalg.norm(F)
    W = np.stack([wn[0], wt[0], wn[1], wt[1]], 1)
    A_eq = np.hstack([W, np.zeros((3, 1))])
    rows = []
    for i in (0, 1):
        for a, b in ((1.0, 0.0),) + (((mu[i], -1.0), (mu[i], 1.0)) if mu[i] > 0 else ()):
            r = np.zeros(5)
            r[2 * i], r[2 * i + 1], r[4] = -a, -b, 1.0
            rows.append(r)
    psi = [(None, None) if m > 0 else (0.0, 0.0) for m in mu]
    res = linprog(np.r_[np.zeros(4), -1.0], A_ub=np.array(rows), b_ub=np.zeros(len(rows)),
                  A_eq=A_eq, b_eq=-F, bounds=[(None, None), psi[0], (None, None), psi[1],
                                              (None, 1.0)], method="highs")
    return -res.fun if res.status == 0 else None


def lp_pivot(A, wn, wt, nc, t0, mu, i):
    """Largest s with contact i sticking (its point at rest: w_n,i·t = w_t,i·t = 0 with
    t = t0 + A(φ w_n,i + ψ w_t,i)), φ ≥ s, μ'φ ± ψ ≥ s and the other contact separating,
    w_n,o·t ≥ s.  Pivot strictly possible iff s > 0."""
    a, b = A @ wn[i], A @ wt[i]
    A_eq = np.array([[wn[i] @ a, wn[i] @ b, 0.0], [wt[i] @ a, wt[i] @ b, 0.0]])
    b_eq = -np.array([wn[i] @ t0, wt[i] @ t0])
    rows = [[-1.0, 0.0, 1.0], [-mu[i], 1.0, 1.0], [-mu[i], -1.0, 1.0]]
    b_ub = [0.0, 0.0, 0.0]
    if nc == 2:
        o = 1 - i
        rows.append([-(wn[o] @ a), -(wn[o] @ b), 1.0])
        b_ub.append(wn[o] @ t0)
    res = linprog([0.0, 0.0, -1.0], A_ub=np.array(rows), b_ub=b_ub, A_eq=A_eq, b_eq=b_eq,
                  bounds=[(None, None)] * 2 + [(None, 1.0)], method="highs")
    return -res.fun if res.status == 0 else None


def _compare(margin, lp_value):
    """(agrees, compared): a margin clear of 0 says 'impossible' (> 0) exactly when the
    LP finds no strictly consistent solution."""
    if abs(margin) <= TOL or (lp_value is not None and abs(lp_value) <= TOL):
        return True, False
    possible = lp_value is not None and lp_value > 0
    return (margin < 0) == possible, True


def test_rest_and_pivot_margins_agree_with_an_lp_enumeration_on_random_contacts():
    rng = np.random.default_rng(17)
    C, K = 3, 150
    A = _spd(rng, C)
    wn, wt = _contacts(rng, K)
    nc = np.where(rng.uniform(size=K) < 0.7, 2, 1)
    t0 = rng.normal(size=(K, 3))
    t0 /= np.linalg.norm(t0, axis=1, keepdims=True)
    mu = rng.uniform(0.0, 1.0, (K, 2))
    rm = rest_margin(A, wn, wt, nc, t0, mu)
    pm = pivot_margin(A, wn, wt, nc, t0, mu)
    seen = {"rest": [0, 0], "pivot": [0, 0]}
    for c in range(C):
        for k in range(K):
            if nc[k] == 2:
                ok, cmp_ = _compare(rm[c, k], lp_rest(A[c], wn[k], wt[k], t0[k], mu[k]))
                assert ok, (c, k, rm[c, k])
                seen["rest"][0] += cmp_
                seen["rest"][1] += cmp_ and rm[c, k] < 0
            else:
                assert rm[c, k] == np.inf
            for i in range(nc[k]):
                ok, cmp_ = _compare(pm[c, k, i],
                                    lp_pivot(A[c], wn[k], wt[k], nc[k], t0[k], mu[k], i))
                assert ok, (c, k, i, pm[c, k, i])
                seen["pivot"][0] += cmp_
                seen["pivot"][1] += cmp_ and pm[c, k, i] < 0
    # both outcomes occur often enough for the comparison to mean something
    for name, (n, possible) in seen.items():
        assert n > 200 and 20 <= possible <= n - 20, (name, n, possible)


def test_wedged_is_rest_under_every_applied_wrench_by_the_lp():
    """A wedged pair of contacts balances every applied wrench inside both cones (the LP
    finds rest for each of 24 random wrench directions); a pair that is not wedged leaves
    some direction unbalanced (its cone lies in a half-space: each direction misses it
    with probability at least 1/2)."""
    from admlib.uniqueness import wedged
    rng = np.random.default_rng(23)
    wn, wt = _contacts(rng, 60)
    mu = rng.uniform(0.3, 3.0, (60, 2))
    wg = wedged(wn, wt, np.full(60, 2), mu)
    dirs = rng.normal(size=(24, 3))
    dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
    for k in range(60):
        s = [lp_rest(np.eye(3), wn[k], wt[k], -d, mu[k]) for d in dirs]   # F = A⁻¹t0 = −d
        balanced = all(v is not None and v > TOL for v in s)
        unbalanced = any(v is None or v < -TOL for v in s)
        assert (wg[k] and balanced) or (not wg[k] and unbalanced), (k, wg[k], s[:3])
    assert 10 <= wg.sum() <= 50, wg.sum()
    assert not wedged(wn[:5], wt[:5], np.ones(5, int), mu[:5]).any()     # one contact


def test_rest_at_a_mixed_friction_corner_agrees_with_the_lp():
    """μ' = (0, μ): the frictionless contact carries a normal force at zero slip, and rest
    is a full-dimensional region (docs/theory.md §17.4)."""
    rng = np.random.default_rng(4)
    A = _spd(rng, 1)
    wn, wt = _contacts(rng, 300)
    t0 = rng.normal(size=(300, 3))
    mu = np.tile([0.0, 0.8], (300, 1))
    r = rest_margin(A, wn, wt, 2, t0, mu)[0]
    n = 0
    for k in range(300):
        ok, cmp_ = _compare(r[k], lp_rest(A[0], wn[k], wt[k], t0[k], mu[k]))
        assert ok, (k, r[k])
        n += cmp_ and r[k] < 0
    assert n >= 20


def test_cone_distance_outside_is_the_nnls_residual_and_inside_a_ball_fits():
    rng = np.random.default_rng(3)
    wn, wt = _contacts(rng, 60)
    E = cone_generators(wn, wt, 2, rng.uniform(0.05, 1.2, (60, 2)))
    x = rng.normal(size=(1, 60, 3))
    x[0, ::2] = np.einsum("kg,kga->ka", rng.uniform(0, 1, (30, 4)), E[::2])   # inside
    x /= np.linalg.norm(x, axis=-1, keepdims=True)
    d = cone_distance(x, E)[0]
    n_in = whole = 0
    for k in range(60):
        res = nnls(E[k].T, x[0, k])[1]
        if d[k] >= 0:
            assert res == pytest.approx(d[k], abs=1e-9)
        else:
            n_in += 1
            assert res <= 1e-9
            u = rng.normal(size=(400, 3))
            u /= np.linalg.norm(u, axis=1, keepdims=True)
            r = -d[k]
            inner = [nnls(E[k].T, x[0, k] + 0.999 * r * v)[1] for v in u]
            assert max(inner) <= 1e-9                        # the ball of radius |d| fits
            if r < 1.0 - 1e-9:                               # (r = 1: the whole space)
                outer = [nnls(E[k].T, x[0, k] + 1.2 * r * v)[1] for v in u]
                assert max(outer) > 0                        # and no larger one does
            else:
                whole += 1
                assert nnls(E[k].T, -x[0, k])[1] <= 1e-9
    assert 10 < n_in - whole and n_in < 50


def test_margins_are_scale_free_and_worst_at_the_design_friction():
    rng = np.random.default_rng(5)
    A = _spd(rng, 3)
    wn, wt = _contacts(rng, 80)
    t0 = nominal_twists(rng.uniform(-0.5, 0.5, (80, 3)), "world")
    u = uniqueness_margins(A, wn, wt, 2, t0, 0.6)
    assert np.allclose(uniqueness_margins(7.3 * A, wn, wt, 2, t0, 0.6), u)
    prev = uniqueness_margins(A, wn, wt, 2, t0, 0.0)
    for mu in (0.15, 0.3, 0.45, 0.6):
        now = uniqueness_margins(A, wn, wt, 2, t0, mu)
        assert np.all(now <= prev + 1e-12)
        prev = now
    # per contact: raising one contact's friction never raises the margin either
    m1 = uniqueness_margins(A, wn, wt, 2, t0, np.tile([0.6, 0.2], (80, 1)))
    assert np.all(u <= m1 + 1e-12)


def test_nominal_twists_frames():
    q = np.array([[0.0, 1.0, 0.0], [0.3, 2.0, 0.2], [-0.1, 1.0, -0.4]])
    tw = nominal_twists(q, "world")
    # every body point moves straight down in the world at unit speed, without turning
    from admlib.screws import twist_to_world
    tW = twist_to_world(tw, q[:, 2])
    assert np.allclose(tW[:, :2], [0.0, -1.0]) and np.allclose(tW[:, 2], 0.0)
    assert np.allclose(nominal_twists(q, "tool"), [0.0, -1.0, 0.0])
    with pytest.raises(ValueError, match="nominal frame"):
        nominal_twists(q, "base")


# ---------------------------------------------------------------------------
# real cases: the thesis's rect AR 2 μ 0.3 records, on a grid of wide θ bounds
# ---------------------------------------------------------------------------
def _record(objective):
    f = glob.glob(f"data/runs/rect/{objective}/rect-ar02.00-mu0.30-*.json")
    rec = read_record(f[0])
    return Task.from_json(rec["task"]), np.array(rec["result"]["admittance"])


@pytest.fixture(scope="module")
def wide_grid():
    task, _ = _record("velocity")
    task = dataclasses.replace(task, bounds=Bounds(x_tip=1.87, y_tip=24.5, theta=0.6))
    an = analyse(task)
    return task, certification_grid(task, an.states, n_delta=21, n_theta=11, n_two=41)


@pytest.mark.parametrize("objective", ["velocity", "friction"])
@pytest.mark.parametrize("frame", ["tool", "world"])
def test_records_rest_and_pivot_cases_match_resolve_coulomb(wide_grid, objective, frame):
    """On the grid, each jam or pivot mode that resolve_coulomb picks has a negative
    margin of its kind, and wherever every margin is clear of 0 resolve_coulomb picks
    neither; a sample is also checked against the LP."""
    task, g = wide_grid
    _, A = _record(objective)
    t0 = nominal_twists(g.q, frame)
    m = resolve_coulomb(A, g.wn, g.wt, g.nc, t0, task.mu)
    mode, count = m.mode[0], m.count[0]
    rm = rest_margin(A, g.wn, g.wt, g.nc, t0, task.mu)[0]
    pm = pivot_margin(A, g.wn, g.wt, g.nc, t0, task.mu)[0]
    assert np.all(rm[mode == MODE_JAM] < 0)
    assert np.all(pm[mode == MODE_STICK_ONE, 0] < 0)
    assert np.all(pm[mode == MODE_STICK_TWO, 1] < 0)
    clear = np.minimum(rm, pm.min(-1)) > TOL
    assert not np.any(np.isin(mode[clear], [MODE_JAM, MODE_STICK_ONE, MODE_STICK_TWO]))
    # where a margin is negative, that mode is consistent: resolve_coulomb picked it or
    # found more than one mode
    for bad, want in ((rm < -TOL, MODE_JAM), (pm[:, 0] < -TOL, MODE_STICK_ONE),
                      (pm[:, 1] < -TOL, MODE_STICK_TWO)):
        assert np.all((mode[bad] == want) | (count[bad] > 1) | (mode[bad] < 0))
    rng = np.random.default_rng(1)
    for k in rng.choice(len(g), 60, replace=False):
        if g.nc[k] == 2:
            assert _compare(rm[k], lp_rest(A, g.wn[k], g.wt[k], t0[k], [task.mu] * 2))[0]
        for i in range(g.nc[k]):
            lp = lp_pivot(A, g.wn[k], g.wt[k], g.nc[k], t0[k], [task.mu] * 2, i)
            assert _compare(pm[k, i], lp)[0]


def test_the_velocity_record_pivots_and_rests_where_the_issue_says(wide_grid):
    """The velocity-selected A of rect AR 2 μ 0.3 (issue 17): the peg can pivot on E3-V3
    at large tilt (tool approach) and rest wedged in V4-E2 E6-V4 (world approach); the
    friction-selected A cannot rest there in the world approach."""
    task, g = wide_grid
    _, Av = _record("velocity")
    _, Af = _record("friction")
    ids = np.array(g.ids)
    t_tool, t_world = nominal_twists(g.q, "tool"), nominal_twists(g.q, "world")
    piv = pivot_margin(Av, g.wn, g.wt, g.nc, t_tool, task.mu)[0, :, 0]
    assert np.any(piv[ids == "E3-V3"] < -0.01)
    rest_v = rest_margin(Av, g.wn, g.wt, g.nc, t_world, task.mu)[0]
    rest_f = rest_margin(Af, g.wn, g.wt, g.nc, t_world, task.mu)[0]
    pair = ids == "V4-E2 E6-V4"
    small = pair & (np.abs(g.q[:, 2]) < np.radians(12))
    assert np.any(rest_v[small] < -0.01)
    assert np.all(rest_f[small] > 0)


# ---------------------------------------------------------------------------
# the force bound
# ---------------------------------------------------------------------------
def test_held_force_margin_is_linear_in_A_and_signs_the_bound():
    rng = np.random.default_rng(11)
    A = _spd(rng, 6)
    wn, wt = _contacts(rng, 200)
    wn, wt = wn[:, 0], wt[:, 0]
    t0 = nominal_twists(rng.uniform(-0.3, 0.3, (200, 3)), "world")
    mu = rng.uniform(0, 0.8, 200)
    g = held_force_margin(A, wn, wt, t0, mu, phi_max=2.0)
    g2 = held_force_margin(0.3 * A[:1] + 0.7 * A[1:2], wn, wt, t0, mu, phi_max=2.0)
    fin = np.isfinite(g2[0])
    assert np.allclose(g2[0][fin], (0.3 * g[0] + 0.7 * g[1])[fin])      # affine in A
    phi = contact_forces(A, wn[:, None], wt[:, None], 1, t0, mu)[..., 0]
    # compare where the unique Coulomb motion is the slide of docs/theory.md §5 (friction
    # opposing the nominal sliding), the motion the linear bound is written for
    m = resolve_coulomb(A, wn[:, None], wt[:, None], 1, t0, mu)
    s = np.where(np.einsum("ka,ka->k", wt, t0) > 0, -1.0, 1.0)
    slide = (m.mode == MODE_ONE) & (m.psi[..., 0] * s >= 0)
    ok = slide & np.isfinite(phi) & (phi > 0) & np.isfinite(g) & (np.abs(g) > 1e-9)
    assert ok.sum() > 200
    assert np.all((g[ok] >= 0) == (phi[ok] <= 2.0))
    fm = force_margin(A, wn[:, None], wt[:, None], 1, t0, mu, phi_max=2.0)
    assert np.all((fm[ok] >= 0) == (g[ok] >= 0))
    with pytest.raises(ValueError, match="phi_max"):
        held_force_margin(A, wn, wt, t0, mu, phi_max=0.0)


def test_force_bound_against_simulated_peak_forces():
    """The simulator's per-path peak φ equals the largest φ that contact_forces gives on
    the configurations the path visited (where the Coulomb motion there is unique); a bound just above it holds there and a bound
    below it fails there."""
    from admlib.simulate import random_starts, simulate
    f = glob.glob("data/runs/rect/velocity/rect-ar06.00-mu0.30-*.json")[0]
    rec = read_record(f)
    task = Task.from_json(rec["task"])
    A = np.array(rec["result"]["admittance"])
    starts = random_starts(task, 6, np.random.default_rng(2))
    r = simulate(task, A, starts, record=True)
    checked = 0
    for k, p in enumerate(r.paths):
        held = [j for j, s in enumerate(p["state"]) if s and s != "free"]
        if not held or r.phi_max[k] <= 0:
            continue
        cs = ConfigSet.from_ids(task, [p["state"][j] for j in held], p["q"][held])
        # the simulator resolves the full Coulomb model (sticking included): a nominal
        # twist per configuration makes contact_forces use resolve_coulomb too
        t0 = nominal_twists(cs.q, "tool")
        phi = contact_forces(A[None], cs.wn, cs.wt, cs.nc, t0, task.mu)[0]
        peak = np.nanmax(phi)
        assert peak == pytest.approx(r.phi_max[k], rel=1e-6)
        for scale, sign in ((1.001, 1), (0.9, -1)):
            fm = force_margin(A[None], cs.wn, cs.wt, cs.nc, t0, task.mu,
                              phi_max=scale * r.phi_max[k])[0]
            assert (np.nanmin(fm) >= 0) == (sign > 0)
        checked += 1
    assert checked >= 3


def test_force_in_newtons_and_the_physical_admittance():
    A = np.array([[1.0, 0.0, -0.3], [0.0, 2.0, 0.0], [-0.3, 0.0, 0.2]])
    # b = 0.2 N·s/mm, v0 = 5 mm/s: one force unit is 1 N
    assert float(force_newtons(3.0, A, damping=0.2, speed=5.0)) == pytest.approx(3.0)
    # the same physical wrist described by 2A: φ halves, newtons stay
    assert float(force_newtons(1.5, 2 * A, damping=0.2, speed=5.0)) == pytest.approx(3.0)
    P = physical_admittance(A, damping=0.2, speed=5.0, width_mm=8.0)
    assert P[0, 0] == pytest.approx(1 / 0.2)                # mm/(s·N): the inverse damping
    assert P[2, 2] == pytest.approx(5.0 * 0.2 / 64.0)
    # power is unit-consistent: w·t in N·mm/s equals f_u·v0·(w_code·t_code)
    w_code, t_code = np.array([0.3, -1.0, 0.2]), A @ np.array([0.3, -1.0, 0.2])
    w_phys = np.array([0.3, -1.0, 0.2 * 8.0]) * 1.0            # N, N, N·mm
    t_phys = P @ w_phys
    assert t_phys @ w_phys == pytest.approx(1.0 * 5.0 * (w_code @ t_code))
    with pytest.raises(ValueError, match="damping"):
        force_newtons(1.0, A, damping=-1.0, speed=5.0)


def test_bad_friction_is_named():
    wn, wt = contact_wrenches([[[0.0, 0.0]]], [[[0.0, 1.0]]])
    with pytest.raises(ValueError, match="friction"):
        rest_margin(np.eye(3), wn, wt, [1], [0.0, -1.0, 0.0], -0.1)


# ---------------------------------------------------------------------------
# the insertion selection (docs/theory.md §17.7)
# ---------------------------------------------------------------------------
def test_insertion_constraints_flag_the_velocity_record_on_wide_tilt(wide_grid):
    """On the wide-θ grid of rect AR 2 μ 0.3, the velocity-selected A violates the
    uniqueness constraint (it can rest or pivot: issue 17's jams), in each frame."""
    from admlib.selection.insertion import InsertionProblem, evaluate_insertion
    from admlib.screws import params_from_admittance
    task, g = wide_grid
    _, Av = _record("velocity")
    an = analyse(task)
    for frame in ("tool", "world"):
        prob = InsertionProblem(task, an.constraint, an.velocity, (frame,))
        ev = evaluate_insertion(params_from_admittance(Av)[None], prob, g)
        assert ev.violation[0] > 0
        assert ev.margins["uniqueness"].min() < -0.01


def test_insertion_selection_is_infeasible_with_named_force_violations():
    """A force bound below what any admittance can meet at a pressed chamfer contact:
    the record says infeasible and names the binding configurations and their kind."""
    from admlib.selection.insertion import select_insertion
    task = rect_task(6, 0.3)
    an = analyse(task)
    grid = an.constraint
    sel = select_insertion(task, frames=("tool",), phi_max=1e-3, size=8, maxiter=2,
                           rounds=0, grid=grid)
    assert sel.status == "infeasible"
    assert sel.binding and all(b["kind"] in ("reduction", "uniqueness", "force")
                               for b in sel.binding)
    assert any(b["kind"] == "force" for b in sel.binding)
    assert set(b["state"] for b in sel.binding) <= set(s.id for s in an.states)


def test_insertion_selection_finds_a_feasible_admittance_from_known_seeds():
    from admlib.selection.insertion import select_insertion
    f = glob.glob("data/runs/rect/friction/rect-ar06.00-mu0.30-*.json")[0]
    rec = read_record(f)
    task = Task.from_json(rec["task"])
    an = analyse(task)
    sel = select_insertion(task, frames=("tool", "world"), size=8, maxiter=3, rounds=0,
                           grid=an.constraint,
                           extra_seeds=np.array([rec["result"]["admittance"]]))
    assert sel.status == "optimal", sel.binding
    # no worse than the seed it was given, in the same objective
    from admlib.selection.insertion import InsertionProblem, evaluate_insertion
    from admlib.screws import params_from_admittance
    prob = InsertionProblem(task, an.constraint, an.velocity, ("tool", "world"))
    seed_ev = evaluate_insertion(params_from_admittance(np.array(rec["result"]["admittance"]))[None],
                                 prob)
    assert seed_ev.feasible[0] and sel.vm_worst <= seed_ev.worst[0] + 1e-12


def test_the_closure_loop_adds_visited_configurations_the_extremals_missed():
    """Issue 17 item 3: the A selected on the thesis's extremals is simulated from
    training starts; configurations its paths visit where a margin falls short (here
    outside the misalignment bounds, where the extremals do not reach) join the
    constraint set, and the next selection is held to them: it satisfies them, or says
    infeasible and names them among its binding configurations."""
    from admlib.selection.closure import close_over_paths
    from admlib.selection.insertion import InsertionProblem, evaluate_insertion
    from admlib.screws import params_from_admittance
    task = rect_task(6, 0.3)
    an = analyse(task)
    c = close_over_paths(task, frames=("tool",), train_starts=24, rounds=1, add=16,
                         extra_seeds=[np.eye(3)], ladder=(),   # the ladder: its own test
                         select_kw=dict(size=8, maxiter=3, rounds=0, grid=an.constraint))
    r0 = c.rounds[0]
    assert r0["status"] == "optimal" and r0["violating"] > 0, r0
    assert c.added is not None and 0 < len(c.added) <= 16
    extremal = {(s, tuple(np.round(q, 12))) for s, q in zip(an.constraint.ids, an.constraint.q)}
    assert not any((s, tuple(np.round(q, 12))) in extremal
                   for s, q in zip(c.added.ids, c.added.q))
    # round 0's A violates every added configuration; round 1's is held to them
    prob = InsertionProblem(task, c.added, an.velocity, ("tool",))
    a0 = np.array(r0["admittance"])
    assert evaluate_insertion(params_from_admittance(a0)[None], prob).violation[0] > 0
    a1 = c.selection.admittance
    ev1 = evaluate_insertion(params_from_admittance(a1)[None], prob)
    if c.rounds[1]["status"] == "optimal":
        assert ev1.feasible[0]
    else:
        assert c.selection.binding and ev1.violation[0] > 0
    # every candidate (the rounds' A and the seed) judged on its own paths; the chosen
    # one is the closed candidate of least worst Vm
    assert [x["source"] for x in c.candidates] == ["round 0", "round 1", "seed 0"]
    for x in c.candidates[1:]:
        assert x["closed"] == (x["certified"] and x["violating"] == 0
                               and not any(x["failures"].values())), x
    closed = [x for x in c.candidates if x["closed"]]
    assert (c.status == "closed") == bool(closed)
    best = (min(closed, key=lambda x: x["vm_worst"]) if closed else
            min(c.candidates, key=lambda x: (sum(x["failures"].values()), x["vm_worst"])))
    assert c.chosen == best["source"] and np.allclose(c.admittance, best["admittance"])
    n0 = len(unassembled(task, an.constraint))
    assert len(c.rounds) == 2 and c.rounds[1]["constraint"] == n0 + len(c.added)


def test_assembled_extremals_are_no_constraint_of_the_insertion_design():
    """The thesis's extremal set reaches y_T = 0; an insertion is over at y_s.  The
    realistic RCC (which assembles every start of rect AR 6 μ 0.3 in both frames) fails
    error reduction only at two extremals below y_s (E4-V3 and E6-V4 at y_T = 0.034,
    θ = ∓5°, margin −0.022): with them dropped it satisfies every insertion constraint."""
    from admlib.selection.insertion import InsertionProblem, evaluate_insertion
    from admlib.screws import params_from_admittance
    from admlib.simulate.admittances import rcc_admittance
    task = rect_task(6, 0.3)
    an = analyse(task)
    p = params_from_admittance(rcc_admittance(task))[None]
    full = InsertionProblem(task, an.constraint, an.velocity, ("tool", "world"))
    ev = evaluate_insertion(p, full)
    low = np.nonzero(ev.margins["reduction"][0].min(0) < task.margin_min)[0]
    assert len(low) == 2 and np.all(an.constraint.q[low, 1] <= task.y_assembled)
    cut = unassembled(task, an.constraint)
    assert len(cut) == len(an.constraint) - int(np.sum(an.constraint.q[:, 1] <= task.y_assembled))
    assert evaluate_insertion(p, InsertionProblem(task, cut, an.velocity, ("tool", "world"))).feasible[0]


def test_the_rcc_ladder_climbs_until_a_rung_assembles_every_training_start():
    """Step 6 of admlib.selection.closure: rect AR 6 μ 0.7, the three training starts
    (of 300, seed 1) that rcc-tuned's RCC (ratio 300, centre 1.25 L deep) jams in the
    tool frame.  The rung at ratio 1 assembles them under no depth, so the climb goes on;
    the rung at 300 has a depth that assembles all three in both frames, so it stops
    there.  Each candidate is judged on its own paths, as the closure's rounds are."""
    from admlib.selection.closure import TRAIN_STREAM, _rcc_ladder, _starts
    from admlib.selection.insertion import InsertionProblem
    from admlib.simulate import simulate
    from admlib.simulate.admittances import TUNE_DEPTHS, rcc_admittance
    task = rect_task(6, 0.7)
    train = _starts(task, 300, 1, TRAIN_STREAM)[[25, 108, 140]]
    tuned = simulate(task, rcc_admittance(task, angular=1 / 300, depth=1.25 * task.length), train)
    assert np.all(tuned.outcome != 0), tuned.outcomes()
    an = analyse(task)
    ext = InsertionProblem(task, unassembled(task, an.constraint), an.velocity, ("tool", "world"))
    grid = unassembled(task, an.constraint)
    log = []
    out = _rcc_ladder(task, ext, grid, train, ("tool", "world"), 20000, (1.0, 300.0, 3000.0),
                      log.append)
    assert len(out) == 2 * len(TUNE_DEPTHS) and len(log) == 2, log
    first, second = out[:len(TUNE_DEPTHS)], out[len(TUNE_DEPTHS):]
    assert all(sum(c["failures"].values()) for c in first)
    assert any(not sum(c["failures"].values()) for c in second)
    assert [c["source"] for c in second] == [f"rcc ladder (ratio 300, depth {d:g} L)"
                                             for d in TUNE_DEPTHS]
    for c in out:
        assert c["closed"] == (c["certified"] and c["violating"] == 0
                               and not any(c["failures"].values())), c


def test_the_rcc_ladder_does_not_judge_again_an_rcc_already_judged(monkeypatch):
    """An RCC of a rung equal to a candidate already judged (rcc-tuned (tool) is the
    ratio-300 rung's 1.25 L one on rect AR 6 μ 0.7) takes that candidate's judgement
    under the rung's name; only the others are simulated."""
    from admlib.selection import closure
    from admlib.simulate.admittances import TUNE_DEPTHS, rcc_admittance
    task = rect_task(6, 0.7)
    seen = []

    def judge(task, ext, grid, sources, As, train, frames, max_steps, screen):
        seen.extend(sources)
        return [{"source": s, "admittance": np.asarray(A).tolist(), "failures": {"tool": 1}}
                for s, A in zip(sources, As)]

    monkeypatch.setattr(closure, "_judge_all", judge)
    tuned = {"source": "rcc-tuned (tool)", "failures": {"tool": 0}, "marker": 1,
             "admittance": rcc_admittance(task, angular=1 / 300, depth=1.25 * task.length).tolist()}
    out = closure._rcc_ladder(task, None, None, None, ("tool",), 10, (300.0, 1000.0),
                              lambda m: None, [tuned])
    names = [f"rcc ladder (ratio 300, depth {d:g} L)" for d in TUNE_DEPTHS]
    assert [c["source"] for c in out] == names        # the rung stops: one fails none
    assert seen == [n for n in names if "1.25" not in n]
    assert out[-1] == {**tuned, "source": names[-1]}


def test_a_candidate_that_fails_the_screen_goes_no_further_and_is_completed_for_the_pick():
    """Step 5 of admlib.selection.closure: rect AR 2 μ 0.7, two training starts (38 and 39
    of seed 1) that the identity jams in both frames and the realistic RCC assembles.
    With a screen of one start, the identity fails there: it is simulated no further
    (``starts`` 1, visited configurations not evaluated), while the RCC is judged from
    both starts, as without a screen.  Completed, the screened-out entry counts the
    failures of both starts, as a plain simulation does."""
    from admlib.selection.closure import TRAIN_STREAM, _complete, _judge_all, _starts
    from admlib.selection.insertion import InsertionProblem
    from admlib.simulate import simulate_many
    from admlib.simulate.admittances import rcc_admittance
    task = rect_task(2, 0.7)
    train = _starts(task, 300, 1, TRAIN_STREAM)[[38, 39]]
    As = [np.eye(3), rcc_admittance(task)]
    an = analyse(task)
    ext = InsertionProblem(task, unassembled(task, an.constraint), an.velocity, ("tool", "world"))
    grid = unassembled(task, an.constraint)
    frames = ("tool", "world")
    ident, rcc = _judge_all(task, ext, grid, ["identity", "rcc"], As, train, frames, 20000, 1)
    assert ident["starts"] == 1 and ident["violating"] is None and not ident["closed"]
    assert ident["failures"] == {"tool": 1, "world": 1}, ident
    assert rcc["starts"] == 2 and rcc["failures"] == {"tool": 0, "world": 0}, rcc
    assert isinstance(rcc["violating"], int)
    plain = _judge_all(task, ext, grid, ["rcc"], As[1:], train, frames, 20000, 0)[0]
    assert plain["starts"] == 2
    for k in ("failures", "violating", "closed", "certified"):
        assert rcc[k] == plain[k], k
    assert rcc["tfc_median"] == pytest.approx(plain["tfc_median"], rel=1e-9)
    _complete(task, [ident, rcc], train, frames, 20000)
    full = simulate_many(task, As[:1], train, frames=frames)[0]
    assert ident["starts"] == 2 and ident["failures"] == {"tool": 2, "world": 2}
    assert ident["failures"] == {f: int(np.sum(r.outcome != 0)) for f, r in full.items()}


def test_the_closure_loop_stops_when_a_round_fails_no_fewer_training_paths(monkeypatch):
    """Step 4 of admlib.selection.closure: the rounds go on while the configurations
    added cut the training failures; a round that fails as many paths as the one before
    stops the loop (here round 2 of 5: 9, 7, 7 failures), the last A left open."""
    from admlib.configs import ConfigSet
    from admlib.selection import closure
    from admlib.selection.insertion import InsertionSelection
    task = rect_task(6, 0.3)
    an = analyse(task)
    calls = []

    def select(task, **kw):
        calls.append(kw.get("extra"))
        A = np.eye(3) * (1 + len(calls))
        return InsertionSelection("optimal", np.zeros(5), A, 0.5, {}, {}, 0, [], [], {}, 1,
                                  ("tool",), None)

    fails = iter([9, 7, 7, 1, 0])
    vis = an.constraint.subset(np.arange(4))

    def own(task, ext, grid, params, res, visited=True):
        return {"failures": {"tool": next(fails)}, "tfc_median": 1.0, "vis": vis, "visited": 4,
                "bad": np.arange(2), "wedge": np.zeros(2, bool), "certified": True,
                "vm_worst": 0.5, "closed": False}

    monkeypatch.setattr(closure, "select_insertion", select)
    monkeypatch.setattr(closure, "_simulate", lambda *a: {})
    monkeypatch.setattr(closure, "_own_paths", own)
    monkeypatch.setattr(closure, "_judge_seeds", lambda *a: [])
    monkeypatch.setattr(closure, "_complete", lambda *a: None)
    log = []
    c = closure.close_over_paths(task, frames=("tool",), train_starts=2, rounds=5, ladder=(),
                                 log=log.append)
    assert [r["failures"]["tool"] for r in c.rounds] == [9, 7, 7]
    assert len(calls) == 3 and calls[0] is None and isinstance(calls[2], ConfigSet)
    assert c.status == "open" and "no fewer training failures than round 1" in log[-2], log
