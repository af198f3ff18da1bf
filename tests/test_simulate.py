"""The insertion simulator (issue 10) against closed forms, an independent integrator,
shapely, and Whitney's quasi-static peg-in-hole analysis (docs/theory.md §1–§7).

References used here and not written by this repository: scipy's ``solve_ivp`` (the
path integration and its event location), shapely (overlap areas), and Whitney,
"Quasi-static assembly of compliantly supported rigid parts", J. Dyn. Sys. Meas.
Control 104(1), 1982 (two-point contact depth, jamming and wedging).
"""
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from admlib.bounds import Bounds
from admlib.configs import (ConfigSet, contact_geometry, parse_state, single_config,
                            two_point_config)
from admlib.geometry import make_task, overlap_area, rect_task, rot2, tip_world
from admlib.motion import (MODE_BOTH, MODE_JAM, MODE_ONE, MODE_STICK_ONE, MODE_STICK_TWO,
                           MODE_TWO, contact_wrenches, resolve_coulomb, resolve_motion)
from admlib.screws import AdmittanceError, point_velocity
from admlib.simulate import OUTCOMES, StartError, random_starts, simulate
from admlib.simulate.admittances import admittance, rcc_admittance, selected_record

R2 = math.sqrt(2.0)


def _segments(states_path):
    """(state, first index, last index) runs of a recorded path's state list."""
    out, start = [], 0
    st = states_path
    for k in range(1, len(st) + 1):
        if k == len(st) or st[k] != st[start]:
            out.append((st[start], start, k - 1))
            start = k
    return out


def _random_starts(task, n, seed):
    """Uniform over the misalignment bounds (tip x, tip height, θ), non-penetrating."""
    return random_starts(task, n, np.random.default_rng(seed))


# ----------------------------------------------------------------------------
# A closed-form path
# ----------------------------------------------------------------------------
def test_vertex_slides_down_the_chamfer_at_the_control_law_speed():
    """θ = 0, frictionless, an A with (A·w_n)_ω = 0 at V3 on the left chamfer E3: the
    peg translates along the chamfer line at the speed the control law gives."""
    task = rect_task(6.0, mu=0.0)
    n = np.array([1.0, 1.0]) / R2                     # E3's outward normal (world = body)
    r = np.array([-0.5, -6.0])                        # V3
    wn = np.array([n[0], n[1], r[0] * n[1] - r[1] * n[0]])
    g = 0.02
    a = -wn[2] * g / 2 / wn[0]                        # a13 = a23 with a13·w1 + a23·w2 + a33·w3 = 0
    A = np.array([[1.0, 0.0, a], [0.0, 1.0, a], [a, a, g]])
    assert abs((A @ wn)[2]) < 1e-15 and np.linalg.eigvalsh(A)[0] > 0
    t0 = np.array([0.0, -1.0, 0.0])
    phi = -(wn @ t0) / (wn @ A @ wn)
    v = (t0 + phi * A @ wn)[:2]                        # the control law, by hand
    q0 = np.array([-1.2, 9.0, 0.0])
    # V3 at x = −1.7 meets the chamfer y = −(x + a) = 1.15 after falling 9 − 6 − 1.15
    s_hit = 9.0 - 6.0 - 1.15
    # ... and slides 1.15·√2 along it to the mouth corner (−0.55, 0)
    s_end = s_hit + 1.15 * R2 / np.hypot(*v)
    res = simulate(task, A, [q0], record=True, dt=0.05)
    p = res.paths[0]
    assert res.states[0][:2] == ["free", "E3-V3"]
    segs = _segments(p["state"])        # an event pose is recorded under the state it ends
    st, _, i1 = segs[1]
    i0 = segs[0][2]
    assert st == "E3-V3"
    assert abs(p["time"][i0] - s_hit) < 1e-9
    assert abs(res.first_contact[0] - s_hit) < 1e-9          # the free fall, exactly
    assert res.contact_time[0] <= res.time[0] - s_hit + 1e-12
    assert abs(p["time"][i1] - s_end) < 1e-6
    qc = q0 + np.array([0.0, -s_hit, 0.0])
    for k in range(i0, i1 + 1):
        want = qc + np.append(v, 0.0) * (p["time"][k] - s_hit)
        assert np.max(np.abs(p["q"][k] - want)) < 1e-6, (k, p["q"][k], want)
    assert np.allclose(v / np.hypot(*v), [1 / R2, -1 / R2], atol=1e-12)   # along the chamfer


# ----------------------------------------------------------------------------
# An independent integration: solve_ivp with event functions
# ----------------------------------------------------------------------------
def _pair_gap(task, c, q):
    """Signed gap and foot of one contact pair at q (own arithmetic, not the simulator's)."""
    x, y, th = q
    R = rot2(th)
    if c.kind == "EV":
        a1 = task.fixed[c.fixed]
        e = task.fixed[(c.fixed + 1) % len(task.fixed)] - a1
        Le = np.hypot(*e)
        e = e / Le
        p = R @ task.peg[c.peg] + [x, y] - a1
        return e[0] * p[1] - e[1] * p[0], e @ p, Le
    v1 = task.peg[c.peg]
    u = task.peg[(c.peg + 1) % len(task.peg)] - v1
    Le = np.hypot(*u)
    u = u / Le
    b = R.T @ (task.fixed[c.fixed] - [x, y]) - v1
    return -(u[0] * b[1] - u[1] * b[0]), u @ b, Le


def _reference(task, A, mu, q0, state_seq, t_max=80.0):
    """Integrate the same quasi-static motion with solve_ivp (DOP853, rtol = atol = 1e-12),
    switching held sets along ``state_seq``; each switch is located by an event function
    of the next state (a new pair's gap, a held δ at an edge end, or a held φ at 0)."""
    t0 = task.t0

    def twist(q, contacts):
        if not contacts:
            return t0, np.zeros(2), True
        pts, nrm = [], []
        for c in contacts:
            r, n, _ = contact_geometry(task, c, q)
            pts.append(r); nrm.append(n)
        while len(pts) < 2:
            pts.append(np.zeros(2)); nrm.append(np.array([0.0, 1.0]))
        wn, wt = contact_wrenches(np.array([pts]), np.array([nrm]))
        m = resolve_motion(A, wn, wt, [len(contacts)], t0, mu)
        return m.t[0, 0], m.phi[0, 0], bool(m.valid[0, 0])

    def held_phi(q, contacts):
        """φ of every contact held (docs/theory.md §5), continued through 0:
        φ = −(Nᵀ·A·W)⁻¹·Nᵀ·t0 with w = w_n + μ'·s·w_t, s = −sign(w_t·t0)."""
        pts, nrm = zip(*[contact_geometry(task, c, q)[:2] for c in contacts])
        wn, wt = contact_wrenches(np.array(pts), np.array(nrm))
        W = wn - mu * np.sign(wt @ t0)[:, None] * wt
        return np.linalg.solve(wn @ A @ W.T, -(wn @ t0))

    def rhs(_, q, contacts):
        t, _, _ = twist(q, contacts)
        v = rot2(q[2]) @ t[:2]
        return [v[0], v[1], t[2]]

    times, poses = [], []
    q, tm = np.array(q0, float), 0.0
    for k, sid in enumerate(state_seq):
        cur = [] if sid == "free" else list(parse_state(task, sid))
        nxt = None if k + 1 == len(state_seq) else state_seq[k + 1]
        ev = []
        if nxt is None:
            ev.append(lambda s, q, *_: q[1] - task.y_assembled)
        else:
            new = [] if nxt == "free" else list(parse_state(task, nxt))
            for c in new:
                if c not in cur:
                    ev.append(lambda s, q, *_, c=c: _pair_gap(task, c, q)[0])
            for c in cur:
                if c not in new:
                    ev.append(lambda s, q, *_, c=c: _pair_gap(task, c, q)[1])
                    ev.append(lambda s, q, *_, c=c: _pair_gap(task, c, q)[2] - _pair_gap(task, c, q)[1])
                    j = cur.index(c)
                    ev.append(lambda s, q, *_, j=j, cur=cur: held_phi(q, cur)[j])
        for e in ev:
            e.terminal = True
            e.direction = -1
        sol = solve_ivp(rhs, (tm, tm + t_max), q, method="DOP853", rtol=1e-12, atol=1e-12,
                        events=ev, args=(cur,))
        hit = [(te[0], ye[0]) for te, ye in zip(sol.t_events, sol.y_events) if len(te)]
        assert hit, f"reference found no event leaving {sid}"
        tm, q = min(hit, key=lambda x: x[0])
        times.append(tm)
        poses.append(q.copy())
    return np.array(times), np.array(poses)


