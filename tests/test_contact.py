"""Contact states, feasible sets and extremals (docs/theory.md §4, §8; issue 3)."""
import math

import numpy as np
import pytest

from admlib import contact as C
from admlib.pair_geometry import pair_params
from admlib.configs import edge_length, parse_state, single_config, two_point_config
from admlib.geometry import (overlap_area, peg_world, penetration_depth,
                             rect_task, stake_task, tri_task)

RECT6 = ["V4-E2", "V7-E4", "E3-V3", "E4-V3", "E6-V4", "E7-V4",
         "V4-E2 E6-V4", "V7-E4 E4-V3"]
TRI3 = ["V4-E2", "V6-E3", "E3-V3", "E4-V3", "E5-V3", "E6-V3",
        "V4-E2 E5-V3", "V6-E3 E4-V3"]
STAKE6_AT_LEAST = ["V4-E1", "V4-E2", "V8-E3", "V8-E4", "E3-V3", "E4-V2", "E5-V3", "E6-V3",
                   "E7-V4", "E8-V3", "V4-E1 E6-V3", "V8-E4 E5-V3"]
TASKS = {"rect": rect_task(6), "tri": tri_task(3), "stake": stake_task(6)}


@pytest.fixture(scope="module", params=list(TASKS))
def analysis(request):
    return C.analyse(TASKS[request.param])


# ---------------------------------------------------------------------------
# The thesis's lists (docs/theory.md §4 test cases)
# ---------------------------------------------------------------------------
def test_rect_ar6_states_exactly():
    assert C.analyse(TASKS["rect"]).ids == RECT6


def test_tri_ar3_states_exactly():
    assert C.analyse(TASKS["tri"]).ids == TRI3


def test_stake_ar6_states_include_thesis_list():
    ids = C.analyse(TASKS["stake"]).ids
    assert set(STAKE6_AT_LEAST) <= set(ids)
    # the singles are exactly the thesis's; the extras are two-point states
    assert [s for s in ids if " " not in s] == [s for s in STAKE6_AT_LEAST if " " not in s]


def test_order_singles_then_two_point_ve_first(analysis):
    kinds = [s.kind for s in analysis.states]
    assert kinds == sorted(kinds, key=lambda k: k != "single")
    for s in analysis.states:
        if s.kind == "two-point":
            a, b = s.id.split()
            ka, kb = a[0] == "E", b[0] == "E"
            assert (ka, int(a.split("-")[0][1:])) <= (kb, int(b.split("-")[0][1:]))


def test_no_two_point_option():
    an = C.analyse(TASKS["rect"], two_point=False)
    assert an.ids == RECT6[:6]


def _wedged(L, theta):
    """Whether the rectangular peg of AR L, turned by θ, can touch both the left mouth
    corner (fixed V4, on its left side E2) and the right hole wall (fixed E6, with its
    bottom-right corner V4) without overlapping the fixed part: the two-point state
    V4-E2 E6-V4, computed without admlib's contact code (shapely for the overlap)."""
    from shapely.affinity import rotate, translate
    from shapely.geometry import Polygon
    task = rect_task(L)
    a = task.fixed[6][0]                                   # the hole half-width, 0.55
    c, s = math.cos(theta), math.sin(theta)
    x = a - (0.5 * c + L * s)                               # corner V4 = (0.5, −L) on x = a
    d = (-a - x + 0.5 * c) / s                              # the left side through (−a, 0)
    y = 0.5 * s + d * c
    corner_y = y + 0.5 * s - L * c
    tip = (x + L * s, y - L * c)
    b = task.bounds
    if not (0 < d < L and -L < corner_y < 0):              # both contacts inside their edges
        return False
    if not (y > task.y_assembled and b.x_tip[0] <= tip[0] <= b.x_tip[1]
            and b.y_tip[0] <= tip[1] + L <= b.y_tip[1] and b.theta[0] <= theta <= b.theta[1]):
        return False
    peg = translate(rotate(Polygon(task.peg), theta, origin=(0, 0), use_radians=True), x, y)
    return peg.intersection(Polygon(task.fixed)).area < 1e-9