@pytest.mark.parametrize("case", [
    # rect AR 6, friction 0.3, a coupled A: chamfer, free, two-point, wall
    ("rect", 6.0, 0.3, "coupled", [-1.0, 11.0, -0.03]),
    # stake AR 6, frictionless (μ' = 0), the RCC: chamfer, wall, two-point
    ("stake", 6.0, 0.0, "rcc", [-0.3, 7.5, 0.04]),
])
def test_paths_match_an_independent_solve_ivp_integration(case):
    shape, ar, mu, kind, q0 = case
    task = make_task(shape, ar, mu)
    A = (rcc_admittance(task) if kind == "rcc" else
         np.array([[1.0, 0.1, -0.4], [0.1, 0.5, 0.05], [-0.4, 0.05, 0.3]]))
    res = simulate(task, A, [q0], record=True, dt=0.01)
    assert res.outcomes == ["assembled"], (res.outcomes, res.states)
    p = res.paths[0]
    segs = _segments(p["state"])
    seq = [s for s, _, _ in segs]
    assert len([s for s in seq if s != "free"]) >= 2            # a state change on the way
    assert np.ptp(p["q"][:, 2]) > 0.01                           # rotation
    ends_t = np.array([p["time"][i1] for _, _, i1 in segs])
    ends_q = np.array([p["q"][i1] for _, _, i1 in segs])
    rt, rq = _reference(task, A, mu, q0, seq)
    assert np.max(np.abs(ends_t - rt)) < 1e-6, (seq, ends_t, rt)
    assert np.max(np.abs(ends_q - rq)) < 1e-6, (seq, ends_q, rq)


# ----------------------------------------------------------------------------
# Free-flight time of impact against shapely
# ----------------------------------------------------------------------------
def _toi_bisection(task, q0, s_hi):
    """First s with a positive shapely overlap area along q0 moved by t0, by bisection."""
    d = rot2(q0[2]) @ task.t0[:2]

    def area(s):
        return overlap_area(task, (q0 + np.array([d[0], d[1], 0.0]) * s)[None])[0]

    lo, hi = 0.0, s_hi
    assert area(lo) == 0.0 and area(hi) > 0.0
    for _ in range(64):
        mid = 0.5 * (lo + hi)
        if area(mid) > 0.0:
            hi = mid
        else:
            lo = mid
    return hi


@pytest.mark.parametrize("shape,ar,kinds_want", [("rect", 6.0, {"E"}), ("tri", 3.0, {"E", "V"}),
                                                ("stake", 6.0, {"E", "V"})])
def test_free_flight_time_of_impact_matches_shapely_bisection(shape, ar, kinds_want):
    """(A rect peg translating along its axis meets a corner only with its side, which
    stays parallel: its first contacts are all edge-vertex.  Slanted tip edges meet the
    mouth corners: vertex-edge.)"""
    task = make_task(shape, ar, 0.3)
    q = _random_starts(task, 40, seed=11)
    q = q[np.argsort(q[:, 1])][:24]                  # the lower starts: tips in the mouth too
    res = simulate(task, np.eye(3), q, record=True, max_steps=150)
    kinds = set()
    for k in range(len(q)):
        p = res.paths[k]
        segs = _segments(p["state"])
        if segs[0][0] != "free" or len(res.states[k]) < 2:
            continue
        s_sim = p["time"][segs[0][2]]
        s_ref = _toi_bisection(task, q[k], s_sim + 1e-3)
        assert abs(s_sim - s_ref) < 1e-9, (q[k], res.states[k], s_sim, s_ref)
        kinds.add(res.states[k][1][0])
    assert kinds == kinds_want, kinds              # vertex-edge and edge-vertex first contacts


# ----------------------------------------------------------------------------
# No penetration, before any projection; μ' = 0, two-point states, transitions
# ----------------------------------------------------------------------------
@pytest.mark.parametrize("shape,ar,mu", [("rect", 6.0, 0.0), ("rect", 6.0, 0.3),
                                         ("stake", 6.0, 0.3), ("tri", 3.0, 0.0)])
def test_no_step_penetrates_before_projection(shape, ar, mu):
    task = make_task(shape, ar, mu)
    q = _random_starts(task, 24, seed=3)
    res = simulate(task, np.eye(3), q, record=True)
    n_two = n_trans = 0
    for k in range(len(q)):
        raw = res.paths[k]["q_raw"]
        area = overlap_area(task, raw)
        assert area.max() < 1e-9, (q[k], res.states[k], int(area.argmax()), area.max())
        n_two += any(" " in s for s in res.states[k])
        n_trans += len(res.states[k]) - 1
    assert n_two > 0 and n_trans > len(q)


# ----------------------------------------------------------------------------
# Whitney 1982
# ----------------------------------------------------------------------------
def _wall_slider(task):
    """A decoupled at V3 (a compliance centre at the contact point): a force through V3
    makes no rotation, so V3 sliding on the wall E4 keeps θ (μ' = 0)."""
    cx, cy = task.peg[2]
    Tw = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [cy, -cx, 1.0]])
    return Tw.T @ np.diag([1.0, 1.0, 0.05]) @ Tw


@pytest.mark.parametrize("ar,theta_deg", [(6.0, -2.0), (6.0, -4.0), (20.0, -0.6)])
def test_two_point_contact_begins_at_whitneys_depth(ar, theta_deg):
    """A peg of width d tilted by θ, its corner sliding down one wall of a hole of width
    D, first touches the opposite mouth corner when d·cos θ + ℓ·sin|θ| = D, i.e. at
    depth ℓ = (D − d·cos θ)/sin|θ| along its side (≈ c·D/|θ|, c = (D − d)/D)."""
    task = rect_task(ar, mu=0.0)
    th = math.radians(theta_deg)
    d, D = 1.0, 1.0 + task.clearance
    ell = (D - d * math.cos(th)) / math.sin(abs(th))
    c = (D - d) / D
    assert abs(ell - c * D / abs(th)) < 0.6 * d * abs(th)        # the small-angle form
    A = _wall_slider(task)
    q0 = single_config(task, "E4-V3", 0.2, th)                    # tip corner on the wall
    res = simulate(task, A, [q0], record=True, dt=0.05)
    p = res.paths[0]
    assert res.states[0][:2] == ["E4-V3", "V7-E4 E4-V3"], res.states
    k = _segments(p["state"])[0][2]                               # the two-point event pose
    (cv,) = parse_state(task, "V7-E4")
    _, _, delta = contact_geometry(task, cv, p["q"][k])            # ℓ: mouth corner from V4
    assert abs(p["q"][k, 2] - th) < 1e-9                          # θ held on the way
    assert abs(float(delta) - ell) < 1e-6, (float(delta), ell)


def _two_point_wrenches(task, theta):
    q, dl = two_point_config(task, "V7-E4 E4-V3", theta)
    cs = ConfigSet.from_ids(task, ["V7-E4 E4-V3"], q[None])
    return cs, float(dl[0])



def _applied_admittance(F):
    """An SPD A with A·F = t0: the control law's applied wrench is then F (A⁻¹t0 = F)."""
    t0 = np.array([0.0, -1.0, 0.0])
    F = np.asarray(F, float)
    assert t0 @ F > 0
    P = np.eye(3) - np.outer(F, F) / (F @ F)
    return np.outer(t0, t0) / (t0 @ F) + P


# Whitney's jamming diagram (docs/theory.md §5).  Coordinates: X = F_x/F_z, Y = M/(r·F_z),
# the applied force in the world frame with F_z = −F_y > 0 pushing in, M counter-clockwise
# about the peg's tip centre, r = d/2.  Tilt σ = sign θ: θ < 0 holds the left tip corner
# on the left wall (E4-V3) and the right mouth corner on the peg's right side (V7-E4),
# θ > 0 the mirror image.  In these signs Whitney's parallelogram has the vertices
# (σ/μ, −σ) (the tip corner's force alone on its cone edge) and (−σ/μ, σ(1 + 2λ)) (the
# mouth corner's), λ = ℓ/(2rμ), and the two-point side of tilt σ is
# Y = σλ − μ(1 + λ)·X between them; the one-point sides are X = ±1/μ.
R_PEG = 0.5
TILTS = {-1: "V7-E4 E4-V3", 1: "V4-E2 E6-V4"}
JAMS = (MODE_STICK_ONE, MODE_STICK_TWO, MODE_JAM)


def _whitney_wrench(task, theta, X, Y):
    """Body wrench (at the body origin) of the applied (X, Y) with F_z = 1."""
    X, Y = np.broadcast_arrays(np.asarray(X, float), np.asarray(Y, float))
    f = np.stack([X, -np.ones_like(X)], -1) @ rot2(theta)          # world → body
    tx, ty = task.tip
    m = Y * R_PEG + tx * f[..., 1] - ty * f[..., 0]                 # moment about T → origin
    return np.concatenate([f, m[..., None]], -1)


def _whitney_xy(task, theta, F):
    fw = F[..., :2] @ rot2(theta).T                                # body → world
    tx, ty = task.tip
    mt = F[..., 2] - (tx * F[..., 1] - ty * F[..., 0])
    return np.stack([fw[..., 0], mt / R_PEG], -1) / (-fw[..., 1:2])


def _diagram(task, sigma, theta, mu):
    """The two-point state of tilt σ at θ, its contact points (body), the cone edge of
    each contact that resists insertion, and the diagram's vertex of each: the applied
    (X, Y) that contact's force alone balances, on that edge."""
    state = TILTS[sigma]
    q, _ = two_point_config(task, state, theta)
    cs = ConfigSet.from_ids(task, [state], q[None])
    R = rot2(theta)
    d = dict(cs=cs, theta=theta, kind=[], p=[], edge=[], vertex=[])
    for i, c in enumerate(parse_state(task, state)):
        p, _, _ = contact_geometry(task, c, q)
        wn, wt = cs.wn[0, i], cs.wt[0, i]
        s = 1.0 if (R @ wt[:2])[1] > 0 else -1.0                    # friction force upwards
        g = wn + mu * s * wt
        d["kind"].append(c.kind)
        d["p"].append(np.asarray(p, float))
        d["edge"].append(g)
        d["vertex"].append(_whitney_xy(task, theta, -g))
    d["vertex"] = np.array(d["vertex"])
    d["ell"] = float(d["p"][d["kind"].index("VE")][1] - task.tip[1])   # mouth corner above the tip
    d["lam"] = d["ell"] / (2 * R_PEG * mu)
    return d


def _centred(p, c=0.05, a=1.0):
    """An admittance with its compliance centre at body point p: a force through p
    translates the peg (a·f), a couple turns it about p (c·m)."""
    S = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [p[1], -p[0], 1.0]])
    return S.T @ np.diag([a, a, c]) @ S


def _apply(d, A, XY, mu, task):
    """Motions under A with the applied wrench F(X, Y) (t0 = A·F), both models."""
    XY = np.atleast_2d(XY)
    F = _whitney_wrench(task, d["theta"], XY[:, 0], XY[:, 1])
    n = len(F)
    cs = d["cs"]
    wn, wt, nc = np.repeat(cs.wn, n, 0), np.repeat(cs.wt, n, 0), np.repeat(cs.nc, n)
    mc = resolve_coulomb(A[None], wn, wt, nc, F @ A, mu)
    mr = [resolve_motion(A[None], wn[:1], wt[:1], nc[:1], F[k] @ A, mu) for k in range(n)]
    return F, mc, mr


def _thesis_agrees(cs, A, F, m, mc, k, held):
    """The thesis model (resolve_motion) against the Coulomb motion mc at sample k:
    where the nominal motion A·F drives every held contact's sliding the way it goes
    (friction fixed by the nominal sliding, docs/theory.md §5) it finds the same motion;
    where it does not, it has none."""
    slip0 = cs.wt[0] @ (A @ F)
    slip = cs.wt[0] @ mc.t[0, k]
    if all(np.sign(slip0[j]) == np.sign(slip[j]) for j in held):
        assert m.valid[0, 0] and m.mode[0, 0] == mc.mode[0, k]
        np.testing.assert_allclose(m.t[0, 0], mc.t[0, k], atol=1e-12)
    else:
        assert not m.valid[0, 0]


def _world_velocity(d, t, p):
    return point_velocity(t, p) @ rot2(d["theta"]).T


@pytest.mark.parametrize("ar,theta", [(6.0, 0.03), (20.0, 0.01), (200.0, 0.001)])
def test_jamming_diagram_vertices_are_whitneys(ar, theta):
    """The diagram's vertices and two-point sides from the library's contact wrenches: in
    closed form (exact planar geometry) a vertex is (X_i, −(ρ_x + ρ_y·X_i)/r), X_i =
    −f_x/f_y of the world cone-edge force f and ρ the contact point from the tip; at
    small θ they are Whitney's, to first order in θ."""
    mu = 0.3
    # the default y bound (24.5 W) would leave a 200 W peg below the rim at its highest start
    task = rect_task(ar, mu=mu, bounds=Bounds(y_tip=(0.0, ar + 4.5)))
    for sigma in (-1, 1):
        th = sigma * theta
        d = _diagram(task, sigma, th, mu)
        lam = d["lam"]
        assert abs(d["ell"] - (1.1 - math.cos(th)) / math.sin(abs(th))) < 1e-9   # the depth ℓ
        for i in (0, 1):
            f = rot2(th) @ d["edge"][i][:2]
            rho = rot2(th) @ (d["p"][i] - np.array(task.tip))
            X = -f[0] / f[1]
            np.testing.assert_allclose(d["vertex"][i], [X, -(rho[0] + rho[1] * X) / R_PEG],
                                       rtol=1e-12, atol=1e-12)
            want = ([sigma / mu, -sigma] if d["kind"][i] == "EV"
                    else [-sigma / mu, sigma * (1 + 2 * lam)])
            err = np.abs(d["vertex"][i] - want)
            bound = 5 * theta * np.maximum(1.0, np.abs(want))
            assert np.all(err <= bound), (sigma, i, d["vertex"][i], want)
        (x0, y0), (x1, y1) = d["vertex"]
        slope = (y1 - y0) / (x1 - x0)
        icpt = y0 - slope * x0
        assert abs(slope / (-mu * (1 + lam)) - 1) <= 3 * theta, (slope, -mu * (1 + lam))
        assert abs(icpt / (sigma * lam) - 1) <= 3 * theta, (icpt, sigma * lam)