def test_rect_two_point_onset():
    """No two-point states at AR 1.1, some at 1.25; the onset found by bisecting the
    enumeration to 1e-3 agrees with an independent one (shapely, a θ scan) and with
    the closed form."""
    def has_two(ar):
        return any(s.kind == "two-point" for s in C.enumerate_states(rect_task(ar)))

    def bisect(pred, lo=1.1, hi=1.25, tol=1e-3):
        assert not pred(lo) and pred(hi)
        while hi - lo > tol:
            mid = 0.5 * (lo + hi)
            lo, hi = (lo, mid) if pred(mid) else (mid, hi)
        return 0.5 * (lo + hi)

    thetas = np.linspace(1e-4, math.pi / 36, 400)
    onset = bisect(has_two)
    independent = bisect(lambda L: any(_wedged(L, th) for th in thetas), tol=1e-4)
    assert abs(onset - independent) < 1.5e-3
    # the closed form: θ = 5° bound, peg corner on the far wall ((L−δ)·sin5° + cos5° = 1.1)
    # and the top just above y_s ((δ·cos5° + 0.5·sin5°) = 0.1)
    s5, c5 = math.sin(math.pi / 36), math.cos(math.pi / 36)
    analytic = (1.1 - c5) / s5 + (0.1 - 0.5 * s5) / c5
    assert abs(independent - analytic) < 2e-4
    assert abs(onset - analytic) < 1.5e-3
    assert not has_two(analytic - 2e-3) and has_two(analytic + 2e-3)


# ---------------------------------------------------------------------------
# Geometry of the extremals
# ---------------------------------------------------------------------------
def _seg_dist(p, a, b):
    d = b - a
    t = np.clip((p - a) @ d / (d @ d), 0.0, 1.0)
    return float(np.linalg.norm(p - (a + t * d)))


def _line_dist(p, a, b):
    d = (b - a) / np.linalg.norm(b - a)
    return float(abs((p - a)[0] * d[1] - (p - a)[1] * d[0]))


def _feature_distances(task, state_id, q, dist):
    P = peg_world(task, q)
    F = task.fixed
    out = []
    for c in parse_state(task, state_id):
        if c.kind == "VE":
            out.append(dist(F[c.fixed], P[c.peg], P[(c.peg + 1) % len(P)]))
        else:
            out.append(dist(P[c.peg], F[c.fixed], F[(c.fixed + 1) % len(F)]))
    return out


def test_velocity_extremals_are_true_contacts(analysis):
    task, vel = analysis.task, analysis.velocity
    assert len(vel) > 0 and set(vel.uses) == {"velocity"}
    area = overlap_area(task, vel.q)
    assert area.max() < 1e-9
    for sid, q in zip(vel.ids, vel.q):
        assert max(_feature_distances(task, sid, q, _seg_dist)) < 1e-9, sid
    assert np.all(vel.q[:, 1] > task.y_assembled + 1e-9)
    assert np.all(C.is_feasible(task, vel.q))


def test_constraint_extremals_on_their_features(analysis):
    task, con = analysis.task, analysis.constraint
    assert set(con.uses) == {"constraint"}
    for sid, q in zip(con.ids, con.q):
        assert max(_feature_distances(task, sid, q, _line_dist)) < 1e-9, sid


def test_extremal_counts(analysis):
    """13 pieces x 4 corners (deduped) for V-E, 4 for E-V, 14 per two-point arc;
    velocity: at most 4 per single state and 2 per arc."""
    con, vel = analysis.constraint, analysis.velocity
    for s in analysis.states:
        nc = con.ids.count(s.id)
        nv = vel.ids.count(s.id)
        if s.kind == "single" and s.id.startswith("V"):
            assert len(s.pieces) == C.N_PIECES
            assert 2 * C.N_PIECES <= nc <= 4 * C.N_PIECES
        elif s.kind == "single":
            assert nc == 4
        else:
            assert nc == (C.N_PIECES + 1) * len(s.arcs)
        assert nv <= (4 if s.kind == "single" else 2 * len(s.arcs))


def test_constraint_corners_match_boxes(analysis):
    for s in analysis.states:
        if s.kind != "single":
            continue
        (d0, d1), = s.delta
        assert d0 == s.pieces[0][0] and d1 == s.pieces[-1][1]
        assert s.theta == (min(p[2] for p in s.pieces), max(p[3] for p in s.pieces))
        b0, b1 = analysis.task.bounds.theta
        assert b0 <= s.theta[0] <= s.theta[1] <= b1