@pytest.mark.parametrize("sigma", [-1, 1])
def test_jamming_diagram_two_point_sides(sigma):
    """Each two-point side: the applied forces that both contacts balance on their
    insertion-resisting cone edges (both sliding).  Just outside, −F is inside the cone
    of the four edges: the peg is held at rest (MODE_JAM, t = 0, the reported forces in
    equilibrium with F and inside both cones); just inside, both contacts slide into the
    hole.  The statics do not involve A; the side is checked under five admittances."""
    mu = 0.3
    task = rect_task(6.0, mu=mu)
    d = _diagram(task, sigma, sigma * 0.03, mu)
    V0, V1 = d["vertex"]
    side = V1 - V0
    nrm = np.array([-side[1], side[0]]) / np.hypot(*side)
    nrm *= -sigma * np.sign(nrm[1])                               # into the parallelogram
    fr = np.array([0.1, 0.3, 0.5, 0.7, 0.9])
    P = V0 + fr[:, None] * side
    cs = d["cs"]
    W = np.stack([cs.wn[0, 0], cs.wt[0, 0], cs.wn[0, 1], cs.wt[0, 1]], 1)
    agree = 0
    for A in (_centred(task.tip, 0.05), _centred(task.tip, 1.0), _centred(d["p"][0], 1.0),
              _centred(d["p"][1], 1.0), _centred((0.0, -3.0), 0.2, 3.0)):
        for eps in (1e-6, 1e-3):
            F, mc, mr = _apply(d, A, P + eps * nrm, mu, task)          # inside: slides
            assert np.all(mc.valid) and np.all(mc.mode == MODE_BOTH), mc.mode
            for i in (0, 1):
                assert np.all(_world_velocity(d, mc.t[0], d["p"][i])[:, 1] < 0)   # slips in
            for k, m in enumerate(mr):
                _thesis_agrees(cs, A, F[k], m, mc, k, [0, 1])
                agree += bool(m.valid[0, 0])
            F, mc, mr = _apply(d, A, P - eps * nrm, mu, task)          # outside: held at rest
            assert np.all(mc.valid) and np.all(mc.mode == MODE_JAM), mc.mode
            assert np.all(mc.t == 0.0)
            x = np.stack([mc.phi[0, :, 0], mc.psi[0, :, 0], mc.phi[0, :, 1], mc.psi[0, :, 1]], -1)
            np.testing.assert_allclose(x @ W.T, -F, atol=1e-9 * np.abs(F).max())
            assert np.all(np.abs(mc.psi[0]) <= mu * mc.phi[0] * (1 + 1e-9))
            assert not any(m.valid[0, 0] for m in mr)                # the thesis model: no motion
    assert agree >= 30                                            # of 50 inside points
    # the control law's own t0 (A chosen with A·F = t0, as in the simulator)
    for eps, inside in ((1e-3, True), (-1e-3, False)):
        for XY in P + eps * nrm:
            F = _whitney_wrench(task, d["theta"], *XY)
            A = _applied_admittance(F)
            mc = resolve_coulomb(A[None], cs.wn, cs.wt, cs.nc, task.t0, mu)
            m = resolve_motion(A[None], cs.wn, cs.wt, cs.nc, task.t0, mu)
            assert mc.valid[0, 0] and mc.mode[0, 0] == (MODE_BOTH if inside else MODE_JAM)
            assert m.valid[0, 0] == inside and (not inside or m.t[0, 0] @ task.t0 > 0)


@pytest.mark.parametrize("sigma,contact", [(-1, 0), (-1, 1), (1, 0), (1, 1)])
def test_jamming_diagram_one_point_sides(sigma, contact):
    """Each one-point side X = X_i (±1/μ at small θ): the force ratio at which contact
    i's force alone, on its cone edge, balances the applied force, the other contact
    at zero force.  With the compliance centre at that contact (a couple turns the peg
    about it, as Whitney's one-point analysis assumes) the other contact separates
    along the whole side; just inside, contact i slides into the hole; just outside, it
    sticks and the peg only turns about it (MODE_STICK_*: no sliding, the peg does not
    advance).  The thesis model slides inside and has no valid motion outside."""
    mu = 0.3
    task = rect_task(6.0, mu=mu)
    d = _diagram(task, sigma, sigma * 0.03, mu)
    i, o = contact, 1 - contact
    Vi, Vo = d["vertex"][i], d["vertex"][o]
    inward = np.sign(Vo[0] - Vi[0])
    fr = np.array([0.05, 0.3, 0.5, 0.7, 0.95])
    Y = Vi[1] - sigma * fr * 2 * d["lam"]                         # along the parallelogram side
    slide, stick = (MODE_ONE, MODE_STICK_ONE) if i == 0 else (MODE_TWO, MODE_STICK_TWO)
    for c in (0.05, 1.0, 20.0):
        A = _centred(d["p"][i], c)
        for eps in (1e-6, 1e-3):
            XY = np.stack([np.full_like(Y, Vi[0] + inward * eps), Y], -1)
            F, mc, mr = _apply(d, A, XY, mu, task)                   # inside: slides
            assert np.all(mc.valid) and np.all(mc.mode == slide), mc.mode
            assert np.all(_world_velocity(d, mc.t[0], d["p"][i])[:, 1] < 0)
            for k, m in enumerate(mr):
                _thesis_agrees(d["cs"], A, F[k], m, mc, k, [i])
                assert m.valid[0, 0]
            XY[:, 0] = Vi[0] - inward * eps
            _, mc, mr = _apply(d, A, XY, mu, task)                   # outside: sticks
            assert np.all(mc.valid) and np.all(mc.mode == stick), mc.mode
            v = _world_velocity(d, mc.t[0], d["p"][i])
            assert np.all(np.abs(v) <= 1e-12 * np.abs(mc.t[0]).max())        # turns about it
            assert np.all(np.abs(mc.t[0, :, 2]) > 0)
            assert np.all(np.abs(mc.psi[0, :, i]) < mu * mc.phi[0, :, i])
            assert not any(m.valid[0, 0] for m in mr)


def test_one_point_side_follows_the_compliance_centre():
    """Away from the contact's own compliance centre the one-point side tilts about its
    vertex: sticking needs the contact force f = −F_f + k_f·(ξ·F)/(ξ·A⁻¹ξ) inside the
    cone, ξ the rotation about the contact point and k_f the force of A⁻¹ξ (zero only
    for a compliance centre at the contact).  Whitney's wrist, centred at the tip,
    moves the mouth corner's side from X ≈ 3.0 to X ≈ 3.7–5.2 (θ = −0.03, rotational
    compliance 1)."""
    mu = 0.3
    task = rect_task(6.0, mu=mu)
    d = _diagram(task, -1, -0.03, mu)
    A = _centred(task.tip, 1.0)
    i = d["kind"].index("VE")
    p = d["p"][i]
    xi = np.array([p[1], -p[0], 1.0])
    k = np.linalg.solve(A, xi)
    e = d["edge"][i][:2]

    def cross(X, Y):
        F = _whitney_wrench(task, d["theta"], X, Y)
        f = -F[:2] + k[:2] * (xi @ F) / (xi @ k)
        return f[0] * e[1] - f[1] * e[0]

    Vi = d["vertex"][i]
    assert abs(cross(*Vi)) < 1e-12                                 # through the vertex
    slide, stick = (MODE_ONE, MODE_STICK_ONE) if i == 0 else (MODE_TWO, MODE_STICK_TWO)
    for Y in Vi[1] + np.array([0.3, 0.5, 0.7, 0.95]) * 2 * d["lam"]:
        X = -cross(0.0, Y) / (cross(1.0, Y) - cross(0.0, Y))
        assert X > Vi[0] + 0.5                                     # not Whitney's X = X_i
        _, mc, _ = _apply(d, A, [[X - 1e-6, Y], [X + 1e-6, Y], [Vi[0] + 0.1, Y]], mu, task)
        assert mc.mode[0].tolist() == [slide, stick, slide]


@pytest.mark.parametrize("sigma", [-1, 1])
def test_jamming_diagram_whole_plane(sigma):
    """With a wrist compliant in translation against rotation (a/(c·ℓ²) ≈ 10³, so
    that k_f → 0 at both contacts) the whole diagram holds at once: every applied (X, Y)
    of a 49 × 81 grid more than a hair (0.02 in X, 0.05 in Y) inside tilt σ's part of the
    parallelogram (between the one-point sides, on the inner side of its own two-point
    side) moves the peg in; every one outside jams (MODE_JAM or MODE_STICK_*), and the
    thesis model has no valid motion there.  Beyond the other tilt's two-point side the
    peg still moves: it turns towards the opposite two-point contact, where that side
    decides."""
    mu = 0.3
    task = rect_task(6.0, mu=mu)
    d = _diagram(task, sigma, sigma * 0.03, mu)
    (x0, y0), (x1, y1) = d["vertex"]
    xl, xr = sorted([x0, x1])
    X, Y = np.meshgrid(np.linspace(-6, 6, 49), np.linspace(-40, 40, 81))
    X, Y = X.ravel(), Y.ravel()
    yline = y0 + (X - x0) * (y1 - y0) / (x1 - x0)
    beyond = -sigma * (Y - yline)                                  # > 0 on the inner side
    inside = (X > xl + 0.02) & (X < xr - 0.02) & (beyond > 0.05)
    outside = (X < xl - 0.02) | (X > xr + 0.02) | (beyond < -0.05)
    XY = np.stack([X, Y], -1)[inside | outside]
    inside = inside[inside | outside]
    A = _centred(task.tip, 1e-4)
    F, mc, mr = _apply(d, A, XY, mu, task)
    tip_v = _world_velocity(d, mc.t[0], np.array(task.tip))
    moves = mc.valid[0] & ~np.isin(mc.mode[0], JAMS) & (tip_v[:, 1] < 0)
    jams = mc.valid[0] & np.isin(mc.mode[0], JAMS)
    assert np.all(moves[inside]) and np.all(jams[~inside])
    assert {int(m) for m in mc.mode[0, ~inside]} == set(JAMS)
    valid_rm = np.array([m.valid[0, 0] for m in mr])
    assert np.all(valid_rm == inside)


def test_wedging_needs_two_point_contact_shallower_than_mu_d():
    """Wedging: the two contact forces can balance each other inside their friction
    cones (a self-equilibrated pair along the line joining the contacts).  Whitney: this
    is possible only if two-point contact occurs at depth ℓ < μ·d."""
    task = rect_task(6.0, mu=0.3)
    for mu in (0.1, 0.3, 0.6):
        for theta in -np.linspace(0.09, 0.5, 24):
            cs, ell = _two_point_wrenches(task, theta)
            if not np.isfinite(ell) or ell <= 0 or ell >= task.length:
                continue
            wn, wt = cs.wn[0], cs.wt[0]
            M = np.stack([wn[0], wt[0], wn[1], wt[1]], 1)            # 3 × 4
            null = np.linalg.svd(M)[2][-1]
            null = null / null[0]
            wedge = (null[2] > 0) and abs(null[1]) <= mu and abs(null[3]) <= mu * null[2]
            if wedge:
                assert ell < mu * 1.0 * 1.0001 + abs(theta), (mu, theta, ell)
            if ell < mu * 1.0 * 0.7 and abs(theta) < 0.3:
                assert wedge, (mu, theta, ell)


# ----------------------------------------------------------------------------
# Certified admittances from data/: error reduction along paths; above μ_max
# ----------------------------------------------------------------------------
@pytest.mark.parametrize("shape,ar", [("rect", 6.0), ("tri", 3.0), ("stake", 6.0)])
def test_certified_admittance_reduces_every_vertex_error_in_contact(shape, ar):
    task = make_task(shape, ar, 0.3)
    path, rec = selected_record(task, "velocity")
    if rec["result"]["status"] != "optimal" or rec["certification"]["violations"]:
        pytest.skip(f"{path.name} is not certified")
    A = np.array(rec["result"]["admittance"])
    q = _random_starts(task, 200, seed=7)
    res = simulate(task, A, q, record=True)
    checked = 0
    b = task.bounds
    for k in range(len(q)):
        p = res.paths[k]
        qq, st, tm = p["q"], p["state"], p["time"]
        T = tip_world(task, qq)
        inb = ((T[:, 0] >= b.x_tip[0]) & (T[:, 0] <= b.x_tip[1]) & (qq[:, 2] >= b.theta[0])
               & (qq[:, 2] <= b.theta[1]))
        err = np.linalg.norm(np.einsum("kij,nj->kni", rot2(qq[:, 2]), task.peg)
                             + qq[:, None, :2] - task.peg, axis=-1)
        for i in range(len(qq) - 1):
            if st[i] == "free" or st[i + 1] != st[i] or not (inb[i] and inb[i + 1]):
                continue
            live = err[i] > 1e-6
            dt = tm[i + 1] - tm[i]
            assert np.all(err[i + 1][live] <= err[i][live] - 0.5 * task.margin_min * dt), \
                (q[k], st[i], qq[i], err[i], err[i + 1])
            checked += 1
    assert checked > 2000


def test_admittance_above_its_mu_max_sticks_and_fails():
    task = rect_task(6.0, 0.3)
    _, rec = selected_record(task, "velocity")
    A = np.array(rec["result"]["admittance"])
    mu_max = rec["result"]["mu_max"]
    # the named start: tip over the hole's centre, tilted 3.8°, landing on the right
    # chamfer; it assembles at the design μ and at μ_max without leaving the bounds; at
    # 1.1·μ_max its contact on the chamfer sticks (Coulomb friction, docs/theory.md
    # §5.1) and the peg pivots about it until it tips past 45°
    start = [0.0, 8.7, 0.067]
    for mu in (0.3, mu_max):
        res = simulate(task, A, [start], mu=mu)
        assert res.outcomes == ["assembled"] and not res.left_bounds[0], (mu, res.states)
    high = simulate(task, A, [start], mu=1.1 * mu_max)
    assert high.outcomes[0] in ("jammed", "stalled", "out_of_bounds"), (mu_max, high.outcomes)
    assert high.states[0] == ["free", "E7-V4"] and high.branch_final == ["pivot"]


# ----------------------------------------------------------------------------
# Bad input and the record
# ----------------------------------------------------------------------------
def test_bad_starts_and_admittances_are_named():
    task = rect_task(6.0)
    with pytest.raises(StartError, match=r"start 1 q = \[0.3, 1.0, 0.0\] penetrates"):
        simulate(task, np.eye(3), [[0.0, 9.0, 0.0], [0.3, 1.0, 0.0]])
    with pytest.raises(StartError, match=r"start 0 q = \[5.0, 9.0, 0.0\] is outside"):
        simulate(task, np.eye(3), [[5.0, 9.0, 0.0]])
    with pytest.raises(AdmittanceError, match=r"admittance \[\[1.0, 0.0, 0.0\], \[0.0, -1.0"):
        simulate(task, np.diag([1.0, -1.0, 1.0]), [[0.0, 9.0, 0.0]])
    with pytest.raises(AdmittanceError, match="not symmetric"):
        simulate(task, [[1.0, 0.5, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]], [[0.0, 9.0, 0.0]])


def test_record_fields_are_consistent():
    task = rect_task(6.0, 0.3)
    A = admittance(task, "velocity")
    q = _random_starts(task, 12, seed=5)
    res = simulate(task, A, q, record=True)
    assert set(res.outcomes) <= set(OUTCOMES) and len(res) == 12
    asm = res.outcome == 0
    assert np.all(np.isfinite(res.insertion_time[asm])) and np.all(np.isnan(res.insertion_time[~asm]))
    assert np.all(res.final_rms[asm] < 0.25)
    # each path's summaries agree with its recorded poses: the tip's arc length with the
    # polyline through them (steps of dt = 0.05, so equal to ~1e-8), |θ| with their peak
    for k in range(12):
        Q = np.asarray(res.paths[k]["q"])
        poly = np.linalg.norm(np.diff(tip_world(task, Q), axis=0), axis=1).sum()
        assert res.path_length[k] == pytest.approx(poly, rel=1e-6)
        assert res.theta_max[k] == np.abs(Q[:, 2]).max()
    # the peak φ is the largest over the pairs held, positive exactly when a contact was
    # held; a path starts 'free' exactly when its first contact comes later
    assert np.array_equal(res.phi_max, res.phi_pairs.max(1))
    assert np.array_equal(res.phi_max > 0, res.contact_time > 0)
    assert [s[0] == "free" for s in res.states] == list(res.first_contact > 0)


def test_simulate_command(capsys, tmp_path):
    from admlib.cli import main
    # rect AR 3 at μ 0.7 under the identity: of the 20 paths 9 fail inside the bounds, 2
    # after leaving them
    assert main(["simulate", "--shape", "rect", "--ar", "3", "--mu", "0.7", "--admittance",
                 "identity", "--starts", "20", "--seed", "2", "--protocol", "height",
                 "--json"]) == 0
    out = __import__("json").loads(capsys.readouterr().out)
    assert out["starts"] == 20 and sum(out[k] for k in OUTCOMES) == 20
    # the same 20 starts simulated directly: the counts the command printed
    task = make_task("rect", 3, 0.7)
    res = simulate(task, np.eye(3), random_starts(task, 20, np.random.default_rng(2)))
    assert {k: out[k] for k in OUTCOMES} == res.counts()
    assert out["failed_in_bounds"] == int(np.sum((res.outcome != 0) & ~res.left_bounds))
    assert main(["simulate", "--shape", "rect", "--ar", "6", "--admittance",
                 str(tmp_path / "nope.json"), "--starts", "5"]) == 2
    assert "nope.json" in capsys.readouterr().err