# ---------------------------------------------------------------------------
# Boundaries to 1e-6
# ---------------------------------------------------------------------------
def test_theta_bounds_are_tight(analysis):
    """Every reported θ bound: feasible at the bound, infeasible 1e-5 beyond it."""
    task = analysis.task
    for s in analysis.states:
        if s.kind == "single":
            # At an edge end (δ = 0 or L) the contact is vertex-on-vertex, and the peg may
            # turn past the flush angle of its own edge (that is another state); such
            # bounds are the local flush angles and are checked just inside the edge.
            (c,) = parse_state(task, s.id)
            L = edge_length(task, c)
            p = pair_params(task, [c])
            tl, th = float(p.tl[0]), float(p.th[0])
            pts_in, pts_out = [], []
            pairs = [(dlo, lo, dhi, hi) for _, _, lo, hi, dlo, dhi in s.pieces]
            pairs += [(d, lo, d, hi) for d, lo, hi in s.ends]
            for dlo, lo, dhi, hi in pairs:
                pts_in += [(dlo, lo), (dhi, hi)]
                for d, t, out, flush in ((dlo, lo, lo - 1e-5, tl), (dhi, hi, hi + 1e-5, th)):
                    if (d == 0.0 or d == L) and t == flush:
                        d = min(max(d, 1e-3), L - 1e-3)
                    pts_out.append((d, out))
            din, tin = np.array(pts_in).T
            dout, tout = np.array(pts_out).T
            # (rebuilt by configs.single_config, the same pose formula as the states use)
            assert np.all(C.feasibility(task, single_config(task, s.id, din, tin)) <= 1e-12), s.id
            assert not np.any(C.is_feasible(task, single_config(task, s.id, dout, tout))), s.id
        else:
            for t0, t1 in s.arcs:
                for t, dt in ((t0, -1e-5), (t1, 1e-5)):
                    q, dl = two_point_config(task, s.id, np.array([t, t + dt]))
                    L = [edge_length(task, c) for c in parse_state(task, s.id)]
                    inside = [(dl[k] >= -1e-9).all() and (dl[k] <= np.array(L) + 1e-9).all()
                              for k in range(2)]
                    ok = (C.feasibility(task, q) <= 1e-12) & np.array(inside)
                    assert ok[0] and not ok[1], (s.id, t)


def test_delta_bounds_are_tight(analysis):
    """Beyond each interior δ end (by 1e-5) no θ is feasible."""
    task = analysis.task
    for s in analysis.states:
        if s.kind != "single":
            continue
        (c,) = parse_state(task, s.id)
        L = edge_length(task, c)
        (d0, d1), = s.delta
        probe = [d for d in (d0 - 1e-5, d1 + 1e-5) if 0 < d < L]
        if not probe:
            continue
        has, _, _ = C.single_theta_range(task, s.id, probe)
        assert not has.any(), s.id
        # and a dense θ scan agrees
        th = np.linspace(*task.bounds.theta, 4001)
        for d in probe:
            assert not C.is_feasible(task, single_config(task, s.id, d, th)).any(), (s.id, d)


def test_theta_range_matches_dense_scan():
    """θ range per δ vs a dense scan (seeded random δ)."""
    rng = np.random.default_rng(3)
    task = TASKS["stake"]
    for s in C.analyse(task).states:
        if s.kind != "single":
            continue
        d = rng.uniform(*s.delta[0], size=4)
        has, lo, hi = C.single_theta_range(task, s.id, d)
        th = np.linspace(*task.bounds.theta, 8001)
        for k in range(len(d)):
            ok = C.is_feasible(task, single_config(task, s.id, d[k], th))
            if ok.any():
                assert has[k]
                assert lo[k] <= th[ok].min() + 1e-12 and hi[k] >= th[ok].max() - 1e-12
                assert th[ok].min() - lo[k] < 2.2e-5 and hi[k] - th[ok].max() < 2.2e-5