@pytest.mark.parametrize("engine", ["quasistatic", "mujoco"])
def test_simulate_command_engine_and_frame(capsys, engine):
    """``--engine`` and ``--nominal-frame`` answer the question asked: the counts are those
    of that engine, in that frame, on the gap protocol's starts (and the JSON names them)."""
    from admlib.cli import main
    from admlib.simulate.starts import draw_starts
    argv = ["simulate", "--shape", "rect", "--ar", "6", "--mu", "0.3", "--admittance",
            "velocity", "--starts", "6", "--seed", "3", "--engine", engine,
            "--nominal-frame", "world", "--json"]
    assert main(argv) == 0
    out = __import__("json").loads(capsys.readouterr().out)
    assert (out["engine"], out["nominal_frame"], out["protocol"]) == (engine, "world", "gap")
    task = make_task("rect", 6, 0.3)
    A = np.array(out["admittance_matrix"])
    q = draw_starts(task, 6, np.random.default_rng(3), "gap")
    if engine == "mujoco":
        from admlib.simulate.mjengine import simulate_mujoco
        res = simulate_mujoco(task, A, q, nominal_frame="world")
    else:
        res = simulate(task, A, q, nominal_frame="world")
    assert {k: out[k] for k in OUTCOMES} == res.counts()
    with pytest.raises(SystemExit) as e:                             # not a frame
        main(argv[:-3] + ["--nominal-frame", "body"])
    assert e.value.code == 2 and "'body'" in capsys.readouterr().err


# ----------------------------------------------------------------------------
# The approach (issue 16): the nominal frame and the start protocol
# ----------------------------------------------------------------------------
def test_world_frame_free_flight_falls_straight_down():
    """A peg tilted by 4.5° falls along its own axis in the tool frame (drifting by
    Δy·tan θ) and straight down in the world frame (x and θ kept), to its first contact."""
    task = rect_task(6.0, 0.3)
    th = math.radians(4.5)
    q0 = np.array([-6.0 * math.sin(th), 14.0, th])          # tip at x_T = 0, 8 W above the top
    out = {}
    for frame in ("tool", "world"):
        res = simulate(task, np.eye(3), [q0], record=True, nominal_frame=frame)
        p = res.paths[0]
        free = np.array([s == "free" for s in p["state"]])
        k = int(np.argmin(free)) - 1                             # the last free sample
        assert k > 0 and res.states[0][0] == "free" and len(res.states[0]) > 1
        out[frame] = p["q"][: k + 1], res.q_first[0]
    qw, firstw = out["world"]
    assert np.ptp(qw[:, 0]) < 1e-12 and np.ptp(qw[:, 2]) < 1e-12 and qw[-1, 1] < q0[1] - 6
    assert abs(firstw[0] - q0[0]) < 1e-12 and abs(firstw[2] - th) < 1e-12
    qt, _ = out["tool"]
    drift = (qt[:, 0] - q0[0]) / (q0[1] - qt[:, 1] + 1e-300)
    assert np.allclose(drift[1:], math.tan(th), rtol=1e-9)     # along the axis: dx/dy = tan θ


def test_nominal_frame_is_checked():
    with pytest.raises(ValueError, match="nominal_frame must be one of tool, world, got 'base'"):
        simulate(rect_task(6.0), np.eye(3), [[0.0, 9.0, 0.0]], nominal_frame="base")


def test_no_failure_comes_from_the_start_protocol_on_the_18_tasks():
    """Gap starts on rect, tri, stake × AR 2, 6, 12 × μ 0.3, 0.7, under every admittance
    and in both frames: every path reaches a first contact (none stops in free flight)
    and every first contact lies inside the misalignment bounds, so no failure can come
    from the protocol; in the world frame the first contact keeps the start's x_T and θ.
    The paths are cut 60 steps in (the first contact comes within a few free steps of
    0.2 W): what follows the first contact is the admittance's, not the protocol's.
    Free flight is t = t0 whatever A, so the first contact is the same under every
    admittance: checked for the identity and the nearly singular friction-selected A."""
    from admlib.geometry import bound_violation
    from admlib.simulate import simulate_many
    from admlib.simulate.starts import draw_starts
    bad, n = [], 0
    kinds = ("identity", "friction")
    for shape in ("rect", "tri", "stake"):
        for ar in (2.0, 6.0, 12.0):
            for mu in (0.3, 0.7):
                task = make_task(shape, ar, mu)
                q = draw_starts(task, 8, np.random.default_rng([3, int(ar), int(10 * mu)]))
                res = dict(zip(kinds, simulate_many(task, [admittance(task, k) for k in kinds], q,
                                                    frames=("tool", "world"), max_steps=60)))
                for frame in ("tool", "world"):
                    first = {}
                    for kind in kinds:
                        r = res[kind][frame]
                        first[kind] = r.q_first
                        touched = np.isfinite(r.first_contact)
                        out = np.ones(len(q), bool)
                        out[touched] = bound_violation(task, r.q_first[touched]) > 1e-9
                        for k in np.nonzero(out)[0]:
                            bad.append((shape, ar, mu, kind, frame, q[k].tolist(), r.outcomes[k]))
                        n += len(q)
                        if frame == "world":
                            T0, T1 = tip_world(task, q[touched]), tip_world(task, r.q_first[touched])
                            assert np.allclose(T0[:, 0], T1[:, 0], atol=1e-9)
                            assert np.allclose(q[touched, 2], r.q_first[touched, 2], atol=1e-12)
                    np.testing.assert_allclose(first["identity"], first["friction"], atol=1e-12)
    assert n == 18 * 2 * 2 * 8 and not bad, bad


# ----------------------------------------------------------------------------
# Coulomb sticking in the rollouts (issue 16, docs/theory.md §5.1)
# ----------------------------------------------------------------------------
def _stick_forces(A, wn, wt, t0):
    """One sticking contact by hand: (φ, ψ) with w_n·t = w_t·t = 0, t = t0 + A(φ w_n + ψ w_t)."""
    M = np.array([[wn @ A @ wn, wn @ A @ wt], [wt @ A @ wn, wt @ A @ wt]])
    return np.linalg.solve(M, -np.array([wn @ t0, wt @ t0]))


def _stick_consistent(A, wn, wt, t0, mu):
    phi, psi = _stick_forces(A, wn, wt, t0)
    return phi > 0 and abs(psi) < mu * phi


def test_jam_cause_rest_on_two_sticking_contacts():
    """A peg started in Whitney's two-point contact (tilt −0.03, μ 0.3) with an A whose
    applied wrench lies just outside the two-point side of his parallelogram: both
    contacts stick, as resolve_coulomb finds (MODE_JAM, the only mode), and the path
    is jammed at rest there."""
    mu = 0.3
    task = rect_task(6.0, mu=mu)
    d = _diagram(task, -1, -0.03, mu)
    V0, V1 = d["vertex"]
    side = V1 - V0
    nrm = np.array([-side[1], side[0]]) / np.hypot(*side)
    nrm *= np.sign(nrm[1])                                       # into the parallelogram
    F = _whitney_wrench(task, d["theta"], *(V0 + 0.5 * side - 1e-3 * nrm))
    A = _applied_admittance(F)
    cs = d["cs"]
    m = resolve_coulomb(A[None], cs.wn, cs.wt, cs.nc, task.t0, mu)
    assert m.mode[0, 0] == MODE_JAM and m.count[0, 0] == 1
    q, _ = two_point_config(task, "V7-E4 E4-V3", d["theta"])
    res = simulate(task, A, [q])
    assert res.outcomes == ["jammed"] and res.reason == ["at rest on two sticking contacts"]
    assert res.branch_final == ["rest"] and np.allclose(res.q_final[0], q)
    assert res.jam_causes()["rest"] == 1 and res.ambiguous[0] == 0


def test_jam_cause_pivot_on_one_sticking_contact():
    """The stake's tip on the 45° chamfer under friction 1.2 > tan 45°, pushed along
    its axis with A = I: the force through the tip needs no moment, the contact sticks
    (ψ within μ'φ) and the pivot about it has ω = 0, so the peg stays put."""
    from admlib.geometry import stake_task
    task = stake_task(6.0, 1.2)
    q0 = np.array([1.5, 0.95 + 6.0, 0.0])                       # tip at (1.5, 0.95) on E8
    res = simulate(task, np.eye(3), [q0])
    assert res.outcomes == ["jammed"] and res.reason == ["pivot on one sticking contact"], \
        (res.outcomes, res.reason, res.states)
    assert res.states[0] == ["E8-V3"] and res.branch_final == ["pivot"]
    assert np.allclose(res.q_final[0], q0) and res.jam_causes()["pivot"] == 1
    cs = ConfigSet.from_ids(task, ["E8-V3"], q0[None])
    assert _stick_consistent(np.eye(3), cs.wn[0, 0], cs.wt[0, 0], task.t0, 1.2)
    assert not _stick_consistent(np.eye(3), cs.wn[0, 0], cs.wt[0, 0], task.t0, 0.9)


def _single_modes(task, A, q, sid, mu):
    """The one contact's Coulomb modes by hand at pose q (body frame, tool nominal
    motion): the separating test w_n·t0, each slide's (φ, slip w_t·t) with the friction
    −s·μ'φ opposing a slip of sign s, and the stick's cone margin μ'φ − |ψ|."""
    (c,) = parse_state(task, sid)
    r, n, _ = contact_geometry(task, c, q)
    WN, WT = contact_wrenches(np.array([[r]]), np.array([[n]]))
    wn, wt, t0 = WN[0, 0], WT[0, 0], task.t0
    slides = {}
    for s in (1, -1):
        w = wn - s * mu * wt
        phi = -(wn @ t0) / (wn @ A @ w)
        slides[s] = (phi, wt @ (t0 + phi * A @ w), t0 + phi * A @ w)
    phi, psi = _stick_forces(A, wn, wt, t0)
    stick_t = t0 + A @ (phi * wn + psi * wt)
    return wn @ t0, slides, (phi, mu * phi - abs(psi), stick_t)


def test_a_stick_slip_transition_at_a_rounding_slip_is_not_a_jam():
    """Found by a seeded search over random A on rect AR 6 at μ' = 1: a nearly singular A
    (eigenvalues 5e-5 to 1.4) whose corner V4 sticks on the chamfer E7 and pivots about
    it at 20× the nominal speed (φ ≈ 500) until the stick reaches the edge of its
    friction cone.  There the slide that takes over has a slip of −1.04e-9, past an
    absolute tolerance of 1e-9 though rounding at that scale, and the rollout stopped as
    "no consistent mode".  By hand at that pose: the stick is at its cone edge and the
    slide is loaded with a slip of rounding size, and after a trial motion along its
    twist the slide is consistent (φ > 0, slip of its own sign).  With the tolerance
    relative to the branch's scale, the rollout goes on."""
    from admlib.simulate.pairs import expo
    from admlib.simulate.stepper import EPS
    task = rect_task(6.0, 1.0)
    A = np.array([[1.0, 0.14851418613156894, -0.5283972122448407],
                  [0.14851418613156894, 0.02360573379434996, -0.10384765929370435],
                  [-0.5283972122448407, -0.10384765929370435, 0.7092548013071115]])
    q0 = np.array([0.04035269563845245, 6.393957116938367, 0.07695636245766958])
    qt = np.array([0.91308879, 6.47032313, -0.06867975])        # where the stick ends
    push, slides, (phi, margin, _) = _single_modes(task, A, qt, "E7-V4", 1.0)
    phi_p, slip_p, t_p = slides[1]
    assert push < 0 and phi > 0 and abs(margin) < 1e-6 * phi
    assert phi_p > 0 and abs(slip_p) < 1e-6 * np.linalg.norm(t_p)
    qe = expo(qt[None], (EPS * t_p)[None])[0]
    _, sl, _ = _single_modes(task, A, qe, "E7-V4", 1.0)
    assert sl[1][0] > 0 and sl[1][1] > 0                       # the slide goes on
    res = simulate(task, A, [q0])
    assert res.reason[0] != "no consistent mode", (res.reason, res.q_final)
    assert res.jam_causes()["no_mode"] == 0


def _sym(rows):
    A = np.array(rows, float)
    return np.triu(A) + np.triu(A, 1).T


def test_a_pivot_on_the_edge_of_its_friction_cone_is_a_motion():
    """Found by a seeded search over random A on rect AR 6 at μ' = 1, tool frame: the peg
    slides in the hole on the mouth corner V7 (on its side edge E4) and its corner V3 (on
    the wall) until V3 unloads.  Under the tool frame the side contact has w_n·t0 ≡ 0, so
    V3 unloads exactly where w_n·A·w of the side contact vanishes: there the one-contact
    slide is 0/0, and the sticking solution about V7 keeps |ψ| = μ'φ as it turns (its
    cone margin stays at rounding size, 1e-13).  It was refused for a margin of
    −1e-13 after the trial motion, and the rollout stopped as "no consistent mode".  By
    hand at that pose, and then the rollout pivots on V7 and goes on."""
    task = rect_task(6.0, 1.0)
    A = _sym([[1, -0.9305688608958295, -0.9096232116382087],
              [0, 1.819246847110147, 1.3044806994317155], [0, 0, 1.1786343827500974]])
    q0 = [0.22121886354133508, 5.843833601926612, -0.02932746282329684]
    res = simulate(task, A, [q0], record=True)
    st = list(res.paths[0]["state"])
    k = len(st) - 1 - st[::-1].index("V7-E4 E4-V3")          # the two-point set's end
    qt = res.paths[0]["q"][k]
    push, slides, (phi, margin, t_stick) = _single_modes(task, A, qt, "V7-E4", 1.0)
    (c,) = parse_state(task, "V7-E4")
    r, n, _ = contact_geometry(task, c, qt)
    WN, WT = contact_wrenches(np.array([[r]]), np.array([[n]]))
    wn, wt = WN[0, 0], WT[0, 0]
    assert push == 0.0                                         # w_n·t0 ≡ 0 (tool frame)
    assert abs(wn @ A @ (wn - wt)) < 1e-9 * np.linalg.norm(A)  # the slide is 0/0 there
    assert phi > 0 and abs(margin) < 1e-9 * phi                # the stick on its cone edge
    assert st[k + 1] == "V7-E4" and res.reason[0] != "no consistent mode", (st, res.reason)
    assert res.jam_causes()["no_mode"] == 0


def test_a_slip_rising_through_zero_within_the_trial_motion_is_consistent():
    """Found by the same search: a stiff A (‖A‖ ≈ 1e3) whose corner V4 sticks on the
    chamfer E7 until the stick reaches its cone edge, located to 1e-11 in the cone
    margin.  The slide that takes over has a slip of −1.8e-8 there (the location error
    times ‖A‖·‖w‖²), past the tolerance, though it rises to +1e-6 within the trial
    motion.  By hand: the slide is loaded, its slip negative by less than a tenth of
    its rise over the trial motion, and the rollout goes on sliding."""
    from admlib.simulate.branches import LEAD
    from admlib.simulate.pairs import expo
    from admlib.simulate.stepper import EPS
    task = rect_task(6.0, 1.0)
    A = _sym([[1, 23.063412101540937, -17.344057495108057],
              [0, 608.0842826093999, -511.09340100160017], [0, 0, 657.8738148552397]])
    q0 = [0.4218090514697779, 6.630343452193555, 0.04840968402139616]
    res = simulate(task, A, [q0], record=True)
    st = list(res.paths[0]["state"])
    assert st[:2] == ["E7-V4", "E7-V4"], st
    assert res.reason[0] != "no consistent mode", (res.reason, res.q_final)
    # the pose where the pivot reaches its cone edge: the first with a slide of rounding slip
    for qt in res.paths[0]["q"][1:]:
        _, slides, (phi, margin, _) = _single_modes(task, A, qt, "E7-V4", 1.0)
        phi_p, slip_p, t_p = slides[1]
        if phi_p > 0 and abs(slip_p) < 1e-6:
            break
    else:
        raise AssertionError("no stick-slip transition on the path")
    qe = expo(qt[None], (EPS * t_p)[None])[0]
    _, sl, _ = _single_modes(task, A, qe, "E7-V4", 1.0)
    assert sl[1][0] > 0 and sl[1][1] > 0                       # the slide goes on
    assert slip_p > -LEAD * (sl[1][1] - slip_p)