# ---------------------------------------------------------------------------
# Feasibility predicate vs shapely
# ---------------------------------------------------------------------------
def test_penetration_depth_against_shapely():
    """The separating-axis depth against shapely (independent): overlapping, depth > 0;
    apart, depth < 0 and −depth at most the true gap (equal to it for the level
    rectangular peg between the hole's walls)."""
    from shapely.geometry import Polygon
    rng = np.random.default_rng(0)
    for task in TASKS.values():
        q = np.column_stack([rng.uniform(-1.5, 1.5, 1500), rng.uniform(0, 10, 1500),
                             rng.uniform(-0.1, 0.1, 1500)])
        dep = penetration_depth(task, q)
        F = Polygon(task.fixed)
        pegs = [Polygon(p) for p in peg_world(task, q)]
        gap = np.array([p.distance(F) for p in pegs])
        area = np.array([p.intersection(F).area for p in pegs])
        assert (area > 1e-9).sum() > 100 and (gap > 1e-9).sum() > 100
        assert np.all(dep[area > 1e-9] > 0)
        assert np.all(dep[gap > 1e-9] < 0)
        assert np.all(-dep[gap > 0] <= gap[gap > 0] + 1e-12)
    task = rect_task(6)                                   # hole 1.1 wide, peg 1.0
    x = np.linspace(-0.049, 0.049, 9)
    q = np.column_stack([x, np.full(9, 2.0), np.zeros(9)])
    gap = [Polygon(p).distance(Polygon(task.fixed)) for p in peg_world(task, q)]
    assert np.allclose(-penetration_depth(task, q), gap, atol=1e-12, rtol=0)


def test_feasibility_agrees_with_shapely_on_contacts(analysis):
    """At random contact configurations, depth ≤ TOL ⇔ overlap area < 1e-9 (away from
    the boundary band)."""
    rng = np.random.default_rng(1)
    task = analysis.task
    for s in analysis.states:
        if s.kind != "single":
            continue
        d = rng.uniform(*s.delta[0], 60)
        t = rng.uniform(*task.bounds.theta, 60)
        q = single_config(task, s.id, d, t)
        dep = penetration_depth(task, q)
        area = overlap_area(task, q)
        clear = (dep <= C.TOL) | (dep > 1e-4)
        assert np.array_equal((dep <= C.TOL)[clear], (area < 1e-9)[clear]), s.id


def test_certification_grid_feasible(analysis):
    task = analysis.task
    cg = analysis.certification()
    assert set(cg.uses) == {"certification"}
    assert np.all(C.is_feasible(task, cg.q))
    assert overlap_area(task, cg.q[::37]).max() < 1e-9
    for s in analysis.states:
        n = cg.ids.count(s.id)
        assert n >= (41 * 21 // 4 if s.kind == "single" else 40), (s.id, n)


def test_certification_rejects_bad_sizes():
    with pytest.raises(ValueError, match="grid sizes"):
        C.certification_grid(TASKS["rect"], C.analyse(TASKS["rect"]).states, n_delta=1)


def test_symmetric_tasks_give_mirrored_states():
    """rect and tri are mirror-symmetric: mirrored states have mirrored boxes."""
    an = C.analyse(TASKS["rect"])
    a, b = an.state("V4-E2"), an.state("V7-E4")
    L = 6.0
    assert abs(a.delta[0][0] - (L - b.delta[0][1])) < 1e-8
    assert abs(a.theta[1] + b.theta[0]) < 1e-12
    a, b = an.state("V4-E2 E6-V4"), an.state("V7-E4 E4-V3")
    assert abs(a.theta[0] + b.theta[1]) < 1e-9 and abs(a.theta[1] + b.theta[0]) < 1e-9


def test_analyse_is_cached():
    t = rect_task(4)
    assert C.analyse(t) is C.analyse(t)
    assert C.analyse(t, two_point=False) is not C.analyse(t)


def test_the_certificate_memo_follows_the_task_geometry():
    """A task made by dataclasses.replace shares its cache dict with the original: the
    certificate's memo of θ ranges is keyed by the geometry and bounds (issue 18, item
    19), so a task with narrower θ bounds gets its own ranges, as a fresh task does."""
    import dataclasses

    from admlib.geometry import Bounds
    from admlib.selection.certify import certify
    task = rect_task(6)
    states = [s for s in C.analyse(task).states if s.id in ("E4-V3", "E3-V3")]
    A = np.diag([1.0, 0.5, 0.2])
    certify(task, A, states, n_delta=5, n_theta=3, max_points=2000)    # fills the memo
    narrow = Bounds(theta=0.03)
    shared = dataclasses.replace(task, bounds=narrow)
    assert shared._cache is task._cache
    a = certify(shared, A, states, n_delta=5, n_theta=3, max_points=2000)
    b = certify(rect_task(6, bounds=narrow), A, states, n_delta=5, n_theta=3, max_points=2000)
    assert np.abs(a.points.q[:, 2]).max() <= 0.03 + 1e-12
    assert np.array_equal(a.points.q, b.points.q) and np.array_equal(a.margin, b.margin)