def _indeterminate():
    """A seeded search for a start on the mouth corner's contact V7-E4 where
    resolve_coulomb finds two consistent modes and one of them is the contact sticking
    (by the hand solve), under friction 3."""
    rng = np.random.default_rng(5)
    task = rect_task(6.0, 3.0)
    for _ in range(2000):
        L = np.tril(rng.normal(size=(3, 3)))
        L[np.diag_indices(3)] = np.abs(L[np.diag_indices(3)]) + 0.05
        A = L @ L.T
        th, d = rng.uniform(-0.08, 0.08), rng.uniform(0.3, 1.0)
        q = single_config(task, "V7-E4", d, th)
        cs = ConfigSet.from_ids(task, ["V7-E4"], q[None])
        m = resolve_coulomb(A[None], cs.wn, cs.wt, cs.nc, task.t0, 3.0)
        if m.count[0, 0] == 2 and _stick_consistent(A, cs.wn[0, 0], cs.wt[0, 0], task.t0, 3.0):
            try:
                return task, A, q, simulate(task, A, [q], record=True)
            except StartError:                                  # a start that penetrates
                continue
    raise AssertionError("no indeterminate V7-E4 start found")


def test_an_ambiguous_start_takes_the_pessimistic_branch():
    """Where the Coulomb problem at the start has two answers, one of them the contact
    sticking, the rollout counts the event as ambiguous and pivots on the sticking
    contact: the contact point stays put (δ fixed) while the peg turns."""
    task, A, q, res = _indeterminate()
    assert res.ambiguous[0] >= 1
    p = res.paths[0]
    seg = [i for i, s in enumerate(p["state"]) if s == "V7-E4"]
    assert len(seg) >= 2, res.states
    (c,) = parse_state(task, "V7-E4")
    dl = np.array([float(contact_geometry(task, c, p["q"][i])[2]) for i in seg])
    assert np.ptp(dl) < 1e-9 and np.ptp(p["q"][seg, 2]) > 1e-6, (dl, p["q"][seg])


def test_events_without_progress_are_gone_for_the_soft_rcc():
    """The earlier RCC (a_θ = a_x/W²) on rect AR 6 μ 0.3: its slip fell to 1e-17 and
    every step then crossed the slide event at s = 0 (611 of its 843 jams).  With the
    branch hysteresis none is left on these starts."""
    from admlib.simulate.starts import draw_starts
    task = rect_task(6.0, 0.3)
    q = draw_starts(task, 30, np.random.default_rng(4))
    for frame in ("tool", "world"):
        res = simulate(task, rcc_admittance(task, angular=1.0), q, nominal_frame=frame)
        assert res.jam_causes()["no_progress"] == 0, res.reason


def test_a_realistic_rcc_assembles_rect_ar6():
    """The RCC with ATI 9115-001-A's stiffness ratio (ρ = 78 at W = 20 mm), the centre at
    the tip, assembles rect AR 6 μ 0.3 from at least 99 % of 200 gap starts (tool frame);
    the earlier straw man (a_θ = a_x/W²) does not reach that."""
    from admlib.simulate.starts import draw_starts
    task = rect_task(6.0, 0.3)
    q = draw_starts(task, 200, np.random.default_rng(12))
    res = simulate(task, admittance(task, "rcc"), q)
    assert res.counts()["assembled"] >= 198, res.counts()
    soft = simulate(task, rcc_admittance(task, angular=1.0), q[:60])
    assert soft.counts()["assembled"] < 59, soft.counts()


def test_rest_consistency_agrees_with_a_linear_programme():
    """The closed-form rest test (two sticking contacts balancing A⁻¹t0 inside both
    cones) against scipy's HiGHS on the largest cone margin, for random contacts."""
    from scipy.optimize import linprog

    from admlib.simulate.branches import rest_consistent
    rng = np.random.default_rng(2)
    n_rest = 0
    for _ in range(200):
        L = np.tril(rng.normal(size=(3, 3)))
        L[np.diag_indices(3)] = np.abs(L[np.diag_indices(3)]) + 0.1
        A = L @ L.T
        wn, wt = rng.normal(size=(1, 2, 3)), rng.normal(size=(1, 2, 3))
        t0, mu = np.array([[0.0, -1.0, 0.0]]), rng.uniform(0.2, 2.0)
        F = np.linalg.solve(A, t0[0])
        W = np.stack([wn[0, 0], wt[0, 0], wn[0, 1], wt[0, 1]], 1)
        E = np.array([[mu, -1, 0, 0], [mu, 1, 0, 0], [0, 0, mu, -1], [0, 0, mu, 1]])
        lp = linprog(c=[0, 0, 0, 0, -1.0], A_ub=np.hstack([-E, np.ones((4, 1))]), b_ub=np.zeros(4),
                     A_eq=np.hstack([W, np.zeros((3, 1))]), b_eq=-F / np.linalg.norm(F),
                     bounds=[(None, None)] * 4 + [(None, 1.0)], method="highs")
        ref = lp.status == 0 and -lp.fun > 1e-9
        assert rest_consistent(A, wn, wt, t0, mu)[0] == ref
        n_rest += ref
    assert 20 < n_rest < 180


def test_several_admittances_in_one_batch_give_each_one_alone_s_paths():
    """simulate_many: the identity, the RCC and the friction-selected A on rect AR 6
    μ 0.3, both frames, in one batch, against simulate of each alone: the same outcomes,
    states, reasons and branches, and the numbers to rounding (NumPy's products round
    with the batch's size, as simulate's own do)."""
    from admlib.simulate import simulate_many
    task = rect_task(6, 0.3)
    q = _random_starts(task, 8, 3)
    As = [np.eye(3), rcc_admittance(task), admittance(task, "friction")]
    many = simulate_many(task, As, q, frames=("tool", "world"), record=True)
    assert [sorted(m) for m in many] == [["tool", "world"]] * 3
    for A, m in zip(As, many):
        for f, r in m.items():
            one = simulate(task, A, q, nominal_frame=f, record=True)
            assert r.outcomes == one.outcomes and r.states == one.states
            assert r.reason == one.reason and r.branch_final == one.branch_final
            for k in ("time", "q_final", "phi_max", "vm_worst", "path_length", "first_contact"):
                np.testing.assert_allclose(getattr(r, k), getattr(one, k), rtol=1e-9, atol=1e-12)
            assert np.array_equal(r.steps, one.steps) and np.array_equal(r.ambiguous, one.ambiguous)
            assert len(r.paths) == len(q) and r.paths[0]["q"].shape == one.paths[0]["q"].shape


def test_simulate_many_bad_inputs_name_the_value():
    from admlib.simulate import simulate_many
    task = rect_task(2, 0.3)
    q = _random_starts(task, 2, 3)
    with pytest.raises(ValueError, match="'robot'"):
        simulate_many(task, [np.eye(3)], q, frames=("robot",))
    with pytest.raises(ValueError, match="frames="):
        simulate_many(task, [np.eye(3)], q, nominal_frame="world")
    with pytest.raises(AdmittanceError):
        simulate_many(task, [np.eye(3), -np.eye(3)], q)
    with pytest.raises(ValueError, match="at least one"):
        simulate_many(task, [], q)
